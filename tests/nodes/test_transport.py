"""Transports: the in-process bus, and Zenoh with rmw_zenoh's keys and attachments, across two processes."""

from __future__ import annotations

import json
import math
import queue
import socket
import struct
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from omniant.core.types import Clusters, LaserScan, RadarPointCloud
from omniant.graph.goal import goal_cdr, path_cdr
from omniant.graph.nodes import GRAPH_TOPICS as TOPICS
from omniant.rosio.messages import (
    LASER_SCAN,
    MARKER_ARRAY,
    ODOMETRY,
    POINT_CLOUD2,
    TWIST,
    cdr,
    clusters_to_markers,
    ground_truth_to_msg,
    joint_state_from_counts,
    laser_scan_to_msg,
    occupancy_grid_to_msg,
    odometry_to_msg,
    point_cloud_to_msg,
    static_transforms,
    transforms_to_msg,
    twist_to_msg,
)
from omniant.rosio.transport import InProcessTransport, TransportError
from omniant.rosio.transport_factory import open_transport


def _sample_messages(seed: int) -> dict[str, bytes]:
    """CDR bytes of one seeded random message per topic of the node graph (``GRAPH_TOPICS``)."""
    rng = np.random.default_rng(seed)
    n = 17
    ranges = rng.uniform(0.02, 5.6, n)
    ranges[3] = math.inf
    scan = LaserScan(
        stamp=1.25,
        frame_id="laser",
        angle_min=-2.09,
        angle_max=2.09,
        angle_increment=4.18 / (n - 1),
        time_increment=9.8e-5,
        scan_time=0.1,
        range_min=0.02,
        range_max=5.6,
        ranges=ranges,
    )
    cloud = RadarPointCloud(
        stamp=1.25,
        frame_id="radar",
        points=rng.normal(size=(5, 3)),
        doppler=rng.normal(size=5),
        snr=rng.uniform(0, 30, 5),
        frame_number=3,
    )
    clusters = Clusters(
        centroid=rng.normal(size=(2, 2)),
        radius=rng.uniform(0.05, 0.3, 2),
        velocity=rng.normal(size=(2, 2)),
        has_velocity=np.array([True, False]),
    )
    out = {
        "/scan": cdr(laser_scan_to_msg(scan), LASER_SCAN),
        "/radar/points": cdr(point_cloud_to_msg(cloud), POINT_CLOUD2),
        "/odom": cdr(odometry_to_msg(1.25, rng.normal(size=3), rng.normal(size=3)), ODOMETRY),
        "/cmd_vel": cdr(twist_to_msg(rng.normal(size=3)), TWIST),
        "/clusters": cdr(clusters_to_markers(clusters, 1.25), MARKER_ARRAY),
        "/joint_states": cdr(joint_state_from_counts(1.25, rng.integers(-9999, 9999, 3), 360)),
        "/goal_pose": goal_cdr(*rng.normal(size=2), 1.25),
        "/waypoints": path_cdr(rng.normal(size=(3, 2)), 1.25),
        "/plan": path_cdr(rng.normal(size=(2, 2)), 1.25),
        "/ground_truth": cdr(ground_truth_to_msg(1.25, rng.normal(size=3), rng.normal(size=3))),
        "/map": cdr(occupancy_grid_to_msg(rng.integers(-1, 101, (4, 6)), rng.normal(size=2), 0.05, 1.25)),
        "/tracks": cdr(clusters_to_markers(clusters, 1.25), MARKER_ARRAY),
        "/tf": cdr(transforms_to_msg(1.25, [("odom", "base_link", rng.normal(size=3))])),
        "/tf_static": cdr(static_transforms(1.25, rng.normal(size=3), rng.normal(size=3))),
    }
    assert set(out) == set(TOPICS)
    return out


# --- in-process -----------------------------------------------------------------------------------


def test_inprocess_round_trips_every_message_type() -> None:
    msgs = _sample_messages(0)
    got: list[tuple[str, bytes, int]] = []
    with InProcessTransport() as bus:
        for topic, msgtype in TOPICS.items():
            bus.subscribe(topic, msgtype, lambda data, stamp, t=topic: got.append((t, data, stamp)))
        for k, (topic, data) in enumerate(msgs.items()):
            bus.publish(topic, TOPICS[topic], data, 1_250_000_000 + k)
    assert got == [(t, d, 1_250_000_000 + k) for k, (t, d) in enumerate(msgs.items())]


def test_inprocess_delivers_in_publish_order_even_from_callbacks() -> None:
    bus = open_transport("inprocess")
    log: list[tuple[str, int]] = []

    def relay(data: bytes, stamp: int) -> None:
        log.append(("a", stamp))
        if stamp < 3:
            bus.publish("/b", TWIST, data, stamp + 10)  # queued behind the sample being delivered
            bus.publish("/a", TWIST, data, stamp + 1)

    bus.subscribe("/a", TWIST, relay)
    bus.subscribe("/a", TWIST, lambda _d, s: log.append(("a2", s)))
    bus.subscribe("/b", TWIST, lambda _d, s: log.append(("b", s)))
    bus.publish("/a", TWIST, b"x", 1)
    assert log == [("a", 1), ("a2", 1), ("b", 11), ("a", 2), ("a2", 2), ("b", 12), ("a", 3), ("a2", 3)]
    bus.close()


