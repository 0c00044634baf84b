"""Compiled kernels of the controller's MDVO step (``mdvo.decide``, ``Obstacles.contains``) and the
field-of-view tests the obstacle memory shares (``mdvo._seen``, ``memory.wholly_in_view``).

**Same decisions, certified.** The numpy code these kernels replace computes two kinds of values
that a kernel cannot reproduce bit for bit: ``numpy.arctan2`` and ``numpy.arcsin`` (SIMD
implementations, within a few ulps of the C library's, which a kernel calls) and the ``v . c``
products of the ray test (``(C, 2) @ (2, K)``, which BLAS may round with a fused multiply-add, in an
order that depends on the shapes). Both only ever enter comparisons, so a kernel decides each
comparison with the C library's angles and the plain products, and **certifies** it: it is the
numpy code's outcome too unless the two sides lie within ``ANGLE_TOL`` (angles, 1e-11 rad; the
implementations differ by at most about 1e-15) or within the propagated product error
(``DOT_TOL = 1e-12`` of the products' magnitude; the roundings differ by at most about 4.4e-16 of
it). Everything else is the numpy code's operations in its order (no fastmath), the same numbers.
Each test is three-valued (``TRUE``, ``FALSE``, ``UNSURE``); a step whose outcome hangs on an
``UNSURE`` test is recomputed by the numpy code itself (the caller's fallback), so the decisions
are those of the numpy code in every case. On recorded runs that happens in none or a handful of
cycles per thousand: exact ties, such as a direction exactly on the edge of a field of view.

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

TWO_PI = 2.0 * math.pi
TRUE = 1
FALSE = 0
UNSURE = -1
ANGLE_TOL = 1e-11
"""Angles closer than this (rad) to the bound they are compared with are ``UNSURE``."""
DOT_TOL = 1e-12
"""Bound on a 2-term product's difference between BLAS and the plain sum, relative to ``|a| + |b|``."""
ROUND_TOL = 1e-15
"""Allowance for one rounding of a value, relative to its magnitude (2.2e-16 would do)."""
TINY = 1e-280
"""Products below this in magnitude may have lost bits to underflow: ``UNSURE`` unless exact zeros."""


COS_TOL = 1e-9
"""Cosines closer than this to the bound they are compared with go to the angle test (``atan2``)."""


