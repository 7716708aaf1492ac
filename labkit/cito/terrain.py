"""The ground under the feet: its height, and the gap φ of each foot above it.

    φ_i(x) = r_i,z − ρ − h(r_i,x, r_i,y),

``ρ`` the foot's radius (the sole is ρ below the foot's centre), ``h`` the ground's height
there. Flat ground has h = 0. A raised block (a box to step onto) has a height that rises
smoothly from 0 to its top over a few centimetres at its edges (a product of two logistic
steps, so that IPOPT sees a gradient); the smooth edge is why a plan is checked at its knots
only and why a foot may cut a corner between knots (measured while the topic was sized).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi
import numpy as np

from labkit.cito.algebra import is_symbolic

__all__ = ["Terrain"]


@dataclass(frozen=True)
class Terrain:
    """Flat ground at z = 0, with an optional raised block: ``block`` = (x_min, x_max, y_min,
    y_max, top) (m) or ``None``; ``edge`` (m), the width over which the block's sides rise."""

    block: tuple[float, float, float, float, float] | None = None
    edge: float = 0.02

    def __post_init__(self):
        if self.block is not None:
            block = tuple(float(v) for v in self.block)
            if len(block) != 5 or not (block[0] < block[1] and block[2] < block[3]):
                raise ValueError(
                    f"block must be (x_min, x_max, y_min, y_max, top) with x_min < x_max and "
                    f"y_min < y_max, got {self.block!r}"
                )
            object.__setattr__(self, "block", block)
        if not self.edge > 0:
            raise ValueError(f"edge must be a positive width in m, got {self.edge!r}")

    @classmethod
    def flat(cls) -> Terrain:
        return cls()

    def height(self, x, y):
        """h(x, y): the ground's height (numpy arrays or CasADi expressions)."""
        if self.block is None:
            return 0.0 * x
        x_min, x_max, y_min, y_max, top = self.block
        ops = casadi if is_symbolic(x, y) else np
        s = 1.0 / self.edge

        def rise(value):
            return 1.0 / (1.0 + ops.exp(-4.0 * s * value))

        return top * rise(x - x_min) * rise(x_max - x) * rise(y - y_min) * rise(y_max - y)

    def gaps(self, x, foot_radius: float):
        """φ (4,): each foot's sole above the ground at state ``x`` (36,) (numpy or CasADi)."""
        rows = []
        for i in range(4):
            foot = x[12 + 3 * i : 15 + 3 * i]
            rows.append(foot[2] - foot_radius - self.height(foot[0], foot[1]))
        if is_symbolic(x):
            return casadi.vertcat(*rows)
        return np.array([float(r) for r in rows])
