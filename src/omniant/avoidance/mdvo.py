"""Minimal-deviation velocity obstacles (MDVO), the thesis' avoidance method.

Everything is in the **robot frame** (x forward, y left, origin at the robot centre): obstacle
centroids relative to the robot, obstacle velocities (world velocity expressed in robot axes) and
candidate velocities ``(vx, vy)`` of the omnidirectional base.

Method (docs/avoidance.md):

1. Candidates: ``C`` velocities of speed ``s = min(|v_pref|, cruise)`` in the directions
   ``theta_pref + 2 pi k / C``, ``k = 0..C-1``; candidate 0 is the preferred velocity exactly.
2. Obstacles considered: clusters whose surface is inside the warning zone (``|c| - r <=
   warning_zone_m``) **and** inside the field of view of at least one active sensor.
3. Each considered obstacle is a disk of widened radius ``R = (r + r_body) * safety_factor +
   safety_margin_m`` around its centroid ``c``, moving at ``v_o``. Candidate ``v`` is infeasible
   if the ray ``t (v - v_o)``, ``t >= 0``, enters the open disk: with ``w = v - v_o``,
   ``s = w . c``, that is ``s > 0 and s^2 > |w|^2 (|c|^2 - R^2)``. If the robot is already inside
   the disk (``|c| <= R``), the same test reduces to ``s > 0``: only moving away (or tangentially)
   is allowed. A ray that only touches the disk is feasible.
4. The feasible candidate of least cost ``|dev_pref| + path_weight * |dev_current|`` wins; with
   ``path_weight < 1`` the preferred velocity wins whenever it is feasible, and the second term
   only decides between deviating candidates (hysteresis against left/right chattering). Exact
   ties go to the lower index, i.e. the counter-clockwise (left) side.

The controller's own kernel ``decide`` adds remembered obstacles and the coverage rule
(``omniant.avoidance.memory``, docs/avoidance.md "Blind directions") to the same candidates.

Why this file is over 400 lines: it holds the thesis' method twice, as the reference functions
(``choose_velocity``, ``infeasible_candidates``, ``in_fov``) and as the lean kernels the controller
runs every cycle (``_current``, ``_ray_test``, ``decide``), which tests compare bit for bit; parting
them would put a kernel and its oracle in different modules.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from omniant.avoidance.params import AvoidanceParams
from omniant.core.sensors import SensorFov
from omniant.core.types import BoolArray, Clusters, FloatArray

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class MdvoResult:
    """Outcome of one MDVO choice.

    ``velocity`` ``(2,)`` (zero if none is feasible), ``feasible`` (some candidate was),
    ``index`` of the chosen candidate (-1 if none), ``n_obstacles_considered``, ``infeasible``
    ``(C,)`` mask and the ``candidates`` ``(C, 2)`` themselves (empty when the preferred velocity
    is zero).
    """

    velocity: FloatArray
    feasible: bool
    index: int
    n_obstacles_considered: int
    infeasible: BoolArray
    candidates: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))


def widened_radius(radii: FloatArray, robot_radius: float, params: AvoidanceParams) -> FloatArray:
    """``R = (r + robot_radius) * safety_factor + safety_margin_m`` for cluster radii ``(K,)``."""
    r = np.asarray(radii, dtype=np.float64)
    return (r + robot_radius) * params.safety_factor + params.safety_margin_m


def fov_table(fovs: Sequence[SensorFov]) -> FloatArray:
    """Stack ``fovs`` into an ``(F, 5)`` array ``[x, y, yaw, half_angle, range]``."""
    if not fovs:
        return np.zeros((0, 5))
    return np.array([[f.x, f.y, f.yaw, f.half_angle_rad, f.range_m] for f in fovs], dtype=np.float64)


def in_fov(centroids: FloatArray, radii: FloatArray, fovs: Sequence[SensorFov] | FloatArray) -> BoolArray:
    """Mask ``(K,)`` of obstacles inside at least one field of view.

    For a sensor at ``s`` with boresight ``psi`` and obstacle ``(c, r)``, ``d = |c - s|``: inside
    iff ``d - r <= range`` and ``|wrap(atan2(c - s) - psi)| <= half_angle + asin(min(1, r / d))``
    (the bearing test is widened by the obstacle's angular radius); a sensor inside the disk
    (``d <= r``) sees it. No field of view at all (``F = 0``) means nothing is seen.

    Kernel: one pass of ``(K,)`` operations per sensor (``F`` is 1 or 2 in practice); where the
    disk test decides (``d <= r``) the ``asin`` argument is replaced by ``min(1, r)``, never ``0 / 0``.
    """
    tab = fovs if isinstance(fovs, np.ndarray) else fov_table(fovs)
    c = np.asarray(centroids, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    k = c.shape[0]
    if tab.shape[0] == 0 or k == 0:
        return np.zeros(k, dtype=np.bool_)
    return _seen(c[:, 0], c[:, 1], r, tab.tolist())


def _seen(cx: FloatArray, cy: FloatArray, r: FloatArray, rows: list[list[float]]) -> BoolArray:
    """``in_fov`` on coordinates ``cx, cy`` and radii ``r`` ``(K,)``, ``rows`` = ``fov_table(...).tolist()``
    (non-empty). A zero sensor offset or yaw is skipped: ``x - 0.0 == x`` bit for bit."""
    seen: BoolArray | None = None
    for fx, fy, yaw, half, reach in rows:
        rx = cx - fx if fx != 0.0 else cx
        ry = cy - fy if fy != 0.0 else cy
        d = rx * rx
        d += ry * ry
        np.sqrt(d, out=d)
        inside = d <= r
        bearing = np.arctan2(ry, rx)
        if yaw != 0.0:
            bearing -= yaw
        bearing += math.pi
        bearing %= TWO_PI
        bearing -= math.pi
        np.abs(bearing, out=bearing)
        ratio = r / np.where(inside, 1.0, d)  # r / d where it matters (d > r >= 0), no 0 / 0
        np.minimum(ratio, 1.0, out=ratio)
        np.arcsin(ratio, out=ratio)
        ratio += half
        hit = bearing <= ratio
        d -= r
        hit &= d <= reach
        hit |= inside
        if seen is None:
            seen = hit
        else:
            seen |= hit
    assert seen is not None
    return seen


def considered_mask(
    centroids: FloatArray, radii: FloatArray, fovs: Sequence[SensorFov] | FloatArray, params: AvoidanceParams
) -> BoolArray:
    """Obstacles ``(K,)`` inside the warning zone (surface distance ``|c| - r <= warning_zone_m``
    from the robot centre) and inside some field of view."""
    c = np.asarray(centroids, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    cx, cy = c[:, 0], c[:, 1]
    near: BoolArray = np.sqrt(cx * cx + cy * cy) - r <= params.warning_zone_m
    if not np.count_nonzero(near):
        return near
    # in_fov is elementwise per obstacle: testing all K and masking equals testing the near ones
    near &= in_fov(c, r, fovs)
    return near


def candidate_offsets(n_candidates: int) -> FloatArray:
    """Signed direction offsets ``(C,)`` from the preferred direction: ``2 pi k / C`` wrapped to
    ``[-pi, pi)``, exactly symmetric (``|offset_k| = min(k, C - k) 2 pi / C``)."""
    k = np.arange(n_candidates)
    return np.where(k < (n_candidates + 1) // 2, k, k - n_candidates) * (TWO_PI / n_candidates)


def candidate_velocities(preferred: FloatArray, n_candidates: int, speed: float) -> FloatArray:
    """``(C, 2)`` velocities of magnitude ``speed`` at the offsets of ``candidate_offsets`` from the
    direction of ``preferred`` (non-zero ``(2,)``); row 0 is along ``preferred`` exactly."""
    off = candidate_offsets(n_candidates)
    return _rotate_unit(np.asarray(preferred, dtype=np.float64), np.cos(off), np.sin(off), speed)


def _rotate_unit(pref: FloatArray, cos_k: FloatArray, sin_k: FloatArray, speed: float) -> FloatArray:
    px, py = float(pref[0]), float(pref[1])
    return _rotate_xy(px, py, math.hypot(px, py), cos_k, sin_k, speed)


def _rotate_xy(
    px: float, py: float, norm: float, cos_k: FloatArray, sin_k: FloatArray, speed: float
) -> FloatArray:
    """``(C, 2)`` rotations of ``speed * (px, py) / norm`` by the angles whose cosines and sines are
    ``cos_k``, ``sin_k`` ``(C,)``; ``norm = |(px, py)| > 0``."""
    # at full preferred speed, use the components as they are so that row 0 reproduces them bit for bit
    ux, uy = (px, py) if speed == norm else (speed * px / norm, speed * py / norm)
    out = np.empty((cos_k.shape[0], 2))
    out[:, 0] = cos_k * ux - sin_k * uy
    out[:, 1] = sin_k * ux + cos_k * uy
    return out


def _infeasible_widened(
    candidates: FloatArray,
    centroids: FloatArray,
    widened: FloatArray,
    velocities: FloatArray,
    horizon: float = 0.0,
) -> BoolArray:
    """Ray test with already widened radii; ``(C,)``. See the module docstring, step 3.

    ``s = V c^T - (v_o . c)`` ``(C, K)`` and ``|w|^2 = |v|^2 - 2 V v_o^T + |v_o|^2``; for static
    obstacles (all ``v_o = 0``, every LIDAR cluster) the ``v_o`` terms are exact zeros and are
    skipped, which leaves every value bit for bit the same.
    """
    if centroids.shape[0] == 0:
        return np.zeros(candidates.shape[0], dtype=np.bool_)
    cx, cy = centroids[:, 0], centroids[:, 1]
    vx, vy = candidates[:, 0], candidates[:, 1]
    lim = cx * cx + cy * cy - widened * widened  # (K,) |c|^2 - R^2
    vv = vx * vx + vy * vy  # (C,) |v|^2
    s = candidates @ centroids.T  # (C, K) v . c
    if np.count_nonzero(velocities):
        ox, oy = velocities[:, 0], velocities[:, 1]
        s -= ox * cx + oy * cy
        # |v - v_o|^2, (C, K)
        ww = vv[:, None] - 2.0 * (candidates @ velocities.T) + (ox * ox + oy * oy)
        rhs = ww * lim
    else:
        ww = vv[:, None]
        rhs = ww * lim
    return _hit_reduce(s, ww, rhs, horizon)


def _hit_reduce(s: FloatArray, ww: FloatArray, rhs: FloatArray, horizon: float) -> BoolArray:
    """``(C,)`` any-hit over obstacles from ``s = w . c``, ``ww = |w|^2`` and ``rhs = |w|^2 (|c|^2 - R^2)``.

    The ray ``t w`` enters the disk iff ``s > 0`` and ``s^2 > rhs``; it enters at
    ``t_in = (s - sqrt(s^2 - rhs)) / |w|^2`` (negative when already inside). With a time horizon
    ``tau > 0`` a hit counts only if ``t_in <= tau``, i.e. ``s - tau |w|^2 <= sqrt(s^2 - rhs)``.
    """
    hit: BoolArray = s > 0.0
    if horizon > 0.0:
        lin = s - horizon * ww
        s = s * s
        hit &= s > rhs
        disc = s - rhs
        np.maximum(disc, 0.0, out=disc)
        hit &= lin <= np.sqrt(disc)
    else:
        s *= s
        hit &= s > rhs
    out: BoolArray = np.logical_or.reduce(hit, axis=1)
    return out


def infeasible_candidates(
    candidates: FloatArray,
    centroids: FloatArray,
    radii: FloatArray,
    velocities: FloatArray,
    robot_radius: float,
    params: AvoidanceParams,
) -> BoolArray:
    """Mask ``(C,)`` of candidate velocities ``(C, 2)`` whose relative velocity to some obstacle
    (centroids ``(K, 2)``, cluster radii ``(K,)``, velocities ``(K, 2)``) points into its widened
    disk. No warning-zone or field-of-view filtering here: pass the obstacles to test."""
    return _infeasible_widened(
        np.asarray(candidates, dtype=np.float64),
        np.asarray(centroids, dtype=np.float64).reshape(-1, 2),
        widened_radius(radii, robot_radius, params),
        np.asarray(velocities, dtype=np.float64).reshape(-1, 2),
        params.time_horizon_s,
    )


@dataclass(frozen=True, slots=True)
class Obstacles:
    """Obstacles as the ray test takes them: centroids ``cen`` ``(K, 2)`` (robot frame), ``lim =
    |c|^2 - R^2`` ``(K,)`` (``+inf`` for a static obstacle that is not considered), velocities
    ``vel`` ``(K, 2)`` (``None``: all static); ``n_considered`` clusters of this step and
    ``n_remembered`` remembered ones, which come last; ``body_lim`` ``(K,)``: ``|c|^2 - R_b^2`` for
    the unwidened disk ``R_b = (r + r_body) * safety_factor`` that the body must never enter (``+inf``
    where ``lim`` is)."""

    cen: FloatArray
    lim: FloatArray
    vel: FloatArray | None
    n_considered: int
    n_remembered: int = 0
    body_lim: FloatArray | None = None
    hidden: BoolArray | None = None
    """``(n_remembered,)``: remembered obstacles no part of which lies in any field of view now (beside
    or behind the robot); None: none is."""

    def blocks(self, velocities: FloatArray, horizon: float = 0.0) -> BoolArray:
        """Mask ``(N,)``: velocities ``(N, 2)`` whose ray enters some widened disk."""
        return _ray_test(velocities, self.cen, self.lim, self.vel, horizon)

    def blocks_outside_view(
        self,
        velocities: FloatArray,
        out_of_view: BoolArray,
        horizon: float = 0.0,
        hidden_horizon: float = 0.0,
    ) -> BoolArray:
        """``blocks``, with the remembered obstacles counting for the velocities flagged ``out_of_view``
        ``(N,)`` (in view, what the sensors see now decides), and the ``hidden`` ones, wholly out of
        view, also for every velocity whose ray enters them within ``hidden_horizon`` s (0: never;
        ``horizon`` too, if that is shorter): a direction in view may still take the body past
        something beside or behind it that no sensor sees."""
        m = self.n_remembered
        if m == 0:
            return self.blocks(velocities, horizon)
        k = self.cen.shape[0] - m
        vel = None if self.vel is None else self.vel[:k]
        cur = _ray_test(velocities, self.cen[:k], self.lim[:k], vel, horizon)
        hid = self.hidden
        if hid is None or hidden_horizon <= 0.0 or not np.logical_or.reduce(hid):
            mem = _ray_test(velocities, self.cen[k:], self.lim[k:], None, horizon)
            out: BoolArray = cur | (mem & out_of_view)
            return out
        cen, lim = self.cen[k:], self.lim[k:]
        near = hidden_horizon if horizon <= 0.0 else min(horizon, hidden_horizon)
        out = cur | (_ray_test(velocities, cen, lim, None, horizon) & out_of_view)
        out |= _ray_test(velocities, cen[hid], lim[hid], None, near)
        return out

    def blocks_hidden_within(self, directions: FloatArray, distance: float) -> BoolArray:
        """Mask ``(N,)``: unit ``directions`` ``(N, 2)`` whose ray enters a ``hidden`` remembered
        obstacle's widened disk within ``distance`` of travel (``blocks_outside_view``'s
        ``hidden_horizon`` at unit speed); all False without hidden obstacles or ``distance <= 0``."""
        hid = self.hidden
        m = self.n_remembered
        if hid is None or m == 0 or distance <= 0.0 or not np.logical_or.reduce(hid):
            return np.zeros(directions.shape[0], dtype=np.bool_)
        k = self.cen.shape[0] - m
        return _ray_test(directions, self.cen[k:][hid], self.lim[k:][hid], None, distance)

    def body_block(
        self, velocities: FloatArray, horizon: float, *, remembered_only: bool = False
    ) -> BoolArray:
        """Mask ``(N,)``: velocities ``(N, 2)`` whose ray, relative to each obstacle's velocity, enters
        a body disk (``body_lim``, not the widened one) within ``horizon`` s (0: ever); of the
        remembered obstacles alone if ``remembered_only``."""
        m = self.n_remembered
        if self.body_lim is None or (remembered_only and m == 0):
            return np.zeros(velocities.shape[0], dtype=np.bool_)
        if remembered_only:
            return _ray_test(velocities, self.cen[-m:], self.body_lim[-m:], None, horizon)
        return _ray_test(velocities, self.cen, self.body_lim, self.vel, horizon)

    def entry_times(self, velocities: FloatArray) -> FloatArray:
        """``(N,)``: for each velocity ``(N, 2)``, the first time its ray (relative to each obstacle's
        velocity) enters a widened disk, ``t_in = (s - sqrt(s^2 - |w|^2 lim)) / |w|^2`` clipped at 0
        (already inside, moving in), ``+inf`` if it never does."""
        v = velocities
        s = v @ self.cen.T  # (N, K)
        ww = (v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1])[:, None]
        if self.vel is not None and np.count_nonzero(self.vel):
            ox, oy = self.vel[:, 0], self.vel[:, 1]
            s = s - (ox * self.cen[:, 0] + oy * self.cen[:, 1])
            ww = ww - 2.0 * (v @ self.vel.T) + (ox * ox + oy * oy)
        with np.errstate(invalid="ignore", divide="ignore"):
            disc = s * s - ww * self.lim
            hit = (s > 0.0) & (disc > 0.0) & (ww > 0.0)
            t = np.where(hit, (s - np.sqrt(np.where(hit, disc, 0.0))) / np.where(hit, ww, 1.0), np.inf)
        t = np.maximum(t, 0.0)
        out: FloatArray = np.min(t, axis=1) if t.shape[1] else np.full(v.shape[0], np.inf)
        return out

    def contains(self, point: FloatArray) -> bool:
        """The robot-frame ``point`` ``(2,)`` lies inside some widened disk: ``|p - c|^2 < R^2``, i.e.
        ``|p|^2 - 2 p . c + lim < 0`` (never for ``lim = +inf``)."""
        gx, gy = float(point[0]), float(point[1])
        val = self.cen @ np.array([-2.0 * gx, -2.0 * gy])
        val += self.lim
        val += gx * gx + gy * gy
        return bool(np.logical_or.reduce(val < 0.0)) if val.shape[0] else False


def _obstacles(
    clusters: Clusters,
    robot_radius: float,
    fov_rows: list[list[float]],
    params: AvoidanceParams,
    remembered: tuple[FloatArray, FloatArray] | None = None,
) -> Obstacles | None:
    """The considered obstacles (module docstring, steps 2 and 3) of ``clusters`` and, if given, the
    ``remembered`` static ones (centroids ``(M, 2)`` robot frame, radii ``(M,)``; out of every field
    of view by construction, so only the warning zone applies to them); ``None``: nothing considered.

    For static obstacles every one of the ``K`` clusters is kept with ``|c|^2 - R^2 = +inf`` for
    those not considered (``s^2 > |v|^2 * inf`` is false for finite ``s`` and ``|v| > 0``), which
    spares the masking; moving ones are masked as usual (``|w|^2`` may be 0 there, and ``0 * inf``).
    """
    cur = _current(clusters, robot_radius, fov_rows, params)
    if remembered is None or remembered[1].shape[0] == 0:
        return cur
    mc, mr = remembered
    m2 = mc[:, 0] * mc[:, 0]
    m2 += mc[:, 1] * mc[:, 1]
    near = np.sqrt(m2) - mr <= params.warning_zone_m
    n_mem = int(np.count_nonzero(near))
    if n_mem == 0:
        return cur
    body = (mr[near] + robot_radius) * params.safety_factor
    widened = body + params.safety_margin_m
    mlim = m2[near] - widened * widened
    blim = m2[near] - body * body
    mcen = mc[near]
    hidden = ~_seen(mcen[:, 0], mcen[:, 1], mr[near], fov_rows) if fov_rows else None
    if cur is None:
        return Obstacles(mcen, mlim, None, 0, n_mem, blim, hidden)
    cur_blim = cur.body_lim if cur.body_lim is not None else np.full(cur.lim.shape[0], np.inf)
    vel = None if cur.vel is None else np.concatenate((cur.vel, np.zeros((n_mem, 2))))
    return Obstacles(
        np.concatenate((cur.cen, mcen)),
        np.concatenate((cur.lim, mlim)),
        vel,
        cur.n_considered,
        n_mem,
        np.concatenate((cur_blim, blim)),
        hidden,
    )


def _current(
    clusters: Clusters, robot_radius: float, fov_rows: list[list[float]], params: AvoidanceParams
) -> Obstacles | None:
    """``_obstacles`` of this step's clusters alone."""
    cen = clusters.centroid
    if cen.shape[0] == 0 or not fov_rows:
        return None
    rad = clusters.radius
    cx, cy = cen[:, 0], cen[:, 1]
    c2 = cx * cx
    c2 += cy * cy
    near: BoolArray = np.sqrt(c2) - rad <= params.warning_zone_m
    if not np.logical_or.reduce(near):  # the ufunc itself: ndarray.any() adds a Python-level wrapper
        return None
    near &= _seen(cx, cy, rad, fov_rows)
    n_cons = int(np.count_nonzero(near))
    if n_cons == 0:
        return None
    widened = rad + robot_radius
    widened *= params.safety_factor
    widened += params.safety_margin_m
    widened *= widened
    body = rad + robot_radius
    body *= params.safety_factor
    body *= body
    vel = clusters.velocity
    if np.count_nonzero(vel):
        lim = c2[near]
        lim -= widened[near]
        return Obstacles(cen[near], lim, vel[near], n_cons, 0, c2[near] - body[near])
    lim = c2 - widened
    blim = c2 - body
    if n_cons < near.shape[0]:
        lim[~near] = np.inf
        blim[~near] = np.inf
    return Obstacles(cen, lim, None, n_cons, 0, blim)


