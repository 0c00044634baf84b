"""Dead reckoning (thesis eq. 10 with the rotation corrected), alone and against the simulated plant."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from omniant.core.types import wrap_angle
from omniant.robot.kinematics import forward_kinematics, forward_rows, inverse_kinematics
from omniant.robot.odometry import Odometry, integrate_odometry
from omniant.robot.params import RobotParams
from omniant.sim.params import MotorParams
from omniant.sim.plant import Plant, plant_params

P = RobotParams()
RAD_PER_COUNT = 2 * math.pi / P.encoder_counts_per_rev
FORWARD = np.array([20, -10, -10])  # counts of a pure +x body displacement (W[:, 0] = [1, -1/2, -1/2])


def eq10_as_printed(pose: np.ndarray, dcounts: np.ndarray) -> np.ndarray:
    """The thesis' eq. 10 rotation [[cos, sin], [-sin, cos]] (world-to-robot), midpoint heading."""
    dx, dy, dth = forward_kinematics(dcounts * RAD_PER_COUNT, P)
    a = pose[2] + 0.5 * dth
    c, s = math.cos(a), math.sin(a)
    return pose + np.array([c * dx + s * dy, -s * dx + c * dy, dth])


def test_forward_at_heading_90_deg_moves_along_world_plus_y() -> None:
    pose = np.array([1.0, 2.0, math.pi / 2])
    step = 40 * RAD_PER_COUNT * P.wheel_radius_m  # body dx of FORWARD counts: r * (2/3*20 + 1/3*10*2) rad
    got = integrate_odometry(pose, FORWARD, P)
    np.testing.assert_allclose(got, [1.0, 2.0 + step / 2, math.pi / 2], atol=1e-12)
    assert got[1] > pose[1] + 1e-3
    # the transposed rotation of eq. 10 as printed sends the robot the other way: this test tells them apart
    wrong = eq10_as_printed(pose, FORWARD)
    assert wrong[1] < pose[1] - 1e-3


def test_sideways_at_heading_90_deg_moves_along_world_minus_x() -> None:
    counts = np.array([0, -30, 30])  # pure +y body motion (wheel 3 forward, wheel 2 back)
    dx, dy, dth = forward_kinematics(counts * RAD_PER_COUNT, P)
    assert dx == pytest.approx(0, abs=1e-15) and dth == pytest.approx(0, abs=1e-15) and dy > 0
    got = integrate_odometry(np.array([0.0, 0.0, math.pi / 2]), counts, P, "midpoint")
    np.testing.assert_allclose(got, [-dy, 0.0, math.pi / 2], atol=1e-12)