@njit
def view_trig(rows: np.ndarray) -> np.ndarray:
    """``(F, 4)``: the cosine and sine of each field of view's yaw and of its half angle."""
    out = np.empty((rows.shape[0], 4))
    for f in range(rows.shape[0]):
        out[f, 0] = math.cos(rows[f, 2])
        out[f, 1] = math.sin(rows[f, 2])
        out[f, 2] = math.cos(rows[f, 3])
        out[f, 3] = math.sin(rows[f, 3])
    return out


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
def seen_one(x: float, y: float, r: float, rows: np.ndarray, trig: np.ndarray) -> int:
    """``mdvo._seen`` of one disk (centre ``(x, y)``, radius ``r``), three-valued; ``rows`` ``(F, 5)``,
    ``trig = view_trig(rows)``.

    The bearing test ``|wrap(atan2 - yaw)| <= half + asin(rho)`` (``rho = min(r / d, 1)``) is first
    judged by cosines, ``cos(bearing) = (r_s . u_yaw) / d`` against ``cos(half + asin(rho))``, and by
    the angles themselves only where that is within ``COS_TOL``."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(r)):
        return UNSURE
    out = FALSE
    for f in range(rows.shape[0]):
        fx, fy, yaw, half, reach = rows[f, 0], rows[f, 1], rows[f, 2], rows[f, 3], rows[f, 4]
        rx = x - fx if fx != 0.0 else x
        ry = y - fy if fy != 0.0 else y
        d = rx * rx
        d += ry * ry
        d = math.sqrt(d)
        if d <= r:
            return TRUE
        if not (d - r <= reach):
            continue
        if half >= math.pi and r >= 0.0:  # |wrap(.)| <= pi <= half + asin(rho): seen
            return TRUE
        rho = min(r / d, 1.0)
        q = math.sqrt((1.0 - rho) * (1.0 + rho))  # cos(asin(rho)), accurate near rho = 1
        ch, sh = trig[f, 2], trig[f, 3]
        t = _cos_test((rx * trig[f, 0] + ry * trig[f, 1]) / d, ch * q - sh * rho, sh * q + ch * rho)
        if t == UNSURE:  # near the edge: the angles, as numpy's code computes them
            b = math.atan2(ry, rx)
            if yaw != 0.0:
                b -= yaw
            b += math.pi
            b %= TWO_PI
            b -= math.pi
            b = abs(b)
            a = math.asin(rho) + half
            if b <= a - ANGLE_TOL:
                t = TRUE
            elif b > a + ANGLE_TOL:
                t = FALSE
        if t == TRUE:
            return TRUE
        if t == UNSURE:
            out = UNSURE
    return out


@njit
def wholly_one(x: float, y: float, r: float, rows: np.ndarray, trig: np.ndarray) -> int:
    """``memory.wholly_in_view`` of one disk, three-valued (``trig = view_trig(rows)``): the bearing
    test ``|wrap(atan2 - yaw)| + asin(r / d) <= half`` by cosines first, as in ``seen_one``."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(r)):
        return UNSURE
    out = FALSE
    for f in range(rows.shape[0]):
        fx, fy, yaw, half, reach = rows[f, 0], rows[f, 1], rows[f, 2], rows[f, 3], rows[f, 4]
        rx = x - fx
        ry = y - fy
        d = math.hypot(rx, ry)
        if not (d > r) or not (d + r <= reach):
            continue
        rho = min(1.0, r / d)
        q = math.sqrt((1.0 - rho) * (1.0 + rho))  # cos(asin(rho)), accurate near rho = 1
        ch, sh = trig[f, 2], trig[f, 3]
        t = _cos_test((rx * trig[f, 0] + ry * trig[f, 1]) / d, ch * q + sh * rho, sh * q - ch * rho)
        if t == UNSURE:
            off = abs((math.atan2(ry, rx) - yaw + math.pi) % TWO_PI - math.pi)
            v = off + math.asin(rho)
            if v <= half - ANGLE_TOL:
                t = TRUE
            elif v > half + ANGLE_TOL:
                t = FALSE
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
    vx: float, vy: float, vv: float, cx: float, cy: float, lim: float, moving: bool, ox: float, oy: float,
    h: float,
) -> int:  # fmt: skip
    """``mdvo._ray_test`` of candidate ``(vx, vy)`` (``vv = |v|^2``) against one disk (``lim = |c|^2 -
    R^2``, velocity ``(ox, oy)`` if ``moving``), within horizon ``h`` if ``h > 0``; three-valued."""
    a = vx * cx
    b = vy * cy
    s = a + b  # v . c, which BLAS computes within es of this
    es = _dot_err(a, b, vx, cx, vy, cy)
    if es < 0.0:
        return UNSURE
    if moving:
        q = ox * cx + oy * cy
        s -= q
        if es > 0.0:
            es += ROUND_TOL * (abs(s) + abs(q))
        pa = vx * ox
        pb = vy * oy
        p = pa + pb  # v . v_o
        ep = _dot_err(pa, pb, vx, ox, vy, oy)
        if ep < 0.0:
            return UNSURE
        ww = vv - 2.0 * p + (ox * ox + oy * oy)  # |v - v_o|^2
        ew = 2.0 * ep + ROUND_TOL * (vv + 2.0 * abs(p) + ox * ox + oy * oy) if ep > 0.0 else 0.0
    else:
        ww = vv
        ew = 0.0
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
def _static_any(
    vx: float, vy: float, vv: float, cx: np.ndarray, cy: np.ndarray, lim: np.ndarray, n: int, h: float
) -> int:
    """Some static disk ``j < n`` (centroids ``cx, cy``, ``lim = |c|^2 - R^2``) blocks the candidate
    ``(vx, vy)`` (``vv = |v|^2``): ``ray_one`` with ``v_o = 0`` over them, three-valued, lean (this is
    the loop the step spends its time in)."""
    out = FALSE
    for j in range(n):
        a = vx * cx[j]
        b = vy * cy[j]
        mag = abs(a) + abs(b)
        if mag < TINY and not ((vx == 0.0 or cx[j] == 0.0) and (vy == 0.0 or cy[j] == 0.0)):
            out = UNSURE  # underflow may have lost bits of v . c
            continue
        s = a + b
        es = DOT_TOL * mag
        if s <= -es:  # moving away or tangentially (NaN goes on, to UNSURE)
            continue
        rhs = vv * lim[j]
        ss = s * s
        if es == 0.0:  # v . c exact: so is everything
            if not (s > 0.0 and ss > rhs):
                continue
            if h <= 0.0 or s - h * vv <= math.sqrt(max(ss - rhs, 0.0)):
                return TRUE
            continue
        m = (2.0 * abs(s) + es) * es + ROUND_TOL * (2.0 * ss + abs(rhs))
        diff = ss - rhs
        if diff < -m:
            continue
        if not (s > es and diff > m):
            out = UNSURE
            continue
        if h <= 0.0:
            return TRUE
        lin = s - h * vv
        sq = math.sqrt(diff)
        mc = es + ROUND_TOL * (abs(s) + h * vv) + min(m / sq, math.sqrt(m)) + ROUND_TOL * (sq + abs(lin))
        if lin - sq > mc:
            continue
        if sq - lin > mc:
            return TRUE
        out = UNSURE
    return out


