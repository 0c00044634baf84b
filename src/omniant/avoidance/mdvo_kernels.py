"""Compiled kernels of the controller's MDVO step: ``mdvo.decide`` and ``Obstacles.contains``, with
their field-of-view test (``mdvo._seen``) and ray test (``mdvo._ray_test``), three-valued.

**Same decisions, certified.** The numpy code computes two kinds of values a kernel cannot reproduce
bit for bit, and both only ever enter comparisons:

- ``numpy.arctan2`` and ``numpy.arcsin`` are SIMD implementations, within a few ulps of the C
  library's that a kernel calls. A bearing is first compared by its cosine (``cos(bearing) = (r .
  u_yaw) / |r|`` against the cosine of the bound, by the exact identities of ``half_angle +
  asin(r / d)``; cosine is 1-Lipschitz, so a gap of ``COS_TOL`` in cosine is at least as wide in
  angle), and only within ``COS_TOL`` by the angles themselves, computed as numpy's code computes
  them, certified outside ``ANGLE_TOL`` (1e-11 rad; the libraries differ by about 1e-15).
- The ray test's products ``v . c`` (and ``v . v_o``) come from a ``(C, 2) @ (2, K)`` product, which
  BLAS may round with a fused multiply-add, in an order that depends on the shapes; a kernel sums the
  two products plainly. Any rounding of a 2-term sum lies within 4.4e-16 of ``|a| + |b|`` of the
  exact one, so a kernel carries ``DOT_TOL`` (1e-12) of it, and ``ROUND_TOL`` per later rounding,
  through to both sides of each comparison: ``s > 0``, ``s^2 > |w|^2 lim``, the horizon's ``s - tau
  |w|^2 <= sqrt(s^2 - |w|^2 lim)``, the goal's ``-2 g . c + lim + |g|^2 < 0``. Products with an
  exact zero factor are exact; products that may have underflowed are ``UNSURE``.

A test is ``TRUE`` or ``FALSE`` only where its margin cannot change it (then numpy's outcome is the
same), else ``UNSURE``. Everything else is the numpy code's operations in its order (no fastmath),
the same numbers. A step whose outcome hangs on an ``UNSURE`` test is decided by the numpy code
itself (``decide_step`` falls back to ``mdvo.decide``), so the decisions are the numpy code's in
every case; on the recorded runs of the presets that happens in none of the cycles (it takes an
exact tie: a ray that grazes a disk, a disk centred on the edge of a view).

The same three-valued ray tests also serve the time-aware avoidance (``avoidance.timed``), which
tests every candidate speed against the step's ``Obstacles``: ``ray_mask`` and the wrappers
``blocks``, ``blocks_outside_view`` and ``blocks_hidden_within`` give the masks of the methods of those
names, and fall back to the methods themselves where a test is ``UNSURE``; ``build_obstacles`` makes
the ``Obstacles`` they test (``mdvo._obstacles``, bit for bit, or ``mdvo._obstacles`` itself).
``ray_mask`` leaves out the tests that a disk's cone (as seen from the robot) and its nearest distance
prove ``FALSE``, with the same status and mask as testing them (the proof in its docstring; the
unpruned kernel is the twin in ``tests/avoidance/reference_ray_mask.py``).

Why this file is over 400 lines: numba caches a kernel by its own file only, so a kernel that calls
a kernel of another file would go on running that one's old code from the cache after it changed;
``decide``, ``ray_mask`` and everything they call therefore live here (``memory_kernels`` likewise for
the memory).

Imported on first use (``omniant.core.jit``). The numpy code stays in ``omniant.avoidance.mdvo``
(the fallback); ``tests/avoidance/test_step_kernels.py`` compares the two on seeded random scenes.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.avoidance.mdvo import Obstacles, _obstacles
from omniant.avoidance.mdvo import decide as decide_numpy
from omniant.avoidance.params import AvoidanceParams
from omniant.core.jit import njit
from omniant.core.types import BoolArray, Clusters, FloatArray

__all__ = [
    "ANGLE_TOL", "COS_TOL", "FALSE", "TRUE", "UNSURE", "Decided", "blocks", "blocks_hidden_within",
    "blocks_outside_view", "build_obstacles", "contains_one", "decide", "decide_step", "moving_any",
    "obstacle_arrays", "ray_mask", "ray_one", "seen_one", "seen_row", "static_any", "static_one",
]  # fmt: skip

TWO_PI = 2.0 * math.pi
TRUE = 1
FALSE = 0
UNSURE = -1
ANGLE_TOL = 1e-11
"""Angles closer than this (rad) to the bound they are compared with are ``UNSURE``."""
COS_TOL = 1e-9
"""Cosines closer than this to the bound they are compared with go to the angle test (``atan2``)."""


DOT_TOL = 1e-12
"""Bound on a 2-term product's difference between BLAS and the plain sum, relative to ``|a| + |b|``."""
ROUND_TOL = 1e-15
"""Allowance for one rounding of a value, relative to its magnitude (2.2e-16 would do)."""
TINY = 1e-280
"""Products below this in magnitude may have lost bits to underflow: ``UNSURE`` unless exact zeros."""


@njit
def _cos_test(cb: float, ca: float, sa: float) -> int:
    """An angle of cosine ``cb`` (in ``[0, pi]``) against a bound of cosine ``ca`` and sine ``sa``
    (``sa > 0``: the bound lies in ``(0, pi)``): ``TRUE`` below it, ``FALSE`` above, ``UNSURE`` within
    ``COS_TOL`` (cosine is 1-Lipschitz, so a cosine gap is at least as wide in angle)."""
    if not (sa > COS_TOL):
        return UNSURE
    if cb >= ca + COS_TOL:
        return TRUE
    if cb <= ca - COS_TOL:
        return FALSE
    return UNSURE


