"""omniant types as ROS 2 messages and their CDR bytes.

Every conversion builds a message object of rosbags' ROS 2 Jazzy type store (``TYPESTORE``), which is
the reference serialiser: :func:`cdr` gives the bytes a ROS 2 node puts on the wire (4-byte
encapsulation header ``00 01 00 00``, then little-endian XCDR1; see /work/shared/ROS2_WIRE.md).

Conventions (ROS REPs):

- stamps: seconds as ``builtin_interfaces/Time`` ``(sec, nanosec)`` from the whole number of
  nanoseconds (``round(s * 1e9)``), so ``nanosec`` is always in ``[0, 1e9)``;
- ``/scan`` ``sensor_msgs/msg/LaserScan``: ROS stores the angles and ranges as float32; ``+inf`` (no
  return) and ``nan`` (error) survive, as REP 117 wants;
- RADAR points ``sensor_msgs/msg/PointCloud2``: one row of ``N`` points with float32 fields
  ``x, y, z, doppler, snr`` at offsets 0, 4, 8, 12, 16 (``point_step`` 20), little-endian;
- ``/odom`` ``nav_msgs/msg/Odometry``: pose ``[x, y, theta]`` in ``header.frame_id`` (yaw as the
  quaternion ``(0, 0, sin(theta/2), cos(theta/2))``), twist ``[vx, vy, omega]`` in
  ``child_frame_id`` (the robot frame, REP 105 / nav_msgs' definition);
- ``/cmd_vel`` ``geometry_msgs/msg/Twist`` ``[vx, vy, omega]`` in the robot frame;
- clusters ``visualization_msgs/msg/MarkerArray``: a DELETEALL marker first (so a viewer forgets the
  previous cycle's clusters), then one CYLINDER per cluster (position = centroid, diameter =
  ``2 * radius``) and one ARROW per cluster with a measured velocity (posed at the centroid, points
  ``(0, 0, 0)`` to ``v * 1 s``, so :func:`clusters_from_markers` recovers the velocity exactly);
- tracks ``/tracks`` ``visualization_msgs/msg/MarkerArray`` in ``odom``: DELETEALL, then per confirmed
  track a CYLINDER (namespace ``tracks``, the track's id) and its velocity ARROW (``track_velocity``);
- the navigator's local grid ``/map`` ``nav_msgs/msg/OccupancyGrid`` in ``odom``: row-major int8 cells,
  ``-1`` unknown, else the occupancy in percent; ``info.origin`` the corner of cell ``(0, 0)``;
- wheel encoders ``/joint_states`` ``sensor_msgs/msg/JointState``: the three wheels' cumulative
  angles ``2 pi * counts / counts_per_rev`` (rad, float64, so the integer counts come back exactly);
- transforms ``/tf`` and ``/tf_static`` ``tf2_msgs/msg/TFMessage`` (REP 105 frames): ``odom`` ->
  ``base_link`` from the pose estimate every cycle on ``/tf``; ``base_link`` -> ``laser`` and
  ``base_link`` -> ``radar`` (the sensors' ``frame_id`` in ``/scan`` and ``/radar/points``) from the
  mounts on ``/tf_static``, once. A planar pose ``[x, y, yaw]`` becomes translation ``(x, y, 0)`` and
  rotation :func:`quaternion_from_yaw`; the transform maps child-frame coordinates into the parent
  frame (tf2's convention: a point at the child's origin is at ``translation`` in the parent).

Nothing here does I/O; the type store is a read-only constant.

Over 400 lines because it is the one translation between omniant's types and ROS 2 messages, under the
conventions listed above (stamps, frames, float32 fields, marker layout): eight message types, most with a
conversion each way that the tests run as a round trip, make the length.
"""

from __future__ import annotations

import math
from typing import Any, Final, cast

import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.stores import ros2_jazzy as _ros

from omniant.control.pipeline import ControlOutput
from omniant.core.errors import OmniantError
from omniant.core.types import Clusters, FloatArray, IntArray, LaserScan, RadarPointCloud
from omniant.perception.tracking import Tracks

Duration = _ros.builtin_interfaces__msg__Duration
Time = _ros.builtin_interfaces__msg__Time
Point = _ros.geometry_msgs__msg__Point
Pose = _ros.geometry_msgs__msg__Pose
PoseWithCovariance = _ros.geometry_msgs__msg__PoseWithCovariance
Quaternion = _ros.geometry_msgs__msg__Quaternion
Twist = _ros.geometry_msgs__msg__Twist
TwistWithCovariance = _ros.geometry_msgs__msg__TwistWithCovariance
Vector3 = _ros.geometry_msgs__msg__Vector3
Odometry = _ros.nav_msgs__msg__Odometry
MapMetaData = _ros.nav_msgs__msg__MapMetaData
OccupancyGridMsg = _ros.nav_msgs__msg__OccupancyGrid
CompressedImage = _ros.sensor_msgs__msg__CompressedImage
LaserScanMsg = _ros.sensor_msgs__msg__LaserScan
PointCloud2 = _ros.sensor_msgs__msg__PointCloud2
PointField = _ros.sensor_msgs__msg__PointField
ColorRGBA = _ros.std_msgs__msg__ColorRGBA
JointStateMsg = _ros.sensor_msgs__msg__JointState
Header = _ros.std_msgs__msg__Header
Marker = _ros.visualization_msgs__msg__Marker
MarkerArray = _ros.visualization_msgs__msg__MarkerArray
MeshFile = _ros.visualization_msgs__msg__MeshFile
Transform = _ros.geometry_msgs__msg__Transform
TransformStamped = _ros.geometry_msgs__msg__TransformStamped
TFMessageMsg = _ros.tf2_msgs__msg__TFMessage

