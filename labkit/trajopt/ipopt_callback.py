"""IPOPT through CasADi's ``nlpsol`` on numpy evaluations: :class:`_IpoptSolver` hands
one :class:`~labkit.trajopt.ipopt_round._IpoptRound`'s constraints, Jacobian and
Lagrangian Hessian to IPOPT as Callbacks (:class:`_Evaluation`), and times them."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from labkit.trajopt.ipopt_round import _IpoptRound

__all__ = ["_IpoptSolver"]


class _IpoptSolver:
    """IPOPT's ``nlpsol`` on ``f(x)`` and the rows of one :class:`_IpoptRound`, the
    evaluations as Callbacks (kept here: CasADi holds no reference to a Python Callback);
    ``function`` is the ``nlpsol``, ``counts`` and ``seconds`` how many times each
    evaluation was called and the time it took."""

    def __init__(self, rows: _IpoptRound, x: ca.MX, f: ca.MX, settings: dict):
        self.counts = {"g": 0, "jacobian": 0, "hessian": 0}
        self.seconds = {"g": 0.0, "jacobian": 0.0, "hessian": 0.0}
        dense_x, dense_g = ca.Sparsity.dense(rows.nx, 1), ca.Sparsity.dense(rows.ng, 1)
        jacobian = self._timed("jacobian", lambda x, g: rows.jacobian(x))
        hessian = self._timed("hessian", lambda x, p, lf, lg: rows.hessian(x, lf[0], lg))
        self._jac_cb = _Evaluation("jac_g", [dense_x, dense_g], rows.jac_sparsity, jacobian)
        self._g_cb = _Evaluation(
            "g",
            [dense_x],
            dense_g,
            self._timed("g", rows.constraints),
            self._jac_cb,
            rows.jac_sparsity,
        )
        self._hess_cb = _Evaluation(
            "hess_lag",
            [dense_x, ca.Sparsity(0, 1), ca.Sparsity.dense(1, 1), dense_g],
            rows.hess_sparsity,
            hessian,
        )
        nlp = {"x": x, "f": f, "g": self._g_cb(x)}
        self.function = ca.nlpsol(
            "trajectory", "ipopt", nlp, {**settings, "hess_lag": self._hess_cb}
        )

    def _timed(self, what: str, function):
        def call(*args):
            began = time.perf_counter()
            out = function(*args)
            self.seconds[what] += time.perf_counter() - began
            self.counts[what] += 1
            return out

        return call


class _Evaluation(ca.Callback):
    """A CasADi Callback around one of :class:`_IpoptRound`'s evaluations."""

    def __init__(self, name, inputs, output, evaluate, jacobian=None, jac_sparsity=None):
        ca.Callback.__init__(self)
        self._inputs, self._output, self._evaluate = inputs, output, evaluate
        self._jacobian, self._jac_sparsity = jacobian, jac_sparsity
        self.construct(name, {})

    def get_n_in(self):
        return len(self._inputs)

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return self._inputs[i]

    def get_sparsity_out(self, i):
        return self._output

    def has_jacobian(self):
        return self._jacobian is not None

    def get_jacobian(self, name, inames, onames, opts):
        return self._jacobian

    def has_jac_sparsity(self, oind, iind):
        return self._jac_sparsity is not None

    def get_jac_sparsity(self, oind, iind, symmetric):
        return self._jac_sparsity

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        # the nonzero buffers as numpy views, no DM: building a DM of the Jacobian's 45k
        # nonzeros took 0.4 ms a call, 12 % of table_clutter's solve (measured)
        empty = np.zeros(0)  # CasADi passes None for an input with no nonzeros
        values = self._evaluate(
            *(empty if v is None else np.frombuffer(v, dtype=float) for v in arg)
        )
        np.frombuffer(res[0], dtype=float)[:] = values
        return 0
