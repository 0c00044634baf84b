"""The RADAR alone faces the way it goes (``avoidance.radar_face_motion``): in the controller's
cycle the heading reference turns to the commanded velocity's direction, for the RADAR alone only;
off, or with the LIDAR, the heading holds. And ``avoidance.covered_only`` (on in the ``omniant``
preset) reaches the avoidance with every sensor set."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniant.control.factory import build_controller
from omniant.core.types import Clusters
from omniant.trials.config import TrialConfig, control_config, with_preset


def _controller(sensors: str, **avoidance: bool):  # type: ignore[no-untyped-def]
    config = with_preset(TrialConfig(), {"navigation": {"planner": "omniant"}, "avoidance": avoidance})
    return build_controller(control_config(config), sensors, np.array([[1.0, 0.6]]), np.zeros(3))


@pytest.mark.parametrize("sensors", ["radar", "lidar", "fusion"])
def test_the_radar_alone_turns_to_face_its_motion_and_the_others_hold_their_heading(sensors: str) -> None:
    ctl = _controller(sensors, radar_face_motion=True)
    out = ctl.plan(np.zeros(3), Clusters())
    v = out.decision.velocity
    assert out.decision.mode == "clear"
    assert 10.0 < math.degrees(math.atan2(v[1], v[0])) < 40.0  # the goal at 31°, the plan's way
    if sensors == "radar":
        assert float(ctl._theta_ref) == pytest.approx(math.atan2(float(v[1]), float(v[0])), abs=1e-12)
        assert out.twist[2] > 0.0  # turning left, towards the goal
    else:
        assert float(ctl._theta_ref) == 0.0 and out.twist[2] == 0.0
    off = _controller(sensors, radar_face_motion=False)  # (the omniant preset turns it on)
    off.plan(np.zeros(3), Clusters())
    assert float(off._theta_ref) == 0.0
    preset = _controller(sensors)
    preset.plan(np.zeros(3), Clusters())
    assert (float(preset._theta_ref) != 0.0) is (sensors == "radar")


@pytest.mark.parametrize("sensors", ["radar", "lidar", "fusion"])
def test_covered_only_reaches_the_avoidance_with_every_sensor_set(sensors: str) -> None:
    assert _controller(sensors).avoidance.covered_only is True  # the omniant preset's
    assert _controller(sensors, covered_only=False).avoidance.covered_only is False
