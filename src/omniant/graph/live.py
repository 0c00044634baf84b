"""Live messages: publish a running trial's cycles on a transport, and echo a topic.

``publishing_observer(transport)`` is an observer for ``omniant.trials.runner.simulate`` that
publishes every control cycle on ``/scan``, ``/radar/points``, ``/odom``, ``/cmd_vel``, ``/clusters``
and ``/tf`` (CDR bytes, stamped with the simulation time), and ``/tf_static`` once; given a
``wait_s``, it first waits (at most that long) for a subscriber to match, so a reader that discovers
the publisher late (DDS discovery takes about a second) still gets the whole run.
``runtime_publisher(transport)`` is the same for the robot runtime's ``on_cycle`` hook, stamped with
host time. ``echo`` subscribes to one topic and prints one line per message: what ``omniant echo
TOPIC`` shows.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Final, TextIO

from omniant.graph.goal import PATH, PLAN_TOPIC, POSE_STAMPED, path_to_msg
from omniant.rosio.messages import (
    JOINT_STATE,
    LASER_SCAN,
    MARKER_ARRAY,
    ODOMETRY,
    POINT_CLOUD2,
    TF_MESSAGE,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    TOPICS,
    TWIST,
    cycle_messages,
    from_cdr,
    static_transforms,
    transforms_from_msg,
    yaw_from_quaternion,
)
from omniant.rosio.messages import cdr as to_cdr
from omniant.rosio.transport import MatchingTransport, Transport, TransportError
from omniant.trials.runner import CycleRecord

if TYPE_CHECKING:
    from omniant.control.pipeline import ControlOutput
    from omniant.runtime.robot import Runtime


def _ns(t: float) -> int:
    return round(t * 1e9)


RUN_TOPICS: Final[dict[str, str]] = {**TOPICS, TF_TOPIC: TF_MESSAGE, TF_STATIC_TOPIC: TF_MESSAGE}
"""The topics every published trial sends (:func:`publishing_observer`; ``/tracks`` and ``/map``
too under ``navigation.planner: omniant``), and where it waits for a subscriber."""
SUBSCRIBER_WAIT_S: Final = 5.0
"""How long ``omniant run --publish dds`` waits for a subscriber before its first message."""
SETTLE_S: Final = 0.5
"""After the first subscriber matched, how long to let the rest of its readers (and other
subscribers) match before sending (a participant announces its readers together)."""


def wait_for_readers(
    transport: Transport,
    topics: dict[str, str],
    timeout_s: float,
    settle_s: float = SETTLE_S,
    clock: Callable[[], float] = time.monotonic,
) -> tuple[str, ...]:
    """Advertise every topic of ``topics`` (name -> type), then wait up to ``timeout_s`` until one
    of them has a matched subscriber, and ``settle_s`` more (within the bound) for the others; the
    topics with a subscriber when it returns. A transport that cannot tell (not a
    :class:`MatchingTransport`) is not waited for: ``()``."""
    for topic, msgtype in topics.items():
        transport.advertise(topic, msgtype)
    if not isinstance(transport, MatchingTransport):
        return ()
    deadline = clock() + timeout_s

    def matched() -> tuple[str, ...]:
        return tuple(t for t, m in topics.items() if transport.matched_subscribers(t, m))

    found = matched()
    while not found and clock() < deadline:
        time.sleep(0.02)
        found = matched()
    if found:
        time.sleep(max(0.0, min(settle_s, deadline - clock())))
        found = matched()
    return found


def _note(text: str) -> None:
    print(f"publishing: {text}", file=sys.stderr, flush=True)


def publishing_observer(
    transport: Transport,
    config: Any = None,
    *,
    wait_s: float = 0.0,
    on_wait: Callable[[str], None] | None = None,
    speed: float | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> Callable[[CycleRecord], None]:
    """An observer that publishes each control cycle's messages on ``transport``, and, given the
    trial's ``config`` (a ``TrialConfig``), ``/tf_static`` (its sensor mounts) once before the first
    cycle's. With ``wait_s > 0``, before the first message it waits (at most ``wait_s``) for a
    subscriber of any :data:`RUN_TOPICS` topic to match (:func:`wait_for_readers`), and tells
    ``on_wait(text)`` what it found (default: a line on stderr). With ``speed``, cycles go out paced
    to ``speed`` times real time by ``clock`` (the cycle at simulated time ``t`` not before
    ``(t - t_first) / speed`` seconds after the first): a best-effort reader (``/scan``, keep-last 5)
    drops samples that come in a burst faster than it takes them."""
    last_cloud: list[object] = [None]
    pending: list[bool] = [True]
    origin: list[float] = [0.0, 0.0]  # (first cycle's simulated time, the clock then)
    if speed is not None and not (math.isfinite(speed) and speed > 0.0):
        raise TransportError(f"publish speed {speed!r}: need a positive factor of real time")
    mounts = None
    if config is not None:
        from omniant.trials.config import sensor_layout

        layout = sensor_layout(config)
        mounts = (layout.lidar_mount, layout.radar_mount)

    def start(t: float) -> None:
        pending[0] = False
        if wait_s > 0.0:
            t0 = time.monotonic()
            found = wait_for_readers(transport, RUN_TOPICS, wait_s)
            took = time.monotonic() - t0
            text = (
                f"subscribers on {', '.join(found)} after {took:.1f} s"
                if found
                else f"no subscriber within {wait_s:g} s; publishing anyway"
            )
            (on_wait or _note)(text)
        if mounts is not None:
            transport.publish(TF_STATIC_TOPIC, TF_MESSAGE, to_cdr(static_transforms(t, *mounts)), _ns(t))

    def observe(rec: CycleRecord) -> None:
        if pending[0]:
            start(rec.t)
            origin[:] = [rec.t, clock()]
        elif speed is not None:
            time.sleep(max(0.0, origin[1] + (rec.t - origin[0]) / speed - clock()))
        cloud = rec.cloud if rec.cloud is not last_cloud[0] else None
        last_cloud[0] = rec.cloud if rec.cloud is not None else last_cloud[0]
        ns = _ns(rec.t)
        for topic, msgtype, msg in cycle_messages(rec.t, rec.scan, cloud, rec.output):
            transport.publish(topic, msgtype, to_cdr(msg), ns)

    return observe


Sink = Callable[[str, str, object, float], None]
"""Where a runtime hook puts each message: ``sink(topic, msgtype, msg, stamp_s)``."""


def runtime_hook(
    sink: Sink, clock: Callable[[], float] = time.time
) -> Callable[[Runtime, ControlOutput | None], None]:
    """An ``on_cycle`` hook for :class:`omniant.runtime.robot.Runtime` giving each cycle's messages
    to ``sink``: the newest ``/scan`` and ``/radar/points`` the runtime read (each one once, when it
    is new), and, after a cycle that stepped the controller, ``/odom`` (its pose estimate and twist),
    ``/cmd_vel`` and ``/clusters``; every message stamped ``clock()`` (host time, seconds), the ROS
    convention. Assumption: the scan/cloud given is the newest read, which the controller used
    unless it was stale (the runtime stops the motors then). The route the controller follows goes
    on ``/plan`` (``nav_msgs/msg/Path``) at the first cycle and whenever it changed (a goal from
    another shell), with the cycle's stamp, so a replay applies it at the same cycle. At the first
    cycle, before anything else, ``/tf_static`` (the controller's sensor mounts) goes once."""
    last: dict[str, object] = {"scan": None, "cloud": None, "route": None, "static": None}

    def on_cycle(runtime: Runtime, out: ControlOutput | None) -> None:
        t = clock()
        if last["static"] is None:
            c = runtime.controller
            last["static"] = static = static_transforms(t, c.lidar_mount, c.radar_mount)
            sink(TF_STATIC_TOPIC, TF_MESSAGE, static, t)
        route = runtime.controller.follower.waypoints
        if route is not last["route"]:
            last["route"] = route
            sink(PLAN_TOPIC, PATH, path_to_msg(route, t), t)
        scan = runtime.scan if runtime.scan is not last["scan"] else None
        cloud = runtime.cloud if runtime.cloud is not last["cloud"] else None
        last["scan"] = runtime.scan if runtime.scan is not None else last["scan"]
        last["cloud"] = runtime.cloud if runtime.cloud is not None else last["cloud"]
        for topic, msgtype, msg in cycle_messages(t, scan, cloud, out):
            sink(topic, msgtype, msg, t)

    return on_cycle


def runtime_publisher(
    transport: Transport, clock: Callable[[], float] = time.time
) -> Callable[[Runtime, ControlOutput | None], None]:
    """:func:`runtime_hook` publishing on ``transport`` (CDR bytes, stamped in nanoseconds)."""

    def publish(topic: str, msgtype: str, msg: object, t: float) -> None:
        transport.publish(topic, msgtype, to_cdr(msg), _ns(t))

    return runtime_hook(publish, clock)


def runtime_recorder(
    recorder: Any, clock: Callable[[], float] = time.time
) -> Callable[[Runtime, ControlOutput | None], None]:
    """:func:`runtime_hook` writing to ``recorder`` (an open
    :class:`omniant.rosio.record.McapRecorder`)."""
    return runtime_hook(recorder.write, clock)


def describe(msgtype: str, data: bytes) -> str:
    """A one-line human summary of a CDR message of type ``msgtype``."""
    msg: Any = from_cdr(data, msgtype)
    if msgtype == LASER_SCAN:
        finite = [r for r in msg.ranges if math.isfinite(r)]
        nearest = f"{min(finite):.3f} m" if finite else "none"
        return f"LaserScan {len(msg.ranges)} beams, {len(finite)} returns, nearest {nearest}"
    if msgtype == POINT_CLOUD2:
        return f"PointCloud2 {msg.width * msg.height} points"
    if msgtype == ODOMETRY:
        p = msg.pose.pose
        yaw = yaw_from_quaternion(p.orientation)
        return f"Odometry x {p.position.x:+.3f} m, y {p.position.y:+.3f} m, yaw {math.degrees(yaw):+.1f} deg"
    if msgtype == TWIST:
        return f"Twist vx {msg.linear.x:+.3f} m/s, vy {msg.linear.y:+.3f} m/s, wz {msg.angular.z:+.3f} rad/s"
    if msgtype == MARKER_ARRAY:
        return f"MarkerArray {len(msg.markers)} markers"
    if msgtype == POSE_STAMPED:
        p = msg.pose.position
        return f"PoseStamped x {p.x:+.3f} m, y {p.y:+.3f} m in {msg.header.frame_id!r}"
    if msgtype == PATH:
        pts = ", ".join(f"({q.pose.position.x:+.2f}, {q.pose.position.y:+.2f})" for q in msg.poses[:5])
        more = f", ... {len(msg.poses)} in all" if len(msg.poses) > 5 else ""
        return f"Path {len(msg.poses)} poses: {pts}{more}"
    if msgtype == TF_MESSAGE:
        parts = [
            f"{parent}->{child} ({p[0]:+.3f}, {p[1]:+.3f}, {math.degrees(p[2]):+.1f} deg)"
            for parent, child, p in transforms_from_msg(msg)
        ]
        return f"TFMessage {len(parts)} transforms: {', '.join(parts)}"
    if msgtype == JOINT_STATE:
        angles = ", ".join(f"{n} {v:+.3f}" for n, v in zip(msg.name, msg.position, strict=False))
        return f"JointState {angles} rad"
    return f"{msgtype} {len(data)} bytes"


def echo(transport: Transport, topic: str, *, count: int, timeout_s: float, out: TextIO) -> int:
    """Print up to ``count`` messages of ``topic`` (one line each) within ``timeout_s``; returns how
    many were printed. Messages that do not decode are reported on their line, never raised."""
    from omniant.graph.nodes import GRAPH_TOPICS

    msgtype = GRAPH_TOPICS.get(topic)
    if msgtype is None:
        raise TransportError(f"echo {topic!r}: unknown topic; known: {', '.join(sorted(GRAPH_TOPICS))}")
    done = threading.Event()
    lock = threading.Lock()
    seen = [0]

    def on_sample(data: bytes, stamp_ns: int) -> None:
        with lock:
            if seen[0] >= count:
                return
            seen[0] += 1
            try:
                text = describe(msgtype, data)
            except Exception as exc:  # a bad sample is reported, not fatal
                text = f"undecodable {msgtype} ({len(data)} bytes): {exc}"
            print(f"{topic} t={stamp_ns / 1e9:.3f} s: {text}", file=out, flush=True)
            if seen[0] >= count:
                done.set()

    sub = transport.subscribe(topic, msgtype, on_sample)
    try:
        deadline = time.monotonic() + timeout_s
        while not done.is_set() and time.monotonic() < deadline:
            done.wait(0.05)
    finally:
        sub.close()
    return seen[0]
