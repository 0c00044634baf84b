"""The Python examples in the docs run as written (blocks fenced ```python; those fenced
```python real-device need the hardware and are left out)."""

from __future__ import annotations

import importlib.util
import os
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _run_examples(page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> int:
    """Run every example of ``page``; returns how many ran (an example of the optional Cyclone DDS
    transport is left out where cyclonedds is not installed)."""
    blocks = re.findall(r"```python\n(.*?)```", (DOCS / page).read_text(), flags=re.S)
    assert blocks, f"{page} has no Python example"
    monkeypatch.chdir(tmp_path)
    ran = 0
    for i, block in enumerate(blocks):
        if "dds_transport" in block and importlib.util.find_spec("cyclonedds") is None:
            continue
        exec(compile(block, f"{page} example {i + 1}", "exec"), {})
        ran += 1
    return ran


def test_trials_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _run_examples("trials.md", tmp_path, monkeypatch)
    assert (tmp_path / "out" / "c1" / "result.json").is_file()
    assert os.path.getsize(tmp_path / "out" / "c1" / "trial.png") > 0


def test_driver_examples_run_against_the_emulators(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _run_examples("drivers.md", tmp_path, monkeypatch)


def test_nodes_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert _run_examples("nodes.md", tmp_path, monkeypatch) >= 3
    assert (tmp_path / "cmd.mcap").is_file()  # the recording example
    assert (tmp_path / "run.mcap").is_file() and os.path.getsize(tmp_path / "seed1.png") > 0


def test_campaigns_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import json

    assert _run_examples("campaigns.md", tmp_path, monkeypatch) == 1
    doc = json.loads((tmp_path / "out" / "tiny" / "results.json").read_text())
    assert doc["trials"] == 8 and {r["sensors"] for r in doc["rows"]} == {"lidar", "radar"}
    assert (tmp_path / "out" / "tiny" / "campaign.sqlite").is_file()


def test_the_campaign_spec_of_the_docs_plans_the_trials_it_says(tmp_path: Path) -> None:
    from omniant.sim.course import load_course
    from omniant.trials.campaign import plan_campaign
    from omniant.trials.spec import load_spec

    text = (DOCS / "campaigns.md").read_text()
    spec = re.search(r"```yaml\n(.*?)```", text, flags=re.S)
    stated = re.search(r"= ([\d ]+) trials\. The order", text)
    assert spec is not None and stated is not None
    (tmp_path / "my_course.yaml").write_text(Path(load_course("course2").source).read_text())
    (tmp_path / "my_spec.yaml").write_text(spec.group(1))
    plan = plan_campaign(load_spec(tmp_path / "my_spec.yaml"))
    assert len(plan) == int(stated.group(1).replace(" ", "")) == 9600


def test_gym_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("gymnasium", reason="gymnasium is not installed (pip install 'omniant[gym]')")
    assert _run_examples("gym.md", tmp_path, monkeypatch) == 3


def test_sensors_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert _run_examples("sensors.md", tmp_path, monkeypatch) == 1  # the RADAR model against the capture
