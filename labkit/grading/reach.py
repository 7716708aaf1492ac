"""Which graded tests a change to a submission can change: read from the sources, never run.

A wrong-answer fixture (:mod:`labkit.grading.wrong_answers`) replaces a few functions of
the reference. A graded test whose code never names one of them — directly, or through a
function of the submission that names one, or through a helper or fixture of its test
module — runs the very same code as on the reference, so it gets the reference's verdict,
which is a pass. Grading a fixture on the tests it can reach is then the same as grading it
on all of them, at a fraction of the cost.

The two halves, both on the abstract syntax tree:

* :func:`affected` — the submission's top-level names whose definition differs between the
  reference and the patched module (``ast.dump`` of the binding statement, per name for an
  import), closed under "refers to": a function that names an affected name is affected,
  in the old module or in the new one. A top-level statement that binds no name (code run
  at import) and differs makes every name affected.
* :func:`reach` — for each test of a graded module, every identifier, attribute name,
  keyword-argument name and string constant in the test, its decorators and what it
  reaches of its module (helpers, constants, fixtures named by its parameters, autouse
  fixtures), transitively. A string constant counts because the grading helpers name a
  function by a string (``untouched(module, "rl", "ars_step", ...)``); a keyword because
  :func:`~labkit.grading.checks.graded_with` names one by a keyword. ``getattr(module, name)``
  counts the same way: the string is among the words where the caller gives it. A call
  that hands the submission module itself to code outside the test module, other than
  those helpers, makes the test reach everything.

Both err on the side of more: a name that merely appears is reached. What they cannot see
is a call by a name computed at run time; the suite guards that in two ways: every test a
fixture expects to fail must be reached (:func:`select`), and the slow tier grades every
fixture on every test (``tests/test_wrong_answers.py``).
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Iterable, Mapping

__all__ = ["EVERYTHING", "affected", "graded_reach", "reach", "select"]

#: what :func:`reach` gives a test that hands the submission module to other code
EVERYTHING = frozenset({"*"})
#: the grading helpers that take the submission module and name its functions in the call
_NAMING_HELPERS = frozenset({"getattr", "graded_with", "untouched"})


# ------------------------------------------------------------------ the submission side
def _bindings(tree: ast.Module) -> tuple[dict[str, str], dict[str, ast.AST], list[str]]:
    """For each top-level name: the dump of its (last) binding and the node that binds it;
    and the dumps of the statements that bind nothing."""
    dumps: dict[str, str] = {}
    nodes: dict[str, ast.AST] = {}
    loose: list[str] = []
    for node in tree.body:
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            continue  # a docstring
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            dumps[node.name], nodes[node.name] = ast.dump(node), node
        elif isinstance(node, ast.Import | ast.ImportFrom):
            module = getattr(node, "module", None)
            for alias in node.names:
                name = (alias.asname or alias.name).partition(".")[0]
                dumps[name] = repr((module, node.__class__.__name__, alias.name, alias.asname))
                nodes[name] = node
        elif isinstance(node, ast.Assign | ast.AnnAssign | ast.AugAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names = [n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)]
            for name in names:
                dumps[name], nodes[name] = ast.dump(node), node
            if not names:
                loose.append(ast.dump(node))
        else:
            loose.append(ast.dump(node))
    return dumps, nodes, loose


def _names_in(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


@functools.lru_cache(maxsize=32)
def _facts(source: str) -> tuple[dict[str, str], dict[str, frozenset[str]], tuple[str, ...]]:
    """Of a module's source: the dump of each top-level binding, the names each function or
    class refers to, and the dumps of the statements that bind nothing (sorted). Cached: the
    suite compares one reference with each of its fixtures (a reference took 50 ms)."""
    dumps, nodes, loose = _bindings(ast.parse(source))
    refers = {
        name: frozenset(_names_in(node))
        for name, node in nodes.items()
        if not isinstance(node, ast.Import | ast.ImportFrom)
    }
    return dumps, refers, tuple(sorted(loose))


def affected(reference: str, patched: str) -> frozenset[str]:
    """The top-level names of ``patched`` (a module's source) whose behaviour may differ from
    ``reference``'s: the names whose binding differs, and every function or class that
    refers to one of them, transitively; :data:`EVERYTHING` when code run at import differs."""
    old_dumps, old_refers, old_loose = _facts(reference)
    new_dumps, new_refers, new_loose = _facts(patched)
    if old_loose != new_loose:
        return EVERYTHING
    changed = {
        n for n in old_dumps.keys() | new_dumps.keys() if old_dumps.get(n) != new_dumps.get(n)
    }
    refers: dict[str, set[str]] = {}
    for table in (old_refers, new_refers):
        for name, names in table.items():
            refers.setdefault(name, set()).update(names)
    grown = True
    while grown:
        grown = False
        for name, names in refers.items():
            if name not in changed and names & changed:
                changed.add(name)
                grown = True
    return frozenset(changed)


# ------------------------------------------------------------------ the test side
def _is_fixture(node: ast.AST) -> tuple[bool, bool]:
    """(is a pytest fixture, is autouse) for a function definition."""
    if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
        return False, False
    for decorator in node.decorator_list:
        target = decorator.func if isinstance(decorator, ast.Call) else decorator
        if isinstance(target, ast.Attribute) and target.attr == "fixture":
            autouse = isinstance(decorator, ast.Call) and any(
                k.arg == "autouse" and isinstance(k.value, ast.Constant) and k.value.value
                for k in decorator.keywords
            )
            return True, autouse
    return False, False


def _callee(call: ast.Call) -> str | None:
    func = call.func
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return None


def _str_key(node: ast.AST) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def _module_names(tree: ast.Module):
    """The statements binding each top-level name, the autouse fixtures, and the *tables*:
    module-level dicts keyed by string constants (``CHECKS = {"steer": ...}``, and entries
    added as ``CHECKS["rrt"] = ...``), entry by entry."""
    top: dict[str, list[ast.AST]] = {}
    tables: dict[str, dict[str, list[ast.AST]]] = {}
    autouse: list[ast.AST] = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            top.setdefault(node.name, []).append(node)
            if _is_fixture(node)[1]:
                autouse.append(node)
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                base = target.value if isinstance(target, ast.Subscript) else None
                if isinstance(target, ast.Name):
                    top.setdefault(target.id, []).append(node)
                    value = node.value
                    if isinstance(value, ast.Dict) and all(_str_key(k) for k in value.keys):
                        tables[target.id] = {
                            _str_key(k): [v] for k, v in zip(value.keys, value.values, strict=True)
                        }
                elif isinstance(base, ast.Name) and base.id in tables and _str_key(target.slice):
                    top[base.id].append(node)
                    tables[base.id].setdefault(_str_key(target.slice), []).append(node)
                else:
                    for name in ast.walk(target):
                        if isinstance(name, ast.Name):
                            top.setdefault(name.id, []).append(node)
    return top, tables, autouse


def reach(test_source: str, module_fixtures: Iterable[str]) -> dict[str, frozenset[str]]:
    """For each test function of ``test_source`` (a graded test module), the words its code
    holds (identifiers, attribute and keyword names, string constants) over everything of
    its module it reaches; :data:`EVERYTHING` for a test that hands the submission module
    (a fixture among ``module_fixtures``, or a helper's parameter it was given to) to code
    outside its module other than the grading helpers that name the function they call.

    A table (a module-level dict keyed by strings) that reached code only indexes
    (``CHECKS[name]``) reaches the entries whose key is among the words, the key being a
    name the code holds; any other use of the table (a loop over it, ``.items()``, passing
    it on) reaches all of it."""
    top, tables, autouse = _module_names(ast.parse(test_source))
    fixtures = set(module_fixtures)

    def words_of(node: ast.AST) -> tuple[set[str], set[str], set[str], bool]:
        """(words, names used plainly, tables only indexed here, hands the module over)"""
        words: set[str] = set()
        indexed: set[int] = set()
        tables_indexed: set[str] = set()
        hands_over = False
        carriers = set(fixtures)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            carriers |= {a.arg for a in node.args.args} & (fixtures | {"module"})
        names: list[ast.Name] = []
        for sub in ast.walk(node):
            if isinstance(sub, ast.Name):
                words.add(sub.id)
                names.append(sub)
            elif isinstance(sub, ast.Attribute):
                words.add(sub.attr)
            elif isinstance(sub, ast.keyword) and sub.arg:
                words.add(sub.arg)
            elif isinstance(sub, ast.arg):
                words.add(sub.arg)
            elif isinstance(sub, ast.Constant) and isinstance(sub.value, str):
                words.add(sub.value)
            if isinstance(sub, ast.Subscript) and isinstance(sub.value, ast.Name):
                if sub.value.id in tables:
                    indexed.add(id(sub.value))
                    tables_indexed.add(sub.value.id)
            if isinstance(sub, ast.Call):
                callee = _callee(sub)
                given = [a for a in sub.args if isinstance(a, ast.Name) and a.id in carriers]
                func = sub.func
                in_module = callee in top or (  # an entry of a table is the module's code
                    isinstance(func, ast.Subscript)
                    and isinstance(func.value, ast.Name)
                    and func.value.id in tables
                )
                if given and not in_module and callee not in _NAMING_HELPERS:
                    hands_over = True
        plain = {n.id for n in names if id(n) not in indexed}
        return words, plain, tables_indexed, hands_over

    result: dict[str, frozenset[str]] = {}
    for name, nodes in top.items():
        node = nodes[0]
        if not (name.startswith("test_") and isinstance(node, ast.FunctionDef)):
            continue
        seen: set[int] = set()
        words: set[str] = set()
        indexed: set[str] = set()
        queue = [node, *autouse]
        everything = False
        while queue:
            while queue:
                current = queue.pop()
                if id(current) in seen:
                    continue
                seen.add(id(current))
                found, plain, tables_indexed, hands_over = words_of(current)
                everything |= hands_over
                words |= found
                indexed |= tables_indexed
                queue.extend(n for w in plain for n in top.get(w, ()) if id(n) not in seen)
            queue = [
                n
                for table in indexed
                for key, entries in tables[table].items()
                if key in words
                for n in entries
                if id(n) not in seen
            ]
        result[name] = EVERYTHING if everything else frozenset(words)
    return result


def graded_reach(test_source: str) -> dict[str, frozenset[str]]:
    """:func:`reach` of a graded test module, its submission fixtures being the fixtures
    that return ``labkit.exercise(...)``."""
    fixtures = [
        node.name
        for node in ast.parse(test_source).body
        if _is_fixture(node)[0]
        and any(_callee(c) == "exercise" for c in ast.walk(node) if isinstance(c, ast.Call))
    ]
    return reach(test_source, fixtures)


def select(
    tests: Iterable[str], reached: Mapping[str, frozenset[str]], changed: frozenset[str]
) -> list[str]:
    """The names of ``tests`` (with or without ``[parameters]``) whose reach meets ``changed``:
    all of them when either is :data:`EVERYTHING`, or for a test :func:`reach` has no entry
    for."""
    picked = []
    for test in tests:
        words = reached.get(test.partition("[")[0], EVERYTHING)
        if "*" in changed or "*" in words or words & changed:
            picked.append(test)
    return picked