@njit
def seen_row(
    x: float, y: float, r: float, fx: float, fy: float, yaw: float, half: float, reach: float, cw: float,
    sw: float, ch: float, sh: float,
) -> int:  # fmt: skip
    """``mdvo._seen`` of one finite disk (centre ``(x, y)``, radius ``r``) in one field of view (a row
    of ``memory.view_table``: ``cw, sw, ch, sh`` the cosines and sines of its yaw and half angle),
    three-valued.

    The bearing test ``|wrap(atan2 - yaw)| <= half + asin(rho)`` (``rho = min(r / d, 1)``) is first
    judged by cosines, ``cos(bearing) = (r_s . u_yaw) / d`` against ``cos(half + asin(rho))``, and by
    the angles themselves only where that is within ``COS_TOL``. Only scalars: a call with arrays
    costs a kernel far more than this test."""
    rx = x - fx if fx != 0.0 else x
    ry = y - fy if fy != 0.0 else y
    d = rx * rx
    d += ry * ry
    d = math.sqrt(d)
    if d <= r:
        return TRUE
    if not (d - r <= reach):
        return FALSE
    if half >= math.pi and r >= 0.0:  # |wrap(.)| <= pi <= half + asin(rho): seen
        return TRUE
    rho = min(r / d, 1.0)
    q = math.sqrt((1.0 - rho) * (1.0 + rho))  # cos(asin(rho)), accurate near rho = 1
    t = _cos_test((rx * cw + ry * sw) / d, ch * q - sh * rho, sh * q + ch * rho)
    if t != UNSURE:
        return t
    b = math.atan2(ry, rx)  # near the edge: the angles, as numpy's code computes them
    if yaw != 0.0:
        b -= yaw
    b += math.pi
    b %= TWO_PI
    b -= math.pi
    b = abs(b)
    a = math.asin(rho) + half
    if b <= a - ANGLE_TOL:
        return TRUE
    if b > a + ANGLE_TOL:
        return FALSE
    return UNSURE