@njit
def _moving_any(
    vx: float, vy: float, vv: float, cx: np.ndarray, cy: np.ndarray, lim: np.ndarray, ox: np.ndarray,
    oy: np.ndarray, n: int, h: float,
) -> int:  # fmt: skip
    """``ray_one`` of the candidate against disks ``j < n`` moving at ``(ox, oy)``: some blocks it."""
    out = FALSE
    for j in range(n):
        t = ray_one(vx, vy, vv, cx[j], cy[j], lim[j], True, ox[j], oy[j], h)
        if t == TRUE:
            return TRUE
        if t == UNSURE:
            out = UNSURE
    return out


@njit
def _either(t: int, u: int) -> int:
    """Three-valued or."""
    if t == TRUE or u == TRUE:
        return TRUE
    if t == UNSURE or u == UNSURE:
        return UNSURE
    return FALSE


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
def decide(
    px: float, py: float, norm: float, speed: float, hx: float, hy: float,
    cen: np.ndarray, rad: np.ndarray, vel: np.ndarray, rows: np.ndarray, consts: np.ndarray,
    mcen: np.ndarray, mrad: np.ndarray, blind: np.ndarray, out_of_view: np.ndarray, flank: float,
    tables: np.ndarray, goal: bool, gx: float, gy: float,
) -> tuple[int, int, int, int, int, int, int, int, np.ndarray]:  # fmt: skip
    """``mdvo.decide`` (with ``norm = hypot(px, py)``, ``speed = min(norm, cruise) > 0``) and, if
    ``goal``, ``Obstacles.contains((gx, gy))``. ``consts``: the robot radius, ``warning_zone_m``,
    ``safety_factor``, ``safety_margin_m``, ``time_horizon_s`` and ``path_weight``; ``tables``
    ``(4, C)``: the candidates' offsets, their absolute values, cosines and sines. An empty
    ``blind`` or ``out_of_view`` stands for None, and so do empty remembered arrays.

    Returns ``(status, index, look_index, n_considered, n_remembered, n_blind, has_obstacles,
    contains, candidates)``; ``status`` is ``UNSURE`` when some test could not be certified (the
    caller then runs ``mdvo.decide``), else ``TRUE``; ``contains`` is three-valued (``FALSE`` without
    a goal)."""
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
    # the considered obstacles (mdvo._obstacles): this step's clusters (static, moving), then the
    # remembered ones (all, and those hidden: in no field of view)
    k = cen.shape[0]
    m = mrad.shape[0]
    nf = rows.shape[0]
    trig = view_trig(rows)
    scx, scy, slim = np.empty(k), np.empty(k), np.empty(k)
    vcx, vcy, vlim, vox, voy = np.empty(k), np.empty(k), np.empty(k), np.empty(k), np.empty(k)
    rcx, rcy, rlim = np.empty(m), np.empty(m), np.empty(m)
    hcx, hcy, hlim = np.empty(m), np.empty(m), np.empty(m)
    ns = nv = nr = nh = 0
    if k > 0 and nf > 0:
        for j in range(k):
            cx, cy = cen[j, 0], cen[j, 1]
            c2 = cx * cx
            c2 += cy * cy
            if not (math.sqrt(c2) - rad[j] <= warning_zone):
                continue
            t = seen_one(cx, cy, rad[j], rows, trig)
            if t == UNSURE:
                return UNSURE, -1, -1, 0, 0, 0, 0, FALSE, cand
            if t == FALSE:
                continue
            w = rad[j] + robot_radius
            w *= safety_factor
            w += safety_margin
            if vel[j, 0] != 0.0 or vel[j, 1] != 0.0:
                vcx[nv], vcy[nv], vlim[nv], vox[nv], voy[nv] = cx, cy, c2 - w * w, vel[j, 0], vel[j, 1]
                nv += 1
            else:  # v_o = 0: the static test gives the moving one's outcome (its v_o terms are zeros)
                scx[ns], scy[ns], slim[ns] = cx, cy, c2 - w * w
                ns += 1
    for j in range(m):
        cx, cy = mcen[j, 0], mcen[j, 1]
        m2 = cx * cx
        m2 += cy * cy
        if not (math.sqrt(m2) - mrad[j] <= warning_zone):
            continue
        w = (mrad[j] + robot_radius) * safety_factor + safety_margin
        rcx[nr], rcy[nr], rlim[nr] = cx, cy, m2 - w * w
        nr += 1
        if nf > 0:
            t = seen_one(cx, cy, mrad[j], rows, trig)
            if t == UNSURE:
                return UNSURE, -1, -1, 0, 0, 0, 0, FALSE, cand
            if t == FALSE:
                hcx[nh], hcy[nh], hlim[nh] = cx, cy, m2 - w * w
                nh += 1
    n_cons = ns + nv
    n_obs = n_cons + nr
    contains = FALSE
    if goal:
        for j in range(ns + nv + nr):
            if j < ns:
                t = contains_one(gx, gy, scx[j], scy[j], slim[j])
            elif j < ns + nv:
                t = contains_one(gx, gy, vcx[j - ns], vcy[j - ns], vlim[j - ns])
            else:
                t = contains_one(gx, gy, rcx[j - n_cons], rcy[j - n_cons], rlim[j - n_cons])
            if t == TRUE:
                contains = TRUE
                break
            if t == UNSURE:
                contains = UNSURE
    # the ray tests (Obstacles.blocks / blocks_outside_view)
    infeasible = np.zeros(nc, dtype=np.bool_)
    blocked = np.zeros(nc, dtype=np.bool_)
    if n_obs > 0:
        split = out_of_view.shape[0] > 0 and nr > 0
        near = flank if horizon <= 0.0 else min(horizon, flank)
        use_hidden = split and flank > 0.0 and nh > 0
        for i in range(nc):
            vx, vy = cand[i, 0], cand[i, 1]
            vv = vx * vx + vy * vy
            t = _static_any(vx, vy, vv, scx, scy, slim, ns, horizon)
            if t != TRUE and nv > 0:
                t = _either(t, _moving_any(vx, vy, vv, vcx, vcy, vlim, vox, voy, nv, horizon))
            if t != TRUE and use_hidden:
                t = _either(t, _static_any(vx, vy, vv, hcx, hcy, hlim, nh, near))
            if t != TRUE and nr > 0 and (not split or out_of_view[i]):
                t = _either(t, _static_any(vx, vy, vv, rcx, rcy, rlim, nr, horizon))
            if t == UNSURE:
                return UNSURE, -1, -1, 0, 0, 0, 0, FALSE, cand
            blocked[i] = t == TRUE
            infeasible[i] = t == TRUE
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


