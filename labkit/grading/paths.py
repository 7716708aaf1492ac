"""The grading machine's paths, kept from students.

:func:`scrub_paths` rewrites every absolute path in a feedback text: a file of
the submission is shown relative to it (``warmup.py``), a library file as its
module's path (``labkit/robots/arm.py``, ``numpy/linalg/_linalg.py``), any
other path by its last name. Measured before (issue 24): an ``ImportError`` of
``labkit.robots`` showed ``/tmp/labkit-worker-…/lib/labkit/robots/__init__.py``,
a traceback printed by the submission showed the worker's folder and the
grader's ``site-packages``, a missing file showed ``(looked in /tmp/labkit-zip-…)``.
"""

from __future__ import annotations

import functools
import os
import re
import sys
import tempfile
from pathlib import Path

from labkit.submission import ENV_VAR, ROOT

__all__ = ["scrub_paths"]

#: name prefixes of the grader's temporary folders: ``labkit-zip-`` (an unpacked zip) and
#: ``labkit-submission-`` (renamed files) of :mod:`labkit.grading.archive`, ``labkit-worker-``
#: (the student worker's ``lib/``, ``submission/`` and ``home/``) of :mod:`labkit.grading.sandbox`
_TEMPORARY = ("labkit-zip-", "labkit-submission-", "labkit-worker-")
_WORKER_PARTS = {"lib": "the lab's folder", "submission": "your submission", "home": "."}
#: a character of a path component; a path ends at whitespace, quotes, brackets, ``,;:|``
_CHAR = r"[^\s'\"`,;:()<>\[\]{}|*?/]"
_STDLIB = re.compile(r"python\d+(\.\d+)*")


def _submission_folders() -> list[str]:
    """The submission being graded (``$LABKIT_SUBMISSION``, as given and resolved), if a folder."""
    value = os.environ.get(ENV_VAR, "").strip()
    if not value.startswith("/"):
        return []
    return sorted({value.rstrip("/"), str(Path(value).resolve())}, key=len, reverse=True)


def _machine_folders() -> tuple[str, ...]:
    """Folders whose paths may hold spaces, matched whole: the submission, the lab, the
    Python installation, the temporary folder and the home directory."""
    found = [*_submission_folders(), str(ROOT), sys.prefix, sys.base_prefix, tempfile.gettempdir()]
    try:
        found.append(str(Path.home()))
    except (RuntimeError, KeyError):  # no home directory
        pass
    return tuple(
        sorted(
            {f.rstrip("/") for f in found if f.count("/") >= 1 and f != "/"}, key=len, reverse=True
        )
    )


@functools.lru_cache(maxsize=8)
def _pattern(folders: tuple[str, ...]) -> re.Pattern:
    known = "|".join(re.escape(f) for f in folders)
    known = rf"(?:{known})(?![\w-]|\.\w)(?:/{_CHAR}+)*" if known else ""
    generic = rf"(?:/{_CHAR}+){{2,}}"
    return re.compile(rf"(?<![\w.~/:\\-])(?:{known + '|' if known else ''}{generic})/?")


def _in_temporary(parts: list[str]) -> str | None:
    """The part of a path after the grader's innermost temporary folder (None outside one)."""
    for index in range(len(parts) - 1, -1, -1):
        if parts[index].startswith(_TEMPORARY):
            rest = parts[index + 1 :]
            if parts[index].startswith("labkit-worker-") and rest[:1] and rest[0] in _WORKER_PARTS:
                if len(rest) == 1:
                    return _WORKER_PARTS[rest[0]]
                rest = rest[1:]
            return "/".join(rest)
    return None


def _last(parts: list[str], name: str) -> int | None:
    """The index of the last folder (not the file) called ``name`` in ``parts``, if any."""
    folders = parts[:-1]
    return len(folders) - 1 - folders[::-1].index(name) if name in folders else None


def _shown(path: str) -> str:
    """What a student reads for the absolute ``path`` (see :func:`scrub_paths`)."""
    parts = [part for part in path.split("/") if part]
    for folder in _submission_folders():
        if path == folder:
            inside = _in_temporary(parts)
            return inside or ("your submission" if inside is not None else parts[-1])
        if path.startswith(folder + "/"):
            return path[len(folder) + 1 :]
    inside = _in_temporary(parts)
    if inside is not None:
        return inside or "your submission"
    for marker in ("site-packages", "dist-packages"):
        index = _last(parts, marker)
        if index is not None:
            return "/".join(parts[index + 1 :])
    for index in range(len(parts) - 2, 0, -1):  # the standard library: lib/python3.11/json/...
        if parts[index - 1] in ("lib", "lib64") and _STDLIB.fullmatch(parts[index]):
            return "/".join(parts[index + 1 :])
    for prefix in {sys.prefix, sys.base_prefix, sys.exec_prefix}:  # the interpreter, bin/python
        if path == prefix or path.startswith(prefix.rstrip("/") + "/"):
            return parts[-1] if parts else ""
    root = str(ROOT)
    if path == root:
        return "the lab's folder"
    if path.startswith(root + "/"):
        return path[len(root) + 1 :]
    index = _last(parts, "labkit")  # a copy of the labkit package elsewhere
    if index is not None:
        return "/".join(parts[index:])
    return parts[-1] if parts else path


def scrub_paths(text: str) -> str:
    """``text`` with every absolute path replaced by what a student may read.

    A file of the submission being graded is shown relative to it (``warmup.py``,
    ``lab/exercises/warmup.py`` inside an unpacked zip) and the submission itself by its
    name (``your submission`` for a temporary folder); a file of an installed package or
    of the standard library relative to ``site-packages`` or ``lib/python3.X``
    (``numpy/linalg/_linalg.py``); a file of the lab relative to it
    (``labkit/robots/arm.py``, ``tests/graded/test_warmup.py``), also from the worker's
    copy; any other path by its last name. No temporary folder, grading root,
    ``/autograder/…``, home directory, virtual environment or ``site-packages`` is left.
    """
    if "/" not in text:
        return text

    def replace(match: re.Match) -> str:
        found = match.group(0)
        path = found.rstrip(".")  # a full stop after a path
        dots = found[len(path) :]
        return _shown(path.rstrip("/")) + dots

    return _pattern(_machine_folders()).sub(replace, text)
