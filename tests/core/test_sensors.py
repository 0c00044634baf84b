"""SensorSet: the one owner of "which sensors does this set use", and how a name is parsed."""

from __future__ import annotations

import pytest

from omniant.core.errors import ConfigError
from omniant.core.sensors import SENSOR_SETS, SensorFov, SensorSet


def test_which_sensors_each_set_uses() -> None:
    assert [(s.uses_lidar, s.uses_radar) for s in SensorSet] == [(True, False), (False, True), (True, True)]
    assert SENSOR_SETS == ("lidar", "radar", "fusion")  # the trial matrix's order
    assert SensorSet.FUSION == "fusion" and str(SensorSet.RADAR) == "radar"


def test_parse_takes_a_set_or_its_name_and_names_where_a_bad_one_came_from() -> None:
    assert SensorSet.parse("lidar") is SensorSet.LIDAR
    assert SensorSet.parse(SensorSet.FUSION) is SensorSet.FUSION
    with pytest.raises(
        ConfigError, match=r"^sensors: unknown sensor set 'both'; known: lidar, radar, fusion$"
    ):
        SensorSet.parse("both")
    with pytest.raises(ConfigError, match=r"^run.yaml: trial\.sensors: unknown sensor set 3; known: "):
        SensorSet.parse(3, "run.yaml: trial.sensors")
    with pytest.raises(ConfigError, match="unknown sensor set 'LIDAR'"):  # names are lower case
        SensorSet.parse("LIDAR")


def test_a_field_of_view_is_a_plain_frozen_record() -> None:
    f = SensorFov(0.08, 0.0, 0.1, 2.0, 4.0)
    assert (f.x, f.y, f.yaw, f.half_angle_rad, f.range_m) == (0.08, 0.0, 0.1, 2.0, 4.0)
    with pytest.raises(AttributeError):
        f.x = 1.0  # type: ignore[misc]
