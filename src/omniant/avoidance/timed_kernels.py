"""The compiled kernel of the time-aware choice (``omniant.avoidance.timed.choose_timed``).

Imported on first use (``omniant.core.jit``). It makes the same scalar operations in the same order
as the numpy function, which stays its reference twin: ``tests/avoidance/test_timed.py`` holds the
two equal, bit for bit, on seeded random scenes. Self-contained: numba's cache checks only a
kernel's own file.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def _candidate(
    k: int, px: float, py: float, norm: float, dirs: np.ndarray, speeds: np.ndarray
) -> tuple[float, float]:
    """Candidate ``k`` of ``choose_timed``'s table: 0 standing, then speed by speed the directions."""
    if k == 0:
        return 0.0, 0.0
    n_dir = dirs.shape[0]
    i, j = (k - 1) // n_dir, (k - 1) % n_dir
    sp = speeds[i]
    if i == 0 and j == 0 and sp == norm:
        return px, py
    return dirs[j, 0] * sp, dirs[j, 1] * sp


@njit
def choose(
    px: float, py: float, cx: float, cy: float, dirs: np.ndarray, speeds: np.ndarray, static: np.ndarray,
    cen: np.ndarray, body: np.ndarray, vel: np.ndarray, warn: float, t_min: float, weight: float,
    path_weight: float,
) -> tuple[int, float, bool]:  # fmt: skip
    """``(k, tc_k, blocked)``: the chosen candidate's index in ``choose_timed``'s table, its time to
    collision and whether every candidate was blocked; ``k = -1`` when no candidate comes within
    ``warn`` of a mover. ``static`` ``(S, C)`` as ``choose_timed`` takes it; ``body`` the movers'
    widened radii."""
    norm = math.hypot(px, py)
    n = 1 + speeds.shape[0] * dirs.shape[0]
    m = cen.shape[0]
    lim = np.empty(m)
    for q in range(m):
        lim[q] = cen[q, 0] * cen[q, 0] + cen[q, 1] * cen[q, 1] - body[q] * body[q]
    tc = np.empty(n)
    warned = False
    for k in range(n):
        vx, vy = _candidate(k, px, py, norm, dirs, speeds)
        best = math.inf
        for q in range(m):
            wx, wy = vx - vel[q, 0], vy - vel[q, 1]
            s = wx * cen[q, 0] + wy * cen[q, 1]
            ww = wx * wx + wy * wy
            disc = s * s - ww * lim[q]
            if s > 0.0 and disc > 0.0:
                t = (s - math.sqrt(disc)) / (ww if ww > 0.0 else 1.0)
                t = max(t, 0.0)
                if t < best:
                    best = t
        tc[k] = best
        if best < warn:
            warned = True
    if not warned:
        return -1, math.inf, False
    n_dir = dirs.shape[0]
    moving = path_weight > 0.0 and (cx != 0.0 or cy != 0.0)
    pick, low = -1, math.inf
    for k in range(n):
        blocked = k > 0 and static[(k - 1) // n_dir, (k - 1) % n_dir]
        if blocked or not tc[k] >= t_min:
            continue
        vx, vy = _candidate(k, px, py, norm, dirs, speeds)
        cost = math.hypot(vx - px, vy - py)
        if moving:
            cost += path_weight * math.hypot(vx - cx, vy - cy)
        if weight > 0.0 and tc[k] < warn:
            cost += weight * (1.0 / tc[k] - 1.0 / warn)
        if cost < low:
            pick, low = k, cost
    if pick >= 0:
        return pick, tc[pick], False
    top = -math.inf
    for k in range(n):  # every candidate comes too near too soon: the one keeping most clearance
        if k > 0 and static[(k - 1) // n_dir, (k - 1) % n_dir]:
            continue
        vx, vy = _candidate(k, px, py, norm, dirs, speeds)
        gap = math.inf
        for q in range(m):
            wx, wy = vx - vel[q, 0], vy - vel[q, 1]
            ww = wx * wx + wy * wy
            s = wx * cen[q, 0] + wy * cen[q, 1]
            t = s / ww if ww > 0.0 else 0.0
            t = min(max(t, 0.0), warn)
            d = math.hypot(cen[q, 0] - t * wx, cen[q, 1] - t * wy) - body[q]
            if d < gap:
                gap = d
        if gap > top or pick < 0:
            pick, top = k, gap
    return pick, tc[pick], True
