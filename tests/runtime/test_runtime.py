"""The robot runtime: faults with fake drivers (fast), and one software-in-the-loop run on course1."""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence

import numpy as np
import pytest
import serial

from omniant.commands.robot import add_robot_parser
from omniant.control.factory import build_controller
from omniant.control.stops import StopParams
from omniant.core.errors import ConfigError, OmniantError
from omniant.core.types import FloatArray, IntArray, LaserScan, RadarPointCloud, Scene
from omniant.drivers.base import MotorBase
from omniant.drivers.md25 import Md25, Md25TimeoutError
from omniant.drivers.md25_emulator import Md25BaseEmulator
from omniant.drivers.scip import ScipError
from omniant.emulation.robot import run_emulated
from omniant.robot.params import RobotParams
from omniant.runtime.devices import parse_md25
from omniant.runtime.robot import RadarSource, Runtime, UrgStream
from omniant.sim.course import load_course
from omniant.sim.lidar import LidarModel
from omniant.sim.params import MotorParams, PlantParams
from omniant.sim.plant import Plant
from omniant.trials.config import TrialConfig, control_config, resolve_config

PERIOD = 0.1


class FakeClock:
    """Monotonic time that only the fake ``sleep`` moves (plus an optional step per reading)."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


def _scan() -> LaserScan:
    scene = Scene.from_primitives(segments=[[5.0, -3.0, 5.0, 3.0]])
    return LidarModel().scan(np.zeros(3), scene, 0.0, np.random.default_rng(0))


class FakeLidar:
    """A scan on every poll while ``alive``, stamped with ``clock`` (``_runtime`` gives the loop's;
    else 0.0: a device clock that stands, whose frames grow old); ``fail`` makes poll raise a driver
    error."""

    def __init__(self) -> None:
        self.alive, self.fail, self.scan = True, False, _scan()
        self.clock: FakeClock | None = None

    def poll(self) -> LaserScan | None:
        if self.fail:
            raise ScipError("bad sum", line=1, offset=3)
        if not self.alive:
            return None
        return self.scan if self.clock is None else dataclasses.replace(self.scan, stamp=self.clock())


class FakeRadar:
    def __init__(self) -> None:
        self.alive = True
        self.clock: FakeClock | None = None

    def poll(self) -> RadarPointCloud | None:
        if not self.alive:
            return None
        z = np.zeros(0)
        stamp = 0.0 if self.clock is None else self.clock()
        return RadarPointCloud(stamp=stamp, frame_id="radar", points=np.zeros((0, 3)), doppler=z, snr=z)


class FakeMotors:
    """Records every command; its wheels turn as commanded (360 counts a turn, one period a read)
    unless ``stalled``; ``fail_reads`` makes ``read_counts`` raise as a dead MD25 would."""

    def __init__(self) -> None:
        self.log: list[str] = []
        self.speeds = np.zeros(3)
        self.fail_reads = False
        self.stalled = False
        self.counts = np.zeros(3, dtype=np.int64)

    def read_counts(self) -> IntArray:
        if self.fail_reads:
            raise Md25TimeoutError("GET_ENCODERS (0x25): timed out with 0 of 8 reply byte(s)")
        if not self.stalled:
            self.counts = self.counts + np.round(self.speeds * PERIOD * 360 / (2 * np.pi)).astype(np.int64)
        return self.counts.copy()

    def set_wheel_speeds(self, omega: FloatArray | Sequence[float]) -> IntArray:
        self.speeds = np.asarray(omega, dtype=np.float64)
        self.log.append("set")
        return np.zeros(3, dtype=np.int64)

    def stop(self) -> None:
        self.speeds = np.zeros(3)
        self.log.append("stop")


def _runtime(motors: object, sensors: str = "lidar", **kw: object) -> tuple[Runtime, FakeClock]:
    clock = FakeClock()
    for source in (kw.get("lidar"), kw.get("radar")):
        if isinstance(source, FakeLidar | FakeRadar):
            source.clock = clock
    ctl = build_controller(control_config(TrialConfig()), sensors, np.array([[4.0, 0.0]]), np.zeros(3))
    rt = Runtime(ctl, motors, period_s=PERIOD, clock=clock, sleep=clock.sleep, **kw)  # type: ignore[arg-type]
    return rt, clock


def _moving(m: FakeMotors) -> bool:
    return bool(np.any(m.speeds != 0.0))


def test_silent_lidar_stops_the_real_base_then_motion_resumes() -> None:
    """Real MotorBase over the emulated MD25s: codes go to 0 within two cycles of the 0.3 s limit."""
    plant = Plant(RobotParams(), PlantParams(), MotorParams(), np.zeros(3), np.random.default_rng(0), 0.002)
    with Md25BaseEmulator(plant) as emu:
        ports = [serial.Serial(b.port, 38400, stopbits=2, timeout=0.5) for b in (emu.board_a, emu.board_b)]
        try:
            base = MotorBase(Md25.serial(ports[0]), Md25.serial(ports[1]))
            lidar = FakeLidar()
            # the loop's clock is a fake one, 0.1 s a cycle, while the emulated wheels turn in real
            # time: too few counts for the wheel watch, which must not pre-empt the stale stop here
            rt, clock = _runtime(base, lidar=lidar, stops=StopParams(wheel_stall_s=60.0))

            def step() -> tuple[int, int, int]:
                rt.cycle()
                clock.sleep(PERIOD)
                base.sync()  # a query on both boards: the emulator has handled every earlier byte
                return emu.wheel_codes()

            codes = [step() for _ in range(3)]
            assert any(c != 0 for c in codes[-1])
            lidar.alive = False
            silent = [step() for _ in range(6)]
            # the newest scan is 0.1 s old after the first silent cycle; > 0.3 s from the 4th on
            assert all(c != 0 for c in silent[0]) or any(c != 0 for c in silent[1])
            assert silent[4] == (0, 0, 0) and silent[5] == (0, 0, 0)
            assert rt.counters.stale_stops == 1 and rt.faulted
            lidar.alive = True
            assert any(c != 0 for c in step())
            assert not rt.faulted and rt.counters.stale_stops == 1
        finally:
            for p in ports:
                p.close()


def test_stale_limit_is_three_periods() -> None:
    m, lidar = FakeMotors(), FakeLidar()
    rt, clock = _runtime(m, lidar=lidar)
    rt.cycle()
    assert _moving(m)
    lidar.alive = False
    moving = []
    for _ in range(5):
        clock.sleep(PERIOD)
        rt.cycle()
        moving.append(_moving(m))
    assert moving == [True, True, True, False, False]  # ages 0.1, 0.2, 0.3 (not > 0.3), 0.4, 0.5


def test_fusion_stops_when_only_the_radar_is_silent() -> None:
    m, lidar, radar = FakeMotors(), FakeLidar(), FakeRadar()
    rt, clock = _runtime(m, "fusion", lidar=lidar, radar=radar)
    rt.cycle()
    assert _moving(m)
    radar.alive = False
    for _ in range(4):
        clock.sleep(PERIOD)
        rt.cycle()
    assert not _moving(m) and rt.fault == "stale radar"
    radar.alive = True
    clock.sleep(PERIOD)
    rt.cycle()
    assert _moving(m)


def test_no_data_at_start_keeps_motors_stopped() -> None:
    m, lidar = FakeMotors(), FakeLidar()
    lidar.alive = False
    rt, _ = _runtime(m, lidar=lidar)
    rt.cycle()
    assert m.log == ["stop"] and rt.faulted and rt.counters.stale_stops == 0


def test_encoder_failure_stops_at_once_and_resumes() -> None:
    m, lidar = FakeMotors(), FakeLidar()
    rt, clock = _runtime(m, lidar=lidar)
    rt.cycle()
    assert _moving(m)
    m.fail_reads = True
    clock.sleep(PERIOD)
    assert rt.cycle() is None
    assert m.log[-1] == "stop" and not _moving(m)
    assert rt.counters.encoder_stops == 1 and rt.counters.read_errors["motors"] == 1
    m.fail_reads = False
    clock.sleep(PERIOD)
    rt.cycle()
    assert m.log[-1] == "set" and _moving(m)


def test_sensor_read_errors_are_counted_not_raised() -> None:
    m, lidar = FakeMotors(), FakeLidar()
    rt, clock = _runtime(m, lidar=lidar)
    rt.cycle()
    lidar.fail = True
    for _ in range(2):
        clock.sleep(PERIOD)
        rt.cycle()
    assert rt.counters.read_errors["lidar"] == 2
    assert _moving(m)  # the last good scan is still fresh (0.2 s)


def test_keyboard_interrupt_stops_motors_before_exit() -> None:
    m, lidar = FakeMotors(), FakeLidar()
    clock = FakeClock()
    calls = [0]

    def sleep(dt: float) -> None:
        calls[0] += 1
        if calls[0] == 3:
            raise KeyboardInterrupt
        clock.sleep(dt)

    ctl = build_controller(control_config(TrialConfig()), "lidar", np.array([[4.0, 0.0]]), np.zeros(3))
    rt = Runtime(ctl, m, lidar=lidar, period_s=PERIOD, clock=clock, sleep=sleep)
    res = rt.run()
    assert res.reason == "interrupted" and not res.reached and res.cycles == 3
    assert m.log == ["set", "set", "set", "stop"]


def test_timeout_and_unexpected_error_end_with_stop() -> None:
    m, lidar = FakeMotors(), FakeLidar()
    rt, _ = _runtime(m, lidar=lidar, timeout_s=0.45)
    res = rt.run()
    assert res.reason == "timeout" and res.cycles == 6 and m.log[-1] == "stop"

    def boom(_rt: Runtime, _out: object) -> None:
        raise RuntimeError("boom")

    m2 = FakeMotors()
    rt2, _ = _runtime(m2, lidar=FakeLidar(), on_cycle=boom)
    res2 = rt2.run()
    assert res2.reason == "error" and "boom" in res2.message and m2.log == ["set", "stop"]


def test_runtime_needs_the_sources_of_its_sensor_set() -> None:
    with pytest.raises(OmniantError, match="RADAR"):
        _runtime(FakeMotors(), "fusion", lidar=FakeLidar())


def test_urg_stream_hands_over_newest_scan_and_reports_errors_once() -> None:
    import threading

    gate = threading.Event()

    class FakeUrg:
        def __init__(self) -> None:
            self.n = 0
            self.starts = 0

        def start_streaming(self, scans: int = 0, cluster: int = 1, interval: int = 0) -> None:
            self.starts += 1

        def read_scan(self) -> LaserScan:
            self.n += 1
            if self.n == 1:
                raise ScipError("timeout")
            if self.n > 2:
                gate.wait(5.0)
            return _scan()

    urg = FakeUrg()
    stream = UrgStream(urg, retry_s=0.01).start()
    try:
        for _ in range(500):
            if stream.scans >= 1:
                break
            threading.Event().wait(0.005)
        assert urg.starts == 2  # restarted after the error
        got = stream.poll()
        assert got is not None
        assert stream.poll() is None  # nothing newer
    finally:
        gate.set()
        stream.stop()


def test_radar_source_keeps_the_newest_frame() -> None:
    class Frame:
        def __init__(self, k: int) -> None:
            self.k = k

        def to_point_cloud(self, stamp: float) -> RadarPointCloud:
            z = np.full(self.k, 1.0)
            return RadarPointCloud(
                stamp=stamp, frame_id="radar", points=np.zeros((self.k, 3)), doppler=z, snr=z
            )

    class Data:
        def __init__(self) -> None:
            self.batches: list[list[Frame]] = [[Frame(1), Frame(2)], [Frame(3)], []]

        def poll(self) -> list[Frame]:
            return self.batches.pop(0) if self.batches else []

    src = RadarSource(Data(), clock=lambda: 7.0)
    cloud = src.poll()
    assert cloud is not None and cloud.points.shape == (3, 3) and cloud.stamp == 7.0
    assert src.frames == 3 and src.poll() is None


def test_cli_options_parse_and_md25_spec_is_checked() -> None:
    p = argparse.ArgumentParser()
    add_robot_parser(p.add_subparsers(dest="command"))
    a = p.parse_args(
        ["robot", "--md25", "/dev/a,/dev/b", "--waypoints", "1,0", "2,0.5", "--sensors", "radar"]
    )
    assert a.waypoints == [(1.0, 0.0), (2.0, 0.5)] and a.sensors == "radar" and not a.emulate
    assert parse_md25("/dev/a,/dev/b") == ("/dev/a", "/dev/b") and parse_md25("i2c:1") == 1
    for bad in ("/dev/a", "i2c:x", "a,,"):
        with pytest.raises(ConfigError, match="--md25"):
            parse_md25(bad)


def test_software_in_the_loop_course1_fusion_reaches_the_goal() -> None:
    """The runtime and its real drivers on the emulators' ptys, in real time (about 24 s)."""
    course = load_course("course1")
    res = run_emulated(course, resolve_config(course, "ideal"), sensors="fusion", seed=0, timeout_s=60.0)
    assert res.run.reason == "goal", res
    assert res.success and not res.collided
    assert res.goal_error_m < 0.3
    assert res.min_distance_m > RobotParams().body_radius_m
    assert res.run.counters.encoder_stops == 0
    assert res.run.counters.wheel_stops == 0  # the wheel watch in real time: no false stop