def _evaluate(
    px: float,
    py: float,
    norm: float,
    speed: float,
    clusters: Clusters,
    robot_radius: float,
    fov_rows: list[list[float]],
    cos_k: FloatArray,
    sin_k: FloatArray,
    params: AvoidanceParams,
) -> tuple[FloatArray, BoolArray | None, int]:
    """Candidates ``(C, 2)``, their infeasible mask ``(C,)`` (``None``: nothing is considered, all
    are feasible) and the number of obstacles considered, for a preferred velocity ``(px, py)`` of
    norm ``norm > 0`` and candidate speed ``speed > 0``.

    Same values, bit for bit, as ``considered_mask`` + ``infeasible_candidates`` on the considered
    obstacles (``_obstacles``)."""
    cand = _rotate_xy(px, py, norm, cos_k, sin_k, speed)
    obs = _current(clusters, robot_radius, fov_rows, params)
    if obs is None:
        return cand, None, 0
    return cand, obs.blocks(cand, params.time_horizon_s), obs.n_considered


def _ray_test(
    cand: FloatArray, cen: FloatArray, lim: FloatArray, vel: FloatArray | None, horizon: float = 0.0
) -> BoolArray:
    """Mask ``(C,)``: candidates ``(C, 2)`` whose ray enters a disk ``(cen (K, 2), |c|^2 - R^2 = lim (K,))``
    of obstacles moving at ``vel`` ``(K, 2)`` (``None``: all static), within ``horizon`` seconds if
    ``horizon > 0``. See ``_infeasible_widened`` and ``_hit_reduce``."""
    vx, vy = cand[:, 0], cand[:, 1]
    vv = vx * vx + vy * vy  # (C,) |v|^2
    s = cand @ cen.T  # (C, K) v . c
    if vel is not None and np.count_nonzero(vel):
        ox, oy = vel[:, 0], vel[:, 1]
        s -= ox * cen[:, 0] + oy * cen[:, 1]
        ww = vv[:, None] - 2.0 * (cand @ vel.T) + (ox * ox + oy * oy)  # |v - v_o|^2, (C, K)
    else:
        ww = vv[:, None]
    return _hit_reduce(s, ww, ww * lim, horizon)


