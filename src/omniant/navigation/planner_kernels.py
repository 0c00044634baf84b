"""The compiled kernel of the navigator's look-ahead (``Navigator._lookahead``): the farthest path
point the robot sees along a straight line of passable cells.

Imported on first use (``omniant.core.jit``). It samples each line as ``GridPath.free_line`` does
(every half cell, ``numpy.linspace``'s arithmetic), which stays its reference twin:
``tests/navigation/test_planner_kernels.py`` holds the two equal on seeded random paths.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def farthest_free(
    passable: np.ndarray, ox: float, oy: float, cell: float, x: float, y: float, points: np.ndarray,
    k: int, last: int,
) -> int:  # fmt: skip
    """The largest ``m`` in ``(k, last]`` whose segment from ``(x, y)`` to ``points[m]`` crosses
    passable cells only (the box's cells ``passable``, lower left corner ``(ox, oy)``); ``-1`` if
    none does."""
    rows, cols = passable.shape
    for m in range(last, k, -1):
        bx, by = points[m, 0], points[m, 1]
        d = math.hypot(bx - x, by - y)
        n = max(2, math.ceil(d / (cell / 2.0)) + 1)
        step = 1.0 / (n - 1)
        ok = True
        for s in range(n):
            t = 1.0 if s == n - 1 else s * step + 0.0  # numpy.linspace(0, 1, n)
            j = math.floor((x + t * (bx - x) - ox) / cell)
            i = math.floor((y + t * (by - y) - oy) / cell)
            if i < 0 or j < 0 or i >= rows or j >= cols or not passable[i, j]:
                ok = False
                break
        if ok:
            return m
    return -1
