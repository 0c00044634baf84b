"""``omniant robot`` prints a status line about once a second on stderr, ``--quiet`` none (serial:
real-time runs of the emulated robot)."""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest

from omniant.cli import main
from omniant.rosio.messages import TF_MESSAGE, TF_STATIC_TOPIC, TF_TOPIC
from omniant.rosio.record import read_recording
from omniant.runtime.status import StatusThrottle, status_line

STATUS = re.compile(
    r"^robot: cycle (\d+), t (\d+\.\d) s, pose \(([-+]\d+\.\d{3}), ([-+]\d+\.\d{3})\) m ([-+]\d+\.\d) deg, "
    r"goal (\d+\.\d{3}) m, stops (\d+), rejects (\d+)$"
)


def test_status_line_text_and_throttle() -> None:
    assert status_line("robot", 12, 3.04, np.array([0.5, -0.25, math.pi / 2]), 1.2345, 1, 2) == (
        "robot: cycle 12, t 3.0 s, pose (+0.500, -0.250) m +90.0 deg, goal 1.234 m, stops 1, rejects 2"
    )
    assert status_line("launch", 0, 0.0, None, None, 0, 0) == (
        "launch: cycle 0, t 0.0 s, pose -, goal -, stops 0, rejects 0"
    )
    now, out = [0.0], []
    throttle = StatusThrottle(out.append, 1.0, clock=lambda: now[0])
    for k in range(31):  # 3 s of 0.1 s cycles
        now[0] = 0.1 * k + 1e-9
        throttle(lambda k=k: str(k))
    assert out == ["0", "10", "20", "30"]


def _run(tmp_path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, str, str]:
    course = tmp_path / "short.yaml"
    course.write_text("format: 1\nstart: {x: 0, y: 0}\nwaypoints: [[0.6, 0]]\n")
    argv = ["robot", "--emulate", "--course", str(course), "--sensors", "lidar", "--timeout", "12", *extra]
    code = main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_robot_prints_a_status_line_a_second(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    record = tmp_path / "r.mcap"
    code, out, err = _run(tmp_path, capsys, "--record", str(record))
    assert code == 0, out + err
    m = re.search(r"goal after (\d+\.\d) s, (\d+) cycles", out)
    assert m is not None, out
    run_s, cycles = float(m[1]), int(m[2])
    rows = [STATUS.match(line) for line in err.splitlines() if line.startswith("robot: cycle")]
    assert rows and all(r is not None for r in rows), err
    values = [[float(v) for v in r.groups()] for r in rows if r is not None]
    first, last = values[0], values[-1]
    assert first[0] == 1 and first[1] == 0.0 and first[5] == pytest.approx(0.6, abs=0.01)  # at the start
    assert (first[2], first[3]) == (0.0, 0.0)
    assert abs(len(values) - run_s) <= 1.5, (len(values), run_s)  # about one a second
    times = [v[1] for v in values]
    assert all(0.9 <= b - a <= 1.5 for a, b in itertools.pairwise(times)), times
    assert [v[0] for v in values] == sorted(v[0] for v in values) and last[0] <= cycles
    assert last[5] < first[5] - 0.2 and last[2] > 0.2  # it went towards the goal
    assert all(v[6] == 0 and v[7] == 0 for v in values)  # no stop, no rejected goal
    assert "robot (emulated short, lidar" in out  # the summary is unchanged, on stdout
    # the runtime's recording carries the transforms: /tf_static once, /tf every cycle
    _, msgs = read_recording(record, {TF_TOPIC: TF_MESSAGE, TF_STATIC_TOPIC: TF_MESSAGE})
    assert len(msgs[TF_STATIC_TOPIC]) == 1 and len(msgs[TF_TOPIC]) == cycles


def test_robot_quiet_prints_no_status(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(tmp_path, capsys, "--quiet")
    assert code == 0, out + err
    assert "robot: cycle" not in err and "stops" not in err, err
    assert "robot (emulated short, lidar" in out and "goal after" in out
