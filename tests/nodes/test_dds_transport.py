"""Cyclone DDS transport: rmw_cyclonedds' names, rosbags' bytes, ROS QoS, loopback, two processes.

No ``from __future__ import annotations``: cyclonedds reads the IDL classes' annotations at runtime.
"""

import json
import math
import os
import queue
import subprocess
import sys
import textwrap
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds is not installed (pip install 'omniant[dds]')")

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from omniant.core.types import Clusters, LaserScan, RadarPointCloud
from omniant.graph.goal import goal_cdr, path_cdr
from omniant.rosio import dds_transport as dt
from omniant.rosio.messages import (
    LASER_SCAN,
    MARKER_ARRAY,
    ODOMETRY,
    POINT_CLOUD2,
    TWIST,
    TYPESTORE,
    cdr,
    clusters_to_markers,
    from_cdr,
    header,
    laser_scan_to_msg,
    odometry_to_msg,
    point_cloud_to_msg,
    twist_to_msg,
)
from omniant.rosio.transport import (
    SENSOR_DATA,
    SYSTEM_DEFAULT,
    QosProfile,
    TransportError,
)
from omniant.rosio.transport_factory import open_transport

JOINT_STATE = "sensor_msgs/msg/JointState"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TYPES = {
    "/scan": LASER_SCAN,
    "/radar/points": POINT_CLOUD2,
    "/joint_states": JOINT_STATE,
    "/odom": ODOMETRY,
    "/cmd_vel": TWIST,
    "/goal_pose": POSE_STAMPED,
    "/waypoints": "nav_msgs/msg/Path",
    "/clusters": MARKER_ARRAY,
}
"""Every ROS type omniant puts on a topic, on its topic (three of them best effort, five reliable)."""
DOMAIN = 100 + os.getpid() % 120  # a domain of this test run only: concurrent runs do not cross-talk


def sample_messages(seed: int) -> dict[str, bytes]:
    """rosbags' CDR bytes of one seeded random message per topic of ``TYPES``."""
    rng = np.random.default_rng(seed)
    n = 17
    ranges = rng.uniform(0.02, 5.6, n)
    ranges[3] = math.inf
    scan = LaserScan(1.25, "laser", -2.09, 2.09, 4.18 / (n - 1), 9.8e-5, 0.1, 0.02, 5.6, ranges)
    cloud = RadarPointCloud(
        1.25, "radar", rng.normal(size=(5, 3)), rng.normal(size=5), rng.uniform(0, 30, 5), 3
    )
    clusters = Clusters(
        centroid=rng.normal(size=(2, 2)),
        radius=rng.uniform(0.05, 0.3, 2),
        velocity=rng.normal(size=(2, 2)),
        has_velocity=np.array([True, False]),
    )
    joints = TYPESTORE.get_msgdef(JOINT_STATE).cls(
        header=header(1.25, "base_link"),
        name=["wheel_1_joint", "wheel_2_joint", "wheel_3_joint"],
        position=rng.normal(size=3),
        velocity=rng.normal(size=3),
        effort=np.zeros(0),
    )
    out = {
        "/scan": cdr(laser_scan_to_msg(scan), LASER_SCAN),
        "/radar/points": cdr(point_cloud_to_msg(cloud), POINT_CLOUD2),
        "/joint_states": cdr(joints, JOINT_STATE),
        "/odom": cdr(odometry_to_msg(1.25, rng.normal(size=3), rng.normal(size=3)), ODOMETRY),
        "/cmd_vel": cdr(twist_to_msg(rng.normal(size=3)), TWIST),
        "/goal_pose": goal_cdr(*rng.normal(size=2), 1.25),
        "/waypoints": path_cdr(rng.normal(size=(3, 2)), 1.25),
        "/clusters": cdr(clusters_to_markers(clusters, 1.25), MARKER_ARRAY),
    }
    assert set(out) == set(TYPES)
    assert {len(d) % 4 for d in out.values()} != {0}, "some sample must need wire padding"
    return out


WARMUP = 0
"""Stamp of the samples sent while discovery completes; a late one may still arrive after them."""


