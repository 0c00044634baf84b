"""``logs.recorded.recorded_config``: the one resolver of a recording's configuration (replay, compare)."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from omniant.core.config import to_dict
from omniant.core.errors import ConfigError
from omniant.logs import compare, recorded, replay
from omniant.logs.comparison import CompareError
from omniant.logs.replay import ReplayError
from omniant.sim.course import load_course
from omniant.sim.plant import plant_params
from omniant.trials.config import TrialConfig, resolve_config


def _run(config: TrialConfig) -> dict[str, str]:
    return {"course": "course1", "config": json.dumps(to_dict(config))}


def test_the_recorded_configuration_comes_back_whole() -> None:
    resolved = resolve_config(load_course("course1"), "prototype")
    assert resolved != TrialConfig()  # so reading back the defaults would fail
    assert recorded.recorded_config(_run(resolved), "run.mcap", None, error=ReplayError) == resolved


def test_overrides_go_on_top_and_a_swapped_plant_under_them() -> None:
    course = load_course("course1")
    resolved = resolve_config(course, "prototype")
    overrides = {"avoidance": {"safety_margin_m": 0.2}, "plant": {"slip_std": 0.01}}
    got = recorded.recorded_config(
        _run(resolved), "run.mcap", overrides, error=CompareError, plant="ideal",
        plant_overrides=course.plant_overrides,
    )  # fmt: skip
    assert got.avoidance.safety_margin_m == 0.2 != resolved.avoidance.safety_margin_m
    ideal = plant_params("ideal", course.plant_overrides)
    assert got.plant == replace(ideal, slip_std=0.01)  # the user's plant field wins over the swap
    assert ideal != resolved.plant and ideal.slip_std != 0.01
    assert replace(got, plant=resolved.plant, avoidance=resolved.avoidance) == resolved


@pytest.mark.parametrize("error", [ReplayError, CompareError])
def test_a_recorded_configuration_that_is_not_json_is_the_callers_error(error: type[Exception]) -> None:
    with pytest.raises(error, match=r"^run\.mcap: the recorded configuration is not JSON \(") as info:
        recorded.recorded_config({"config": "{not json"}, "run.mcap", None, error=error)  # type: ignore[arg-type]
    assert "\n" not in str(info.value)


def test_a_bad_recorded_field_is_named() -> None:
    with pytest.raises(ConfigError, match=r"run\.mcap: recorded config:.*avoidance"):
        recorded.recorded_config(
            {"config": json.dumps({"avoidance": {"no_such_field": 1}})}, "run.mcap", None, error=ReplayError
        )


def test_replay_and_compare_share_the_one_resolver() -> None:
    """Neither command keeps a copy of its own (the duplication this function replaced)."""
    assert replay.recorded_config is recorded.recorded_config
    assert compare.recorded_config is recorded.recorded_config