@njit
def seen_one(x: float, y: float, r: float, table: np.ndarray) -> int:
    """``mdvo._seen`` of one disk in the fields of view ``table`` (``memory.view_table``): some
    ``seen_row``, three-valued (a non-finite disk is ``UNSURE``)."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(r)):
        return UNSURE
    out = FALSE
    for f in range(table.shape[0]):
        t = seen_row(x, y, r, table[f, 0], table[f, 1], table[f, 2], table[f, 3], table[f, 4], table[f, 5],
                     table[f, 6], table[f, 7], table[f, 8])  # fmt: skip
        if t == TRUE:
            return TRUE
        if t == UNSURE:
            out = UNSURE
    return out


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


@njit
def select(
    px: float, py: float, hx: float, hy: float, infeasible: np.ndarray, offsets: np.ndarray,
    abs_offsets: np.ndarray, path_weight: float,
) -> int:  # fmt: skip
    """``mdvo._select``: the least-cost feasible candidate (first of equal costs), -1 if none."""
    n = infeasible.shape[0]
    if not infeasible[0]:
        return 0
    use_dev = path_weight > 0.0 and (hx != 0.0 or hy != 0.0)
    phi = math.atan2(px * hy - py * hx, px * hx + py * hy) if use_dev else 0.0
    best = math.inf
    k = -1
    for i in range(n):
        if infeasible[i]:
            continue
        cost = abs_offsets[i]
        if use_dev:
            dev = offsets[i] - phi
            dev += math.pi
            dev %= TWO_PI
            dev -= math.pi
            dev = abs(dev)
            dev *= path_weight
            cost = abs_offsets[i] + dev
        if k < 0 or cost < best:
            best = cost
            k = i
    return k


@njit
def _static_pass(
    cand: np.ndarray, vv: np.ndarray, cx: np.ndarray, cy: np.ndarray, lim: np.ndarray, gated: np.ndarray,
    n: int, h: float, out_of_view: np.ndarray, split: bool, state: np.ndarray,
) -> None:  # fmt: skip
    """Update ``state`` ``(C,)`` (three-valued, any hit so far) with the static disks ``j < n`` within
    ``h`` (``static_one``); a disk flagged ``gated`` counts only for the candidates ``out_of_view``
    if ``split``. One call per list: the loop over pairs stays in one function."""
    for i in range(cand.shape[0] if n > 0 else 0):
        if state[i] == TRUE:
            continue
        vx, vy, w2 = cand[i, 0], cand[i, 1], vv[i]
        free = not split or not out_of_view[i]  # the gated disks do not count (in view)
        t = state[i]
        for j in range(n):
            if split and gated[j] and free:
                continue
            u = static_one(vx, vy, w2, cx[j], cy[j], lim[j], h) if h > 0.0 else static_one(
                vx, vy, w2, cx[j], cy[j], lim[j], 0.0
            )
            if u == TRUE:
                t = TRUE
                break
            if u == UNSURE:
                t = UNSURE
        state[i] = t


@njit
def _moving_pass(
    cand: np.ndarray, vv: np.ndarray, cx: np.ndarray, cy: np.ndarray, lim: np.ndarray, ox: np.ndarray,
    oy: np.ndarray, n: int, h: float, state: np.ndarray,
) -> None:  # fmt: skip
    """``_static_pass`` for disks moving at ``(ox, oy)`` (``ray_one``)."""
    for i in range(cand.shape[0] if n > 0 else 0):
        if state[i] == TRUE:
            continue
        t = state[i]
        for j in range(n):
            u = ray_one(cand[i, 0], cand[i, 1], vv[i], cx[j], cy[j], lim[j], ox[j], oy[j], h)
            if u == TRUE:
                t = TRUE
                break
            if u == UNSURE:
                t = UNSURE
        state[i] = t


@njit
def decide(
    px: float, py: float, norm: float, speed: float, hx: float, hy: float,
    cen: np.ndarray, rad: np.ndarray, vel: np.ndarray, view: np.ndarray, consts: np.ndarray,
    mcen: np.ndarray, mrad: np.ndarray, blind: np.ndarray, out_of_view: np.ndarray, flank: float,
    tables: np.ndarray, goal: bool, gx: float, gy: float,
) -> tuple[int, int, int, int, int, int, int, int, np.ndarray]:  # fmt: skip
    """``mdvo.decide`` (with ``norm = hypot(px, py)``, ``speed = min(norm, cruise) > 0``) and, if
    ``goal``, ``Obstacles.contains((gx, gy))``. ``view``: the fields of view (``memory.view_table``);
    ``consts``: the robot radius, ``warning_zone_m``, ``safety_factor``, ``safety_margin_m``,
    ``time_horizon_s`` and ``path_weight``; ``tables`` ``(4, C)``: the candidates' offsets, their
    absolute values, cosines and sines. An empty ``blind`` or ``out_of_view`` stands for None, and so
    do empty remembered arrays.

    Returns ``(status, index, look_index, n_considered, n_remembered, n_blind, has_obstacles,
    contains, candidates)``; ``status`` is ``UNSURE`` when some test could not be certified (the
    caller then runs ``mdvo.decide``), else ``TRUE``; ``contains`` is three-valued (``FALSE`` without
    a goal). The loops over obstacles call only functions of scalars (a call with arrays costs a
    kernel more than a test)."""
    robot_radius, warning_zone, safety_factor = consts[0], consts[1], consts[2]
    safety_margin, horizon, path_weight = consts[3], consts[4], consts[5]
    offsets, abs_offsets, cos_k, sin_k = tables[0], tables[1], tables[2], tables[3]
    nc = cos_k.shape[0]
    cand = np.empty((nc, 2))
    if speed == norm:
        ux, uy = px, py
    else:
        ux, uy = speed * px / norm, speed * py / norm
    for i in range(nc):
        cand[i, 0] = cos_k[i] * ux - sin_k[i] * uy
        cand[i, 1] = sin_k[i] * ux + cos_k[i] * uy
    # the considered obstacles (mdvo._obstacles): this step's static clusters, the remembered ones
    # hidden (in no field of view: within ``near`` for every candidate), the remembered ones (for the
    # candidates out of view, if ``out_of_view``); the moving clusters apart
    k = cen.shape[0]
    m = mrad.shape[0]
    nf = view.shape[0]
    ocx, ocy, olim = np.empty(k + m), np.empty(k + m), np.empty(k + m)
    gated = np.zeros(k + m, dtype=np.bool_)
    hcx, hcy, hlim = np.empty(m), np.empty(m), np.empty(m)
    vcx, vcy, vlim, vox, voy = np.empty(k), np.empty(k), np.empty(k), np.empty(k), np.empty(k)
    split = out_of_view.shape[0] > 0
    near = flank if horizon <= 0.0 else min(horizon, flank)
    no = nv = nh = n_cons = nr = 0
    contains = FALSE
    for j in range(k if nf > 0 else 0):
        cx, cy, r = cen[j, 0], cen[j, 1], rad[j]
        c2 = cx * cx
        c2 += cy * cy
        if not (math.sqrt(c2) - r <= warning_zone):
            continue
        t = FALSE if math.isfinite(cx) and math.isfinite(cy) and math.isfinite(r) else UNSURE
        for f in range(nf if t == FALSE else 0):  # in some field of view (seen_row)
            u = seen_row(cx, cy, r, view[f, 0], view[f, 1], view[f, 2], view[f, 3], view[f, 4], view[f, 5],
                         view[f, 6], view[f, 7], view[f, 8])  # fmt: skip
            if u == TRUE:
                t = TRUE
                break
            if u == UNSURE:
                t = UNSURE
        if t == UNSURE:
            return UNSURE, -1, -1, 0, 0, 0, 0, FALSE, cand
        if t == FALSE:
            continue
        w = r + robot_radius
        w *= safety_factor
        w += safety_margin
        lim = c2 - w * w
        n_cons += 1
        if goal and contains != TRUE:
            u = contains_one(gx, gy, cx, cy, lim)
            contains = u if u != FALSE else contains
        if vel[j, 0] != 0.0 or vel[j, 1] != 0.0:
            vcx[nv], vcy[nv], vlim[nv], vox[nv], voy[nv] = cx, cy, lim, vel[j, 0], vel[j, 1]
            nv += 1
        else:  # v_o = 0: the static test gives the moving one's outcome (its v_o terms are zeros)
            ocx[no], ocy[no], olim[no] = cx, cy, lim
            no += 1
    for j in range(m):
        cx, cy, r = mcen[j, 0], mcen[j, 1], mrad[j]
        m2 = cx * cx
        m2 += cy * cy
        if not (math.sqrt(m2) - r <= warning_zone):
            continue
        w = (r + robot_radius) * safety_factor + safety_margin
        lim = m2 - w * w
        nr += 1
        if goal and contains != TRUE:
            u = contains_one(gx, gy, cx, cy, lim)
            contains = u if u != FALSE else contains
        ocx[no], ocy[no], olim[no], gated[no] = cx, cy, lim, split
        no += 1
        if nf == 0 or not split or flank <= 0.0:
            continue
        t = FALSE if math.isfinite(cx) and math.isfinite(cy) and math.isfinite(r) else UNSURE
        for f in range(nf if t == FALSE else 0):
            u = seen_row(cx, cy, r, view[f, 0], view[f, 1], view[f, 2], view[f, 3], view[f, 4], view[f, 5],
                         view[f, 6], view[f, 7], view[f, 8])  # fmt: skip
            if u == TRUE:
                t = TRUE
                break
            if u == UNSURE:
                t = UNSURE
        if t == UNSURE:
            return UNSURE, -1, -1, 0, 0, 0, 0, FALSE, cand
        if t == FALSE:  # hidden: blocks every candidate whose ray enters it within ``near``
            hcx[nh], hcy[nh], hlim[nh] = cx, cy, lim
            nh += 1
    n_obs = n_cons + nr
    # the ray tests (Obstacles.blocks / blocks_outside_view), three-valued, any hit per candidate
    infeasible = np.zeros(nc, dtype=np.bool_)
    blocked = np.zeros(nc, dtype=np.bool_)
    if n_obs > 0:
        state = np.zeros(nc, dtype=np.int64)
        vv = np.empty(nc)
        for i in range(nc):
            vv[i] = cand[i, 0] * cand[i, 0] + cand[i, 1] * cand[i, 1]
        _static_pass(cand, vv, ocx, ocy, olim, gated, no, horizon, out_of_view, split, state)
        _static_pass(cand, vv, hcx, hcy, hlim, gated, nh, near, out_of_view, False, state)
        _moving_pass(cand, vv, vcx, vcy, vlim, vox, voy, nv, horizon, state)
        for i in range(nc):
            if state[i] == UNSURE:
                return UNSURE, -1, -1, 0, 0, 0, 0, FALSE, cand
            blocked[i] = infeasible[i] = state[i] == TRUE
    n_blind = 0
    if blind.shape[0] > 0:
        for i in range(nc):
            if blind[i]:
                n_blind += 1
                infeasible[i] = True
    if n_obs == 0 and n_blind == 0:
        idx = 0
    else:
        idx = select(px, py, hx, hy, infeasible, offsets, abs_offsets, path_weight)
    look = -1
    if idx < 0 and n_blind > 0:
        look = select(px, py, hx, hy, blocked, offsets, abs_offsets, path_weight)
    return TRUE, idx, look, n_cons, nr, n_blind, 1 if n_obs > 0 else 0, contains, cand


_NO_MASK = np.zeros(0, dtype=np.bool_)
_NO_XY = np.zeros((0, 2))
_NO_R = np.zeros(0)


CONE_SLACK = 1e-7
"""``ray_mask`` tests a static disk against a candidate only where the cosine of the angle between them
is at least the cosine of the disk's cone (``sqrt(lim) / |c|``) less this: far more than the rounding
of either (about 1e-15), far less than any cone a disk fills (its derivation: ``ray_mask``)."""
REACH_SLACK = 1e-5
"""``ray_mask`` tests a static disk against a candidate within a horizon only where the candidate's
reach (``|v| h``) is at least the disk's nearest distance less this fraction of its centre's; the
three-valued test's own margins are at most 2.2e-6 of it (``ray_mask``)."""
INNER_SLACK = 1e-5
"""``ray_mask`` leaves a test out for being beyond reach only where the cosine of the angle between
candidate and disk exceeds the cosine of the disk's cone by this: there ``s^2 - |v|^2 lim`` clears the
three-valued test's margin (at most 4.4e-12 of ``|v|^2 |c|^2``; ``1e-5^2`` is 1e-10), so that
``static_one`` comes to its horizon test (on a grazing ray it returns ``UNSURE`` first)."""
SAFE_MIN = 1e-60
"""Smallest magnitude of a non-zero coordinate ``ray_mask`` prunes with: products of two are far from
``TINY`` and squares of sums of them far from overflow."""
SAFE_MAX = 1e60
"""Largest magnitude of a coordinate ``ray_mask`` prunes with (see ``SAFE_MIN``)."""


