"""Goals from another shell: ``/goal_pose`` (``geometry_msgs/msg/PoseStamped``, one goal) and
``/waypoints`` (``nav_msgs/msg/Path``, a route of several) into a running controller.

ROS 2's convention for "go here" is a ``PoseStamped`` on ``/goal_pose`` (what RViz's *2D Goal Pose*
tool publishes). :class:`GoalInbox` subscribes to it, validates each sample on the transport's thread
and keeps the newest accepted goal until the control loop takes it (:meth:`GoalInbox.take`) at the
start of its next cycle and hands it to ``Controller.set_waypoints`` (:meth:`GoalInbox.apply`), so
the controller is only ever touched by the loop thread.

Validation rule (:class:`GoalLimits`), in this order; a sample that fails is counted in
``rejected[reason]`` and otherwise ignored, never raised:

- ``undecodable``: the bytes do not decode as a ``PoseStamped``;
- ``not_finite``: ``position.x`` or ``position.y`` is NaN or infinite;
- ``out_of_bound``: ``|x|`` or ``|y|`` exceeds ``bound_m`` (100 m by default; the robot's world is
  a room, not a map);
- ``stale``: ``header.stamp`` is zero (unset), or older than the newest accepted goal's stamp.

A ``Path`` on ``/waypoints`` is checked the same way: its ``header.stamp``, and every pose's ``x``
and ``y`` (``empty``: a path without poses; at most ``max_waypoints``, 100, else ``out_of_bound``);
accepted, its poses in order replace the waypoints. Goals and paths share one stamp order: the
newest accepted of either wins.

A sample whose stamp equals the newest accepted one is a repeat of that goal (``omniant
send-waypoint`` sends each goal several times so a late subscriber gets it): counted in
``duplicates``, not re-applied. Stamps are compared only with each other, never with the robot's
clock, so the sender's and the robot's clocks need not agree (assumption: one sender, whose clock is
monotonic over a run). The goal's ``(x, y)`` is taken in the controller's world frame (the start
pose's frame on the real robot); ``frame_id`` and the orientation are ignored (assumption: the
controller follows positions only).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Final

import numpy as np
from rosbags.typesys.stores import ros2_jazzy as _store

from omniant.core.errors import ConfigError
from omniant.core.types import FloatArray
from omniant.rosio.messages import Point, Pose, Quaternion, cdr, from_cdr, header
from omniant.rosio.transport import MatchingTransport, Subscription, Transport, TransportError

if TYPE_CHECKING:
    from omniant.runtime.robot import Runtime

__all__ = [
    "GOAL_TOPIC",
    "PATH",
    "PLAN_TOPIC",
    "POSE_STAMPED",
    "REJECT_REASONS",
    "WAYPOINTS_TOPIC",
    "GoalInbox",
    "GoalLimits",
    "goal_cdr",
    "goal_to_msg",
    "path_cdr",
    "path_to_msg",
    "wait_for_subscribers",
]

POSE_STAMPED: Final = "geometry_msgs/msg/PoseStamped"
GOAL_TOPIC: Final = "/goal_pose"
REJECT_REASONS: Final = ("undecodable", "empty", "not_finite", "out_of_bound", "stale")
PATH: Final = "nav_msgs/msg/Path"
WAYPOINTS_TOPIC: Final = "/waypoints"
PLAN_TOPIC: Final = "/plan"
"""Where the planner publishes the route it follows (``nav_msgs/msg/Path``, as nav2 does)."""
MAX_WAYPOINTS: Final = 100
Path = _store.nav_msgs__msg__Path
PoseStamped = _store.geometry_msgs__msg__PoseStamped
_NS_PER_S: Final = 1_000_000_000


@dataclass(frozen=True, slots=True)
class GoalLimits:
    """What an incoming goal must satisfy: ``|x|, |y| <= bound_m`` (metres)."""

    bound_m: float = 100.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bound_m) and self.bound_m > 0.0):
            raise ConfigError(
                "goal bound", f"expected a positive finite number of metres, got {self.bound_m}"
            )


def goal_to_msg(x: float, y: float, stamp_s: float, frame_id: str = "odom") -> Any:
    """``geometry_msgs/msg/PoseStamped`` at ``(x, y)`` (metres), identity orientation, stamped ``stamp_s``."""
    return PoseStamped(
        header=header(stamp_s, frame_id),
        pose=Pose(
            position=Point(x=float(x), y=float(y), z=0.0),
            orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
        ),
    )


def goal_cdr(x: float, y: float, stamp_s: float, frame_id: str = "odom") -> bytes:
    """CDR bytes of :func:`goal_to_msg`."""
    return cdr(goal_to_msg(x, y, stamp_s, frame_id), POSE_STAMPED)


def path_to_msg(points: FloatArray, stamp_s: float, frame_id: str = "odom") -> Any:
    """``nav_msgs/msg/Path`` through ``points`` ``(W, 2)`` (metres), each pose stamped ``stamp_s``
    with the identity orientation."""
    xy = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    poses = [goal_to_msg(x, y, stamp_s, frame_id) for x, y in xy]
    return Path(header=header(stamp_s, frame_id), poses=poses)


def path_cdr(points: FloatArray, stamp_s: float, frame_id: str = "odom") -> bytes:
    """CDR bytes of :func:`path_to_msg`."""
    return cdr(path_to_msg(points, stamp_s, frame_id), PATH)


def wait_for_subscribers(
    transport: Transport,
    topic: str,
    msgtype: str,
    timeout_s: float,
    *,
    count: int = 1,
    poll_s: float = 0.05,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> tuple[str, ...]:
    """Who would receive ``msgtype`` on ``topic`` from ``transport``: their descriptions
    (:meth:`~omniant.rosio.transport.MatchingTransport.matched_subscribers`) as soon as there are at
    least ``count``, polled every ``poll_s``; after ``timeout_s``, those there are (maybe fewer, maybe
    none).

    What ``omniant send-waypoint`` asks before it sends: a goal published with no one listening is
    lost without a trace. ``count`` is ``ros2 topic pub --wait-matching-subscriptions``: a launch
    that records subscribes to goals too, so its planner is the second subscriber. Raises
    :class:`TransportError` for a transport that cannot tell, a ``timeout_s`` that is not a finite
    number >= 0 or a ``count`` below 1."""
    if not (isinstance(timeout_s, int | float) and math.isfinite(timeout_s) and timeout_s >= 0.0):
        raise TransportError(f"timeout {timeout_s!r}: need a finite number of seconds >= 0")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise TransportError(f"subscriber count {count!r}: need an integer >= 1")
    if not isinstance(transport, MatchingTransport):
        raise TransportError(f"{type(transport).__name__}: cannot tell whether anyone subscribes to {topic}")
    deadline = clock() + float(timeout_s)
    while True:
        found = transport.matched_subscribers(topic, msgtype)
        left = deadline - clock()
        if len(found) >= count or left <= 0.0:
            return found
        sleep(min(poll_s, left))


@dataclass
class GoalInbox:
    """Validated goals waiting for the control loop (module docstring for the rule).

    ``offer`` may be called from any thread (it is the transport callback); ``take`` / ``apply`` from
    the loop thread. Counters: ``accepted``, ``applied``, ``duplicates``, ``rejected[reason]``.
    """

    limits: GoalLimits = field(default_factory=GoalLimits)
    accepted: int = 0
    applied: int = 0
    duplicates: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECT_REASONS, 0))
    last_goal: tuple[float, float] | None = None
    _newest_ns: int = 0
    _pending: FloatArray | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _sub: Subscription | None = field(default=None, repr=False)
    _path_sub: Subscription | None = field(default=None, repr=False)

    @property
    def total_rejected(self) -> int:
        return sum(self.rejected.values())

    def _reject(self, reason: str) -> str:
        self.rejected[reason] += 1
        return reason

    def offer(self, data: bytes, _stamp_ns: int = 0) -> str:
        """Validate one ``PoseStamped`` sample; returns ``accepted``, ``duplicate`` or the reject reason."""
        with self._lock:
            try:
                msg: Any = from_cdr(data, POSE_STAMPED)
                points = [(float(msg.pose.position.x), float(msg.pose.position.y))]
                stamp = int(msg.header.stamp.sec) * _NS_PER_S + int(msg.header.stamp.nanosec)
            except Exception:  # any malformed payload is a rejection, never a crash
                return self._reject("undecodable")
            return self._accept(points, stamp)

    def offer_path(self, data: bytes, _stamp_ns: int = 0) -> str:
        """Validate one ``nav_msgs/msg/Path`` sample (a route); same answers as :meth:`offer`."""
        with self._lock:
            try:
                msg: Any = from_cdr(data, PATH)
                points = [(float(p.pose.position.x), float(p.pose.position.y)) for p in msg.poses]
                stamp = int(msg.header.stamp.sec) * _NS_PER_S + int(msg.header.stamp.nanosec)
            except Exception:  # any malformed payload is a rejection, never a crash
                return self._reject("undecodable")
            if not points:
                return self._reject("empty")
            if len(points) > MAX_WAYPOINTS:
                return self._reject("out_of_bound")
            return self._accept(points, stamp)

    def _accept(self, points: list[tuple[float, float]], stamp: int) -> str:
        xy = np.array(points, dtype=np.float64).reshape(-1, 2)
        if not np.all(np.isfinite(xy)):
            return self._reject("not_finite")
        if np.any(np.abs(xy) > self.limits.bound_m):
            return self._reject("out_of_bound")
        if stamp <= 0 or stamp < self._newest_ns:
            return self._reject("stale")
        if stamp == self._newest_ns:
            self.duplicates += 1
            return "duplicate"
        self._newest_ns = stamp
        self._pending = xy
        self.accepted += 1
        return "accepted"

    def take(self) -> FloatArray | None:
        """The newest accepted goal or route not yet taken, as waypoints ``(W, 2)``, or None."""
        with self._lock:
            goal, self._pending = self._pending, None
        return goal

    def apply(self, runtime: Runtime) -> None:
        """``before_cycle`` hook of :class:`omniant.runtime.robot.Runtime`: set the pending goal."""
        wps = self.take()
        if wps is not None:
            runtime.controller.set_waypoints(wps)
            self.applied += 1
            self.last_goal = (float(wps[-1, 0]), float(wps[-1, 1]))

    def subscribe(self, transport: Transport) -> GoalInbox:
        """Subscribe :meth:`offer` to ``/goal_pose`` and :meth:`offer_path` to ``/waypoints`` on
        ``transport``; returns self."""

        def on_sample(data: bytes, stamp_ns: int) -> None:
            self.offer(data, stamp_ns)

        def on_path(data: bytes, stamp_ns: int) -> None:
            self.offer_path(data, stamp_ns)

        self._sub = transport.subscribe(GOAL_TOPIC, POSE_STAMPED, on_sample)
        self._path_sub = transport.subscribe(WAYPOINTS_TOPIC, PATH, on_path)
        return self

    def close(self) -> None:
        for sub in (self._sub, self._path_sub):
            if sub is not None:
                sub.close()
        self._sub = self._path_sub = None

    def summary(self) -> str:
        """``goals accepted A, applied P, duplicates D, rejected R (reason n, ...)``."""
        parts = ", ".join(f"{k} {v}" for k, v in self.rejected.items() if v)
        return (
            f"goals accepted {self.accepted}, applied {self.applied}, duplicates {self.duplicates}, "
            f"rejected {self.total_rejected}" + (f" ({parts})" if parts else "")
        )
