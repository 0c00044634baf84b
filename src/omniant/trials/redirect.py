"""Trials whose goal changes on the way, as ``omniant send-waypoint`` changes a running robot's.

The runs are ``omniant.trials.runner.TrialRun``, the loop ``simulate`` runs, stepped by hand so
that a caller can give the controller new waypoints at any control cycle
(``Controller.set_waypoints``, what the runtime does with a ``/goal_pose``) and can ``fork`` a run:
the goal-change property test drives each course once and branches many redirections off it
(``tests/avoidance/test_goal_change.py``, ``scripts/goal_change_sweep.py``).

End reasons: those of ``simulate`` (``goal``, ``goal_unreachable``, ``collision``, ``timeout``,
``stalled``); ``goal_unreachable``: the controller gave up a goal that lies closer to an obstacle
than the robot may stand (``ControlOutput.goal_unreachable``), stopped as near as was safe.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorSet
from omniant.core.types import FloatArray
from omniant.sim.course import Course
from omniant.trials.config import TrialConfig
from omniant.trials.runner import EndReason, TrialRun

__all__ = [
    "CaseOutcome",
    "GoalChange",
    "apply_goal_changes",
    "goal_change_cases",
    "random_goal_changes",
    "redirected_trial",
]

@dataclass(frozen=True, slots=True)
class GoalChange:
    """New world-frame ``waypoints`` ``(W, 2)`` sent at ``t_s`` (applied at the first control cycle
    at or after it)."""

    t_s: float
    waypoints: FloatArray

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints, dtype=np.float64)
        if not (math.isfinite(self.t_s) and self.t_s >= 0.0):
            raise ConfigError("GoalChange.t_s", f"must be a finite time >= 0 s, got {self.t_s!r}")
        if w.ndim != 2 or w.shape[0] == 0 or w.shape[1] != 2:
            raise ConfigError("GoalChange.waypoints", f"expected (W, 2) points, got shape {w.shape}")
        if not np.isfinite(w).all():
            raise ConfigError("GoalChange.waypoints", f"must be finite, got {w.tolist()!r}")
        object.__setattr__(self, "waypoints", w.copy())


def redirected_trial(
    course: Course,
    config: TrialConfig,
    changes: Sequence[GoalChange],
    *,
    moving: bool,
    seed: int,
    sensors: SensorSet | str = "lidar",
) -> TrialRun:
    """A whole trial on ``course`` with the goal ``changes``, as a robot redirected from another
    shell: until the last change the robot waits at a goal it reached (``wait_at_goal``), after it
    the run ends as ``simulate``'s does, or with ``goal_unreachable``."""
    run = TrialRun(course, config, moving=moving, seed=seed, sensors=sensors)
    apply_goal_changes(run, changes)
    while run.end is None:
        run.step()
    return run


def apply_goal_changes(run: TrialRun, changes: Sequence[GoalChange]) -> int:
    """Step ``run`` through ``changes`` in time order, giving each one's waypoints at its time; until
    the last, a robot that reached (or gave up) a goal waits there. Returns how many changes were
    given: all of them once the last is, fewer if the run ended before."""
    pending = sorted(changes, key=lambda c: c.t_s)
    run.wait_at_goal = bool(pending)
    for i, change in enumerate(pending):
        if run.run_until(change.t_s) is not None:
            return i
        run.set_waypoints(change.waypoints)
        run.wait_at_goal = i + 1 < len(pending)
    return len(pending)


def random_goal_changes(
    course: Course,
    rng: np.random.Generator,
    *,
    t0_s: float,
    n_changes: int,
    gap_s: tuple[float, float] = (0.5, 2.5),
    near_fraction: float = 0.5,
    margin_m: float = 0.2,
) -> list[GoalChange]:
    """``n_changes`` single-waypoint goal changes, the first at ``t0_s``, then after gaps drawn
    uniformly from ``gap_s``. Each goal lies, with probability ``near_fraction``, near a static
    obstacle (its bounding box's centre plus a normal offset of 0.25 m per axis: many land inside or
    within the robot's safety margin), else uniformly in the arena widened by ``margin_m`` (some
    beyond its walls)."""
    x0, y0, x1, y1 = course.arena if course.arena is not None else course.world().arena_bounds
    changes = []
    t = t0_s
    for i in range(n_changes):
        if i:
            t += float(rng.uniform(*gap_s))
        if course.static and rng.uniform() < near_fraction:
            bx0, by0, bx1, by1 = course.static[int(rng.integers(len(course.static)))].bounds()
            goal = np.array([0.5 * (bx0 + bx1), 0.5 * (by0 + by1)]) + rng.normal(0.0, 0.25, 2)
        else:
            goal = rng.uniform((x0 - margin_m, y0 - margin_m), (x1 + margin_m, y1 + margin_m))
        changes.append(GoalChange(t, goal[None, :]))
    return changes


@dataclass(frozen=True, slots=True)
class CaseOutcome:
    """One redirected case: its goal ``changes``, how it ``end``-ed (None: still driving at the
    horizon), where it stood (``at_goal``), the smallest ground-truth distance (over the whole run,
    the drive before the first change included) and the path driven since the first change."""

    changes: tuple[GoalChange, ...]
    end: EndReason | None
    at_goal: EndReason | None
    min_distance_m: float
    path_m: float
    body_radius_m: float

    @property
    def collided(self) -> bool:
        """The body touched an obstacle or a wall at some physics step."""
        return self.end == "collision" or self.min_distance_m < self.body_radius_m


def goal_change_cases(
    course: Course,
    config: TrialConfig,
    rng: np.random.Generator,
    *,
    moving: bool,
    sensors: SensorSet | str,
    seed: int,
    n_cases: int,
    snapshot_s: Sequence[float],
    horizon_s: float,
    max_changes: int = 3,
) -> list[CaseOutcome]:
    """Drive ``course`` once (trial ``seed``) and branch ``n_cases`` redirections off it: each
    starts from the run as it was at one of the ``snapshot_s`` times (drawn by ``rng``), gets 1 to
    ``max_changes`` goal changes (``random_goal_changes``, the first at once) and runs until
    ``horizon_s`` after the last (or an end). Until the last change a robot that reached a goal waits
    there."""
    base = TrialRun(course, config, moving=moving, seed=seed, sensors=sensors)
    forks = []
    for ts in sorted(snapshot_s):
        if base.run_until(ts) is not None:
            break
        forks.append(base.fork())
    if not forks:
        first = min(snapshot_s, default=math.nan)
        raise ConfigError("goal_change_cases.snapshot_s", f"the run ended ({base.end}) before {first} s")
    out = []
    for _ in range(n_cases):
        run = forks[int(rng.integers(len(forks)))].fork()
        path0 = run.path_m
        n = int(rng.integers(1, max_changes + 1))
        changes = random_goal_changes(course, rng, t0_s=run.t, n_changes=n)
        apply_goal_changes(run, changes)
        run.run_until(changes[-1].t_s + horizon_s)
        out.append(
            CaseOutcome(
                tuple(changes),
                run.end,
                run.at_goal,
                run.min_distance_m,
                run.path_m - path0,
                config.robot.body_radius_m,
            )
        )
    return out
