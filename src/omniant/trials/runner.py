"""One trial: the simulated Omni-ANT on a course, from start to goal, collision, timeout or stall.

The loop (per control period ``T = 1 / lidar.rate_hz``, 100 ms for the URG-04LX):

1. the world is frozen at time ``t`` (``World.scene_at``) and the LIDAR scans it from the true pose;
2. the odometry integrates the encoder counts into the pose estimate (the only pose the controller
   knows);
3. the waypoint follower turns the active waypoint into a preferred velocity in the robot frame;
4. perception (range gate, proximity clustering) and avoidance (minimal-deviation velocity
   obstacles, reverse manoeuvre) choose a velocity; a heading hold adds the turn rate;
5. the nominal inverse kinematics turns it into wheel speed commands, held for ``T`` while the
   plant integrates its motors and imperfect wheels at the finer physics step.

Ground truth is checked at every physics step against the world: a centre-to-surface distance below
the body radius is a collision and ends the trial.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from omniant.control.factory import build_controller
from omniant.control.pipeline import Controller, ControlOutput
from omniant.core.sensors import SensorSet
from omniant.core.types import FloatArray, LaserScan, RadarPointCloud
from omniant.sim.course import Course
from omniant.sim.lidar import LidarModel
from omniant.sim.plant import Plant
from omniant.sim.radar import RadarModel
from omniant.trials.config import TrialConfig, control_config

__all__ = [
    "CycleRecord",
    "Drive",
    "Observer",
    "TrialTrace",
    "simulate",
]

EndReason = Literal["goal", "collision", "timeout", "stalled"]


@dataclass(frozen=True, slots=True)
class TrialTrace:
    """Everything a trial recorded.

    Control-rate arrays (``K`` control cycles): ``t`` (K,), ``pose_true`` (K,3), ``pose_est`` (K,3),
    ``cmd_velocity`` (K,2) robot frame, ``mode`` (K,) str, ``feasible`` (K,), ``cycle_time_s`` (K,),
    ``n_clusters`` (K,). Physics-rate arrays (``P`` steps): ``phys_t`` (P,), ``phys_pose`` (P,3),
    ``phys_distance`` (P,) centre-to-nearest-surface distance at each step.
    """

    t: FloatArray
    pose_true: FloatArray
    pose_est: FloatArray
    cmd_velocity: FloatArray
    mode: tuple[str, ...]
    feasible: np.ndarray
    cycle_time_s: FloatArray
    n_clusters: np.ndarray
    phys_t: FloatArray
    phys_pose: FloatArray
    phys_distance: FloatArray
    end_reason: EndReason
    end_time_s: float
    reverse_manoeuvres: int
    waypoints_reached: int


def _seed_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """Independent generators for the plant, the LIDAR and the RADAR from one trial seed.

    Each sensor has its own stream, so what one sensor draws (the RADAR's draws depend on the scene)
    never shifts another's noise.
    """
    plant_ss, lidar_ss, radar_ss = np.random.SeedSequence(seed).spawn(3)
    return np.random.default_rng(plant_ss), np.random.default_rng(lidar_ss), np.random.default_rng(radar_ss)


@dataclass(frozen=True, slots=True)
class CycleRecord:
    """What one control cycle saw and decided, for observers (recording, live views).

    ``scan`` / ``cloud``: the newest sensor data the controller used (None for an unused sensor);
    ``output``: the controller's result (pose estimate, commanded twist, clusters, decision);
    ``true_pose``: the plant's true pose ``(3,)`` ``[x, y, theta]`` at ``t`` in the course frame
    (ground truth, which a simulator knows and a real robot does not; None when unknown).
    """

    t: float
    scan: LaserScan | None
    cloud: RadarPointCloud | None
    output: ControlOutput
    true_pose: FloatArray | None = None


Observer = Callable[[CycleRecord], None]

Drive = Callable[[Callable[[], Controller], float], Any]
"""``drive(build, period_s)``: what steps the plant in place of ``build()``. It must offer the
controller's ``step(counts, scan, cloud) -> ControlOutput`` (the plant applies the output's
``wheel_speeds``), ``done``, ``follower`` and ``avoidance``."""


def simulate(
    course: Course,
    config: TrialConfig,
    *,
    moving: bool,
    seed: int,
    sensors: SensorSet | str = "lidar",
    observer: Observer | None = None,
    drive: Drive | None = None,
) -> TrialTrace:
    """Run one trial and return its trace. Deterministic for a given seed (timings aside).

    ``observer``, if given, is called once per control cycle with a ``CycleRecord`` (after the
    decision, outside the timed part of the cycle). ``drive``, if given, is called once as
    ``drive(build, period_s)`` with the factory of this trial's controller and returns what steps
    the plant instead of the controller (``omniant.nodes.graph.graph_drive``: the node graph over
    the in-process transport, the plant moving by the wheel speeds its base node applied)."""
    sensor_set = SensorSet.parse(sensors, "--sensors")
    plant_rng, lidar_rng, radar_rng = _seed_streams(seed)
    world = course.world(moving)
    lidar = LidarModel(config.lidar)
    radar = RadarModel(config.radar)
    use_lidar, use_radar = sensor_set.uses_lidar, sensor_set.uses_radar
    ctl_config = control_config(config)
    period = ctl_config.control_period_s(sensor_set)
    loop = config.loop
    robot = config.robot
    start = np.asarray(course.start_pose, dtype=np.float64)
    plant = Plant(robot, config.plant, config.motor, start, plant_rng, loop.physics_dt_s)
    def build() -> Controller:
        return build_controller(ctl_config, sensor_set, course.waypoints, start)

    controller: Any = build() if drive is None else drive(build, period)

    ts: list[float] = []
    p_true: list[FloatArray] = []
    p_est: list[FloatArray] = []
    cmds: list[FloatArray] = []
    modes: list[str] = []
    feas: list[bool] = []
    cycle: list[float] = []
    ncl: list[int] = []
    phys_t: list[FloatArray] = [np.array([0.0])]
    phys_pose: list[FloatArray] = [start[None, :].copy()]
    phys_d: list[FloatArray] = [world.distance(start[None, :2], np.array([0.0]))]

    t = 0.0
    infeasible_since: float | None = None
    end: EndReason = "timeout"
    n_steps = round(loop.timeout_s / period)
    next_radar_t = 0.0
    scan = None
    cloud = None
    for k in range(n_steps):
        true_pose = plant.pose
        scene = world.scene_at(t)
        if use_lidar:
            scan = lidar.scan(true_pose, scene, t, lidar_rng)
        # A RADAR frame whenever its period has come round (every cycle at the default 10 Hz).
        if use_radar and t >= next_radar_t - 1e-9:
            cloud = radar.frame(true_pose, plant.twist_world, scene, t, radar_rng, frame_number=k)
            next_radar_t += radar.frame_period_s

        c0 = time.perf_counter()
        out = controller.step(plant.encoder_counts(), scan, cloud)
        cycle.append(time.perf_counter() - c0)
        decision, est = out.decision, out.pose_estimate
        if observer is not None:
            seen = (scan if use_lidar else None, cloud if use_radar else None)
            observer(CycleRecord(t, *seen, out, true_pose.copy()))

        ts.append(t)
        p_true.append(true_pose.copy())
        p_est.append(np.asarray(est, dtype=np.float64).copy())
        cmds.append(np.asarray(decision.velocity, dtype=np.float64).copy())
        modes.append(decision.mode)
        feas.append(bool(decision.feasible))
        ncl.append(len(out.clusters))

        if out.done:
            end = "goal"
            break
        if decision.feasible:
            infeasible_since = None
        elif infeasible_since is None:
            infeasible_since = t
        elif t - infeasible_since >= loop.stuck_timeout_s:
            end = "stalled"
            break

        plant.command(out.wheel_speeds)
        trace = plant.advance(period)
        d = world.distance(trace.poses[:, :2], trace.times)
        phys_t.append(trace.times)
        phys_pose.append(trace.poses)
        phys_d.append(d)
        t = float(trace.times[-1])
        if float(d.min()) < robot.body_radius_m:
            end = "collision"
            break

    return TrialTrace(
        t=np.asarray(ts),
        pose_true=np.asarray(p_true).reshape(-1, 3),
        pose_est=np.asarray(p_est).reshape(-1, 3),
        cmd_velocity=np.asarray(cmds).reshape(-1, 2),
        mode=tuple(modes),
        feasible=np.asarray(feas, dtype=bool),
        cycle_time_s=np.asarray(cycle),
        n_clusters=np.asarray(ncl, dtype=np.int64),
        phys_t=np.concatenate(phys_t),
        phys_pose=np.concatenate(phys_pose),
        phys_distance=np.concatenate(phys_d),
        end_reason=end,
        end_time_s=t,
        reverse_manoeuvres=controller.avoidance.reverse_count,
        waypoints_reached=len(course.waypoints) if controller.done else controller.follower.active_index,
    )