def test_inprocess_close_and_errors() -> None:
    bus = InProcessTransport()
    got: list[int] = []
    sub = bus.subscribe("/cmd_vel", TWIST, lambda _d, s: got.append(s))
    bus.publish("/cmd_vel", TWIST, b"1", 1)
    sub.close()
    sub.close()
    bus.publish("/cmd_vel", TWIST, b"2", 2)
    assert got == [1]
    with pytest.raises(TransportError, match="carries 'geometry_msgs/msg/Twist'"):
        bus.publish("/cmd_vel", ODOMETRY, b"", 0)
    with pytest.raises(TransportError, match="absolute ROS 2 name"):
        bus.subscribe("cmd_vel", TWIST, lambda _d, _s: None)
    with pytest.raises(TransportError, match="pkg/msg/Name"):
        bus.subscribe("/x", "Twist", lambda _d, _s: None)
    with pytest.raises(TransportError, match="int64"):
        bus.publish("/cmd_vel", TWIST, b"", 1 << 63)
    bus.close()
    with pytest.raises(TransportError, match="after close"):
        bus.publish("/cmd_vel", TWIST, b"", 0)


def test_open_transport_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(TransportError, match=r"unknown transport 'zenho' \(did you mean 'zenoh'\?\)"):
        open_transport("zenho")
    with pytest.raises(TransportError, match="takes no options"):
        open_transport("inprocess", depth=3)
    monkeypatch.setitem(sys.modules, "zenoh", None)  # makes `import zenoh` raise ImportError
    monkeypatch.delitem(sys.modules, "omniant.rosio.zenoh_transport", raising=False)
    with pytest.raises(TransportError, match=r"pip install 'omniant\[zenoh\]'") as info:
        open_transport("zenoh")
    assert "\n" not in str(info.value)


# --- zenoh: wire rules ----------------------------------------------------------------------------

try:
    from omniant.rosio import zenoh_transport as zt
except ImportError:  # the in-process tests above still run
    zt = None  # type: ignore[assignment]

needs_zenoh = pytest.mark.skipif(
    zt is None, reason="eclipse-zenoh is not installed (pip install 'omniant[zenoh]')"
)

LASER_SCAN_KEY = (
    "0"  # domain id (ROS_DOMAIN_ID)
    "/scan"  # topic without its leading '/'
    "/sensor_msgs::msg::dds_::LaserScan_"  # DDS type name
    "/RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828"  # Jazzy hash (ROS2_WIRE.md)
)


@needs_zenoh
def test_key_expressions_follow_rmw_zenoh() -> None:
    assert zt.key_expr("/scan", LASER_SCAN) == LASER_SCAN_KEY
    assert zt.key_expr("/cmd_vel", TWIST, domain_id=7) == (
        "7/cmd_vel/geometry_msgs::msg::dds_::Twist_"
        "/RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
    )
    assert zt.key_expr("/odom", ODOMETRY).endswith(
        "/RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
    )
    # inner slashes stay: zenoh key chunks
    assert zt.key_expr("/radar/points", POINT_CLOUD2).startswith(
        "0/radar/points/sensor_msgs::msg::dds_::PointCloud2_/"
    )
    assert zt.dds_type_name(MARKER_ARRAY) == "visualization_msgs::msg::dds_::MarkerArray_"
    with pytest.raises(TransportError, match="not in the Jazzy type store"):
        zt.key_expr("/x", "nope_msgs/msg/Nope")


@needs_zenoh
def test_attachment_golden_bytes() -> None:
    gid = bytes(range(0xA0, 0xB0))
    expected = bytes.fromhex(
        "2a00000000000000"  # int64 LE sequence number 42
        "00e1f50500000000"  # int64 LE source timestamp 100_000_000 ns
        "10"  # zenoh-ext length of the fixed array: 16 (LEB128)
        "a0a1a2a3a4a5a6a7a8a9aaabacadaeaf"  # 16-byte source GID
    )
    assert zt.attachment(42, 100_000_000, gid) == expected
    assert zt.parse_attachment(expected) == (42, 100_000_000, gid)
    # zenoh-ext's own serialiser writes the same bytes for (Int64, Int64, 16 bytes)
    import zenoh.ext as zext

    ours = zt.attachment(-3, -(1 << 63), gid)
    assert zext.z_serialize((zext.Int64(-3), zext.Int64(-(1 << 63)), gid)).to_bytes() == ours
    with pytest.raises(TransportError, match="33-byte"):
        zt.parse_attachment(expected[:-1])
    with pytest.raises(TransportError, match="16 bytes"):
        zt.attachment(1, 1, b"short")