def _select(
    px: float, py: float, current: tuple[float, float], infeasible: BoolArray, offsets: FloatArray,
    abs_offsets: FloatArray, path_weight: float,
) -> int:
    """Index of the least-cost feasible candidate (module docstring, step 4), ``-1`` if none;
    ``abs_offsets = |offsets|``."""
    if not infeasible[0]:
        return 0
    if np.logical_and.reduce(infeasible):
        return -1
    cost = abs_offsets
    cx, cy = current
    if path_weight > 0.0 and (cx != 0.0 or cy != 0.0):
        phi = math.atan2(px * cy - py * cx, px * cx + py * cy)  # current direction relative to preferred
        dev = offsets - phi
        dev += math.pi
        dev %= TWO_PI
        dev -= math.pi
        np.abs(dev, out=dev)
        dev *= path_weight
        cost = abs_offsets + dev
    return int(np.where(infeasible, np.inf, cost).argmin())


@dataclass(frozen=True, slots=True)
class Choice:
    """The controller's choice for one step (``decide``).

    ``index`` of the chosen candidate (``-1``: none feasible), its ``velocity`` ``(2,)`` (``None``
    when none is feasible; zeros for a zero cruise speed), the considered ``obstacles`` (``None``:
    none), whether the preferred direction itself is uncovered (``preferred_blind``), how many
    candidates were excluded as uncovered (``n_blind``) and, when no candidate is feasible, the
    least-cost one that only the coverage rule excluded (``look_index``, ``-1``: none); the
    ``candidates`` ``(C, 2)`` and the ``blind`` mask ``(C,)`` (None: no coverage rule)."""

    index: int
    velocity: FloatArray | None
    obstacles: Obstacles | None
    preferred_blind: bool = False
    n_blind: int = 0
    look_index: int = -1
    candidates: FloatArray | None = None
    blind: BoolArray | None = None

    @property
    def n_considered(self) -> int:
        """Clusters of this step considered (remembered ones not included)."""
        return 0 if self.obstacles is None else self.obstacles.n_considered

    @property
    def n_remembered(self) -> int:
        """Remembered obstacles considered."""
        return 0 if self.obstacles is None else self.obstacles.n_remembered


