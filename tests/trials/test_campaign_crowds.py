"""Crowd scenes in a campaign (``courses: [{crowds: {...}}]``, docs/campaigns.md): replayed and
reactive walkers are different content, a reactive campaign runs, stores and resumes like any and
gives the same rows in worker processes, and a reactive trial's figure draws its walkers where they
went in that run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from omniant.trials.campaign import course_digest, plan_campaign, run_campaign
from omniant.trials.executors import LocalExecutor
from omniant.trials.metrics import TIMING_KEYS
from omniant.trials.spec import parse_spec

pytest.importorskip("pyrvo")

def _strip(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if k not in TIMING_KEYS}


SPEC = """\
format: 1
name: crowd
courses: [{crowds: {count: 2, seed: 0, max_speed_mps: 0.5, reactive: true}}]
obstacles: [moving]
sensors: [lidar]
plants: [ideal]
planners: [omniant]
set: {loop.timeout_s: 4}
figures: false
seeds: 2
"""


def test_reactive_and_replayed_crowds_are_different_content_the_same_spec_the_same_keys() -> None:
    reactive = parse_spec(SPEC, source="s.yaml")
    replay = parse_spec(SPEC.replace(", reactive: true", ""), source="s.yaml")
    assert [c.name for c in reactive.courses] == ["crowd-0000", "crowd-0001"]
    digests = [course_digest(c) for c in reactive.courses]
    assert digests != [course_digest(c) for c in replay.courses]
    again = parse_spec(SPEC, source="s.yaml")
    assert [course_digest(c) for c in again.courses] == digests
    slower = parse_spec(SPEC.replace("max_speed_mps: 0.5", "max_speed_mps: 0.4"), source="s.yaml")
    assert course_digest(slower.courses[0]) != digests[0]  # a crowd setting is content
    keys = {t.key for t in plan_campaign(reactive)}
    assert len(keys) == 4 and keys == {t.key for t in plan_campaign(again)}


def test_a_reactive_crowd_campaign_runs_stores_and_resumes(tmp_path: Path) -> None:
    spec = parse_spec(SPEC, source="s.yaml")
    first = run_campaign(spec, tmp_path / "out", LocalExecutor(1))
    assert (first.planned, first.ran, first.skipped) == (4, 4, 0)
    assert {r["course"] for r in first.rows} == {"crowd-0000", "crowd-0001"}
    again = run_campaign(parse_spec(SPEC, source="s.yaml"), tmp_path / "out", LocalExecutor(1))
    assert (again.ran, again.skipped) == (0, 4)
    two = run_campaign(parse_spec(SPEC, source="s.yaml"), tmp_path / "two", LocalExecutor(2))  # pickled
    assert [_strip(r) for r in two.rows] == [_strip(r) for r in first.rows]
    assert len({r["min_distance_m"] for r in first.rows}) > 1


def test_a_reactive_trials_figure_draws_the_walkers_of_its_own_run() -> None:
    """The result carries its run's world: a world built afresh from the course has moved nowhere
    and refuses the run's times."""
    from omniant.trials.plot import plot_trial
    from omniant.trials.trial import run_trial

    course = parse_spec(SPEC, source="s.yaml").courses[0]
    result = run_trial(course, moving=True, seed=0, overrides={"loop": {"timeout_s": 4.0}})
    assert result.world is not None and result.world.live is not None
    assert result.world.live.time_s >= result.trace.end_time_s - 1e-9
    assert len(plot_trial(result).axes) == 3
    with pytest.raises(RuntimeError, match="reactive crowd"):
        course.world(True).scene_at(result.trace.end_time_s)
    replayed = run_trial(parse_spec(SPEC.replace(", reactive: true", ""), source="s.yaml").courses[0],
                         moving=True, seed=0, overrides={"loop": {"timeout_s": 1.0}})  # fmt: skip
    assert replayed.world is None  # a fixed world is rebuilt from the course where it is needed