@njit
def _safe(x: float) -> bool:
    """``x`` is zero or of a magnitude within ``[SAFE_MIN, SAFE_MAX]`` (NaN and infinities are not)."""
    a = abs(x)
    return x == 0.0 or SAFE_MIN <= a <= SAFE_MAX


@njit
def _left_out(dot: float, v: float, cone: float, inner: float, reach_v: float, reach: float) -> bool:
    """``ray_mask``'s test of one candidate (``dot`` = ``v . c / |c|``, ``v = |v|``, ``reach_v`` = ``|v|
    h``) against one disk that it may leave out: outside the disk's cone, or within its inner cone
    and beyond its reach."""
    return dot < cone * v or (reach_v < reach and dot >= inner * v)


@njit
def ray_mask(
    cand: np.ndarray, cen: np.ndarray, lim: np.ndarray, vel: np.ndarray, k: int, gate: np.ndarray,
    hidden: np.ndarray, horizon: float, near: float, out: np.ndarray, cone_slack: float,
    inner_slack: float, reach_slack: float,
) -> int:  # fmt: skip
    """The ray tests of ``mdvo.Obstacles`` (``blocks``, ``blocks_outside_view``,
    ``blocks_hidden_within``) for candidates ``cand`` ``(N, 2)`` against disks ``cen`` ``(T, 2)``, ``lim
    = |c|^2 - R^2`` ``(T,)``, written to ``out`` ``(N,)``; returns ``TRUE`` when every test was certain,
    else ``UNSURE`` (``out`` is then incomplete: the caller runs the numpy method).

    The first ``k`` disks count for every candidate, within ``horizon`` (if ``> 0``), moving at ``vel``
    ``(T, 2)`` (empty: all static; a zero row is static, as ``mdvo._ray_test``'s ``v_o`` terms are exact
    zeros there); the others (remembered, static) within ``horizon`` for the candidates flagged in
    ``gate`` ``(N,)`` (empty: for none), and, those flagged in ``hidden`` ``(T - k,)`` (empty: none),
    within ``near`` for every candidate. A disk with ``lim = +inf`` (not considered) never blocks: the
    numpy test's ``s^2 > |v|^2 inf`` is false, and ``0 inf`` is nan. Non-finite candidates are
    ``UNSURE``. ``cone_slack``, ``inner_slack`` and ``reach_slack`` are ``CONE_SLACK``, ``INNER_SLACK``
    and ``REACH_SLACK`` (arguments, so that the tests can run the kernel with bounds too narrow, and
    see it).

    **Pruned, with the same result.** A candidate's outcome is ``TRUE`` if some test of it is, else
    ``UNSURE`` if some is, else ``FALSE``, whatever the order of the tests; so a test that would give
    ``FALSE`` may be left out. The kernel leaves out the tests of a static disk (``vel`` zero or empty,
    ``lim`` finite, ``0 < |c|`` and ``lim <= |c|^2 (1 + 1e-9)``) against a candidate ``v != 0`` whose
    coordinates and the disk's are zero or of a magnitude in ``[SAFE_MIN, SAFE_MAX]`` (so that
    ``static_one``'s products neither underflow nor overflow) in two cases, each shown below to be one
    where ``static_one`` returns ``FALSE``. Write ``V = |v|``, ``D = |c|``, ``L = lim``, ``S = v . c``
    and ``cos t = S / (V D)`` exactly; ``u`` = 1.1e-16. ``static_one``'s ``mag = |v_x c_x| + |v_y c_y| <=
    1.42 V D`` (Cauchy-Schwarz), so its ``es <= 1.5e-12 V D`` and its ``s`` lies within ``1.3e-15 V D``
    of ``S``; its ``m`` (the margin of ``s^2 > |v|^2 L``) is at most ``(2 |s| + es) es + 1e-15 (2 s^2 +
    |rhs|)``.

    1. *Outside the cone.* With ``k = sqrt(max(L, 0)) / D`` (the cosine of the cone's half-angle, for
       ``L > 0``; ``c = k - cone_slack`` if ``k >= cone_slack``, else ``c = -cone_slack``), the test is
       left out where ``v_x c_x / D + v_y c_y / D < c V`` as computed; the rounding of the two sides is
       below 3e-15 V, so then ``cos t < c + 3e-15``. (a) If ``k >= cone_slack`` (so ``L > 0`` and
       ``d = cone_slack D <= sqrt(L)``): where ``S > 0``, ``S < V (sqrt(L) - d')`` (``d'`` = ``d`` less
       3e-15 D) and ``V^2 L - S^2 > V^2 d' (2 sqrt(L) - d') >= V^2 d' sqrt(L)`` = 1e-7 V^2 D sqrt(L),
       while ``m`` and the rounding of ``s^2 - rhs`` are below 3.1e-12 V^2 D sqrt(L) (``|s| <= V
       sqrt(L)``, ``es^2 <= 2.3e-24 V^2 D^2 <= 2.3e-17 V^2 D sqrt(L)``, ``L <= D sqrt(L)``): ``diff < -m``,
       ``FALSE``. Where ``S <= 0``: ``s <= -es`` (``FALSE``), or else ``|s| <= 1.5e-12 V D`` and ``s^2 -
       rhs`` is about ``-V^2 L <= -1e-14 V^2 D^2``, far below ``-m``: ``FALSE``. (b) If ``k <
       cone_slack``: ``S < -(cone_slack - 3e-15) V D``, so ``s < -9.9e-8 V D < -es``: ``FALSE``.
    2. *Beyond reach, within the inner cone* (a horizon ``h > 0``, ``L > 0``; ``R = sqrt(max(D^2 - L,
       0))``, ``D - R`` the disk's nearest distance): the test is left out where ``fl(V) h < D - R -
       reach_slack D`` and ``v_x c_x / D + v_y c_y / D >= (k + inner_slack) V`` as computed (rounding
       below 3e-8 D and 3e-15 V). Then ``cos t >= k + 1e-5 - 3e-15``, so ``S^2 - V^2 L >= V^2 D^2
       ((k + 0.99e-5)^2 - k^2) >= 0.98e-10 V^2 D^2``, and ``s > es`` and ``diff > m`` (``m <= 4.3e-12
       V^2 D^2``, ``diff`` within 4e-15 V^2 D^2 of ``S^2 - V^2 L``): ``static_one`` comes to its horizon
       test (it returns ``UNSURE`` before it on a grazing ray, which is why the inner cone). ``S -
       sqrt(S^2 - V^2 L)`` is ``V`` times the distance at which the ray enters the circle, at least
       ``D - R``; the computed ``lin - sq`` lies within 6.5e-8 V D of ``S - h V^2 - sqrt(S^2 - V^2 L)``
       (the square root of ``diff``'s rounding), so above ``V (D - R - h V) - 6.5e-8 V D > 9.9e-6 V D``,
       and the margin ``mc`` is below ``sqrt(m) + 1e-14 V D < 2.1e-6 V D``: ``lin - sq > mc``,
       ``FALSE``.

    Every other test is ``ray_one`` or ``static_one`` as before: the status is the unpruned kernel's,
    and where it is ``TRUE`` so is the mask (``tests/avoidance/reference_ray_mask.py`` keeps that
    kernel; ``test_ray_mask_pruning.py`` holds the two to each other, edges included, and shows that
    a cone or a reach ``1e-9`` too narrow, or no inner cone, is caught)."""
    n = cand.shape[0]
    total = cen.shape[0]
    moving = vel.shape[0] > 0
    split = gate.shape[0] > 0
    use_hidden = hidden.shape[0] > 0
    # the candidates: |v|, and whether the pruning's bounds hold for them
    speed = np.empty(n)
    prunes = np.empty(n, dtype=np.bool_)
    for i in range(n):
        vx, vy = cand[i, 0], cand[i, 1]
        if not (math.isfinite(vx) and math.isfinite(vy)):
            return UNSURE
        speed[i] = math.sqrt(vx * vx + vy * vy)
        prunes[i] = _safe(vx) and _safe(vy) and speed[i] > 0.0
    # the disks: direction, cone and nearest distance (-inf: never left out), and the lists to test
    ux = np.zeros(total)
    uy = np.zeros(total)
    cone = np.full(total, -math.inf)
    inner = np.full(total, math.inf)
    reach = np.full(total, -math.inf)
    for j in range(total):
        cx, cy, lj = cen[j, 0], cen[j, 1], lim[j]
        if moving and (vel[j, 0] != 0.0 or vel[j, 1] != 0.0):
            continue
        if not (_safe(cx) and _safe(cy) and math.isfinite(lj)):
            continue
        d2 = cx * cx + cy * cy
        if not (d2 > 0.0 and lj <= d2 * (1.0 + 1e-9)):
            continue
        d = math.sqrt(d2)
        ux[j], uy[j] = cx / d, cy / d
        kc = math.sqrt(max(lj, 0.0)) / d
        cone[j] = kc - cone_slack if kc >= cone_slack else -cone_slack
        inner[j] = kc + inner_slack
        if lj > 0.0:
            reach[j] = d - math.sqrt(max(d2 - lj, 0.0)) - reach_slack * d
    now = np.empty(k, dtype=np.int64)
    n_now = 0
    for j in range(k):
        if lim[j] != math.inf:
            now[n_now] = j
            n_now += 1
    rem = np.empty(total - k, dtype=np.int64)
    n_rem = 0
    if split:
        for j in range(k, total):
            if lim[j] != math.inf:
                rem[n_rem] = j
                n_rem += 1
    hid = np.empty(total - k, dtype=np.int64)
    n_hid = 0
    if use_hidden:
        for j in range(k, total):
            if hidden[j - k] and lim[j] != math.inf:
                hid[n_hid] = j
                n_hid += 1
    for i in range(n):
        vx, vy = cand[i, 0], cand[i, 1]
        vv = vx * vx + vy * vy
        p = prunes[i]
        sv = speed[i]
        vh = sv * horizon if horizon > 0.0 else math.inf  # the reach (inf: no horizon, nothing is beyond)
        vn = sv * near if near > 0.0 else math.inf
        t = FALSE
        for a in range(n_now):
            j = now[a]
            if moving and (vel[j, 0] != 0.0 or vel[j, 1] != 0.0):
                u = ray_one(vx, vy, vv, cen[j, 0], cen[j, 1], lim[j], vel[j, 0], vel[j, 1], horizon)
            else:
                if p and _left_out(vx * ux[j] + vy * uy[j], sv, cone[j], inner[j], vh, reach[j]):
                    continue
                u = static_one(vx, vy, vv, cen[j, 0], cen[j, 1], lim[j], horizon)
            if u == TRUE:
                t = TRUE
                break
            if u == UNSURE:
                t = UNSURE
        if t != TRUE and split and gate[i]:
            for a in range(n_rem):
                j = rem[a]
                if p and _left_out(vx * ux[j] + vy * uy[j], sv, cone[j], inner[j], vh, reach[j]):
                    continue
                u = static_one(vx, vy, vv, cen[j, 0], cen[j, 1], lim[j], horizon)
                if u == TRUE:
                    t = TRUE
                    break
                if u == UNSURE:
                    t = UNSURE
        if t != TRUE and use_hidden:
            for a in range(n_hid):
                j = hid[a]
                if p and _left_out(vx * ux[j] + vy * uy[j], sv, cone[j], inner[j], vn, reach[j]):
                    continue
                u = static_one(vx, vy, vv, cen[j, 0], cen[j, 1], lim[j], near)
                if u == TRUE:
                    t = TRUE
                    break
                if u == UNSURE:
                    t = UNSURE
        if t == UNSURE:
            return UNSURE
        out[i] = t == TRUE
    return TRUE


