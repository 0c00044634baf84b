"""``omniant robot --emulate`` runs the preset its options choose: the real-time loop on the
emulated devices, its recording's configuration and its summary line (serial: a real-time run)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from omniant.cli import main
from omniant.rosio.record import read_recording
from omniant.trials.config import PRESET_DEFAULTS


@pytest.mark.parametrize(
    ("options", "planner"),
    [
        (["--planner", "thesis"], "thesis"),
        (["--set", "navigation.planner=omniant", "--timeout", "2"], "omniant"),
    ],
)
def test_an_emulated_robot_run_records_and_prints_the_chosen_preset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str], planner: str
) -> None:
    course, record = tmp_path / "short.yaml", tmp_path / "r.mcap"
    course.write_text("format: 1\nstart: {x: 0, y: 0}\nwaypoints: [[0.4, 0]]\n")
    argv = ["robot", "--emulate", "--course", str(course), "--sensors", "lidar", "--timeout", "8"]
    code = main([*argv, "--record", str(record), *options])
    out = capsys.readouterr().out
    assert code in (0, 1), out  # 0 at the goal; 1 if the 2 s timeout came first
    assert f"robot (emulated short, lidar, {planner}): " in out
    meta, _ = read_recording(record, {})
    assert meta is not None
    config = json.loads(meta["config"])
    assert config["navigation"]["planner"] == planner
    for section, fields in PRESET_DEFAULTS[planner].items():  # type: ignore[index]
        assert all(config[section][name] == value for name, value in fields.items())
