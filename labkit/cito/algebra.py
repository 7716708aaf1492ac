"""Vector algebra that works on numpy arrays and CasADi symbols alike.

The SRB dynamics are written once and evaluated two ways: with numbers (to simulate, to check
a plan) and with CasADi symbols (to build the optimisation problem IPOPT solves). These few
functions pick numpy or CasADi from their arguments, so that code written with them serves
both: :func:`cross`, :func:`solve`, :func:`concat`, :func:`column` and :func:`dot`.

CasADi expressions also cross the grader's process boundary: importing this module teaches
``pickle`` to send a ``casadi.SX`` as its serialised string (so that symbols reach a worker
process) and registers ``SX`` as a return type (so that the expression a student's function
builds comes back); :func:`evaluate` gives its value at numbers, matching its symbols by name.
"""

from __future__ import annotations

import copyreg
import re

import casadi
import numpy as np

from labkit.returns import register_return_type

__all__ = ["column", "concat", "cross", "dot", "evaluate", "is_symbolic", "solve"]


def _sx_from_text(text):
    if not isinstance(text, str):
        raise TypeError("a CasADi SX travels as its serialised text")
    return casadi.SX.deserialize(text)


copyreg.pickle(casadi.SX, lambda sx: (_sx_from_text, (sx.serialize(),)))
register_return_type(casadi.SX, "casadi_sx", lambda sx: (sx.serialize(),), _sx_from_text)

_NAME = re.compile(r"^(?P<base>[A-Za-z_]\w*?)(?:_(?P<index>\d+))?$")


def evaluate(expression, values: dict) -> np.ndarray:
    """The value of the CasADi ``expression`` with its symbols replaced by ``values``: a dict
    from a vector symbol's name (``"x"`` for ``SX.sym("x", n)``, whose entries are named
    ``x_0`` … ``x_{n−1}``) to its numbers. Symbols are matched by name, so an expression that
    went through serialisation (other symbol objects, same names) evaluates the same."""
    if not isinstance(expression, casadi.SX):
        raise TypeError(f"expression must be a casadi.SX, got {type(expression).__name__}")
    symbols = casadi.symvar(expression)
    numbers = []
    for symbol in symbols:
        match = _NAME.match(symbol.name())
        base = match["base"] if match else symbol.name()
        if base not in values:
            raise ValueError(
                f"the expression depends on the symbol {symbol.name()!r}, which values lacks; "
                f"given: {', '.join(values)}"
            )
        vector = np.asarray(values[base], dtype=float).reshape(-1)
        index = int(match["index"]) if match and match["index"] is not None else 0
        numbers.append(float(vector[index]))
    function = casadi.Function("evaluate", symbols, [expression])
    result = np.array(function(*numbers))
    return result[:, 0] if result.shape[1] == 1 else result


def is_symbolic(*values) -> bool:
    """Whether any of ``values`` is a CasADi object (SX, MX, DM)."""
    return any(type(v).__module__.startswith("casadi") for v in values)


def column(value):
    """``value`` as a column vector: a numpy (n,) array stays (n,), a CasADi matrix (n, 1)."""
    if is_symbolic(value):
        return casadi.vec(value)
    return np.asarray(value, dtype=float).reshape(-1)


def cross(a, b):
    """The cross product a × b of two 3-vectors."""
    if is_symbolic(a, b):
        return casadi.cross(casadi.vec(a), casadi.vec(b))
    return np.cross(np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def dot(a, b):
    """The matrix product a b (a matrix times a vector or a matrix)."""
    if is_symbolic(a, b):
        return casadi.mtimes(a, b)
    return np.asarray(a, dtype=float) @ np.asarray(b, dtype=float)


def solve(a, b):
    """x with a x = b (a square, b a vector)."""
    if is_symbolic(a, b):
        return casadi.solve(a, b)
    return np.linalg.solve(np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def concat(*parts):
    """The vectors ``parts`` one after the other, as one vector."""
    if is_symbolic(*parts):
        return casadi.vertcat(*[casadi.vec(p) for p in parts])
    return np.concatenate([np.asarray(p, dtype=float).reshape(-1) for p in parts])
