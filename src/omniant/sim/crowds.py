"""Seeded crowd scenes: walkers that cross and approach the robot's path (docs/courses.md,
"Generated crowd scenes").

A scene is an open floor (no walls), the robot starting at the origin facing +x with its goal
10 m ahead at (10, 0), as in the cluttered worlds, and 5-20 walkers. Each walker appears at some
time, walks from its start to its goal and leaves there (a ``Lifetime`` round a
``TrajectoryMotion``):

- **crossing** walkers (``1 - approach_share`` of them) start 3-5 m to one side of the robot's
  path and walk to 3-5 m beyond its other side, crossing it between x = 1.5 and 9 m;
- **approaching** walkers start 11-14 m ahead and walk towards the start, along the path (within
  0.8 m of it), head-on.

Timing: a walker appears when it would reach the robot's path within ``timing_spread_s`` of the
time the robot, at ``ROBOT_SPEED_MPS``, would be there (the crossing point, or a meeting point
between x = 2 and 8 m for an approaching walker), so most walkers meet the robot rather than pass
long before or after it. Walkers avoid each other with ORCA (J. van den Berg, S. J. Guy, M. Lin,
D. Manocha, "Reciprocal n-body collision avoidance", ISRR 2009) through RVO2's Python bindings
(``pyrvo``, the optional ``crowds`` extra); they do not react to the robot: the scene is a
replay, the same whatever the robot does (a robot that stands still is walked into, as in the
recorded-pedestrian benchmarks this follows).

Sources and assumptions:

- Walker radius 0.25 m: J. J. Fruin, *Pedestrian Planning and Design* (1971), body ellipse of
  0.61 m x 0.46 m (shoulder breadth by depth); a disk of 0.25 m holds most of the shoulders'
  half-breadth (0.305 m) less the arms' swing inwards. *Assumption* beyond that.
- Speeds 0.3-1.4 m/s (the issue's range; 1.2-1.4 m/s is a normal walking pace, Fruin's free-flow
  mean is about 1.35 m/s).
- ORCA settings: neighbour distance 3 m (``neighbour_distance_m``; 0 turns the avoidance off,
  walkers then walk through each other), 10 neighbours, time horizon 2 s: RVO2's own examples
  use 15 m / 10 / 10 s for its circle scenario at 2 m/s; a 2 s horizon at walking speed (2-3 m of
  look-ahead) is *assumption*, so that walkers swerve late, as people do.
- ``ROBOT_SPEED_MPS`` = 0.2 m/s: the avoidance's default cruise speed (docs/avoidance.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from omniant.core.config import check_fields, check_order
from omniant.robot.params import RobotParams
from omniant.sim.course import Course
from omniant.sim.motion import Lifetime, LiveMotion, TrajectoryMotion
from omniant.sim.orca import OrcaSteps, ReactiveCrowd, Walker, require_pyrvo
from omniant.sim.params import LidarParams
from omniant.sim.shapes import Circle
from omniant.sim.world import MovingObstacle

__all__ = ["ROBOT_SPEED_MPS", "CrowdParams", "ReactiveCrowd", "crowd_scene", "crowd_scenes"]

GOAL_DISTANCE_M = 10.0
"""The robot's goal lies this far ahead of its start, as in the cluttered worlds."""

ROBOT_SPEED_MPS = 0.2
"""The speed at which the timing expects the robot (the avoidance's default cruise)."""


@dataclass(frozen=True, slots=True)
class CrowdParams:
    """How crowd scenes are drawn (see the module docstring)."""

    min_walkers: int = field(default=5, metadata={"min": 1, "max": 200, "doc": "fewest walkers a scene"})
    max_walkers: int = field(default=20, metadata={"min": 1, "max": 200, "doc": "most walkers a scene"})
    min_speed_mps: float = field(
        default=0.3, metadata={"min": 0.01, "max": 3.0, "doc": "slowest walker's speed (m/s)"}
    )
    max_speed_mps: float = field(
        default=1.4, metadata={"min": 0.01, "max": 3.0, "doc": "fastest walker's speed (m/s)"}
    )
    radius_m: float = field(
        default=0.25, metadata={"min": 0.05, "max": 1.0, "doc": "walker disk radius (Fruin's body ellipse)"}
    )
    approach_share: float = field(
        default=0.3, metadata={"min": 0.0, "max": 1.0, "doc": "share of walkers approaching head-on"}
    )
    timing_spread_s: float = field(
        default=6.0, metadata={"min": 0.0, "max": 600.0, "doc": "spread of the meeting time (s)"}
    )
    duration_s: float = field(
        default=100.0, metadata={"min": 1.0, "max": 3600.0, "doc": "how long the walkers are simulated (s)"}
    )
    sample_s: float = field(
        default=0.1, metadata={"min": 0.01, "max": 1.0, "doc": "ORCA's step and the trajectory samples (s)"}
    )
    neighbour_distance_m: float = field(
        default=3.0,
        metadata={
            "min": 0.0,
            "max": 100.0,
            "doc": "ORCA's neighbour distance (m): walkers avoid those this near; 0 turns avoidance off",
        },
    )

    reactive: bool = field(
        default=False,
        metadata={"doc": "walkers avoid the robot too (ORCA with the robot as an agent), not a replay"},
    )

    def __post_init__(self) -> None:
        check_fields(self)
        check_order(self, "min_walkers", "max_walkers", strict=False)
        check_order(self, "min_speed_mps", "max_speed_mps", strict=False)


