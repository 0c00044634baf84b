"""Goals on /goal_pose: validation and application in the loop (fast), and one robot across processes."""

from __future__ import annotations

import math
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omniant.control.factory import build_controller
from omniant.control.pipeline import ControlOutput
from omniant.core.errors import ConfigError
from omniant.core.types import IntArray, LaserScan, Scene
from omniant.graph.goal import GOAL_TOPIC, POSE_STAMPED, GoalInbox, GoalLimits, goal_cdr
from omniant.graph.live import describe, runtime_publisher
from omniant.rosio.messages import TOPICS, cdr, twist_to_msg
from omniant.rosio.transport import InProcessTransport
from omniant.runtime.robot import Runtime
from omniant.sim.lidar import LidarModel
from omniant.trials.config import TrialConfig, control_config

PERIOD = 0.1
START_WPS = np.array([[4.0, 0.0]])


class _Clock:
    def __init__(self) -> None:
        self.t = 10.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


class _Lidar:
    def __init__(self) -> None:
        scene = Scene.from_primitives(segments=[[5.0, -3.0, 5.0, 3.0]])
        self.scan = LidarModel().scan(np.zeros(3), scene, 0.0, np.random.default_rng(0))

    def poll(self) -> LaserScan:
        return self.scan


class _Motors:
    def read_counts(self) -> IntArray:
        return np.zeros(3, dtype=np.int64)

    def set_wheel_speeds(self, omega: object) -> IntArray:
        return np.zeros(3, dtype=np.int64)

    def stop(self) -> None:
        pass


def _setup(bound_m: float = 100.0) -> tuple[Runtime, GoalInbox, InProcessTransport, dict[str, int]]:
    bus = InProcessTransport()
    inbox = GoalInbox(GoalLimits(bound_m)).subscribe(bus)
    seen: dict[str, int] = {}
    for topic, msgtype in TOPICS.items():
        bus.subscribe(topic, msgtype, lambda _d, _ns, t=topic: seen.__setitem__(t, seen.get(t, 0) + 1))
    clock = _Clock()
    ctl = build_controller(control_config(TrialConfig()), "lidar", START_WPS, np.zeros(3))
    rt = Runtime(
        ctl,
        _Motors(),
        lidar=_Lidar(),
        period_s=PERIOD,
        clock=clock,
        sleep=clock.sleep,
        on_cycle=runtime_publisher(bus, clock=clock),
        before_cycle=inbox.apply,
    )
    return rt, inbox, bus, seen


def _step(rt: Runtime) -> ControlOutput | None:
    """One cycle as ``Runtime.run`` does it: the cycle (with ``before_cycle``), then ``on_cycle``."""
    out = rt.cycle()
    assert rt.on_cycle is not None
    rt.on_cycle(rt, out)
    return out


def _wps(rt: Runtime) -> np.ndarray:
    return np.asarray(rt.controller.follower.waypoints)


def test_good_goal_is_queued_then_applied_at_the_next_cycle_and_cycles_are_published() -> None:
    rt, inbox, bus, seen = _setup()
    _step(rt)
    bus.publish(GOAL_TOPIC, POSE_STAMPED, goal_cdr(1.0, 0.5, 1000.0), 1)
    assert inbox.accepted == 1
    np.testing.assert_array_equal(_wps(rt), START_WPS)  # not applied from the callback
    out = _step(rt)
    np.testing.assert_array_equal(_wps(rt), [[1.0, 0.5]])
    assert inbox.applied == 1 and inbox.last_goal == (1.0, 0.5)
    assert out is not None and float(out.preferred[1]) > 0.0  # now heading up towards y = 0.5
    assert seen["/odom"] == 2 and seen["/cmd_vel"] == 2 and seen["/clusters"] == 2
    assert seen["/scan"] == 1 and "/radar/points" not in seen  # the same scan object, published once
    assert describe(POSE_STAMPED, goal_cdr(1.0, 0.5, 1.0)).startswith("PoseStamped x +1.000 m, y +0.500 m")


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (goal_cdr(math.nan, 0.5, 1000.0), "not_finite"),
        (goal_cdr(1.0, math.inf, 1000.0), "not_finite"),
        (goal_cdr(100.5, 0.0, 1000.0), "out_of_bound"),
        (goal_cdr(0.0, -101.0, 1000.0), "out_of_bound"),
        (b"\x00\x01\x00\x00junk", "undecodable"),
        (cdr(twist_to_msg(np.zeros(3))), "undecodable"),  # a Twist is too short for a PoseStamped
        (goal_cdr(1.0, 0.5, 0.0), "stale"),  # unset stamp
    ],
)
def test_bad_goals_are_rejected_counted_and_never_applied(data: bytes, reason: str) -> None:
    rt, inbox, bus, _ = _setup()
    bus.publish(GOAL_TOPIC, POSE_STAMPED, data, 1)
    _step(rt)
    assert inbox.rejected[reason] == 1 and inbox.total_rejected == 1
    assert inbox.accepted == 0 and inbox.applied == 0
    np.testing.assert_array_equal(_wps(rt), START_WPS)
    assert reason in inbox.summary()