__all__ = [
    "GROUND_TRUTH_TOPIC",
    "JOINT_STATE",
    "JOINT_STATES_TOPIC",
    "LASER_SCAN",
    "MAP_TOPIC",
    "MARKER_ARRAY",
    "OCCUPANCY_GRID",
    "ODOMETRY",
    "POINT_CLOUD2",
    "RADAR_FIELDS",
    "TF_MESSAGE",
    "TF_STATIC_TOPIC",
    "TF_TOPIC",
    "TOPICS",
    "TRACKS_TOPIC",
    "TWIST",
    "TYPESTORE",
    "WHEEL_JOINTS",
    "MessageError",
    "cdr",
    "clusters_from_markers",
    "clusters_to_markers",
    "counts_from_joint_state",
    "cycle_messages",
    "from_cdr",
    "ground_truth_to_msg",
    "header",
    "joint_state_from_counts",
    "laser_scan_from_msg",
    "laser_scan_to_msg",
    "occupancy_grid_from_msg",
    "occupancy_grid_to_msg",
    "odometry_to_msg",
    "point_cloud_from_msg",
    "point_cloud_to_msg",
    "quaternion_from_yaw",
    "seconds_from_time",
    "static_transforms",
    "time_from_seconds",
    "tracks_to_markers",
    "transforms_from_msg",
    "transforms_to_msg",
    "twist_to_msg",
    "yaw_from_quaternion",
]

TYPESTORE: Final = get_typestore(Stores.ROS2_JAZZY)
"""rosbags' ROS 2 Jazzy (current LTS) type store: the reference definitions and serialiser."""

LASER_SCAN: Final = "sensor_msgs/msg/LaserScan"
POINT_CLOUD2: Final = "sensor_msgs/msg/PointCloud2"
ODOMETRY: Final = "nav_msgs/msg/Odometry"
TWIST: Final = "geometry_msgs/msg/Twist"
MARKER_ARRAY: Final = "visualization_msgs/msg/MarkerArray"
OCCUPANCY_GRID: Final = "nav_msgs/msg/OccupancyGrid"
MAP_TOPIC: Final = "/map"
TRACKS_TOPIC: Final = "/tracks"
TF_MESSAGE: Final = "tf2_msgs/msg/TFMessage"
TF_TOPIC: Final = "/tf"
"""Where ``odom`` -> ``base_link`` goes every cycle (tf2's dynamic transforms)."""
TF_STATIC_TOPIC: Final = "/tf_static"
"""Where ``base_link`` -> ``laser`` and ``base_link`` -> ``radar`` go once (tf2's static transforms,
transient local: a late subscriber still gets them where the transport keeps them)."""
ODOM_FRAME: Final = "odom"
BASE_FRAME: Final = "base_link"
LASER_FRAME: Final = "laser"
"""The LIDAR's frame: ``frame_id`` of every ``/scan`` (``omniant.sim.lidar`` and ``omniant.drivers.urg``)."""
RADAR_FRAME: Final = "radar"
"""The RADAR's frame: ``frame_id`` of every ``/radar/points`` (``omniant.sim.radar``, ``omniant.drivers``)."""
"""Where the tracker's confirmed tracks are published (``navigation.planner: omniant``)."""
"""Where the perception publishes the navigator's local grid (``navigation.planner: omniant``)."""

TOPICS: Final[dict[str, str]] = {
    "/scan": LASER_SCAN,
    "/radar/points": POINT_CLOUD2,
    "/odom": ODOMETRY,
    "/cmd_vel": TWIST,
    "/clusters": MARKER_ARRAY,
}
"""The sensor and control topics a trial publishes and their ROS 2 types (every cycle also ``/tf``,
and once ``/tf_static``; the planner's ``/tracks`` and ``/map`` when it has them)."""

GROUND_TRUTH_TOPIC: Final = "/ground_truth"
"""Where a simulator or the emulator publishes the robot's true pose and world twist: ``nav_msgs/msg/
Odometry`` with ``header.frame_id`` ``"world"`` (the course frame) and ``child_frame_id``
``"base_link"``; the twist is in ``base_link`` as for ``/odom``. Never published by the real robot."""
JOINT_STATES_TOPIC: Final = "/joint_states"
JOINT_STATE: Final = "sensor_msgs/msg/JointState"
WHEEL_JOINTS: Final = ("wheel_1_joint", "wheel_2_joint", "wheel_3_joint")
"""``/joint_states`` names of the three wheels, in the order of ``RobotParams.wheel_drive_angles_deg``."""

