"""scripts/findings.py: the tables of docs/findings.md from a tiny real campaign (seconds)."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from omniant.trials.campaign import plan_campaign, run_campaign
from omniant.trials.executors import LocalExecutor
from omniant.trials.spec import load_spec
from omniant.trials.stats import wilson

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "findings.py"


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("findings_script", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["findings_script"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: Any) -> Path:
    """Course 1 and 2, static, LIDAR, RADAR and fusion, the prototype plant, 2 seeds, 2 s: 12 trials."""
    tmp = tmp_path_factory.mktemp("findings")
    (tmp / "tiny.yaml").write_text(
        "format: 1\ncourses: [course1, course2]\nsensors: [lidar, radar, fusion]\nplants: [prototype]\n"
        "planners: [thesis]\nset: {loop.timeout_s: 2}\nfigures: false\nseeds: 2\n"
    )
    spec = load_spec(tmp / "tiny.yaml")
    run_campaign(spec, tmp / "out", LocalExecutor(jobs=1), plan=plan_campaign(spec))
    return tmp / "out"


def test_the_tables_and_observations_come_from_the_database(tiny: Path, capsys: Any) -> None:
    findings = _script()
    assert findings.main([f"{tiny}:abc1234"]) == 0
    out = capsys.readouterr().out
    assert "12 trials in 6 cells, 2–2 seeds a cell (seeds 0–1)" in out and "commit abc1234" in out
    rows = findings.load(tiny)
    # every cell's collisions as the rows count them, with the Wilson interval of that count
    for course in ("course1", "course2"):
        for sensors in ("lidar", "radar", "fusion"):
            got = [r for r in rows if r["course"] == course and r["sensors"] == sensors]
            k = sum(bool(r["collided"]) for r in got)
            low, high = wilson(k, 2)
            line = next(
                ln for ln in out.splitlines() if ln.startswith(f"| {course} | static | thesis | {sensors} |")
            )
            assert f"| {k}/2 ({100 * low:.1f}–{100 * high:.1f} %) |" in line
    # the tests: 2 conditions x 3 pairs x 3 metrics; and each observation has its verdicts
    assert "18 comparisons" in out
    for letter in "abcdef":
        assert f"**({letter})" in out
    # (a) and (b) per sensor set, (c), (d) and (f) per condition, (e) once
    assert len(re.findall(r"\*\*(holds|does not hold)\*\*", out)) == 3 + 3 + 2 + 2 + 1 + 2


def test_a_folder_without_a_campaign_is_one_line_and_exit_2(tmp_path: Path, capsys: Any) -> None:
    findings = _script()
    assert findings.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"findings: {tmp_path}: no campaign.sqlite (not a campaign's folder)"


def test_page_mode_replaces_only_what_lies_between_the_markers(
    tiny: Path, tmp_path: Path, capsys: Any
) -> None:
    findings = _script()
    page = tmp_path / "findings.md"
    page.write_text(
        f"# Findings\n\nprose before\n\n{findings.BEGIN}\nold tables\n{findings.END}\n\nprose after\n"
    )
    assert findings.main([str(tiny), "--page", str(page)]) == 0
    text = page.read_text()
    assert text.startswith("# Findings\n\nprose before\n\n") and text.endswith(
        f"{findings.END}\n\nprose after\n"
    )
    assert "old tables" not in text and "12 trials in 6 cells" in text and capsys.readouterr().out == ""
    assert findings.main([str(tiny), "--page", str(page)]) == 0 and page.read_text() == text  # idempotent
    bare = tmp_path / "bare.md"
    bare.write_text("no markers\n")
    assert findings.main([str(tiny), "--page", str(bare)]) == 2
    assert "needs one" in capsys.readouterr().err and bare.read_text() == "no markers\n"


def test_pool_counts_a_family_of_generated_worlds_as_one_course(tmp_path: Path, capsys: Any) -> None:
    """Three cluttered worlds x LIDAR and RADAR x 2 seeds: 6 cells of 2 trials, or with --pool 2 cells
    of 6 (the counts the rows give), compared once; no thesis observations for these courses."""
    (tmp_path / "w.yaml").write_text(
        "format: 1\ncourses: [{cluttered: {count: 3, seed: 0}}]\nsensors: [lidar, radar]\nplants: [ideal]\n"
        "planners: [thesis]\nset: {loop.timeout_s: 2}\nfigures: false\nseeds: 2\n"
    )
    spec = load_spec(tmp_path / "w.yaml")
    run_campaign(spec, tmp_path / "out", LocalExecutor(jobs=1), plan=plan_campaign(spec))
    findings = _script()
    assert findings.main([str(tmp_path / "out")]) == 0
    each = capsys.readouterr().out
    assert "12 trials in 6 cells, 2–2 seeds a cell" in each and "| cluttered-0002 | static |" in each
    assert findings.main([str(tmp_path / "out"), "--pool"]) == 0
    out = capsys.readouterr().out
    assert "12 trials in 2 cells, 6–6 trials a cell (pooled: cluttered-*; seeds 0–1)" in out
    assert "cluttered-0000" not in out
    rows = findings.load(tmp_path / "out")
    for sensors in ("lidar", "radar"):
        k = sum(bool(r["collided"]) for r in rows if r["sensors"] == sensors)
        low, high = wilson(k, 6)
        head = f"| cluttered-* | static | thesis | {sensors} |"
        line = next(ln for ln in out.splitlines() if ln.startswith(head))
        assert f"| {k}/6 ({100 * low:.1f}–{100 * high:.1f} %) |" in line
    assert "3 comparisons" in out and "**(a)" not in out