def test_older_goal_is_stale_and_a_repeat_is_a_duplicate() -> None:
    rt, inbox, bus, _ = _setup()
    bus.publish(GOAL_TOPIC, POSE_STAMPED, goal_cdr(1.0, 0.5, 2000.0), 1)
    bus.publish(GOAL_TOPIC, POSE_STAMPED, goal_cdr(1.0, 0.5, 2000.0), 2)  # send-waypoint's repeat
    bus.publish(GOAL_TOPIC, POSE_STAMPED, goal_cdr(-2.0, 1.0, 1999.5), 3)  # older than the newest
    _step(rt)
    np.testing.assert_array_equal(_wps(rt), [[1.0, 0.5]])
    assert (inbox.accepted, inbox.duplicates, inbox.rejected["stale"], inbox.applied) == (1, 1, 1, 1)
    bus.publish(GOAL_TOPIC, POSE_STAMPED, goal_cdr(-2.0, 1.0, 2001.0), 4)
    bus.publish(GOAL_TOPIC, POSE_STAMPED, goal_cdr(0.5, -1.0, 2002.0), 5)  # newest pending one wins
    _step(rt)
    np.testing.assert_array_equal(_wps(rt), [[0.5, -1.0]])
    assert inbox.accepted == 3 and inbox.applied == 2


def test_bound_is_a_parameter_and_must_be_positive() -> None:
    _, inbox, bus, _ = _setup(bound_m=2.0)
    bus.publish(GOAL_TOPIC, POSE_STAMPED, goal_cdr(2.5, 0.0, 1.0), 1)
    bus.publish(GOAL_TOPIC, POSE_STAMPED, goal_cdr(2.0, -2.0, 1.0), 1)
    assert inbox.rejected["out_of_bound"] == 1 and inbox.accepted == 1
    with pytest.raises(ConfigError, match="goal bound"):
        GoalLimits(-1.0)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_send_waypoint_redirects_an_emulated_robot_across_processes(tmp_path: Path) -> None:
    pytest.importorskip("zenoh", reason="eclipse-zenoh not installed")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    cli = [sys.executable, "-m", "omniant.cli"]
    robot = subprocess.Popen(
        [*cli, "robot", "--emulate", "--course", "course1", "--sensors", "lidar",
         "--publish", "zenoh", "--listen", endpoint, "--timeout", "25", "--record", str(tmp_path / "r.mcap")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert robot.stderr is not None
        line = robot.stderr.readline()  # printed once the router is listening
        assert "router listening" in line, line
        sent = subprocess.run(
            [*cli, "send-waypoint", "1.0", "0.5", "--connect", endpoint],
            capture_output=True, text=True, timeout=30,
        )  # fmt: skip
        assert sent.returncode == 0, sent.stderr
        out, err = robot.communicate(timeout=40)
    finally:
        if robot.poll() is None:
            robot.kill()
            robot.communicate()
    assert robot.returncode == 0, out + err
    assert "goals accepted 1, applied 1" in out and "rejected 0" in out, out
    assert "goal error" in out and float(out.split("goal error ")[1].split(" m")[0]) <= 0.1
    # --record on the robot: every cycle's messages, readable by rosbags, with the run's identity
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "r.mcap"]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
    assert {"/scan", "/odom", "/cmd_vel", "/clusters", "/ground_truth"} <= set(topics)
    assert topics["/odom"] > 20
    with (tmp_path / "r.mcap").open("rb") as f:
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    run = meta["omniant.run"]
    assert run["source"] == "emulated" and run["course"] == "course1" and run["sensors"] == "lidar"
    assert run["waypoints"] == "[[4.0, 0.0]]"
    assert f"recorded {tmp_path / 'r.mcap'}" in out
    from omniant.logs.replay import replay

    report = replay(tmp_path / "r.mcap")  # the goal change is on /plan: the replay follows it too
    assert report.cycles > 20 and report.differing == 0, report.summary()


def test_a_route_on_waypoints_replaces_the_waypoints_in_order() -> None:
    from omniant.graph.goal import PATH, WAYPOINTS_TOPIC, path_cdr

    bus = InProcessTransport()
    inbox = GoalInbox().subscribe(bus)
    route = np.array([[1.0, 0.5], [2.0, -0.5], [3.0, 0.0]])
    bus.publish(WAYPOINTS_TOPIC, PATH, path_cdr(route, 5.0), 0)
    bus.publish(WAYPOINTS_TOPIC, PATH, path_cdr(route, 5.0), 0)  # a repeat
    np.testing.assert_array_equal(inbox.take(), route)
    assert inbox.take() is None and inbox.accepted == 1 and inbox.duplicates == 1
    # a single goal and a route share one stamp order
    bus.publish(GOAL_TOPIC, POSE_STAMPED, goal_cdr(0.5, 0.5, 4.0), 0)
    assert inbox.rejected["stale"] == 1
    bus.publish(WAYPOINTS_TOPIC, PATH, path_cdr(np.zeros((0, 2)), 6.0), 0)
    bus.publish(WAYPOINTS_TOPIC, PATH, path_cdr(np.array([[1.0, math.nan]]), 6.0), 0)
    bus.publish(WAYPOINTS_TOPIC, PATH, path_cdr(np.array([[1.0, 0.0], [500.0, 0.0]]), 6.0), 0)
    bus.publish(WAYPOINTS_TOPIC, PATH, path_cdr(np.zeros((101, 2)), 6.0), 0)
    bus.publish(WAYPOINTS_TOPIC, PATH, b"\x00\x01\x00\x00\x01", 0)
    assert inbox.rejected == {
        "undecodable": 1, "empty": 1, "not_finite": 1, "out_of_bound": 2, "stale": 1,
    }  # fmt: skip
    assert inbox.take() is None
    assert describe(PATH, path_cdr(route, 5.0)).startswith("Path 3 poses: (+1.00, +0.50)")
