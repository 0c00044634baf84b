"""Exact 2D ray casting against a scene of segments and circles.

Over 400 lines because the two numpy strategies (the compiled kernel's twins, kept as selectable
methods) and the beam layout they share with the kernel are one piece of arithmetic, best read
together.

A ray is ``o + t d`` with origin ``o`` ``(2,)``, unit direction ``d = [cos a, sin a]`` and ``t >= 0``.
For each ray the caster returns the smallest ``t`` at which the ray meets a primitive of the
scene, and which primitive that is. Everything is exact floating-point algebra (no grid, no
rasterising):

All coordinates are taken relative to the origin first (``p - o``, ``q - o``, ``c - o``;
``s = (q - o) - (p - o)``), as a sensor sees them.

- Ray/segment ``p + u s`` (``s = q - p``, ``u in [0, 1]``): the 2x2 solve ``t d - u s = p - o``
  by Cramer's rule, ``den = d x s``, ``t = ((p - o) x s) / den``, ``u = ((p - o) x d) / den``
  (``x`` is the 2D cross product ``a x b = a_x b_y - a_y b_x``). A pair whose ``den`` is exactly
  0.0 in float is parallel: it is a hit only if both endpoints lie on the ray's line (their cross
  product with ``d`` is exactly 0.0); the distance is then the nearest point of the segment on
  the ray, ``max(0, min((p - o).d, (q - o).d))``, provided the larger of the two is >= 0.
- Ray/circle ``|x - c| = r``: with ``e = c - o``, ``g = d.e`` and ``k = e.e - r^2``, the near root
  ``t = g - sqrt(g^2 - k)``, evaluated in the cancellation-free form ``t = k / (g + sqrt(g^2 - k))``;
  a hit needs ``g^2 - k >= 0`` (tangent rays hit) and ``g > 0``. A circle is a solid disc: an
  origin inside or on it (``k <= 0``) gives ``t = 0`` on every ray. (The far root is what a naive
  solver returns there, and it is not what a LIDAR would see; the robot is never inside an
  obstacle, so 0 is a collision flag, not a measurement.)

Ties (two primitives at the same ``t``, e.g. a ray through the shared corner of two polygon
edges) go to the lower primitive index. Hits beyond ``max_range`` are misses: ``inf`` and -1.

Two evaluation strategies give bit-identical results:

- ``"dense"``: the textbook ``(N, M + K)`` broadcast of the formulas above, then ``argmin``.
- ``"interval"``: primitives farther than ``max_range`` are culled; each remaining primitive
  covers an angular interval seen from the origin (a segment: the arc between its endpoint
  bearings, less than pi; a circle: bearing +- asin(r / |c - o|)); the interval, widened by
  ``ANGLE_MARGIN`` on both sides, selects the candidate beams by binary search on the sorted beam
  bearings, and only those (beam, primitive) pairs are solved, with the same formulas. The margin
  only adds candidates; the exact solve decides, so culling can never change a result. A primitive
  within ``1e-6 * (1 + |o_x| + |o_y|)`` of the origin (where bearings of its ends are
  ill-conditioned) is given every beam. The per-beam minimum is an unbuffered ``np.minimum.at`` reduction.

``"auto"`` (the default) is a compiled kernel (:mod:`omniant.core.raycast_kernels`, numba,
loaded on first use): the interval method's candidate search and the same exact solve in one
pass over the primitives, with no intermediate arrays, bit-identical to the two numpy strategies,
which stay as its twins (tested against each other and against the one-ray reference in
``tests/core/test_raycast.py``). It costs about 40 us for the LIDAR's 682 beams in an
85-primitive arena where the numpy interval method takes 0.6-1.7 ms (docs/performance.md).

A sensor that casts the same beams from pose after pose (a LIDAR) prepares them once as a
:class:`RayFan`: the beams' unit vectors and the sorted beam layout of the interval search are
computed at construction, and a cast only rotates the vectors by the yaw.
``RayFan(b).cast(o, yaw, ...)`` returns what ``cast_rays(o, yaw + b, ...,
directions=RayFan(b).directions(yaw))`` returns, bit for bit.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from omniant.core.types import FloatArray, IntArray, Scene

TWO_PI = 2.0 * np.pi
ANGLE_MARGIN = 1e-9
"""Widening (rad) of each primitive's angular interval; far above the ~1e-15 rad error of the
bearings, so no beam the exact solve would accept is left out."""
Method = Literal["auto", "interval", "dense"]

_NO_HIT = np.iinfo(np.int64).max


def _segment_t(
    px: FloatArray,
    py: FloatArray,
    sx: FloatArray,
    sy: FloatArray,
    cws: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Ray/segment distances (``inf`` where there is no hit) and ``den``, over any common shape.

    ``(px, py) = p - o``, ``(sx, sy) = (q - o) - (p - o)``, ``cws = (p - o) x s``, ``(dx, dy)`` the unit
    direction. Parallel pairs (``den == 0``) come out as misses here (their ``u`` is inf or nan)
    and are resolved by :func:`_collinear_t`.
    """
    den = dx * sy - dy * sx
    t = cws / den
    u = (px * dy - py * dx) / den
    hit = (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    return np.where(hit, t, np.inf), den


def _collinear_t(
    px: FloatArray, py: FloatArray, qx: FloatArray, qy: FloatArray, dx: FloatArray, dy: FloatArray
) -> FloatArray:
    """Distance along the ray to a segment parallel to it; ``inf`` unless it lies on the ray.

    ``(px, py) = p - o`` and ``(qx, qy) = q - o``. On the line when both cross products with ``d``
    are exactly 0.0; the hit is the segment point nearest the origin on the ray's side.
    """
    on_line = (px * dy - py * dx == 0.0) & (qx * dy - qy * dx == 0.0)
    tp = px * dx + py * dy
    tq = qx * dx + qy * dy
    hit = on_line & (np.maximum(tp, tq) >= 0.0)
    return np.where(hit, np.maximum(np.minimum(tp, tq), 0.0), np.inf)


def _circle_t(g: FloatArray, k: FloatArray) -> FloatArray:
    """Ray/disc distances from ``g = d.(c - o)`` and ``k = |c - o|^2 - r^2``; ``inf`` on a miss.

    ``t = k / (g + sqrt(g^2 - k))`` is the near root ``g - sqrt(g^2 - k)`` without cancellation.
    For ``k > 0`` it is >= 0 exactly when ``g^2 - k >= 0`` and ``g > 0`` (otherwise it is nan,
    negative, or +inf from a zero denominator, all misses). ``k <= 0`` (origin in the disc) is 0.
    """
    t = k / (g + np.sqrt(g * g - k))
    return np.where(k <= 0.0, 0.0, np.where(t >= 0.0, t, np.inf))


def cast_rays(
    origin: FloatArray,
    angles: FloatArray,
    scene: Scene,
    max_range: float,
    *,
    method: Method = "auto",
    directions: FloatArray | None = None,
) -> tuple[FloatArray, IntArray]:
    """Cast rays from one origin and return the first surface each meets.

    Args:
        origin: ``(2,)`` world position of the ray origin (m).
        angles: ``(N,)`` world bearings of the rays (rad), any order, any values.
        scene: the surfaces; primitive ``j`` is ``scene.segments[j]`` for ``j < M`` and
            ``scene.circles[j - M]`` otherwise.
        max_range: hits farther than this (m, inclusive bound) are misses; may be ``inf``.
        method: ``"auto"`` (the compiled kernel), ``"interval"`` or ``"dense"`` (numpy; the
            same results, see the module doc).
        directions: optional ``(2, N)`` unit vectors ``[cos(angles); sin(angles)]`` when the caller
            has them already (a sensor rotating fixed beams saves the trigonometry). They define
            the rays; ``angles`` only steer the candidate search, so the two need to agree to far
            better than ``ANGLE_MARGIN`` (1e-9 rad), not bit for bit.

    Returns:
        ``(ranges, index)``: ``(N,)`` float64 distances (``inf`` for a miss) and ``(N,)`` int64
        primitive indices (-1 for a miss).
    """
    o = np.asarray(origin, dtype=np.float64)
    a = np.asarray(angles, dtype=np.float64)
    if o.shape != (2,) or a.ndim != 1:
        raise ValueError(f"cast_rays: origin must be (2,) and angles (N,), got {o.shape} and {a.shape}")
    if not max_range >= 0.0:
        raise ValueError(f"cast_rays: max_range must be >= 0, got {max_range!r}")
    if method not in ("auto", "interval", "dense"):
        raise ValueError(f"cast_rays: method must be 'auto', 'interval' or 'dense', got {method!r}")
    if directions is None:
        directions = np.empty((2, a.shape[0]))
        np.cos(a, out=directions[0])
        np.sin(a, out=directions[1])
    elif directions.shape != (2, a.shape[0]):
        raise ValueError(f"cast_rays: directions must be (2, N) = (2, {a.shape[0]}), got {directions.shape}")
    n = a.shape[0]
    seg, cir = scene.segments, scene.circles
    m, k = seg.shape[0], cir.shape[0]
    if n == 0 or m + k == 0:
        return np.full(n, np.inf), np.full(n, -1, dtype=np.int64)
    if method == "auto":
        a0, ext, table = _layout(a)
        d = np.ascontiguousarray(directions, dtype=np.float64)
        return _compiled(o, None, d, a0, ext, table, seg, cir, float(max_range))
    with np.errstate(divide="ignore", invalid="ignore"):
        return _cast(o, a, directions, seg, cir, float(max_range), method)


def _compiled(
    o: FloatArray,
    rotation: tuple[FloatArray, FloatArray, float, float] | None,
    d: FloatArray | None,
    a0: float,
    ext: FloatArray,
    table: IntArray,
    seg: FloatArray,
    cir: FloatArray,
    max_range: float,
) -> tuple[FloatArray, IntArray]:
    """The ``"auto"`` cast: the compiled kernel (``raycast_kernels.cast``, loaded on first use).

    Directions are either ``d`` ``(2, N)`` or, with ``rotation = (cos_b, sin_b, c, s)``, formed in
    the kernel as :meth:`RayFan.directions` forms them.
    """
    from omniant.core import raycast_kernels  # first use: compiles or loads numba's cache

    if rotation is None:
        assert d is not None
        cos_b = sin_b = d[0]
        c = s = 0.0
        rotate = False
    else:
        cos_b, sin_b, c, s = rotation
        d = np.empty((2, cos_b.shape[0]))
        rotate = True
    n = d.shape[1]
    ranges = np.empty(n)
    index = np.empty(n, dtype=np.int64)
    raycast_kernels.cast(
        float(o[0]), float(o[1]), rotate, cos_b, sin_b, c, s, a0, ext, table,
        np.ascontiguousarray(seg, dtype=np.float64), np.ascontiguousarray(cir, dtype=np.float64),
        max_range, d[0], d[1], ranges, index,
    )  # fmt: skip
    return ranges, index


class RayFan:
    """``N`` beams fixed in a sensor frame, prepared once to be cast from pose after pose.

    ``angles`` ``(N,)`` are the sensor-frame bearings (rad, any order, finite). Construction
    computes their unit vectors and the sorted beam layout of the interval search; a cast only
    rotates the vectors by the yaw (4 vector operations instead of a cosine and a sine per beam).
    :meth:`cast` returns exactly what :func:`cast_rays` returns for the world bearings
    ``yaw + angles`` with ``directions=self.directions(yaw)``. The layout is that of the
    sensor-frame bearings; it differs from the world bearings' by the rounding of ``yaw + angle``,
    about ``1e-16 (|yaw| + pi)`` rad, far below ``ANGLE_MARGIN`` for any ``|yaw| < 1e5`` rad.
    """

    def __init__(self, angles: FloatArray) -> None:
        b = np.array(angles, dtype=np.float64)
        if b.ndim != 1 or b.shape[0] == 0 or not np.all(np.isfinite(b)):
            raise ValueError(f"RayFan: angles must be a non-empty finite (N,) array, got shape {b.shape}")
        b.flags.writeable = False
        self._angles: FloatArray = b
        self._cos, self._sin = np.cos(b), np.sin(b)
        self._a0, self._ext, self._table = _layout(b)

    @property
    def angles(self) -> FloatArray:
        """``(N,)`` sensor-frame bearings (rad), read-only."""
        return self._angles

    def directions(self, yaw: float) -> FloatArray:
        """``(2, N)`` world unit vectors ``R(yaw) [cos b; sin b]`` of the beams for a sensor yaw (rad)."""
        c, s = math.cos(yaw), math.sin(yaw)
        d = np.empty((2, self._angles.shape[0]))
        np.multiply(self._cos, c, out=d[0])
        d[0] -= self._sin * s
        np.multiply(self._sin, c, out=d[1])
        d[1] += self._cos * s
        return d

    def cast(
        self, origin: FloatArray, yaw: float, scene: Scene, max_range: float, *, method: Method = "auto"
    ) -> tuple[FloatArray, IntArray]:
        """Ranges ``(N,)`` and primitive indices ``(N,)`` of the beams from ``origin`` ``(2,)`` at
        sensor yaw ``yaw`` (rad); arguments and results as in :func:`cast_rays`."""
        o = np.asarray(origin, dtype=np.float64)
        if o.shape != (2,) or not max_range >= 0.0 or method not in ("auto", "interval", "dense"):
            # the same checks and messages as cast_rays
            return cast_rays(o, self._angles, scene, max_range, method=method)
        yaw = float(yaw)
        n = self._angles.shape[0]
        seg, cir = scene.segments, scene.circles
        if seg.shape[0] + cir.shape[0] == 0:
            return np.full(n, np.inf), np.full(n, -1, dtype=np.int64)
        a0 = yaw + self._a0  # = float(yaw + angles[0]), the bearing cast_rays would take
        if method == "auto":
            rotation = (self._cos, self._sin, math.cos(yaw), math.sin(yaw))
            return _compiled(o, rotation, None, a0, self._ext, self._table, seg, cir, float(max_range))
        d = self.directions(yaw)
        with np.errstate(divide="ignore", invalid="ignore"):
            return _cast(o, (a0, self._ext, self._table), d, seg, cir, float(max_range), method)


def _layout(a: FloatArray) -> tuple[float, FloatArray, IntArray]:
    """Beam layout of the interval search: ``a0 = a[0]``, ``ext`` ``(2N,)`` and ``table`` ``(2N,)``.

    ``ext`` holds the bearings relative to ``a0``, sorted (reduced mod 2 pi first unless they are
    already sorted and span less than a turn), then the same one turn up, so that an interval
    crossing 2 pi is one contiguous run of positions; ``table`` maps a position to its beam.
    """
    n = a.shape[0]
    a0 = float(a[0])
    rel = a - a0
    if n > 1 and (rel[-1] >= TWO_PI or not (a[1:] >= a[:-1]).all()):
        rel = rel % TWO_PI
        order = np.argsort(rel, kind="stable")
        rel = rel[order]
    else:
        order = np.arange(n)
    return a0, np.concatenate((rel, rel + TWO_PI)), np.concatenate((order, order))


def _cast(
    o: FloatArray,
    layout: tuple[float, FloatArray, IntArray] | FloatArray,
    d: FloatArray,
    seg: FloatArray,
    cir: FloatArray,
    max_range: float,
    method: Method,
) -> tuple[FloatArray, IntArray]:
    """Body of :func:`cast_rays` for a non-empty scene and beam set (floating-point errors off).

    ``layout`` is either the ``(N,)`` world bearings or their :func:`_layout` computed already
    (by a :class:`RayFan`), which only the interval method reads.

    Primitives are handled together as ``M + K`` rows, a circle being a zero-length segment
    ``p = q = c`` with a radius; all coordinates are relative to the origin.
    """
    n, m, k = d.shape[1], seg.shape[0], cir.shape[0]
    mk = m + k
    ranges = np.empty(n)
    ranges.fill(np.inf)
    # Rows of A, one column per primitive: p - o, q - p, (p - o) x (q - p), |closest - o|^2 - r^2.
    pq = np.concatenate((seg[:, 0:2], cir[:, 0:2], seg[:, 2:4], cir[:, 0:2])) - o
    X, Y = pq[:, 0], pq[:, 1]
    A = np.empty((6, mk))
    px, py, sx, sy, cws, ck = A
    px[:], py[:] = X[:mk], Y[:mk]
    np.subtract(X[mk:], px, out=sx)
    np.subtract(Y[mk:], py, out=sy)
    np.subtract(px * sy, py * sx, out=cws)
    rad = np.concatenate((np.zeros(m), cir[:, 2]))
    dx, dy = d[0], d[1]

    # Cull: distance from the origin to the closest point of each primitive, with a margin so
    # rounding in the cull can only keep primitives, never drop one the solve would accept.
    ss = sx * sx + sy * sy
    h = np.fmin(np.fmax((px * sx + py * sy) / -ss, 0.0), 1.0)  # circles: 0 / -0 -> nan -> 0
    ex, ey = px + h * sx, py + h * sy
    e2 = ex * ex + ey * ey  # circles: exactly |c - o|^2
    np.subtract(e2, rad * rad, out=ck)
    cen = np.sqrt(e2)
    dist = cen - rad
    keep = dist <= max_range * (1.0 + 1e-9) + 1e-12
    if method == "dense":
        return _dense(A, m, X[mk : mk + m], Y[mk : mk + m], dx, dy, max_range)

    # Angular interval [lo, lo + width] of each primitive, as seen from the origin. For a
    # segment the sign of (p - o) x (q - o) = cws says which endpoint bearing comes first; a
    # circle spans its centre bearing +- asin(r / |c - o|).
    a0, ext, table = _layout(layout) if isinstance(layout, np.ndarray) else layout
    full = dist <= 1e-6 * (1.0 + abs(float(o[0])) + abs(float(o[1])))
    bearing = np.arctan2(Y, X)
    a1, a2 = bearing[:mk], bearing[mk:]
    half = np.arcsin(np.fmin(rad / cen, 1.0))
    lo = np.where(cws >= 0.0, a1, a2) - half
    width = np.abs(np.fmod(a2 - a1 + 3.0 * np.pi, TWO_PI) - np.pi) + (half + half)

    # Run of primitive j: positions with lo_j < ext <= lo_j + width_j (both bounds widened by
    # ANGLE_MARGIN, so a beam exactly at a bound is outside the true interval). Culled primitives
    # get the empty run, primitives touching the origin the run [0, n) of every beam.
    shift = TWO_PI * math.ceil((abs(a0) + 4.0 * np.pi) / TWO_PI)  # makes fmod's argument positive
    lo_rel = np.fmod(lo + (shift - a0 - ANGLE_MARGIN), TWO_PI)
    hi_rel = lo_rel + (width + 2.0 * ANGLE_MARGIN)
    lo_q = np.where(keep & ~full, lo_rel, -1.0)
    hi_q = np.where(full, ext[n - 1], np.where(keep, hi_rel, -1.0))
    bounds = ext.searchsorted(np.concatenate((lo_q, hi_q)), side="right")
    start, count = bounds[:mk], bounds[mk:] - bounds[:mk]
    ends = count.cumsum()
    total = int(ends[-1])
    if total == 0:
        return ranges, np.full(n, -1, dtype=np.int64)

    # Candidate pairs, grouped by primitive (segments first): run position i of primitive j is
    # beam table[start_j + i]; prim holds the primitive's index in [segments..., circles...].
    pos = np.arange(total) + (start - (ends - count)).repeat(count)
    beam = table[pos]
    prim = np.arange(mk).repeat(count)
    n_seg = int(ends[m - 1]) if m else 0

    t = np.empty(total)
    if n_seg:
        bs = beam[:n_seg]
        sdx, sdy = dx[bs], dy[bs]
        spx, spy, ssx, ssy, scw = A[:5, :m].repeat(count[:m], axis=1)
        ts, den = _segment_t(spx, spy, ssx, ssy, scw, sdx, sdy)
        if not den.all():  # some beam exactly parallel to some segment
            par = np.flatnonzero(den == 0.0)
            jp = prim[par]
            tp = _collinear_t(px[jp], py[jp], X[mk + jp], Y[mk + jp], sdx[par], sdy[par])
            ts[par] = np.minimum(ts[par], tp)
        t[:n_seg] = ts
    if n_seg < total:
        bc = beam[n_seg:]
        cpx, cpy, _, _, _, cck = A[:, m:].repeat(count[m:], axis=1)
        t[n_seg:] = _circle_t(dx[bc] * cpx + dy[bc] * cpy, cck)

    # Per-beam minimum, then the lowest primitive index among the candidates that attain it.
    t[t > max_range] = np.inf
    np.minimum.at(ranges, beam, t)
    tie = np.where(t == ranges[beam], prim, _NO_HIT)
    best = np.empty(n, dtype=np.int64)
    best.fill(_NO_HIT)
    np.minimum.at(best, beam, tie)
    return ranges, np.where(ranges < np.inf, best, -1)


def _dense(
    A: FloatArray,
    m: int,
    qx: FloatArray,
    qy: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    max_range: float,
) -> tuple[FloatArray, IntArray]:
    """``(N, M + K)`` broadcast of the exact formulas; ``argmin`` keeps the lowest index on ties.

    ``A`` holds the per-primitive rows of :func:`_cast`, ``qx, qy`` the segments' ``q - o``.
    """
    px, py, sx, sy, cws, ck = A[:, :m]
    cdx, cdy = dx[:, None], dy[:, None]
    ts, den = _segment_t(px, py, sx, sy, cws, cdx, cdy)
    parallel = den == 0.0
    if parallel.any():
        ts = np.minimum(ts, np.where(parallel, _collinear_t(px, py, qx, qy, cdx, cdy), np.inf))
    cpx, cpy, _, _, _, ck = A[:, m:]
    tc = _circle_t(cdx * cpx + cdy * cpy, ck)
    t = np.concatenate((ts, tc), axis=1)
    t[t > max_range] = np.inf
    j = np.argmin(t, axis=1)
    ranges = t[np.arange(t.shape[0]), j]
    return ranges, np.where(ranges < np.inf, j, -1)
