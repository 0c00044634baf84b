"""The ``navigation.planner`` presets: what each one sets, that the command line still wins, that
``thesis`` is the thesis' controller bit for bit, and what the grid planner buys: out of a U-shaped
trap that holds the reactive controller, and never into an obstacle on seeded random worlds."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.sim.course import Course, load_course
from omniant.sim.worlds import cluttered_worlds
from omniant.trials.config import PRESET_DEFAULTS, control_config, resolve_config
from omniant.trials.metrics import compute_metrics
from omniant.trials.runner import TrialRun, simulate

TRAP = Path(__file__).with_name("trap.yaml")
"""A U open towards the start, the goal behind its bottom: the local minimum of every reactive
planner (the robot is drawn into the U and shuttles inside it)."""


def _trap(tmp_path: Path) -> Course:
    return load_course(TRAP)


def _run(course: Course, planner: str, timeout: float, **extra: dict[str, float]) -> dict[str, object]:
    overrides: dict[str, dict[str, object]] = {
        "navigation": {"planner": planner},
        "loop": {"timeout_s": timeout},
    }
    for section, fields in extra.items():
        overrides.setdefault(section, {}).update(fields)
    config = resolve_config(course, "ideal", overrides)
    trace = simulate(course, config, moving=False, seed=0, sensors="lidar")
    return compute_metrics(trace, config.robot.body_radius_m, np.asarray(course.waypoints)[-1])


def test_each_preset_sets_what_it_says() -> None:
    course = load_course("course1")
    thesis = resolve_config(course, "ideal", {"navigation": {"planner": "thesis"}})
    reactive = resolve_config(course, "ideal", {"navigation": {"planner": "reactive"}})
    new = resolve_config(course, "ideal")
    assert new.navigation.planner == "omniant"  # the package default (issue 10, item 4)
    assert resolve_config(course, "ideal", {"navigation": {"planner": "omniant"}}) == new
    for field, value in PRESET_DEFAULTS["thesis"]["avoidance"].items():
        assert getattr(thesis.avoidance, field) == value != getattr(reactive.avoidance, field)
    assert thesis.clustering == reactive.clustering
    timed = replace(
        reactive.avoidance, ttc_warning_s=3.0, time_horizon_s=1.0, cruise_speed_mps=0.3, flank_angle_deg=30.0,
        covered_only=True, radar_face_motion=True,
    )  # fmt: skip
    assert new.avoidance == timed != reactive.avoidance
    assert new.clustering == replace(reactive.clustering, max_cluster_radius_m=0.01) != reactive.clustering
    rule = {"isolated_jump_m": 0.05, "isolated_jump_per_m": 0.01}
    assert new.detection == replace(reactive.detection, median_beams=5, **rule) != reactive.detection
    assert thesis.detection == reactive.detection
    measured = {"mixed_pixel_prob": 0.3, "edge_error_prob": 0.4, "error_prob": 0.007, "spurious_prob": 0.003}
    assert new.lidar == replace(reactive.lidar, noise_model="measured", **measured) != reactive.lidar
    assert thesis.lidar == reactive.lidar
    assert not thesis.navigation.uses_map and not reactive.navigation.uses_map and new.navigation.uses_map


def test_the_command_line_wins_over_the_preset() -> None:
    config = resolve_config(
        load_course("course1"),
        "ideal",
        {"navigation": {"planner": "thesis"}, "avoidance": {"memory_s": 5.0}},
    )
    assert config.avoidance.memory_s == 5.0 and config.avoidance.coverage_distance_m == 0.0


def test_an_unknown_preset_is_one_clear_error() -> None:
    with pytest.raises(ConfigError) as e:
        resolve_config(load_course("course1"), "ideal", {"navigation": {"planner": "omniantt"}})
    assert "navigation" in e.value.where and "planner" in e.value.where
    assert "did you mean 'omniant'" in e.value.message


def test_only_the_omniant_preset_builds_a_navigator() -> None:
    course = load_course("course1")
    for planner, has in (("thesis", False), ("reactive", False), ("omniant", True)):
        config = resolve_config(course, "ideal", {"navigation": {"planner": planner}})
        run = TrialRun(course, config, moving=False, seed=0, sensors="lidar")
        assert (run.controller.navigator is not None) is has, planner
        assert control_config(config).params.navigation.planner == planner


def test_the_thesis_preset_is_the_thesis_controller_bit_for_bit() -> None:
    """The preset and the three rules switched off by hand give the same trial to the last bit; the
    reactive preset (the rules on) does not, on a goal behind the robot's view."""
    course = load_course("course1")
    by_hand = {
        "navigation": {"planner": "reactive"},
        "avoidance": dict(PRESET_DEFAULTS["thesis"]["avoidance"]),
        "loop": {"timeout_s": 20.0},
    }
    preset = {"navigation": {"planner": "thesis"}, "loop": {"timeout_s": 20.0}}
    a = simulate(course, resolve_config(course, "prototype", by_hand), moving=True, seed=3, sensors="fusion")
    b = simulate(course, resolve_config(course, "prototype", preset), moving=True, seed=3, sensors="fusion")
    assert np.array_equal(a.pose_true, b.pose_true) and np.array_equal(a.cmd_velocity, b.cmd_velocity)
    assert a.mode == b.mode


def test_the_grid_planner_gets_out_of_a_trap_that_holds_the_reactive_controller(tmp_path: Path) -> None:
    course = _trap(tmp_path)
    reactive = _run(course, "reactive", 40.0)
    assert reactive["end_reason"] == "timeout" and not reactive["collided"]
    new = _run(course, "omniant", 40.0)
    assert new["end_reason"] == "goal" and not new["collided"], new
    assert float(new["time_s"]) < 30.0  # straight round the U: about 23 s at 0.2 m/s
    assert float(new["min_distance_m"]) > 0.2


def test_the_trap_needs_the_planner_not_only_the_finer_clusters(tmp_path: Path) -> None:
    """The omniant preset's finer clusters alone (reactive with 0.03 m clusters) stay trapped."""
    course = _trap(tmp_path)
    out = _run(course, "reactive", 40.0, clustering={"max_cluster_radius_m": 0.03})
    assert out["end_reason"] == "timeout"


@pytest.mark.parametrize("world", range(4))
def test_the_omniant_preset_never_collides_on_random_worlds(world: int) -> None:
    """Seeded random cluttered worlds the benchmark does not use (seed 7): whatever the outcome,
    the body never touches an obstacle."""
    course = cluttered_worlds(4, seed=7)[world]
    out = _run(course, "omniant", 45.0)
    assert not out["collided"], out
    assert float(out["min_distance_m"]) > 0.15
