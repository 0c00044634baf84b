"""``omniant bench-nav``: its files, the presets on the same worlds, --set reaching the config,
bad input refused before anything is written, a dead worker, determinism, the summary's numbers,
goal changes on the way (--goal-changes)."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import pytest

from omniant.cli import main
from omniant.commands.benchnav import (
    DEFAULT_PLANNERS,
    GOAL_CHANGE_KEYS,
    RUN_KEYS,
    failed_runs,
    goal_changes,
    summary_rows,
    summary_table,
)
from omniant.sim.worlds import cluttered_worlds
from omniant.trials.config import PRESET_DEFAULTS

TINY = ["bench-nav", "--worlds", "2", "--timeout", "3", "--jobs", "1"]
"""Two worlds, 3 s per run: a second or so."""


def _bench(out: Path, *extra: str) -> tuple[int, dict[str, Any]]:
    code = main([*TINY, "--out", str(out), *extra])
    return code, json.loads((out / "results.json").read_text(encoding="utf-8"))


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_writes_results_and_summary_with_one_row_per_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "b"
    code, doc = _bench(out, "--seeds", "2")
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["results.json", "summary.md"]  # no staging left
    runs = doc["runs"]
    assert len(runs) == 2 * 2 * 2  # worlds x seeds x presets
    for run in runs:
        assert tuple(run) == RUN_KEYS
        assert run["end_reason"] in ("goal", "goal_unreachable", "collision", "timeout", "stalled")
        assert 0.0 < run["time_s"] <= 3.0 and run["path_length_m"] > 0.0 and run["min_distance_m"] > 0.0
    assert {(r["world"], r["seed"]) for r in runs} == {
        (w, s) for w in ("cluttered-0000", "cluttered-0001") for s in (0, 1)
    }
    assert doc["timeout_s"] == 3.0 and doc["worlds"] == 2 and doc["seeds"] == 2
    assert DEFAULT_PLANNERS == ("thesis", "omniant")
    for name in DEFAULT_PLANNERS:
        assert doc["planners"][name]["config"]["loop"]["timeout_s"] == 3.0  # --timeout reached it
        assert doc["planners"][name]["config"]["navigation"]["planner"] == name
    assert [r["planner"] for r in doc["summary"]] == ["thesis", "omniant"]
    assert all(r["runs"] == 4 for r in doc["summary"])
    summary = (out / "summary.md").read_text(encoding="utf-8")
    table = summary_table(doc["summary"])
    assert table in summary and table in capsys.readouterr().out  # the table, also on stdout
    assert (
        len([ln for ln in table.splitlines() if ln.startswith("| omniant") or ln.startswith("| thesis")]) == 2
    )
    failed = [r for r in runs if not r["success"]]
    assert failed  # 3 s runs: none reaches the goal 10 m away
    listed = summary.split("## Runs that failed", 1)[1].splitlines()
    for r in failed:  # each failed run once, in the runs' order, with how and when it ended
        row = f"| {r['planner']} | {r['world']} | {r['seed']} | {r['end_reason']} | {r['collision'] or '–'} |"
        assert sum(ln.startswith(row) for ln in listed) == 1
    assert failed_runs([{**r, "success": True} for r in runs]) == ""


def test_the_presets_run_on_the_same_worlds_with_their_own_settings(tmp_path: Path) -> None:
    code, doc = _bench(tmp_path / "b")
    assert code == 0
    by = {
        c: [(r["world"], r["seed"]) for r in doc["runs"] if r["planner"] == c] for c in ("omniant", "thesis")
    }
    assert by["omniant"] == by["thesis"] and len(by["omniant"]) == 2
    new, thesis = (doc["planners"][c]["config"] for c in ("omniant", "thesis"))
    assert new["avoidance"]["memory_s"] > 0.0 and new["avoidance"]["coverage_distance_m"] > 0.0
    assert new["clustering"]["max_cluster_radius_m"] == 0.01
    for field, value in PRESET_DEFAULTS["thesis"]["avoidance"].items():
        assert thesis["avoidance"][field] == value
    assert thesis["clustering"]["max_cluster_radius_m"] == 0.10


def test_one_preset_and_the_planner_option_wins_over_set(tmp_path: Path) -> None:
    code, doc = _bench(tmp_path / "b", "--planner", "reactive", "--set", "navigation.planner=omniant")
    assert code == 0
    assert {r["planner"] for r in doc["runs"]} == {"reactive"} and list(doc["planners"]) == ["reactive"]
    assert doc["planners"]["reactive"]["config"]["navigation"]["planner"] == "reactive"


def test_set_reaches_the_config(tmp_path: Path) -> None:
    code, doc = _bench(tmp_path / "b", "--set", "robot.body_radius_m=0.25")
    assert code == 0
    assert doc["set"] == ["robot.body_radius_m=0.25"]
    for name in DEFAULT_PLANNERS:
        assert doc["planners"][name]["config"]["robot"]["body_radius_m"] == 0.25
    _, plain = _bench(tmp_path / "c")
    assert plain["planners"]["omniant"]["config"]["robot"]["body_radius_m"] == 0.15
    # the worlds keep a path for the robot that runs them (cluttered_worlds(..., body_radius_m))
    assert "cluttered_worlds(n, seed=0, body_radius_m=0.25)" in (tmp_path / "b" / "summary.md").read_text()
    assert "cluttered_worlds(n, seed=0))" in (tmp_path / "c" / "summary.md").read_text()


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--worlds", "0"], "--worlds: expected 1 to"),
        (["--seeds", "0"], "--seeds: expected 1 to"),
        (["--timeout", "nan"], "--timeout: expected"),
        (["--jobs", "0"], "--jobs: expected at least 1"),
        (["--set", "avoidance.no_such_field=1"], "no_such_field"),
        (["--set", "robot.body_radius_m"], "expected SECTION.FIELD=VALUE"),
        (["--set", "avoidance.memory_s=-1"], "memory_s"),
        (["--goal-changes", "-1"], "--goal-changes: expected 0 (none) to 10 changes, got -1"),
        (["--goal-changes", "11"], "--goal-changes: expected 0 (none) to 10 changes, got 11"),
        (["--goal-changes", "--scenes", "crowds"], "--goal-changes: for the cluttered worlds only"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], fragment: str
) -> None:
    out = tmp_path / "b"
    assert main([*TINY, "--out", str(out), *extra]) == 2
    assert fragment in _one_line_error(capsys)
    assert not out.exists()


def test_an_existing_file_as_out_exits_2_and_is_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "b"
    out.write_text("not a folder\n")
    assert main([*TINY, "--out", str(out)]) == 2
    assert "exists and is not a folder" in _one_line_error(capsys)
    assert out.read_text() == "not a folder\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]


def test_a_worker_crash_exits_1_and_keeps_the_previous_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import os

    out = tmp_path / "b"
    out.mkdir()
    (out / "results.json").write_text("{}\n")

    def die(*args: object, **kwargs: object) -> None:
        os._exit(3)  # a worker killed mid-run (out of memory, a segfault)

    monkeypatch.setattr("omniant.trials.runner.TrialRun.run", die)  # inherited by the forked workers
    code = main(["bench-nav", "--worlds", "2", "--timeout", "3", "--jobs", "2", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "omniant bench-nav: stopped: a worker process died" in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["results.json"]
    assert (out / "results.json").read_text() == "{}\n"


@pytest.mark.parametrize("extra", [[], ["--goal-changes"]])
def test_same_arguments_same_results_whatever_the_workers(tmp_path: Path, extra: list[str]) -> None:
    assert main([*TINY, "--out", str(tmp_path / "a"), *extra]) == 0
    assert main([*TINY[:-1], "2", "--out", str(tmp_path / "b"), *extra]) == 0  # --jobs 2
    for name in ("results.json", "summary.md"):  # neither holds a wall time
        assert (tmp_path / "a" / name).read_text() == (tmp_path / "b" / name).read_text(), name


def _run(planner: str, success: bool, time_s: float, path: float, reason: str = "goal") -> dict[str, Any]:
    return {
        "planner": planner, "success": success, "end_reason": reason if not success else "goal",
        "collided": reason == "collision", "time_s": time_s, "path_length_m": path,
    }  # fmt: skip


def test_summary_counts_medians_of_successes_and_the_wilson_interval() -> None:
    runs = [
        _run("omniant", True, 50.0, 10.5),
        _run("omniant", True, 60.0, 11.5),
        _run("omniant", True, 70.0, 13.0),
        _run("omniant", False, 100.0, 2.0, "timeout"),
        _run("thesis", False, 20.0, 4.0, "collision"),
        _run("thesis", False, 30.0, 1.0, "stalled"),
        _run("thesis", False, 30.0, 1.0, "goal_unreachable"),
    ]
    current, thesis = summary_rows(runs, ["omniant", "thesis"])
    assert (current["runs"], current["successes"], current["timeouts"], current["collisions"]) == (4, 3, 1, 0)
    assert current["success_rate"] == 0.75
    assert current["median_time_s"] == 60.0 and current["median_path_length_m"] == 11.5  # successes only
    low, high = current["success_ci95"]
    assert low == pytest.approx(0.3006, abs=1e-3) and high == pytest.approx(0.9544, abs=1e-3)  # Wilson, 3/4
    assert (thesis["collisions"], thesis["stalls"], thesis["gave_up"], thesis["successes"]) == (1, 1, 1, 0)
    assert thesis["median_time_s"] is None and thesis["success_ci95"][0] == 0.0
    assert "| thesis | 3 | 0.0 % (0) |" in summary_table([current, thesis])


def test_crowd_scenes_with_the_straight_baseline_and_the_kind_of_each_collision(tmp_path: Path) -> None:
    """Crowd scenes: the baseline drives straight at the goal (at cruise, 0.2 m/s, so its path is as
    long as its time says) and is walked into or walks into someone; the kind of each collision is
    one of the stated ones; the settings are recorded."""
    pytest.importorskip("pyrvo")
    out = tmp_path / "c"
    code = main(["bench-nav", "--scenes", "crowds", "--worlds", "3", "--timeout", "60", "--jobs", "1",
                 "--planner", "straight", "--planner", "thesis", "--walker-speed", "1.2", "1.4",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    doc = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert doc["scenes"] == "crowds" and doc["walker_speed_mps"] == [1.2, 1.4]
    assert doc["planners"]["straight"]["config"]["navigation"]["planner"] == "thesis"
    straight = [r for r in doc["runs"] if r["planner"] == "straight"]
    assert [r["world"] for r in straight] == ["crowd-0000", "crowd-0001", "crowd-0002"]
    for r in straight:
        assert r["path_length_m"] == pytest.approx(0.2 * r["time_s"], rel=0.05, abs=0.05)
    assert sum(r["collided"] for r in straight) >= 2  # fast walkers, no avoidance
    for r in doc["runs"]:
        assert (r["collision"] is None) == (not r["collided"])
        assert r["collision"] in (None, "towards", "unseen", "walked_into", "static")
    rows = {r["planner"]: r for r in doc["summary"]}
    assert sum(rows["straight"]["collisions_by_kind"].values()) == rows["straight"]["collisions"]


def test_reactive_walkers_are_recorded_and_react_to_the_robot(tmp_path: Path) -> None:
    """--walkers reactive: the same scenes, walkers that avoid the robot (the straight robot among
    them comes out differently from the replay: its nearest walker is not where the replay's is);
    recorded in both files; refused (exit 2) on the cluttered worlds."""
    pytest.importorskip("pyrvo")
    common = ["bench-nav", "--scenes", "crowds", "--worlds", "3", "--timeout", "40", "--jobs", "1",
              "--planner", "straight", "--walker-speed", "0.3", "0.5"]  # fmt: skip
    docs = {}
    for walkers in ("replay", "reactive"):
        out = tmp_path / walkers
        assert main([*common, "--walkers", walkers, "--out", str(out)]) == 0
        docs[walkers] = json.loads((out / "results.json").read_text(encoding="utf-8"))
        assert docs[walkers]["walkers"] == walkers
    assert "reacting to the robot" in (tmp_path / "reactive" / "summary.md").read_text(encoding="utf-8")
    assert "reacting" not in (tmp_path / "replay" / "summary.md").read_text(encoding="utf-8")
    replay, reactive = (
        [(r["end_reason"], r["min_distance_m"]) for r in docs[w]["runs"]] for w in ("replay", "reactive")
    )
    assert replay != reactive
    assert main([*TINY, "--walkers", "reactive", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


def test_walker_speeds_out_of_range_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "w"
    assert main([*TINY, "--scenes", "crowds", "--walker-speed", "1.0", "0.5", "--out", str(out)]) == 2
    assert "--walker-speed: expected 0 < MIN <= MAX <= 3 m/s, got 1 0.5" in _one_line_error(capsys)
    assert not out.exists()


def test_goal_changes_are_seeded_one_to_max_in_the_first_part_of_the_run_some_goals_in_obstacles() -> None:
    worlds = cluttered_worlds(10, seed=0)
    drawn = {(i, s): goal_changes(w, i, s, 100.0) for i, w in enumerate(worlds) for s in range(3)}
    again = goal_changes(worlds[4], 4, 1, 100.0)
    assert [(c.t_s, c.waypoints.tolist()) for c in again] == [
        (c.t_s, c.waypoints.tolist()) for c in drawn[4, 1]
    ]
    assert {len(c) for c in drawn.values()} == {1, 2, 3}
    assert len({c[0].t_s for c in drawn.values()}) == len(drawn)  # every world and seed its own
    inside = beyond = 0
    for (i, _), changes in drawn.items():
        times = [c.t_s for c in changes]
        assert times == sorted(times) and 5.0 <= times[0] <= 25.0 and times[-1] <= 45.0
        assert all(2.0 <= b - a <= 10.0 for a, b in itertools.pairwise(times))
        arena = worlds[i].arena
        assert arena is not None
        x0, y0, x1, y1 = arena
        for c in changes:
            assert c.waypoints.shape == (1, 2)
            ((x, y),) = c.waypoints.tolist()
            inside += worlds[i].world().distance_static(c.waypoints)[0] <= 0.0
            beyond += not (x0 <= x <= x1 and y0 <= y <= y1)
    assert inside >= 3 and beyond >= 1  # as random_goal_changes draws them
    assert len(goal_changes(worlds[0], 0, 0, 100.0, max_changes=1)) == 1


def test_goal_changes_are_recorded_followed_and_the_run_judged_on_the_last_goal(tmp_path: Path) -> None:
    """Worlds 0-2, 20 s, 1-3 goal changes: every planner gets the generator's changes, all given;
    the straight robot (no avoidance) follows them to its last goal on world 2, 8.6 m from the
    original one (which it could not reach in 20 s at 0.2 m/s): a success; it hits an obstacle on
    world 1, where omniant, redirected the same way, does not (nor anywhere)."""
    out = tmp_path / "g"
    code = main(["bench-nav", "--worlds", "3", "--timeout", "20", "--goal-changes", "--jobs", "2",
                 "--planner", "straight", "--planner", "omniant", "--out", str(out)])  # fmt: skip
    assert code == 0
    doc = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert doc["goal_changes"] == 3
    assert "1-3 goal changes per run" in (out / "summary.md").read_text(encoding="utf-8")
    worlds = cluttered_worlds(3, seed=0)
    runs = {(r["world"], r["planner"]): r for r in doc["runs"]}
    assert len(runs) == 6
    for (name, _), r in runs.items():
        assert tuple(r) == (*RUN_KEYS, *GOAL_CHANGE_KEYS)
        i = int(name.split("-")[1])
        drawn = goal_changes(worlds[i], i, 0, 20.0)
        assert r["goal_changes"] == [{"t_s": c.t_s, "waypoints": c.waypoints.tolist()} for c in drawn]
        assert r["goal_changes_given"] == len(drawn) and r["goal"] == drawn[-1].waypoints[-1].tolist()
    followed = runs["cluttered-0002", "straight"]
    assert followed["success"] and followed["end_reason"] == "goal" and followed["time_s"] < 20.0
    assert followed["goal_error_m"] <= 0.1 and math.dist(followed["goal"], (10.0, 0.0)) > 8.0
    hit = runs["cluttered-0001", "straight"]
    assert hit["collided"] and hit["collision"] == "static" and hit["end_reason"] == "collision"
    assert not any(r["collided"] for (_, planner), r in runs.items() if planner == "omniant")
    rows = {r["planner"]: r for r in doc["summary"]}
    assert (rows["straight"]["collisions"], rows["omniant"]["collisions"]) == (1, 0)
