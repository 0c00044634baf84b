"""The compiled kernel of :mod:`omniant.core.raycast`: one pass over the primitives of a scene.

Imported on first use (``omniant.core.jit``). Its numpy twins are the caster's own ``"interval"``
and ``"dense"`` strategies (:func:`omniant.core.raycast.cast_rays`), and its slow, obviously right
reference the one-ray-one-primitive caster of ``tests/core/test_raycast.py``; the tests hold the
kernel equal to the numpy strategies bit for bit on seeded random scenes, LIDAR fans and the
degenerate cases, and break it on purpose to see the comparison fail.

Bit for bit because the exact solve is the same IEEE operations in the same order as the numpy
code (the module docstring of :mod:`omniant.core.raycast`; no ``fastmath``, so no contraction into
fused multiply-adds), and per beam the smallest distance wins with ties to the lower primitive
index, as ``np.minimum.at`` and ``argmin`` decide. Which (beam, primitive) pairs are solved is the
interval method's candidate search (range cull, angular interval widened by ``ANGLE_MARGIN``,
binary search in the sorted beam layout): it only adds candidates, so its bearings (``math.atan2``
and ``math.asin``, possibly an ulp away from numpy's) cannot change a result. One exception, of
sign only: a zero range (a beam from a point on a segment) may be -0.0 in one numpy strategy and
0.0 in the other (numpy's minimum and maximum pick either zero depending on the array's layout);
the kernel's is that of its own comparisons, and the tests compare zeros by value.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit

TWO_PI = 2.0 * math.pi
ANGLE_MARGIN = 1e-9  # = omniant.core.raycast.ANGLE_MARGIN (the caster's doc says why)


@njit
def _search_right(ext: np.ndarray, x: float) -> int:
    """``np.searchsorted(ext, x, side="right")`` for a sorted ``ext``: the first position whose
    value is greater than ``x``."""
    lo, hi = 0, ext.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if ext[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit
def cast(
    ox: float,
    oy: float,
    rotate: bool,
    cos_b: np.ndarray,
    sin_b: np.ndarray,
    c: float,
    s: float,
    a0: float,
    ext: np.ndarray,
    table: np.ndarray,
    seg: np.ndarray,
    cir: np.ndarray,
    max_range: float,
    dx: np.ndarray,
    dy: np.ndarray,
    ranges: np.ndarray,
    index: np.ndarray,
) -> None:
    """Cast ``N`` beams from ``(ox, oy)`` into ``ranges`` ``(N,)`` (``inf`` for a miss) and ``index``
    ``(N,)`` (-1 for a miss).

    The unit directions are ``dx, dy`` ``(N,)``; with ``rotate`` they are first written there as
    :meth:`RayFan.directions` forms them, ``(cos_b c - sin_b s, sin_b c + cos_b s)``. ``a0``, ``ext``
    ``(2N,)`` and ``table`` ``(2N,)`` are the beam layout of ``raycast._layout`` (``a0`` already in
    world bearings), ``seg`` ``(M, 4)`` and ``cir`` ``(K, 3)`` the scene, primitive ``j`` the
    segment ``j`` or the circle ``j - M``.
    """
    n = dx.shape[0]
    if rotate:
        for i in range(n):
            dx[i] = cos_b[i] * c - sin_b[i] * s
            dy[i] = sin_b[i] * c + cos_b[i] * s
    for i in range(n):
        ranges[i] = math.inf
        index[i] = -1
    m, k = seg.shape[0], cir.shape[0]
    cull = max_range * (1.0 + 1e-9) + 1e-12
    touch = 1e-6 * (1.0 + abs(ox) + abs(oy))
    shift = TWO_PI * math.ceil((abs(a0) + 4.0 * math.pi) / TWO_PI)
    last = ext[n - 1]
    for j in range(m + k):
        if j < m:
            px, py = seg[j, 0] - ox, seg[j, 1] - oy
            qx, qy = seg[j, 2] - ox, seg[j, 3] - oy
            sx, sy = qx - px, qy - py
            rad = 0.0
            ss = sx * sx + sy * sy
            h = 0.0  # the numpy cull's fmin(fmax(.. / -ss, 0), 1): 0 for a point segment or a nan
            if ss > 0.0:
                h = (px * sx + py * sy) / -ss
                h = 0.0 if not h > 0.0 else (1.0 if h > 1.0 else h)
            ex, ey = px + h * sx, py + h * sy
            e2 = ex * ex + ey * ey
        else:
            px, py = cir[j - m, 0] - ox, cir[j - m, 1] - oy
            qx, qy, sx, sy = px, py, 0.0, 0.0
            rad = cir[j - m, 2]
            e2 = px * px + py * py
        cen = math.sqrt(e2)
        dist = cen - rad
        if not dist <= cull:
            continue
        # candidate beams: the run of layout positions inside the widened angular interval
        if dist <= touch:
            start, stop = 0, _search_right(ext, last)  # once a cast at most: the call may stay
        else:
            a1 = math.atan2(py, px)
            if j < m:
                a2 = math.atan2(qy, qx)
                half = 0.0
                lo = a1 if px * sy - py * sx >= 0.0 else a2
            else:
                a2 = a1
                half = math.asin(min(rad / cen, 1.0))
                lo = a1 - half
            width = abs(np.fmod(a2 - a1 + 3.0 * math.pi, TWO_PI) - math.pi) + (half + half)
            lo_rel = np.fmod(lo + (shift - a0 - ANGLE_MARGIN), TWO_PI)
            # _search_right twice, inline: a call per primitive, with its array, costs as much as
            # the search (the array's reference count)
            hi_rel = lo_rel + (width + 2.0 * ANGLE_MARGIN)
            start, top = 0, ext.shape[0]
            while start < top:
                mid = (start + top) >> 1
                if ext[mid] <= lo_rel:
                    start = mid + 1
                else:
                    top = mid
            stop, top = 0, ext.shape[0]
            while stop < top:
                mid = (stop + top) >> 1
                if ext[mid] <= hi_rel:
                    stop = mid + 1
                else:
                    top = mid
        if j < m:
            cws = px * sy - py * sx
            for pos in range(start, stop):
                b = table[pos]
                bx, by = dx[b], dy[b]
                den = bx * sy - by * sx
                if den == 0.0:  # parallel: a hit only on the ray's line (raycast._collinear_t)
                    if px * by - py * bx == 0.0 and qx * by - qy * bx == 0.0:
                        tp = px * bx + py * by
                        tq = qx * bx + qy * by
                        if tp >= 0.0 or tq >= 0.0:
                            t = tp if tp <= tq else tq  # np.minimum, then np.maximum with 0
                            t = t if t >= 0.0 else 0.0
                        else:
                            continue
                    else:
                        continue
                else:
                    t = cws / den
                    u = (px * by - py * bx) / den
                    if not (t >= 0.0 and u >= 0.0 and u <= 1.0):
                        continue
                if t > max_range:
                    continue
                if t < ranges[b]:
                    ranges[b] = t
                    index[b] = j
        else:
            kk = e2 - rad * rad
            for pos in range(start, stop):
                b = table[pos]
                if kk <= 0.0:
                    t = 0.0
                else:
                    g = dx[b] * px + dy[b] * py
                    disc = g * g - kk
                    if not disc >= 0.0:
                        continue
                    den = g + math.sqrt(disc)
                    if den == 0.0:
                        continue  # numpy's k / 0 = inf: never below a range
                    t = kk / den
                    if not t >= 0.0:
                        continue
                if t > max_range:
                    continue
                if t < ranges[b]:
                    ranges[b] = t
                    index[b] = j
