"""SensorLayout: the thesis robot's sensor mounts and fields of view, per sensor set, checked when built."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorFov, SensorSet
from omniant.robot.sensors import SensorLayout

LAYOUT = SensorLayout()


def test_defaults_are_the_urg_04lx_and_the_awr1642boost_as_mounted() -> None:
    # URG-04LX: steps 44..725 of 1024 -> half opening 681 pi / 1024 (119.7 deg), 4 m, at x = 0.08 m
    assert LAYOUT.lidar == SensorFov(0.08, 0.0, 0.0, 681 * math.pi / 1024, 4.0)
    assert math.degrees(LAYOUT.lidar.half_angle_rad) == pytest.approx(119.707, abs=1e-3)
    # AWR1642BOOST: +-60 deg to 2.398 m at x = 0.10 m; both at 10 Hz
    assert LAYOUT.radar == SensorFov(0.10, 0.0, 0.0, math.radians(60.0), 2.398339664)
    assert (LAYOUT.lidar_period_s, LAYOUT.radar_period_s) == (0.1, 0.1)
    np.testing.assert_array_equal(LAYOUT.lidar_mount, [0.08, 0.0, 0.0])
    np.testing.assert_array_equal(LAYOUT.radar_mount, [0.10, 0.0, 0.0])


def test_mounts_are_the_fields_of_view_origins_and_yaws() -> None:
    layout = SensorLayout(
        lidar=SensorFov(0.05, -0.02, 0.1, 2.0, 5.0), radar=SensorFov(-0.1, 0.03, math.pi, 1.0, 3.0)
    )
    assert layout.lidar_mount.tolist() == [0.05, -0.02, 0.1]
    assert layout.radar_mount.tolist() == [-0.1, 0.03, math.pi]


def test_each_sensor_set_sees_through_its_own_sensors_and_waits_for_its_own() -> None:
    layout = SensorLayout(lidar_period_s=0.1, radar_period_s=0.05)
    assert layout.fovs("lidar") == (layout.lidar,)
    assert layout.fovs(SensorSet.RADAR) == (layout.radar,)
    assert layout.fovs("fusion") == (layout.lidar, layout.radar)  # LIDAR first
    assert layout.control_period_s("lidar") == 0.1
    assert layout.control_period_s("fusion") == 0.1  # fusion waits for the LIDAR scan
    assert layout.control_period_s("radar") == 0.05
    with pytest.raises(
        ConfigError, match=r"^sensors: unknown sensor set 'sonar'; known: lidar, radar, fusion$"
    ):
        layout.fovs("sonar")
    with pytest.raises(ConfigError, match="unknown sensor set 'both'"):
        layout.control_period_s("both")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"lidar": SensorFov(math.nan, 0.0, 0.0, 1.0, 1.0)},
            r"^SensorLayout\.lidar: every value must be finite",
        ),
        (
            {"radar": SensorFov(0.0, 0.0, math.inf, 1.0, 1.0)},
            r"^SensorLayout\.radar: every value must be finite",
        ),
        (
            {"radar": SensorFov(0.0, 0.0, 0.0, 1.0, math.inf)},
            r"^SensorLayout\.radar: every value must be finite",
        ),
        (
            {"lidar": SensorFov(0.0, 0.0, 0.0, 0.0, 1.0)},
            r"^SensorLayout\.lidar\.half_angle_rad: must lie in \(0, pi\], got 0\.0$",
        ),
        (
            {"lidar": SensorFov(0.0, 0.0, 0.0, 3.2, 1.0)},
            r"^SensorLayout\.lidar\.half_angle_rad: must lie in \(0, pi\], got 3\.2$",
        ),
        (
            {"radar": SensorFov(0.0, 0.0, 0.0, 1.0, 0.0)},
            r"^SensorLayout\.radar\.range_m: must be positive, got 0\.0$",
        ),
        ({"lidar_period_s": 0.0}, r"^SensorLayout\.lidar_period_s: must be a positive number, got 0\.0$"),
        ({"radar_period_s": math.nan}, r"^SensorLayout\.radar_period_s: must be a positive number, got nan$"),
        ({"radar_period_s": math.inf}, r"^SensorLayout\.radar_period_s: must be a positive number, got inf$"),
    ],
)
def test_a_bad_layout_is_refused_naming_the_field(change: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        dataclasses.replace(LAYOUT, **change)  # type: ignore[arg-type]


def test_the_edges_of_the_accepted_values() -> None:
    full_circle = SensorFov(0.0, 0.0, 0.0, math.pi, 1e-3)  # pi is allowed: a 360 deg sensor
    assert SensorLayout(lidar=full_circle, radar=full_circle, lidar_period_s=1e-3).lidar == full_circle
