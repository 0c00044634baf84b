"""The numpy reference twin of the avoidance step's compiled kernels: ``RefController``,
``RefObstacleMemory``, ``RefCoverage`` and ``ref_wholly_in_view`` are the controller and the
memory as they were before the kernels (commit 2785010), numpy throughout, on ``mdvo``'s numpy
functions (``decide``, whose twin in turn is ``mdvo_kernels.decide``). ``test_step_kernels.py``
holds the compiled step to them, decision for decision, bit for bit.

Frozen on purpose: it changes only if the controller's behaviour is meant to change.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from omniant.avoidance.controller import PROGRESS_M, Decision, Mode
from omniant.avoidance.mdvo import Choice, _seen, candidate_offsets, decide, fov_table, uncovered
from omniant.avoidance.params import AvoidanceParams
from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorFov
from omniant.core.types import BoolArray, Clusters, FloatArray, IntArray


class RefCoverage:
    """The coverage rule for ``n_candidates`` directions: ``mdvo.uncovered`` at ``distance``,
    tabulated once for ``N = n_candidates * m`` directions ``2 pi i / N`` (``m`` the least that makes
    the step at most ``max_step_rad``, 0.1°), so that a step costs one lookup per candidate.

    Candidate ``k`` lies at ``offset_k = j 2 pi / n_candidates`` from the preferred direction
    (``candidate_offsets``), i.e. exactly ``j m`` table steps; the preferred direction is rounded to
    the nearest table direction, so every candidate is judged at most half a step (0.05°) off.

    **Seen recently.** With the pose estimates of the last ``history_steps`` steps (:meth:`record`;
    at most ``max_poses`` of them are kept, evenly spaced, the newest always), a direction not
    covered now still counts as covered if both its points (``distance / 2`` and ``distance``
    ahead, world frame) were inside an active field of view from one of those poses: the robot saw
    that ground, and what it saw there is in the obstacle memory (``seen_free_s``, 0.5 s, is far
    shorter than ``memory_s``). A moving obstacle may have come in since, unseen: 0.05 m at 0.1 m/s.
    """

    def __init__(
        self,
        fov_rows: list[list[float]],
        distance: float,
        n_candidates: int,
        max_step_rad: float = math.radians(0.1),
        history_steps: int = 0,
        max_poses: int = 40,
        flank_m: float = 0.0,
        flank_rad: float = 0.0,
    ) -> None:
        self._rows = fov_rows
        self.distance = float(distance)
        on = flank_m > 0.0 and flank_rad > 0.0
        self._flanks = [(float(flank_m), float(flank_rad)), (float(flank_m), -float(flank_rad))] if on else []
        self.history_steps = int(history_steps)
        self._stride = max(1, math.ceil(self.history_steps / max(1, max_poses)))
        self._keep = math.ceil(self.history_steps / self._stride) if self.history_steps > 0 else 0
        self._count = 0
        self._offsets = candidate_offsets(n_candidates)
        self._poses: FloatArray = np.zeros((0, 3))
        m = max(1, math.ceil(2.0 * math.pi / n_candidates / max_step_rad))
        self.n_directions = n = n_candidates * m
        ang = np.arange(n) * (2.0 * math.pi / n)
        self.table: BoolArray = uncovered(np.cos(ang), np.sin(ang), distance, fov_rows)
        """``(N,)``: direction ``2 pi i / N`` (robot frame) is not covered."""
        centre = self.table
        for rho, side in self._flanks:  # the body's boundary either side of the direction
            fx, fy = rho * np.cos(ang + side), rho * np.sin(ang + side)
            self.table = self.table | ~_seen(fx, fy, np.zeros(n), fov_rows)
        if self._flanks and self.table[0] and not centre[0]:  # no flank seen even straight ahead
            self._flanks, self.table = [], centre
        steps = np.rint(candidate_offsets(n_candidates) * (n_candidates / (2.0 * math.pi))).astype(np.int64)
        self._bins: IntArray = steps * m
        self._per_rad = n / (2.0 * math.pi)

    def covers(self, direction: FloatArray) -> bool:
        """A sensor covers the robot-frame ``direction`` ``(2,)`` (non-zero) now (the table)."""
        b = round(math.atan2(float(direction[1]), float(direction[0])) * self._per_rad) % self.n_directions
        return not bool(self.table[b])

    def clear(self) -> None:
        """Forget the pose history."""
        self._poses = np.zeros((0, 3))
        self._count = 0

    def record(self, pose: FloatArray) -> None:
        """Add the step's pose estimate ``[x, y, theta]`` to the history: the newest always, older
        ones every ``stride`` steps, covering the last ``history_steps``."""
        if self.history_steps <= 0:
            return
        p = np.asarray(pose, dtype=np.float64).reshape(1, 3)
        if self._count % self._stride and self._poses.shape[0]:
            self._poses[-1] = p[0]  # between kept steps: the newest replaces the last
        else:
            self._poses = np.concatenate((self._poses, p))[-(self._keep + 1) :]
        self._count += 1

    def blind(self, px: float, py: float, pose: FloatArray | None = None) -> BoolArray:
        """Mask ``(C,)`` of the candidates about the preferred direction ``(px, py)`` (non-zero) that
        no active sensor covers now nor, from the recorded poses, recently (``pose``: the current
        estimate; None: now only)."""
        th = math.atan2(py, px)
        b0 = round(th * self._per_rad)
        idx = self._bins + b0
        idx %= self.n_directions
        out: BoolArray = self.table[idx]
        if pose is None or self._poses.shape[0] == 0 or not np.logical_or.reduce(out):
            return out
        k = np.flatnonzero(out)
        out = out.copy()
        out[k[self._seen_recently(pose, self._offsets[k] + (th + float(pose[2])))]] = False
        return out

    def _seen_recently(self, pose: FloatArray, world_angles: FloatArray) -> BoolArray:
        """Mask ``(n,)``: both points of each world-frame direction from ``pose`` were in view from
        some recorded pose (``_seen``, zero radius)."""
        n = world_angles.shape[0]
        d = self.distance
        ca, sa = np.cos(world_angles), np.sin(world_angles)
        xs = [0.5 * d * ca, d * ca] + [rho * np.cos(world_angles + a) for rho, a in self._flanks]
        ys = [0.5 * d * sa, d * sa] + [rho * np.sin(world_angles + a) for rho, a in self._flanks]
        qx = float(pose[0]) + np.concatenate(xs)
        qy = float(pose[1]) + np.concatenate(ys)
        hx, hy, ht = self._poses[:, 0, None], self._poses[:, 1, None], self._poses[:, 2, None]
        c, s = np.cos(ht), np.sin(ht)
        dx, dy = qx[None, :] - hx, qy[None, :] - hy  # (H, P n)
        rx, ry = (c * dx + s * dy).ravel(), (-s * dx + c * dy).ravel()
        seen = _seen(rx, ry, np.zeros(rx.shape[0]), self._rows).reshape(hx.shape[0], -1)
        seen_any = np.logical_or.reduce(seen, axis=0)  # (P n,) by some recorded pose
        out: BoolArray = np.ones(n, dtype=np.bool_)
        for j in range(len(xs)):  # every point of the direction
            out &= seen_any[j * n : (j + 1) * n]
        return out


def ref_wholly_in_view(centroids: FloatArray, radii: FloatArray, fov_rows: list[list[float]]) -> BoolArray:
    """Mask ``(M,)`` of disks (centroids ``(M, 2)`` robot frame, radii ``(M,)``) that lie wholly inside
    some field of view: seen from the sensor at distance ``d > r``, ``|wrap(bearing - yaw)| +
    asin(r / d) <= half_angle`` and ``d + r <= range`` (``fov_rows = fov_table(...).tolist()``).

    The twin of ``mdvo.in_fov``, which asks whether *any* part is inside: a remembered cluster that
    straddles the edge of the view is only partly re-observed, so it is kept."""
    out = np.zeros(radii.shape[0], dtype=np.bool_)
    for fx, fy, yaw, half, reach in fov_rows:
        rx = centroids[:, 0] - fx
        ry = centroids[:, 1] - fy
        d = np.hypot(rx, ry)
        off = np.abs((np.arctan2(ry, rx) - yaw + math.pi) % (2.0 * math.pi) - math.pi)
        outside = d > radii
        ang = np.arcsin(np.minimum(1.0, radii / np.where(outside, d, 1.0)))
        out |= outside & (off + ang <= half) & (d + radii <= reach)
    return out


DEDUP_M = 0.02
"""A remembered disk lying inside a newer one grown by this much is dropped as the same obstacle (the
same surface re-remembered each step while it straddles the edge of the view)."""


class RefObstacleMemory:
    """Clusters seen in earlier control steps, kept in the odometry (world) frame.

    Each step: :meth:`recall` at the step's pose estimate, then :meth:`store` of the step's clusters
    inside the zone (``zone_m``: the warning zone, surface distance ``|c| - r`` from the robot
    centre). ``recall`` judges the previous step's clusters and the remembered ones alike: what lies
    wholly in view inside the zone is replaced by the current data (dropped), the rest is remembered,
    for ``horizon_steps`` after it was seen; so only clusters that left the view (or the zone) are
    held. At most ``capacity`` entries are kept (the newest); ``fov_rows = fov_table(...).tolist()``.
    """

    def __init__(
        self, fov_rows: list[list[float]], horizon_steps: int, zone_m: float, capacity: int = 512
    ) -> None:
        self._rows = fov_rows
        self.zone_m = float(zone_m)
        self.horizon_steps = int(horizon_steps)
        self.capacity = int(capacity)
        if self.capacity < 1:  # a slice [-0:] would keep everything, not nothing
            raise ValueError(f"ObstacleMemory capacity must be at least 1, got {capacity!r}")
        self.clear()

    def clear(self) -> None:
        """Forget everything."""
        self._xy: FloatArray = np.zeros((0, 2))
        self._r: FloatArray = np.zeros(0)
        self._born: IntArray = np.zeros(0, dtype=np.int64)
        self._last_xy: FloatArray = np.zeros((0, 2))
        self._last_r: FloatArray = np.zeros(0)
        self._step = 0

    def __len__(self) -> int:
        """Remembered entries (the previous step's clusters not counted until ``recall``)."""
        return int(self._r.shape[0])

    def recall(self, pose: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Remembered obstacles at ``pose`` ``[x, y, theta]`` not replaced by the current data:
        centroids ``(M, 2)`` in the robot frame and radii ``(M,)``."""
        m, k = self._r.shape[0], self._last_r.shape[0]
        if m + k == 0:
            return self._xy, self._r
        xy = self._xy if k == 0 else np.concatenate((self._xy, self._last_xy))
        r = self._r if k == 0 else np.concatenate((self._r, self._last_r))
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        c, s = math.cos(th), math.sin(th)
        dx = xy[:, 0] - x
        dy = xy[:, 1] - y
        rel = np.empty_like(xy)
        rel[:, 0] = c * dx + s * dy
        rel[:, 1] = -s * dx + c * dy
        keep = np.ones(m + k, dtype=np.bool_)
        keep[:m] = self._step - self._born <= self.horizon_steps
        if self._rows:
            zone = np.hypot(rel[:, 0], rel[:, 1]) - r <= self.zone_m
            keep &= ~(zone & ref_wholly_in_view(rel, r, self._rows))
        if k and m and np.logical_or.reduce(keep[m:]):
            # an older entry that a newly remembered one covers (within DEDUP_M) is the same thing
            new = xy[m:][keep[m:]]
            gap = np.hypot(xy[:m, 0, None] - new[None, :, 0], xy[:m, 1, None] - new[None, :, 1])
            gap += r[:m, None]
            gap -= r[m:][keep[m:]][None, :]
            keep[:m] &= ~np.logical_or.reduce(gap <= DEDUP_M, axis=1)
        if k or not np.logical_and.reduce(keep):
            born = self._born
            if k:
                born = np.concatenate((born, np.full(k, self._step - 1, dtype=np.int64)))
            n = self.capacity
            self._xy, self._r, self._born = xy[keep][-n:], r[keep][-n:], born[keep][-n:]
            rel = rel[keep][-n:]
            self._last_xy, self._last_r = self._last_xy[:0], self._last_r[:0]
        return rel, self._r.copy()

    def store(self, pose: FloatArray, clusters: Clusters) -> None:
        """Hold the step's ``clusters`` (robot frame) seen from ``pose`` inside the zone, for the next
        ``recall``; then advance one step."""
        self._step += 1
        cen, rad = clusters.centroid, clusters.radius
        if cen.shape[0] == 0 or self.horizon_steps <= 0:
            return
        near = np.hypot(cen[:, 0], cen[:, 1]) - rad <= self.zone_m
        cen, rad = cen[near], rad[near]
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        c, s = math.cos(th), math.sin(th)
        world = np.empty_like(cen)
        world[:, 0] = x + c * cen[:, 0] - s * cen[:, 1]
        world[:, 1] = y + s * cen[:, 0] + c * cen[:, 1]
        self._last_xy, self._last_r = world, rad


class RefController:
    """MDVO with a remembered motion direction, the reverse manoeuvre, an obstacle memory and the
    coverage rule.

    ``robot_radius_m`` is ``RobotParams.body_radius_m``; ``fovs`` are the active sensors' fields of
    view in the robot frame (an empty sequence means no sensor: nothing is ever considered, no
    direction is restricted); ``period_s`` is the control period, which turns ``memory_s`` and
    ``unreachable_after_s`` into steps.
    """

    def __init__(
        self,
        params: AvoidanceParams,
        robot_radius_m: float,
        fovs: Sequence[SensorFov],
        *,
        period_s: float = 0.1,
        covered_only: bool = False,
    ) -> None:
        if not (robot_radius_m > 0.0 and math.isfinite(robot_radius_m)):
            raise ConfigError(
                "AvoidanceController.robot_radius_m", f"must be a positive number, got {robot_radius_m!r}"
            )
        if not (period_s > 0.0 and math.isfinite(period_s)):
            raise ConfigError("AvoidanceController.period_s", f"must be a positive number, got {period_s!r}")
        self.params = params
        self.covered_only = covered_only  # the RADAR alone's rule (added with it: two lines in step)
        self.robot_radius_m = float(robot_radius_m)
        self.fovs = tuple(fovs)
        self._fov_rows = fov_table(self.fovs).tolist()
        self._offsets = candidate_offsets(params.n_candidates)
        self._abs_offsets = np.abs(self._offsets)
        self._margins: dict[float, AvoidanceParams] = {}
        self._dev = self._offsets.tolist()
        self._cos = np.cos(self._offsets)
        self._sin = np.sin(self._offsets)
        self.memory = RefObstacleMemory(
            self._fov_rows, round(params.memory_s / period_s), params.warning_zone_m
        )
        self._stall_limit = math.ceil(params.unreachable_after_s / period_s - 1e-9)
        self._reverse_horizon = params.reverse_min_steps * period_s
        covers = params.coverage_distance_m > 0.0 and self._fov_rows
        self._coverage = (
            RefCoverage(
                self._fov_rows,
                params.coverage_distance_m,
                params.n_candidates,
                history_steps=round(params.seen_free_s / period_s),
                flank_m=self.robot_radius_m,
                flank_rad=math.radians(params.flank_angle_deg),
            )
            if covers
            else None
        )
        self.reset()

    def reset(self) -> None:
        """Forget the motion direction, any manoeuvre, the obstacle memory and the goal's progress;
        zero the reverse count."""
        self._heading = (0.0, 0.0)
        self._reversing = False
        self._reverse_steps = 0
        self._reverse_count = 0
        self.memory.clear()
        if self._coverage is not None:
            self._coverage.clear()
        self.forget_goal()

    def forget_goal(self) -> None:
        """Start the goal's progress afresh (a new goal, or the same one sent again)."""
        self._goal_key: tuple[float, float] | None = None
        self._best = math.inf
        self._stall = 0
        self._unreachable = False

    @property
    def reverse_count(self) -> int:
        """Number of times the controller entered a reverse manoeuvre."""
        return self._reverse_count

    @property
    def heading(self) -> FloatArray:
        """Current motion direction (last MDVO velocity, ``(2,)``; zero if none)."""
        return np.array(self._heading)

    @property
    def reversing(self) -> bool:
        """A reverse manoeuvre is under way."""
        return self._reversing

    def step(
        self,
        preferred_velocity: FloatArray,
        clusters: Clusters,
        pose: FloatArray | None = None,
        goal: FloatArray | None = None,
        *,
        may_look: bool = False,
        margin_m: float | None = None,
    ) -> Decision:
        """Choose the velocity ``(2,)`` for this control step (robot frame, see ``Decision``).

        ``pose``: the pose estimate ``[x, y, theta]`` (odometry frame) the clusters were seen from;
        with it the controller remembers obstacles that leave every field of view (without it, no
        memory). ``goal``: the active waypoint ``(2,)`` in the same frame (needs ``pose``), for
        ``goal_unsafe`` / ``goal_unreachable``. ``may_look``: the caller turns the robot when the mode
        is ``"look"``; without it a preferred direction no sensor covers is avoided like a blocked one.
        ``margin_m``: this step's ``safety_margin_m`` instead of the parameter's (a navigator passing
        a narrow gap its plan found; at most the parameter's).
        """
        px, py = float(preferred_velocity[0]), float(preferred_velocity[1])
        remembered = None
        if pose is not None:
            remembered = self.memory.recall(pose)
            self.memory.store(pose, clusters)
            if self._coverage is not None:
                self._coverage.record(pose)
        if px == 0.0 and py == 0.0:
            self._heading = (0.0, 0.0)
            self._reversing = False
            return Decision(np.zeros(2), "stopped", True, 0, 0.0)
        p = self.params if margin_m is None else self._with_margin(margin_m)
        blind = None if self._coverage is None else self._coverage.blind(px, py, pose)
        unseen = None if self._coverage is None else self._coverage.blind(px, py)
        ahead = blind is not None and not blind[0] and px >= 0.0  # the goal ahead, in view (or just seen)
        if ahead and not self.covered_only:
            blind = None  # MDVO as the thesis'
        behind = blind is not None and not ahead  # the goal lies behind the robot or out of view: look first
        ch = decide(
            px, py, self._heading, clusters, self.robot_radius_m, self._fov_rows,
            self._offsets, self._abs_offsets, self._cos, self._sin, p, remembered, blind, unseen,
        )
        improved = unsafe = False
        g = None
        if goal is not None and pose is not None:
            g = _to_robot(goal, pose)
            unsafe = ch.obstacles is not None and ch.obstacles.contains(g)
            improved = self._track(goal, math.hypot(float(g[0]), float(g[1])))
            if unsafe and 0 < self._stall_limit <= self._stall:
                self._unreachable = True
            if self._unreachable:
                self._heading = (0.0, 0.0)
                self._reversing = False
                return _decision(np.zeros(2), "stopped", True, 0.0, ch, unsafe, unreachable=True)
        feasible = ch.index >= 0
        keep_reversing = self._reversing and self._reverse_steps < p.reverse_min_steps
        vel = ch.velocity
        if may_look and behind and not keep_reversing:
            # turn to look (the caller), meanwhile move along the best covered feasible candidate
            self._reversing = False
            near = g is not None and math.hypot(float(g[0]), float(g[1])) < 2.0 * p.slowdown_distance_m
            if vel is None or (near and float(vel[0]) * px + float(vel[1]) * py <= 0.0):  # near: turn first
                self._heading = (0.0, 0.0)
                ok = vel is not None
                return _decision(np.zeros(2), "look", ok, 0.0, ch, unsafe, look_rad=math.atan2(py, px))
            self._heading = (float(vel[0]), float(vel[1]))
            if not improved:
                self._stall += 1
            return _decision(vel, "look", True, self._dev[ch.index], ch, unsafe, look_rad=math.atan2(py, px))
        if vel is not None and not keep_reversing:
            self._reversing = False
            self._heading = (float(vel[0]), float(vel[1]))
            if not improved:
                self._stall += 1
            mode: Mode = "clear" if ch.index == 0 else "avoid"
            return _decision(vel, mode, True, self._dev[ch.index], ch, unsafe)
        hx, hy = self._heading
        hn = math.hypot(hx, hy)
        back = None
        if hn > 0.0 and p.reverse_speed_mps > 0.0:
            k = p.reverse_speed_mps / hn
            back = np.array(((-hx * k, -hy * k),))
            obs, tau, cov = ch.obstacles, self._reverse_horizon, self._coverage
            if obs is None:
                pass
            elif cov is None:  # the thesis' reverse, checked against what the memory holds behind
                back = None if obs.body_block(back, tau, remembered_only=True)[0] else back
            elif obs.body_block(back, tau)[0]:
                back = None  # backing off would run into an obstacle (seen, or remembered behind)
            elif cov.covers(back[0]) and obs.blocks(back, tau)[0]:
                back = None  # the way back lies in view: a blocked candidate, as MDVO found
            elif not cov.covers(back[0]):
                back = None  # no blind reverse (added with the controller's rule)
        if back is None:
            self._reversing = False
            evade = self._evade(ch)
            if evade >= 0 and ch.candidates is not None:  # buys time: the way in latest, in view
                vel = ch.candidates[evade].copy()
                self._heading = (float(vel[0]), float(vel[1]))
                return _decision(vel, "evade", False, self._dev[evade], ch, unsafe)
            if may_look and ch.look_index >= 0:  # blocked in view: turn to look where it may be free
                self._heading = (0.0, 0.0)
                look = math.atan2(py, px) + self._dev[ch.look_index]
                return _decision(np.zeros(2), "look", True, 0.0, ch, unsafe, look_rad=look)
            return _decision(np.zeros(2), "stopped", feasible, 0.0, ch, unsafe)
        if not self._reversing:
            self._reversing = True
            self._reverse_steps = 0
            self._reverse_count += 1
        self._reverse_steps += 1
        vx, vy = float(back[0, 0]), float(back[0, 1])
        dev = math.atan2(px * vy - py * vx, px * vx + py * vy)
        return _decision(np.array((vx, vy)), "reverse", feasible, dev, ch, unsafe)

    def _with_margin(self, margin_m: float) -> AvoidanceParams:
        """The parameters with ``safety_margin_m = min(margin_m, the parameter's)`` (cached)."""
        m = min(float(margin_m), self.params.safety_margin_m)
        cached = self._margins.get(m)
        if cached is None:
            cached = self._margins[m] = replace(self.params, safety_margin_m=m)
        return cached

    def _evade(self, ch: Choice) -> int:
        """With every candidate blocked and no reverse: the covered candidate whose ray enters a
        widened disk last, if that is at least ``reverse_min_steps`` periods away (else -1)."""
        if ch.obstacles is None or ch.candidates is None or self._coverage is None:
            return -1
        t = ch.obstacles.entry_times(ch.candidates)
        if ch.blind is not None:
            t[ch.blind] = -np.inf
        k = int(np.argmax(t))
        return k if t[k] >= self._reverse_horizon else -1

    def _track(self, goal: FloatArray, dist: float) -> bool:
        """Progress towards ``goal`` (world ``(2,)``) now ``dist`` away: a new goal starts afresh;
        True if ``dist`` is at least ``PROGRESS_M`` below the best so far (the stall count restarts)."""
        key = (float(goal[0]), float(goal[1]))
        if key != self._goal_key:
            self._goal_key, self._best, self._stall, self._unreachable = key, math.inf, 0, False
        if dist <= self._best - PROGRESS_M:
            self._best, self._stall = dist, 0
            return True
        return False


def _decision(
    velocity: FloatArray, mode: Mode, feasible: bool, dev: float, ch: Choice, unsafe: bool,
    *, unreachable: bool = False, look_rad: float = 0.0,
) -> Decision:
    """A ``Decision`` with the counts of ``ch``."""
    return Decision(
        velocity, mode, feasible, ch.n_considered, dev, ch.n_remembered, ch.n_blind, unsafe, unreachable,
        look_rad,
    )


def _to_robot(point: FloatArray, pose: FloatArray) -> FloatArray:
    """World ``point`` ``(2,)`` in the robot frame of ``pose`` ``[x, y, theta]``: ``R(theta)^T (p - x)``."""
    dx, dy = float(point[0]) - float(pose[0]), float(point[1]) - float(pose[1])
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    return np.array((c * dx + s * dy, -s * dx + c * dy))
