"""The compiled kernels of ``omniant.perception.objects.lidar_objects``: one pass over a scan's beams
(``scan_objects``), after one that fills the short error runs (``bridge``).

Imported on first use (``omniant.core.jit``). The numpy reference twin of ``scan_objects`` (the
implementation before this kernel) is ``tests/perception/reference_objects.py``, that of ``bridge`` is
``objects.bridge_errors``; ``tests/perception/test_perception_kernels.py`` holds each equal to its twin,
bit for bit, on seeded random scans: every float is the same IEEE operation on the same operands in
the same order (sums from 0.0 in beam order, as ``np.bincount`` adds).
"""

from __future__ import annotations

from math import hypot, inf, isfinite, isnan

import numpy as np

from omniant.core.jit import njit


@njit
def _extent(
    r: np.ndarray, cos_a: np.ndarray, sin_a: np.ndarray, mx: float, my: float, a: int, b: int
) -> tuple[float, float, float]:
    """Centroid and radius (to the farthest point) of beams ``a..b``, the same operations as a whole
    segment's: sums from 0.0 in beam order."""
    sx = sy = 0.0
    for j in range(a, b + 1):
        sx += mx + r[j] * cos_a[j]
        sy += my + r[j] * sin_a[j]
    cnt = float(b - a + 1)
    cx, cy = sx / cnt, sy / cnt
    far = 0.0
    for j in range(a, b + 1):
        d = hypot((mx + r[j] * cos_a[j]) - cx, (my + r[j] * sin_a[j]) - cy)
        if (d > far) | isnan(d):
            far = d
    return cx, cy, far


@njit
def _parted(
    r: np.ndarray,
    cos_a: np.ndarray,
    sin_a: np.ndarray,
    mx: float,
    my: float,
    s: int,
    e: int,
    max_radius: float,
    prom: float,
    cut: np.ndarray,
    low: np.ndarray,
    cen: np.ndarray,
    rad: np.ndarray,
    m: int,
) -> int:
    """The objects of segment ``s..e``, too large as a whole: each part larger than ``max_radius``
    is cut again at its highest beam that is a local range maximum ``prom`` or more above the least
    range on either side of it within the part, until no part is both too large and cuttable; the
    parts of more than one beam and at most ``max_radius`` are written from row ``m``. ``cut`` and
    ``low`` are work arrays of the scan's length. Returns the rows written so far."""
    for j in range(s, e + 1):
        cut[j] = False
    changed = True
    while changed:
        changed = False
        a = s
        while a <= e:
            b = a
            while (b < e) and (not cut[b + 1]):
                b += 1
            if b - a >= 2:
                far = _extent(r, cos_a, sin_a, mx, my, a, b)[2]
                if far > max_radius:
                    least = r[b]  # the least range from beam j to the part's end, right to left
                    for j in range(b, a - 1, -1):
                        least = r[j] if r[j] < least else least
                        low[j] = least
                    best, top, left = -1, -inf, r[a]
                    for j in range(a + 1, b):
                        rj = r[j]
                        left = rj if rj < left else left
                        peak = (rj >= r[j - 1]) & (rj >= r[j + 1]) & (rj > top)
                        if peak & (rj - left >= prom) & (rj - low[j] >= prom):
                            best, top = j, rj
                    if best >= 0:
                        cut[best] = True
                        changed = True
            a = b + 2  # past the cut beam (or the segment's end)
    a = s
    while a <= e:
        b = a
        while (b < e) and (not cut[b + 1]):
            b += 1
        if b > a:
            cx, cy, far = _extent(r, cos_a, sin_a, mx, my, a, b)
            if far <= max_radius:
                cen[m, 0] = cx
                cen[m, 1] = cy
                rad[m] = far
                m += 1
        a = b + 2
    return m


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
    skip: int,
    prom: float,
    cut: np.ndarray,
    low: np.ndarray,
    cen: np.ndarray,
    rad: np.ndarray,
) -> int:
    """Centroids ``(K, 2)`` and radii ``(K,)`` of the foreground segments of ranges ``r`` ``(N,)``
    (beam directions ``cos_a``, ``sin_a`` in the robot frame, sensor at ``(mx, my)``): returns in
    ``[range_min, upper]`` linked while consecutive points are within ``jump_m + jump_per_m * r``,
    kept if both outer neighbours lie farther by more than that threshold (or return nothing), if
    more than one beam long and if their radius is at most ``max_radius``: written to the first ``K``
    rows of ``cen`` ``(N // 2 + 1, 2)`` and ``rad`` ``(N // 2 + 1,)``; returns ``K``.

    One function that allocates nothing (numba compiles each helper and each array constructor
    apart, a few tenths of a second each on a cold cache, and each statement adds: the conditions
    are ``&`` of booleans, not ``and`` chains, which branch): a beam's point ``(mx + r cos a, my +
    r sin a)`` is computed where it is needed, the same operations each time. Beside a segment, up to
    ``skip`` errors (nan) in a row are looked past to the beam beyond (the scan's end: nothing); an
    error still there, or a too-close return, counts as near (range 0): it may hide a foreground.

    A foreground segment larger than ``max_radius`` is parted (``prom > 0``, ``_parted``; ``cut`` and
    ``low`` its work arrays, of the scan's length) where its range peaks: two walkers side by side
    make one segment (their disks touch in the scan), and the range is highest where they meet; a
    wall seen from a point has no such peak (its range is least at the foot of the perpendicular), a
    corner has one and parts into walls that are still too large."""
    n = r.shape[0]
    m = 0
    s = 0
    prev_linked = False  # beams i - 1 and i linked
    ri = r[0] if n else 0.0
    ok_i = isfinite(ri) & (ri >= range_min) & (ri <= upper)
    for i in range(n):
        rn = r[i + 1] if i < n - 1 else inf
        ok_n = isfinite(rn) & (rn >= range_min) & (rn <= upper)
        linked = False
        if ok_i & ok_n:
            limit = jump_m + jump_per_m * (rn if rn < ri else ri)  # min(ri, rn)
            dx = (mx + rn * cos_a[i + 1]) - (mx + ri * cos_a[i])
            dy = (my + rn * sin_a[i + 1]) - (my + ri * sin_a[i])
            # hypot(dx, dy) <= limit, decided from dx² + dy² where that is a billionth or more away
            # from limit² (its rounding errors are a few 1e-16 of it, the hypot's one ulp: the
            # answer is the hypot's), by the hypot itself otherwise (nan, inf, extremes)
            sq, lim2 = dx * dx + dy * dy, limit * limit
            fair = (limit > 1e-100) & (limit < 1e100)
            if fair & (sq < lim2 * (1.0 - 1e-9)):
                linked = True
            elif not (fair & (sq > lim2 * (1.0 + 1e-9))):
                linked = hypot(dx, dy) <= limit
        if ok_i & (not prev_linked):
            s = i
        if ok_i & (not linked) & (i > s):  # segment s..i, more than one beam
            b = s - 1
            while (b >= 0) and (b >= s - skip) and isnan(r[b]):
                b -= 1
            rb = r[b] if b >= 0 else inf
            a = i + 1
            while (a < n) and (a <= i + skip) and isnan(r[a]):
                a += 1
            ra = r[a] if a < n else inf
            before = 0.0 if isnan(rb) | (rb < range_min) else rb
            after = 0.0 if isnan(ra) | (ra < range_min) else ra
            rs = r[s]  # (in the segment: a valid return, its own near range)
            if (before > rs + (jump_m + jump_per_m * rs)) & (after > ri + (jump_m + jump_per_m * ri)):
                cx, cy, far = _extent(r, cos_a, sin_a, mx, my, s, i)
                if far <= max_radius:
                    cen[m, 0] = cx
                    cen[m, 1] = cy
                    rad[m] = far
                    m += 1
                elif prom > 0.0:  # too large: objects side by side, parted where the range peaks
                    m = _parted(r, cos_a, sin_a, mx, my, s, i, max_radius, prom, cut, low, cen, rad, m)
        prev_linked = linked
        ri, ok_i = rn, ok_n
    return m


