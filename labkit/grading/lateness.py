"""When a submission came in, how late it is, and the penalty a late-day policy gives it.

``labkit grade-all ... --due 2026-12-24T23:59 [--late-penalty 0.1 [--late-cap 0.5]]``:

- **the due date** is an ISO 8601 time; without a time zone (``2026-12-24T23:59``) it is
  this machine's local time, with one (``...T23:59+01:00``, ``...T22:59Z``) it is that;
- **the submission time** is ``submitted_at`` (else ``created_at``, the key Gradescope
  writes) in a ``submission_metadata.json`` at the top of the student's folder or zip;
  without one, the newest modification time of the folder's files, or the zip file's own
  (a zip's members carry the student's clock, not the upload's). A modification time is
  only as good as the copy that kept it: unpack an LMS download with a tool that keeps
  times, or hand the times over as ``submission_metadata.json``;
- **late** is ``late_hours`` (0 when on time) and ``late_days``: every started day counts
  (a minute late is one day), the common late-day rule;
- **the penalty** is ``late_penalty`` = min(cap, per day x late days) and goes into a
  ``final`` column; ``total`` stays the points the tests gave (a penalty must be visible,
  never folded silently into the score).
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

__all__ = [
    "METADATA",
    "Lateness",
    "LatePolicy",
    "class_lateness",
    "parse_time",
    "submitted_at",
]

#: the file, at the top of a submission, that says when it was submitted
METADATA = "submission_metadata.json"
_KEYS = ("submitted_at", "created_at")
_FORMAT = "an ISO time such as 2026-12-24T23:59 (local time) or 2026-12-24T23:59+01:00"


def parse_time(text: str, what: str = "--due") -> datetime:
    """``text`` as an aware datetime (local time when it names no zone); a ValueError that
    shows the format otherwise."""
    try:
        moment = datetime.fromisoformat(str(text).strip())
    except ValueError:
        raise ValueError(f"{what} must be {_FORMAT}, got {text!r}") from None
    return moment.astimezone() if moment.tzinfo is None else moment


def _metadata_time(data: bytes, label: str) -> datetime | None:
    try:
        metadata = json.loads(data)
    except (ValueError, UnicodeDecodeError):
        raise ValueError(f"{label} is not JSON") from None
    if not isinstance(metadata, dict):
        return None
    for key in _KEYS:
        if metadata.get(key):
            return parse_time(metadata[key], f"{key} in {label}")
    return None


def _files(folder: Path) -> Iterable[Path]:
    for path in folder.rglob("*"):
        parts = path.relative_to(folder).parts
        if path.is_file() and not any(p.startswith(".") or p == "__pycache__" for p in parts):
            yield path


def submitted_at(path: str | os.PathLike) -> tuple[datetime, str]:
    """When the submission ``path`` (a folder or ``.zip``) was submitted, and where that
    came from (``"submission_metadata.json"`` or ``"file time"``)."""
    path = Path(path)
    label = f"{path.name}/{METADATA}"
    moment = None
    if path.is_dir() and (path / METADATA).is_file():
        moment = _metadata_time((path / METADATA).read_bytes(), label)
    elif path.is_file() and zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as archive:
            if METADATA in archive.namelist():
                moment = _metadata_time(archive.read(METADATA), label)
    if moment is not None:
        return moment, METADATA
    if path.is_dir():
        stamps = [p.stat().st_mtime for p in _files(path) if p.name != METADATA]
        stamp = max(stamps, default=path.stat().st_mtime)
    else:
        stamp = path.stat().st_mtime
    return datetime.fromtimestamp(stamp, timezone.utc).astimezone(), "file time"


@dataclass(frozen=True)
class Lateness:
    """When one submission came in and what that costs (``penalty`` None: no policy)."""

    submitted: datetime
    hours: float
    days: int
    penalty: float | None = None

    def cells(self) -> dict[str, str]:
        """The gradebook's late cells (``final`` is derived from ``total`` and the penalty)."""
        cells = {
            "submitted": self.submitted.isoformat(timespec="seconds"),
            "late_hours": f"{self.hours:g}",
            "late_days": str(self.days),
        }
        if self.penalty is not None:
            cells["late_penalty"] = f"{self.penalty:g}"
        return cells


@dataclass(frozen=True)
class LatePolicy:
    """A due date, and optionally a penalty per started late day, capped."""

    due: datetime
    per_day: float | None = None
    cap: float = 1.0

    def __post_init__(self) -> None:
        if self.per_day is not None and not 0 <= self.per_day <= 1:
            raise ValueError(f"--late-penalty is a fraction per day, 0 to 1, got {self.per_day}")
        if not 0 <= self.cap <= 1:
            raise ValueError(
                f"--late-cap is the largest fraction taken off, 0 to 1, got {self.cap}"
            )

    @classmethod
    def parse(cls, due: str, per_day: float | None = None, cap: float | None = None) -> LatePolicy:
        if (per_day is not None or cap is not None) and not due:
            raise ValueError("--late-penalty and --late-cap need --due (the due date)")
        return cls(parse_time(due), per_day, 1.0 if cap is None else cap)

    def of(self, submitted: datetime) -> Lateness:
        """The lateness of a submission at ``submitted`` (shown in the due date's zone)."""
        submitted = submitted.astimezone(self.due.tzinfo)
        hours = max(0.0, (submitted - self.due).total_seconds() / 3600)
        days = math.ceil(hours / 24 - 1e-9) if hours else 0
        penalty = None if self.per_day is None else min(self.cap, self.per_day * days)
        return Lateness(submitted, round(hours, 2), days, penalty)


def class_lateness(
    entries: Iterable[tuple[str, Path]], policy: LatePolicy
) -> tuple[dict[str, Lateness], list[str]]:
    """The lateness of every entry (``batch.students``), by student id, and one line per
    late submission for the summary. Two entries of one id keep the later time."""
    found: dict[str, Lateness] = {}
    sources: dict[str, str] = {}
    for student, path in entries:
        moment, source = submitted_at(path)
        if student not in found or moment > found[student].submitted:
            found[student], sources[student] = policy.of(moment), source
    late = sorted((s for s, entry in found.items() if entry.days), key=lambda s: -found[s].hours)
    lines = [
        f"  {s}: {found[s].hours:g} h late ({found[s].days} day{'s' * (found[s].days != 1)}"
        + (f", {100 * found[s].penalty:g} % off" if found[s].penalty else "")
        + f"; {sources[s]})"
        for s in late
    ]
    due = policy.due.isoformat(timespec="minutes")
    header = f"{len(late)} of {len(found)} submissions after the due date {due}"
    return found, [header + (":" if lines else ""), *lines]
