"""Campaigns with faults, without figures, without the nominal twin (issue 12 items 7 and 8): the plan,
the keys, the rows, the Faults tables, the store's migration."""

from __future__ import annotations

import json
import sqlite3
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from omniant.cli import main
from omniant.core.errors import ConfigError
from omniant.sim.course import load_course
from omniant.sim.params import PlantParams
from omniant.trials.campaign import plan_campaign, run_campaign
from omniant.trials.config import resolve_config
from omniant.trials.executors import LocalExecutor
from omniant.trials.faults import parse_fault
from omniant.trials.runner import simulate
from omniant.trials.spec import parse_spec
from omniant.trials.store import DB_NAME, SCHEMA_VERSION, CampaignStore
from omniant.trials.trial import run_trial

BASE = """\
format: 1
name: faulty
courses: [course1]
sensors: [lidar, radar, fusion]
plants: [ideal]
planners: [thesis]
set: {loop.timeout_s: 4}
seeds: 2
"""
FAULTS = """\
faults:
  - none
  - {kind: silent, sensor: lidar, at_s: 1, for_s: 1.0}
  - {kind: late, sensor: radar, at_s: [1, 2], for_s: 1.0, delay_s: 0.5}
  - {kind: stall, wheel: 2, at_s: 1, for_s: 1.0}
"""


def test_faults_cross_the_sensor_sets_that_use_their_sensor_and_leave_fault_free_keys_alone() -> None:
    plain = plan_campaign(parse_spec(BASE, source="s.yaml"))
    plan = plan_campaign(parse_spec(BASE + FAULTS, source="s.yaml"))
    cells = list(dict.fromkeys(t.cell for t in plan))
    assert cells == [
        "course1 static lidar ideal thesis",
        "course1 static radar ideal thesis",
        "course1 static fusion ideal thesis",
        "course1 static lidar ideal thesis fault: lidar silent 1 s at 1 s",
        "course1 static fusion ideal thesis fault: lidar silent 1 s at 1 s",
        "course1 static radar ideal thesis fault: radar late +0.5 s 1 s at 1-2 s",
        "course1 static fusion ideal thesis fault: radar late +0.5 s 1 s at 1-2 s",
        "course1 static lidar ideal thesis fault: wheel 2 stall 1 s at 1 s",
        "course1 static radar ideal thesis fault: wheel 2 stall 1 s at 1 s",
        "course1 static fusion ideal thesis fault: wheel 2 stall 1 s at 1 s",
    ]
    assert [t.key for t in plan[:6]] == [t.key for t in plain]  # no fault: the keys of before
    assert len({t.key for t in plan}) == len(plan) == 20
    longer = FAULTS.replace("for_s: 1.0}\n  - {kind: late", "for_s: 1.5}\n  - {kind: late")
    other = plan_campaign(parse_spec(BASE + longer, source="s.yaml"))
    assert plan[6].key != other[6].key and plan[10].key == other[10].key  # a fault's field is in its key


@pytest.mark.parametrize(
    ("entry", "error"),
    [
        ("{kind: silnt, sensor: lidar, at_s: 1}", "s.yaml: faults[1].kind: unknown fault kind 'silnt'"),
        ("{kind: stall, wheel: 0, at_s: 1}", "s.yaml: faults[1].wheel: expected 1, 2 or 3"),
        ("none", "s.yaml: faults[1]: 'none' is already in the list (faults[0])"),
    ],
)
def test_a_bad_fault_in_a_spec_names_the_file_the_field_and_its_line(entry: str, error: str) -> None:
    with pytest.raises(ConfigError) as e:
        parse_spec(BASE + f"faults:\n  - none\n  - {entry}\n", source="s.yaml")
    assert error in str(e.value) and "(line 11)" in str(e.value)


def test_figures_and_twin_must_be_booleans() -> None:
    for key in ("figures", "twin"):
        with pytest.raises(ConfigError, match=f"{key}: expected true or false, got 'no'"):
            parse_spec(BASE + f"{key}: 'no'\n", source="s.yaml")