def wait_for(q: queue.Queue[Any], timeout_s: float = 3.0) -> Any:
    """The next entry of ``q`` that is not a warm-up sample (stamp last, or the entry itself)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            entry = q.get(timeout=max(deadline - time.monotonic(), 0.0))
        except queue.Empty:
            pytest.fail(f"no sample within {timeout_s} s")
        if (entry[-1] if isinstance(entry, tuple) else entry) != WARMUP:
            return entry


def drain(q: queue.Queue[Any]) -> list[Any]:
    out = []
    while not q.empty():
        out.append(q.get())
    return out


def until_received(publish: Callable[[], None], q: queue.Queue[Any], timeout_s: float = 5.0) -> None:
    """Publish (stamped ``WARMUP``) until the first sample arrives: a new DDS writer is discovered
    asynchronously, and what it wrote before may be lost or, when reliable, arrive late."""
    deadline = time.monotonic() + timeout_s
    while q.empty():
        assert time.monotonic() < deadline, f"nothing received within {timeout_s} s"
        publish()
        time.sleep(0.01)
    time.sleep(0.05)
    drain(q)


# --- hand-written IDL: the slow, obviously right twin of idl_type ----------------------------------


@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_
    frame_id: str


@dataclass
class LaserScan_(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    header: Header_
    angle_min: float32
    angle_max: float32
    angle_increment: float32
    time_increment: float32
    scan_time: float32
    range_min: float32
    range_max: float32
    ranges: sequence[float32]
    intensities: sequence[float32]


@dataclass
class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Twist_(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3_
    angular: Vector3_


@dataclass
class Point_(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion_(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose_(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point_
    orientation: Quaternion_


@dataclass
class PoseWithCovariance_(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose_
    covariance: array[float64, 36]


@dataclass
class Twist2_(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    """Twist with trailing-underscore member names (a naming convention some IDL generators use)."""

    linear_: Vector3_
    angular_: Vector3_


def test_names_follow_rmw_cyclonedds() -> None:
    assert dt.dds_topic_name("/scan") == "rt/scan"
    assert dt.dds_topic_name("/radar/points") == "rt/radar/points"
    assert dt.dds_type_name(LASER_SCAN) == "sensor_msgs::msg::dds_::LaserScan_"
    scan = dt.idl_type(LASER_SCAN)
    assert scan.__idl_typename__ == "sensor_msgs::msg::dds_::LaserScan_"
    hdr = scan.__annotations__["header"]
    assert hdr.__idl_typename__ == "std_msgs::msg::dds_::Header_"
    assert hdr.__annotations__["stamp"].__idl_typename__ == "builtin_interfaces::msg::dds_::Time_"
    for msgtype in TYPES.values():  # plain ROS field names, in ROS order
        names = [name for name, _ in TYPESTORE.fielddefs[msgtype][1]]
        assert list(dt.idl_type(msgtype).__annotations__) == names
    assert dt.idl_type(LASER_SCAN) is scan  # cached
    with pytest.raises(TransportError, match="not in the Jazzy type store"):
        dt.idl_type("nope_msgs/msg/Nope")
    with pytest.raises(TransportError, match="absolute ROS 2 name"):
        dt.dds_topic_name("scan")


def test_generated_types_equal_hand_written_idl() -> None:
    """Same XTypes type information as hand-written IDL, so Cyclone finds them assignable; and a
    hand-written sample built from values serialises to rosbags' bytes (array[36] vs sequence)."""
    for msgtype, hand in [
        (LASER_SCAN, LaserScan_),
        (TWIST, Twist_),
        ("geometry_msgs/msg/PoseWithCovariance", PoseWithCovariance_),
    ]:
        assert dt.idl_type(msgtype).__idl__.get_type_info() == hand.__idl__.get_type_info(), msgtype
    assert dt.idl_type(TWIST).__idl__.get_type_info() != Twist2_.__idl__.get_type_info()
    rng = np.random.default_rng(3)
    cov = rng.normal(size=36)
    ours = TYPESTORE.get_msgdef("geometry_msgs/msg/PoseWithCovariance").cls(
        pose=TYPESTORE.get_msgdef("geometry_msgs/msg/Pose").cls(
            position=TYPESTORE.get_msgdef("geometry_msgs/msg/Point").cls(x=1.0, y=2.0, z=3.0),
            orientation=TYPESTORE.get_msgdef("geometry_msgs/msg/Quaternion").cls(x=0.0, y=0.0, z=0.6, w=0.8),
        ),
        covariance=cov,
    )
    hand = PoseWithCovariance_(Pose_(Point_(1.0, 2.0, 3.0), Quaternion_(0.0, 0.0, 0.6, 0.8)), list(cov))
    assert hand.serialize() == cdr(ours, "geometry_msgs/msg/PoseWithCovariance")
    assert len(hand.serialize()) == 4 + 7 * 8 + 36 * 8  # an array has no length prefix


