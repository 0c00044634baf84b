"""omniant types as ROS 2 messages: CDR bytes, round trips, conventions.

The bytes are checked two ways: against rosbags' own serialiser (the reference ROS 2 uses on the wire
is the same XCDR1) and against a small, slow encoder written here from the CDR rules (every primitive
aligned to its size relative to the byte after the 4-byte encapsulation header; strings are a uint32
length including the NUL, then the bytes and the NUL; sequences a uint32 count then the elements).
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniant.core.types import Clusters, LaserScan, RadarPointCloud
from omniant.rosio.messages import (
    LASER_SCAN,
    MARKER_ARRAY,
    ODOMETRY,
    POINT_CLOUD2,
    TWIST,
    TYPESTORE,
    MessageError,
    PointCloud2,
    PointField,
    cdr,
    clusters_to_markers,
    from_cdr,
    header,
    laser_scan_from_msg,
    laser_scan_to_msg,
    odometry_to_msg,
    point_cloud_from_msg,
    point_cloud_to_msg,
    quaternion_from_yaw,
    seconds_from_time,
    time_from_seconds,
    twist_to_msg,
    yaw_from_quaternion,
)


class RefCdr:
    """A slow, obviously right little-endian XCDR1 encoder."""

    def __init__(self) -> None:
        self.body = bytearray()

    def _put(self, fmt: str, size: int, *values: object) -> None:
        self.body += b"\x00" * (-len(self.body) % size)
        self.body += struct.pack("<" + fmt, *values)

    def i32(self, v: int) -> None:
        self._put("i", 4, v)

    def u32(self, v: int) -> None:
        self._put("I", 4, v)

    def u8(self, v: int) -> None:
        self._put("B", 1, v)

    def f32(self, v: float) -> None:
        self._put("f", 4, v)

    def f64(self, v: float) -> None:
        self._put("d", 8, v)

    def string(self, s: str) -> None:
        raw = s.encode() + b"\x00"
        self.u32(len(raw))
        self.body += raw

    def header(self, sec: int, nanosec: int, frame_id: str) -> None:
        self.i32(sec)
        self.u32(nanosec)
        self.string(frame_id)

    def bytes(self) -> bytes:
        return b"\x00\x01\x00\x00" + bytes(self.body)


def _scan(ranges: list[float], stamp: float = 12.25, intensities: list[float] | None = None) -> LaserScan:
    return LaserScan(
        stamp=stamp,
        frame_id="laser",
        angle_min=-2.0862,
        angle_max=2.0923,
        angle_increment=2.0 * math.pi / 1024.0,
        time_increment=0.1 / 1024.0,
        scan_time=0.1,
        range_min=0.02,
        range_max=5.6,
        ranges=np.asarray(ranges, dtype=np.float64),
        intensities=np.asarray(intensities or [], dtype=np.float64),
    )


def _cloud(n: int, seed: int = 0) -> RadarPointCloud:
    rng = np.random.default_rng(seed)
    return RadarPointCloud(
        stamp=3.5,
        frame_id="radar",
        points=rng.uniform(-5.0, 5.0, (n, 3)),
        doppler=rng.uniform(-2.0, 2.0, n),
        snr=rng.uniform(5.0, 40.0, n),
        frame_number=7,
    )


def _clusters() -> Clusters:
    return Clusters(
        centroid=np.array([[1.0, 0.5], [2.0, -0.25], [0.75, 1.5]]),
        radius=np.array([0.1, 0.2, 0.05]),
        velocity=np.array([[0.0, 0.0], [-0.3, 0.1], [0.0, 0.0]]),
        has_velocity=np.array([False, True, False]),
    )


def _all_messages() -> list[tuple[object, str]]:
    return [
        (
            laser_scan_to_msg(_scan([1.0, math.inf, math.nan, 0.5], intensities=[1.0, 2.0, 3.0, 4.0])),
            LASER_SCAN,
        ),
        (point_cloud_to_msg(_cloud(6)), POINT_CLOUD2),
        (point_cloud_to_msg(_cloud(0)), POINT_CLOUD2),
        (odometry_to_msg(1.5, np.array([1.0, -2.0, 0.7]), np.array([0.2, -0.1, 0.3])), ODOMETRY),
        (twist_to_msg(np.array([0.2, -0.1, 0.3])), TWIST),
        (clusters_to_markers(_clusters(), 2.0), MARKER_ARRAY),
        (clusters_to_markers(Clusters(), 2.0), MARKER_ARRAY),
    ]


@pytest.mark.parametrize(("msg", "msgtype"), _all_messages())
def test_cdr_is_rosbags_little_endian_serialisation(msg: object, msgtype: str) -> None:
    data = cdr(msg, msgtype)
    assert data[:4] == b"\x00\x01\x00\x00"
    assert data == bytes(TYPESTORE.serialize_cdr(msg, msgtype, little_endian=True))
    assert cdr(msg) == data  # the type comes from the message itself
    # decoding and encoding again is the identity on the bytes
    assert cdr(from_cdr(data, msgtype), msgtype) == data


def test_twist_golden_bytes() -> None:
    data = cdr(twist_to_msg(np.array([0.5, -0.25, 1.0])), TWIST)
    expected = (
        b"\x00\x01\x00\x00"  # encapsulation: CDR little endian, options 0
        + struct.pack("<d", 0.5)  # linear.x (offset 0, aligned to 8)
        + struct.pack("<d", -0.25)  # linear.y
        + struct.pack("<d", 0.0)  # linear.z
        + struct.pack("<d", 0.0)  # angular.x
        + struct.pack("<d", 0.0)  # angular.y
        + struct.pack("<d", 1.0)  # angular.z
    )
    assert data == expected


def test_laser_scan_bytes_match_reference_encoder() -> None:
    scan = _scan([1.0, math.inf, math.nan, 0.5], stamp=12.25)
    ref = RefCdr()
    ref.header(12, 250_000_000, "laser")
    for v in (scan.angle_min, scan.angle_max, scan.angle_increment, scan.time_increment):
        ref.f32(v)
    for v in (scan.scan_time, scan.range_min, scan.range_max):
        ref.f32(v)
    ref.u32(4)
    for r in scan.ranges:
        ref.f32(float(r))
    ref.u32(0)
    assert cdr(laser_scan_to_msg(scan), LASER_SCAN) == ref.bytes()


def test_odometry_bytes_match_reference_encoder() -> None:
    pose, twist = np.array([1.0, -2.0, 0.7]), np.array([0.2, -0.1, 0.3])
    ref = RefCdr()
    ref.header(1, 500_000_000, "odom")
    ref.string("base_link")
    for v in (1.0, -2.0, 0.0, 0.0, 0.0, math.sin(0.35), math.cos(0.35)):
        ref.f64(v)
    for _ in range(36):
        ref.f64(0.0)
    for v in (0.2, -0.1, 0.0, 0.0, 0.0, 0.3):
        ref.f64(v)
    for _ in range(36):
        ref.f64(0.0)
    assert cdr(odometry_to_msg(1.5, pose, twist), ODOMETRY) == ref.bytes()


def test_point_cloud_bytes_match_reference_encoder() -> None:
    cloud = _cloud(3)
    ref = RefCdr()
    ref.header(3, 500_000_000, "radar")
    ref.u32(1)  # height
    ref.u32(3)  # width
    ref.u32(5)  # fields
    for i, name in enumerate(("x", "y", "z", "doppler", "snr")):
        ref.string(name)
        ref.u32(4 * i)
        ref.u8(7)  # FLOAT32
        ref.u32(1)
    ref.u8(0)  # is_bigendian
    ref.u32(20)  # point_step
    ref.u32(60)  # row_step
    payload = b"".join(struct.pack("<5f", *cloud.points[k], cloud.doppler[k], cloud.snr[k]) for k in range(3))
    ref.u32(len(payload))
    ref.body += payload
    ref.u8(1)  # is_dense
    assert cdr(point_cloud_to_msg(cloud), POINT_CLOUD2) == ref.bytes()


def test_type_hashes_match_ros2_wire() -> None:
    # Jazzy values observed on real ROS 2 wires (/work/shared/ROS2_WIRE.md)
    assert TYPESTORE.hash_rihs01(LASER_SCAN) == (
        "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828"
    )
    assert (
        TYPESTORE.hash_rihs01(TWIST)
        == "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
    )
    assert TYPESTORE.hash_rihs01(ODOMETRY) == (
        "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
    )


# --- round trips ----------------------------------------------------------------------------------

_f32 = st.floats(width=32, allow_nan=False)
_range = st.one_of(st.floats(0.0, 10.0, width=32), st.just(math.inf), st.just(math.nan))


@settings(max_examples=50, deadline=None)
@given(ranges=st.lists(_range, max_size=40), stamp=st.floats(0.0, 1e6))
def test_laser_scan_round_trip_is_exact_in_float32(ranges: list[float], stamp: float) -> None:
    scan = _scan(ranges, stamp=stamp, intensities=[float(i) for i in range(len(ranges))])
    back = laser_scan_from_msg(from_cdr(cdr(laser_scan_to_msg(scan), LASER_SCAN), LASER_SCAN))  # type: ignore[arg-type]
    expected = np.asarray(ranges, dtype=np.float32).astype(np.float64)
    np.testing.assert_array_equal(back.ranges, expected)  # nan == nan here; inf kept
    assert back.ranges.dtype == np.float64
    np.testing.assert_array_equal(back.intensities, scan.intensities)
    assert back.frame_id == "laser"
    assert abs(back.stamp - stamp) <= 1e-9 * max(1.0, stamp)
    assert back.angle_increment == float(np.float32(scan.angle_increment))
    assert back.range_max == float(np.float32(5.6))
    # a message decoded from bytes and one built in memory give the same scan
    direct = laser_scan_from_msg(laser_scan_to_msg(scan))
    np.testing.assert_array_equal(direct.ranges, back.ranges)
    assert direct.angle_min == back.angle_min


@settings(max_examples=50, deadline=None)
@given(rows=st.lists(st.tuples(_f32, _f32, _f32, _f32, _f32), max_size=30))
def test_point_cloud_round_trip_is_exact_in_float32(rows: list[tuple[float, ...]]) -> None:
    a = np.asarray(rows, dtype=np.float64).reshape(-1, 5)
    cloud = RadarPointCloud(stamp=2.0, frame_id="radar", points=a[:, :3], doppler=a[:, 3], snr=a[:, 4])
    back = point_cloud_from_msg(from_cdr(cdr(point_cloud_to_msg(cloud), POINT_CLOUD2), POINT_CLOUD2), 9)  # type: ignore[arg-type]
    np.testing.assert_array_equal(back.points, cloud.points)  # the inputs are float32-exact
    np.testing.assert_array_equal(back.doppler, cloud.doppler)
    np.testing.assert_array_equal(back.snr, cloud.snr)
    assert back.points.shape == (len(rows), 3)
    assert (back.stamp, back.frame_id, back.frame_number) == (2.0, "radar", 9)


def test_point_cloud_rounds_float64_to_float32() -> None:
    cloud = _cloud(5)
    back = point_cloud_from_msg(point_cloud_to_msg(cloud))
    np.testing.assert_array_equal(back.points, cloud.points.astype(np.float32).astype(np.float64))
    assert not np.array_equal(back.points, cloud.points)  # float64 detail is really lost


def test_point_cloud_field_layout() -> None:
    msg = point_cloud_to_msg(_cloud(4))
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
        ("x", 0, 7, 1),
        ("y", 4, 7, 1),
        ("z", 8, 7, 1),
        ("doppler", 12, 7, 1),
        ("snr", 16, 7, 1),
    ]
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 4, 20, 80)
    assert msg.is_bigendian is False
    assert msg.is_dense is True
    assert msg.data.dtype == np.uint8
    assert msg.data.size == 80
    # point 2's doppler sits at byte 2 * 20 + 12, little-endian float32
    (dop,) = struct.unpack_from("<f", msg.data.tobytes(), 2 * 20 + 12)
    assert dop == np.float32(_cloud(4).doppler[2])


def test_point_cloud_from_foreign_layout() -> None:
    """A big-endian cloud with the fields reordered and an extra field and padding still reads."""
    pts = np.array([[1.0, 2.0, 3.0, -0.5, 20.0], [4.0, 5.0, 6.0, 0.25, 30.0]])
    layout = {"snr": 0, "intensity": 4, "doppler": 8, "x": 12, "y": 16, "z": 20}
    step = 28
    data = bytearray(step * 2)
    for k, (x, y, z, d, s) in enumerate(pts):
        for name, v in (("x", x), ("y", y), ("z", z), ("doppler", d), ("snr", s), ("intensity", 99.0)):
            struct.pack_into(">f", data, k * step + layout[name], v)
    msg = PointCloud2(
        header=header(1.0, "radar"),
        height=1,
        width=2,
        fields=[PointField(name=n, offset=o, datatype=7, count=1) for n, o in layout.items()],
        is_bigendian=True,
        point_step=step,
        row_step=2 * step,
        data=np.frombuffer(bytes(data), dtype=np.uint8),
        is_dense=True,
    )
    back = point_cloud_from_msg(msg)
    np.testing.assert_array_equal(back.points, pts[:, :3])
    np.testing.assert_array_equal(back.doppler, pts[:, 3])
    np.testing.assert_array_equal(back.snr, pts[:, 4])


def test_point_cloud_from_msg_rejects_bad_layouts() -> None:
    msg = point_cloud_to_msg(_cloud(2))
    no_snr = PointCloud2(**{**msg.__dict__, "fields": msg.fields[:4]})
    with pytest.raises(MessageError, match="no field 'snr'"):
        point_cloud_from_msg(no_snr)
    f64 = [*msg.fields[:4], PointField(name="snr", offset=16, datatype=8, count=1)]
    with pytest.raises(MessageError, match="FLOAT32"):
        point_cloud_from_msg(PointCloud2(**{**msg.__dict__, "fields": f64}))
    short = PointCloud2(**{**msg.__dict__, "data": msg.data[:30]})
    with pytest.raises(MessageError, match="do not fit"):
        point_cloud_from_msg(short)


# --- conventions ----------------------------------------------------------------------------------


@settings(max_examples=100, deadline=None)
@given(theta=st.floats(-math.pi + 1e-9, math.pi - 1e-9))
def test_quaternion_from_yaw(theta: float) -> None:
    q = quaternion_from_yaw(theta)
    assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, rel_tol=1e-12)
    assert q.x == 0.0
    assert q.y == 0.0
    assert math.isclose(yaw_from_quaternion(q), theta, abs_tol=1e-12)
    # rotating the x axis by q (v' = v + 2w (u x v) + 2 u x (u x v)) gives (cos, sin): counter-clockwise
    u = np.array([q.x, q.y, q.z])
    v = np.array([1.0, 0.0, 0.0])
    t = 2.0 * np.cross(u, v)
    rotated = v + q.w * t + np.cross(u, t)
    np.testing.assert_allclose(rotated, [math.cos(theta), math.sin(theta), 0.0], atol=1e-12)


def test_odometry_fields() -> None:
    msg = odometry_to_msg(4.0, np.array([1.0, 2.0, math.pi / 2]), np.array([0.1, 0.2, -0.3]))
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    assert (p.x, p.y, p.z) == (1.0, 2.0, 0.0)
    assert math.isclose(q.z, math.sqrt(0.5))
    assert math.isclose(q.w, math.sqrt(0.5))
    tw = msg.twist.twist
    assert (tw.linear.x, tw.linear.y, tw.angular.z) == (0.1, 0.2, -0.3)


@pytest.mark.parametrize(
    ("stamp", "sec", "nanosec"),
    [(0.0, 0, 0), (12.25, 12, 250_000_000), (0.9999999999, 1, 0), (-0.5, -1, 500_000_000), (1e-9, 0, 1)],
)
def test_time_from_seconds(stamp: float, sec: int, nanosec: int) -> None:
    t = time_from_seconds(stamp)
    assert (t.sec, t.nanosec) == (sec, nanosec)
    assert abs(seconds_from_time(t) - stamp) <= 1e-9


def test_time_rejects_non_finite() -> None:
    with pytest.raises(MessageError, match="nan"):
        time_from_seconds(math.nan)


def test_cluster_markers() -> None:
    arr = clusters_to_markers(_clusters(), 2.0, frame_id="base_link", height_m=0.3)
    kinds = [(m.ns, m.id, m.type, m.action) for m in arr.markers]
    assert kinds == [
        ("", 0, 3, 3),  # DELETEALL
        ("clusters", 0, 3, 0),
        ("clusters", 1, 3, 0),
        ("cluster_velocity", 1, 0, 0),  # only cluster 1 has a measured velocity
        ("clusters", 2, 3, 0),
    ]
    cyl = arr.markers[2]
    assert (cyl.pose.position.x, cyl.pose.position.y, cyl.pose.position.z) == (2.0, -0.25, 0.15)
    assert (cyl.scale.x, cyl.scale.y, cyl.scale.z) == (0.4, 0.4, 0.3)
    assert cyl.header.frame_id == "base_link"
    arrow = arr.markers[3]
    # posed at the centroid, points in the marker's frame: the velocity comes back exactly
    assert (arrow.pose.position.x, arrow.pose.position.y) == (2.0, -0.25)
    assert [(p.x, p.y) for p in arrow.points] == [(0.0, 0.0), (-0.3, 0.1)]
    no_arrows = clusters_to_markers(_clusters(), 2.0, velocity_arrows=False)
    assert len(no_arrows.markers) == 4
