"""The compiled kernel of ``omniant.perception.objects.lidar_objects``: one pass over a scan's beams.

Imported on first use (``omniant.core.jit``). Its numpy reference twin (the implementation before
this kernel) is ``tests/perception/reference_objects.py``; ``tests/perception/test_perception_kernels.py``
holds the two equal, bit for bit, on seeded random scans: every float is the same IEEE operation on
the same operands in the same order (sums from 0.0 in beam order, as ``np.bincount`` adds).
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def within(dx: float, dy: float, limit: float) -> bool:
    """``math.hypot(dx, dy) <= limit``, decided from ``dx² + dy²`` where that is a billionth or more
    away from ``limit²`` (its rounding errors are a few 1e-16 of it, the hypot's one ulp: the
    answer is the hypot's), by the hypot itself otherwise (and for nan, inf or extreme ``limit``)."""
    if 1e-100 < limit < 1e100:
        sq = dx * dx + dy * dy
        lim2 = limit * limit
        if sq < lim2 * (1.0 - 1e-9):
            return True
        if sq > lim2 * (1.0 + 1e-9):
            return False
    return math.hypot(dx, dy) <= limit


@njit
def scan_objects(
    r: np.ndarray,
    cos_a: np.ndarray,
    sin_a: np.ndarray,
    mx: float,
    my: float,
    range_min: float,
    upper: float,
    jump_m: float,
    jump_per_m: float,
    max_radius: float,
    cen: np.ndarray,
    rad: np.ndarray,
) -> int:
    """Centroids ``(K, 2)`` and radii ``(K,)`` of the foreground segments of ranges ``r`` ``(N,)``
    (beam directions ``cos_a``, ``sin_a`` in the robot frame, sensor at ``(mx, my)``): returns in
    ``[range_min, upper]`` linked while consecutive points are within ``jump_m + jump_per_m * r``,
    kept if both outer neighbours lie farther by more than that threshold (or return nothing), if
    more than one beam long and if their radius is at most ``max_radius``: written to the first ``K``
    rows of ``cen`` ``(N // 2 + 1, 2)`` and ``rad`` ``(N // 2 + 1,)``; returns ``K``."""
    n = r.shape[0]
    ok = np.empty(n, dtype=np.bool_)
    rr = np.empty(n)
    x = np.empty(n)
    y = np.empty(n)
    for i in range(n):
        ri = r[i]
        good = math.isfinite(ri) and ri >= range_min and ri <= upper
        ok[i] = good
        # beside a segment: an error (nan) or a too-close return may hide a foreground: counts as near
        rr[i] = 0.0 if (math.isnan(ri) or ri < range_min) else ri
        rv = ri if good else 0.0
        x[i] = mx + rv * cos_a[i]
        y[i] = my + rv * sin_a[i]
    m = 0
    s = 0
    prev_linked = False  # beams i - 1 and i linked
    for i in range(n):
        linked = False
        if i < n - 1 and ok[i] and ok[i + 1]:
            near = min(rr[i], rr[i + 1])
            linked = within(x[i + 1] - x[i], y[i + 1] - y[i], jump_m + jump_per_m * near)
        if ok[i] and not prev_linked:
            s = i
        if ok[i] and not linked and i > s:  # segment s..i, more than one beam
            before = rr[s - 1] if s > 0 else math.inf
            after = rr[i + 1] if i < n - 1 else math.inf
            front = before > rr[s] + (jump_m + jump_per_m * rr[s])
            if front and after > rr[i] + (jump_m + jump_per_m * rr[i]):
                cnt = float(i - s + 1)
                sx = 0.0
                sy = 0.0
                for j in range(s, i + 1):
                    sx += x[j]
                    sy += y[j]
                cx = sx / cnt
                cy = sy / cnt
                far = 0.0
                for j in range(s, i + 1):
                    d = math.hypot(x[j] - cx, y[j] - cy)
                    if d > far or math.isnan(d):
                        far = d
                if far <= max_radius:
                    cen[m, 0] = cx
                    cen[m, 1] = cy
                    rad[m] = far
                    m += 1
        prev_linked = linked
    return m