def test_bounded_fields_map_to_bounded_idl() -> None:
    ann = dt.idl_type("shape_msgs/msg/SolidPrimitive").__annotations__["dimensions"]
    assert "sequence[" in repr(ann) and ", 3]" in repr(ann)
    ann = dt.idl_type("rmw_dds_common/msg/NodeEntitiesInfo").__annotations__["node_name"]
    assert "bounded_str[256]" in repr(ann)


def test_cdr_bytes_equal_rosbags_for_every_type() -> None:
    """Cyclone's own serialiser reads rosbags' bytes as the generated type and writes them back
    unchanged (plus its zero padding); the wire form strips back to rosbags' bytes."""
    for topic, data in sample_messages(0).items():
        cls = dt.idl_type(TYPES[topic])
        assert cls.deserialize(data).serialize() == data, topic
        wire = dt.wire_bytes(data)
        pad = -len(data) % 4
        assert len(wire) == len(data) + pad and wire[3] == pad and wire[4 : len(data)] == data[4:]
        assert dt.canonical_cdr(wire, TYPES[topic]) == data
        assert cls.deserialize(wire) == cls.deserialize(data)  # a plain IDL reader ignores the padding
        assert dt.canonical_cdr(data + bytes(pad), TYPES[topic]) == data  # padding left unmarked


def test_wire_bytes_golden() -> None:
    data = bytes.fromhex(
        "00010000"  # CDR little endian, options 0
        "06000000"  # string length 6, NUL included
        "68656c6c6f00"  # "hello\0": 14 bytes in all
    )
    assert data == cdr(TYPESTORE.get_msgdef("std_msgs/msg/String").cls(data="hello"), "std_msgs/msg/String")
    wire = bytes.fromhex(
        "00010002"  # options: 2 padding bytes at the end
        "06000000"
        "68656c6c6f00"
        "0000"  # the padding
    )
    assert dt.wire_bytes(data) == wire
    assert dt.canonical_cdr(dt.wire_bytes(data), "std_msgs/msg/String") == data
    with pytest.raises(TransportError, match="shorter than its 4-byte"):
        dt.wire_bytes(b"\x00\x01")


def test_canonical_cdr_rejects_what_is_not_the_type() -> None:
    msgs = sample_messages(1)
    twist = msgs["/cmd_vel"]
    with pytest.raises(TransportError, match="does not decode"):
        dt.canonical_cdr(twist[:-8], TWIST)
    with pytest.raises(TransportError, match="ends at 52"):
        dt.canonical_cdr(twist + bytes(4), TWIST)
    with pytest.raises(TransportError):
        dt.canonical_cdr(twist, LASER_SCAN)
    with pytest.raises(TransportError, match="not plain CDR"):
        dt.canonical_cdr(b"\x00\x03\x00\x00" + twist[4:], TWIST)  # XCDR2 header


def test_qos_mapping_follows_create_readwrite_qos() -> None:
    sensor = dt.dds_qos(SENSOR_DATA)
    assert sensor[Policy.Reliability] == Policy.Reliability.BestEffort
    assert sensor[Policy.History] == Policy.History.KeepLast(5)
    assert sensor[Policy.Durability] == Policy.Durability.Volatile
    default = dt.dds_qos(SYSTEM_DEFAULT)
    assert default[Policy.Reliability] == Policy.Reliability.Reliable(max_blocking_time=(1 << 63) - 1)
    assert default[Policy.History] == Policy.History.KeepLast(10)
    assert default[Policy.WriterDataLifecycle] == Policy.WriterDataLifecycle(autodispose=False)
    latched = dt.dds_qos(QosProfile("reliable", "transient_local", 1))
    assert latched[Policy.Durability] == Policy.Durability.TransientLocal
    assert latched[Policy.DurabilityService].history == Policy.History.KeepLast(1)
    for bad, match in [
        (QosProfile("sometimes", "volatile", 1), "reliability 'sometimes'"),
        (QosProfile("reliable", "forever", 1), "durability 'forever'"),
        (QosProfile("reliable", "volatile", 0), "depth 0"),
    ]:
        with pytest.raises(TransportError, match=match):
            dt.dds_qos(bad)