RADAR_FIELDS: Final = ("x", "y", "z", "doppler", "snr")
"""PointCloud2 field names of a RADAR cloud, each float32, packed in this order."""

_RADAR_DTYPE: Final = np.dtype([(name, "<f4") for name in RADAR_FIELDS])
_FLOAT32: Final = 7  # sensor_msgs/msg/PointField FLOAT32
_NS_PER_S: Final = 1_000_000_000


class MessageError(OmniantError):
    """A ROS 2 message cannot become an omniant type (wrong layout); the text says which field."""


def cdr(msg: object, msgtype: str | None = None) -> bytes:
    """The little-endian CDR bytes (with encapsulation header) of a message of type ``msgtype``.

    ``msgtype`` defaults to the message's own ``__msgtype__``.
    """
    typename = msgtype if msgtype is not None else str(getattr(msg, "__msgtype__"))  # noqa: B009
    return bytes(TYPESTORE.serialize_cdr(msg, typename, little_endian=True))


def from_cdr(data: bytes | memoryview, msgtype: str) -> object:
    """The message object of type ``msgtype`` decoded from CDR bytes (either endianness)."""
    return TYPESTORE.deserialize_cdr(data, msgtype)


def time_from_seconds(stamp_s: float) -> Time:
    """``builtin_interfaces/Time`` for ``stamp_s`` seconds: whole nanoseconds, ``nanosec`` in [0, 1e9)."""
    if not math.isfinite(stamp_s):
        raise MessageError(f"stamp: {stamp_s!r} s is not a finite time")
    sec, nanosec = divmod(round(stamp_s * _NS_PER_S), _NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def seconds_from_time(t: Time) -> float:
    """Seconds of a ``builtin_interfaces/Time``."""
    return t.sec + t.nanosec / _NS_PER_S


def header(stamp_s: float, frame_id: str) -> Header:
    """``std_msgs/Header`` with the stamp in seconds."""
    return Header(stamp=time_from_seconds(stamp_s), frame_id=frame_id)


def quaternion_from_yaw(theta: float) -> Quaternion:
    """Unit quaternion of a rotation by ``theta`` about z: ``(0, 0, sin(theta/2), cos(theta/2))``."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * theta), w=math.cos(0.5 * theta))


def yaw_from_quaternion(q: Quaternion) -> float:
    """Yaw in ``[-pi, pi]`` of a quaternion: ``atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))`` (ZYX angles)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


# --- LaserScan ------------------------------------------------------------------------------------


def laser_scan_to_msg(scan: LaserScan) -> LaserScanMsg:
    """``sensor_msgs/msg/LaserScan`` of a scan; ranges and intensities become float32."""
    return LaserScanMsg(
        header=header(scan.stamp, scan.frame_id),
        angle_min=float(scan.angle_min),
        angle_max=float(scan.angle_max),
        angle_increment=float(scan.angle_increment),
        time_increment=float(scan.time_increment),
        scan_time=float(scan.scan_time),
        range_min=float(scan.range_min),
        range_max=float(scan.range_max),
        ranges=np.asarray(scan.ranges, dtype=np.float32),
        intensities=np.asarray(scan.intensities, dtype=np.float32),
    )


def _f32(x: float) -> float:
    """A float as ROS' float32 field holds it."""
    return float(np.float32(x))


def laser_scan_from_msg(msg: LaserScanMsg) -> LaserScan:
    """The omniant scan of a ``sensor_msgs/msg/LaserScan``: float64 arrays holding the float32 values.

    Scalars are rounded to float32 too, so a message built here or decoded from CDR gives the same scan.
    """
    return LaserScan(
        stamp=seconds_from_time(msg.header.stamp),
        frame_id=msg.header.frame_id,
        angle_min=_f32(msg.angle_min),
        angle_max=_f32(msg.angle_max),
        angle_increment=_f32(msg.angle_increment),
        time_increment=_f32(msg.time_increment),
        scan_time=_f32(msg.scan_time),
        range_min=_f32(msg.range_min),
        range_max=_f32(msg.range_max),
        ranges=np.asarray(msg.ranges, dtype=np.float32).astype(np.float64),
        intensities=np.asarray(msg.intensities, dtype=np.float32).astype(np.float64),
    )


# --- PointCloud2 ----------------------------------------------------------------------------------