def _fit(a: FloatArray) -> bool:
    """``a`` is as ``ray_mask`` takes it without a copy: float64 (any layout compiles; these are the
    ones the step makes)."""
    return a.dtype == np.float64


def _mask(
    cand: FloatArray, cen: FloatArray, lim: FloatArray, vel: FloatArray | None, k: int, gate: BoolArray,
    hidden: BoolArray, horizon: float, near: float,
) -> BoolArray | None:  # fmt: skip
    """``ray_mask``, or None where it could not certify a test (or the inputs are not the float64
    arrays it takes)."""
    v = _NO_XY if vel is None else vel
    if not (_fit(cand) and _fit(cen) and _fit(lim) and _fit(v)) or cand.ndim != 2 or cand.shape[1] != 2:
        return None
    out = np.empty(cand.shape[0], dtype=np.bool_)
    status = ray_mask(
        cand, cen, lim, v, k, gate, hidden, float(horizon), float(near), out, CONE_SLACK, INNER_SLACK,
        REACH_SLACK,
    )
    return out if status == TRUE else None


def blocks(obs: Obstacles, velocities: FloatArray, horizon: float = 0.0) -> BoolArray:
    """``obs.blocks(velocities, horizon)``, compiled (the method itself where a test is on an edge)."""
    out = _mask(velocities, obs.cen, obs.lim, obs.vel, obs.cen.shape[0], _NO_MASK, _NO_MASK, horizon, 0.0)
    return obs.blocks(velocities, horizon) if out is None else out


