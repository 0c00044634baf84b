"""The compiled kernel of ``omniant.perception.detection.detect_lidar``: gate and transform in one pass.

Imported on first use (``omniant.core.jit``). Its numpy reference twin (the implementation before
this kernel) is ``tests/perception/reference_detection.py``; ``tests/perception/test_perception_kernels.py``
holds the two equal, bit for bit, on seeded random scans and mountings (the same IEEE operations in
the same order; a shift of exactly zero is skipped where the reference skips it, so signed zeros
match too).
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def detect_points(
    r: np.ndarray,
    cos_a: np.ndarray,
    sin_a: np.ndarray,
    range_min: float,
    upper: float,
    x0: float,
    y0: float,
    turn: bool,
    c: float,
    s: float,
    out: np.ndarray,
) -> int:
    """The points of the beams with ``range_min <= r <= upper`` (finite too, where ``upper`` is not),
    in beam order, in the first ``K`` rows of ``out`` ``(N, 2)``; returns ``K``. A point is ``r (cos a,
    sin a)``; then, with ``turn``, ``(c x - s y + x0, s x + c y + y0)``, else ``x + x0``, ``y + y0``
    (each shift skipped when it is zero)."""
    n = r.shape[0]
    finite_upper = math.isfinite(upper)
    j = 0
    for i in range(n):
        ri = r[i]
        good = ri >= range_min and ri <= upper
        if not finite_upper:
            good = good and math.isfinite(ri)
        if good:
            px = cos_a[i] * r[i]
            py = sin_a[i] * r[i]
            if turn:
                out[j, 0] = c * px - s * py + x0
                out[j, 1] = s * px + c * py + y0
            else:
                out[j, 0] = px + x0 if x0 != 0.0 else px
                out[j, 1] = py + y0 if y0 != 0.0 else py
            j += 1
    return j


@njit
def median_ranges(r: np.ndarray, window: int, out: np.ndarray) -> None:
    """``out[i]``: the median of ``r[i - h .. i + h]`` (``h = window // 2``, ``window`` odd), indices
    clamped to the scan's ends (``scipy.ndimage.median_filter`` with mode ``nearest``), ``nan``
    counting as ``inf``. An insertion sort of the window, which holds at most 15 values; a window of
    5 (the ``omniant`` preset's) by :func:`_median5` instead."""
    n = r.shape[0]
    if window == 5 and n >= 5:
        _median5(r, out)
        return
    h = window // 2
    buf = np.empty(window)
    for i in range(n):
        for k in range(window):
            j = min(max(i - h + k, 0), n - 1)
            v = r[j]
            if v != v:
                v = math.inf
            m = k
            while m > 0 and buf[m - 1] > v:
                buf[m] = buf[m - 1]
                m -= 1
            buf[m] = v
        out[i] = buf[h]


@njit
def _median5(r: np.ndarray, out: np.ndarray) -> None:
    """:func:`median_ranges` with a window of 5 over ``n >= 5`` beams: ``nan`` made ``inf`` once, then
    each window's median by the seven compare-exchanges of the median-of-5 network (Paeth's
    ``opt_med5``; each exchange ``if a > b: a, b = b, a``). The median is a value of the window, the
    same one an insertion sort leaves in the middle: the same bits (a ``-0.0`` beside a ``0.0`` could
    come out with the other's sign; a range is never ``-0.0``)."""
    n = r.shape[0]
    v = np.empty(n + 4)
    for i in range(n):
        x = r[i]
        v[i + 2] = math.inf if x != x else x
    v[0] = v[1] = v[2]  # the ends repeated (mode "nearest")
    v[n + 2] = v[n + 3] = v[n + 1]
    for i in range(n):
        p0, p1, p2, p3, p4 = v[i], v[i + 1], v[i + 2], v[i + 3], v[i + 4]
        if p0 > p1:
            p0, p1 = p1, p0
        if p3 > p4:
            p3, p4 = p4, p3
        if p0 > p3:
            p0, p3 = p3, p0
        if p1 > p4:
            p1, p4 = p4, p1
        if p1 > p2:
            p1, p2 = p2, p1
        if p2 > p3:
            p2, p3 = p3, p2
        if p1 > p2:
            p1, p2 = p2, p1
        out[i] = p2


@njit
def drop_isolated(r: np.ndarray, jump: float, per_m: float, out: np.ndarray) -> None:
    """``out[i]``: ``r[i]``, or ``nan`` when ``r[i]`` is finite and neither neighbour ``r[i - 1]``,
    ``r[i + 1]`` (those that exist) lies within ``jump + per_m * r[i]`` of it (a neighbour that is
    ``nan`` or infinite never does). Every decision reads ``r``, not what was dropped before."""
    n = r.shape[0]
    for i in range(n):
        ri = r[i]
        out[i] = ri
        if not math.isfinite(ri):
            continue
        tol = jump + per_m * ri
        near = i > 0 and abs(r[i - 1] - ri) <= tol
        if not near and i + 1 < n:
            near = abs(r[i + 1] - ri) <= tol
        if not near:
            out[i] = math.nan
