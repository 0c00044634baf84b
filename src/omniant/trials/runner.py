"""One trial: the simulated Omni-ANT on a course, from start to goal, collision, timeout or stall
(or a goal given up as unreachable).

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

The robot's protective stops run as on the robot (``omniant.control.stops.StopRule``, the rule
``runtime.robot.Runtime`` uses, with the configuration's ``stops`` settings): a used sensor that
delivered nothing usable for three of its periods (at least 0.3 s; a frame older than 0.2 s when it
arrives is not usable) holds the motors at zero and its data is withheld from the controller, until
fresh data comes; a wheel driven without a count change for 0.5 s stops them for 2 s, unless the
scans judge that only its encoder stopped (then the controller's odometry is given that wheel's
count from the motor model: ``StopDecision.counts``, ``control.wheel_judge``). Without a
fault every frame arrives when it is taken, every driven wheel counts, and no stop ever comes. A ``fault``
(``omniant.trials.faults``) loses or delays frames and makes wheels slip, stall or stop counting on
a schedule drawn from the trial's seed.

``TrialRun`` is that loop a control cycle at a time; ``simulate`` steps it to its end, and
``omniant.trials.redirect`` steps it by hand to change the goal on the way.

Over 400 lines because the cycle is one contract: the sensors at the true pose, what a fault does to
their frames, the protective stop, the controller, the plant and its wheel faults, and the trace all
meet in ``sense``/``actuate``; splitting them would spread one cycle's order over several files.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from omniant.control.factory import build_controller
from omniant.control.pipeline import Controller, ControlOutput
from omniant.control.stops import StopRule, WheelModel
from omniant.core.sensors import SensorSet
from omniant.core.types import FloatArray, LaserScan, RadarPointCloud
from omniant.sim.course import Course
from omniant.sim.lidar import LidarModel
from omniant.sim.plant import Plant
from omniant.sim.radar import RadarModel
from omniant.trials.config import TrialConfig, control_config, sensor_environment
from omniant.trials.faults import Fault

__all__ = [
    "CycleRecord",
    "Drive",
    "EndReason",
    "Observer",
    "TrialRun",
    "TrialTrace",
    "simulate",
]

EndReason = Literal["goal", "goal_unreachable", "collision", "timeout", "stalled"]
"""How a trial ended. ``goal_unreachable``: the controller gave up a goal that lies closer to an
obstacle than the robot may stand (``ControlOutput.goal_unreachable``), stopped as near as was safe."""


@dataclass(frozen=True, slots=True)
class TrialTrace:
    """Everything a trial recorded.

    Control-rate arrays (``K`` control cycles): ``t`` (K,), ``pose_true`` (K,3), ``pose_est`` (K,3),
    ``cmd_velocity`` (K,2) robot frame, ``mode`` (K,) str, ``feasible`` (K,), ``cycle_time_s`` (K,),
    ``n_clusters`` (K,). Physics-rate arrays (``P`` steps): ``phys_t`` (P,), ``phys_pose`` (P,3),
    ``phys_distance`` (P,) centre-to-nearest-surface distance at each step. ``stop_t``: the times of
    the cycles a protective stop held the motors; ``protective_stops``: the stop episodes counted
    (``control.stops``); ``fault_onset_s``: when the fault began (None without one).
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
    stop_t: FloatArray = field(default_factory=lambda: np.zeros(0))
    protective_stops: int = 0
    fault_onset_s: float | None = None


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