def point_cloud_to_msg(cloud: RadarPointCloud) -> PointCloud2:
    """``sensor_msgs/msg/PointCloud2`` of a RADAR frame: 1 x N points, float32 ``x y z doppler snr``.

    ``point_step`` 20 bytes, ``row_step`` 20 N, little-endian; ``is_dense`` when every value is
    finite. The frame counter has no place in PointCloud2 and is not carried.
    """
    n = len(cloud)
    rec = np.empty(n, dtype=_RADAR_DTYPE)
    rec["x"], rec["y"], rec["z"] = cloud.points[:, 0], cloud.points[:, 1], cloud.points[:, 2]
    rec["doppler"], rec["snr"] = cloud.doppler, cloud.snr
    finite = bool(np.isfinite(cloud.points).all() and np.isfinite(cloud.doppler).all())
    return PointCloud2(
        header=header(cloud.stamp, cloud.frame_id),
        height=1,
        width=n,
        fields=[
            PointField(name=name, offset=4 * i, datatype=_FLOAT32, count=1)
            for i, name in enumerate(RADAR_FIELDS)
        ],
        is_bigendian=False,
        point_step=_RADAR_DTYPE.itemsize,
        row_step=_RADAR_DTYPE.itemsize * n,
        data=rec.view(np.uint8).copy(),
        is_dense=finite and bool(np.isfinite(cloud.snr).all()),
    )


def point_cloud_from_msg(msg: PointCloud2, frame_number: int = 0) -> RadarPointCloud:
    """The RADAR frame of a ``sensor_msgs/msg/PointCloud2`` with float32 fields ``x y z doppler snr``.

    Any ``point_step``, field order, extra fields and either endianness are read; a missing field or
    one that is not a single float32 raises :class:`MessageError`. ``frame_number`` is not in the
    message and is taken from the caller.
    """
    by_name = {f.name: f for f in msg.fields}
    order = ">" if msg.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for name in RADAR_FIELDS:
        f = by_name.get(name)
        if f is None:
            raise MessageError(f"PointCloud2.fields: no field {name!r} (have {sorted(by_name)})")
        if f.datatype != _FLOAT32 or f.count != 1:
            raise MessageError(
                f"PointCloud2.fields[{name!r}]: need one FLOAT32 (7), got datatype {f.datatype} "
                f"count {f.count}"
            )
        names.append(name)
        formats.append(order + "f4")
        offsets.append(f.offset)
    n = msg.width * msg.height
    data = np.asarray(msg.data, dtype=np.uint8)
    if msg.point_step < max(offsets) + 4 or data.size < n * msg.point_step:
        raise MessageError(
            f"PointCloud2: {n} points of point_step {msg.point_step} do not fit the fields or "
            f"the {data.size} data bytes"
        )
    dt = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": msg.point_step})
    rows = data[: n * msg.point_step].view(dt) if n else np.zeros(0, dtype=dt)
    points = np.column_stack([rows["x"], rows["y"], rows["z"]]).astype(np.float64).reshape(-1, 3)
    return RadarPointCloud(
        stamp=seconds_from_time(msg.header.stamp),
        frame_id=msg.header.frame_id,
        points=points,
        doppler=rows["doppler"].astype(np.float64),
        snr=rows["snr"].astype(np.float64),
        frame_number=frame_number,
    )


# --- Odometry, Twist ------------------------------------------------------------------------------


def twist_to_msg(twist: FloatArray) -> Twist:
    """``geometry_msgs/msg/Twist`` of a robot-frame twist ``(3,)`` ``[vx, vy, omega]``."""
    vx, vy, omega = (float(v) for v in np.asarray(twist, dtype=np.float64).reshape(3))
    return Twist(linear=Vector3(x=vx, y=vy, z=0.0), angular=Vector3(x=0.0, y=0.0, z=omega))


def odometry_to_msg(
    stamp_s: float,
    pose: FloatArray,
    twist: FloatArray,
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
) -> Odometry:
    """``nav_msgs/msg/Odometry``: pose ``(3,)`` ``[x, y, theta]`` in ``frame_id``, twist ``(3,)`` in
    ``child_frame_id`` (the robot frame). Covariances are zero (not estimated).
    """
    x, y, theta = (float(v) for v in np.asarray(pose, dtype=np.float64).reshape(3))
    return Odometry(
        header=header(stamp_s, frame_id),
        child_frame_id=child_frame_id,
        pose=PoseWithCovariance(
            pose=Pose(position=Point(x=x, y=y, z=0.0), orientation=quaternion_from_yaw(theta)),
            covariance=np.zeros(36, dtype=np.float64),
        ),
        twist=TwistWithCovariance(twist=twist_to_msg(twist), covariance=np.zeros(36, dtype=np.float64)),
    )


def ground_truth_to_msg(stamp_s: float, pose: FloatArray, twist_world: FloatArray) -> Odometry:
    """The ``/ground_truth`` message: true pose ``(3,)`` in ``world`` and the true world-frame twist
    ``(3,)`` ``[vx, vy, omega]`` rotated into ``base_link`` (nav_msgs' convention for the twist)."""
    p = np.asarray(pose, dtype=np.float64).reshape(3)
    w = np.asarray(twist_world, dtype=np.float64).reshape(3)
    c, s = math.cos(float(p[2])), math.sin(float(p[2]))
    body = np.array([c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2]])
    return odometry_to_msg(stamp_s, p, body, frame_id="world")


