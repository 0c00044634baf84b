"""The ray test of MDVO's step, compiled and three-valued: the twin of ``mdvo._ray_test`` (a candidate's
ray enters a widened disk, within a horizon) and of ``Obstacles.contains``, for ``mdvo_kernels``.

**Certified, not copied.** The numpy code takes the products ``v . c`` (and ``v . v_o``) from a
``(C, 2) @ (2, K)`` product, which BLAS may round with a fused multiply-add, in an order that
depends on the shapes; a kernel sums the two products plainly. Any rounding of a 2-term sum lies
within 4.4e-16 of ``|a| + |b|`` of the exact one, so a kernel carries ``DOT_TOL = 1e-12`` of it (and
``ROUND_TOL`` per later rounding) through to the two sides of each comparison: ``s > 0``, ``s^2 >
|w|^2 lim``, the horizon's ``s - tau |w|^2 <= sqrt(s^2 - |w|^2 lim)``, the goal's ``-2 g . c + lim +
|g|^2 < 0``. A comparison is ``TRUE`` or ``FALSE`` only where that margin cannot change it (then
numpy's outcome is the same), else ``UNSURE``: a ray that grazes a disk. Products with an exact zero
factor are exact; products that may have underflowed are ``UNSURE``.

Imported on first use (``omniant.core.jit``); ``tests/avoidance/test_step_kernels.py`` compares the
tests with ``mdvo._ray_test`` on random scenes, with and without horizon and moving obstacles.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.avoidance.view_kernels import FALSE, TRUE, UNSURE
from omniant.core.jit import njit

__all__ = ["contains_one", "mark_moving", "mark_static", "moving_any", "ray_one", "static_any", "static_one"]

DOT_TOL = 1e-12
"""Bound on a 2-term product's difference between BLAS and the plain sum, relative to ``|a| + |b|``."""
ROUND_TOL = 1e-15
"""Allowance for one rounding of a value, relative to its magnitude (2.2e-16 would do)."""
TINY = 1e-280
"""Products below this in magnitude may have lost bits to underflow: ``UNSURE`` unless exact zeros."""


@njit
def _dot_err(a: float, b: float, f1: float, f2: float, f3: float, f4: float) -> float:
    """Bound on how far BLAS's ``f1 f2 + f3 f4`` may lie from the plain ``a + b`` (``a = f1 f2``,
    ``b = f3 f4``): 0 where both are exact zeros (a zero factor), -1 where underflow may have lost bits."""
    mag = abs(a) + abs(b)
    if mag >= TINY:
        return DOT_TOL * mag
    if mag != 0.0 or (f1 != 0.0 and f2 != 0.0) or (f3 != 0.0 and f4 != 0.0):
        return -1.0
    return 0.0


