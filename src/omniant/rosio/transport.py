"""Transports: how serialised ROS 2 messages travel between nodes, behind one small interface.

A transport moves CDR bytes (``omniant.rosio.messages.cdr``) of a ROS 2 type on a topic, each with a
source stamp in integer nanoseconds. It does not serialise: nodes hand it bytes, subscribers get
bytes back, so the same node code runs over any transport.

- ``InProcessTransport`` (``"inprocess"``, the default): one process, synchronous, deterministic.
  ``publish`` delivers to every matching subscriber before it returns, in publish order (a publish
  made from inside a callback is queued behind the one being delivered), subscribers in the order they
  subscribed. On a transient-local topic (``/tf_static``) it keeps the last ``depth`` samples and
  hands them to a subscriber when it subscribes, as a DDS writer does for a late reader.
- ``ZenohTransport`` (``"zenoh"``, ``omniant.rosio.zenoh_transport``): rmw_zenoh's key expressions and
  attachments, so ROS 2 nodes on ``rmw_zenoh_cpp`` see the data. Needs the optional ``eclipse-zenoh``
  package (``pip install 'omniant[zenoh]'``).
- ``DdsTransport`` (``"dds"``, ``omniant.rosio.dds_transport``): Cyclone DDS with rmw_cyclonedds' topic
  and type names (``rt/scan``, ``sensor_msgs::msg::dds_::LaserScan_``) and ROS QoS (:func:`qos_for`).
  Needs the optional ``cyclonedds`` package (``pip install 'omniant[dds]'``; no aarch64 wheel).

``omniant.rosio.transport_factory.open_transport(name, **options)`` builds one by name (a module of its
own so that this one, which the Zenoh and DDS transports build on, imports neither of them).
"""

from __future__ import annotations

import re
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final, Protocol, runtime_checkable

from omniant.core.errors import OmniantError

__all__ = [
    "SENSOR_DATA",
    "SYSTEM_DEFAULT",
    "TF_DYNAMIC",
    "TF_STATIC",
    "Callback",
    "InProcessTransport",
    "MatchingTransport",
    "QosProfile",
    "Subscription",
    "Transport",
    "TransportError",
    "check_msgtype",
    "check_stamp",
    "check_topic",
    "qos_for",
]

Callback = Callable[[bytes, int], None]
"""A subscriber's callback: ``callback(cdr_bytes, stamp_ns)``."""

_INT64_MIN: Final = -(1 << 63)
_INT64_MAX: Final = (1 << 63) - 1
_TOPIC_RE: Final = re.compile(r"^/[A-Za-z_~{][A-Za-z0-9_/{}~]*$")
_MSGTYPE_RE: Final = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/msg/[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True, slots=True)
class QosProfile:
    """The ROS 2 QoS a topic is published and subscribed with (the fields rmw implementations map).

    ``reliability`` ``"reliable"`` | ``"best_effort"``; ``durability`` ``"volatile"`` |
    ``"transient_local"``; history is always keep-last ``depth``.
    """

    reliability: str
    durability: str
    depth: int


SYSTEM_DEFAULT: Final = QosProfile("reliable", "volatile", 10)
"""rclcpp's default profile (``rmw_qos_profile_default``): reliable, volatile, keep-last 10."""
SENSOR_DATA: Final = QosProfile("best_effort", "volatile", 5)
"""``rmw_qos_profile_sensor_data``: best effort, volatile, keep-last 5 (what ROS LIDAR drivers use)."""
TF_DYNAMIC: Final = QosProfile("reliable", "volatile", 100)
"""tf2_ros' ``DynamicBroadcasterQoS`` (``/tf``): reliable, volatile, keep-last 100 (ros2/geometry2
``tf2_ros/include/tf2_ros/qos.hpp``)."""
TF_STATIC: Final = QosProfile("reliable", "transient_local", 1)
"""tf2_ros' ``StaticBroadcasterQoS`` (``/tf_static``): reliable, transient local, keep-last 1: a
subscriber that joins later still gets the last message (same header)."""
_SENSOR_TOPICS: Final = frozenset({"/scan", "/radar/points", "/joint_states"})
_TOPIC_QOS: Final[dict[str, QosProfile]] = {"/tf": TF_DYNAMIC, "/tf_static": TF_STATIC}


def qos_for(topic: str) -> QosProfile:
    """The QoS omniant uses on ``topic``: sensor data on ``/scan``, ``/radar/points`` and
    ``/joint_states`` (a late or lost sample is replaced by the next one), tf2's profiles on ``/tf``
    and ``/tf_static`` (:data:`TF_DYNAMIC`, :data:`TF_STATIC`), the default elsewhere (commands,
    odometry, goals: every sample matters)."""
    if check_topic(topic) in _SENSOR_TOPICS:
        return SENSOR_DATA
    return _TOPIC_QOS.get(topic, SYSTEM_DEFAULT)


class TransportError(OmniantError):
    """A transport cannot be opened or used; the text names the bad value or the package to install."""


class Subscription(Protocol):
    """A live subscription; ``close()`` stops its callback (idempotent)."""

    def close(self) -> None: ...