@needs_zenoh
def test_loopback_only_unless_allowed() -> None:
    with pytest.raises(TransportError, match="allow_remote=True"):
        zt.ZenohTransport(connect=["tcp/192.168.1.4:7447"])
    with pytest.raises(TransportError, match="allow_remote=True"):
        zt.ZenohTransport(mode="router", listen=["tcp/0.0.0.0:7447"])
    with pytest.raises(TransportError, match="mode 'server'"):
        zt.ZenohTransport(mode="server")
    with pytest.raises(TransportError, match="domain_id"):
        zt.ZenohTransport(domain_id=300)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait(q: queue.Queue[tuple[str, bytes, int]], timeout_s: float) -> tuple[str, bytes, int]:
    try:
        return q.get(timeout=timeout_s)
    except queue.Empty:
        pytest.fail(f"no sample within {timeout_s} s")


@needs_zenoh
def test_samples_on_the_wire_carry_key_and_attachment() -> None:
    """A raw zenoh session sees our key expression, CDR payload and a 33-byte attachment, seq from 1."""
    port = _free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    raw: queue.Queue[tuple[str, bytes, bytes]] = queue.Queue()
    with (
        zt.ZenohTransport(mode="router", listen=[endpoint]) as router,
        zt.ZenohTransport(connect=[endpoint]) as peer,
    ):
        session = router._session
        sub = session.declare_subscriber(
            "0/**", lambda s: raw.put((str(s.key_expr), s.payload.to_bytes(), s.attachment.to_bytes()))
        )
        data = _sample_messages(1)["/scan"]
        deadline = time.monotonic() + 5.0
        while raw.empty() and time.monotonic() < deadline:  # until the subscription has propagated
            peer.publish("/scan", LASER_SCAN, data, 7)
            time.sleep(0.05)
        key, payload, att = raw.get(timeout=1.0)
        sub.undeclare()
    assert key == LASER_SCAN_KEY
    assert payload == data
    seq, stamp, gid = zt.parse_attachment(att)
    assert (seq, stamp) == (1, 7)
    assert len(gid) == 16
    assert att == struct.pack("<qqB", 1, 7, 16) + gid


# --- zenoh: two processes on loopback -------------------------------------------------------------

_ECHO = textwrap.dedent(
    """
    import json, sys
    from omniant.graph.nodes import GRAPH_TOPICS as TOPICS
    from omniant.rosio.messages import TWIST
    from omniant.rosio.zenoh_transport import ZenohTransport

    counts = {}
    bus = ZenohTransport(mode="router", listen=[sys.argv[1]])

    def echo(topic, msgtype):
        def cb(data, stamp):
            counts[topic] = counts.get(topic, 0) + 1
            bus.publish("/echo" + topic, msgtype, data, stamp)
        return cb

    for topic, msgtype in {**TOPICS, "/ping": TWIST}.items():
        bus.subscribe(topic, msgtype, echo(topic, msgtype))
    print("ready", flush=True)
    sys.stdin.readline()
    bus.close()
    print(json.dumps(counts), flush=True)
    """
)


@pytest.fixture
def echo_process(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[str], str]]:
    script = tmp_path / "echo.py"
    script.write_text(_ECHO)
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    proc = subprocess.Popen(
        [sys.executable, str(script), endpoint],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.strip() == "ready", proc.stderr.read() if proc.stderr else line
        yield proc, endpoint
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=5)


@needs_zenoh
def test_two_processes_exchange_every_message_type(
    echo_process: tuple[subprocess.Popen[str], str], capsys: pytest.CaptureFixture[str]
) -> None:
    proc, endpoint = echo_process
    msgs = _sample_messages(2)
    got: queue.Queue[tuple[str, bytes, int]] = queue.Queue()
    rtts: list[float] = []
    with zt.ZenohTransport(mode="peer", connect=[endpoint]) as bus:
        for topic, msgtype in {**TOPICS, "/ping": TWIST}.items():
            bus.subscribe("/echo" + topic, msgtype, lambda d, s, t=topic: got.put((t, d, s)))
        deadline = time.monotonic() + 5.0
        while got.empty():  # ping until both sides' subscriptions have propagated
            assert time.monotonic() < deadline, "no echo from the other process within 5 s"
            bus.publish("/ping", TWIST, msgs["/cmd_vel"], 0)
            time.sleep(0.05)
        time.sleep(0.1)
        pings = 0
        while not got.empty():
            assert got.get()[0] == "/ping"
            pings += 1
        for rnd in range(3):
            for k, (topic, data) in enumerate(msgs.items()):
                stamp = 1_250_000_000 + 100 * rnd + k
                t0 = time.perf_counter()
                bus.publish(topic, TOPICS[topic], data, stamp)
                assert _wait(got, 3.0) == (topic, data, stamp)
                rtts.append(time.perf_counter() - t0)
    assert proc.stdin is not None and proc.stdout is not None
    proc.stdin.write("\n")
    proc.stdin.flush()
    counts = json.loads(proc.stdout.readline())
    assert proc.wait(timeout=5) == 0
    assert counts == {"/ping": pings, **{t: 3 for t in TOPICS}}
    with capsys.disabled():
        print(
            f"\nzenoh two-process echo: {len(rtts)} messages, {pings} pings, "
            f"median round trip {1e3 * float(np.median(rtts)):.2f} ms"
        )