@njit
def ray_one(
    vx: float, vy: float, vv: float, cx: float, cy: float, lim: float, ox: float, oy: float, h: float
) -> int:
    """``mdvo._ray_test`` of candidate ``(vx, vy)`` (``vv = |v|^2``) against one disk (``lim = |c|^2 -
    R^2``) moving at ``(ox, oy)``, within horizon ``h`` if ``h > 0``; three-valued."""
    a = vx * cx
    b = vy * cy
    s = a + b  # v . c, which BLAS computes within es of this
    es = _dot_err(a, b, vx, cx, vy, cy)
    if es < 0.0:
        return UNSURE
    q = ox * cx + oy * cy
    s -= q
    if es > 0.0:
        es += ROUND_TOL * (abs(s) + abs(q))
    pa = vx * ox
    pb = vy * oy
    p = pa + pb  # v . v_o, which BLAS computes within ep of this
    ep = _dot_err(pa, pb, vx, ox, vy, oy)
    if ep < 0.0:
        return UNSURE
    ww = vv - 2.0 * p + (ox * ox + oy * oy)  # |v - v_o|^2
    ew = 2.0 * ep + ROUND_TOL * (vv + 2.0 * abs(p) + ox * ox + oy * oy) if ep > 0.0 else 0.0
    if not (math.isfinite(s) and math.isfinite(ww) and math.isfinite(lim)):
        return UNSURE
    # s > 0
    if s - es > 0.0:
        out = TRUE
    elif s + es <= 0.0:
        return FALSE
    else:
        out = UNSURE
    # s^2 > |w|^2 lim
    rhs = ww * lim
    ss = s * s
    m = 0.0
    if es > 0.0:
        m += (2.0 * abs(s) + es) * es + ROUND_TOL * ss
    if ew > 0.0:
        m += ew * abs(lim) + ROUND_TOL * abs(rhs)
    if m == 0.0:
        if not (ss > rhs):
            return FALSE
    else:
        m += ROUND_TOL * (ss + abs(rhs))
        diff = ss - rhs
        if diff < -m:
            return FALSE
        if not (diff > m):
            out = UNSURE
    if h > 0.0:  # entered within h: s - h |w|^2 <= sqrt(s^2 - rhs)
        lin = s - h * ww
        disc = ss - rhs
        disc = max(disc, 0.0)
        sq = math.sqrt(disc)
        mc = 0.0
        if es > 0.0 or ew > 0.0:
            mc = es + h * ew + ROUND_TOL * (abs(s) + h * abs(ww))
        if m > 0.0:
            mc += (min(m / sq, math.sqrt(m)) if sq > 0.0 else math.sqrt(m)) + ROUND_TOL * sq
        if mc == 0.0:
            if not (lin <= sq):
                return FALSE
        else:
            mc += ROUND_TOL * (abs(lin) + sq)
            if lin - sq > mc:
                return FALSE
            if not (sq - lin > mc):
                out = UNSURE
    return out


@njit
def static_one(vx: float, vy: float, vv: float, cx: float, cy: float, lim: float, h: float) -> int:
    """``ray_one`` with ``v_o = 0`` (then ``|w|^2 = |v|^2 = vv`` exactly), lean: the test the step
    spends its time in."""
    a = vx * cx
    b = vy * cy
    mag = abs(a) + abs(b)
    if mag < TINY and not ((vx == 0.0 or cx == 0.0) and (vy == 0.0 or cy == 0.0)):
        return UNSURE  # underflow may have lost bits of v . c
    s = a + b
    es = DOT_TOL * mag
    if s <= -es:  # moving away or tangentially (NaN goes on, to UNSURE)
        return FALSE
    rhs = vv * lim
    ss = s * s
    if es == 0.0:  # v . c exact: so is everything
        if not (s > 0.0 and ss > rhs):
            return FALSE
        return TRUE if h <= 0.0 or s - h * vv <= math.sqrt(max(ss - rhs, 0.0)) else FALSE
    m = (2.0 * abs(s) + es) * es + ROUND_TOL * (2.0 * ss + abs(rhs))
    diff = ss - rhs
    if diff < -m:
        return FALSE
    if not (s > es and diff > m):
        return UNSURE
    if h <= 0.0:
        return TRUE
    lin = s - h * vv
    sq = math.sqrt(diff)
    mc = es + ROUND_TOL * (abs(s) + h * vv) + min(m / sq, math.sqrt(m)) + ROUND_TOL * (2.0 * sq + abs(lin))
    if lin - sq > mc:
        return FALSE
    if sq - lin > mc:
        return TRUE
    return UNSURE


@njit
def static_any(
    vx: float, vy: float, vv: float, cx: np.ndarray, cy: np.ndarray, lim: np.ndarray, n: int, h: float
) -> int:
    """Some static disk ``j < n`` (centroids ``cx, cy``, ``lim = |c|^2 - R^2``) blocks the candidate
    ``(vx, vy)`` (``vv = |v|^2``): the any-hit of ``static_one``, three-valued."""
    out = FALSE
    for j in range(n):
        t = static_one(vx, vy, vv, cx[j], cy[j], lim[j], h)
        if t == TRUE:
            return TRUE
        if t == UNSURE:
            out = UNSURE
    return out


ARC_TOL = 1e-4
"""Candidates farther than the cone's half angle plus this (rad) from a disk's direction are not tested
against it: there ``s < 0`` or ``s^2 - |v|^2 lim < -|v|^2 |c|^2 sin(ARC_TOL) sin(2 alpha + ARC_TOL)``,
some 1e-8 of the terms, far beyond any rounding (4.4e-16)."""


