"""Compiled kernels of the controller's MDVO step: ``mdvo.decide`` and ``Obstacles.contains``, on the
field-of-view tests of ``view_kernels`` and the ray tests of ``ray_kernels``.

**Same decisions, certified.** The ray test's products ``v . c`` are a ``(C, 2) @ (2, K)`` product
in the numpy code, which BLAS may round with a fused multiply-add, in an order that depends on the
shapes; a kernel sums the two products plainly. Those values only ever enter comparisons (``s > 0``,
``s^2 > |w|^2 lim``, the horizon's ``s - tau |w|^2 <= sqrt(s^2 - |w|^2 lim)``, the goal's containment),
so each comparison carries the products' possible difference (``DOT_TOL``, 1e-12 of the products'
magnitude; any rounding of a 2-term sum lies within 4.4e-16 of it) through to its two sides and is
decided where that cannot change it, else ``UNSURE``. Everything else is the numpy code's operations
in its order (no fastmath), the same numbers. A step whose outcome hangs on an ``UNSURE`` test is
decided by the numpy code itself (``decide_step`` falls back to ``mdvo.decide``), so the decisions
are the numpy code's in every case; on the recorded runs of the presets that happens in none of the
cycles (exact ties, such as a ray that grazes a disk, or a disk centred on the edge of a view).

Imported on first use (``omniant.core.jit``). The numpy code stays in ``omniant.avoidance.mdvo``
(the fallback); ``tests/avoidance/test_step_kernels.py`` compares the two on seeded random scenes.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.avoidance.mdvo import Obstacles, _obstacles
from omniant.avoidance.mdvo import decide as decide_numpy
from omniant.avoidance.params import AvoidanceParams
from omniant.avoidance.ray_kernels import contains_one, ray_one, static_one
from omniant.avoidance.view_kernels import FALSE, TRUE, TWO_PI, UNSURE, seen_row
from omniant.core.jit import njit
from omniant.core.types import BoolArray, Clusters, FloatArray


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
        for f in range(nf if t == FALSE else 0):  # in some field of view (view_kernels)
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
        has_obs > 0, None, (clusters, robot_radius, fov_rows, params, remembered),
    )  # fmt: skip
    if contains == UNSURE:
        obs = out.obstacles
        out.unsafe = obs is not None and obs.contains(np.array(goal))
    else:
        out.unsafe = contains == TRUE
    return out
