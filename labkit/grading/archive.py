"""Submissions as students hand them in: a folder or a zip, files at the top or in ``exercises/``.

:func:`open_submission` gives the folder that holds the ``<topic>.py`` files.
A zip is unpacked into a temporary folder, ``.py`` files only (and the
near-miss ``.txt`` below), with limits on their number and size and no path
that leaves the folder (no zip slip, no zip bomb). Inside, the shallowest
folder that holds a graded ``<topic>.py`` is the submission
(``exercises/warmup.py``, ``lab/exercises/warmup.py`` and ``warmup.py`` all work).

A file whose name is almost right is graded under the right name, with a note
for the student and the instructor (:attr:`SubmissionFolder.notes`, carried
into :attr:`GradeReport.notes <labkit.grading.report.GradeReport.notes>`): a download's copy number
(``Warmup (1).py``, ``warmup-1.py``), a copy (``warmup copy.py``,
``warmup - Copy.py``, ``warmup_copy.py``), capitals (``WarmUp.py``) and a text
extension (``warmup.py.txt``, ``warmup.txt``). The exact name always wins over
a near miss (which is ignored, with a note); two near misses for one topic are
refused, as is a submission with nothing to grade (the message names the files
expected and the files found, by name only).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
import zipfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path, PurePosixPath

__all__ = [
    "MAX_FILE",
    "MAX_FILES",
    "SubmissionArchiveError",
    "SubmissionFolder",
    "locate",
    "match_files",
    "near_topic",
    "nothing_to_grade",
    "open_submission",
]

#: largest ``.py`` file taken from a zip (bytes)
MAX_FILE = 2 * 2**20
#: most ``.py`` files taken from a zip
MAX_FILES = 500
_MAX_DEPTH = 4
#: most file names listed in a "nothing to grade" message
_LISTED = 12
#: extensions of a near miss, longest first (``warmup.py.txt`` is a ``.py.txt``)
_EXTENSIONS = (".py.txt", ".py", ".txt")
#: what a copy appends to a name: `` (1)``, ``-1``, `` copy``, `` - Copy (2)``, ``_copy``
_COPY = re.compile(r"(?:\s*\(\d+\)|[\s_-]+copy(?:\s*\(?\d+\)?)?|[\s_-]+\d+)$", re.IGNORECASE)
_COPY_OF = re.compile(r"^copy of\s+", re.IGNORECASE)


class SubmissionArchiveError(ValueError):
    """A submission that cannot be opened or holds nothing to grade; the message says why."""


class SubmissionFolder(type(Path())):
    """The folder of a submission's ``<topic>.py`` files, with :attr:`notes` on how they were
    found (a file graded under another name, a file ignored, a topic refused)."""

    notes: tuple[str, ...] = ()


# -------------------------------------------------------------- file names
def _squash(name: str) -> str:
    return re.sub(r"[\s_-]+", "", name).lower()


def near_topic(name: str, topics: Sequence[str]) -> str | None:
    """The topic whose file ``name`` almost is (``Warmup (1).py`` → ``warmup``), else None.

    Only the module docstring's near misses count; the exact ``<topic>.py`` is not one.
    """
    lower = name.lower()
    extension = next((e for e in _EXTENSIONS if lower.endswith(e)), None)
    if extension is None or name in {f"{t}.py" for t in topics}:
        return None
    wanted = {_squash(t): t for t in topics}
    stem = _COPY_OF.sub("", name[: -len(extension)].strip())
    for _ in range(3):  # "warmup (1) copy" needs two
        if _squash(stem) in wanted:
            return wanted[_squash(stem)]
        shorter = _COPY.sub("", stem).strip()
        if shorter == stem:
            return None
        stem = shorter
    return None


def match_files(names: Iterable[str], topics: Sequence[str]) -> tuple[dict[str, str], list[str]]:
    """Which of the file ``names`` (of one folder) is graded as which topic, and the notes.

    The exact ``<topic>.py`` wins; else the one near miss; two or more near misses for a
    topic leave it ungraded (a note says which files and what to do).
    """
    names = sorted(set(names))
    chosen: dict[str, str] = {}
    notes: list[str] = []
    for topic in topics:
        exact = f"{topic}.py"
        near = [n for n in names if near_topic(n, [topic]) == topic]
        others = _and(f"`{n}`" for n in near)
        if exact in names:
            chosen[topic] = exact
            if near:
                notes.append(
                    f"graded {exact} and ignored {others} "
                    f"(only a file named exactly {exact} is graded as {topic})"
                )
        elif len(near) == 1:
            chosen[topic] = near[0]
            notes.append(f"graded `{near[0]}` as {exact}; name it {exact} next time")
        elif near:
            notes.append(
                f"{exact} was not graded: {others} could each be it; hand in one file named {exact}"
            )
    return chosen, notes


def _and(names: Iterable[str]) -> str:
    names = list(names)
    return ", ".join(names[:-1]) + f" and {names[-1]}" if len(names) > 1 else "".join(names)


def _listing(names: Iterable[str]) -> str:
    names = sorted(set(names), key=str.lower)
    if not names:
        return "no files"
    shown = ", ".join(names[:_LISTED])
    return shown + (f" and {len(names) - _LISTED} more" if len(names) > _LISTED else "")


def nothing_to_grade(
    label: str, topics: Sequence[str], found: Iterable[str], notes: Sequence[str] = ()
) -> str:
    """The message for a submission (``alice.zip``, ``alice/``) with none of ``topics``' files."""
    found = sorted(set(found))
    expected = ", ".join(f"{t}.py" for t in topics)
    hints = []
    for name in found:
        if name.lower().endswith(".ipynb"):
            stem = name[: -len(".ipynb")]
            topic = stem if stem in topics else near_topic(f"{stem}.py", topics)
            if topic is not None:
                hints.append(f"{name} is a notebook: export it as {topic}.py")
    text = (
        f"nothing to grade in {label}: expected {'one of ' if len(topics) > 1 else ''}{expected}"
        f" (at its top or in a folder); found {_listing(found)}"
    )
    return "; ".join([text, *notes, *hints])


