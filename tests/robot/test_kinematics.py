"""Wheel-speed maps of the three-wheeled base, their exact inverse, and the thesis' eq. 5 discrepancy."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniant.core.errors import ConfigError
from omniant.robot.kinematics import (
    forward_kinematics,
    forward_rows,
    inverse_kinematics,
    thesis_eq5_matrix,
    wheel_matrix,
    wheel_matrix_for,
)
from omniant.robot.params import RobotParams

P = RobotParams()
finite = st.floats(-2.0, 2.0, allow_nan=False)


def rim_speeds_reference(twist: np.ndarray, angles_deg: tuple[float, ...], big_l: float) -> np.ndarray:
    """Slow, obviously right twin: velocity of each wheel's contact point projected on its drive axis.

    A wheel driving along d = (cos a, sin a) tangentially sits at p = L (sin a, -cos a) (d rotated by
    -90°, scaled by L); the contact point moves at v + omega x p = (vx - omega py, vy + omega px).
    """
    vx, vy, om = twist
    out = []
    for a_deg in angles_deg:
        a = math.radians(a_deg)
        d = (math.cos(a), math.sin(a))
        p = (big_l * math.sin(a), -big_l * math.cos(a))
        vc = (vx - om * p[1], vy + om * p[0])
        out.append(d[0] * vc[0] + d[1] * vc[1])
    return np.array(out)


@given(finite, finite, finite)
def test_inverse_matches_contact_point_reference(vx: float, vy: float, om: float) -> None:
    v = np.array([vx, vy, om])
    ref = rim_speeds_reference(v, P.wheel_drive_angles_deg, P.center_to_wheel_m) / P.wheel_radius_m
    np.testing.assert_allclose(inverse_kinematics(v, P), ref, rtol=1e-12, atol=1e-12)


def test_round_trip_on_random_twists_batch_and_single() -> None:
    rng = np.random.default_rng(7)
    v = rng.uniform(-1.0, 1.0, (500, 3))
    w = inverse_kinematics(v, P)
    assert w.shape == (500, 3)
    np.testing.assert_allclose(forward_kinematics(w, P), v, rtol=0, atol=1e-13)
    np.testing.assert_allclose(inverse_kinematics(forward_kinematics(w, P), P), w, rtol=0, atol=1e-11)
    np.testing.assert_allclose(forward_kinematics(w[3], P), v[3], atol=1e-13)
    # batch and single agree row by row
    np.testing.assert_allclose(inverse_kinematics(v[3], P), w[3], rtol=1e-15, atol=0)


def test_exact_inverse_has_the_derived_rows() -> None:
    r, big_l = P.wheel_radius_m, P.center_to_wheel_m
    fk = forward_kinematics(np.eye(3), P).T  # columns of F: twist per unit wheel speed
    s3 = 1.0 / math.sqrt(3.0)
    k = 1.0 / (3.0 * big_l)
    expected = r * np.array([[2 / 3, -1 / 3, -1 / 3], [0.0, -s3, s3], [k, k, k]])
    np.testing.assert_allclose(fk, expected, atol=1e-15)
    w = wheel_matrix(P)
    np.testing.assert_allclose(w.T @ w, np.diag([1.5, 1.5, 3 * big_l**2]), atol=1e-15)


def test_thesis_eq5_is_off_by_exactly_1_5_on_translation() -> None:
    """Eq. 5 as printed, fed the wheel speeds of twist v, returns [1.5 vx, 1.5 vy, omega]."""
    rng = np.random.default_rng(11)
    m = thesis_eq5_matrix(P)
    for v in rng.uniform(-1.0, 1.0, (50, 3)):
        got = m @ inverse_kinematics(v, P)
        np.testing.assert_allclose(got, [1.5 * v[0], 1.5 * v[1], v[2]], rtol=1e-12, atol=1e-14)
        # ... so it is not the inverse: the round trip fails, ours does not
        assert abs(got[0] - v[0]) > 0.4 * abs(v[0]) - 1e-12
        np.testing.assert_allclose(forward_kinematics(inverse_kinematics(v, P), P), v, atol=1e-13)
    # the translational rows are the transpose of the geometry's: W[:, :2].T * r
    np.testing.assert_allclose(m[:2], P.wheel_radius_m * wheel_matrix(P)[:, :2].T, atol=1e-15)


@pytest.mark.parametrize("i", [0, 1, 2])
def test_translation_along_a_drive_direction_drives_that_wheel_at_full_speed(i: int) -> None:
    a = math.radians(P.wheel_drive_angles_deg[i])
    v = 0.3
    w = inverse_kinematics(np.array([v * math.cos(a), v * math.sin(a), 0.0]), P)
    assert w[i] == pytest.approx(v / P.wheel_radius_m, rel=1e-12)
    others = [j for j in range(3) if j != i]
    np.testing.assert_allclose(w[others], -0.5 * v / P.wheel_radius_m, rtol=1e-12)


def test_pure_rotation_turns_all_wheels_alike() -> None:
    w = inverse_kinematics(np.array([0.0, 0.0, 2.0]), P)
    np.testing.assert_allclose(w, 2.0 * P.center_to_wheel_m / P.wheel_radius_m, rtol=1e-12)


def test_wheel_1_drives_along_robot_x() -> None:
    """Robot frame x is wheel 1's drive direction (thesis figure 1; DESIGN.md)."""
    w = inverse_kinematics(np.array([0.2, 0.0, 0.0]), P)
    assert w[0] > 0 and w[1] < 0 and w[2] < 0
    w = inverse_kinematics(np.array([0.0, 0.2, 0.0]), P)  # +y: wheel 3 (120°) forward, wheel 2 back
    assert w[0] == pytest.approx(0.0, abs=1e-12) and w[2] > 0 > w[1]


