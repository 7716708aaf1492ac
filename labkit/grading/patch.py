"""Submissions made from the reference with a few functions replaced (fixtures, mutants).

A *patch* is a Python file whose top-level functions and classes replace the
ones of the same name in the reference; its other top-level statements
(imports, code that runs at import) are appended at the end, and its module
docstring is dropped. The result is a self-contained submission that stays in
step with the reference, which matters because a student worker cannot
import ``solutions``::

    python -m labkit.grading.patch solutions/warmup.py tests/fixtures/submissions/nan/warmup.py OUT/warmup.py
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

__all__ = ["apply_patch", "main"]

_MARK = "# ---- patched in (labkit.grading.patch) ----"


def _span(node: ast.stmt) -> tuple[int, int]:
    """First and last line (1-based) of a statement, decorators included."""
    first = min([node.lineno, *(d.lineno for d in getattr(node, "decorator_list", []))])
    return first, node.end_lineno


def apply_patch(reference: str, patch: str, filename: str = "<patch>") -> str:
    """``reference`` with the definitions of ``patch`` swapped in (see the module docstring)."""
    ref_tree, patch_tree = ast.parse(reference), ast.parse(patch, filename)
    ref_lines, patch_lines = reference.splitlines(keepends=True), patch.splitlines(keepends=True)
    definitions = {
        node.name: node
        for node in ref_tree.body
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
    }
    replace: list[tuple[int, int, str]] = []
    extra: list[str] = []
    body = patch_tree.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]  # the patch's docstring
    for node in body:
        first, last = _span(node)
        text = "".join(patch_lines[first - 1 : last])
        name = getattr(node, "name", None)
        if name in definitions:
            start, end = _span(definitions[name])
            replace.append((start, end, text))
        else:
            extra.append(text)
    lines = list(ref_lines)
    for start, end, text in sorted(replace, reverse=True):
        lines[start - 1 : end] = [text if text.endswith("\n") else text + "\n"]
    out = "".join(lines)
    if extra:
        out = (
            out.rstrip("\n") + f"\n\n\n{_MARK}\n" + "\n".join(t.rstrip("\n") + "\n" for t in extra)
        )
    compile(out, filename, "exec", dont_inherit=True)
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m labkit.grading.patch REFERENCE PATCH OUT``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 3:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    reference, patch, out = map(Path, args)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(apply_patch(reference.read_text(), patch.read_text(), str(patch)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
