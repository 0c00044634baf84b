"""The wheel judge (``control.wheel_judge``): the motor model it predicts a silent wheel by, against the
simulator's motors, and the scan misfit that tells a stopped encoder from a stalled wheel."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from omniant.control.wheel_judge import (
    MotorPredictor,
    hold_matrix,
    judge,
    scan_misfit,
)
from omniant.core.types import LaserScan
from omniant.robot.drive import drive_voltage
from omniant.robot.odometry import arc_step
from omniant.robot.params import MotorParams, RobotParams
from omniant.robot.sensors import SensorLayout
from omniant.sim.course import load_course
from omniant.sim.motor import command_voltage
from omniant.sim.params import PlantParams
from omniant.sim.plant import Plant
from omniant.trials.config import resolve_config
from omniant.trials.runner import CycleRecord, TrialRun


def test_the_drive_voltage_is_the_simulators_for_every_command() -> None:
    rng = np.random.default_rng(3)
    w = np.concatenate([rng.uniform(-30.0, 30.0, 500), [0.0, 0.9, -0.95, 0.96, 40.0, -40.0]])
    for motor in (MotorParams(), MotorParams(dead_zone_v=0.0, speed_command_bits=12)):
        mine = np.array([drive_voltage(float(x), motor) for x in w])
        np.testing.assert_array_equal(mine, command_voltage(w, motor))
    # the dead zone and the register matter: without them the voltage differs
    linear = MotorParams(dead_zone_v=0.0, speed_command_bits=16)
    assert not np.array_equal([drive_voltage(float(x), linear) for x in w], command_voltage(w, MotorParams()))


def test_the_predicted_turn_is_the_plants_motor_turn() -> None:
    """The nominal model turns each shaft as the ideal plant's motors do, command after command
    (the plant integrates at its 2 ms physics step, the model in one 100 ms step)."""
    robot, motor = RobotParams(), MotorParams()
    plant = Plant(robot, PlantParams(), motor, np.zeros(3), np.random.default_rng(0), 0.002)
    model = MotorPredictor(motor)
    rng = np.random.default_rng(11)
    for _ in range(40):
        cmd = rng.uniform(-8.0, 8.0, 3)
        before = plant.wheel_angles
        plant.command(cmd)
        plant.advance(0.1)
        np.testing.assert_allclose(model.advance(cmd, 0.1), plant.wheel_angles - before, rtol=0, atol=1e-9)
    # a model with another motor (no dead zone, a slower pole) predicts other turns
    other = MotorPredictor(dataclasses.replace(motor, a22=-5.0, dead_zone_v=0.0))
    cmd = np.full(3, 3.0)
    assert not np.allclose(other.advance(cmd, 0.1), MotorPredictor(motor).advance(cmd, 0.1))


def _uncached_turns(motor: MotorParams, cmds: np.ndarray, dts: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """The predictor's turns and last state with ``expm`` computed afresh every step, row times array
    (the code before the cache and the scalar arithmetic)."""
    m = np.zeros((4, 4))
    m[0, :] = (motor.a11, motor.a12, 0.0, motor.b1)
    m[1, :] = (motor.a21, motor.a22, 0.0, 0.0)
    m[2, 1] = 1.0
    state = np.zeros((3, 2))
    out = []
    for cmd, dt in zip(cmds, dts, strict=True):
        e = scipy.linalg.expm(m * dt)
        v = np.array([drive_voltage(float(w), motor) for w in cmd])
        i, w = state[:, 0], state[:, 1]
        out.append(e[2, 0] * i + e[2, 1] * w + e[2, 3] * v)
        i_next = e[0, 0] * i + e[0, 1] * w + e[0, 3] * v
        state = np.stack([i_next, e[1, 0] * i + e[1, 1] * w + e[1, 3] * v], axis=1)
    return np.array(out), state


def test_the_cached_hold_gives_the_uncached_turns_bit_for_bit() -> None:
    """``hold_matrix`` caches ``expm`` per exact ``dt``: steps whose ``dt`` differ by an ulp (as the
    loop's clock differences do) each get their own matrix, so the turns (and the motor states) are
    the uncached array code's, bit for bit, the dead zone and the register included."""
    motor = MotorParams()
    rng = np.random.default_rng(5)
    cmds = rng.uniform(-8.0, 8.0, (60, 3))
    dts = [float(np.nextafter(0.1, 1.0)) if k % 3 == 0 else (0.1 if k % 3 == 1 else 0.09999999999999964)
           for k in range(60)]  # fmt: skip
    model = MotorPredictor(motor)
    cmds[::7] *= 0.05  # some commands inside the dead zone
    mine = np.array([model.advance(c, dt) for c, dt in zip(cmds, dts, strict=True)])
    turns, state = _uncached_turns(motor, cmds, dts)
    np.testing.assert_array_equal(mine, turns)
    np.testing.assert_array_equal(model.state, state)
    # one ulp of dt changes the matrix: a cache keyed by a rounded dt would not give these bits
    assert not np.array_equal(hold_matrix(motor, 0.1), hold_matrix(motor, float(np.nextafter(0.1, 1.0))))
    assert hold_matrix(motor, 0.1) is hold_matrix(motor, 0.1)
    assert not hold_matrix(motor, 0.1).flags.writeable


def _scans(seed: int = 0) -> list[CycleRecord]:
    course = load_course("course1")
    layers = {"navigation": {"planner": "thesis"}, "loop": {"timeout_s": 6.0}}
    config = resolve_config(course, "ideal", layers)
    seen: list[CycleRecord] = []
    TrialRun(course, config, moving=True, seed=seed, sensors="lidar", observer=seen.append).run()
    return seen


def _relative(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    c, s = math.cos(p0[2]), math.sin(p0[2])
    dx, dy = p1[0] - p0[0], p1[1] - p0[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, (p1[2] - p0[2] + math.pi) % (2 * math.pi) - math.pi])


def test_the_true_motion_fits_the_scans_and_one_wheel_turn_more_does_not() -> None:
    """Scans 0.5 s apart on course 1 among its movers: moved back by the robot's true motion, the
    later falls on the earlier within the LIDAR's noise; moved by the motion one more turn of wheel 1
    (1 rad) would give, or by none, it does not, and the judge says which is which."""
    robot, mount = RobotParams(), SensorLayout().lidar_mount
    one_turn = arc_step(np.zeros(3), np.array([1.0, 0.0, 0.0]), robot)
    seen = _scans()
    for k in range(10, 50, 8):
        a, b = seen[k], seen[k + 5]
        assert a.scan is not None and b.scan is not None
        true = _relative(a.true_pose, b.true_pose)
        wrong = arc_step(true, np.array([1.0, 0.0, 0.0]), robot)
        fit = scan_misfit(a.scan, b.scan, mount, np.stack([true, wrong, np.zeros(3)]))
        assert fit[0] < 0.025 and fit[1] > 2.0 * fit[0] and fit[2] > 2.0 * fit[0], (k, fit)
        assert judge(fit[1], fit[0]) and not judge(fit[0], fit[1])
    assert abs(one_turn[2]) == pytest.approx(robot.wheel_radius_m / (3 * robot.center_to_wheel_m))


def test_too_few_points_or_an_unclear_difference_is_a_stall() -> None:
    seen = _scans()
    scan = seen[10].scan
    assert scan is not None
    empty = LaserScan(**{**{f.name: getattr(scan, f.name) for f in dataclasses.fields(scan)},
                         "ranges": np.full_like(scan.ranges, np.inf)})  # fmt: skip
    assert np.isnan(scan_misfit(empty, scan, SensorLayout().lidar_mount, np.zeros((1, 3))))[0]
    assert not judge(float("nan"), 0.01) and not judge(0.05, float("nan"))
    assert not judge(0.008, 0.004)  # half, but under JUDGE_MARGIN_M: both at the noise floor
    assert judge(0.05, 0.012) and not judge(0.05, 0.03)
