"""The emulated robot: a course's world, a simulated plant and the three device emulators, in real time.

``EmulatedRobot`` builds the course's ``World`` and a ``Plant`` (preset ``ideal`` / ``prototype``)
and serves, each on its own pseudo-terminal:

- ``UrgEmulator``: each scan is ``LidarModel.scan`` of the world at the plant's current pose and time;
- ``MmwaveEmulator``: each frame is ``RadarModel.frame`` at the plant's pose and world twist;
- ``Md25BaseEmulator``: the two boards, driving the same plant from their speed registers.

A physics thread advances the plant in real time: every ``tick_s`` (10 ms) it integrates the wall
time elapsed since the last advance, rounded down to whole physics steps, under the base emulator's
lock (which the sensor sources also take, so a scan never sees a half-updated plant). It checks the
ground truth at every physics step (``World.distance``, centre to nearest surface): a distance below
the body radius is a collision. The runtime then runs with its real drivers on the ptys
(:func:`run_emulated`), exactly as on the robot.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from omniant.control.factory import build_controller
from omniant.control.pipeline import ControlOutput
from omniant.core.types import FloatArray, RadarPointCloud
from omniant.drivers.awr1642 import read_cfg
from omniant.drivers.md25_emulator import Md25BaseEmulator
from omniant.drivers.mmwave_emulator import MmwaveEmulator
from omniant.drivers.urg_emulator import UrgEmulator
from omniant.runtime.devices import MINIMAL_CFG, open_devices
from omniant.runtime.robot import RunResult, Runtime
from omniant.sim.course import Course
from omniant.sim.lidar import LidarModel
from omniant.sim.plant import Plant
from omniant.sim.radar import RadarModel
from omniant.trials.config import TrialConfig, control_config, sensor_environment

__all__ = ["EmulatedResult", "EmulatedRobot", "run_emulated"]


class EmulatedRobot:
    """World + plant + emulators + physics thread (module docstring). Use as a context manager."""

    def __init__(
        self,
        course: Course,
        config: TrialConfig,
        *,
        moving: bool = False,
        seed: int = 0,
        tick_s: float = 0.01,
    ) -> None:
        plant_ss, lidar_ss, radar_ss = np.random.SeedSequence(seed).spawn(3)
        self.course, self.config = course, config
        self.world = course.world(moving)
        environment = sensor_environment(course, config)  # materials and conditions
        self.lidar_model = LidarModel(config.lidar, environment)
        self.radar_model = RadarModel(config.radar, environment)
        self._lidar_rng = np.random.default_rng(lidar_ss)
        self._radar_rng = np.random.default_rng(radar_ss)
        start = np.asarray(course.start_pose, dtype=np.float64)
        self.plant = Plant(
            config.robot,
            config.plant,
            config.motor,
            start,
            np.random.default_rng(plant_ss),
            config.loop.physics_dt_s,
        )
        self.base = Md25BaseEmulator(self.plant)
        self.lock = self.base.lock
        self.urg = UrgEmulator(self._ranges, scan_period_s=1.0 / config.lidar.rate_hz)
        self.radar = MmwaveEmulator(self._frame, frame_period_s=self.radar_model.frame_period_s)
        self.tick_s = tick_s
        self.min_distance_m = float(self.world.distance(start[None, :2], np.array([0.0]))[0])
        self.collision_time_s: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    # ------------------------------------------------------------------ sensor sources
    def _ranges(self) -> FloatArray:
        with self.lock:
            pose, t = self.plant.pose.copy(), self.plant.time
            scan = self.lidar_model.scan(pose, self.world.scene_at(t), t, self._lidar_rng)
        return scan.ranges

    def _frame(self, frame_number: int) -> RadarPointCloud:
        with self.lock:
            pose, twist, t = self.plant.pose.copy(), self.plant.twist_world.copy(), self.plant.time
            return self.radar_model.frame(
                pose, twist, self.world.scene_at(t), t, self._radar_rng, frame_number
            )

    # ------------------------------------------------------------------ physics
    def _physics(self) -> None:
        dt = self.plant.dt
        last = time.monotonic()
        body = self.config.robot.body_radius_m
        try:
            while not self._stop.wait(self.tick_s):
                now = time.monotonic()
                n = int((now - last) / dt)
                if n <= 0:
                    continue
                last += n * dt
                with self.lock:
                    if self.world.live is not None:  # walkers that react to the robot: on to the step's end
                        pose, v = self.plant.pose, self.plant.twist_world
                        self.world.advance(self.plant.time + n * dt, (pose[0], pose[1]), (v[0], v[1]), body)
                    trace = self.base.advance(n * dt)
                d = self.world.distance(trace.poses[:, :2], trace.times)
                k = int(np.argmin(d))
                self.min_distance_m = min(self.min_distance_m, float(d[k]))
                if self.collision_time_s is None and float(d[k]) < body:
                    self.collision_time_s = float(trace.times[k])
        except BaseException as e:  # reported by the caller
            self.error = e

    @property
    def collided(self) -> bool:
        return self.collision_time_s is not None

    def start(self) -> EmulatedRobot:
        self.base.start()
        self.urg.start()
        self.radar.start()
        self._thread = threading.Thread(target=self._physics, name="plant-physics", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.radar.stop()
        self.urg.stop()
        self.base.stop()

    def __enter__(self) -> EmulatedRobot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


@dataclass(frozen=True, slots=True)
class EmulatedResult:
    """The runtime's result plus the emulator's ground truth."""

    run: RunResult
    collided: bool
    min_distance_m: float
    final_pose: FloatArray
    goal_error_m: float

    @property
    def success(self) -> bool:
        return self.run.reached and not self.collided


def run_emulated(
    course: Course,
    config: TrialConfig,
    *,
    sensors: str = "fusion",
    moving: bool = False,
    seed: int = 0,
    timeout_s: float | None = None,
    waypoints: FloatArray | None = None,
    radar_cfg: str | None = None,
    on_cycle: Callable[[Runtime, ControlOutput | None], None] | None = None,
    before_cycle: Callable[[Runtime], None] | None = None,
    on_truth: Callable[[FloatArray, FloatArray], None] | None = None,
) -> EmulatedResult:
    """Run the runtime with its real drivers on an :class:`EmulatedRobot` of ``course``.

    The run also ends (reason ``error``) as soon as the ground truth sees a collision. ``on_cycle`` and
    ``before_cycle`` are passed to :class:`Runtime`; ``on_truth(pose, twist_world)`` is called after
    every cycle with the plant's true pose and world-frame twist (for a recording's
    ``/ground_truth``). ``goal_error_m`` is measured to the controller's last waypoint at the end (a
    goal received on ``/goal_pose`` replaces the course's).
    """
    wps = course.waypoints if waypoints is None else np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
    ctl_config = control_config(config)
    period = ctl_config.control_period_s(sensors)
    timeout = config.loop.timeout_s if timeout_s is None else timeout_s
    with EmulatedRobot(course, config, moving=moving, seed=seed) as emu:
        dev = open_devices(
            sensors=sensors,
            md25=(emu.base.board_a.port, emu.base.board_b.port),
            motor=config.motor,
            lidar_port=emu.urg.port_name,
            radar_cli=emu.radar.cli_path,
            radar_data=emu.radar.data_path,
            radar_cfg=read_cfg(radar_cfg if radar_cfg is not None else MINIMAL_CFG),
            cfg_name=radar_cfg or "minimal cfg",
        )
        def after_cycle(rt: Runtime, out: ControlOutput | None) -> None:
            if on_cycle is not None:
                on_cycle(rt, out)
            if on_truth is not None:
                with emu.lock:
                    pose, twist = emu.plant.pose.copy(), emu.plant.twist_world.copy()
                on_truth(pose, twist)

        try:
            controller = build_controller(ctl_config, sensors, wps, course.start_pose)
            runtime = Runtime(
                controller,
                dev.motors,
                lidar=dev.lidar,
                radar=dev.radar,
                period_s=period,
                stops=config.stops,
                motor=config.motor,
                timeout_s=timeout,
                on_cycle=after_cycle,
                before_cycle=before_cycle,
            )

            def check() -> str | None:
                if emu.error is not None:
                    return f"physics thread failed: {emu.error!r}"
                if emu.collided:
                    return f"collision (ground truth) at t = {emu.collision_time_s:.2f} s"
                return None

            result = runtime.run(should_stop=check)
            goal = np.asarray(controller.follower.waypoints[-1], dtype=np.float64)
        finally:
            dev.close()
        with emu.lock:
            pose = emu.plant.pose.copy()
    return EmulatedResult(
        run=result,
        collided=emu.collided,
        min_distance_m=emu.min_distance_m,
        final_pose=pose,
        goal_error_m=float(np.hypot(pose[0] - goal[0], pose[1] - goal[1])),
    )