def test_a_faulty_campaign_stores_and_reports_its_stops(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec_file = tmp_path / "s.yaml"
    spec_file.write_text(BASE.replace("[lidar, radar, fusion]", "[lidar]").replace("seeds: 2", "seeds: 1")
                         + "faults:\n  - none\n  - {kind: silent, sensor: lidar, at_s: 1, for_s: 1.0}\n"
                         "figures: false\n")  # fmt: skip
    out = tmp_path / "out"
    assert main(["campaign", str(spec_file), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    capsys.readouterr()
    rows = json.loads((out / "results.json").read_text())["rows"]
    clean, faulty = rows
    assert (clean["fault"], clean["protective_stops"], clean["stop_cycles"], clean["recovered"]) == (
        None,
        0,
        0,
        None,
    )
    assert faulty["fault"] == "lidar silent 1 s at 1 s" and faulty["protective_stops"] == 1
    assert faulty["fault_start_s"] == 1.0 and 0.19 < faulty["time_to_stop_s"] < 0.31
    assert faulty["recovered"] is False  # a 4 s trial never reaches the goal
    summary = (out / "summary.md").read_text()
    assert "## Faults" in summary and "| lidar silent 1 s at 1 s | 1 | 0/1 " in summary
    page = (out / "report.html").read_text()
    assert '<section id="faults">' in page and "lidar silent 1 s at 1 s" in page
    assert not list((out / "report").glob("trial-*.png"))  # figures: false


def test_the_ideal_plants_twin_is_the_trial_itself_bit_for_bit() -> None:
    """What skipping it relies on: the nominal run of an ideal-plant trial is the same simulation. The
    equivalence breaks as it should on the prototype plant."""
    course = load_course("course1")
    layers = {"navigation": {"planner": "thesis"}, "loop": {"timeout_s": 6.0}}
    for sensors, moving in (("lidar", False), ("fusion", True)):
        config = resolve_config(course, "ideal", layers)
        trace = simulate(course, config, moving=moving, seed=4, sensors=sensors)
        twin = simulate(course, replace(config, plant=PlantParams()), moving=moving, seed=4, sensors=sensors)
        for name in ("t", "pose_true", "pose_est", "cmd_velocity", "phys_pose", "phys_distance"):
            assert np.array_equal(getattr(trace, name), getattr(twin, name)), name
        result = run_trial(
            course, sensors=sensors, moving=moving, seed=4, plant_preset="ideal", overrides=layers
        )
        doc = result.to_json()
        assert result.nominal is result.trace and doc["nominal_gap_m"] == 0.0
        assert doc["nominal_success"] == (twin.end_reason == "goal")
    proto = run_trial(course, sensors="lidar", seed=4, plant_preset="prototype", overrides=layers)
    assert proto.nominal is not None and proto.to_json()["nominal_gap_m"] > 0.0


def test_without_the_twin_the_nominal_metrics_are_empty_and_the_keys_say_so() -> None:
    course = load_course("course1")
    layers = {"navigation": {"planner": "thesis"}, "loop": {"timeout_s": 2.0}}
    doc = run_trial(course, seed=1, plant_preset="prototype", overrides=layers, twin=False).to_json()
    assert doc["nominal_success"] is None and doc["nominal_gap_m"] is None
    proto = BASE.replace("[ideal]", "[prototype]")
    keys = {twin: [t.key for t in plan_campaign(parse_spec(proto + f"twin: {twin}\n", source="s"))]
            for twin in ("true", "false")}  # fmt: skip
    assert not set(keys["true"]) & set(keys["false"])
    ideal = {twin: [t.key for t in plan_campaign(parse_spec(BASE + f"twin: {twin}\n", source="s"))]
             for twin in ("true", "false")}  # fmt: skip
    assert ideal["true"] == ideal["false"]  # the ideal plant's twin never runs: the same trials


def test_a_schema_1_database_gains_the_new_columns(tmp_path: Path) -> None:
    path = tmp_path / DB_NAME
    with CampaignStore(path):
        pass
    with sqlite3.connect(path) as db:  # as schema 1 made it
        for column in (
            "fault",
            "protective_stops",
            "stop_cycles",
            "fault_start_s",
            "time_to_stop_s",
            "recovered",
        ):
            db.execute(f"ALTER TABLE trials DROP COLUMN {column}")
        db.execute("UPDATE meta SET value = '1' WHERE key = 'schema_version'")
    spec = parse_spec(BASE.replace("[lidar, radar, fusion]", "[lidar]").replace("seeds: 2", "seeds: 1")
                      .replace("loop.timeout_s: 4", "loop.timeout_s: 0.5"), source="s")  # fmt: skip
    run = run_campaign(spec, tmp_path, LocalExecutor(1))
    assert run.ran == 1 and run.rows[0]["protective_stops"] == 0
    with sqlite3.connect(path) as db:
        assert db.execute("SELECT value FROM meta").fetchone() == (str(SCHEMA_VERSION),)


def test_parse_fault_round_trips_through_the_label() -> None:
    f = parse_fault({"kind": "drop", "sensor": "radar", "at_s": [0, 3], "for_s": 2, "prob": 0.25}, "x")
    assert f is not None and f.label == "radar drop p=0.25 2 s at 0-3 s"