def test_start_up_wait_is_not_a_stale_stop() -> None:
    m, lidar = FakeMotors(), FakeLidar()
    lidar.alive = False
    rt, clock = _runtime(m, lidar=lidar)
    for _ in range(3):
        rt.cycle()
        clock.sleep(PERIOD)
    assert rt.fault == "waiting for lidar" and rt.counters.stale_stops == 0 and not _moving(m)
    lidar.alive = True
    rt.cycle()
    assert _moving(m) and not rt.faulted


def test_urg_stream_on_the_emulator_survives_garbage() -> None:
    """Real Urg driver, MD stream on the pty emulator; injected garbage is skipped, scans keep coming."""
    import threading
    import time

    from omniant.drivers.urg import Urg, open_serial
    from omniant.drivers.urg_emulator import UrgEmulator

    scan = _scan()
    emu = UrgEmulator(lambda: scan.ranges, scan_period_s=0.02)
    with emu, Urg(lambda: open_serial(emu.port_name)) as urg:
        stream = UrgStream(urg).start()
        try:
            got = []
            deadline = time.monotonic() + 5.0
            injected = False
            while len(got) < 6 and time.monotonic() < deadline:
                s = stream.poll()
                if s is not None:
                    got.append(s)
                    if len(got) == 2 and not injected:
                        emu.inject(b"\x00garbage\xff\n\n")
                        injected = True
                threading.Event().wait(0.01)
            assert len(got) == 6
            assert urg.bad_replies + urg.skipped_replies >= 1, (urg.bad_replies, urg.skipped_replies)
            assert np.allclose(got[-1].ranges[340], scan.ranges[340], atol=1e-3)
        finally:
            stream.stop()


