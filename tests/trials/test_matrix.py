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


def test_trials_command_writes_every_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m"
    code = main(["trials", "--seeds", "1", "--sensors", "lidar", "--jobs", "1", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.out + captured.err
    assert "[4/4]" in captured.err  # progress
    rows = json.loads((out / "results.json").read_text())
    assert len(rows) == 4 and all(r["plant"] == "prototype" for r in rows)
    assert all("config" in r and r["config"]["plant"]["random_encoder_phase"] for r in rows)
    with (out / "results.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == 4 and {"success", "min_distance_m", "nominal_gap_m", "seed"} <= set(table[0])
    summary = (out / "summary.md").read_text()
    assert summary.count("| lidar |") == 4
    page = (out / "index.html").read_text()
    for cell in ("course1-static-lidar", "course2-moving-lidar"):
        assert (out / "figures" / f"{cell}.png").stat().st_size > 20_000
        assert f'src="figures/{cell}.png"' in page


def test_trials_rejects_zero_seeds(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["trials", "--seeds", "0", "--out", str(tmp_path)]) == 2
    assert "--seeds" in capsys.readouterr().err


# ------------------------------------------------------------------- exit codes and whole outputs


def _fake_job(job: Any) -> dict[str, Any]:
    """A row as ``_run_job`` returns it, without simulating: seed 1 of every cell fails."""
    row = _row(job.cell.name, job.seed, job.seed != 1, 0.3 if job.seed != 1 else 0.1, 1.0)
    return {**row, "end_reason": "goal" if job.seed != 1 else "collision", "sensors": job.cell.sensors}


def test_a_finished_matrix_exits_0_though_trials_failed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("omniant.trials.matrix._run_job", _fake_job)
    out = tmp_path / "m"
    code = main(["trials", "--seeds", "2", "--sensors", "lidar", "--jobs", "1", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "8 trials (4 cells x 2 seeds)" in captured.out
    assert "4 reached the waypoint, 4 failed" in captured.out
    assert "FAIL (collision)" in captured.err  # the progress line of each failed trial
    assert (out / "summary.md").read_text().count("| 50% |") >= 4  # the failures are in the table
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []  # no staging folder left


def test_a_worker_crash_exits_1_and_keeps_the_previous_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import os

    out = tmp_path / "m"
    out.mkdir()
    (out / "results.json").write_text("[]\n")

    def die(*args: object, **kwargs: object) -> None:
        os._exit(3)  # a worker killed mid-trial (out of memory, a segfault)

    monkeypatch.setattr("omniant.trials.matrix.run_trial", die)  # inherited by the forked workers
    code = main(["trials", "--seeds", "1", "--sensors", "lidar", "--jobs", "2", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "omniant trials: stopped: a worker process died" in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["results.json"]
    assert (out / "results.json").read_text() == "[]\n"


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--seeds", "10001"], "--seeds: expected 1 to 10000 seeds per cell, got 10001"),
        (["--jobs", "0"], "--jobs: expected at least 1, got 0"),
        (["--out", "FILE"], "exists and is not a folder"),
    ],
)
def test_bad_trials_input_is_exit_2_before_any_trial(
    argv: list[str], fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    def refuse(job: Any) -> None:
        raise AssertionError("a trial was started")

    monkeypatch.setattr("omniant.trials.matrix._run_job", refuse)
    (tmp_path / "FILE").write_text("x")
    argv = [str(tmp_path / a) if a == "FILE" else a for a in argv]
    assert main(["trials", "--out", str(tmp_path / "m"), *argv]) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1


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
