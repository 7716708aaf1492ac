"""CasADi from numpy: a Function evaluated on numpy buffers (:class:`_Buffered`), the
CasADi sparsity of a list of entries (:func:`_pattern`) and a scipy sparse matrix as a
``DM`` (:func:`_to_casadi`), for :mod:`labkit.trajopt.program` and its solvers.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

__all__ = ["_Buffered", "_pattern", "_to_casadi"]


class _Buffered:
    """A CasADi Function evaluated on numpy arrays through ``Function.buffer`` (no DM):
    ``call(*arrays)`` returns each output as a numpy matrix of its shape. Inputs are
    given as the transposes of the Function's (rows of a (T, 7) array are the columns
    of a (7, T) input: the same memory, column-major). Why: converting the outputs of a
    DM call to numpy went element by element through Python, 0.24 of 0.54 s of the
    Jacobian and Hessian evaluations (table_clutter, measured)."""

    def __init__(self, function: ca.Function):
        if not all(function.sparsity_out(i).is_dense() for i in range(function.n_out())):
            args = [ca.MX.sym(f"x{i}", function.sparsity_in(i)) for i in range(function.n_in())]
            dense = [ca.densify(out) for out in function.call(args)]
            function = ca.Function(function.name(), args, dense)
        self.function = function
        self.shapes = [function.size_out(i) for i in range(function.n_out())]
        self._buffer, self._evaluate = function.buffer()

    def __call__(self, *arrays) -> list[np.ndarray]:
        keep = [np.ascontiguousarray(a, dtype=float) for a in arrays]
        for i, a in enumerate(keep):
            self._buffer.set_arg(i, memoryview(a))
        outputs = [np.empty(r * c) for r, c in self.shapes]
        for i, out in enumerate(outputs):
            self._buffer.set_res(i, memoryview(out))
        self._evaluate()
        return [out.reshape((c, r)).T for out, (r, c) in zip(outputs, self.shapes, strict=True)]


def _pattern(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
    """The CasADi sparsity of the entries (rows, cols) (duplicates summed) and, for each
    entry, its nonzero's index in that sparsity (column-major, as CasADi stores them)."""
    key = cols.astype(np.int64) * shape[0] + rows
    unique, where = np.unique(key, return_inverse=True)
    colind = np.searchsorted(unique // shape[0], np.arange(shape[1] + 1))
    sparsity = ca.Sparsity(
        shape[0], shape[1], colind.astype(np.int64).tolist(), (unique % shape[0]).tolist()
    )
    return sparsity, where, len(unique)


def _to_casadi(matrix: sp.spmatrix) -> ca.DM:
    """A scipy sparse ``matrix`` as a CasADi ``DM`` of the same sparsity."""
    csc = sp.csc_matrix(matrix)
    csc.sort_indices()
    sparsity = ca.Sparsity(
        csc.shape[0], csc.shape[1], csc.indptr.astype(np.int64).tolist(), csc.indices.tolist()
    )
    return ca.DM(sparsity, csc.data)
