"""Hidden tests and what only they use, stripped from the student bundle.

A test is hidden when it carries ``@pytest.mark.visibility(...)`` with anything
but ``"visible"``; so is a ``pytest.param`` case marked that way. With the
tests go the module-level data, helpers, fixtures and imported names that only
they use, so that no hidden problem ships with the visible tests.
"""

from __future__ import annotations

import ast
import re

__all__ = ["strip_hidden_tests"]


def _visibility_of(decorators: list[ast.expr]) -> str | None:
    for decorator in decorators:
        if (
            isinstance(decorator, ast.Call)
            and isinstance(decorator.func, ast.Attribute)
            and decorator.func.attr == "visibility"
            and decorator.args
            and isinstance(decorator.args[0], ast.Constant)
        ):
            return str(decorator.args[0].value)
    return None


def _is_hidden_param(node: ast.AST) -> bool:
    """Whether ``node`` is ``pytest.param(..., marks=<a non-visible visibility mark>)``."""
    if not (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute | ast.Name)
        and getattr(node.func, "attr", getattr(node.func, "id", None)) == "param"
    ):
        return False
    for keyword in node.keywords:
        if keyword.arg == "marks":
            marks = keyword.value
            values = marks.elts if isinstance(marks, ast.List | ast.Tuple) else [marks]
            if _visibility_of(values) not in (None, "visible"):
                return True
    return False


def _drop_hidden_params(source: str, filename: str) -> tuple[str, int]:
    """``source`` without the ``pytest.param`` cases marked hidden; how many were dropped."""
    tree = ast.parse(source, filename)
    lines = source.splitlines(keepends=True)
    offsets = [0]
    for line in lines:
        offsets.append(offsets[-1] + len(line))

    def at(lineno: int, col: int) -> int:
        return offsets[lineno - 1] + len(lines[lineno - 1].encode()[:col].decode())

    spans = []
    for node in ast.walk(tree):
        if isinstance(node, ast.List | ast.Tuple):
            for index, element in enumerate(node.elts):
                if _is_hidden_param(element):
                    begin = at(element.lineno, element.col_offset)
                    if index + 1 < len(node.elts):
                        following = node.elts[index + 1]
                        finish = at(following.lineno, following.col_offset)
                    else:
                        finish = at(element.end_lineno, element.end_col_offset)
                        rest = source[finish:]
                        finish += len(rest) - len(rest.lstrip(" \t,"))
                    spans.append((begin, finish))
    for begin, finish in sorted(spans, reverse=True):
        source = source[:begin] + source[finish:]
    return source, len(spans)


def _defined(node: ast.stmt) -> list[str]:
    """The module-level names a statement defines (empty for anything else)."""
    if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
        return [node.name]
    if isinstance(node, ast.Assign):
        return [n.id for t in node.targets for n in ast.walk(t) if isinstance(n, ast.Name)]
    if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
        return [node.target.id]
    if isinstance(node, ast.Import | ast.ImportFrom):
        return [(a.asname or a.name).partition(".")[0] for a in node.names]
    return []


def _used(node: ast.AST) -> set[str]:
    """The names ``node`` reads, and the fixtures its functions ask for by parameter name."""
    names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
    for function in ast.walk(node):
        if isinstance(function, ast.FunctionDef | ast.AsyncFunctionDef):
            names.update(a.arg for a in (*function.args.args, *function.args.kwonlyargs))
    for constant in ast.walk(node):  # @pytest.mark.usefixtures("name"), getfixturevalue("name")
        if isinstance(constant, ast.Constant) and isinstance(constant.value, str):
            if constant.value.isidentifier():
                names.add(constant.value)
    return names


def _always_kept(node: ast.stmt, names: list[str]) -> bool:
    if any(n.startswith(("__", "test_", "Test")) or n == "pytestmark" for n in names):
        return True
    return "autouse" in ast.dump(node) if isinstance(node, ast.FunctionDef) else False


def strip_hidden_tests(source: str, filename: str = "<test>") -> tuple[str | None, list[str]]:
    """``source`` without its non-visible tests and what only they use; the names dropped.

    A test (function or class) is dropped when it carries
    ``@pytest.mark.visibility(...)`` with anything but ``"visible"``, and so is a
    ``pytest.param(..., marks=...visibility("hidden"))`` case of a parametrised
    test; the whole file is dropped (``None``) when a module-level ``pytestmark``
    does. Then every module-level definition, assignment and imported name that
    only the dropped tests used (directly or through other such names) goes
    too, so that no hidden problem, data or helper ships with the visible tests.
    """
    source, params = _drop_hidden_params(source, filename)
    tree = ast.parse(source, filename)
    dropped: list[str] = [f"<{params} hidden parameter cases>"] if params else []
    hidden: list[ast.stmt] = []
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "pytestmark" for t in node.targets
        ):
            values = (
                node.value.elts if isinstance(node.value, ast.List | ast.Tuple) else [node.value]
            )
            if _visibility_of(values) not in (None, "visible"):
                return None, ["<module>"]
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            if _visibility_of(node.decorator_list) not in (None, "visible"):
                hidden.append(node)
    removed = {id(n) for n in hidden}
    hidden_uses = set().union(*(_used(n) for n in hidden)) if hidden else set()
    partial: dict[int, list[ast.alias]] = {}  # imports that lose some of their names
    while True:
        kept = [n for n in tree.body if id(n) not in removed]
        uses: dict[str, int] = {}
        for node in kept:
            own = set(_defined(node))
            for name in _used(node) - own:
                uses[name] = uses.get(name, 0) + 1
        changed = False
        for node in kept:
            names = _defined(node)
            if not names or _always_kept(node, names):
                continue
            only_hidden = [n for n in names if n in hidden_uses and n not in uses]
            if not only_hidden:
                continue
            if isinstance(node, ast.Import | ast.ImportFrom) and len(only_hidden) < len(names):
                keep = [
                    a
                    for a in node.names
                    if (a.asname or a.name).partition(".")[0] in uses
                    or (a.asname or a.name).partition(".")[0] not in hidden_uses
                ]
                if len(keep) < len(partial.get(id(node), node.names)):
                    partial[id(node)] = keep
                    dropped += [n for n in only_hidden if n not in dropped]
                continue
            if len(only_hidden) == len(names):
                removed.add(id(node))
                hidden_uses |= _used(node)
                dropped += names
                changed = True
        if not changed:
            break
    lines = source.splitlines(keepends=True)
    edits = []
    for node in tree.body:
        first = min([node.lineno, *(d.lineno for d in getattr(node, "decorator_list", []))])
        if id(node) in removed:
            while first > 1 and lines[first - 2].lstrip().startswith("#"):
                first -= 1  # the comment that describes it goes with it
            edits.append((first, node.end_lineno, ""))
        elif id(node) in partial:
            copy = (
                ast.ImportFrom(node.module, partial[id(node)], node.level)
                if isinstance(node, ast.ImportFrom)
                else ast.Import(partial[id(node)])
            )
            edits.append((first, node.end_lineno, ast.unparse(copy) + "\n"))
    for first, last, text in sorted(edits, reverse=True):
        lines[first - 1 : last] = [text] if text else []
    names = list(dict.fromkeys([n.name for n in hidden] + dropped))
    return re.sub(r"\n{4,}", "\n\n\n", "".join(lines)), names