class Decided:
    """``mdvo.decide``'s choice as the controller reads it (``mdvo.Choice``'s fields of the same
    names), with ``unsafe``: the goal lies inside a considered obstacle's widened disk. The considered
    ``Obstacles`` are built (by ``mdvo._obstacles``) only when asked for: the reverse manoeuvre and
    the evade fallback."""

    __slots__ = (
        "_built", "_obstacles", "_source", "blind", "candidates", "has_obstacles", "index", "look_index",
        "n_blind", "n_considered", "n_remembered", "unsafe", "velocity",
    )  # fmt: skip

    def __init__(
        self, index: int, velocity: FloatArray | None, n_considered: int, n_remembered: int, n_blind: int,
        look_index: int, candidates: FloatArray | None, blind: BoolArray | None, has_obstacles: bool,
        obstacles: Obstacles | None = None,
        source: tuple[Clusters, float, list[list[float]], AvoidanceParams,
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
            self._obstacles, self._built = _obstacles(*self._source), True
        return self._obstacles


def decide_step(
    px: float, py: float, current: tuple[float, float], clusters: Clusters, robot_radius: float,
    fov_rows: list[list[float]], rows: FloatArray, tables: FloatArray, params: AvoidanceParams,
    consts: FloatArray, remembered: tuple[FloatArray, FloatArray] | None, blind: BoolArray | None,
    out_of_view: BoolArray | None, goal: tuple[float, float] | None,
) -> Decided:  # fmt: skip
    """``mdvo.decide`` (``rows = fov_table(...)`` beside ``fov_rows``, ``tables`` ``(4, C)`` the
    candidates' offsets, their absolute values, cosines and sines, ``consts`` as ``decide`` reads
    them) and, with ``goal`` (robot frame), ``Obstacles.contains(goal)``: the compiled
    ``decide``, or the numpy code where that could not certify a test."""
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
            px, py, norm, speed, hx, hy, cen, rad, vel, rows, consts, mcen, mrad,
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
        has_obs > 0, None, (clusters, robot_radius, fov_rows, params, remembered),
    )  # fmt: skip
    if contains == UNSURE:
        obs = out.obstacles
        out.unsafe = obs is not None and obs.contains(np.array(goal))
    else:
        out.unsafe = contains == TRUE
    return out
