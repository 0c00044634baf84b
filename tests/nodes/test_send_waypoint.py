"""``omniant send-waypoint`` knows whether anyone listened: it waits (``--timeout``) for a subscriber
on the goal's topic, says who received the goal, and exits 1 with one line when nobody is there."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest

from omniant.cli import main
from omniant.graph.goal import (
    GOAL_TOPIC,
    PATH,
    POSE_STAMPED,
    WAYPOINTS_TOPIC,
    GoalInbox,
    wait_for_subscribers,
)
from omniant.rosio.transport import InProcessTransport, TransportError

DDS_DOMAIN = 211  # no other test uses it: a subscriber left over elsewhere cannot answer here


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.sleeps.append(dt)
        self.t += dt


def test_wait_for_subscribers_gives_up_after_the_timeout() -> None:
    bus, clock = InProcessTransport(), _Clock()
    found = wait_for_subscribers(
        bus, GOAL_TOPIC, POSE_STAMPED, 0.5, poll_s=0.2, clock=clock, sleep=clock.sleep
    )
    assert found == ()
    assert clock.t == pytest.approx(0.5) and clock.sleeps == pytest.approx([0.2, 0.2, 0.1])


def test_wait_for_subscribers_returns_as_soon_as_one_matches() -> None:
    bus, clock = InProcessTransport(), _Clock()
    bus.subscribe(WAYPOINTS_TOPIC, PATH, lambda _d, _s: None)  # another topic: not a match
    found = wait_for_subscribers(
        bus, GOAL_TOPIC, POSE_STAMPED, 0.3, poll_s=0.1, clock=clock, sleep=clock.sleep
    )
    assert found == ()
    sub = bus.subscribe(GOAL_TOPIC, POSE_STAMPED, lambda _d, _s: None)
    assert wait_for_subscribers(bus, GOAL_TOPIC, POSE_STAMPED, 5.0, clock=clock, sleep=clock.sleep) == (
        "in-process subscription 1",
    )
    sub.close()
    assert wait_for_subscribers(bus, GOAL_TOPIC, POSE_STAMPED, 0.0, clock=clock, sleep=clock.sleep) == ()


def test_wait_for_subscribers_can_wait_for_several() -> None:
    bus, clock = InProcessTransport(), _Clock()
    bus.subscribe(GOAL_TOPIC, POSE_STAMPED, lambda _d, _s: None)
    one = wait_for_subscribers(bus, GOAL_TOPIC, POSE_STAMPED, 0.4, count=2, clock=clock, sleep=clock.sleep)
    assert one == ("in-process subscription 1",) and clock.t == pytest.approx(0.4)  # waited it out
    bus.subscribe(GOAL_TOPIC, POSE_STAMPED, lambda _d, _s: None)
    clock.t = 0.0
    two = wait_for_subscribers(bus, GOAL_TOPIC, POSE_STAMPED, 9.0, count=2, clock=clock, sleep=clock.sleep)
    assert len(two) == 2 and clock.t == 0.0
    with pytest.raises(TransportError, match="subscriber count 0"):
        wait_for_subscribers(bus, GOAL_TOPIC, POSE_STAMPED, 1.0, count=0)


def test_wait_for_subscribers_refuses_what_it_cannot_answer() -> None:
    class _Deaf:
        def publish(self, topic: str, msgtype: str, cdr_bytes: bytes, stamp_ns: int) -> None: ...
        def subscribe(self, topic: str, msgtype: str, callback: object) -> object: ...
        def advertise(self, topic: str, msgtype: str) -> None: ...
        def close(self) -> None: ...

    with pytest.raises(TransportError, match="_Deaf: cannot tell whether anyone subscribes to /goal_pose"):
        wait_for_subscribers(_Deaf(), GOAL_TOPIC, POSE_STAMPED, 1.0)  # type: ignore[arg-type]
    with pytest.raises(TransportError, match="timeout nan"):
        wait_for_subscribers(InProcessTransport(), GOAL_TOPIC, POSE_STAMPED, float("nan"))


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_a_bad_timeout_is_bad_input(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["send-waypoint", "1", "0", "--timeout", value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--timeout: expected positive seconds" in err


# ------------------------------------------------------------------------------------------- zenoh


@pytest.fixture
def zenoh_listener() -> Iterator[tuple[str, GoalInbox]]:
    """A router on a free loopback port whose node ``/goal_listener`` takes goals (as a robot does)."""
    pytest.importorskip("zenoh", reason="eclipse-zenoh not installed")
    from omniant.rosio.zenoh_transport import ZenohTransport

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    hub = ZenohTransport(mode="router", listen=[endpoint], connect=[], node_name="goal_listener")
    inbox = GoalInbox().subscribe(hub)
    try:
        yield endpoint, inbox
    finally:
        inbox.close()
        hub.close()


def _settle(inbox: GoalInbox, accepted: int, within_s: float = 5.0) -> None:
    deadline = time.monotonic() + within_s
    while inbox.accepted < accepted and time.monotonic() < deadline:
        time.sleep(0.02)


def test_zenoh_nobody_listening_exits_1_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("zenoh", reason="eclipse-zenoh not installed")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"  # nothing listens there
    t0 = time.monotonic()
    assert main(["send-waypoint", "1.0", "0.5", "--connect", endpoint, "--timeout", "0.5"]) == 1
    assert time.monotonic() - t0 < 10.0
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and "no subscriber on /goal_pose within 0.5 s" in err
    assert "nothing sent" in err


def test_zenoh_a_subscriber_receives_the_goal_and_is_named(
    zenoh_listener: tuple[str, GoalInbox], capsys: pytest.CaptureFixture[str]
) -> None:
    endpoint, inbox = zenoh_listener
    argv = ["send-waypoint", "1.0", "0.5", "--connect", endpoint, "--timeout", "10", "--repeat", "2"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "sent goal (1.000, 0.500) m on /goal_pose 2 times to /goal_listener" in out
    _settle(inbox, 1)
    assert inbox.accepted == 1 and inbox.duplicates == 1
    np.testing.assert_array_equal(inbox.take(), [[1.0, 0.5]])


def test_zenoh_waits_for_as_many_subscribers_as_asked(
    zenoh_listener: tuple[str, GoalInbox], capsys: pytest.CaptureFixture[str]
) -> None:
    """A recording launch's recorder subscribes to goals too: --subscribers 2 waits for the planner."""
    from omniant.rosio.zenoh_transport import ZenohTransport

    endpoint, inbox = zenoh_listener
    argv = ["send-waypoint", "1.0", "0.5", "--connect", endpoint, "--subscribers", "2", "--repeat", "1"]
    assert main([*argv, "--timeout", "1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "only 1 of 2 subscribers on /goal_pose within 1 s" in err
    assert "/goal_listener); nothing sent" in err and inbox.accepted == 0
    with ZenohTransport(mode="peer", connect=[endpoint], node_name="planner") as planner:
        second = GoalInbox().subscribe(planner)
        assert main([*argv, "--timeout", "10"]) == 0
        assert "1 times to /goal_listener, /planner" in capsys.readouterr().out
        _settle(second, 1)
        assert second.accepted == 1
        second.close()
    with pytest.raises(SystemExit):
        main(["send-waypoint", "1", "0", "--subscribers", "x"])
    assert main(["send-waypoint", "1", "0", "--subscribers", "0"]) == 2


def test_zenoh_a_route_needs_a_subscriber_on_waypoints(
    zenoh_listener: tuple[str, GoalInbox], capsys: pytest.CaptureFixture[str]
) -> None:
    endpoint, inbox = zenoh_listener
    argv = ["send-waypoint", "1.0", "0.5", "--then", "2.0,0.0", "--connect", endpoint, "--repeat", "1"]
    assert main(argv) == 0
    assert "sent route (1.000, 0.500), (2.000, 0.000) m on /waypoints 1 times to /goal_listener" in (
        capsys.readouterr().out
    )
    _settle(inbox, 1)
    np.testing.assert_array_equal(inbox.take(), [[1.0, 0.5], [2.0, 0.0]])


def test_zenoh_a_subscriber_of_another_topic_is_not_a_listener(capsys: pytest.CaptureFixture[str]) -> None:
    """Only /waypoints is subscribed: a single goal (/goal_pose) has nobody to go to."""
    pytest.importorskip("zenoh", reason="eclipse-zenoh not installed")
    from omniant.rosio.zenoh_transport import ZenohTransport

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    with ZenohTransport(mode="router", listen=[endpoint], connect=[], node_name="routes_only") as hub:
        hub.subscribe(WAYPOINTS_TOPIC, PATH, lambda _d, _s: None)
        hub.subscribe(GOAL_TOPIC, PATH, lambda _d, _s: None)  # the right topic, the wrong type
        assert main(["send-waypoint", "1.0", "0.5", "--connect", endpoint, "--timeout", "1"]) == 1
    assert "no subscriber on /goal_pose within 1 s" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------- DDS


def test_dds_both_outcomes(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("cyclonedds", reason="cyclonedds not installed (pip install 'omniant[dds]')")
    from omniant.rosio.dds_transport import DdsTransport

    argv = ["send-waypoint", "1.0", "0.5", "--transport", "dds", "--domain", str(DDS_DOMAIN)]
    assert main([*argv, "--timeout", "0.5"]) == 1
    assert "no subscriber on /goal_pose within 0.5 s (DDS domain 211)" in capsys.readouterr().err
    with DdsTransport(domain_id=DDS_DOMAIN) as robot:
        inbox = GoalInbox().subscribe(robot)
        assert main([*argv, "--timeout", "10", "--repeat", "2"]) == 0
        out = capsys.readouterr().out
        assert "sent goal (1.000, 0.500) m on /goal_pose 2 times to a DDS reader of participant " in out
        _settle(inbox, 1)
        assert inbox.accepted == 1
        np.testing.assert_array_equal(inbox.take(), [[1.0, 0.5]])
        inbox.close()
