"""The avoidance controller: MDVO each control step, the reverse manoeuvre, and what it knows beyond
its sensors' view (docs/avoidance.md).

State kept between steps (and nothing else): the current motion direction (the last velocity
chosen by MDVO, used for the ``path_weight`` tie-break and as the axis of a reverse manoeuvre),
whether a reverse manoeuvre is under way and for how many steps, the number of reverse manoeuvres
so far, the obstacle memory (``omniant.avoidance.memory``, when steps carry the pose estimate) and
the progress towards the current goal (when steps carry it).

Modes of a ``Decision``:

- ``"clear"``: the preferred velocity is feasible and is commanded as is.
- ``"avoid"``: the preferred velocity is blocked (by an obstacle, or it points where no active
  sensor looks); the feasible candidate of least cost is commanded.
- ``"look"``: the caller can turn the robot (``may_look``) and should, to face ``look_rad``: either
  the preferred velocity points where no active sensor looks (then the robot meanwhile moves along
  the least-cost feasible candidate that a sensor covers, MDVO as in ``"avoid"``, so an obstacle
  closing in is still avoided, or stands if there is none), or every covered candidate is blocked,
  no reverse is possible, and some candidate out of view is not known to be blocked (then it
  stands and turns to see that way).
- ``"reverse"``: no candidate is feasible (or a reverse manoeuvre has not yet lasted
  ``reverse_min_steps``); the robot moves at ``reverse_speed_mps`` opposite to the motion it had
  when it got blocked, back along the path it just drove, unless that would take its body into an
  obstacle within ``reverse_min_steps`` periods: a remembered one (out of view, but seen before) or
  one seen now, with its velocity, or, with the coverage rule, into a direction out of view (then
  ``"evade"``, ``"look"`` or ``"stopped"``). The reverse may
  enter the safety margin (as the thesis' does), never the body disk ``(r + r_body) *
  safety_factor``.
- ``"evade"``: no candidate is feasible and backing off would run into something (a body disk,
  seen or remembered, within ``reverse_min_steps`` periods; relative velocities count): the covered
  candidate whose ray enters a widened disk last, if that is at least as far off (it buys time, as
  the usual fallback of velocity-obstacle planners when every velocity collides).
- ``"stopped"``: zero preferred velocity (goal reached), blocked with no motion to reverse or a
  reverse that is blocked too, or a goal given up as unreachable (``goal_unreachable``).

**Goals closer to an obstacle than the robot may stand.** With the goal (``step(..., goal=)``), the
controller flags ``goal_unsafe`` when the goal lies inside a considered obstacle's widened disk: the
robot cannot reach it without entering the safety margin, so MDVO brings it only as near as is
safe. If it then moves for ``unreachable_after_s`` without coming 2 cm nearer the goal, the goal is
given up: ``goal_unreachable``, mode ``"stopped"``, until the goal changes.

**Compiled.** A step runs MDVO, the memory and the coverage rule as numba kernels
(``mdvo_kernels``, ``memory_kernels``, loaded on the first step: importing the controller does not
import numba); they decide as the numpy code (``mdvo.decide``, the memory's numpy methods) does, bit
for bit, and hand it the rare step they cannot certify (``mdvo_kernels``). The numpy controller as
it was is ``tests/avoidance/reference_avoidance.py``.

Over 400 lines: one step's decision (MDVO, the memory, the coverage rule, the time-aware choice,
look, reverse, evade) reads as one sequence of rules in one method; split, each part would carry
the whole state of the step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Literal

import numpy as np

from omniant.avoidance.mdvo import candidate_offsets, fov_table
from omniant.avoidance.memory import Coverage, ObstacleMemory, view_table
from omniant.avoidance.params import AvoidanceParams
from omniant.avoidance.timed import TimedChoice, candidate_speeds, choose_compiled, static_blocks
from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorFov
from omniant.core.types import BoolArray, Clusters, FloatArray

if TYPE_CHECKING:
    from omniant.avoidance.mdvo_kernels import Decided

Mode = Literal["clear", "avoid", "look", "reverse", "evade", "stopped"]

PROGRESS_M = 0.02
"""Coming this much nearer the goal counts as progress (one control period at cruise speed)."""


@dataclass(frozen=True, slots=True)
class Decision:
    """One control step's output, robot frame.

    ``velocity`` ``(2,)`` to command; ``mode`` (see the module docstring); ``feasible``: some
    candidate was feasible (True also when stopped at the goal, looking, or stopped at the nearest
    safe point); ``n_considered``: clusters of this step inside the warning zone and a field of view;
    ``deviation_rad``: signed angle from the preferred velocity to ``velocity`` (counter-clockwise
    positive; 0 when the velocity is zero); ``n_remembered``: remembered obstacles considered;
    ``n_blind``: candidates excluded because no active sensor covers their direction;
    ``goal_unsafe``: the goal lies inside a considered obstacle's widened disk; ``goal_unreachable``:
    that goal was given up, the robot stops where it is, as near as was safe; ``look_rad``: in mode
    ``"look"``, the robot-frame direction to turn to face (0 otherwise).
    """

    velocity: FloatArray
    mode: Mode
    feasible: bool
    n_considered: int
    deviation_rad: float
    n_remembered: int = 0
    n_blind: int = 0
    goal_unsafe: bool = False
    goal_unreachable: bool = False
    look_rad: float = 0.0


class AvoidanceController:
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
        self.covered_only = covered_only
        """Every candidate must be covered, the goal ahead or not (``Controller`` sets it from
        ``avoidance.covered_only``, on in the ``omniant`` preset); False: with the goal ahead and in
        view, MDVO chooses over every direction."""
        self.robot_radius_m = float(robot_radius_m)
        self.fovs = tuple(fovs)
        self._fov_rows = fov_table(self.fovs).tolist()
        self._view = view_table(self._fov_rows)
        self._offsets = candidate_offsets(params.n_candidates)
        self._abs_offsets = np.abs(self._offsets)
        self._margins: dict[float, tuple[AvoidanceParams, FloatArray]] = {}
        self._dev = self._offsets.tolist()
        self._cos = np.cos(self._offsets)
        self._sin = np.sin(self._offsets)
        self._tables = np.stack((self._offsets, self._abs_offsets, self._cos, self._sin))
        self._consts = _consts(params, self.robot_radius_m)
        self.memory = ObstacleMemory(
            self._fov_rows, round(params.memory_s / period_s), params.warning_zone_m
        )
        self._stall_limit = math.ceil(params.unreachable_after_s / period_s - 1e-9)
        self._reverse_horizon = params.reverse_min_steps * period_s
        covers = params.coverage_distance_m > 0.0 and self._fov_rows
        self._coverage = (
            Coverage(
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
        movers: Clusters | None = None,
    ) -> Decision:
        """Choose the velocity ``(2,)`` for this control step (robot frame, see ``Decision``).

        ``pose``: the pose estimate ``[x, y, theta]`` (odometry frame) the clusters were seen from;
        with it the controller remembers obstacles that leave every field of view (without it, no
        memory). ``goal``: the active waypoint ``(2,)`` in the same frame (needs ``pose``), for
        ``goal_unsafe`` / ``goal_unreachable``. ``may_look``: the caller turns the robot when the mode
        is ``"look"``; without it a preferred direction no sensor covers is avoided like a blocked one.
        ``margin_m``: this step's ``safety_margin_m`` instead of the parameter's (a navigator passing
        a narrow gap its plan found; at most the parameter's). ``movers``: tracked moving obstacles
        (robot-frame centroids, radii, velocities; not among ``clusters``), for the time-aware
        avoidance when ``ttc_warning_s > 0`` (``omniant.avoidance.timed``): on a step where some
        candidate would reach one within ``ttc_warning_s``, it chooses among speeds from standstill to
        ``max_speed_mps`` and every direction the coverage rule allows.
        """
        px, py = float(preferred_velocity[0]), float(preferred_velocity[1])
        remembered = at = None
        if pose is not None:
            at = (float(pose[0]), float(pose[1]), float(pose[2]))
            remembered = self.memory.recall(at)
            self.memory.store(at, clusters)
            if self._coverage is not None:
                self._coverage.record(at)
        if px == 0.0 and py == 0.0:
            self._heading = (0.0, 0.0)
            self._reversing = False
            return Decision(np.zeros(2), "stopped", True, 0, 0.0)
        p, consts = (self.params, self._consts) if margin_m is None else self._with_margin(margin_m)
        blind = unseen = None
        if self._coverage is not None:
            unseen, blind = self._coverage.blind_now_and_recently(px, py, at)
        ahead = blind is not None and not blind[0] and px >= 0.0  # the goal ahead, in view (or just seen)
        if ahead and not self.covered_only:
            blind = None  # MDVO as the thesis'
        behind = blind is not None and not ahead  # the goal lies behind the robot or out of view: look first
        key = g = None
        if goal is not None and at is not None:
            key = (float(goal[0]), float(goal[1]))
            g = _to_robot(key, at)
        import omniant.avoidance.mdvo_kernels as kernels  # first use: compiles or loads numba's cache

        ch = kernels.decide_step(
            px, py, self._heading, clusters, self.robot_radius_m, self._fov_rows, self._view,
            self._tables, p, consts, remembered, blind, unseen, g,
        )  # fmt: skip
        improved = unsafe = False
        if key is not None and g is not None:
            unsafe = ch.unsafe
            improved = self._track(key, math.hypot(g[0], g[1]))
            if unsafe and 0 < self._stall_limit <= self._stall:
                self._unreachable = True
            if self._unreachable:
                self._heading = (0.0, 0.0)
                self._reversing = False
                return _decision(np.zeros(2), "stopped", True, 0.0, ch, unsafe, unreachable=True)
        if movers is not None and p.ttc_warning_s > 0.0 and len(movers) > 0:
            cover = self._coverage if self._coverage is not None and self._coverage.flank_rad > 0.0 else None
            sure = cover is not None and bool(np.any(movers.has_velocity))  # a sure mover: centre line
            timed = self._timed(px, py, p, ch, movers, cover.centre_unseen(px, py) if sure else unseen)  # type: ignore[union-attr]
            if cover is not None and not sure and timed is not None and timed.blocked:  # flanks block all
                timed = self._timed(px, py, p, ch, movers, cover.centre_unseen(px, py))
            if timed is not None:
                self._reversing = False
                tv = timed.velocity
                self._heading = (float(tv[0]), float(tv[1]))
                if not improved:
                    self._stall += 1
                dev = self._dev[timed.offset] if timed.offset >= 0 else 0.0
                look = math.atan2(py, px) if may_look and behind else 0.0
                mode: Mode = "look" if may_look and behind else "evade" if timed.blocked else (
                    "clear" if timed.preferred else "avoid"
                )
                return _decision(tv, mode, not timed.blocked, dev, ch, unsafe, look_rad=look)
        feasible = ch.index >= 0
        keep_reversing = self._reversing and self._reverse_steps < p.reverse_min_steps
        vel = ch.velocity
        if may_look and behind and not keep_reversing:
            # turn to look (the caller), meanwhile move along the best covered feasible candidate
            self._reversing, near = False, g is not None and math.hypot(*g) < 2.0 * p.slowdown_distance_m
            if vel is None or (near and float(vel[0]) * px + float(vel[1]) * py <= 0.0):  # near: turn first
                self._heading, ok = (0.0, 0.0), vel is not None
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
            mode = "clear" if ch.index == 0 else "avoid"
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
                back = None  # no blind reverse: a mover may stand behind, unremembered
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

    def _timed(
        self, px: float, py: float, p: AvoidanceParams, ch: Decided, movers: Clusters,
        out_of_view: BoolArray | None,
    ) -> TimedChoice | None:  # fmt: skip
        """The time-aware choice (``omniant.avoidance.timed``) among the step's directions at every
        candidate speed; None when no mover is within ``ttc_warning_s``."""
        norm = math.hypot(px, py)
        speeds = candidate_speeds(norm, p)
        ux, uy = px / norm, py / norm
        directions = np.column_stack((self._cos * ux - self._sin * uy, self._sin * ux + self._cos * uy))
        static = static_blocks(directions, speeds, ch.obstacles, out_of_view, p)
        radius = self.robot_radius_m
        return choose_compiled(px, py, self._heading, directions, speeds, static, movers, radius, p)

    def _with_margin(self, margin_m: float) -> tuple[AvoidanceParams, FloatArray]:
        """The parameters with ``safety_margin_m = min(margin_m, the parameter's)`` and their
        ``_consts`` (cached)."""
        m = min(float(margin_m), self.params.safety_margin_m)
        cached = self._margins.get(m)
        if cached is None:
            p = replace(self.params, safety_margin_m=m)
            cached = self._margins[m] = (p, _consts(p, self.robot_radius_m))
        return cached

    def _evade(self, ch: Decided) -> int:
        """With every candidate blocked and no reverse: the covered candidate whose ray enters a
        widened disk last, if that is at least ``reverse_min_steps`` periods away (else -1)."""
        if ch.obstacles is None or ch.candidates is None or self._coverage is None:
            return -1
        t = ch.obstacles.entry_times(ch.candidates)
        if ch.blind is not None:
            t[ch.blind] = -np.inf
        k = int(np.argmax(t))
        return k if t[k] >= self._reverse_horizon else -1

    def _track(self, key: tuple[float, float], dist: float) -> bool:
        """Progress towards the goal ``key`` (world ``(x, y)``) now ``dist`` away: a new goal starts
        afresh; True if ``dist`` is at least ``PROGRESS_M`` below the best so far (the stall count
        restarts)."""
        if key != self._goal_key:
            self._goal_key, self._best, self._stall, self._unreachable = key, math.inf, 0, False
        if dist <= self._best - PROGRESS_M:
            self._best, self._stall = dist, 0
            return True
        return False


def _decision(
    velocity: FloatArray, mode: Mode, feasible: bool, dev: float, ch: Decided, unsafe: bool,
    *, unreachable: bool = False, look_rad: float = 0.0,
) -> Decision:
    """A ``Decision`` with the counts of ``ch``."""
    return Decision(
        velocity, mode, feasible, ch.n_considered, dev, ch.n_remembered, ch.n_blind, unsafe, unreachable,
        look_rad,
    )


def _to_robot(point: tuple[float, float], pose: tuple[float, float, float]) -> tuple[float, float]:
    """World ``point`` in the robot frame of ``pose`` ``(x, y, theta)``: ``R(theta)^T (p - x)``."""
    dx, dy = point[0] - pose[0], point[1] - pose[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return c * dx + s * dy, -s * dx + c * dy


def _consts(params: AvoidanceParams, robot_radius: float) -> FloatArray:
    """``mdvo_kernels.decide``'s ``consts``: the robot radius and the parameters it reads."""
    return np.array(
        [robot_radius, params.warning_zone_m, params.safety_factor, params.safety_margin_m,
         params.time_horizon_s, params.path_weight],
    )  # fmt: skip