def test_frames_that_arrive_late_are_missing_on_the_robot_too() -> None:
    """The LIDAR's stamps (its own clock, 1000 s behind the loop's) mapped by the fastest delay: a
    latency spike of 0.5 s (nothing for 0.5 s, then every scan 0.5 s old) keeps the robot stopped
    until scans come on time again, instead of driving it on the old ones."""
    m, lidar = FakeMotors(), FakeLidar()
    rt, clock = _runtime(m, lidar=lidar)
    delay, last = [0.0], [-1e9]

    def poll() -> LaserScan | None:  # the newest scan taken `delay` ago, each delivered once
        stamp = round(clock() - 1000.0 - delay[0], 6)
        if stamp <= last[0]:
            return None
        last[0] = stamp
        return dataclasses.replace(lidar.scan, stamp=stamp)

    lidar.poll = poll  # type: ignore[method-assign]
    for _ in range(3):
        rt.cycle()
        clock.sleep(PERIOD)
    assert _moving(m) and rt.scan is not None
    delay[0] = 0.5
    moving = []
    for _ in range(12):
        rt.cycle()
        moving.append(_moving(m))
        clock.sleep(PERIOD)
    assert moving == [True] * 3 + [False] * 9 and rt.fault == "stale lidar"
    assert rt.stops.late_frames["lidar"] >= 6 and rt.counters.stale_stops == 1
    delay[0] = 0.05
    rt.cycle()
    assert _moving(m) and not rt.faulted