@njit
def _links(dx: float, dy: float, limit: float) -> bool:
    """``hypot(dx, dy) <= limit``, decided from ``dx² + dy²`` where that is a billionth or more away
    from ``limit²`` (its rounding errors are a few 1e-16 of it, the hypot's one ulp: the answer is the
    hypot's), by the hypot itself otherwise (nan, inf, extremes); as ``scan_objects`` decides a link."""
    sq, lim2 = dx * dx + dy * dy, limit * limit
    fair = (limit > 1e-100) & (limit < 1e100)
    if fair & (sq < lim2 * (1.0 - 1e-9)):
        return True
    if fair & (sq > lim2 * (1.0 + 1e-9)):
        return False
    return hypot(dx, dy) <= limit


@njit
def bridge(
    r: np.ndarray,
    cos_a: np.ndarray,
    sin_a: np.ndarray,
    mx: float,
    my: float,
    range_min: float,
    upper: float,
    jump_m: float,
    jump_per_m: float,
    skip: int,
) -> np.ndarray:
    """``objects.bridge_errors``: ``r`` ``(N,)`` with each run ``[a, b)`` of at most ``skip`` errors
    (nan), not at either end of the scan, whose neighbours ``r[a - 1]`` and ``r[b]`` lie in ``[range_min,
    upper]`` and link (``hypot`` of their points' difference at most ``jump_m + jump_per_m * min``),
    filled by ``r0 + (r1 - r0) * (t / (b - a + 1))``, ``t = 1 .. b - a``; a copy when anything is
    filled, else ``r`` itself. One pass. (The copy is one array from the start: a variable that is
    ``r`` or a copy made in the loop cost about 10 us a 682-beam scan in reference counting.)"""
    n = r.shape[0]
    out = np.empty_like(r)  # one array, not r or a copy in the loop: their reference counts cost
    copied = False
    i = 0
    while i < n:
        if not isnan(r[i]):
            i += 1
            continue
        a = i
        while i < n and isnan(r[i]):
            i += 1
        b = i  # the run [a, b)
        if (b - a > skip) | (a == 0) | (b == n):
            continue
        r0, r1 = r[a - 1], r[b]
        if not ((r0 >= range_min) & (r0 <= upper) & (r1 >= range_min) & (r1 <= upper)):
            continue
        dx = (mx + r1 * cos_a[b]) - (mx + r0 * cos_a[a - 1])
        dy = (my + r1 * sin_a[b]) - (my + r0 * sin_a[a - 1])
        if not _links(dx, dy, jump_m + jump_per_m * (r1 if r1 < r0 else r0)):
            continue
        if not copied:
            out[:] = r
            copied = True
        steps = float(b - a + 1)
        for t in range(1, b - a + 1):
            out[a + t - 1] = r0 + (r1 - r0) * (float(t) / steps)
    return out if copied else r
