"""The controller's configuration and factory: one sensor-set type, the layout from the sensor sections,
and a follower built from every avoidance field it reads."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from omniant.avoidance.params import AvoidanceParams
from omniant.control.factory import ControlConfig, build_controller
from omniant.core.errors import ConfigError
from omniant.core.sensors import SENSOR_SETS, SensorFov, SensorSet
from omniant.robot.sensors import SensorLayout
from omniant.sim.course import load_course
from omniant.trials.config import TrialConfig, control_config, resolve_config, sensor_layout


def test_sensor_sets_say_which_sensors_they_use() -> None:
    table = {s.value: (s.uses_lidar, s.uses_radar) for s in SensorSet}
    assert table == {"lidar": (True, False), "radar": (False, True), "fusion": (True, True)}
    assert SENSOR_SETS == ("lidar", "radar", "fusion")
    assert SensorSet.parse("fusion") is SensorSet.FUSION and SensorSet.FUSION == "fusion"


def test_an_unknown_sensor_set_is_one_config_error_naming_where() -> None:
    expected = r"^--sensors: unknown sensor set 'lidr'; known: lidar, radar, fusion$"
    with pytest.raises(ConfigError, match=expected):
        SensorSet.parse("lidr", "--sensors")
    with pytest.raises(ConfigError, match="unknown sensor set 'sonar'"):
        build_controller(control_config(TrialConfig()), "sonar", np.array([[1.0, 0.0]]), np.zeros(3))


def test_the_default_layout_is_what_the_default_sensor_sections_give() -> None:
    assert sensor_layout(TrialConfig()) == SensorLayout()
    layout = SensorLayout()
    assert math.degrees(layout.lidar.half_angle_rad) == pytest.approx(119.707, abs=1e-3)
    assert layout.fovs("lidar") == (layout.lidar,) and layout.fovs("radar") == (layout.radar,)
    assert layout.fovs("fusion") == (layout.lidar, layout.radar)


def test_the_layout_follows_the_sensor_sections() -> None:
    config = resolve_config(
        load_course("course1"),
        overrides={
            "lidar": {"mount_x_m": 0.05, "rate_hz": 5.0, "usable_range_m": 2.0, "first_step": 128},
            "radar": {"mount_x_m": 0.12, "frame_period_ms": 50.0, "half_fov_deg": 45.0},
        },
    )
    layout = sensor_layout(config)
    assert layout.lidar == SensorFov(0.05, 0.0, 0.0, (725 - 128) * math.pi / 1024, 2.0)
    assert (layout.radar.x, layout.radar.half_angle_rad) == (0.12, pytest.approx(math.radians(45.0)))
    ctl = control_config(config)
    assert ctl.control_period_s("lidar") == ctl.control_period_s("fusion") == pytest.approx(0.2)
    assert ctl.control_period_s("radar") == pytest.approx(0.05)
    c = build_controller(ctl, "fusion", np.array([[3.0, 0.0]]), np.zeros(3))
    np.testing.assert_allclose(c.lidar_mount, [0.05, 0.0, 0.0])
    np.testing.assert_allclose(c.radar_mount, [0.12, 0.0, 0.0])
    assert c.avoidance.fovs == (layout.lidar, layout.radar) and c.period_s == pytest.approx(0.2)


def test_a_bad_layout_is_refused_where_it_is_built() -> None:
    with pytest.raises(ConfigError, match=r"SensorLayout.lidar.half_angle_rad"):
        SensorLayout(lidar=SensorFov(0.0, 0.0, 0.0, 0.0, 4.0))
    with pytest.raises(ConfigError, match=r"SensorLayout.radar_period_s"):
        SensorLayout(radar_period_s=-0.1)


def test_the_follower_is_built_from_the_avoidance_section() -> None:
    """Every follower setting reaches the follower (waypoint_tolerance_m and min_speed_mps were ignored)."""
    avoid = AvoidanceParams(
        waypoint_tolerance_m=0.5, min_speed_mps=0.07, cruise_speed_mps=0.3, slowdown_distance_m=1.0
    )
    base = control_config(TrialConfig())
    ctl = ControlConfig(replace(base.params, avoidance=avoid), base.layout)
    c = build_controller(ctl, "lidar", np.array([[2.0, 0.0]]), np.zeros(3))
    f = c.follower
    got = (f.tolerance_m, f.min_speed_mps, f.cruise_speed_mps, f.slowdown_distance_m)
    assert got == (0.5, 0.07, 0.3, 1.0)
    c.set_waypoints(np.array([[1.0, 1.0]]))
    assert (c.follower.tolerance_m, c.follower.min_speed_mps) == (0.5, 0.07)


def test_the_course_goal_tolerance_is_the_default_and_set_overrides_it() -> None:
    course = load_course("course1")
    assert resolve_config(course).avoidance.waypoint_tolerance_m == course.goal_tolerance_m
    cfg = resolve_config(course, overrides={"avoidance": {"waypoint_tolerance_m": 0.5}})
    assert cfg.avoidance.waypoint_tolerance_m == 0.5
