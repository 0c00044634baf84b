"""Where the navigation preset comes from: a course's ``navigation:`` section under the parameter
file and ``--set`` (field by field), its errors named as the course's keys with their lines, and a
recorded configuration whose preset a replay changes (``override_recorded``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from omniant.core.errors import ConfigError
from omniant.sim.course import Course, load_course, parse_course
from omniant.trials.config import PRESET_DEFAULTS, TrialConfig, override_recorded, resolve_config

SHORT = "format: 1\nstart: {x: 0, y: 0}\nwaypoints: [[0.5, 0]]\n"
"""A course the robot finishes in a few cycles: the command tests run it."""


def _course(tmp_path: Path, navigation: str) -> Path:
    path = tmp_path / "nav.yaml"
    path.write_text(SHORT + navigation)
    return path


def _parsed(navigation: str) -> Course:
    return parse_course(SHORT + navigation, source="nav.yaml")


def _has_preset(config: TrialConfig, planner: str) -> bool:
    """Every field ``planner``'s preset sets holds the preset's value."""
    preset = PRESET_DEFAULTS[planner]  # type: ignore[index]
    return all(getattr(getattr(config, s), n) == v for s, fields in preset.items() for n, v in fields.items())


def test_a_course_chooses_the_preset_and_its_defaults_follow() -> None:
    config = resolve_config(_parsed("navigation: {planner: thesis}\n"))
    assert config.navigation.planner == "thesis" and _has_preset(config, "thesis")
    for name, value in PRESET_DEFAULTS["thesis"]["avoidance"].items():
        assert value != getattr(TrialConfig().avoidance, name)
    assert resolve_config(_parsed("")).navigation.planner == TrialConfig().navigation.planner


def test_the_parameter_file_and_set_win_over_the_course_field_by_field() -> None:
    course = _parsed("navigation: {planner: thesis, cell_m: 0.1, size_m: 20.0}\n")
    config = resolve_config(course, "ideal", {"navigation": {"planner": "omniant", "size_m": 30.0}})
    assert config.navigation.planner == "omniant" and _has_preset(config, "omniant")
    assert config.navigation.cell_m == 0.1 and config.navigation.size_m == 30.0  # course, then --set
    kept = resolve_config(course, "ideal", {"avoidance": {"memory_s": 5.0}})
    assert kept.navigation.planner == "thesis" and kept.avoidance.memory_s == 5.0


@pytest.mark.parametrize(
    ("navigation", "where", "message"),
    [
        ("navigation: {plannr: thesis}\n", "nav.yaml: navigation.plannr", "did you mean 'planner'"),
        ("navigation:\n  planner: fast\n", "nav.yaml: navigation.planner", "'fast'"),
        ("navigation: {cell_m: -1.0}\n", "nav.yaml: navigation.cell_m", "below the minimum"),
    ],
)
def test_a_bad_navigation_key_names_the_course_file_key_and_line(
    navigation: str, where: str, message: str
) -> None:
    course = _parsed(navigation)
    with pytest.raises(ConfigError) as e:
        resolve_config(course)
    assert e.value.where == where and message in e.value.message
    assert e.value.message.endswith(f"(line {SHORT.count(chr(10)) + navigation.count(chr(10))})")


def test_a_navigation_section_that_is_not_a_mapping_is_a_course_error() -> None:
    with pytest.raises(ConfigError) as e:
        _parsed("navigation: thesis\n")
    assert e.value.where == "nav.yaml: navigation" and "expected a mapping" in e.value.message


def test_a_replay_that_changes_the_preset_swaps_the_preset_defaults() -> None:
    course = load_course("course1")
    reactive = resolve_config(course, "ideal", {"navigation": {"planner": "reactive"}})
    thesis = resolve_config(course, "ideal", {"navigation": {"planner": "thesis"}})
    omniant = resolve_config(course, "ideal", {"navigation": {"planner": "omniant"}})
    assert override_recorded(reactive, {"navigation": {"planner": "thesis"}}) == thesis
    assert override_recorded(thesis, {"navigation": {"planner": "omniant"}}) == omniant
    assert override_recorded(omniant, {"navigation": {"planner": "reactive"}}) == reactive
    assert override_recorded(reactive, {"navigation": {"planner": "reactive"}}) == reactive
    assert override_recorded(reactive, None) == reactive
    # a field the recording had at a value of its own keeps it; --set still wins over the swap
    mine = resolve_config(
        course, "ideal", {"navigation": {"planner": "reactive"}, "avoidance": {"memory_s": 5.0}}
    )
    swapped = override_recorded(mine, {"navigation": {"planner": "thesis"}})
    assert swapped.avoidance.memory_s == 5.0 and swapped.avoidance.coverage_distance_m == 0.0
    forced = override_recorded(
        reactive, {"navigation": {"planner": "thesis"}, "avoidance": {"memory_s": 2.0}}
    )
    assert forced.avoidance.memory_s == 2.0
    with pytest.raises(ConfigError) as e:
        override_recorded(reactive, {"navigation": {"planner": "omniantt"}})
    assert "did you mean 'omniant'" in e.value.message


def test_the_courses_doc_example_chooses_its_preset() -> None:
    docs = Path(__file__).resolve().parents[2] / "docs" / "courses.md"
    example = re.findall(r"```yaml\n(.*?)```", docs.read_text(encoding="utf-8"), flags=re.S)[0]
    config = resolve_config(parse_course(example, "example.yaml"))
    assert config.navigation.planner == "thesis" and _has_preset(config, "thesis")