def test_loopback_config_and_remote_option() -> None:
    root = ET.fromstring(dt.loopback_config())
    assert [e.attrib for e in root.iter("NetworkInterface")] == [{"address": "127.0.0.1"}]
    assert root.findtext(".//AllowMulticast") == "false"
    assert root.findtext(".//ParticipantIndex") == "auto"
    assert [e.attrib for e in root.iter("Peer")] == [{"address": "127.0.0.1"}]
    with dt.DdsTransport(domain_id=DOMAIN) as bus:
        assert bus.config == dt.loopback_config()
        assert not bus.allow_remote
        with pytest.raises(TransportError, match="allow_remote=False"):
            dt.DdsTransport(domain_id=DOMAIN, allow_remote=True)  # one config per domain per process


_TRACE = textwrap.dedent(
    """
    import sys
    from cyclonedds.domain import Domain, DomainParticipant
    from omniant.rosio import dds_transport as dt
    trace = "<Tracing><Verbosity>config</Verbosity><OutputFile>stderr</OutputFile></Tracing>"
    dom = Domain(int(sys.argv[1]), dt.loopback_config().replace("</Domain>", trace + "</Domain>"))
    DomainParticipant(int(sys.argv[1]))
    """
)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux names the loopback interface lo")
def test_cyclone_selects_only_loopback_without_multicast() -> None:
    """Cyclone's own trace of the config we build: the one interface is lo, with no multicast."""
    res = subprocess.run(
        [sys.executable, "-c", _TRACE, str(DOMAIN + 1)], capture_output=True, text=True, timeout=30
    )
    assert res.returncode == 0, res.stderr[-2000:]
    selected = [line for line in res.stderr.splitlines() if "selected interfaces:" in line]
    assert len(selected) == 1 and selected[0].split("selected interfaces: ")[1].startswith("lo ")
    assert "mc {})" in selected[0]
    assert "AllowMulticast/#text: false" in res.stderr


_ENV = textwrap.dedent(
    """
    import sys
    from omniant.rosio.dds_transport import DdsTransport
    from omniant.rosio.transport import TransportError
    try:
        DdsTransport(domain_id=int(sys.argv[1]), allow_remote=sys.argv[2] == "remote").close()
        print("opened")
    except TransportError as exc:
        print("refused", exc)
    """
)


@pytest.mark.parametrize(("mode", "expected"), [("loopback", "opened"), ("remote", "refused")])
def test_cyclonedds_uri_is_ignored_on_loopback_and_read_for_remote(mode: str, expected: str) -> None:
    env = {
        **os.environ,
        "CYCLONEDDS_URI": "<CycloneDDS><Domain><General><Bogus/></General></Domain></CycloneDDS>",
    }
    res = subprocess.run(
        [sys.executable, "-c", _ENV, str(DOMAIN + 2), mode],
        capture_output=True,
        text=True,
        env=env,
        timeout=30,
    )
    assert res.stdout.split(" ")[0].strip() == expected, res.stdout + res.stderr[-2000:]


