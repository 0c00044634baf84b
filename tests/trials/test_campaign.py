"""``omniant campaign``: the spec and its checks, the trial keys, the store, resume after ``kill -9``."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from omniant.cli import main
from omniant.core.errors import ConfigError
from omniant.sim.course import load_course
from omniant.trials.campaign import (
    _locked,
    config_digest,
    course_digest,
    plan_campaign,
    run_campaign,
    run_planned_trial,
    trial_key,
)
from omniant.trials.executors import LocalExecutor, executor_for
from omniant.trials.metrics import TIMING_KEYS
from omniant.trials.spec import load_spec, parse_spec
from omniant.trials.store import DB_NAME, IDENTITY, METRICS, CampaignStore, DuplicateTrialError

TINY = """\
format: 1
name: tiny
courses: [course1]
sensors: [lidar, radar]
plants: [ideal]
planners: [thesis]
set: {loop.timeout_s: 1.5}
seeds: 4
"""
"""8 trials of 1.5 s simulated time (about 0.1-0.3 s each on this machine)."""


def _spec_file(tmp_path: Path, text: str = TINY, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _spec(text: str, base: Path | None = None) -> Any:
    return parse_spec(text, source="s.yaml", base=base)


def _strip(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if k not in TIMING_KEYS}


def _db_rows(out: Path) -> list[tuple[str, ...]]:
    with sqlite3.connect(f"file:{out / DB_NAME}?mode=ro", uri=True) as db:
        return list(db.execute("SELECT key FROM trials"))


# ----------------------------------------------------------------------------------- resume after kill -9


def _session(sid: int) -> list[str]:
    """The live (not zombie) processes of session ``sid``."""
    ps = subprocess.run(["ps", "-eo", "sid=,stat=,pid="], capture_output=True, text=True, check=True).stdout
    return [
        pid
        for s, stat, pid in (line.split() for line in ps.splitlines())
        if s == str(sid) and "Z" not in stat
    ]


def test_a_killed_campaign_resumes_running_each_missing_trial_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A real campaign process (two workers) is killed with SIGKILL once some rows are stored; the same
    command then runs exactly the missing trials, and the rows equal a clean run's (one process)."""
    spec = _spec_file(tmp_path, TINY.replace("seeds: 4", "seeds: 6"))
    plan = plan_campaign(load_spec(spec))
    assert len(plan) == 12 and len({t.key for t in plan}) == 12
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "omniant",
        "campaign",
        str(spec),
        "--out",
        str(out),
        "--jobs",
        "2",
        "--quiet",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 60.0
        stored = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / DB_NAME).exists():
                try:
                    stored = len(_db_rows(out))
                except sqlite3.OperationalError:  # the schema not created yet
                    stored = 0
                if stored >= 2:
                    break
            time.sleep(0.02)
        assert proc.poll() is None, f"the campaign ended before it was killed: {proc.communicate()}"
        assert stored >= 2
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
    after_kill = {k for (k,) in _db_rows(out)}
    assert 2 <= len(after_kill) < 12, "killed mid-run: some, not all, trials stored"
    assert after_kill <= {t.key for t in plan}
    assert not (out / "results.json").exists(), "the killed run exported nothing"
    deadline = time.monotonic() + 10.0  # its orphaned workers notice their coordinator is gone and exit
    while (orphans := _session(proc.pid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not orphans, f"worker processes outlived the killed campaign: {orphans}"

    capsys.readouterr()
    code = main(["campaign", str(spec), "--out", str(out), "--jobs", "2", "--quiet"])
    assert code == 0
    missing = 12 - len(after_kill)
    assert f"12 trials: ran {missing} in" in capsys.readouterr().out, "the rerun ran only the missing ones"
    keys = [k for (k,) in _db_rows(out)]
    assert len(keys) == len(set(keys)) == 12, "every trial once, none twice"
    assert set(keys) == {t.key for t in plan}
    with CampaignStore(out / DB_NAME) as store:
        resumed = store.rows([t.key for t in plan])

    clean = tmp_path / "clean"
    run = run_campaign(load_spec(spec), clean, LocalExecutor(1))
    assert (run.planned, run.skipped, run.ran) == (12, 0, 12)
    assert [_strip(r) for r in resumed] == [_strip(r) for r in run.rows]
    exported = json.loads((out / "results.json").read_text())["rows"]
    assert [r["key"] for r in exported] == [t.key for t in plan]


def test_a_rerun_runs_nothing_and_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = _spec_file(tmp_path, TINY.replace("seeds: 4", "seeds: 1"))
    out = tmp_path / "out"
    assert main(["campaign", str(spec), "--out", str(out), "--jobs", "1"]) == 0
    first = capsys.readouterr()
    assert "ran 2 in" in first.out and "0 already stored" in first.out
    assert "trial" in first.err and "100%" in first.err, "progress with tqdm on stderr"
    assert main(["campaign", str(spec), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    second = capsys.readouterr()
    assert "ran 0 in" in second.out and "2 already stored" in second.out
    assert second.err == "", "--quiet: nothing on stderr"


def test_a_grown_spec_runs_only_the_new_trials_and_exports_only_the_spec(tmp_path: Path) -> None:
    out = tmp_path / "out"
    small = run_campaign(_spec(TINY.replace("seeds: 4", "seeds: 2")), out, LocalExecutor(1))
    grown = run_campaign(_spec(TINY.replace("seeds: 4", "seeds: [1, 2]")), out, LocalExecutor(1))
    assert (small.ran, grown.skipped, grown.ran) == (4, 2, 2)
    assert [(r["sensors"], r["seed"]) for r in grown.rows] == [
        ("lidar", 1),
        ("lidar", 2),
        ("radar", 1),
        ("radar", 2),
    ]
    with CampaignStore(out / DB_NAME) as store:
        assert store.count() == 6, "seed 0's rows stay in the database, out of the export"
    csv_lines = (out / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + 4
    stats = json.loads((out / "results.json").read_text())["statistics"]
    assert [c["trials"] for c in stats["cells"]] == [2, 2], "the statistics of the spec's rows only"
    assert stats["comparisons"]["count"] == 3  # lidar vs radar: collisions, successes, min distance
    assert "3 comparisons" in (out / "summary.md").read_text()


def test_a_worker_that_dies_stops_the_campaign_with_exit_1_and_the_rerun_goes_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import omniant.trials.trial

    real = omniant.trials.trial.run_trial

    def dies_on_seed_3(*args: Any, **kwargs: Any) -> Any:
        if kwargs["seed"] == 3:
            os._exit(3)  # a worker killed mid-trial (out of memory, a segfault)
        return real(*args, **kwargs)

    spec = _spec_file(tmp_path)
    out = tmp_path / "out"
    monkeypatch.setattr("omniant.trials.trial.run_trial", dies_on_seed_3)  # inherited by forked workers
    assert main(["campaign", str(spec), "--out", str(out), "--jobs", "2", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "omniant campaign: stopped: a worker process died" in err and "Traceback" not in err
    assert not (out / "results.json").exists()
    stored = len(_db_rows(out))
    assert stored < 8
    monkeypatch.setattr("omniant.trials.trial.run_trial", real)
    assert main(["campaign", str(spec), "--out", str(out), "--jobs", "2", "--quiet"]) == 0
    assert f"8 trials: ran {8 - stored} in" in capsys.readouterr().out
    assert len(_db_rows(out)) == 8


def test_a_second_coordinator_is_kept_out(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with _locked(out), pytest.raises(ConfigError, match="another campaign is running"):
        run_campaign(_spec(TINY), out, LocalExecutor(1))
    with CampaignStore(out / DB_NAME) as store:
        assert store.count() == 0


# -------------------------------------------------------------------------------------------- keys


def test_keys_are_the_content_hash_of_what_decides_a_trial(tmp_path: Path) -> None:
    plan = plan_campaign(_spec(TINY))
    again = plan_campaign(_spec(TINY.replace("name: tiny", "name: other")))
    assert [t.key for t in plan] == [t.key for t in again], "the same trials, the same keys"
    assert len({t.key for t in plan}) == len(plan) == 8
    t = plan[0]
    digest = course_digest(t.course)
    from omniant.core.config import to_dict
    from omniant.trials.config import resolve_config

    config = to_dict(resolve_config(t.course, t.plant, t.overrides))
    conf = config_digest(config)
    base = dict(moving=t.moving, sensors=t.sensors, plant=t.plant, seed=t.seed)
    assert trial_key(digest, conf, **base) == t.key  # type: ignore[arg-type]
    longer = config_digest({**config, "loop": {**config["loop"], "timeout_s": 1.6}})
    changed = [
        trial_key("0" * 64, conf, **base),  # type: ignore[arg-type]
        trial_key(digest, longer, **base),  # type: ignore[arg-type]
        trial_key(digest, conf, **{**base, "moving": True}),  # type: ignore[arg-type]
        trial_key(digest, conf, **{**base, "sensors": "fusion"}),  # type: ignore[arg-type]
        trial_key(digest, conf, **{**base, "plant": "prototype"}),  # type: ignore[arg-type]
        trial_key(digest, conf, **{**base, "seed": 99}),  # type: ignore[arg-type]
        trial_key(digest, conf, **base, version="9.9.9"),  # type: ignore[arg-type]
    ]
    assert len(set(changed) | {t.key}) == 8, "each input changes the key"


def test_the_course_digest_sees_content_not_where_it_came_from(tmp_path: Path) -> None:
    text = load_course("course1").source
    original = Path(text).read_text()
    a = tmp_path / "a" / "c.yaml"
    b = tmp_path / "b" / "renamed.yaml"
    a.parent.mkdir()
    b.parent.mkdir()
    a.write_text(original)
    b.write_text("# a comment\n" + original.replace("name: course1", "name: course1", 1))
    same = (
        course_digest(load_course(a))
        == course_digest(load_course(b))
        == course_digest(load_course("course1"))
    )
    assert same, "another path, a comment: the same content"
    moved = original.replace("radius: 0.1", "radius: 0.11", 1)
    assert moved != original
    b.write_text(moved)
    assert course_digest(load_course(b)) != course_digest(load_course(a)), "an obstacle changed"


# ------------------------------------------------------------------------ every field changes the plan


def _plan(text: str, base: Path | None = None) -> list[Any]:
    return plan_campaign(_spec(text, base))


def test_every_spec_field_changes_what_runs(tmp_path: Path) -> None:
    base = _plan(TINY)
    keys = {t.key for t in base}

    def differs(text: str) -> list[Any]:
        plan = _plan(text, tmp_path)
        assert {t.key for t in plan} != keys
        return plan

    # courses: a shipped name, a file (relative to the spec), generated worlds with their seed
    (tmp_path / "mine.yaml").write_text(Path(load_course("course2").source).read_text())
    files = differs(TINY.replace("[course1]", "[course1, mine.yaml]"))
    assert sorted({t.course.name for t in files}) == ["course1", "course2"]
    worlds = differs(TINY.replace("[course1]", "[{cluttered: {count: 2, seed: 0}}]"))
    assert [t.course.name for t in worlds[::8]] == ["cluttered-0000", "cluttered-0001"]
    other_seed = _plan(TINY.replace("[course1]", "[{cluttered: {count: 2, seed: 5}}]"))
    assert course_digest(other_seed[0].course) != course_digest(worlds[0].course)
    # obstacles
    moving = differs(TINY.replace("sensors:", "obstacles: [static, moving]\nsensors:"))
    assert [t.moving for t in moving[::8]] == [False, True]
    # sensors, plants, planners
    assert {t.sensors for t in differs(TINY.replace("[lidar, radar]", "[fusion]"))} == {"fusion"}
    plants = differs(TINY.replace("plants: [ideal]", "plants: [ideal, prototype]"))
    assert [t.plant for t in plants[::8]] == ["ideal", "prototype"]
    planners = differs(TINY.replace("planners: [thesis]", "planners: [thesis, omniant]"))
    assert [t.planner for t in planners[::8]] == ["thesis", "omniant"]
    default = differs(TINY.replace("planners: [thesis]\n", ""))
    assert {t.planner for t in default} == {"omniant"}, "no planners: the package default"
    # grid: every value crossed with everything else, in the trial's overrides
    grid = differs(
        TINY + "grid:\n  avoidance.safety_margin_m: [0.08, 0.12]\n  lidar.usable_range_m: [2.0, 3.0]\n"
    )
    assert len(grid) == 4 * 8
    points = [(t.params["avoidance.safety_margin_m"], t.params["lidar.usable_range_m"]) for t in grid[::8]]
    assert points == [(0.08, 2.0), (0.08, 3.0), (0.12, 2.0), (0.12, 3.0)]
    assert grid[8].overrides["avoidance"]["safety_margin_m"] == 0.08
    assert grid[8].overrides["lidar"]["usable_range_m"] == 3.0
    # set: every trial
    fixed = differs(TINY.replace("{loop.timeout_s: 1.5}", "{loop.timeout_s: 2.5}"))
    assert {t.overrides["loop"]["timeout_s"] for t in fixed} == {2.5}
    # seeds: a count or a list
    assert [t.seed for t in _plan(TINY)[:4]] == [0, 1, 2, 3]
    assert [t.seed for t in differs(TINY.replace("seeds: 4", "seeds: [7, 3]"))[:2]] == [7, 3]


def test_the_spec_fields_reach_the_trials_results(tmp_path: Path) -> None:
    """Run level: the grid value and ``set:`` land in each row's configuration and its outcome; the
    name in results.json."""
    text = TINY.replace("seeds: 4", "seeds: 1").replace("[lidar, radar]", "[lidar]")
    text = text.replace("name: tiny", "name: margins") + "grid:\n  loop.timeout_s: [0.5, 1.0]\n"
    text = text.replace("set: {loop.timeout_s: 1.5}", "set: {avoidance.cruise_speed_mps: 0.1}")
    run = run_campaign(_spec(text), tmp_path / "out", LocalExecutor(1))
    assert [r["time_s"] for r in run.rows] == [0.5, 1.0]
    assert run.rows[1]["path_length_m"] < 0.11, "0.1 m/s for 1 s"
    doc = json.loads((tmp_path / "out" / "results.json").read_text())
    configs = [doc["configs"][r["config_sha256"]] for r in doc["rows"]]
    assert len(doc["configs"]) == 2, "one configuration per cell, not per row"
    assert [c["loop"]["timeout_s"] for c in configs] == [0.5, 1.0]
    assert {c["avoidance"]["cruise_speed_mps"] for c in configs} == {0.1}
    with CampaignStore(tmp_path / "out" / DB_NAME) as store:
        assert [r["config"] for r in store.rows(with_config=True)] == configs
    assert doc["campaign"] == "margins" and [r["params"] for r in doc["rows"]] == [
        {"loop.timeout_s": 0.5},
        {"loop.timeout_s": 1.0},
    ]
    header = (tmp_path / "out" / "results.csv").read_text().splitlines()[0].split(",")
    assert "loop.timeout_s" in header and "config" not in header and "min_distance_m" in header
    assert header[-1] == "config_sha256"


# ------------------------------------------------------------------------------------- bad specs


BAD: list[tuple[str, str, str]] = [
    ("format: 2", "format: 1", "s.yaml: format: unsupported campaign format 2"),
    ("name: ''\ncourses: [course1]", "name: tiny\ncourses: [course1]", "s.yaml: name: expected a non-empty"),
    ("conditions: [fog]", "name: tiny", "s.yaml: conditions: unknown key 'conditions' (conditions are"),
    ("courses: [cours1]", "courses: [course1]", "s.yaml: courses[0]: unknown course 'cours1' (did you mean"),
    ("courses: [nothere.yaml]", "courses: [course1]", "s.yaml: courses[0]: "),
    ("courses: [course1, course1]", "courses: [course1]", "s.yaml: courses[1]: course 'course1' is already"),
    (
        "courses: [{cluttered: {count: 0}}]",
        "courses: [course1]",
        "s.yaml: courses[0].cluttered.count: expected",
    ),
    (
        "courses: [{cluttered: {count: 2, sed: 1}}]",
        "courses: [course1]",
        "courses[0].cluttered.sed: unknown key",
    ),
    (
        "courses: [{cluttered: {count: 1, seed: -1}}]",
        "courses: [course1]",
        "courses[0].cluttered.seed: a seed",
    ),
    (
        "courses: [{crowds: {count: 2, reactiv: true}}]",
        "courses: [course1]",
        "s.yaml: courses[0].crowds.reactiv: unknown key 'reactiv' (did you mean 'reactive'",
    ),
    (
        "courses: [{crowds: {count: 2, reactive: 1}}]",
        "courses: [course1]",
        "s.yaml: courses[0].crowds.reactive: expected true or false",
    ),
    (
        "courses: [{crowds: {count: 2, max_speed_mps: fast}}]",
        "courses: [course1]",
        "s.yaml: courses[0].crowds.max_speed_mps: expected a number",
    ),
    (
        "courses: [{crowds: {count: 2, min_speed_mps: 1.0, max_speed_mps: 0.5}}]",
        "courses: [course1]",
        "s.yaml: courses[0].crowds.",
    ),
    ("courses: [{crowds: {seed: 1}}]", "courses: [course1]", "s.yaml: courses[0].crowds: missing required"),
    (
        "courses: [{cluttered: {count: 2, pool: 1}}]",
        "courses: [course1]",
        "s.yaml: courses[0].cluttered.pool: expected true or false",
    ),
    ("courses: [{maze: {}}]", "courses: [course1]", "s.yaml: courses[0]: expected a shipped course name"),
    ("courses: []", "courses: [course1]", "s.yaml: courses: expected a non-empty list"),
    ("obstacles: [static, movers]", "name: tiny", "s.yaml: obstacles[1]: unknown obstacle set 'movers'"),
    ("sensors: [lidar, lidr]", "sensors: [lidar, radar]", "s.yaml: sensors[1]: unknown sensor set 'lidr'"),
    (
        "sensors: [lidar, lidar]",
        "sensors: [lidar, radar]",
        "s.yaml: sensors[1]: 'lidar' is already in the list",
    ),
    ("plants: [prototyp]", "plants: [ideal]", "s.yaml: plants[0]: unknown plant preset 'prototyp'"),
    ("planners: [tesis]", "planners: [thesis]", "s.yaml: planners[0]: unknown navigation preset 'tesis'"),
    ("set: {loop.timeout: 2}", "set: {loop.timeout_s: 1.5}", "s.yaml: set.loop.timeout: unknown parameter"),
    ("set: {loop.timeout_s: -1}", "set: {loop.timeout_s: 1.5}", "s.yaml: set.loop.timeout_s: "),
    (
        "set: {looptimeout_s: 1}",
        "set: {loop.timeout_s: 1.5}",
        "s.yaml: set.looptimeout_s: expected SECTION.FIELD",
    ),
    ("set: {navigation.planner: omniant}", "set: {loop.timeout_s: 1.5}", "s.yaml: set.navigation.planner: "),
    (
        "grid: {avoidance.safety_margin_m: 0.1}",
        "name: tiny",
        "s.yaml: grid.avoidance.safety_margin_m: expected",
    ),
    (
        "grid: {avoidance.safety_margin_m: [0.1, x]}",
        "name: tiny",
        "s.yaml: grid.avoidance.safety_margin_m[1]: ",
    ),
    ("grid: {avoidnce.safety_margin_m: [0.1]}", "name: tiny", "s.yaml: grid.avoidnce.safety_margin_m[0]: "),
    ("grid: {loop.timeout_s: [2]}", "name: tiny", "s.yaml: set.loop.timeout_s: is also a grid: key"),
    ("seeds: 0", "seeds: 4", "s.yaml: seeds: expected a count from 1"),
    ("seeds: [1, 1]", "seeds: 4", "s.yaml: seeds[1]: 1 is already in the list"),
    ("seeds: [1, -2]", "seeds: 4", "s.yaml: seeds[1]: a seed must be"),
    ("seeds: many", "seeds: 4", "s.yaml: seeds: expected a count"),
    ("seeds: 2\nseeds: 3", "seeds: 4", "s.yaml: seeds: duplicate key (line 9)"),
]


@pytest.mark.parametrize(("line", "replaces", "error"), BAD, ids=[b[0] for b in BAD])
def test_every_bad_field_is_one_line_naming_file_and_field(line: str, replaces: str, error: str) -> None:
    text = (
        TINY.replace(replaces, line)
        if replaces != "name: tiny"
        else TINY.replace("name: tiny", f"name: tiny\n{line}")
    )
    assert text != TINY
    with pytest.raises(ConfigError) as e:
        _spec(text)
    assert str(e.value).startswith(error) or error in str(e.value), str(e.value)
    assert "\n" not in str(e.value) and "(line " in str(e.value)


def test_a_bad_spec_exits_2_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = _spec_file(tmp_path, TINY.replace("[lidar, radar]", "[lidar, sonar]"))
    out = tmp_path / "out"
    assert main(["campaign", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    known = "known: lidar, radar, fusion"
    assert err == f"omniant: error: {spec}: sensors[1]: unknown sensor set 'sonar'; {known} (line 4)\n"
    assert not out.exists()
    # a relation between sections is found when the cells resolve, before anything is written
    spec.write_text(TINY.replace("{loop.timeout_s: 1.5}", "{lidar.rate_hz: 20, loop.physics_dt_s: 0.08}"))
    assert main(["campaign", str(spec), "--out", str(out)]) == 2
    assert "course1, plant ideal, planner thesis" in capsys.readouterr().err and not out.exists()
    # two cells that are the same trials
    spec.write_text(TINY.replace("set: {loop.timeout_s: 1.5}", "grid: {loop.timeout_s: [2, 2.0]}"))
    assert main(["campaign", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the cells 'course1 static lidar ideal thesis loop.timeout_s=2' and " in err and not out.exists()
    spec.write_text(TINY)
    for argv, message in (
        (["--jobs", "0"], "--jobs: expected at least 1"),
        (
            ["--executor", "spark://h:1"],
            "--executor: unknown executor 'spark://h:1'; known: local, dask://HOST:PORT",
        ),
        (
            ["--executor", "dask://h"],
            "--executor: expected dask://HOST:PORT (the Dask scheduler), got 'dask://h'",
        ),
    ):
        assert main(["campaign", str(spec), "--out", str(out), *argv]) == 2
        assert message in capsys.readouterr().err and not out.exists()
    (tmp_path / "file").write_text("")
    assert main(["campaign", str(spec), "--out", str(tmp_path / "file")]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------ the store


def test_the_store_has_a_column_for_every_metric_a_trial_gives(tmp_path: Path) -> None:
    trial = plan_campaign(_spec(TINY.replace("timeout_s: 1.5", "timeout_s: 0.3")))[0]
    row = run_planned_trial(trial)
    metrics = set(row) - set(IDENTITY) - {"params", "config_sha256", "config"}
    assert metrics == set(METRICS)
    with pytest.raises(RuntimeError, match="not the one planned"):  # the worker checks what it ran
        run_planned_trial(
            dataclasses.replace(trial, overrides={**trial.overrides, "loop": {"timeout_s": 0.2}})
        )
    with CampaignStore(tmp_path / DB_NAME) as store:
        store.insert("k", {**row, "min_distance_m": float("inf"), "nominal_gap_m": float("nan")})
        with pytest.raises(DuplicateTrialError):
            store.insert("k", row)
        with pytest.raises(KeyError, match="new_metric"):
            store.insert("k2", {**row, "new_metric": 1.0})
        (back,) = store.rows(with_config=True)
    assert back["min_distance_m"] == float("inf") and back["nominal_gap_m"] != back["nominal_gap_m"]
    assert back["success"] is False and back["seed"] == 0 and back["config"] == row["config"]
    with sqlite3.connect(tmp_path / DB_NAME) as db:
        assert db.execute("PRAGMA journal_mode").fetchone() == ("wal",)


def test_a_file_that_is_not_a_campaign_database_is_refused(tmp_path: Path) -> None:
    (tmp_path / DB_NAME).write_text("not sqlite at all, just some text that is long enough" * 20)
    with pytest.raises(ConfigError, match="not a campaign database"):
        CampaignStore(tmp_path / DB_NAME)


def test_the_local_executor_gives_every_result_once_whatever_the_jobs() -> None:
    work = list(range(23))
    for jobs in (1, 2):
        got = sorted(LocalExecutor(jobs).map_unordered(abs, [-w for w in work]))
        assert got == [(i, i) for i in work]
    assert executor_for("local", 2).description == "local, 2 worker processes"


def test_the_cached_config_documents_are_the_uncached_ones(tmp_path: Path) -> None:
    """``config_document`` (one ``to_dict`` and digest per configuration a process) and the store's
    text per digest give every row the configuration and digest its own trial would; a second
    configuration gets its own document, digest and stored text, not the first one's."""
    import hashlib

    from omniant.core.config import to_dict
    from omniant.trials.campaign import canonical_json, config_document, trial_row
    from omniant.trials.trial import run_trial, trajectory_gap

    spec = parse_spec(
        "format: 1\nname: c\ncourses: [course1]\nsensors: [lidar]\nplants: [ideal]\nplanners: [thesis]\n"
        "figures: false\ngrid: {avoidance.safety_factor: [1.2, 1.4]}\nseeds: 1\nset: {loop.timeout_s: 0.5}\n",
        source="test",
    )
    plan = plan_campaign(spec)
    assert len({t.config_sha256 for t in plan}) == 2
    with CampaignStore(tmp_path / DB_NAME) as store:
        for t in plan:
            r = run_trial(
                t.course, sensors=t.sensors, seed=t.seed, plant_preset=t.plant, overrides=t.overrides
            )
            doc, digest = config_document(r.config)
            assert doc == to_dict(r.config) and digest == config_digest(to_dict(r.config)) == t.config_sha256
            row = trial_row(t, r)
            assert row["config"] == to_dict(r.config)
            assert row["nominal_gap_m"] == 0.0 == trajectory_gap(r.trace, dataclasses.replace(r.trace))
            store.insert(t.key, row)
        texts = dict(sqlite3.connect(tmp_path / DB_NAME).execute("SELECT config_sha256, config FROM trials"))
    for digest, text in texts.items():  # each row's stored text is its own configuration's
        assert hashlib.sha256(canonical_json(json.loads(text)).encode()).hexdigest() == digest


POOLED = """\
format: 1
name: pooled
courses: [{cluttered: {count: 3, seed: 0, pool: true}}]
sensors: [lidar, radar]
plants: [ideal]
planners: [thesis]
set: {loop.timeout_s: 1.5}
figures: false
seeds: 2
"""


def test_a_pooled_family_is_one_cell_per_condition_and_pooling_relabels_stored_rows(tmp_path: Path) -> None:
    """``pool: true`` on a generator: its worlds share their cells (2 cells of 6 trials, not 6 of 2),
    the statistics compare the sensor sets once over all of them, and the rows keep each world's
    name; turning it on over a stored campaign runs nothing and relabels the exported rows."""
    from omniant.trials.stats import campaign_statistics

    apart = run_campaign(_spec(POOLED.replace(", pool: true", "")), tmp_path / "out", LocalExecutor(1))
    assert apart.ran == 12 and len({r["cell"] for r in apart.rows}) == 6
    pooled = run_campaign(_spec(POOLED), tmp_path / "out", LocalExecutor(1))
    assert (pooled.ran, pooled.skipped) == (0, 12)
    assert {r["cell"] for r in pooled.rows} == {
        "cluttered-* static lidar ideal thesis",
        "cluttered-* static radar ideal thesis",
    }
    assert {r["course"] for r in pooled.rows} == {"cluttered-0000", "cluttered-0001", "cluttered-0002"}
    stats = campaign_statistics(pooled.rows)
    assert [c["trials"] for c in stats["cells"]] == [6, 6]
    assert {c["condition"] for c in stats["cells"]} == {"cluttered-* static ideal thesis"}
    assert stats["comparisons"]["count"] == 3  # one pair, three metrics, over the pooled condition
    k = sum(bool(r["collided"]) for r in pooled.rows if r["sensors"] == "radar")
    assert stats["cells"][1]["collided"]["count"] == k and stats["cells"][1]["collided"]["n"] == 6
    assert "cluttered-*" in (tmp_path / "out" / "summary.md").read_text()