def _draw_walkers(rng: np.random.Generator, p: CrowdParams) -> list[Walker]:
    walkers = []
    for _ in range(int(rng.integers(p.min_walkers, p.max_walkers + 1))):
        v = float(rng.uniform(p.min_speed_mps, p.max_speed_mps))
        if rng.random() < p.approach_share:  # head-on, along the path
            start = (float(rng.uniform(11.0, 14.0)), float(rng.uniform(-0.8, 0.8)))
            goal = (float(rng.uniform(-4.0, -1.0)), float(rng.uniform(-0.8, 0.8)))
            meet = float(rng.uniform(2.0, 8.0))
            t_robot, t_walker = meet / ROBOT_SPEED_MPS, (start[0] - meet) / v
        else:  # across the path
            side = 1.0 if rng.random() < 0.5 else -1.0
            cross = float(rng.uniform(1.5, 9.0))
            start = (cross + float(rng.uniform(-1.5, 1.5)), side * float(rng.uniform(3.0, 5.0)))
            goal = (cross + float(rng.uniform(-1.5, 1.5)), -side * float(rng.uniform(3.0, 5.0)))
            f = start[1] / (start[1] - goal[1])  # where the straight walk crosses y = 0
            at = (start[0] + f * (goal[0] - start[0]), 0.0)
            t_robot, t_walker = at[0] / ROBOT_SPEED_MPS, math.dist(start, at) / v
        spread = float(rng.uniform(-p.timing_spread_s, p.timing_spread_s))
        appear = max(0.0, t_robot - t_walker + spread)
        walkers.append(Walker(start, goal, v, round(appear / p.sample_s) * p.sample_s))
    return walkers


def _walk(walkers: list[Walker], p: CrowdParams) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    """ORCA among the walkers: per walker its sample times, positions, appear and leave times."""
    orca = OrcaSteps(tuple(walkers), p, robot=False)
    tracks: list[list[tuple[float, float, float]]] = [[] for _ in walkers]
    for _ in range(orca.steps + 1):
        sample = orca.record()
        for n, x, y in sample.where:
            tracks[n].append((sample.t_s, x, y))
        orca.step()
    out = []
    for n, w in enumerate(walkers):
        arr = np.array(tracks[n], dtype=np.float64).reshape(-1, 3)
        if arr.shape[0] < 2:
            continue  # appeared at the very end: never in the scene
        out.append((arr[:, 0], arr[:, 1:], w.appear_s, orca.leave[n]))
    return out


def crowd_scene(index: int, seed: int = 0, params: CrowdParams | None = None) -> Course:
    """Crowd scene ``index`` of the set drawn with ``seed`` (the same arguments, the same scene)."""
    p = params or CrowdParams()
    rng = np.random.default_rng([seed, index])
    walkers = _draw_walkers(rng, p)
    speeds = [w.speed for w in walkers]
    if p.reactive:
        require_pyrvo()  # now, not in the trial that first steps it
        group = ReactiveCrowd(tuple(walkers), p)
        live = tuple(
            MovingObstacle(Circle(np.zeros(2), p.radius_m), LiveMotion(group, k)) for k in range(len(walkers))
        )
        return _scene(
            index, seed, p, live, speeds, "ORCA among themselves and with the robot, reacting to it"
        )
    moving = []
    for times, points, appear, leave in _walk(walkers, p):
        if leave <= appear:
            continue
        motion = Lifetime(TrajectoryMotion(times, points), appear, leave)
        moving.append(MovingObstacle(Circle(np.zeros(2), p.radius_m), motion))
    return _scene(index, seed, p, tuple(moving), speeds, "ORCA among themselves, not reacting to the robot")


def _scene(
    index: int, seed: int, p: CrowdParams, moving: tuple[MovingObstacle, ...], speeds: list[float], how: str
) -> Course:
    return Course(
        name=f"crowd-{index:04d}",
        description=(
            f"crowd scene: seed {seed}, {len(moving)} walkers at {min(speeds):.2f}-{max(speeds):.2f} m/s "
            f"crossing and approaching the path, {how}"
        ),
        source=f"omniant.sim.crowds.crowd_scene({index}, seed={seed}{', reactive' if p.reactive else ''})",
        walls=np.zeros((0, 4)),
        static=(),
        moving=moving,
        start_pose=np.zeros(3),
        waypoints=np.array([[GOAL_DISTANCE_M, 0.0]]),
        goal_tolerance_m=0.1,
        robot=RobotParams(),
        plant_overrides={},
        lidar=LidarParams(),
        radar_overrides={},
        arena=None,
    )


def crowd_scenes(n: int, seed: int = 0, params: CrowdParams | None = None) -> list[Course]:
    """Scenes ``0 .. n-1`` of the set drawn with ``seed``."""
    return [crowd_scene(i, seed, params) for i in range(n)]