class Transport(Protocol):
    """Moves CDR bytes of ROS 2 type ``msgtype`` (``pkg/msg/Name``) on ``topic`` (``/name``)."""

    def publish(self, topic: str, msgtype: str, cdr_bytes: bytes, stamp_ns: int) -> None:
        """Send one sample stamped ``stamp_ns`` (source time, integer nanoseconds)."""
        ...

    def subscribe(self, topic: str, msgtype: str, callback: Callback) -> Subscription:
        """Call ``callback(cdr_bytes, stamp_ns)`` for every sample of ``msgtype`` on ``topic``."""
        ...

    def advertise(self, topic: str, msgtype: str) -> None:
        """Declare now that this transport will publish ``msgtype`` on ``topic`` (idempotent): the
        ROS graph lists the publisher, and a DDS writer is matched before its first sample."""
        ...

    def close(self) -> None:
        """Release the transport and its subscriptions (idempotent)."""
        ...


@runtime_checkable
class MatchingTransport(Transport, Protocol):
    """A transport that can tell who would receive what it publishes (``omniant send-waypoint``)."""

    def matched_subscribers(self, topic: str, msgtype: str) -> tuple[str, ...]:
        """Declare the publisher of ``msgtype`` on ``topic`` if needed and describe, now, each
        subscriber it matches (a node name where the middleware tells it); ``()`` if none."""
        ...


def check_topic(topic: str) -> str:
    """``topic`` if it is an absolute ROS 2 topic name (``/scan``, ``/radar/points``), else TransportError."""
    if not isinstance(topic, str) or not _TOPIC_RE.match(topic) or topic.endswith("/") or "//" in topic:
        raise TransportError(f"topic {topic!r}: need an absolute ROS 2 name such as '/scan'")
    return topic


def check_msgtype(msgtype: str) -> str:
    """``msgtype`` if it reads ``pkg/msg/Name``, else TransportError."""
    if not isinstance(msgtype, str) or not _MSGTYPE_RE.match(msgtype):
        raise TransportError(f"message type {msgtype!r}: need 'pkg/msg/Name', e.g. 'geometry_msgs/msg/Twist'")
    return msgtype


def check_stamp(stamp_ns: int) -> int:
    """``stamp_ns`` if it is an int64 of nanoseconds, else TransportError."""
    if (
        isinstance(stamp_ns, bool)
        or not isinstance(stamp_ns, int)
        or not _INT64_MIN <= stamp_ns <= _INT64_MAX
    ):
        raise TransportError(f"stamp {stamp_ns!r}: need an int64 number of nanoseconds")
    return stamp_ns


class _InProcessSubscription:
    def __init__(self, owner: InProcessTransport, topic: str, callback: Callback) -> None:
        self._owner = owner
        self.topic = topic
        self.callback = callback
        self.active = True

    def close(self) -> None:
        if self.active:
            self.active = False
            self._owner._remove(self)


class InProcessTransport:
    """Synchronous, deterministic delivery inside one process.

    A topic keeps the type of its first publisher or subscriber; another type on it raises
    :class:`TransportError` (a ROS 2 graph would silently not match them). Samples published while a
    callback runs are queued and delivered after the current one, so every subscriber sees samples in
    publish order. An exception from a callback propagates to the publisher, and the queued samples are
    dropped (assumption: a failing node is a bug to surface, not to hide).
    """

    def __init__(self) -> None:
        self._subs: dict[str, list[_InProcessSubscription]] = {}
        self._types: dict[str, str] = {}
        self._queue: deque[tuple[str, bytes, int]] = deque()
        self._latched: dict[str, deque[tuple[bytes, int]]] = {}
        self._delivering = False
        self._closed = False

    def _check(self, topic: str, msgtype: str) -> None:
        if self._closed:
            raise TransportError("inprocess transport: used after close()")
        check_topic(topic)
        check_msgtype(msgtype)
        known = self._types.setdefault(topic, msgtype)
        if known != msgtype:
            raise TransportError(f"topic {topic!r}: carries {known!r}, not {msgtype!r}")

    def publish(self, topic: str, msgtype: str, cdr_bytes: bytes, stamp_ns: int) -> None:
        self._check(topic, msgtype)
        self._queue.append((topic, bytes(cdr_bytes), check_stamp(stamp_ns)))
        qos = qos_for(topic)
        if qos.durability == "transient_local":
            self._latched.setdefault(topic, deque(maxlen=qos.depth)).append(self._queue[-1][1:])
        if self._delivering:
            return
        self._delivering = True
        try:
            while self._queue:
                name, data, stamp = self._queue.popleft()
                for sub in list(self._subs.get(name, ())):
                    if sub.active:
                        sub.callback(data, stamp)
        finally:
            self._delivering = False
            self._queue.clear()

    def advertise(self, topic: str, msgtype: str) -> None:
        self._check(topic, msgtype)

    def matched_subscribers(self, topic: str, msgtype: str) -> tuple[str, ...]:
        """One ``"in-process subscription N"`` per open subscription on ``topic``."""
        self._check(topic, msgtype)
        return tuple(f"in-process subscription {k + 1}" for k in range(len(self._subs.get(topic, ()))))

    def subscribe(self, topic: str, msgtype: str, callback: Callback) -> Subscription:
        self._check(topic, msgtype)
        sub = _InProcessSubscription(self, topic, callback)
        self._subs.setdefault(topic, []).append(sub)
        for data, stamp in list(self._latched.get(topic, ())):  # transient local: what a late reader gets
            if sub.active:
                callback(data, stamp)
        return sub

    def _remove(self, sub: _InProcessSubscription) -> None:
        subs = self._subs.get(sub.topic, [])
        if sub in subs:
            subs.remove(sub)

    def close(self) -> None:
        for subs in list(self._subs.values()):
            for sub in list(subs):
                sub.close()
        self._closed = True

    def __enter__(self) -> InProcessTransport:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