def test_bad_arguments_name_the_value() -> None:
    for bad in (233, -1, True, "0"):
        with pytest.raises(TransportError, match=rf"domain_id {bad!r}"):
            dt.DdsTransport(domain_id=bad)  # type: ignore[arg-type]
    with pytest.raises(TransportError, match="allow_remote 'yes'"):
        dt.DdsTransport(allow_remote="yes")  # type: ignore[arg-type]
    with pytest.raises(TransportError, match="domain_id 300"):
        open_transport("dds", domain_id=300)
    with pytest.raises(TransportError, match=r"transport 'dds'.*bogus"):
        open_transport("dds", bogus=1)
    twist = sample_messages(2)["/cmd_vel"]
    with dt.DdsTransport(domain_id=DOMAIN) as bus:
        for stamp in (-1, 1 << 62):
            with pytest.raises(TransportError, match=f"stamp {stamp}"):
                bus.publish("/cmd_vel", TWIST, twist, stamp)
        with pytest.raises(TransportError, match=r"'/cmd_vel'.*rejected the 20-byte"):
            bus.publish("/cmd_vel", TWIST, twist[:20], 0)  # Cyclone checks the layout
        goal = sample_messages(2)["/goal_pose"]
        end = goal.index(b"odom\x00") + 4
        with pytest.raises(TransportError, match="rejected"):  # frame_id without its NUL terminator
            bus.publish("/goal_pose", POSE_STAMPED, goal[:end] + b"x" + goal[end + 1 :], 0)
        with pytest.raises(TransportError, match="carries 'geometry_msgs/msg/Twist'"):
            bus.subscribe("/cmd_vel", ODOMETRY, lambda _d, _s: None)
        with pytest.raises(TransportError, match="pkg/msg/Name"):
            bus.publish("/cmd_vel", "Twist", twist, 0)
        prim = TYPESTORE.get_msgdef("shape_msgs/msg/SolidPrimitive").cls
        four = cdr(prim(type=1, dimensions=np.ones(4), polygon=_polygon()), "shape_msgs/msg/SolidPrimitive")
        with pytest.raises(TransportError, match="rejected"):  # dimensions is float64[<=3]
            bus.publish("/shape", "shape_msgs/msg/SolidPrimitive", four, 0)
    bus.close()  # idempotent
    with pytest.raises(TransportError, match="after close"):
        bus.publish("/cmd_vel", TWIST, twist, 0)


def _polygon() -> Any:
    return TYPESTORE.get_msgdef("geometry_msgs/msg/Polygon").cls(points=[])


@pytest.fixture
def pair() -> Iterator[tuple[dt.DdsTransport, dt.DdsTransport]]:
    with dt.DdsTransport(domain_id=DOMAIN) as a, dt.DdsTransport(domain_id=DOMAIN) as b:
        yield a, b


def test_same_process_every_type_off_the_callers_thread(
    pair: tuple[dt.DdsTransport, dt.DdsTransport],
) -> None:
    a, b = pair
    msgs = sample_messages(3)
    got: queue.Queue[tuple[str, bytes, int]] = queue.Queue()
    threads: set[int] = set()

    def on(topic: str) -> Callable[[bytes, int], None]:
        return lambda d, s: (threads.add(threading.get_ident()), got.put((topic, d, s)))[0]

    for topic, msgtype in TYPES.items():
        b.subscribe(topic, msgtype, on(topic))
    for topic, data in msgs.items():
        until_received(lambda t=topic, d=data: a.publish(t, TYPES[t], d, WARMUP), got)
    for k, (topic, data) in enumerate(msgs.items()):
        a.publish(topic, TYPES[topic], data, 1_250_000_000 + k)
        assert wait_for(got) == (topic, data, 1_250_000_000 + k)
        assert from_cdr(data, TYPES[topic]) is not None
    assert len(threads) == 1 and threading.get_ident() not in threads
    assert b.dropped == 0 and b.callback_errors == 0


def test_undecodable_and_invalid_samples_are_not_delivered(
    pair: tuple[dt.DdsTransport, dt.DdsTransport],
) -> None:
    a, b = pair
    twist = sample_messages(4)["/cmd_vel"]
    got: queue.Queue[tuple[bytes, int]] = queue.Queue()
    sub = b.subscribe("/cmd_vel", TWIST, lambda d, s: got.put((d, s)))
    until_received(lambda: a.publish("/cmd_vel", TWIST, twist, WARMUP), got)
    a.publish("/cmd_vel", TWIST, twist + bytes(8), 1)  # Cyclone accepts trailing bytes, rosbags does not
    a.publish("/cmd_vel", TWIST, twist, 2)
    assert wait_for(got) == (twist, 2)
    assert b.dropped == 1
    # a raw reader beside ours sees the invalid sample (no writers) when the writer goes away
    raw = DataReader(b._participant, b._topics["/cmd_vel"], qos=dt.dds_qos(SYSTEM_DEFAULT))
    until_received(lambda: a.publish("/cmd_vel", TWIST, twist, WARMUP), got)
    assert all(info.valid_data for _d, info in dt._clayer.ddspy_take(raw._ref, dt._ANY_STATE, 64))
    a.close()
    deadline = time.monotonic() + 3.0
    seen_invalid = False
    while not seen_invalid and time.monotonic() < deadline:
        seen_invalid = any(
            not info.valid_data for _d, info in dt._clayer.ddspy_take(raw._ref, dt._ANY_STATE, 64)
        )
        time.sleep(0.02)
    assert seen_invalid
    time.sleep(0.1)
    assert [e for e in drain(got) if e[-1] != WARMUP] == []
    assert b.dropped == 1 and b.callback_errors == 0
    sub.close()
    sub.close()  # idempotent
    dt._delete(raw)


