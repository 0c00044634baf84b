"""WaypointFollower: robot-frame direction, speed ramp with a floor, advancing, done."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniant.avoidance.params import AvoidanceParams
from omniant.avoidance.waypoints import WaypointFollower
from omniant.core.errors import ConfigError
from omniant.core.types import rotation


def test_direction_is_expressed_in_the_robot_frame() -> None:
    f = WaypointFollower(np.array([[2.0, 0.0]]), 0.1, 0.2, 0.3)
    # robot at the origin facing +y (world): the waypoint straight ahead in world x is to its right
    v = f.update(np.array([0.0, 0.0, math.pi / 2]))
    np.testing.assert_allclose(v, [0.0, -0.2], atol=1e-15)
    # general pose: rotating the robot-frame velocity back to the world points at the waypoint
    pose = np.array([0.5, -0.7, 2.3])
    v = f.update(pose)
    world = rotation(pose[2]) @ v
    d = np.array([2.0, 0.0]) - pose[:2]
    np.testing.assert_allclose(world, 0.2 * d / np.hypot(*d), atol=1e-15)


def test_speed_ramps_down_towards_the_last_waypoint_with_a_floor() -> None:
    f = WaypointFollower(np.array([[0.0, 0.0]]), 0.01, 0.2, 0.3, min_speed_mps=0.05)
    speed = lambda x: math.hypot(*f.update(np.array([x, 0.0, 0.0])))  # noqa: E731
    assert speed(-1.0) == pytest.approx(0.2)
    assert speed(-0.3) == pytest.approx(0.2)
    assert speed(-0.15) == pytest.approx(0.1)
    assert speed(-0.06) == pytest.approx(0.05)  # ramp 0.04 < floor
    assert speed(-0.02) == pytest.approx(0.05)
    assert not f.done


def test_intermediate_waypoints_are_passed_at_cruise_speed_and_several_can_be_passed_at_once() -> None:
    wps = np.array([[0.5, 0.0], [0.54, 0.0], [1.0, 0.0], [2.0, 0.0]])
    f = WaypointFollower(wps, 0.1, 0.2, 0.3)
    assert f.active_index == 0
    v = f.update(np.array([0.45, 0.0, 0.0]))  # within tolerance of waypoints 0 and 1
    assert f.active_index == 2
    np.testing.assert_allclose(v, [0.2, 0.0])
    v = f.update(np.array([0.8, 0.0, 0.0]))  # 0.2 m from an intermediate waypoint: still cruise
    np.testing.assert_allclose(v, [0.2, 0.0])
    v = f.update(np.array([1.95, 0.0, 0.0]))  # waypoint 2 was never reached: it is not skipped
    assert f.active_index == 2
    np.testing.assert_allclose(v, [-0.2, 0.0])
    f.update(np.array([1.02, 0.0, 0.0]))
    assert f.active_index == 3
    v = f.update(np.array([1.95, 0.0, 0.0]))
    assert f.done and f.active_index == 4
    np.testing.assert_array_equal(v, [0.0, 0.0])
    np.testing.assert_array_equal(f.update(np.array([0.0, 0.0, 0.0])), [0.0, 0.0])  # stays done
    f.reset()
    assert f.active_index == 0 and not f.done


def test_following_a_course_reaches_every_waypoint() -> None:
    p = AvoidanceParams()
    wps = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 1.5]])
    f = WaypointFollower.from_params(wps, p)
    pose = np.array([0.0, 0.0, 0.3])
    visited = []
    for _ in range(400):
        v = f.update(pose)
        if f.done:
            break
        visited.append(f.active_index)
        pose[:2] += 0.1 * (rotation(pose[2]) @ v)
    assert f.done
    assert sorted(set(visited)) == [0, 1, 2]
    assert math.dist(pose[:2], wps[-1]) <= p.waypoint_tolerance_m


def test_no_waypoints_is_done_and_bad_arguments_are_reported() -> None:
    f = WaypointFollower(np.zeros((0, 2)), 0.1, 0.2, 0.3)
    assert f.done
    np.testing.assert_array_equal(f.update(np.zeros(3)), [0.0, 0.0])
    with pytest.raises(ConfigError, match="waypoints"):
        WaypointFollower(np.zeros((3, 3)), 0.1, 0.2, 0.3)
    with pytest.raises(ConfigError, match="tolerance_m"):
        WaypointFollower(np.zeros((1, 2)), 0.0, 0.2, 0.3)
    with pytest.raises(ConfigError, match="slowdown_distance_m"):
        WaypointFollower(np.zeros((1, 2)), 0.1, 0.2, -1.0)
    with pytest.raises(ConfigError, match="cruise_speed_mps"):
        WaypointFollower(np.zeros((1, 2)), 0.1, math.nan, 0.3)


def test_zero_slowdown_distance_means_no_ramp() -> None:
    f = WaypointFollower(np.array([[1.0, 0.0]]), 0.05, 0.2, 0.0)
    assert math.hypot(*f.update(np.array([0.9, 0.0, 0.0]))) == pytest.approx(0.2)


def test_bad_arguments_are_reported_in_full_naming_the_field() -> None:
    cases = [
        (
            (np.zeros((3, 3)), 0.1, 0.2, 0.3),
            "WaypointFollower.waypoints",
            "expected finite (W, 2) points, got shape (3, 3)",
        ),
        (
            (np.array([[0.0, math.inf]]), 0.1, 0.2, 0.3),
            "WaypointFollower.waypoints",
            "expected finite (W, 2) points, got shape (1, 2)",
        ),
        (
            (np.zeros((1, 2)), 0.0, 0.2, 0.3),
            "WaypointFollower.tolerance_m",
            "must be a positive number, got 0.0",
        ),
        (
            (np.zeros((1, 2)), 0.1, -0.2, 0.3),
            "WaypointFollower.cruise_speed_mps",
            "must be a non-negative number, got -0.2",
        ),
        (
            (np.zeros((1, 2)), 0.1, 0.2, math.inf),
            "WaypointFollower.slowdown_distance_m",
            "must be a non-negative number, got inf",
        ),
        (
            (np.zeros((1, 2)), 0.1, 0.2, 0.3, -0.01),
            "WaypointFollower.min_speed_mps",
            "must be a non-negative number, got -0.01",
        ),
    ]
    for args, where, message in cases:
        with pytest.raises(ConfigError) as e:
            WaypointFollower(*args)  # type: ignore[arg-type]
        assert (e.value.where, e.value.message) == (where, message)


def test_zero_speeds_are_allowed_and_the_floor_defaults_to_the_dead_zone_margin() -> None:
    f = WaypointFollower([[1, 0]], 0.1, 0.2, 0.3)  # integer waypoints are points too
    assert f.min_speed_mps == 0.05 and f.waypoints.dtype == np.float64
    still = WaypointFollower(np.array([[1.0, 0.0]]), 0.1, 0.0, 0.3, min_speed_mps=0.0)
    np.testing.assert_array_equal(still.update(np.zeros(3)), [0.0, 0.0])  # cruise 0: no motion, no error
    assert WaypointFollower(np.array([[1.0, 0.0]]), 0.1, 0.2, 0.3, min_speed_mps=0.0).min_speed_mps == 0.0
    # the floor never exceeds the cruise speed
    assert WaypointFollower(np.array([[1.0, 0.0]]), 0.1, 0.04, 0.3).min_speed_mps == 0.04


def test_from_params_takes_every_setting() -> None:
    p = AvoidanceParams(
        waypoint_tolerance_m=0.07, cruise_speed_mps=0.15, slowdown_distance_m=0.4, min_speed_mps=0.03
    )
    f = WaypointFollower.from_params(np.array([[1.0, 0.0]]), p)
    assert (f.tolerance_m, f.cruise_speed_mps, f.slowdown_distance_m, f.min_speed_mps) == (
        0.07,
        0.15,
        0.4,
        0.03,
    )


def test_a_waypoint_exactly_at_the_tolerance_is_reached() -> None:
    f = WaypointFollower(np.array([[0.25, 0.0], [1.0, 0.0]]), 0.25, 0.2, 0.3)  # binary-exact distances
    f.update(np.array([0.0, 0.0, 0.0]))
    assert f.active_index == 1
    f.update(np.array([0.75, 0.0, 0.0]))
    assert f.done
