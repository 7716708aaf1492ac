"""Gradebook exports that Canvas and Gradescope import, filled in from a class roster.

labkit knows a student by the name of their folder or zip (the *id*). The LMS knows them
by its own ids, so an optional roster CSV maps one to the other (``--roster``), with a
header such as ``id,name,email,sis_id,section`` (case and spaces do not matter; also
``sis_login``, ``canvas_id``; ``student`` or ``username`` for ``id``). Where the roster has
no value for a field (or there is no roster), the export falls back to the id: a folder
named by the LMS login then matches.

- **Canvas** (Grades > Import): ``Student, ID, SIS User ID, SIS Login ID, Section`` and one
  column per assignment, as Canvas's own export has them, with a ``Points Possible`` row
  under the header. Canvas matches a row by ``ID`` (its own number: only from the roster's
  ``canvas_id``, never guessed), else ``SIS User ID``, else ``SIS Login ID``; the name is
  not used to match. A column named ``Lab 3`` creates an assignment on import; name it as
  in Canvas's export (``Lab 3 (12345)``) to fill an existing one.
- **Gradescope** (an assignment's scores upload): ``Name, SID, Email, Score``; Gradescope
  matches by email, else SID. ``Email`` falls back to the id only when the id is an email.

The score is the gradebook's ``final`` when it has one (a late penalty), else ``total``.
A roster student without a submission gets a row with a **blank** score (Canvas and
Gradescope leave a blank alone: enter 0, or an extension, yourself) and is named in the
summary; a submission whose id is not on the roster is exported under its id and named
too, so that neither goes missing without a word.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from labkit.grading.gradebook import Gradebook

__all__ = [
    "CANVAS_COLUMNS",
    "GRADESCOPE_COLUMNS",
    "Export",
    "RosterEntry",
    "match",
    "read_roster",
    "write_canvas",
    "write_gradescope",
]

CANVAS_COLUMNS = ("Student", "ID", "SIS User ID", "SIS Login ID", "Section")
GRADESCOPE_COLUMNS = ("Name", "SID", "Email", "Score")
#: roster header (lower case, ``_`` for spaces) -> field
_ALIASES = {
    "id": "id",
    "student": "id",
    "username": "id",
    "name": "name",
    "student_name": "name",
    "full_name": "name",
    "email": "email",
    "e_mail": "email",
    "sis_id": "sis_id",
    "sis_user_id": "sis_id",
    "sid": "sis_id",
    "sis_login": "login",
    "sis_login_id": "login",
    "login": "login",
    "canvas_id": "canvas_id",
    "section": "section",
    "sections": "section",
}


@dataclass(frozen=True)
class RosterEntry:
    """One student of the roster (blank fields: not on the roster)."""

    id: str
    name: str = ""
    email: str = ""
    sis_id: str = ""
    login: str = ""
    canvas_id: str = ""
    section: str = ""


def read_roster(path: str | os.PathLike) -> list[RosterEntry]:
    """The roster in ``path``, in its order; an error that says what was expected when it
    has no ``id`` column, a row without an id, or one id twice."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"there is no roster {path.name}")
    with path.open(newline="", encoding="utf-8-sig") as stream:  # Excel writes a BOM
        reader = csv.DictReader(stream)
        header = list(reader.fieldnames or [])
        fields = {
            h: _ALIASES.get(h.strip().lower().replace(" ", "_").replace("-", "_")) for h in header
        }
        if "id" not in fields.values():
            raise ValueError(
                f"the roster {path.name} needs an id column (the name of each student's folder "
                f"or zip), e.g. id,name,email,sis_id,section; its columns: {', '.join(header) or 'none'}"
            )
        entries, seen = [], {}
        for line, row in enumerate(reader, start=2):
            values = {f: (row.get(h) or "").strip() for h, f in fields.items() if f}
            if not values["id"]:
                raise ValueError(f"the roster {path.name}, line {line}: no id")
            key = values["id"].casefold()
            if key in seen:
                raise ValueError(
                    f"the roster {path.name} has {values['id']} twice (lines {seen[key]} and {line})"
                )
            seen[key] = line
            entries.append(RosterEntry(**values))
    return entries


@dataclass
class Export:
    """The rows to export, a roster entry and a score each (blank: no submission)."""

    rows: list[tuple[RosterEntry, str]] = field(default_factory=list)
    points_possible: str = ""
    #: roster ids with no submission, and submissions whose id is not on the roster
    missing: list[str] = field(default_factory=list)
    unknown: list[str] = field(default_factory=list)

    def summary(self) -> list[str]:
        """What the summary says about the roster (nothing when everyone matched)."""
        lines = []
        if self.missing:
            lines.append(
                f"{len(self.missing)} on the roster without a submission (blank in the exports): "
                + ", ".join(self.missing)
            )
        if self.unknown:
            lines.append(
                f"{len(self.unknown)} submission{'s' * (len(self.unknown) != 1)} not on the "
                "roster (exported under their id): " + ", ".join(self.unknown)
            )
        return lines


def match(book: Gradebook, roster: Sequence[RosterEntry] | None = None) -> Export:
    """Pair the gradebook's rows with the roster (by id, ignoring case): the roster's order
    first, then the submissions it does not list. Without a roster, every row as it is."""
    scores: dict[str, tuple[str, str]] = {}
    for row in book.rows:  # two rows of one id (a clash) score 0 both: the first one
        scores.setdefault(row["student"].casefold(), (row["student"], row[book.score_column]))
    export = Export(points_possible=next((r["max_score"] for r in book.rows if r["max_score"]), ""))
    listed = set()
    for entry in roster or ():
        listed.add(entry.id.casefold())
        found = scores.get(entry.id.casefold())
        export.rows.append((entry, found[1] if found else ""))
        if found is None:
            export.missing.append(entry.id)
    for key, (student, score) in scores.items():
        if key not in listed:
            export.rows.append((RosterEntry(student), score))
            if roster is not None:
                export.unknown.append(student)
    return export


def _write(path: str | os.PathLike, header: Sequence[str], rows: list[list[str]]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def write_canvas(path: str | os.PathLike, export: Export, assignment: str) -> Path:
    """Canvas's gradebook import CSV (see the module docstring)."""
    if not assignment.strip():
        raise ValueError("--assignment must name the Canvas assignment, e.g. 'Lab 3'")
    possible = ["    Points Possible", "", "", "", "", export.points_possible]
    rows = [
        [
            e.name or e.id,
            e.canvas_id,
            e.sis_id or e.id,
            e.login or e.id,
            e.section,
            score,
        ]
        for e, score in export.rows
    ]
    return _write(path, [*CANVAS_COLUMNS, assignment], [possible, *rows])


def write_gradescope(path: str | os.PathLike, export: Export) -> Path:
    """Gradescope's scores CSV (see the module docstring)."""
    rows = [
        [e.name or e.id, e.sis_id or e.id, e.email or (e.id if "@" in e.id else ""), score]
        for e, score in export.rows
    ]
    return _write(path, GRADESCOPE_COLUMNS, rows)
