"""Which implementation of an exercise runs: the student's, the reference, or a submission.

:func:`exercise` is the one door through which notebooks and graded tests reach
the functions a student writes. ``LABKIT_SUBMISSION`` picks the source:

- unset or ``exercises`` → ``exercises/<topic>.py`` (the student's own file);
- ``solutions`` → ``solutions/<topic>.py`` (the reference, instructors only);
- a directory → ``<dir>/<topic>.py`` (a submission being graded), loaded under
  a module name of its own so that it never shadows ``exercises``.

A module is re-executed when its file changed since it was loaded, so a
notebook sees an edit as soon as the cell that calls :func:`exercise` is rerun.
Exercise files should reach other topics through :func:`exercise` too
(``exercise("warmup").panda_fk``), not through ``import exercises.warmup``, so
that a submission uses its own functions everywhere.

Inside IPython a stub's ``NotImplementedError`` is shown as one line
("warmup.panda_fk is not implemented yet: implement it in exercises/warmup.py")
instead of a traceback.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
import traceback
import types
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "ENV_VAR",
    "ROOT",
    "GraderInterrupt",
    "SubmissionError",
    "exercise",
    "not_implemented_line",
    "submission_file",
    "topics",
]

#: the repository (or student bundle) root: the folder that holds ``labkit/``
ROOT = Path(__file__).resolve().parent.parent
ENV_VAR = "LABKIT_SUBMISSION"
_PACKAGES = ("exercises", "solutions")


class SubmissionError(ImportError):
    """A submission could not be loaded; the message says why, for a student to read."""


class GraderInterrupt(BaseException):
    """Raised by the grader into running student code (e.g. a time limit); never wrapped."""


@dataclass
class _Loaded:
    module: types.ModuleType
    digest: str


@dataclass(frozen=True)
class _FileInfo:
    topic: str
    display: str


#: when set, :func:`exercise` returns ``_resolver(topic)``: while grading, the grader's proxies
#: of a student worker (:mod:`labkit.grading.isolation`); inside the worker, its own modules
_resolver: Callable[[str], types.ModuleType] | None = None
_cache: dict[Path, _Loaded] = {}
#: file → (digest, message) of an import the grader interrupted: the same file fails fast next time
_interrupted: dict[Path, tuple[str, str]] = {}
#: resolved path of every file loaded through :func:`exercise` → topic and display name
_files: dict[Path, _FileInfo] = {}


def topics(root: Path = ROOT) -> list[str]:
    """The lab's topics: the modules in ``solutions/`` and ``exercises/`` (sorted)."""
    found = set()
    for package in _PACKAGES:
        folder = root / package
        if folder.is_dir():
            found.update(p.stem for p in folder.glob("*.py") if not p.stem.startswith("_"))
    return sorted(found)


def exercise(topic: str) -> types.ModuleType:
    """The module that implements ``topic`` for this run (see the module docstring).

    Raises ``ValueError`` for an unknown topic and :class:`SubmissionError`
    when the file is missing or cannot be imported (syntax error, failing
    import, an exception at import time).
    """
    if _resolver is not None:  # the grader's proxies, or the student worker's own modules
        return _resolver(topic)
    valid = topics()
    if topic not in valid:
        raise ValueError(
            f"unknown topic {topic!r}; valid topics: {', '.join(valid) or 'none found'}"
        )
    source = os.environ.get(ENV_VAR, "").strip() or "exercises"
    if source in _PACKAGES:
        path = ROOT / source / f"{topic}.py"
        name, display = f"{source}.{topic}", f"{source}/{topic}.py"
        if not path.is_file():
            raise SubmissionError(f"there is no {display} in {ROOT}")
        _ensure_package(source)
    else:
        folder = Path(source).expanduser().resolve()
        if not folder.is_dir():
            raise SubmissionError(f"{ENV_VAR}={source}: no such directory")
        path = folder / f"{topic}.py"
        display = f"{topic}.py"
        if not path.is_file():
            raise SubmissionError(f"the submission has no {display} (looked in {folder})")
        tag = hashlib.sha1(str(folder).encode()).hexdigest()[:10]
        name = f"_labkit_submission_{tag}_{topic}"
    return _load(name, path.resolve(), topic, display)


def submission_file(path: str | os.PathLike) -> tuple[str, str] | None:
    """``(topic, display name)`` if ``path`` is a file loaded by :func:`exercise` or in ``exercises/``."""
    resolved = Path(path).resolve()
    info = _files.get(resolved)
    if info is not None:
        return info.topic, info.display
    if resolved.parent == ROOT / "exercises" and resolved.suffix == ".py":
        return resolved.stem, f"exercises/{resolved.name}"
    return None


