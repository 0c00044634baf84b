"""The trial matrix: cells, worker-independence, and every output file."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

from omniant.cli import main
from omniant.trials.matrix import cells, run_matrix
from omniant.trials.metrics import TIMING_KEYS
from omniant.trials.report import summarise, summary_markdown


def _strip(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in TIMING_KEYS} for r in rows]


def test_cells_cover_courses_obstacle_sets_and_sensors_in_order() -> None:
    cs = cells(["lidar"])
    assert [c.name for c in cs] == [
        "course1-static-lidar",
        "course1-moving-lidar",
        "course2-static-lidar",
        "course2-moving-lidar",
    ]


def test_rows_do_not_depend_on_the_number_of_workers() -> None:
    cs = cells(["lidar"], courses=["course1"])
    serial = run_matrix(cs, 2, jobs=1)
    parallel = run_matrix(cs, 2, jobs=2)
    assert [(r["cell"], r["seed"]) for r in serial] == [
        ("course1-static-lidar", 0),
        ("course1-static-lidar", 1),
        ("course1-moving-lidar", 0),
        ("course1-moving-lidar", 1),
    ]
    assert json.dumps(_strip(serial), sort_keys=True) == json.dumps(_strip(parallel), sort_keys=True)


def _row(cell: str, seed: int, success: bool, d: float, smooth: float) -> dict[str, Any]:
    return {
        "cell": cell, "course": "course1", "moving": False, "sensors": "lidar", "seed": seed,
        "success": success, "collided": not success, "min_distance_m": d,
        "safe_distance_violations": int(d < 0.2), "smoothness": smooth, "final_odometry_error_m": 0.05,
        "nominal_gap_m": 0.01, "time_s": 20.0,
    }  # fmt: skip


def test_summary_rates_means_and_spread() -> None:
    rows = [_row("a", 0, True, 0.3, 1.0), _row("a", 1, False, 0.1, 3.0), _row("b", 0, True, 0.25, 2.0)]
    s = summarise(rows)
    assert [x["cell"] for x in s] == ["a", "b"]
    a = s[0]
    assert a["seeds"] == 2 and a["success_rate"] == 0.5 and a["collision_rate"] == 0.5
    assert a["safe_rate"] == 0.5 and a["min_distance_min_m"] == 0.1
    assert a["smoothness_mean"] == pytest.approx(2.0) and a["smoothness_std"] == pytest.approx(1.0)
    md = summary_markdown(s, "prototype")
    assert "| course1 | static | lidar | 2 | 50% | 50% | 50% | 0.200 ± 0.100 (0.100)" in md


SHORT = ["--set", "loop.timeout_s=1.0", "--quiet"]
"""Trials of 1 s of simulated time: every one ends at its timeout (a known outcome, and fast)."""


def test_trials_is_a_preset_campaign_that_exits_0_though_every_trial_failed_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "m"
    argv = ["trials", "--seeds", "1", "--sensors", "lidar", "--jobs", "1", "--out", str(out), *SHORT]
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.out + captured.err
    assert "trials thesis-matrix: 4 trials: ran 4 in" in captured.out
    assert "0 reached the goal, 4 failed (navigation preset thesis)" in captured.out
    doc = json.loads((out / "results.json").read_text())
    rows = doc["rows"]
    assert [r["cell"] for r in rows] == [
        "course1 static lidar prototype thesis",
        "course1 moving lidar prototype thesis",
        "course2 static lidar prototype thesis",
        "course2 moving lidar prototype thesis",
    ]
    assert all(
        r["plant"] == "prototype" and r["end_reason"] == "timeout" and r["time_s"] == 1.0 for r in rows
    )
    config = doc["configs"][rows[0]["config_sha256"]]
    assert config["plant"]["random_encoder_phase"] and config["navigation"]["planner"] == "thesis"
    assert config["loop"]["timeout_s"] == 1.0  # --set reached the trials
    with (out / "results.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == 4 and {"success", "min_distance_m", "nominal_gap_m", "seed"} <= set(table[0])
    assert (out / "summary.md").read_text().count(" lidar prototype thesis |") == 4
    page = (out / "report.html").read_text()
    assert "course2 moving lidar prototype thesis" in page and (out / "campaign.sqlite").is_file()
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []  # no staging folder left
    assert main(argv) == 0
    assert "4 trials: ran 0 in" in capsys.readouterr().out  # the same command resumes: nothing to run


def test_trials_takes_course_files_and_skips_figures_and_twins(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from omniant.sim.course import load_course

    mine = tmp_path / "mine.yaml"
    mine.write_text(Path(load_course("course1").source).read_text().replace("name: course1", "name: mine"))
    out = tmp_path / "m"
    argv = ["trials", "--course", str(mine), "--sensors", "radar", "--jobs", "1", "--out", str(out), *SHORT]
    assert main([*argv, "--no-figures", "--no-twin"]) == 0, capsys.readouterr().err
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert [r["cell"] for r in rows] == [
        "mine static radar prototype thesis",
        "mine moving radar prototype thesis",
    ]
    assert all(r["nominal_gap_m"] is None and r["nominal_success"] is None for r in rows)  # no twin
    assert not list((out / "report").glob("trial-*.png"))  # no trial figure
    assert main(argv) == 0  # with the twin: other trials (their keys say so), figures drawn
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert all(r["nominal_gap_m"] is not None for r in rows) and list((out / "report").glob("trial-*.png"))


def test_a_worker_crash_exits_1_and_keeps_the_previous_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import os

    out = tmp_path / "m"
    out.mkdir()
    (out / "results.json").write_text("[]\n")

    def die(*args: object, **kwargs: object) -> None:
        os._exit(3)  # a worker killed mid-trial (out of memory, a segfault)

    monkeypatch.setattr("omniant.trials.trial.run_trial", die)  # inherited by the forked workers
    code = main(["trials", "--seeds", "1", "--sensors", "lidar", "--jobs", "2", "--out", str(out), *SHORT])
    err = capsys.readouterr().err
    assert code == 1
    assert "omniant trials: stopped: a worker process died" in err and "Traceback" not in err
    assert "the same command goes on from there" in err
    assert (out / "results.json").read_text() == "[]\n"


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--seeds", "10001"], "--seeds: expected 1 to 10000 seeds per cell, got 10001"),
        (["--seeds", "0"], "--seeds: expected 1 to 10000 seeds per cell, got 0"),
        (["--jobs", "0"], "--jobs: expected at least 1, got 0"),
        (["--out", "FILE"], "exists and is not a folder"),
        (["--course", "course3"], "--course course3: unknown course 'course3'"),
        (["--course", "course1", "course1"], "--course course1: course 'course1' is already in the list"),
        (["--set", "loop.timeout=3"], "unknown parameter 'timeout'"),
    ],
)
def test_bad_trials_input_is_exit_2_before_any_trial(
    argv: list[str], fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("a trial was started")

    monkeypatch.setattr("omniant.trials.trial.run_trial", refuse)
    (tmp_path / "FILE").write_text("x")
    argv = [str(tmp_path / a) if a == "FILE" else a for a in argv]
    assert main(["trials", "--out", str(tmp_path / "m"), *argv]) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m").exists()  # nothing written


def test_results_are_strict_json_and_csv_with_nothing_to_be_near(tmp_path: Path) -> None:
    import math

    from omniant.trials.report import write_rows

    rows = [{**_row("a", 0, True, math.inf, 0.0), "min_clearance_m": math.inf, "nominal_gap_m": math.nan}]
    csv_path, json_path = write_rows(rows, tmp_path)

    def refuse(name: str) -> None:
        raise ValueError(f"{name} is not JSON")

    back = json.loads(json_path.read_text(), parse_constant=refuse)
    assert back[0]["min_distance_m"] is None and back[0]["nominal_gap_m"] is None
    assert back[0]["smoothness"] == 0.0 and back[0]["success"] is True
    with csv_path.open() as f:
        (line,) = list(csv.DictReader(f))
    assert line["min_distance_m"] == "" and line["min_clearance_m"] == "" and line["time_s"] == "20.0"