def _junk(part: str) -> bool:
    return part.startswith(".") or part in ("__MACOSX", "__pycache__")


def _names(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir() if p.is_file() and not _junk(p.name)}


def _holds(folder: Path, topics: Sequence[str], near: bool) -> bool:
    names = _names(folder)
    if near:
        return any(near_topic(n, topics) is not None for n in names)
    return any(f"{t}.py" in names for t in topics)


def locate(folder: Path, topics: Sequence[str]) -> Path:
    """The shallowest folder under ``folder`` holding one of ``topics``' files, else the
    shallowest holding a near miss of one (else ``folder``)."""
    for near in (False, True):
        level = [folder]
        for _ in range(_MAX_DEPTH + 1):
            for candidate in level:
                if _holds(candidate, topics, near):
                    return candidate
            level = sorted(
                child
                for parent in level
                for child in parent.iterdir()
                if child.is_dir() and not child.name.startswith((".", "__"))
            )
            if not level:
                break
    return folder


def _found(folder: Path) -> list[str]:
    """The names of the files of a submission folder (a few levels deep, junk left out)."""
    found, level = [], [folder]
    for _ in range(_MAX_DEPTH + 1):
        found += [p.name for d in level for p in d.iterdir() if p.is_file() and not _junk(p.name)]
        level = [c for d in level for c in d.iterdir() if c.is_dir() and not _junk(c.name)]
        if len(found) > 10 * _LISTED:
            break
    return found


# --------------------------------------------------------------------- zips
def _safe_member(name: str, topics: Sequence[str] = ()) -> PurePosixPath | None:
    path = PurePosixPath(name.replace("\\", "/"))
    if path.is_absolute() or ".." in path.parts or not path.parts:
        return None
    if any(_junk(part) for part in path.parts):
        return None
    if path.suffix != ".py" and near_topic(path.name, topics) is None:
        return None
    return path


