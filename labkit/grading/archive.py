"""Submissions as students hand them in: a folder or a zip, files at the top or in ``exercises/``.

:func:`open_submission` gives the folder that holds the ``<topic>.py`` files.
A zip is unpacked into a temporary folder, ``.py`` files only, with limits on
their number and size and no path that leaves the folder (no zip slip, no zip
bomb). Inside, the shallowest folder that holds a graded ``<topic>.py`` is the
submission (``exercises/warmup.py``, ``lab/exercises/warmup.py`` and
``warmup.py`` all work).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import zipfile
from collections.abc import Iterator, Sequence
from pathlib import Path, PurePosixPath

__all__ = ["MAX_FILE", "MAX_FILES", "SubmissionArchiveError", "locate", "open_submission"]

#: largest ``.py`` file taken from a zip (bytes)
MAX_FILE = 2 * 2**20
#: most ``.py`` files taken from a zip
MAX_FILES = 500
_MAX_DEPTH = 4


class SubmissionArchiveError(ValueError):
    """A submission that cannot be opened; the message says why."""


def locate(folder: Path, topics: Sequence[str]) -> Path:
    """The shallowest folder under ``folder`` holding one of ``topics``' files (else ``folder``)."""
    names = {f"{t}.py" for t in topics}
    level = [folder]
    for _ in range(_MAX_DEPTH + 1):
        for candidate in level:
            if any((candidate / name).is_file() for name in names):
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


def _safe_member(name: str) -> PurePosixPath | None:
    path = PurePosixPath(name.replace("\\", "/"))
    if path.is_absolute() or ".." in path.parts or not path.parts:
        return None
    if path.suffix != ".py" or any(
        part.startswith(".") or part == "__MACOSX" for part in path.parts
    ):
        return None
    return path


def _extract(archive: Path, target: Path) -> None:
    try:
        with zipfile.ZipFile(archive) as bundle:
            members = [
                (info, path)
                for info in bundle.infolist()
                if not info.is_dir() and (path := _safe_member(info.filename)) is not None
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


@contextlib.contextmanager
def open_submission(path: str | os.PathLike, topics: Sequence[str]) -> Iterator[Path]:
    """The folder of ``path``'s ``<topic>.py`` files, for the duration of the ``with`` block."""
    path = Path(path).expanduser()
    if path.is_dir():
        yield locate(path.resolve(), topics)
    elif path.is_file() and path.suffix.lower() == ".zip":
        with tempfile.TemporaryDirectory(prefix="labkit-zip-") as tmp:
            _extract(path, Path(tmp))
            yield locate(Path(tmp), topics)
    elif path.exists():
        raise SubmissionArchiveError(f"the submission {path} is neither a folder nor a .zip file")
    else:
        raise SubmissionArchiveError(f"the submission {path} does not exist")