def test_a_stalled_wheel_stops_the_robot_and_motion_is_tried_again() -> None:
    m, lidar = FakeMotors(), FakeLidar()
    rt, clock = _runtime(m, lidar=lidar)
    for _ in range(3):
        rt.cycle()
        clock.sleep(PERIOD)
    assert _moving(m)
    m.stalled = True
    faults = []
    for _ in range(30):
        rt.cycle()
        faults.append(rt.fault)
        clock.sleep(PERIOD)
    first = faults.index("wheel 1+2+3 not turning")  # 0.5 s of driving without a count
    assert first == 4 and faults[:first] == [""] * 4
    assert faults[first : first + 20] == ["wheel 1+2+3 not turning"] * 20  # held 2 s
    assert faults[first + 20 : first + 25] == [""] * 5 and faults[first + 25] == faults[first]  # tried again
    assert rt.counters.wheel_stops == 2 and rt.counters.stale_stops == 0


class RoomBase(FakeMotors):
    """A base that moves in a 4 m x 3 m room as its wheels turn (nominal kinematics, instant speeds):
    ``frozen`` stops wheel 1's encoder (its wheel turns on), ``stall_1`` stops its shaft (the robot
    moves as the other two wheels move it, and wheel 1 counts nothing)."""

    def __init__(self) -> None:
        super().__init__()
        self.pose = np.array([-1.0, 0.3, 0.0])
        self.frozen = self.stall_1 = False
        self.angle = np.zeros(3)

    def read_counts(self) -> IntArray:
        from omniant.robot.kinematics import forward_kinematics

        w = self.speeds.copy()
        if self.stall_1:
            w[0] = 0.0
        twist = forward_kinematics(w, RobotParams()) * PERIOD
        c, s = np.cos(self.pose[2]), np.sin(self.pose[2])
        self.pose = self.pose + np.array([c * twist[0] - s * twist[1], s * twist[0] + c * twist[1], twist[2]])
        turned = self.angle + w * PERIOD
        counted = np.floor(turned * 360 / (2 * np.pi)).astype(np.int64)
        if self.frozen or self.stall_1:
            counted[0] = self.counts[0]
        self.angle, self.counts = turned, counted
        return self.counts.copy()