def _ensure_package(package: str) -> None:
    """Make ``exercises`` / ``solutions`` importable from ``ROOT`` whatever the working directory."""
    init = ROOT / package / "__init__.py"
    module = sys.modules.get(package)
    if module is not None:
        if getattr(module, "__file__", None) and Path(module.__file__).resolve() == init:
            return
        raise SubmissionError(
            f"another module named {package!r} ({getattr(module, '__file__', '?')}) hides {ROOT / package}"
        )
    if not init.is_file():
        raise SubmissionError(f"{ROOT / package} has no __init__.py")
    spec = importlib.util.spec_from_file_location(
        package, init, submodule_search_locations=[str(init.parent)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[package] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[package]
        raise


def _load(name: str, path: Path, topic: str, display: str) -> types.ModuleType:
    try:
        source = path.read_bytes()
    except OSError as error:
        raise SubmissionError(f"cannot read {display}: {error}") from error
    digest = hashlib.sha256(source).hexdigest()
    if path in _interrupted and _interrupted[path][0] == digest:
        raise SubmissionError(_interrupted[path][1])
    cached = _cache.get(path)
    if cached is not None and cached.digest == digest and sys.modules.get(name) is cached.module:
        return cached.module
    _files[path] = _FileInfo(topic, display)
    # Reuse the module object on reload so that references a notebook holds see the edit.
    module = cached.module if cached is not None and cached.module.__name__ == name else None
    if module is None:
        module = sys.modules.get(name)
    spec = importlib.util.spec_from_file_location(name, path)
    if module is None:
        module = importlib.util.module_from_spec(spec)
    else:
        module.__spec__, module.__loader__ = spec, spec.loader
    sys.modules[name] = module
    if "." in name:
        setattr(sys.modules[name.rpartition(".")[0]], name.rpartition(".")[2], module)
    if cached is not None:  # until this load succeeds, the cached module counts as stale
        _cache[path] = _Loaded(cached.module, "")
    try:
        code = compile(source, str(path), "exec", dont_inherit=True)
    except SyntaxError as error:
        sys.modules.pop(name, None)
        line = (error.text or "").rstrip()
        where = f"{display}, line {error.lineno}"
        detail = f"\n    {line.strip()}" if line else ""
        raise SubmissionError(f"syntax error in {where}: {error.msg}{detail}") from None
    try:
        exec(code, module.__dict__)
    except BaseException as error:
        sys.modules.pop(name, None)
        if isinstance(error, GraderInterrupt):
            _interrupted[path] = (digest, f"importing {display} did not finish: {error}")
            raise
        if not isinstance(error, Exception | SystemExit):
            raise  # KeyboardInterrupt: not the import's fault
        line = _last_line_in(error, path)
        where = f"{display}, line {line}" if line else display
        what = (
            "called sys.exit()" if isinstance(error, SystemExit) else f"raised {_describe(error)}"
        )
        raise SubmissionError(f"importing {display} failed: it {what} ({where})") from error
    _cache[path] = _Loaded(module, digest)
    return module


def _describe(error: BaseException) -> str:
    message = str(error)
    return f"{type(error).__name__}: {message}" if message else type(error).__name__


def _last_line_in(error: BaseException, path: Path) -> int | None:
    line = None
    for frame in traceback.extract_tb(error.__traceback__):
        if Path(frame.filename).resolve() == path:
            line = frame.lineno
    return line


# ---------------------------------------------------------------- IPython
_STUB_MESSAGE = re.compile(
    r"^implement (?P<func>\S+) in (?P<file>\S+?)(?: \(hint: (?P<hint>.*)\))?$", re.S
)


def not_implemented_line(error: NotImplementedError) -> str | None:
    """The one-line message for a stub's ``NotImplementedError``, or None if it is not a stub's."""
    last = None
    for frame in traceback.extract_tb(error.__traceback__):
        info = submission_file(frame.filename)
        if info is not None:
            last = (info, frame.name)
    if last is None:
        return None
    (topic, display), func = last
    match = _STUB_MESSAGE.match(str(error))
    if match is None:
        detail = str(error) or f"implement it in {display}"
        return f"{topic}.{func} is not implemented yet: {detail}"
    hint = f" (hint: {match['hint']})" if match["hint"] else ""
    return f"{topic}.{match['func']} is not implemented yet: implement it in {match['file']}{hint}"


def _ipython_handler(shell, etype, value, tb, tb_offset=None) -> None:
    """IPython custom exception handler: one line for a stub, the usual traceback otherwise.

    IPython ignores what the handler returns, so it shows the exception itself.
    """
    line = not_implemented_line(value) if isinstance(value, NotImplementedError) else None
    if line is None:
        shell.showtraceback((etype, value, tb), tb_offset=tb_offset)
    else:
        shell._showtraceback(etype, value, [line])


def _install_ipython_handler() -> None:
    """Register the short ``NotImplementedError`` display once per IPython shell."""
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return
    try:
        shell = ipython.get_ipython()
    except Exception:
        return
    if shell is None or getattr(shell, "_labkit_handler", False):
        return
    if getattr(shell, "custom_exceptions", ()):  # somebody else's handler: leave it alone
        return
    shell.set_custom_exc((NotImplementedError,), _ipython_handler)
    shell._labkit_handler = True


_install_ipython_handler()