def decide(
    px: float,
    py: float,
    current: tuple[float, float],
    clusters: Clusters,
    robot_radius: float,
    fov_rows: list[list[float]],
    offsets: FloatArray,
    abs_offsets: FloatArray,
    cos_k: FloatArray,
    sin_k: FloatArray,
    params: AvoidanceParams,
    remembered: tuple[FloatArray, FloatArray] | None = None,
    blind: BoolArray | None = None,
    out_of_view: BoolArray | None = None,
) -> Choice:
    """The controller's lean ``choose``, plus the ``remembered`` obstacles (``_obstacles``) and the
    coverage rule: candidates flagged in ``blind`` ``(C,)`` (their direction is not covered,
    ``uncovered``) are excluded.

    ``(px, py)`` must be non-zero; ``current`` is the current motion ``(vx, vy)``; ``fov_rows =
    fov_table(...).tolist()``. Without ``remembered`` and ``blind``, the same choice, bit for bit,
    as ``choose``; like ``choose``, a zero cruise speed gives index -1 with a zero velocity:
    feasible, not moving."""
    norm = math.hypot(px, py)
    speed = min(norm, params.cruise_speed_mps)
    if speed <= 0.0:
        return Choice(-1, np.zeros(2), None)
    cand = _rotate_xy(px, py, norm, cos_k, sin_k, speed)
    obs = _obstacles(clusters, robot_radius, fov_rows, params, remembered)
    if obs is None:
        infeasible = None
    elif out_of_view is None:
        infeasible = obs.blocks(cand, params.time_horizon_s)
    else:
        flank = 0.5 * params.coverage_distance_m / speed  # the stretch the coverage rule does not check
        infeasible = obs.blocks_outside_view(cand, out_of_view, params.time_horizon_s, flank)
    pref_blind, n_blind, blocked = False, 0, infeasible
    if blind is not None:
        n_blind = int(np.count_nonzero(blind))
        if n_blind:
            pref_blind = bool(blind[0])
            infeasible = blind if infeasible is None else infeasible | blind
    idx = 0 if infeasible is None else _select(
        px, py, current, infeasible, offsets, abs_offsets, params.path_weight
    )
    look = -1
    if idx < 0 and n_blind:  # every covered candidate is blocked: the best one out of view, if any
        free = np.zeros(cand.shape[0], dtype=np.bool_) if blocked is None else blocked
        look = _select(px, py, current, free, offsets, abs_offsets, params.path_weight)
    return Choice(idx, cand[idx].copy() if idx >= 0 else None, obs, pref_blind, n_blind, look, cand, blind)