@njit
def mark_static(
    cand: np.ndarray, vv: np.ndarray, ux: float, uy: float, cx: np.ndarray, cy: np.ndarray,
    lim: np.ndarray, radius: np.ndarray, n: int, h: float, only: np.ndarray, state: np.ndarray,
) -> None:  # fmt: skip
    """Mark in ``state`` ``(C,)`` (``TRUE`` blocked, ``UNSURE``, else as it was) the candidates ``cand``
    (``C`` directions ``2 pi k / C`` about ``(ux, uy)``, ``candidate_offsets``; ``vv = |v|^2``) that one
    of the static disks ``j < n`` (widened radius ``radius``) blocks within ``h`` (``static_one``),
    among those flagged in ``only`` (empty: all).

    A disk blocks only candidates within its cone (half angle ``asin(R / |c|)``, or the half plane
    ``pi / 2`` from inside), a contiguous run of indices about its direction: only those (widened by
    ``ARC_TOL``) are tested."""
    nc = cand.shape[0]
    step = 2.0 * math.pi / nc
    pick = only.shape[0] > 0
    for j in range(n):
        x, y = cx[j], cy[j]
        d = math.sqrt(x * x + y * y)
        alpha = math.asin(radius[j] / d) if lim[j] > 0.0 and d > radius[j] else 0.5 * math.pi
        u = math.atan2(ux * y - uy * x, ux * x + uy * y) / step
        a = (alpha + ARC_TOL) / step
        lo, hi = 0, nc - 1
        if math.isfinite(u) and math.isfinite(a) and 2.0 * a + 1.0 < nc:
            lo, hi = math.ceil(u - a), math.floor(u + a)
        for kk in range(lo, hi + 1):
            i = kk % nc
            if state[i] == TRUE or (pick and not only[i]):
                continue
            t = static_one(cand[i, 0], cand[i, 1], vv[i], x, y, lim[j], h)
            if t != FALSE:
                state[i] = t


@njit
def mark_moving(
    cand: np.ndarray, vv: np.ndarray, cx: np.ndarray, cy: np.ndarray, lim: np.ndarray, ox: np.ndarray,
    oy: np.ndarray, n: int, h: float, state: np.ndarray,
) -> None:  # fmt: skip
    """``mark_static`` for disks moving at ``(ox, oy)`` (``ray_one``), every candidate tested (a moving
    disk's candidates need not be one run)."""
    for j in range(n):
        for i in range(cand.shape[0]):
            if state[i] != TRUE:
                t = ray_one(cand[i, 0], cand[i, 1], vv[i], cx[j], cy[j], lim[j], ox[j], oy[j], h)
                if t != FALSE:
                    state[i] = t


@njit
def moving_any(
    vx: float, vy: float, vv: float, cx: np.ndarray, cy: np.ndarray, lim: np.ndarray, ox: np.ndarray,
    oy: np.ndarray, n: int, h: float,
) -> int:  # fmt: skip
    """``ray_one`` of the candidate against disks ``j < n`` moving at ``(ox, oy)``: some blocks it."""
    out = FALSE
    for j in range(n):
        t = ray_one(vx, vy, vv, cx[j], cy[j], lim[j], ox[j], oy[j], h)
        if t == TRUE:
            return TRUE
        if t == UNSURE:
            out = UNSURE
    return out


@njit
def contains_one(gx: float, gy: float, cx: float, cy: float, lim: float) -> int:
    """``Obstacles.contains`` for one disk: ``(-2 g) . c + lim + |g|^2 < 0``, three-valued."""
    a = cx * (-2.0 * gx)
    b = cy * (-2.0 * gy)
    e = _dot_err(a, b, cx, -2.0 * gx, cy, -2.0 * gy)
    if e < 0.0:
        return UNSURE
    mv = a + b
    val = mv + lim
    val += gx * gx + gy * gy
    if not math.isfinite(val):
        return FALSE if val == math.inf and math.isfinite(mv) else UNSURE
    if e == 0.0:
        return TRUE if val < 0.0 else FALSE
    e += ROUND_TOL * (abs(mv) + abs(lim) + gx * gx + gy * gy + abs(val))
    if val < -e:
        return TRUE
    if val >= e:
        return FALSE
    return UNSURE
