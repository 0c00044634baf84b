"""The numpy twin of ``LocalGrid.update_points`` (static RADAR detections into the grid) as it was
before it dropped ``np.unique`` (a fancy assignment writes a repeated cell's one new value each
time), kept verbatim as the reference ``test_grid_points.py`` holds the grid to, bit for bit.

``reference_update_points(grid, lo, seen, values, points, log_odds)`` updates copies ``lo``,
``seen``, ``values`` ``(n, n)`` as the grid's window stands."""

from __future__ import annotations

import numpy as np

from omniant.core.types import FloatArray, IntArray
from omniant.navigation.grid import LocalGrid


def _cell_indices(grid: LocalGrid, x: FloatArray, y: FloatArray) -> IntArray:
    """Sorted flat indices of the cells holding points ``x, y``, each once (points outside the
    window mark nothing)."""
    j = np.floor((x - grid.origin[0]) / grid.cell_m).astype(np.int64)
    i = np.floor((y - grid.origin[1]) / grid.cell_m).astype(np.int64)
    ok = (i >= 0) & (i < grid.n) & (j >= 0) & (j < grid.n)
    return np.unique(i[ok] * grid.n + j[ok])


def reference_update_points(
    grid: LocalGrid,
    lo2: np.ndarray,
    seen2: np.ndarray,
    values2: np.ndarray,
    points: FloatArray,
    log_odds: float,
) -> None:
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] == 0 or log_odds == 0.0:
        return
    cells = _cell_indices(grid, pts[:, 0], pts[:, 1])
    lo = lo2.reshape(-1)
    lo[cells] = np.minimum(lo[cells] + log_odds, grid.params.max_log_odds)
    seen2.reshape(-1)[cells] = True
    v = lo2.reshape(-1)[cells]
    values2.reshape(-1)[cells] = np.rint(100.0 / (1.0 + np.exp(-v))).astype(np.int8)