# --- Transforms -----------------------------------------------------------------------------------


def transforms_to_msg(stamp_s: float, transforms: list[tuple[str, str, FloatArray]]) -> TFMessageMsg:
    """``tf2_msgs/msg/TFMessage`` of planar transforms ``(parent, child, pose (3,) [x, y, yaw])``, all
    stamped ``stamp_s``: translation ``(x, y, 0)``, rotation :func:`quaternion_from_yaw` ``(yaw)``."""
    out = []
    for parent, child, pose in transforms:
        x, y, yaw = (float(v) for v in np.asarray(pose, dtype=np.float64).reshape(3))
        out.append(
            TransformStamped(
                header=header(stamp_s, parent),
                child_frame_id=child,
                transform=Transform(translation=Vector3(x=x, y=y, z=0.0), rotation=quaternion_from_yaw(yaw)),
            )
        )
    return TFMessageMsg(transforms=out)


def transforms_from_msg(msg: TFMessageMsg) -> list[tuple[str, str, FloatArray]]:
    """``(parent, child, [x, y, yaw])`` of each transform of a ``TFMessage``, in order (yaw by
    :func:`yaw_from_quaternion`). Raises :class:`MessageError` naming the transform for one that is
    not planar (``z`` translation, or a rotation about another axis than z) or not a unit quaternion."""
    out = []
    for i, t in enumerate(msg.transforms):
        q, v = t.transform.rotation, t.transform.translation
        norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
        if abs(norm - 1.0) > 1e-6 or abs(q.x) > 1e-9 or abs(q.y) > 1e-9 or abs(v.z) > 1e-9:
            raise MessageError(
                f"TFMessage: transforms[{i}] {t.header.frame_id!r} -> {t.child_frame_id!r} is not a planar "
                f"rigid transform (z {v.z!r}, rotation {(q.x, q.y, q.z, q.w)!r})"
            )
        pose = np.array([v.x, v.y, yaw_from_quaternion(q)], dtype=np.float64)
        out.append((str(t.header.frame_id), str(t.child_frame_id), pose))
    return out


def static_transforms(stamp_s: float, lidar_mount: FloatArray, radar_mount: FloatArray) -> TFMessageMsg:
    """The ``/tf_static`` message: ``base_link`` -> ``laser`` at ``lidar_mount`` and ``base_link`` ->
    ``radar`` at ``radar_mount`` (robot-frame poses ``(3,)`` ``[x, y, yaw]``, the controller's)."""
    return transforms_to_msg(
        stamp_s, [(BASE_FRAME, LASER_FRAME, lidar_mount), (BASE_FRAME, RADAR_FRAME, radar_mount)]
    )


# --- Clusters -------------------------------------------------------------------------------------


def _marker(
    stamp: Header, ns: str, ident: int, kind: int, action: int, pose: Pose, scale: Vector3, color: ColorRGBA
) -> Marker:
    return Marker(
        header=stamp,
        ns=ns,
        id=ident,
        type=kind,
        action=action,
        pose=pose,
        scale=scale,
        color=color,
        lifetime=Duration(sec=0, nanosec=0),
        frame_locked=False,
        points=[],
        colors=[],
        texture_resource="",
        texture=CompressedImage(header=stamp, format="", data=np.zeros(0, dtype=np.uint8)),
        uv_coordinates=[],
        text="",
        mesh_resource="",
        mesh_file=MeshFile(filename="", data=np.zeros(0, dtype=np.uint8)),
        mesh_use_embedded_materials=False,
    )


def clusters_to_markers(
    clusters: Clusters,
    stamp_s: float,
    frame_id: str = "base_link",
    height_m: float = 0.2,
    velocity_arrows: bool = True,
) -> MarkerArray:
    """``visualization_msgs/msg/MarkerArray`` of clusters in ``frame_id``.

    Marker 0 is DELETEALL; then cluster ``k`` is CYLINDER ``id=k`` in namespace ``clusters`` at
    ``(cx, cy, height_m / 2)`` with scale ``(2 r, 2 r, height_m)``; with ``velocity_arrows`` a
    cluster with a measured velocity also gets ARROW ``id=k`` in namespace ``cluster_velocity`` from
    the centroid to ``centroid + velocity * 1 s`` (``points`` form: scale = shaft and head diameters).
    ``height_m`` is a display choice (assumption: about the height of the course's obstacles).
    """
    hdr = header(stamp_s, frame_id)
    identity = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    origin = Pose(position=Point(x=0.0, y=0.0, z=0.0), orientation=identity)
    clear = ColorRGBA(r=0.0, g=0.0, b=0.0, a=0.0)
    markers = [
        _marker(hdr, "", 0, Marker.CYLINDER, Marker.DELETEALL, origin, Vector3(x=0.0, y=0.0, z=0.0), clear)
    ]
    cyl_color = ColorRGBA(r=1.0, g=0.4, b=0.0, a=0.6)
    arrow_color = ColorRGBA(r=0.0, g=0.6, b=1.0, a=1.0)
    z = 0.5 * height_m
    for k in range(len(clusters)):
        cx, cy = float(clusters.centroid[k, 0]), float(clusters.centroid[k, 1])
        d = 2.0 * float(clusters.radius[k])
        pose = Pose(position=Point(x=cx, y=cy, z=z), orientation=identity)
        markers.append(
            _marker(
                hdr,
                "clusters",
                k,
                Marker.CYLINDER,
                Marker.ADD,
                pose,
                Vector3(x=d, y=d, z=height_m),
                cyl_color,
            )
        )
        if velocity_arrows and bool(clusters.has_velocity[k]):
            vx, vy = float(clusters.velocity[k, 0]), float(clusters.velocity[k, 1])
            arrow = _marker(
                hdr,
                "cluster_velocity",
                k,
                Marker.ARROW,
                Marker.ADD,
                pose,
                Vector3(x=0.03, y=0.06, z=0.06),
                arrow_color,
            )
            arrow.points = [Point(x=0.0, y=0.0, z=0.0), Point(x=vx, y=vy, z=0.0)]
            markers.append(arrow)
    # rosbags' Jazzy MarkerArray is Dashing's class, annotated with Dashing's Marker: same fields.
    return MarkerArray(markers=cast("list[Any]", markers))