def test_callback_errors_are_counted_and_close_from_a_callback(
    pair: tuple[dt.DdsTransport, dt.DdsTransport],
) -> None:
    a, b = pair
    twist = sample_messages(5)["/cmd_vel"]
    seen: queue.Queue[int] = queue.Queue()

    def failing(_d: bytes, s: int) -> None:
        seen.put(s)
        raise RuntimeError("node bug")

    b.subscribe("/cmd_vel", TWIST, failing)
    until_received(lambda: a.publish("/cmd_vel", TWIST, twist, WARMUP), seen)
    errors = b.callback_errors
    a.publish("/cmd_vel", TWIST, twist, 7)
    assert wait_for(seen) == 7
    time.sleep(0.05)
    assert b.callback_errors == errors + 1  # the reader thread survives
    closed = threading.Event()
    b.subscribe("/odom", ODOMETRY, lambda _d, _s: (b.close(), closed.set()))
    odom = sample_messages(5)["/odom"]
    deadline = time.monotonic() + 5.0
    while not closed.is_set():
        assert time.monotonic() < deadline, "close() from a callback did not complete"
        a.publish("/odom", ODOMETRY, odom, 0)
        time.sleep(0.01)
    assert b._thread is not None
    b._thread.join(2.0)
    assert not b._thread.is_alive()


# --- interop with plain cyclonedds IdlStruct endpoints (what a ROS 2 node on rmw_cyclonedds sees) ---


def test_plain_idl_writer_reaches_us_as_rosbags_bytes() -> None:
    msgs = sample_messages(6)
    got: queue.Queue[tuple[str, bytes, int]] = queue.Queue()
    with dt.DdsTransport(domain_id=DOMAIN) as bus:
        other = DomainParticipant(DOMAIN)
        for topic, msgtype in TYPES.items():
            bus.subscribe(topic, msgtype, lambda d, s, t=topic: got.put((t, d, s)))
        for topic, data in msgs.items():
            cls = dt.idl_type(TYPES[topic])
            qos = dt.dds_qos(dt.qos_for(topic))
            writer = DataWriter(other, Topic(other, dt.dds_topic_name(topic), cls, qos=qos), qos=qos)
            sample = cls.deserialize(data)
            until_received(lambda w=writer, x=sample: w.write(x, timestamp=WARMUP), got)
            writer.write(sample, timestamp=42)  # pads to 4 bytes without marking the options
            assert wait_for(got) == (topic, data, 42)
        scan = from_cdr(msgs["/scan"], LASER_SCAN)
        hand = LaserScan_(  # built from values, not from bytes
            Header_(Time_(scan.header.stamp.sec, scan.header.stamp.nanosec), scan.header.frame_id),
            *(getattr(scan, f) for f in ("angle_min", "angle_max", "angle_increment", "time_increment")),
            scan.scan_time,
            scan.range_min,
            scan.range_max,
            list(scan.ranges),
            list(scan.intensities),
        )
        qos = dt.dds_qos(SENSOR_DATA)
        writer = DataWriter(other, Topic(other, "rt/scan", LaserScan_, qos=qos), qos=qos)
        until_received(lambda: writer.write(hand, timestamp=WARMUP), got)
        writer.write(hand, timestamp=43)
        assert wait_for(got) == ("/scan", msgs["/scan"], 43)
        dt._delete(other)