class TrialRun:
    """One trial, stepped a control cycle at a time: the loop of the module docstring.

    :func:`simulate` steps it to its end; :mod:`omniant.trials.redirect` steps it by hand, gives the
    controller new waypoints between cycles (:meth:`set_waypoints`, what the runtime does with a
    ``/goal_pose``) and forks it (:meth:`fork`). ``end`` is None while it runs. ``min_distance_m`` is
    the smallest ground-truth centre-to-surface distance so far (every physics step), ``path_m`` the
    true distance driven.

    ``wait_at_goal``: reaching the goal (or giving it up) does not end the run; the robot stands
    (the controller commands no translation) until new waypoints come, as a robot waiting for its
    next goal; ``at_goal`` then says which of the two it is doing (None while it drives).

    ``controller_ends`` (True): the controller's own verdicts end the run, a goal given up as
    unreachable and no feasible motion for ``loop.stuck_timeout_s`` (``stalled``). False when
    something else chooses the commands (:meth:`sense` then :meth:`actuate`; the Gymnasium
    environment, ``omniant.trials.gym_env``): only the goal, a collision and the timeout end it.
    """

    def __init__(
        self,
        course: Course,
        config: TrialConfig,
        *,
        moving: bool,
        seed: int,
        sensors: SensorSet | str = "lidar",
        observer: Observer | None = None,
        drive: Drive | None = None,
        fault: Fault | None = None,
    ) -> None:
        self.sensors = SensorSet.parse(sensors, "--sensors")
        self.course, self.config, self.observer = course, config, observer
        self._plant_rng, self._lidar_rng, self._radar_rng = _seed_streams(seed)
        self.world = course.world(moving)
        environment = sensor_environment(course, config)  # materials and conditions
        self.lidar = LidarModel(config.lidar, environment)
        self.radar = RadarModel(config.radar, environment)
        ctl_config = control_config(config)
        self.period_s = ctl_config.control_period_s(self.sensors)
        start = np.asarray(course.start_pose, dtype=np.float64)
        loop = config.loop
        self.plant = Plant(
            config.robot, config.plant, config.motor, start, self._plant_rng, loop.physics_dt_s
        )
        sensor_set = self.sensors

        def build() -> Controller:
            return build_controller(ctl_config, sensor_set, course.waypoints, start)

        self.controller: Any = build() if drive is None else drive(build, self.period_s)
        self.t = 0.0
        self.k = 0
        self.n_steps = round(loop.timeout_s / self.period_s)
        self.end: EndReason | None = None
        self.at_goal: Literal["goal", "goal_unreachable"] | None = None
        self.wait_at_goal = False
        self.controller_ends = True
        self.last: ControlOutput | None = None
        d0 = self.world.distance(start[None, :2], np.array([0.0]))
        self.min_distance_m = float(d0[0])
        self._next_radar_t = 0.0
        self._scan: LaserScan | None = None
        self._cloud: RadarPointCloud | None = None
        self._infeasible_since: float | None = None
        self.fault = fault.start(seed) if fault is not None else None
        self.stops = StopRule(
            self.sensors.uses_lidar,
            self.sensors.uses_radar,
            config.stops,
            lidar_period_s=self.period_s,
            radar_period_s=self.radar.frame_period_s,
            model=WheelModel(config.robot, config.motor, ctl_config.layout.lidar_mount),
        )
        self._due: list[tuple[float, str, Any, float]] = []  # late frames: (arrival, sensor, data, taken)
        self._stop = False  # this cycle's protective stop holds the motors
        self._scale = 1.0  # this cycle's share of the controller's wheel speeds (control.stops)
        self._stop_t: list[float] = []
        self.protective_stops = 0
        # the trace, per control cycle and per physics step
        self._ts: list[float] = []
        self._p_true: list[FloatArray] = []
        self._p_est: list[FloatArray] = []
        self._cmds: list[FloatArray] = []
        self._modes: list[str] = []
        self._feas: list[bool] = []
        self._cycle: list[float] = []
        self._ncl: list[int] = []
        self._phys_t: list[FloatArray] = [np.array([0.0])]
        self._phys_pose: list[FloatArray] = [start[None, :].copy()]
        self._phys_d: list[FloatArray] = [d0]

    def set_waypoints(self, waypoints: FloatArray) -> None:
        """A new goal (world ``(W, 2)``) from the next cycle on."""
        self.controller.set_waypoints(waypoints)
        self.at_goal = None

    def step(self) -> EndReason | None:
        """One control cycle and the physics up to the next; returns (and sets) ``end``:
        :meth:`sense`, then :meth:`actuate` with the controller's wheel speeds."""
        if self.end is not None:
            return self.end
        if self.k >= self.n_steps:
            self.end = "timeout"
            return self.end
        out = self.sense()
        if self.end is None:
            self.actuate(out.wheel_speeds)
        return self.end

    def sense(self) -> ControlOutput:
        """The first half of :meth:`step`: the sensors at the true pose, the controller's cycle, the
        trace's cycle record; ends the run at the goal (or a goal given up) and, with
        ``controller_ends``, when no feasible motion was found for ``loop.stuck_timeout_s``.

        Something other than the controller may then drive the plant with :meth:`actuate`
        (``omniant.trials.gym_env``, which senses again after a run ended, for its last
        observation: a set ``end`` is kept)."""
        plant, t, sensors = self.plant, self.t, self.sensors
        true_pose = plant.pose
        if self.world.live is not None:  # walkers that react to the robot: on to this period's end
            v = plant.twist_world
            self.world.advance(
                t + self.period_s, (true_pose[0], true_pose[1]), (v[0], v[1]), self.config.robot.body_radius_m
            )
        scene = self.world.scene_at(t)
        before = self._scan
        if self._due:
            self._arrivals(t)
        if sensors.uses_lidar:
            scan = self.lidar.scan(true_pose, scene, t, self._lidar_rng)
            if self.fault is None:
                self._scan = scan
                self.stops.received("lidar", t)
            else:
                self._deliver("lidar", scan, t)
        # A RADAR frame whenever its period has come round (every cycle at the default 10 Hz).
        if sensors.uses_radar and t >= self._next_radar_t - 1e-9:
            cloud = self.radar.frame(
                true_pose, plant.twist_world, scene, t, self._radar_rng, frame_number=self.k
            )
            self._next_radar_t += self.radar.frame_period_s
            if self.fault is None:
                self._cloud = cloud
                self.stops.received("radar", t)
            else:
                self._deliver("radar", cloud, t)
        counts = plant.encoder_counts()
        stop = self.stops.decide(t, counts=counts, scan=self._scan if self._scan is not before else None)
        self._stop, self._scale = stop.stop, stop.speed_scale
        if stop.counts is not None:
            counts = stop.counts  # a wheel whose encoder stopped: counted by the motor model
        if stop.stop:
            self._stop_t.append(t)
            self.protective_stops += stop.counted != ""
        if isinstance(self.controller, Controller):  # a drive (the node graph) plans at full speed
            self.controller.speed_fraction = self._scale
        scan_in = self._scan if stop.use_lidar else None
        cloud_in = self._cloud if stop.use_radar else None
        c0 = time.perf_counter()
        out: ControlOutput = self.controller.step(counts, scan_in, cloud_in)
        self._cycle.append(time.perf_counter() - c0)
        self.last = out
        self.k += 1
        decision = out.decision
        if self.observer is not None:
            seen = (scan_in if sensors.uses_lidar else None, cloud_in if sensors.uses_radar else None)
            self.observer(CycleRecord(t, *seen, out, true_pose.copy()))
        self._ts.append(t)
        self._p_true.append(true_pose.copy())
        self._p_est.append(np.asarray(out.pose_estimate, dtype=np.float64).copy())
        self._cmds.append(np.asarray(decision.velocity, dtype=np.float64).copy())
        self._modes.append(decision.mode)
        self._feas.append(bool(decision.feasible))
        self._ncl.append(len(out.clusters))
        if self.end is not None:
            return out

        if out.done or (out.goal_unreachable and self.controller_ends):
            self.at_goal = "goal" if out.done else "goal_unreachable"
            if not self.wait_at_goal:
                self.end = self.at_goal
                return out
        if decision.feasible or not self.controller_ends:
            self._infeasible_since = None
        elif self._infeasible_since is None:
            self._infeasible_since = t
        elif t - self._infeasible_since >= self.config.loop.stuck_timeout_s:
            self.end = "stalled"
        return out

    def actuate(self, wheel_speeds: FloatArray) -> EndReason | None:
        """The second half of :meth:`step`: the plant holds the wheel speed commands ``(3,)`` rad/s
        for one control period at the physics step, each step checked against the world (a
        collision ends the run); returns ``end``."""
        plant = self.plant
        if self.fault is not None:
            w = self.fault.wheels(self.t)
            plant.set_wheel_faults(w.stalled, w.frozen, w.slip)
        sent = np.zeros(3) if self._stop else np.asarray(wheel_speeds, dtype=np.float64)
        plant.command(sent)
        self.stops.commanded(sent)
        trace = plant.advance(self.period_s)
        d = self.world.distance(trace.poses[:, :2], trace.times)
        self._phys_t.append(trace.times)
        self._phys_pose.append(trace.poses)
        self._phys_d.append(d)
        self.t = float(trace.times[-1])
        d_min = float(d.min())
        self.min_distance_m = min(self.min_distance_m, d_min)
        if d_min < self.config.robot.body_radius_m:
            self.end = "collision"
        return self.end

    def _deliver(self, sensor: str, data: Any, t: float) -> None:
        """A frame taken at ``t`` under a fault: lost, delivered now, or queued until it arrives."""
        assert self.fault is not None
        due = self.fault.fate(sensor, t)
        if due is None:
            return
        self._due.append((due, sensor, data, t))
        self._arrivals(t)

    def _arrivals(self, t: float) -> None:
        """The queued frames that have arrived by ``t``, in order: each the newest of its sensor, unless
        the stop rule finds it too old when it arrives (``StopParams.max_frame_age_s``): then it is
        missing."""
        while self._due and self._due[0][0] <= t + 1e-9:
            _, sensor, data, taken = self._due.pop(0)
            if not self.stops.received("lidar" if sensor == "lidar" else "radar", t, taken):
                continue
            if sensor == "lidar":
                self._scan = data
            else:
                self._cloud = data

    @property
    def path_m(self) -> float:
        """The true distance driven so far (over every physics step)."""
        xy = np.concatenate(self._phys_pose)[:, :2]
        return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))

    def run_until(self, t_s: float) -> EndReason | None:
        """Step until the simulated time reaches ``t_s`` or the run ends."""
        while self.end is None and self.t < t_s - 1e-9:
            self.step()
        return self.end

    def run(self) -> TrialTrace:
        """Step to the end and return the trace."""
        while self.step() is None:
            pass
        return self.trace()

    def fork(self) -> TrialRun:
        """An independent copy of the run in its present state (the world, the course and the
        configuration, which never change, are shared, except a world whose walkers react to the
        robot, which is copied; an observer is not carried over)."""
        memo = {id(self.config): self.config, id(self.course): self.course}
        if self.world.live is None:  # a world with walkers that react to this run is the run's own
            memo[id(self.world)] = self.world
        twin: TrialRun = copy.deepcopy(self, memo | {id(self.observer): None})
        return twin

    def trace(self) -> TrialTrace:
        """What the run recorded so far (``end_reason`` "timeout" while it still runs)."""
        ctl = self.controller
        return TrialTrace(
            t=np.asarray(self._ts),
            pose_true=np.asarray(self._p_true).reshape(-1, 3),
            pose_est=np.asarray(self._p_est).reshape(-1, 3),
            cmd_velocity=np.asarray(self._cmds).reshape(-1, 2),
            mode=tuple(self._modes),
            feasible=np.asarray(self._feas, dtype=bool),
            cycle_time_s=np.asarray(self._cycle),
            n_clusters=np.asarray(self._ncl, dtype=np.int64),
            phys_t=np.concatenate(self._phys_t),
            phys_pose=np.concatenate(self._phys_pose),
            phys_distance=np.concatenate(self._phys_d),
            end_reason=self.end or "timeout",
            end_time_s=self.t,
            reverse_manoeuvres=ctl.avoidance.reverse_count,
            waypoints_reached=len(ctl.follower.waypoints) if ctl.done else ctl.follower.active_index,
            stop_t=np.asarray(self._stop_t, dtype=np.float64),
            protective_stops=self.protective_stops,
            fault_onset_s=self.fault.onset_s if self.fault is not None else None,
        )


def simulate(
    course: Course,
    config: TrialConfig,
    *,
    moving: bool,
    seed: int,
    sensors: SensorSet | str = "lidar",
    observer: Observer | None = None,
    drive: Drive | None = None,
    fault: Fault | None = None,
) -> TrialTrace:
    """Run one trial and return its trace. Deterministic for a given seed (timings aside).

    ``observer``, if given, is called once per control cycle with a ``CycleRecord`` (after the
    decision, outside the timed part of the cycle). ``drive``, if given, is called once as
    ``drive(build, period_s)`` with the factory of this trial's controller and returns what steps
    the plant instead of the controller (``omniant.graph.nodes.graph_drive``: the node graph over
    the in-process transport, the plant moving by the wheel speeds its base node applied). ``fault``:
    what fails mid-trial (``trials.faults``), None for nothing."""
    run = TrialRun(
        course, config, moving=moving, seed=seed, sensors=sensors, observer=observer, drive=drive, fault=fault
    )
    return run.run()
