"""Trials with the RADAR alone and with LIDAR–RADAR fusion: determinism, outputs, fusion working."""

from __future__ import annotations

import json

import pytest

from omniant.core.sensors import SENSOR_SETS
from omniant.sim.course import load_course
from omniant.trials.metrics import SAFE_DISTANCE_M, TIMING_KEYS
from omniant.trials.trial import run_trial


def test_the_three_sensor_sets_are_offered() -> None:
    assert SENSOR_SETS == ("lidar", "radar", "fusion")


@pytest.mark.parametrize("sensors", ["radar", "fusion"])
@pytest.mark.parametrize("name", ["course1", "course2"])
def test_same_seed_same_trial(name: str, sensors: str) -> None:
    course = load_course(name)
    runs = [
        run_trial(course, sensors=sensors, moving=True, seed=5, plant_preset="prototype").to_json()
        for _ in range(2)
    ]
    for r in runs:
        for key in TIMING_KEYS:
            r.pop(key)
    assert json.dumps(runs[0], sort_keys=True) == json.dumps(runs[1], sort_keys=True)


@pytest.mark.parametrize("name", ["course1", "course2"])
def test_fusion_crosses_the_moving_courses_safely(name: str) -> None:
    course = load_course(name)
    for seed in (0, 1):
        m = run_trial(course, sensors="fusion", moving=True, seed=seed, plant_preset="prototype").metrics
        assert m["success"] and not m["collided"], (name, seed, m)
        assert m["min_distance_m"] >= SAFE_DISTANCE_M, (name, seed, m)


def test_radar_config_is_resolved_and_saved() -> None:
    r = run_trial(
        load_course("course1"), sensors="radar", seed=0, overrides={"radar": {"clutter_rate_per_frame": 0.0}}
    )
    cfg = r.to_json()["config"]
    assert cfg["radar"]["clutter_rate_per_frame"] == 0.0
    assert cfg["radar"]["half_fov_deg"] == 60.0
    assert r.metrics["control_cycles"] > 10
