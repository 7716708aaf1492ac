"""The interface of an exercise, read from its source: functions and their parameters.

The functions of ``exercises/<topic>.py`` (or ``solutions/<topic>.py``), read
with ``ast`` and never imported, are what a submission must define; the
student worker reports a submission's parameters as data (``[name, kind,
has_default]`` per parameter, as ``inspect.Parameter`` names the kinds) and
:func:`signature_problem` says when they cannot stand in for the expected ones.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

from labkit.submission import ROOT

__all__ = ["expected_interface", "format_parameters", "signature_problem"]


def _ast_parameters(node: ast.FunctionDef | ast.AsyncFunctionDef) -> list[list]:
    args = node.args
    positional = [*args.posonlyargs, *args.args]
    first_default = len(positional) - len(args.defaults)
    out = [
        [
            a.arg,
            "POSITIONAL_ONLY" if i < len(args.posonlyargs) else "POSITIONAL_OR_KEYWORD",
            i >= first_default,
        ]
        for i, a in enumerate(positional)
    ]
    if args.vararg:
        out.append([args.vararg.arg, "VAR_POSITIONAL", False])
    out += [
        [a.arg, "KEYWORD_ONLY", d is not None]
        for a, d in zip(args.kwonlyargs, args.kw_defaults, strict=True)
    ]
    if args.kwarg:
        out.append([args.kwarg.arg, "VAR_KEYWORD", False])
    return out


@functools.lru_cache(maxsize=64)
def _interface_of(path: str, mtime: int) -> dict[str, list[list]]:
    tree = ast.parse(Path(path).read_text(), path)
    return {
        node.name: _ast_parameters(node)
        for node in tree.body
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        and not node.name.startswith("_")
    }


def expected_interface(topic: str, root: Path = ROOT) -> dict[str, list[list]]:
    """The public functions of the exercise and their parameters, from its source (not imported)."""
    for folder in ("exercises", "solutions"):
        path = root / folder / f"{topic}.py"
        if path.is_file():
            return _interface_of(str(path), path.stat().st_mtime_ns)
    return {}


def format_parameters(parameters: list[list]) -> str:
    parts, star = [], False
    for name, kind, default in parameters:
        if kind == "KEYWORD_ONLY" and not star:
            parts.append("*")
            star = True
        prefix = {"VAR_POSITIONAL": "*", "VAR_KEYWORD": "**"}.get(kind, "")
        star = star or kind == "VAR_POSITIONAL"
        parts.append(f"{prefix}{name}{'=…' if default else ''}")
    return ", ".join(parts)


def signature_problem(name: str, expected: list[list] | None, got: list[list] | None) -> str | None:
    """Why ``got`` cannot stand in for ``expected`` (None if it can)."""
    if expected is None or got is None or got == expected:
        return None
    head = got[: len(expected)]
    compatible = (
        len(got) >= len(expected)
        and all(g[:2] == e[:2] and (g[2] or not e[2]) for g, e in zip(head, expected, strict=True))
        and all(g[2] or g[1] in ("VAR_POSITIONAL", "VAR_KEYWORD") for g in got[len(expected) :])
    )
    if compatible:
        return None
    return (
        f"{name} has the wrong signature: expected {name}({format_parameters(expected)}), "
        f"found {name}({format_parameters(got)}); keep the parameters of the exercise file"
    )