def _extract(archive: Path, target: Path, topics: Sequence[str]) -> list[str]:
    """Unpack ``archive``'s Python files (and near misses) into ``target``; every file's name."""
    try:
        with zipfile.ZipFile(archive) as bundle:
            infos = [info for info in bundle.infolist() if not info.is_dir()]
            names = [
                PurePosixPath(i.filename.replace("\\", "/")).name
                for i in infos
                if not any(_junk(p) for p in PurePosixPath(i.filename).parts)
            ]
            members = [
                (info, path)
                for info in infos
                if (path := _safe_member(info.filename, topics)) is not None
            ]
            if len(members) > MAX_FILES:
                raise SubmissionArchiveError(
                    f"{archive.name} holds {len(members)} Python files (at most {MAX_FILES})"
                )
            for info, path in members:
                if info.file_size > MAX_FILE:
                    raise SubmissionArchiveError(
                        f"{archive.name}: {path} is {info.file_size} bytes (at most {MAX_FILE})"
                    )
                out = target.joinpath(*path.parts)
                out.parent.mkdir(parents=True, exist_ok=True)
                with bundle.open(info) as source:
                    data = source.read(MAX_FILE + 1)
                if len(data) > MAX_FILE:
                    raise SubmissionArchiveError(f"{archive.name}: {path} is too large")
                out.write_bytes(data)
    except zipfile.BadZipFile as error:
        raise SubmissionArchiveError(f"{archive.name} is not a valid zip file ({error})") from None
    return names


# -------------------------------------------------------------- submissions
def _renamed(folder: Path, chosen: dict[str, str], stack: contextlib.ExitStack) -> Path:
    """A temporary copy of ``folder``'s ``.py`` files with each chosen near miss under its
    topic's name (the student's own folder is never changed)."""
    copy = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="labkit-submission-")))
    renamed = set(chosen.values())
    files = [p for p in sorted(folder.glob("*.py")) if p.is_file() and p.name not in renamed]
    files = files[:MAX_FILES]
    for path in files:
        if path.stat().st_size <= MAX_FILE:
            shutil.copyfile(path, copy / path.name)
    for topic, name in chosen.items():
        if name != f"{topic}.py":
            if (folder / name).stat().st_size > MAX_FILE:
                raise SubmissionArchiveError(f"{name} is too large (at most {MAX_FILE} bytes)")
            shutil.copyfile(folder / name, copy / f"{topic}.py")
    return copy


def _all_topics(topics: Sequence[str]) -> list[str]:
    if topics:
        return list(topics)
    from labkit.grading.runner import graded_topics  # late: the runner imports this module

    return graded_topics()


@contextlib.contextmanager
def open_submission(path: str | os.PathLike, topics: Sequence[str]) -> Iterator[SubmissionFolder]:
    """The folder of ``path``'s ``<topic>.py`` files, for the duration of the ``with`` block.

    Near misses are graded under their topic's name, with :attr:`SubmissionFolder.notes`
    (see the module docstring). Raises :class:`SubmissionArchiveError` when ``path``
    cannot be opened or holds none of ``topics``' files (by default every graded topic).
    Messages name the submission by its name only, never by a path of this machine.
    """
    path = Path(path).expanduser()
    topics = _all_topics(topics)
    with contextlib.ExitStack() as stack:
        if path.is_dir():
            found, top, label = None, path.resolve(), f"{path.name}/"
        elif path.is_file() and path.suffix.lower() == ".zip":
            top, label = (
                Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="labkit-zip-"))),
                path.name,
            )
            found = _extract(path, top, topics)
        elif path.exists():
            raise SubmissionArchiveError(
                f"the submission {path.name} is neither a folder nor a .zip file"
            )
        else:
            raise SubmissionArchiveError(f"the submission {path.name} does not exist")
        folder = locate(top, topics)
        chosen, notes = match_files(_names(folder), topics)
        if not chosen:
            raise SubmissionArchiveError(
                nothing_to_grade(label, topics, _found(top) if found is None else found, notes)
            )
        if any(name != f"{topic}.py" for topic, name in chosen.items()):
            folder = _renamed(folder, chosen, stack)
        submission = SubmissionFolder(folder)
        submission.notes = tuple(notes)
        yield submission
