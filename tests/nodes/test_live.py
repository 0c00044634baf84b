"""Live messages across processes: `omniant echo` in one process sees `omniant run --publish`."""

from __future__ import annotations

import io
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omniant.graph.live import describe, echo, publishing_observer
from omniant.rosio.messages import LASER_SCAN, cdr, laser_scan_to_msg
from omniant.rosio.transport import InProcessTransport, TransportError
from omniant.sim.course import load_course
from omniant.trials.config import resolve_config
from omniant.trials.runner import simulate


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_publishing_observer_publishes_every_cycle_in_process() -> None:
    course = load_course("course1")
    bus = InProcessTransport()
    got: dict[str, list[int]] = {}
    for topic, msgtype in (
        ("/scan", "sensor_msgs/msg/LaserScan"),
        ("/radar/points", "sensor_msgs/msg/PointCloud2"),
        ("/odom", "nav_msgs/msg/Odometry"),
        ("/cmd_vel", "geometry_msgs/msg/Twist"),
        ("/clusters", "visualization_msgs/msg/MarkerArray"),
    ):
        bus.subscribe(topic, msgtype, lambda data, ns, t=topic: got.setdefault(t, []).append(ns))
    trace = simulate(course, resolve_config(course, "ideal"), moving=False, seed=0, sensors="fusion",
                     observer=publishing_observer(bus))  # fmt: skip
    n = trace.t.shape[0]
    assert {t: len(v) for t, v in got.items()} == dict.fromkeys(got, n) and len(got) == 5
    assert got["/odom"] == [round(t * 1e9) for t in trace.t]


def test_echo_prints_one_line_per_message_and_stops_at_count() -> None:
    from omniant.core.types import Scene
    from omniant.sim.lidar import LidarModel

    scan = LidarModel().scan(
        np.zeros(3), Scene.from_primitives([[1.0, -3.0, 1.0, 3.0]]), 0.0, np.random.default_rng(0)
    )
    data = cdr(laser_scan_to_msg(scan))
    assert describe(LASER_SCAN, data).startswith("LaserScan 682 beams")
    bus = InProcessTransport()
    out = io.StringIO()
    import threading

    def publish_later() -> None:
        for k in range(5):
            bus.publish("/scan", LASER_SCAN, data, k * 100_000_000)

    timer = threading.Timer(0.1, publish_later)
    timer.start()
    assert echo(bus, "/scan", count=3, timeout_s=5.0, out=out) == 3
    timer.join()
    lines = out.getvalue().splitlines()
    assert len(lines) == 3 and lines[1].startswith("/scan t=0.100 s: LaserScan 682 beams")
    with pytest.raises(TransportError, match="unknown topic"):
        echo(bus, "/scn", count=1, timeout_s=0.1, out=out)


def test_echo_in_another_process_sees_a_published_run(tmp_path: Path) -> None:
    pytest.importorskip("zenoh", reason="eclipse-zenoh not installed: pip install -e '.[zenoh]'")
    from omniant.cli import main

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "omniant.cli", "echo", "/odom", "--count", "3", "--timeout", "30",
         "--listen", endpoint],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stderr is not None
        ready = proc.stderr.readline()  # "listening on ..." once the router is up
        assert "listening on" in ready, ready
        code = main(["run", "course1", "--publish", "zenoh", "--connect", endpoint, "--out", str(tmp_path)])
        assert code == 0
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    lines = out.splitlines()
    assert len(lines) == 3 and all(line.startswith("/odom t=") and "Odometry x" in line for line in lines)


def test_publish_rejects_a_remote_endpoint(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    pytest.importorskip("zenoh", reason="eclipse-zenoh not installed: pip install -e '.[zenoh]'")
    from omniant.cli import main

    # rejected before any connection is tried: nothing is sent to a non-loopback address
    argv = ["run", "course1", "--publish", "zenoh", "--connect", "tcp/10.0.0.1:7447", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "tcp/10.0.0.1:7447" in err and "only tcp/127.x.x.x" in err
