"""Message and scene types shared by every part of omniant.

Shapes follow one convention everywhere: point arrays are ``(N, 2)`` float64 ``[x, y]``; poses are
``(3,)`` float64 ``[x, y, theta]``; twists are ``(3,)`` float64 ``[vx, vy, omega]``. Units are SI
(m, s, rad). Message types carry the field names of their ROS 2 counterparts so that crossing to a
ROS 2 network or an MCAP file is a serialisation, not a translation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

FloatArray: TypeAlias = NDArray[np.float64]
IntArray: TypeAlias = NDArray[np.int64]
BoolArray: TypeAlias = NDArray[np.bool_]


def _empty(cols: int) -> FloatArray:
    return np.zeros((0, cols), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class LaserScan:
    """A planar laser scan, shaped like ``sensor_msgs/msg/LaserScan``.

    ``ranges[i]`` is the distance in metres measured along the beam at angle
    ``angle_min + i * angle_increment`` in the sensor frame ``frame_id``. Following REP 117, a beam
    with no return holds ``+inf`` and a beam in error holds ``nan``; neither is ever a distance.
    ``stamp`` is the acquisition time in seconds (simulation time or the device clock).
    """

    stamp: float
    frame_id: str
    angle_min: float
    angle_max: float
    angle_increment: float
    time_increment: float
    scan_time: float
    range_min: float
    range_max: float
    ranges: FloatArray
    intensities: FloatArray = field(default_factory=lambda: np.zeros(0, dtype=np.float64))

    @property
    def angles(self) -> FloatArray:
        """Beam angles in the sensor frame, shape ``(N,)``."""
        n = self.ranges.shape[0]
        return self.angle_min + self.angle_increment * np.arange(n, dtype=np.float64)

    def with_ranges(self, ranges: FloatArray) -> LaserScan:
        """This scan with ``ranges`` in place of its own: ``dataclasses.replace(self, ranges=ranges)``,
        built field by field (``replace`` costs about 5 us, the controller's cleaning calls this every
        cycle; tests/core/test_types.py holds the two equal on every field)."""
        return LaserScan(
            self.stamp, self.frame_id, self.angle_min, self.angle_max, self.angle_increment,
            self.time_increment, self.scan_time, self.range_min, self.range_max, ranges, self.intensities,
        )  # fmt: skip

    def as_carried(self) -> LaserScan:
        """This scan as a ``sensor_msgs/msg/LaserScan`` carries it: the ranges, intensities and float
        fields rounded to float32 (held in float64), the stamp and frame as they are. The controller
        works on this, so a live run, the node graph and a replay of a recording see the same values
        to the last bit (``omniant.rosio.messages.laser_scan_from_msg`` gives the same)."""

        def f32(x: float) -> float:
            return float(np.float32(x))

        return LaserScan(
            self.stamp, self.frame_id, f32(self.angle_min), f32(self.angle_max),
            f32(self.angle_increment), f32(self.time_increment), f32(self.scan_time),
            f32(self.range_min), f32(self.range_max),
            self.ranges.astype(np.float32).astype(np.float64),
            self.intensities.astype(np.float32).astype(np.float64),
        )  # fmt: skip

    def valid(self) -> BoolArray:
        """Mask of beams holding a real distance inside ``[range_min, range_max]``."""
        r = self.ranges
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r >= self.range_min) & (r <= self.range_max)


@dataclass(frozen=True, slots=True)
class Scene:
    """Every obstacle surface at one instant, in the world frame.

    - ``segments``: ``(M, 4)`` ``[x1, y1, x2, y2]``: walls and polygon edges.
    - ``circles``: ``(K, 3)`` ``[cx, cy, r]``.
    - ``segment_velocity`` ``(M, 2)`` / ``circle_velocity`` ``(K, 2)``: the world-frame velocity of
      the obstacle each primitive belongs to (zero for static ones), for Doppler sensors.
    - ``segment_obstacle`` ``(M,)`` / ``circle_obstacle`` ``(K,)``: index of the owning obstacle in
      the course (walls are ``-1``), so a sensor hit or a distance can be traced to an obstacle.
    """

    segments: FloatArray = field(default_factory=lambda: _empty(4))
    circles: FloatArray = field(default_factory=lambda: _empty(3))
    segment_velocity: FloatArray = field(default_factory=lambda: _empty(2))
    circle_velocity: FloatArray = field(default_factory=lambda: _empty(2))
    segment_obstacle: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    circle_obstacle: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @classmethod
    def from_primitives(cls, segments: object = (), circles: object = ()) -> Scene:
        """A static scene from wall segments ``(M, 4)`` and circles ``(K, 3)`` (anything array-like).

        Every primitive is at rest; segments are walls (owner ``-1``) and circle ``k`` is obstacle
        ``k``. For hand-built scenes in tests, examples and benchmarks.
        """
        seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
        cir = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
        m, k = seg.shape[0], cir.shape[0]
        return cls(
            segments=seg,
            circles=cir,
            segment_velocity=np.zeros((m, 2), dtype=np.float64),
            circle_velocity=np.zeros((k, 2), dtype=np.float64),
            segment_obstacle=np.full(m, -1, dtype=np.int64),
            circle_obstacle=np.arange(k, dtype=np.int64),
        )

    def __post_init__(self) -> None:
        m, k = self.segments.shape[0], self.circles.shape[0]
        if self.segments.shape != (m, 4) or self.circles.shape != (k, 3):
            raise ValueError(
                f"Scene: segments must be (M, 4) and circles (K, 3), got "
                f"{self.segments.shape} and {self.circles.shape}"
            )
        for name, arr, shape in (
            ("segment_velocity", self.segment_velocity, (m, 2)),
            ("circle_velocity", self.circle_velocity, (k, 2)),
            ("segment_obstacle", self.segment_obstacle, (m,)),
            ("circle_obstacle", self.circle_obstacle, (k,)),
        ):
            if arr.shape != shape:
                raise ValueError(f"Scene: {name} must have shape {shape}, got {arr.shape}")


@dataclass(frozen=True, slots=True)
class Clusters:
    """Obstacle clusters from perception, in the frame of the points they came from.

    - ``centroid``: ``(K, 2)`` mean position of the member points.
    - ``radius``: ``(K,)`` distance from the centroid to its farthest member point (>= 0).
    - ``velocity``: ``(K, 2)`` estimated velocity (zero where the sensor gives none, e.g. LIDAR).
    - ``has_velocity``: ``(K,)`` True where ``velocity`` was measured rather than assumed zero.
    """

    centroid: FloatArray = field(default_factory=lambda: _empty(2))
    radius: FloatArray = field(default_factory=lambda: np.zeros(0, dtype=np.float64))
    velocity: FloatArray = field(default_factory=lambda: _empty(2))
    has_velocity: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))

    def __len__(self) -> int:
        return int(self.centroid.shape[0])


@dataclass(frozen=True, slots=True)
class RadarPointCloud:
    """One frame of a mmWave radar's detected points, shaped like the fields of the
    ``sensor_msgs/msg/PointCloud2`` it is published as (``x, y, z, doppler, snr``).

    - ``points``: ``(N, 3)`` ``[x, y, z]`` in the sensor frame ``frame_id`` (x along the boresight,
      y left, z up), metres.
    - ``doppler``: ``(N,)`` radial velocity in m/s with TI's sign: positive = moving away from the
      sensor. It is the line-of-sight component of the target's velocity **relative to the sensor**.
    - ``snr``: ``(N,)`` signal-to-noise ratio in dB.
    - ``stamp``: acquisition time in seconds; ``frame_number``: the sensor's frame counter.
    """

    stamp: float
    frame_id: str
    points: FloatArray = field(default_factory=lambda: _empty(3))
    doppler: FloatArray = field(default_factory=lambda: np.zeros(0, dtype=np.float64))
    snr: FloatArray = field(default_factory=lambda: np.zeros(0, dtype=np.float64))
    frame_number: int = 0

    def __post_init__(self) -> None:
        n = self.points.shape[0]
        if self.points.shape != (n, 3) or self.doppler.shape != (n,) or self.snr.shape != (n,):
            raise ValueError(
                f"RadarPointCloud: points must be (N, 3) with doppler and snr (N,), got "
                f"{self.points.shape}, {self.doppler.shape}, {self.snr.shape}"
            )

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def as_carried(self) -> RadarPointCloud:
        """This frame as its ``sensor_msgs/msg/PointCloud2`` carries it: points, Doppler and SNR rounded
        to float32 (held in float64), stamp, frame and counter as they are (see ``LaserScan.as_carried``)."""

        def f32(a: FloatArray) -> FloatArray:
            return a.astype(np.float32).astype(np.float64)

        return RadarPointCloud(
            self.stamp, self.frame_id, f32(self.points), f32(self.doppler), f32(self.snr), self.frame_number
        )


def rotation(theta: float) -> FloatArray:
    """Robot-to-world rotation ``R(theta) = [[cos, -sin], [sin, cos]]`` (counter-clockwise)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]], dtype=np.float64)


def wrap_angle(a: FloatArray | float) -> FloatArray:
    """Wrap angles to ``[-pi, pi)``."""
    return np.asarray((np.asarray(a, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi)