def test_we_reach_a_plain_idl_reader_and_names_must_match() -> None:
    twist = sample_messages(7)["/cmd_vel"]
    qos = dt.dds_qos(SYSTEM_DEFAULT)
    with dt.DdsTransport(domain_id=DOMAIN) as bus:
        other = DomainParticipant(DOMAIN)
        reader = DataReader(other, Topic(other, "rt/cmd_vel", Twist_, qos=qos), qos=qos)
        deadline = time.monotonic() + 5.0
        samples: list[Any] = []
        while not samples:
            assert time.monotonic() < deadline, "the plain reader got nothing"
            bus.publish("/cmd_vel", TWIST, twist, 99)
            time.sleep(0.02)
            samples = reader.take(10)
        msg = from_cdr(twist, TWIST)
        assert samples[0] == Twist_(Vector3_(**_xyz(msg.linear)), Vector3_(**_xyz(msg.angular)))
        assert samples[0].sample_info.source_timestamp == 99
        assert samples[0].serialize() == twist
        assert len(bus._writers["/cmd_vel"].get_matched_subscriptions()) == 1
        renamed = DataReader(other, Topic(other, "rt/cmd_vel", Twist2_, qos=qos), qos=qos)
        time.sleep(0.3)  # discovery on loopback takes milliseconds
        assert len(bus._writers["/cmd_vel"].get_matched_subscriptions()) == 1  # not the renamed one
        assert renamed.get_matched_publications() == []
        dt._delete(other)


def test_advertise_creates_the_writer_before_the_first_sample() -> None:
    """Once both sides have matched an advertised writer, the very first sample is delivered."""
    twist = sample_messages(9)["/cmd_vel"]
    qos = dt.dds_qos(SYSTEM_DEFAULT)
    with dt.DdsTransport(domain_id=DOMAIN) as bus:
        other = DomainParticipant(DOMAIN)
        reader = DataReader(other, Topic(other, "rt/cmd_vel", Twist_, qos=qos), qos=qos)
        bus.advertise("/cmd_vel", TWIST)
        writer = bus._writers["/cmd_vel"]
        bus.advertise("/cmd_vel", TWIST)
        assert bus._writers["/cmd_vel"] is writer  # idempotent
        with pytest.raises(TransportError, match="carries 'geometry_msgs/msg/Twist'"):
            bus.advertise("/cmd_vel", ODOMETRY)
        deadline = time.monotonic() + 5.0
        while not (writer.get_matched_subscriptions() and reader.get_matched_publications()):
            assert time.monotonic() < deadline, "the advertised writer was not matched"
            time.sleep(0.01)
        bus.publish("/cmd_vel", TWIST, twist, 5)
        samples: list[Any] = []
        while not samples:
            assert time.monotonic() < deadline, "the first sample was lost"
            time.sleep(0.01)
            samples = reader.take(10)
        assert [x.sample_info.source_timestamp for x in samples] == [5]
        dt._delete(other)


def _xyz(v: Any) -> dict[str, float]:
    return {"x": v.x, "y": v.y, "z": v.z}


# --- two processes on loopback ---------------------------------------------------------------------

_ECHO = textwrap.dedent(
    """
    import json, sys
    from omniant.rosio.dds_transport import DdsTransport

    types = json.loads(sys.argv[2])
    counts = {}
    bus = DdsTransport(domain_id=int(sys.argv[1]))

    def echo(topic, msgtype):
        def cb(data, stamp):
            counts[topic] = counts.get(topic, 0) + 1
            bus.publish("/echo" + topic, msgtype, data, stamp)
        return cb

    for topic, msgtype in types.items():
        bus.subscribe(topic, msgtype, echo(topic, msgtype))
    print("ready", flush=True)
    sys.stdin.readline()
    bus.close()
    print(json.dumps(counts), flush=True)
    """
)