def clusters_from_markers(msg: MarkerArray) -> Clusters:
    """The clusters of a :func:`clusters_to_markers` array, exactly (float64 throughout).

    CYLINDER ``ADD`` markers of namespace ``clusters`` give centroids and radii (``scale.x / 2``),
    ARROW markers of ``cluster_velocity`` with the same id give velocities (``points[1]``); other
    markers (DELETEALL, other namespaces) are ignored. Raises :class:`MessageError` naming the
    marker for an arrow without a cylinder or with fewer than two points, or a repeated id."""
    cyl: dict[int, tuple[float, float, float]] = {}
    vel: dict[int, tuple[float, float]] = {}
    for i, m in enumerate(msg.markers):
        if m.action != Marker.ADD:
            continue
        if m.ns == "clusters" and m.type == Marker.CYLINDER:
            if m.id in cyl:
                raise MessageError(f"MarkerArray: markers[{i}]: cluster id {m.id} repeated")
            p = m.pose.position
            cyl[m.id] = (float(p.x), float(p.y), 0.5 * float(m.scale.x))
        elif m.ns == "cluster_velocity" and m.type == Marker.ARROW:
            if len(m.points) < 2:
                raise MessageError(f"MarkerArray: markers[{i}]: velocity arrow {m.id} needs 2 points")
            vel[m.id] = (float(m.points[1].x), float(m.points[1].y))
    orphans = sorted(set(vel) - set(cyl))
    if orphans:
        raise MessageError(f"MarkerArray: velocity arrows {orphans} have no cluster cylinder")
    ids = sorted(cyl)
    centroid = np.array([cyl[k][:2] for k in ids], dtype=np.float64).reshape(-1, 2)
    radius = np.array([cyl[k][2] for k in ids], dtype=np.float64)
    velocity = np.array([vel.get(k, (0.0, 0.0)) for k in ids], dtype=np.float64).reshape(-1, 2)
    has = np.array([k in vel for k in ids], dtype=bool)
    return Clusters(centroid=centroid, radius=radius, velocity=velocity, has_velocity=has)


# --- Wheel encoders -------------------------------------------------------------------------------


def tracks_to_markers(
    tracks: Tracks, stamp_s: float, frame_id: str = "odom", height_m: float = 0.2
) -> MarkerArray:
    """``visualization_msgs/msg/MarkerArray`` of the confirmed ``tracks`` in ``frame_id``: DELETEALL,
    then per track a CYLINDER in namespace ``tracks`` with the track's id (position, diameter ``2 r``;
    green if moving, grey if static) and an ARROW in ``track_velocity`` from it to where its velocity
    takes it in 1 s. Ids are the tracker's, never reused, so a viewer follows a track by its id."""
    hdr = header(stamp_s, frame_id)
    identity = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    origin = Pose(position=Point(x=0.0, y=0.0, z=0.0), orientation=identity)
    clear = ColorRGBA(r=0.0, g=0.0, b=0.0, a=0.0)
    zero = Vector3(x=0.0, y=0.0, z=0.0)
    markers = [_marker(hdr, "", 0, Marker.CYLINDER, Marker.DELETEALL, origin, zero, clear)]
    moving_color = ColorRGBA(r=0.1, g=_MOVING_GREEN, b=0.2, a=0.7)
    static_color = ColorRGBA(r=0.5, g=0.5, b=0.5, a=0.5)
    arrow_color = ColorRGBA(r=0.1, g=0.5, b=0.1, a=1.0)
    for k in np.flatnonzero(tracks.confirmed):
        x, y = float(tracks.position[k, 0]), float(tracks.position[k, 1])
        d = 2.0 * float(tracks.radius[k])
        pose = Pose(position=Point(x=x, y=y, z=0.5 * height_m), orientation=identity)
        tid = int(tracks.id[k]) % 2**31  # Marker.id is int32
        color = moving_color if bool(tracks.moving[k]) else static_color
        size = Vector3(x=d, y=d, z=height_m)
        markers.append(_marker(hdr, "tracks", tid, Marker.CYLINDER, Marker.ADD, pose, size, color))
        shaft = Vector3(x=0.03, y=0.06, z=0.06)
        arrow = _marker(hdr, "track_velocity", tid, Marker.ARROW, Marker.ADD, pose, shaft, arrow_color)
        vx, vy = float(tracks.velocity[k, 0]), float(tracks.velocity[k, 1])
        arrow.points = [Point(x=0.0, y=0.0, z=0.0), Point(x=vx, y=vy, z=0.0)]
        markers.append(arrow)
    return MarkerArray(markers=cast("list[Any]", markers))