def blocks_outside_view(
    obs: Obstacles, velocities: FloatArray, out_of_view: BoolArray, horizon: float = 0.0,
    hidden_horizon: float = 0.0,
) -> BoolArray:  # fmt: skip
    """``obs.blocks_outside_view(velocities, out_of_view, horizon, hidden_horizon)``, compiled (the
    method itself where a test is on an edge)."""
    m = obs.n_remembered
    if m == 0:
        return blocks(obs, velocities, horizon)
    hid = obs.hidden
    gate = np.asarray(out_of_view, dtype=np.bool_)
    if gate.shape != (velocities.shape[0],):
        return obs.blocks_outside_view(velocities, out_of_view, horizon, hidden_horizon)
    if hid is None or hidden_horizon <= 0.0 or not np.logical_or.reduce(hid):
        hid, near = _NO_MASK, 0.0
    else:
        near = hidden_horizon if horizon <= 0.0 else min(horizon, hidden_horizon)
    out = _mask(velocities, obs.cen, obs.lim, obs.vel, obs.cen.shape[0] - m, gate, hid, horizon, near)
    if out is None:
        return obs.blocks_outside_view(velocities, out_of_view, horizon, hidden_horizon)
    return out


def blocks_hidden_within(obs: Obstacles, directions: FloatArray, distance: float) -> BoolArray:
    """``obs.blocks_hidden_within(directions, distance)``, compiled (the method itself where a test is
    on an edge)."""
    hid, m = obs.hidden, obs.n_remembered
    if hid is None or m == 0 or distance <= 0.0 or not np.logical_or.reduce(hid):
        return np.zeros(directions.shape[0], dtype=np.bool_)
    k = obs.cen.shape[0] - m  # the remembered disks alone: none counts but the hidden ones
    out = _mask(directions, obs.cen[k:], obs.lim[k:], None, 0, _NO_MASK, hid, 0.0, distance)
    return obs.blocks_hidden_within(directions, distance) if out is None else out


