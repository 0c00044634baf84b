"""The numpy reference twin of the grid's compiled scan update (``grid_kernels.scan_update``): the
same cells found another way (all boundary crossings of a beam, sorted, instead of stepping from
cell to cell), kept to hold the kernel to it.

``reference_update(lo, seen, grid, pose, scan, mount)`` updates copies ``lo``, ``seen`` ``(n, n)``
as the grid's window stands (call ``grid.follow(pose)`` first)."""

from __future__ import annotations

import math

import numpy as np

from omniant.core.types import LaserScan
from omniant.navigation.grid import LocalGrid

TOUCH_M = 1e-9  # as grid_kernels.TOUCH_M, restated: the twin shares no code with the kernel


def _crossed(rx: float, ry: float, dx: float, dy: float, length: float, c: float) -> np.ndarray:
    """``(K, 2)`` cells ``(i, j)`` the segment from ``(rx, ry)`` along ``(dx, dy)`` for ``length``
    crosses: every crossing of a cell boundary (x and y lines) before ``length - TOUCH_M``, sorted;
    crossings nearer each other than ``TOUCH_M`` are one (a corner); each stretch between two
    crossings lies in one cell, the one holding its midpoint."""
    ts = [np.zeros(1)]
    for p, d in ((rx, dx), (ry, dy)):
        if d != 0.0:
            end = p + length * d
            lo_k, hi_k = sorted((math.floor(p / c), math.floor(end / c)))
            k = np.arange(lo_k - 1, hi_k + 2, dtype=np.float64)
            t = (k * c - p) / d
            ts.append(t[(t > 0.0) & (t < length - TOUCH_M)])
    t = np.sort(np.concatenate(ts))
    t = t[np.concatenate(((True,), np.diff(t) > TOUCH_M))]  # a corner: one crossing
    mid = (t + np.append(t[1:], length)) / 2.0
    mid[0] = 0.0  # the first stretch: the sensor's own cell
    return np.stack((np.floor((ry + mid * dy) / c), np.floor((rx + mid * dx) / c)), axis=-1).astype(np.int64)


def reference_update(
    lo2: np.ndarray, seen2: np.ndarray, grid: LocalGrid, pose: np.ndarray, scan: LaserScan, mount: np.ndarray
) -> None:
    p, c, n = grid.params, grid.cell_m, grid.n
    th = float(pose[2])
    cs, sn = math.cos(th), math.sin(th)
    mx, my = float(mount[0]), float(mount[1])
    rx = float(pose[0]) + cs * mx - sn * my - float(grid.origin[0])
    ry = float(pose[1]) + sn * mx + cs * my - float(grid.origin[1])
    ranges = np.asarray(scan.ranges, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(ranges) & (ranges >= scan.range_min) & (ranges <= scan.range_max)
    r = ranges[valid]
    a = scan.angles[valid] + (th + float(mount[2]))
    ux, uy = np.cos(a), np.sin(a)
    hits: set[int] = set()
    for k in np.flatnonzero(r <= p.map_range_m):
        i, j = math.floor((ry + uy[k] * r[k]) / c), math.floor((rx + ux[k] * r[k]) / c)
        if 0 <= i < n and 0 <= j < n:
            hits.add(i * n + j)
    free: set[int] = set()
    for k in range(r.shape[0]):
        length = min(float(r[k]), p.map_range_m) - c / 2.0
        if length > TOUCH_M:
            cells = _crossed(rx, ry, float(ux[k]), float(uy[k]), length, c)
            ok = (cells[:, 0] >= 0) & (cells[:, 0] < n) & (cells[:, 1] >= 0) & (cells[:, 1] < n)
            free.update((cells[ok, 0] * n + cells[ok, 1]).tolist())
    free_i = np.array(sorted(free - hits), dtype=np.int64)
    hit_i = np.array(sorted(hits), dtype=np.int64)
    lo = lo2.reshape(-1)
    lo[free_i] = np.maximum(lo[free_i] - p.miss_log_odds, p.min_log_odds)
    lo[hit_i] = np.minimum(lo[hit_i] + p.hit_log_odds, p.max_log_odds)
    seen = seen2.reshape(-1)
    seen[free_i] = True
    seen[hit_i] = True


def reference_values(lo: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """``LocalGrid.values`` as it was computed before the incremental cache: the whole grid."""
    pct = np.rint(100.0 / (1.0 + np.exp(-lo))).astype(np.int8)
    return np.where(seen, pct, np.int8(-1)).astype(np.int8)