_MOVING_GREEN: Final = 0.8
"""The green of a moving track's cylinder (a static one's is 0.5): how ``/tracks`` says "moving"."""


def tracks_from_markers(msg: MarkerArray) -> Tracks:
    """The confirmed tracks of a :func:`tracks_to_markers` array: ids, positions, radii
    (``scale.x / 2``), velocities (the arrow's ``points[1]``) and moving flags (the cylinder's
    colour), exactly as the tracker had them (float64 throughout). What the array does not carry is
    neutral: zero covariance, hit, miss and age counts. Other markers are ignored; an arrow without a
    cylinder, with fewer than two points, or a repeated id raises :class:`MessageError`."""
    cyl: dict[int, tuple[float, float, float, bool]] = {}
    vel: dict[int, tuple[float, float]] = {}
    for i, m in enumerate(msg.markers):
        if m.action != Marker.ADD:
            continue
        if m.ns == "tracks" and m.type == Marker.CYLINDER:
            if m.id in cyl:
                raise MessageError(f"MarkerArray: markers[{i}]: track id {m.id} repeated")
            p = m.pose.position
            moving = abs(float(m.color.g) - _MOVING_GREEN) < 0.05
            cyl[m.id] = (float(p.x), float(p.y), 0.5 * float(m.scale.x), moving)
        elif m.ns == "track_velocity" and m.type == Marker.ARROW:
            if len(m.points) < 2:
                raise MessageError(f"MarkerArray: markers[{i}]: track velocity arrow {m.id} needs 2 points")
            vel[m.id] = (float(m.points[1].x), float(m.points[1].y))
    orphans = sorted(set(vel) - set(cyl))
    if orphans:
        raise MessageError(f"MarkerArray: track velocity arrows {orphans} have no track cylinder")
    ids = list(cyl)
    n = len(ids)
    zeros = np.zeros(n, dtype=np.int64)
    return Tracks(
        id=np.array(ids, dtype=np.int64),
        position=np.array([cyl[k][:2] for k in ids], dtype=np.float64).reshape(-1, 2),
        velocity=np.array([vel.get(k, (0.0, 0.0)) for k in ids], dtype=np.float64).reshape(-1, 2),
        covariance=np.zeros((n, 4, 4)),
        radius=np.array([cyl[k][2] for k in ids], dtype=np.float64),
        confirmed=np.ones(n, dtype=np.bool_),
        moving=np.array([cyl[k][3] for k in ids], dtype=np.bool_),
        hits=zeros,
        misses=zeros.copy(),
        age=zeros.copy(),
    )


NO_TRACKS: Final[Tracks] = tracks_from_markers(MarkerArray(markers=[]))
"""No track (what a planner plans with when no ``/tracks`` of its cycle came)."""


def occupancy_grid_to_msg(
    values: np.ndarray, origin: FloatArray, cell_m: float, stamp_s: float, frame_id: str = "odom"
) -> OccupancyGridMsg:
    """``nav_msgs/msg/OccupancyGrid`` of grid ``values`` ``(rows, cols)`` int8 (``-1`` unknown, else
    0-100), row ``i`` column ``j`` at ``origin + (j, i) * cell_m`` in ``frame_id``: row-major
    ``data``, ``info.origin`` the corner of cell ``(0, 0)`` with no rotation, as nav_msgs defines it."""
    v = np.asarray(values, dtype=np.int8)
    rows, cols = v.shape
    corner = Pose(
        position=Point(x=float(origin[0]), y=float(origin[1]), z=0.0),
        orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
    )
    info = MapMetaData(
        map_load_time=time_from_seconds(stamp_s), resolution=float(cell_m), width=cols, height=rows,
        origin=corner,
    )  # fmt: skip
    return OccupancyGridMsg(header=header(stamp_s, frame_id), info=info, data=v.reshape(-1).copy())