def uncovered(ux: FloatArray, uy: FloatArray, distance: float, fov_rows: list[list[float]]) -> BoolArray:
    """Mask ``(C,)`` of the unit directions ``(ux, uy)`` ``(C,)`` (robot frame) that no active sensor
    covers: the point at ``distance / 2`` or the one at ``distance`` along the direction is outside
    every field of view (``fov_rows = fov_table(...).tolist()``, non-empty; bearing from each
    sensor's origin and its range, as ``in_fov`` with a zero radius)."""
    c = ux.shape[0]
    x = np.concatenate((0.5 * distance * ux, distance * ux))
    y = np.concatenate((0.5 * distance * uy, distance * uy))
    seen = _seen(x, y, np.zeros(2 * c), fov_rows)
    out: BoolArray = ~(seen[:c] & seen[c:])
    return out


def choose(
    preferred: FloatArray,
    current: FloatArray,
    clusters: Clusters,
    robot_radius: float,
    fov_tab: FloatArray,
    offsets: FloatArray,
    cos_k: FloatArray,
    sin_k: FloatArray,
    params: AvoidanceParams,
) -> MdvoResult:
    """``choose_velocity`` with the per-controller constants precomputed (``fov_table``,
    ``candidate_offsets`` and their cosines and sines)."""
    px, py = float(preferred[0]), float(preferred[1])
    norm = math.hypot(px, py)
    speed = min(norm, params.cruise_speed_mps)
    n = offsets.shape[0]
    if speed <= 0.0:
        return MdvoResult(np.zeros(2), True, -1, 0, np.zeros(n, dtype=np.bool_))
    cand, infeasible, n_cons = _evaluate(
        px, py, norm, speed, clusters, robot_radius, fov_tab.tolist(), cos_k, sin_k, params
    )
    if infeasible is None:
        infeasible = np.zeros(n, dtype=np.bool_)
    cur = (float(current[0]), float(current[1]))
    idx = _select(px, py, cur, infeasible, offsets, np.abs(offsets), params.path_weight)
    if idx < 0:
        return MdvoResult(np.zeros(2), False, -1, n_cons, infeasible, cand)
    return MdvoResult(cand[idx].copy(), True, idx, n_cons, infeasible, cand)


def choose_velocity(
    preferred: FloatArray,
    current: FloatArray,
    clusters: Clusters,
    robot_radius: float,
    fovs: Sequence[SensorFov],
    params: AvoidanceParams,
) -> MdvoResult:
    """Pick the feasible candidate of least deviation from ``preferred`` ``(2,)``.

    ``current`` ``(2,)`` is the current motion (last commanded velocity, zero if none), used for
    the ``path_weight`` tie-break; ``clusters`` are in the robot frame; ``fovs`` are the active
    sensors. A zero ``preferred`` gives a zero velocity with ``feasible=True`` and ``index=-1``.
    """
    off = candidate_offsets(params.n_candidates)
    return choose(
        np.asarray(preferred, dtype=np.float64),
        np.asarray(current, dtype=np.float64),
        clusters,
        robot_radius,
        fov_table(fovs),
        off,
        np.cos(off),
        np.sin(off),
        params,
    )
