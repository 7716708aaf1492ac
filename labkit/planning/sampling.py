"""The points at which a segment is checked, and in which order (cached per step count)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["bisection_fractions", "bisection_order", "fractions"]


@lru_cache(maxsize=256)
def bisection_order(steps: int) -> np.ndarray:
    """Indices ``0..steps``: both ends, then midpoints coarse to fine (finds collisions early)."""
    order, queue = [0, steps], [(0, steps)]
    while queue:
        lo, hi = queue.pop(0)
        if hi - lo < 2:
            continue
        mid = (lo + hi) // 2
        order.append(mid)
        queue += [(lo, mid), (mid, hi)]
    return np.array(order[: steps + 1] if steps > 0 else [0])


@lru_cache(maxsize=256)
def fractions(steps: int) -> np.ndarray:
    """``linspace(0, 1, steps + 1)`` (read-only, cached)."""
    fractions = np.linspace(0.0, 1.0, steps + 1)
    fractions.flags.writeable = False
    return fractions


@lru_cache(maxsize=256)
def bisection_fractions(steps: int) -> np.ndarray:
    """``linspace(0, 1, steps + 1)`` in :func:`bisection_order` (read-only, cached)."""
    fractions = np.linspace(0.0, 1.0, steps + 1)[bisection_order(steps)]
    fractions.flags.writeable = False
    return fractions