@njit
def obstacle_arrays(
    cen: np.ndarray, rad: np.ndarray, vel: np.ndarray, mcen: np.ndarray, mrad: np.ndarray, view: np.ndarray,
    robot_radius: float, warning_zone: float, safety_factor: float, safety_margin: float,
    ocen: np.ndarray, olim: np.ndarray, oblim: np.ndarray, ovel: np.ndarray, ohid: np.ndarray,
) -> tuple[int, int, int, int, int]:  # fmt: skip
    """``mdvo._obstacles`` of the clusters ``cen`` ``(K, 2)``, ``rad``, ``vel`` and the remembered disks
    ``mcen`` ``(M, 2)``, ``mrad`` (empty: none) in the fields of view ``view`` (``memory.view_table``,
    non-empty), written to the first rows of ``ocen`` ``(K + M, 2)``, ``olim``, ``oblim`` ``(K + M,)``,
    ``ovel`` ``(K + M, 2)`` and ``ohid`` ``(M,)``; the same operations in the same order as the numpy
    code, so the same numbers. Returns ``(status, rows, moving, n_considered, n_remembered)``:
    ``status`` ``UNSURE`` when a field-of-view test could not be certified (the caller runs
    ``mdvo._obstacles``); ``rows``: the obstacles' rows (0: nothing considered), this step's clusters
    first (all ``K``, ``lim = +inf`` where not considered, if none moves; else the considered ones),
    then the remembered ones in the warning zone; ``moving``: some cluster moves and some is
    considered (the rows' velocities are ``ovel``'s, else None)."""
    k = cen.shape[0]
    n_cons = 0
    moving = 0
    for j in range(k):
        if vel[j, 0] != 0.0 or vel[j, 1] != 0.0:
            moving = 1
    near_any = False
    rows = 0
    for j in range(k):
        cx, cy, r = cen[j, 0], cen[j, 1], rad[j]
        c2 = cx * cx
        c2 += cy * cy
        near = math.sqrt(c2) - r <= warning_zone
        if near:
            near_any = True
            t = seen_one(cx, cy, r, view)
            if t == UNSURE:
                return UNSURE, 0, 0, 0, 0
            near = t == TRUE
        w = r + robot_radius
        w *= safety_factor
        w += safety_margin
        w *= w
        b = r + robot_radius
        b *= safety_factor
        b *= b
        if near:
            n_cons += 1
        if moving:
            if near:
                ocen[rows, 0], ocen[rows, 1] = cx, cy
                olim[rows] = c2 - w
                oblim[rows] = c2 - b
                ovel[rows, 0], ovel[rows, 1] = vel[j, 0], vel[j, 1]
                rows += 1
        else:
            ocen[rows, 0], ocen[rows, 1] = cx, cy
            olim[rows] = c2 - w if near else math.inf
            oblim[rows] = c2 - b if near else math.inf
            rows += 1
    if not near_any or n_cons == 0:
        rows = 0  # no current obstacles
        n_cons = 0
    has_cur = rows > 0
    n_mem = 0
    for j in range(mrad.shape[0]):
        cx, cy, r = mcen[j, 0], mcen[j, 1], mrad[j]
        m2 = cx * cx
        m2 += cy * cy
        if not (math.sqrt(m2) - r <= warning_zone):
            continue
        t = seen_one(cx, cy, r, view)
        if t == UNSURE:
            return UNSURE, 0, 0, 0, 0
        b = (r + robot_radius) * safety_factor
        w = b + safety_margin
        ocen[rows, 0], ocen[rows, 1] = cx, cy
        olim[rows] = m2 - w * w
        oblim[rows] = m2 - b * b
        ovel[rows, 0], ovel[rows, 1] = 0.0, 0.0
        ohid[n_mem] = t == FALSE
        rows += 1
        n_mem += 1
    return TRUE, rows, moving if has_cur else 0, n_cons, n_mem


def build_obstacles(
    clusters: Clusters, robot_radius: float, fov_rows: list[list[float]], view: FloatArray,
    params: AvoidanceParams, remembered: tuple[FloatArray, FloatArray] | None = None,
) -> Obstacles | None:  # fmt: skip
    """``mdvo._obstacles(clusters, robot_radius, fov_rows, params, remembered)`` (``view =
    memory.view_table(fov_rows)``), compiled: the same arrays, bit for bit (the numpy function where a
    field-of-view test is on an edge, or the inputs are not float64)."""
    cen, rad, vel = clusters.centroid, clusters.radius, clusters.velocity
    mcen, mrad = (_NO_XY, _NO_R) if remembered is None else remembered
    if (
        not fov_rows
        or not all(a.dtype == np.float64 for a in (cen, rad, vel, mcen, mrad))
        or cen.ndim != 2
        or mcen.ndim != 2
    ):
        return _obstacles(clusters, robot_radius, fov_rows, params, remembered)
    n = cen.shape[0] + mrad.shape[0]
    ocen, olim, oblim, ovel = np.empty((n, 2)), np.empty(n), np.empty(n), np.empty((n, 2))
    ohid = np.empty(mrad.shape[0], dtype=np.bool_)
    status, rows, moving, n_cons, n_mem = obstacle_arrays(
        cen, rad, vel, mcen, mrad, view, float(robot_radius), float(params.warning_zone_m),
        float(params.safety_factor), float(params.safety_margin_m), ocen, olim, oblim, ovel, ohid,
    )  # fmt: skip
    if status == UNSURE:
        return _obstacles(clusters, robot_radius, fov_rows, params, remembered)
    if rows == 0:
        return None
    hidden = ohid[:n_mem] if n_mem else None
    v = ovel[:rows] if moving else None
    return Obstacles(ocen[:rows], olim[:rows], v, n_cons, n_mem, oblim[:rows], hidden)