@pytest.fixture
def echo_process(tmp_path: Path) -> Iterator[subprocess.Popen[str]]:
    script = tmp_path / "echo.py"
    script.write_text(_ECHO)
    proc = subprocess.Popen(
        [sys.executable, str(script), str(DOMAIN + 3), json.dumps(TYPES)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.strip() == "ready", proc.stderr.read() if proc.stderr else line
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=5)


def test_two_processes_exchange_every_message_type(
    echo_process: subprocess.Popen[str], capsys: pytest.CaptureFixture[str]
) -> None:
    msgs = sample_messages(8)
    got: queue.Queue[tuple[str, bytes, int]] = queue.Queue()
    warm: dict[str, int] = {}
    rtts: list[float] = []
    with dt.DdsTransport(domain_id=DOMAIN + 3) as bus:
        for topic, msgtype in TYPES.items():
            bus.subscribe("/echo" + topic, msgtype, lambda d, s, t=topic: got.put((t, d, s)))
        for topic, data in msgs.items():  # each new writer (ours and the echo's) must be discovered

            def ping(t: str = topic, d: bytes = data) -> None:
                warm[t] = warm.get(t, 0) + 1
                bus.publish(t, TYPES[t], d, WARMUP)

            until_received(ping, got)
        for rnd in range(3):
            for k, (topic, data) in enumerate(msgs.items()):
                stamp = 1_250_000_000 + 100 * rnd + k
                t0 = time.perf_counter()
                bus.publish(topic, TYPES[topic], data, stamp)
                assert wait_for(got) == (topic, data, stamp)
                rtts.append(time.perf_counter() - t0)
    assert echo_process.stdin is not None and echo_process.stdout is not None
    echo_process.stdin.write("\n")
    echo_process.stdin.flush()
    counts = json.loads(echo_process.stdout.readline())
    assert echo_process.wait(timeout=5) == 0
    for topic in TYPES:  # every warm-up ping that arrived, then exactly three
        assert 3 < counts[topic] <= warm[topic] + 3, (topic, counts[topic], warm[topic])
    with capsys.disabled():
        print(
            f"\ndds two-process echo: {len(rtts)} messages of {len(TYPES)} types, "
            f"median round trip {1e3 * float(np.median(rtts)):.2f} ms"
        )


_ROS_LOCALHOST = textwrap.dedent(
    """
    import sys, time
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from omniant.rosio import dds_transport as dt
    from omniant.rosio.transport import SYSTEM_DEFAULT

    # rmw_cyclonedds' config for ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (rmw_node.cpp,
    # check_create_domain): no multicast, unicast discovery of localhost; interfaces left to Cyclone
    xml = (
        "<CycloneDDS><Domain><General><AllowMulticast>false</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
        '<Peers><Peer address="localhost"/></Peers></Discovery></Domain></CycloneDDS>'
    )
    domain = Domain(int(sys.argv[1]), xml)
    p = DomainParticipant(int(sys.argv[1]))
    qos = dt.dds_qos(SYSTEM_DEFAULT)
    cls = dt.idl_type("geometry_msgs/msg/Twist")
    w = DataWriter(p, Topic(p, "rt/cmd_vel", cls, qos=qos), qos=qos)
    sample = cls.deserialize(bytes.fromhex(sys.argv[2]))
    for _ in range(200):
        w.write(sample, timestamp=77)
        time.sleep(0.02)
    """
)


def test_a_participant_configured_like_ros_localhost_finds_us() -> None:
    """Jazzy's rmw_cyclonedds in LOCALHOST mode (its discovery config, emulated) reaches a loopback
    transport: the combination a ROS 2 node on the same machine uses."""
    twist = sample_messages(10)["/cmd_vel"]
    got: queue.Queue[tuple[bytes, int]] = queue.Queue()
    with dt.DdsTransport(domain_id=DOMAIN + 5) as bus:
        bus.subscribe("/cmd_vel", TWIST, lambda d, s: got.put((d, s)))
        proc = subprocess.Popen(
            [sys.executable, "-c", _ROS_LOCALHOST, str(DOMAIN + 5), twist.hex()], stderr=subprocess.PIPE
        )
        try:
            assert wait_for(got, 5.0) == (twist, 77)
        finally:
            proc.kill()
            proc.wait(timeout=5)


_LEFT_OPEN = textwrap.dedent(
    """
    import sys
    from omniant.rosio.dds_transport import DdsTransport
    bus = DdsTransport(domain_id=int(sys.argv[1]))
    bus.subscribe("/cmd_vel", "geometry_msgs/msg/Twist", lambda d, s: None)
    print("open", flush=True)
    """
)


def test_interpreter_exits_with_a_transport_left_open() -> None:
    res = subprocess.run(
        [sys.executable, "-c", _LEFT_OPEN, str(DOMAIN + 4)], capture_output=True, text=True, timeout=20
    )
    assert (res.returncode, res.stdout.strip()) == (0, "open"), res.stderr[-2000:]
    assert "Traceback" not in res.stderr