class RoomLidar(FakeLidar):
    """Scans of the room from the base's true pose, stamped with the loop's clock."""

    ROOM = Scene.from_primitives(
        segments=[
            [-2.0, -1.5, 2.0, -1.5],
            [2.0, -1.5, 2.0, 1.5],
            [2.0, 1.5, -2.0, 1.5],
            [-2.0, 1.5, -2.0, -1.5],
            [0.5, 0.8, 0.9, 0.6],  # a box
        ]
    )

    def __init__(self, base: RoomBase) -> None:
        super().__init__()
        self.base, self.model, self.rng = base, LidarModel(), np.random.default_rng(4)

    def poll(self) -> LaserScan | None:
        stamp = 0.0 if self.clock is None else self.clock()
        return self.model.scan(self.base.pose, self.ROOM, stamp, self.rng)


@pytest.mark.parametrize("fault", ["frozen", "stall_1"])
def test_the_robot_judges_a_silent_wheel_from_its_scans_as_the_simulator_does(fault: str) -> None:
    """The runtime's rule is the simulator's: an encoder that stopped is driven on (the controller's
    odometry given the motor model's count, its speed cut to ``stops.degraded_speed_scale``), a
    stalled wheel stops the motors."""
    base = RoomBase()
    lidar = RoomLidar(base)
    # the fake's wheels follow their commands at once, so the heading hold swings wheel 1 under the
    # watch's 2 rad/s within 0.3 s of the wrong odometry: a 0.2 s watch catches it first
    rt, clock = _runtime(base, lidar=lidar, stops=StopParams(wheel_stall_s=0.2, degraded_speed_scale=0.75))
    for _ in range(8):
        rt.cycle()
        clock.sleep(PERIOD)
    setattr(base, fault, True)
    faults = []
    for _ in range(12):
        rt.cycle()
        faults.append(rt.fault)
        clock.sleep(PERIOD)
    assert rt.stops.judged, "the watch never fired"
    if fault == "frozen":
        assert set(faults) == {""} and rt.stops.degraded_episodes == 1 and rt.counters.wheel_stops == 0
        assert rt.controller.speed_fraction == 0.75
        est = rt.controller.odometry.pose  # from (0, 0, 0), where the base started at (-1, 0.3, 0)
        moved = base.pose - np.array([-1.0, 0.3, 0.0])
        # the fake's wheels have no lag and the motor model's do: a few hundredths of a radian apart
        assert moved[0] > 0.2 and np.hypot(*(est[:2] - moved[:2])) < 0.03 and abs(est[2] - moved[2]) < 0.08
        # the encoder comes back with the counts it kept: they replace the model's, nothing twice
        base.frozen = False
        for _ in range(5):
            rt.cycle()
            clock.sleep(PERIOD)
        est, moved = rt.controller.odometry.pose, base.pose - np.array([-1.0, 0.3, 0.0])
        assert rt.stops._degraded == 0 and abs(est[2] - moved[2]) < 0.08
        assert np.hypot(*(est[:2] - moved[:2])) < 0.03
    else:
        assert "wheel 1 not turning" in faults and rt.counters.wheel_stops == 1
        assert rt.stops.degraded_episodes == 0


def test_the_emulated_robot_moves_walkers_that_react_to_it_along_with_its_physics() -> None:
    """A crowd scene with reactive walkers on the emulator: its physics thread advances the crowd
    with the plant (never behind it), and the sensors' scenes of the running world raise nothing."""
    import time

    pytest.importorskip("pyrvo")
    from omniant.emulation.robot import EmulatedRobot
    from omniant.sim.crowds import CrowdParams, crowd_scene

    course = crowd_scene(1, seed=0, params=CrowdParams(reactive=True))
    with EmulatedRobot(course, resolve_config(course, "ideal"), moving=True) as emu:
        time.sleep(1.0)
        with emu.lock:
            t_plant, live = emu.plant.time, emu.world.live
            assert live is not None and live.time_s >= t_plant - 1e-9
            emu.world.scene_at(t_plant)
    assert emu.error is None and t_plant > 0.5