class Decided:
    """``mdvo.decide``'s choice as the controller reads it (``mdvo.Choice``'s fields of the same
    names), with ``unsafe``: the goal lies inside a considered obstacle's widened disk. The considered
    ``Obstacles`` are built (by ``build_obstacles``, ``mdvo._obstacles`` compiled) only when asked for:
    the time-aware avoidance, the reverse manoeuvre and the evade fallback."""

    __slots__ = (
        "_built", "_obstacles", "_source", "blind", "candidates", "has_obstacles", "index", "look_index",
        "n_blind", "n_considered", "n_remembered", "unsafe", "velocity",
    )  # fmt: skip

    def __init__(
        self, index: int, velocity: FloatArray | None, n_considered: int, n_remembered: int, n_blind: int,
        look_index: int, candidates: FloatArray | None, blind: BoolArray | None, has_obstacles: bool,
        obstacles: Obstacles | None = None,
        source: tuple[Clusters, float, list[list[float]], FloatArray, AvoidanceParams,
                      tuple[FloatArray, FloatArray] | None] | None = None,
    ) -> None:  # fmt: skip
        self.index, self.velocity, self.look_index = index, velocity, look_index
        self.n_considered, self.n_remembered, self.n_blind = n_considered, n_remembered, n_blind
        self.candidates, self.blind, self.has_obstacles = candidates, blind, has_obstacles
        self.unsafe = False
        self._obstacles, self._source, self._built = obstacles, source, source is None

    @property
    def obstacles(self) -> Obstacles | None:
        """The considered obstacles (``None``: none), as ``mdvo.decide`` builds them."""
        if not self._built:
            assert self._source is not None
            self._obstacles, self._built = build_obstacles(*self._source), True
        return self._obstacles


def decide_step(
    px: float, py: float, current: tuple[float, float], clusters: Clusters, robot_radius: float,
    fov_rows: list[list[float]], view: FloatArray, tables: FloatArray, params: AvoidanceParams,
    consts: FloatArray, remembered: tuple[FloatArray, FloatArray] | None, blind: BoolArray | None,
    out_of_view: BoolArray | None, goal: tuple[float, float] | None,
) -> Decided:  # fmt: skip
    """``mdvo.decide`` (``view = memory.view_table(fov_rows)``, ``tables`` ``(4, C)`` the candidates'
    offsets, their absolute values, cosines and sines, ``consts`` as ``decide`` reads them) and, with
    ``goal`` (robot frame), ``Obstacles.contains(goal)``: the compiled ``decide``, or the numpy code
    where that could not certify a test."""
    norm = math.hypot(px, py)
    speed = min(norm, params.cruise_speed_mps)
    if speed <= 0.0 and math.isfinite(norm):
        return Decided(-1, np.zeros(2), 0, 0, 0, -1, None, None, False)
    hx, hy = current
    status = UNSURE
    if math.isfinite(norm) and math.isfinite(hx) and math.isfinite(hy):
        mcen, mrad = (_NO_XY, _NO_R) if remembered is None else remembered
        flank = 0.0 if out_of_view is None else 0.5 * params.coverage_distance_m / speed
        gx, gy = (0.0, 0.0) if goal is None else goal
        cen, rad, vel = clusters.centroid, clusters.radius, clusters.velocity
        if cen.dtype != np.float64 or rad.dtype != np.float64 or vel.dtype != np.float64:
            cen, rad, vel = cen.astype(np.float64), rad.astype(np.float64), vel.astype(np.float64)
        status, idx, look, n_cons, n_mem, n_blind, has_obs, contains, cand = decide(
            px, py, norm, speed, hx, hy, cen, rad, vel, view, consts, mcen, mrad,
            _NO_MASK if blind is None else blind, _NO_MASK if out_of_view is None else out_of_view,
            flank, tables, goal is not None, gx, gy,
        )  # fmt: skip
    if status == UNSURE:  # a test on an edge (or a non-finite input): numpy decides
        ch = decide_numpy(
            px, py, current, clusters, robot_radius, fov_rows, tables[0], tables[1], tables[2], tables[3],
            params, remembered, blind, out_of_view,
        )  # fmt: skip
        out = Decided(
            ch.index, ch.velocity, ch.n_considered, ch.n_remembered, ch.n_blind, ch.look_index,
            ch.candidates, ch.blind, ch.obstacles is not None, ch.obstacles,
        )  # fmt: skip
        if goal is not None and ch.obstacles is not None:
            out.unsafe = ch.obstacles.contains(np.array(goal))
        return out
    out = Decided(
        idx, cand[idx].copy() if idx >= 0 else None, n_cons, n_mem, n_blind, look, cand, blind,
        has_obs > 0, None, (clusters, robot_radius, fov_rows, view, params, remembered),
    )  # fmt: skip
    if contains == UNSURE:
        obs = out.obstacles
        out.unsafe = obs is not None and obs.contains(np.array(goal))
    else:
        out.unsafe = contains == TRUE
    return out