def closed_form(pose0: np.ndarray, body: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Pose after time k under the constant body twist ``body`` (per unit time), shape (len(k), 3)."""
    vx, vy, om = body
    th = om * k
    sx = (np.sin(th) * vx - (1 - np.cos(th)) * vy) / om
    sy = ((1 - np.cos(th)) * vx + np.sin(th) * vy) / om
    c, s = math.cos(pose0[2]), math.sin(pose0[2])
    return np.column_stack([pose0[0] + c * sx - s * sy, pose0[1] + s * sx + c * sy, pose0[2] + th])


def test_arc_integration_stays_exactly_on_the_constant_twist_circle() -> None:
    counts = np.array([30, -5, 20])  # constant per step: a constant-twist circle
    body = forward_kinematics(counts * RAD_PER_COUNT, P)
    assert abs(body[2]) > 0.05  # a tight circle: ~0.08 rad per step
    n = 400
    pose0 = np.array([0.3, -0.2, 0.7])
    exact = closed_form(pose0, body, np.arange(1, n + 1, dtype=np.float64))
    for method, tol_ok in (("arc", True), ("midpoint", False)):
        pose = pose0.copy()
        err = []
        for k in range(n):
            pose = integrate_odometry(pose, counts, P, method)  # type: ignore[arg-type]
            err.append(np.hypot(*(pose[:2] - exact[k, :2])))
            assert float(wrap_angle(pose[2] - exact[k, 2])) == pytest.approx(0.0, abs=1e-11)
        if tol_ok:
            assert max(err) < 1e-12
        else:
            assert max(err) > 1e-6  # the midpoint rule spirals off the circle
    # and every arc pose lies on the circle: distance |v| / |omega| from its centre
    vx, vy, om = body
    c, s = math.cos(pose0[2]), math.sin(pose0[2])
    centre = pose0[:2] + np.array([c * -vy - s * vx, s * -vy + c * vx]) / om
    pose = pose0.copy()
    for _ in range(n):
        pose = integrate_odometry(pose, counts, P, "arc")
        assert np.hypot(*(pose[:2] - centre)) == pytest.approx(math.hypot(vx, vy) / abs(om), abs=1e-12)


def test_odometry_object_takes_cumulative_counts() -> None:
    odo = Odometry(P, np.array([0.0, 0.0, 0.0]))
    start = np.array([1000, -500, 7])  # first call only sets the reference
    np.testing.assert_array_equal(odo.update(start), [0.0, 0.0, 0.0])
    p1 = odo.update(start + FORWARD)
    p2 = odo.update(start + 2 * FORWARD)
    assert p1[0] > 0 and p2[0] == pytest.approx(2 * p1[0], rel=1e-12)
    np.testing.assert_allclose(odo.pose, p2)
    odo.reset(np.array([5.0, 5.0, 0.0]))
    np.testing.assert_array_equal(odo.update(np.zeros(3, dtype=np.int64)), [5.0, 5.0, 0.0])
    with pytest.raises(ValueError, match="shape"):
        odo.update(np.zeros(2, dtype=np.int64))
    with pytest.raises(ValueError, match="method"):
        integrate_odometry(np.zeros(3), FORWARD, P, "euler")  # type: ignore[arg-type]


# ---- against the plant -------------------------------------------------------------------------
# (robot twist [vx, vy, omega], seconds): forward, diagonal, sideways, a turning arc, forward: ~4.2 m
SCRIPT = (
    ((0.15, 0.0, 0.0), 8.0),
    ((0.10, 0.10, 0.0), 6.0),
    ((0.0, -0.12, 0.0), 5.0),
    ((0.15, 0.0, 0.15), 8.0),
    ((0.15, 0.0, 0.0), 3.0),
)


def drive(preset: str, seed: int) -> np.ndarray:
    """Drive SCRIPT at 10 Hz with nominal inverse kinematics; rows [distance travelled, odometry error]."""
    plant = Plant(P, plant_params(preset), MotorParams(), np.zeros(3), np.random.default_rng(seed), 0.002)
    odo = Odometry(P, np.zeros(3))
    odo.update(plant.encoder_counts())
    rows = []
    dist, last = 0.0, plant.pose[:2]
    for twist, seconds in SCRIPT:
        cmd = inverse_kinematics(np.array(twist), P)
        for _ in range(round(seconds / 0.1)):
            plant.command(cmd)
            plant.advance(0.1)
            true = plant.pose
            dist += float(np.hypot(*(true[:2] - last)))
            last = true[:2]
            est = odo.update(plant.encoder_counts())
            rows.append((dist, float(np.hypot(*(est[:2] - true[:2])))))
    return np.array(rows)


def error_at(rows: np.ndarray, distance: float) -> float:
    return float(rows[np.searchsorted(rows[:, 0], distance), 1])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_ideal_plant_odometry_stays_within_5_mm(seed: int) -> None:
    rows = drive("ideal", seed)
    assert rows[-1, 0] > 3.8
    assert rows[:, 1].max() < 0.005


def test_prototype_plant_odometry_drifts_with_distance() -> None:
    ideal = drive("ideal", 0)
    proto = drive("prototype", 0)
    assert proto[-1, 0] > 3.8
    e1, e4 = error_at(proto, 1.0), error_at(proto, 3.8)
    assert e4 > e1 > error_at(ideal, 1.0)
    assert e4 > 3 * ideal[:, 1].max()
    assert 0.02 < e4 < 0.20  # the size the thesis reports: a few cm to ~15 cm over ~4 m


def numpy_step_reference(pose: np.ndarray, dcounts: np.ndarray, method: str) -> np.ndarray:
    """Slow twin with arrays: forward_kinematics, then R(theta_mid) k [dx, dy] and wrap_angle."""
    dx, dy, dth = forward_kinematics(dcounts * RAD_PER_COUNT, P)
    h = 0.5 * dth
    k = (math.sin(h) / h if h != 0 else 1.0) if method == "arc" else 1.0
    a = pose[2] + h
    moved = pose[:2] + k * np.array(
        [math.cos(a) * dx - math.sin(a) * dy, math.sin(a) * dx + math.cos(a) * dy]
    )
    return np.r_[moved, wrap_angle(pose[2] + dth)]


@pytest.mark.parametrize("method", ["arc", "midpoint"])
def test_scalar_kernel_matches_array_reference_and_the_object_matches_the_function(method: str) -> None:
    rng = np.random.default_rng(13)
    pose0 = np.array([0.4, -1.0, 3.1])  # near +pi: the heading wraps
    cumulative = np.cumsum(rng.integers(-40, 41, (300, 3)), axis=0)
    odo = Odometry(P, pose0, method)  # type: ignore[arg-type]
    odo.update(cumulative[0])
    by_function = odo.pose  # pose0 with its heading wrapped (re-wrapping may round)
    by_array = pose0.copy()
    wrapped = 0
    got = odo.pose
    for prev, cur in itertools.pairwise(cumulative):
        last_heading = got[2]
        got = odo.update(cur)
        wrapped += abs(got[2] - last_heading) > math.pi
        by_function = integrate_odometry(by_function, cur - prev, P, method)  # type: ignore[arg-type]
        by_array = numpy_step_reference(by_array, cur - prev, method)
        assert np.array_equal(got, by_function)  # same kernel, bit for bit
        assert -math.pi <= got[2] < math.pi
        np.testing.assert_allclose(got, by_array, rtol=0, atol=1e-11)
    assert wrapped > 0 and np.array_equal(odo.pose, got)
    # lists and int32 arrays are accepted like int64 arrays (zero increment: only re-wrapping rounding)
    np.testing.assert_allclose(odo.update(list(cumulative[-1])), got, rtol=0, atol=1e-15)
    np.testing.assert_allclose(odo.update(cumulative[-1].astype(np.int32)), got, rtol=0, atol=1e-15)


def test_pose_is_wrapped_on_construction_and_reset_and_bad_method_is_rejected_early() -> None:
    odo = Odometry(P, np.array([0.0, 0.0, 3 * math.pi]))
    assert odo.pose[2] == pytest.approx(-math.pi)
    odo.reset(np.array([1.0, 2.0, -7.0]))
    assert odo.pose[2] == pytest.approx(float(wrap_angle(-7.0)), abs=1e-15)
    with pytest.raises(ValueError, match="shape"):
        odo.reset(np.zeros(2))
    with pytest.raises(ValueError, match="method"):
        Odometry(P, np.zeros(3), "euler")  # type: ignore[arg-type]


GEOM = RobotParams(wheel_radius_m=0.03, center_to_wheel_m=0.12, wheel_drive_angles_deg=(10.0, 250.0, 125.0))


def test_a_non_nominal_geometry_integrates_through_its_own_forward_map() -> None:
    # with 0/240/120 deg the forward map has equal entries (r W^-1 rows [2/3, -1/3, -1/3] and
    # [1, 1, 1] / 3L); with other drive angles every wheel has its own weight
    rows = forward_rows(GEOM)
    assert len({rows[0][1], rows[0][2]}) == 2 and len(set(rows[2])) == 3
    rad = 2 * math.pi / GEOM.encoder_counts_per_rev
    rng = np.random.default_rng(21)
    for method in ("arc", "midpoint"):
        pose = np.array([0.2, -0.1, 1.0])
        odo = Odometry(GEOM, pose, method)  # type: ignore[arg-type]
        counts = np.zeros(3, dtype=np.int64)
        odo.update(counts)
        for _ in range(50):
            step = rng.integers(-40, 41, 3)
            counts = counts + step
            dx, dy, dth = forward_kinematics(step * rad, GEOM)  # the array path, its own W^-1
            h = 0.5 * dth
            k = math.sin(h) / h if method == "arc" else 1.0
            a = pose[2] + h
            ref = np.array(
                [
                    pose[0] + k * (math.cos(a) * dx - math.sin(a) * dy),
                    pose[1] + k * (math.sin(a) * dx + math.cos(a) * dy),
                    float(wrap_angle(pose[2] + dth)),
                ]
            )
            got = integrate_odometry(pose, step, GEOM, method)  # type: ignore[arg-type]
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
            assert np.array_equal(odo.update(counts), got)
            pose = got


def test_headings_are_wrapped_exactly_like_wrap_angle() -> None:
    # one angle wrap in the project: the odometry's scalar one gives wrap_angle's floats, bit for bit
    thetas = np.random.default_rng(8).uniform(-12.0, 12.0, 3000)
    odo = Odometry(P, np.zeros(3))
    for th in thetas.tolist():
        expected = float(wrap_angle(th))
        assert Odometry(P, np.array([0.0, 0.0, th])).pose[2] == expected
        odo.reset(np.array([0.0, 0.0, th]))
        assert odo.pose[2] == expected
        # a zero increment moves nothing and wraps the heading the same way
        assert integrate_odometry(np.array([1.0, 2.0, th]), np.zeros(3, dtype=np.int64), P)[2] == expected


def test_bad_input_errors_name_where() -> None:
    with pytest.raises(
        ValueError,
        match=r"^integrate_odometry: need pose \(3,\) and delta_counts \(3,\), got \(2,\), \(3,\)$",
    ):
        integrate_odometry(np.zeros(2), FORWARD, P)
    with pytest.raises(ValueError, match=r"^integrate_odometry: need pose .* got \(3,\), \(2,\)$"):
        integrate_odometry(np.zeros(3), FORWARD[:2], P)
    with pytest.raises(
        ValueError, match=r"^integrate_odometry: unknown method 'euler' \(use 'arc' or 'midpoint'\)$"
    ):
        integrate_odometry(np.zeros(3), FORWARD, P, "euler")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^Odometry: unknown method 'euler'"):
        Odometry(P, np.zeros(3), "euler")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^Odometry: pose0 must have shape \(3,\), got \(2,\)$"):
        Odometry(P, np.zeros(2))
    odo = Odometry(P, np.zeros(3), "midpoint")
    assert odo.params is P and odo.method == "midpoint"
    with pytest.raises(ValueError, match=r"^Odometry\.reset: pose must have shape \(3,\), got \(4,\)$"):
        odo.reset(np.zeros(4))
    with pytest.raises(ValueError, match=r"^Odometry\.update: counts must have shape \(3,\), got \(2,\)$"):
        odo.update([1, 2])