def occupancy_grid_from_msg(msg: OccupancyGridMsg) -> tuple[np.ndarray, FloatArray, float]:
    """``(values (height, width) int8, origin (2,), cell_m)`` of an :func:`occupancy_grid_to_msg`
    message. ``resolution`` is float32 on the wire. Raises :class:`MessageError` naming the field for
    data of the wrong length, values outside ``-1..100``, a rotated origin or a non-positive
    resolution."""
    info = msg.info
    w, h = int(info.width), int(info.height)
    data = np.asarray(msg.data, dtype=np.int8)
    if data.shape[0] != w * h:
        raise MessageError(f"OccupancyGrid: data has {data.shape[0]} cells, info says {w} x {h}")
    if data.size and (int(data.min()) < -1 or int(data.max()) > 100):
        raise MessageError("OccupancyGrid: data values must be -1 (unknown) or 0..100")
    q = info.origin.orientation
    if (q.x, q.y, q.z) != (0.0, 0.0, 0.0):
        raise MessageError("OccupancyGrid: info.origin is rotated; only axis-aligned grids are read")
    if not (math.isfinite(info.resolution) and info.resolution > 0.0):
        raise MessageError(f"OccupancyGrid: info.resolution {info.resolution!r} must be > 0")
    origin = np.array((info.origin.position.x, info.origin.position.y), dtype=np.float64)
    return data.reshape(h, w), origin, float(info.resolution)


def joint_state_from_counts(stamp_s: float, counts: IntArray, counts_per_rev: int) -> JointStateMsg:
    """``sensor_msgs/msg/JointState`` of cumulative encoder counts ``(3,)`` as wheel angles (rad):
    names :data:`WHEEL_JOINTS`, ``position = 2 pi * counts / counts_per_rev``, no velocity or effort."""
    c = np.asarray(counts, dtype=np.int64).reshape(3)
    return JointStateMsg(
        header=header(stamp_s, "base_link"),
        name=list(WHEEL_JOINTS),
        position=c.astype(np.float64) * (2.0 * math.pi / counts_per_rev),
        velocity=np.zeros(0, dtype=np.float64),
        effort=np.zeros(0, dtype=np.float64),
    )


def counts_from_joint_state(msg: JointStateMsg, counts_per_rev: int) -> IntArray:
    """The cumulative encoder counts ``(3,)`` of a :func:`joint_state_from_counts` message.

    The wheels are looked up by name (any order, other joints ignored); raises :class:`MessageError`
    for a missing wheel, a non-finite angle or one that is not a whole number of counts (1e-6)."""
    names = list(msg.name)
    pos = np.asarray(msg.position, dtype=np.float64)
    if len(pos) != len(names):
        raise MessageError(f"JointState: {len(names)} names but {len(pos)} positions")
    out = np.zeros(3, dtype=np.int64)
    for k, joint in enumerate(WHEEL_JOINTS):
        if joint not in names:
            raise MessageError(f"JointState: no joint {joint!r} (have {names})")
        value = float(pos[names.index(joint)]) * counts_per_rev / (2.0 * math.pi)
        if not math.isfinite(value) or abs(value - round(value)) > 1e-6:
            raise MessageError(f"JointState: {joint} = {pos[names.index(joint)]!r} rad is not whole counts")
        out[k] = round(value)
    return out


def cycle_messages(
    t: float, scan: LaserScan | None, cloud: RadarPointCloud | None, output: ControlOutput | None
) -> list[tuple[str, str, object]]:
    """``(topic, msgtype, message)`` of one control cycle, in publish order: ``/scan`` and
    ``/radar/points`` for the data given (pass None for data that is not new), then, if the controller
    stepped (``output``), ``/odom`` (its pose estimate and twist), ``/cmd_vel`` and ``/clusters``, and
    ``/tracks`` and ``/map`` when it tracked and planned on a grid (``ControlOutput.tracks``,
    ``ControlOutput.grid``), and ``/tf`` (``odom`` -> ``base_link`` at the pose estimate), all stamped
    ``t`` (seconds). Recording, live publishing and the robot runtime share it."""
    msgs: list[tuple[str, str, object]] = []
    if scan is not None:
        msgs.append(("/scan", LASER_SCAN, laser_scan_to_msg(scan)))
    if cloud is not None:
        msgs.append(("/radar/points", POINT_CLOUD2, point_cloud_to_msg(cloud)))
    if output is not None:
        msgs.append(("/odom", ODOMETRY, odometry_to_msg(t, output.pose_estimate, output.twist)))
        msgs.append(("/cmd_vel", TWIST, twist_to_msg(output.twist)))
        msgs.append(("/clusters", MARKER_ARRAY, clusters_to_markers(output.clusters, t)))
        if output.tracks is not None:
            msgs.append((TRACKS_TOPIC, MARKER_ARRAY, tracks_to_markers(output.tracks, t)))
        if output.grid is not None:
            msgs.append((MAP_TOPIC, OCCUPANCY_GRID, occupancy_grid_to_msg(*output.grid, t)))
        odom_tf = transforms_to_msg(t, [(ODOM_FRAME, BASE_FRAME, output.pose_estimate)])
        msgs.append((TF_TOPIC, TF_MESSAGE, odom_tf))
    return msgs