@settings(max_examples=60)
@given(
    st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
    st.floats(0.05, 0.5),
    st.floats(0.01, 0.1),
)
def test_general_geometry_round_trip(offsets: tuple[float, float, float], big_l: float, r: float) -> None:
    angles = tuple(a + d for a, d in zip(P.wheel_drive_angles_deg, offsets, strict=True))
    p = dataclasses.replace(P, wheel_drive_angles_deg=angles, center_to_wheel_m=big_l, wheel_radius_m=r)
    rng = np.random.default_rng(3)
    v = rng.uniform(-1.0, 1.0, (20, 3))
    np.testing.assert_allclose(forward_kinematics(inverse_kinematics(v, p), p), v, atol=1e-11)
    ref = np.array([rim_speeds_reference(x, angles, big_l) for x in v]) / r
    np.testing.assert_allclose(inverse_kinematics(v, p), ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(wheel_matrix(p), wheel_matrix_for(angles, big_l))


def test_singular_geometry_and_bad_shapes_are_rejected() -> None:
    with pytest.raises(ConfigError, match=r"RobotParams\.wheel_drive_angles_deg.*singular"):
        dataclasses.replace(P, wheel_drive_angles_deg=(0.0, 0.0, 120.0))  # refused when built
    with pytest.raises(ValueError, match=r"\(3,\) or \(N, 3\)"):
        inverse_kinematics(np.zeros(2), P)
    with pytest.raises(ValueError, match=r"\(3,\) or \(N, 3\)"):
        forward_kinematics(np.zeros((2, 2, 3)), P)


def test_wheel_matrix_returns_a_private_copy() -> None:
    w = wheel_matrix(P)
    w[:] = 0.0
    assert wheel_matrix(P)[0, 0] == 1.0


def test_forward_rows_are_the_forward_map_as_python_floats() -> None:
    geom = dataclasses.replace(P, wheel_drive_angles_deg=(3.0, 241.0, 118.0), center_to_wheel_m=0.12)
    for params in (P, geom):
        rows = forward_rows(params)
        assert all(type(v) is float for row in rows for v in row)
        q = np.random.default_rng(4).uniform(-20, 20, (50, 3))
        by_rows = np.array([[sum(rows[j][i] * qk[i] for i in range(3)) for j in range(3)] for qk in q])
        np.testing.assert_allclose(by_rows, forward_kinematics(q, params), rtol=1e-13, atol=1e-15)
    assert forward_rows(P) != forward_rows(geom)
