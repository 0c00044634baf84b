"""LIDAR-RADAR fusion: RADAR velocities onto LIDAR clusters (docs/perception.md, "LIDAR–RADAR fusion").

The LIDAR gives the shape (clusters of bounded radius, no velocity); the RADAR gives, for its moving
points, the line-of-sight component of their world velocity (``radar.detect_radar``). Fusion lends each
LIDAR cluster the velocity of the moving RADAR detections that fall on it. Static detections never
lend anything: their compensated radial velocity is noise around zero.

Moving detections that fall on no LIDAR cluster are appended as extra clusters when they could matter
(within ``unmatched_range_m`` of the robot, or approaching it): a ghost costs a detour, a missed
target may cost a collision (docs: why that side is the safer one).

Static detections lend nothing, but with ``see_through`` (the ``omniant`` preset) those the LIDAR
sees through are obstacles too (``lidar_sees_through``): a static RADAR return within
``see_through_range_m`` where every LIDAR beam within ``see_through_window_deg`` of its bearing
reaches ``see_through_margin_m`` beyond it, or returns nothing. That is a surface the LIDAR does not
see (glass); a RADAR return behind a surface the LIDAR does see (a multipath ghost beyond a wall, or
an object behind a nearer one) contradicts nothing the LIDAR knows and is left out. Such surfaces are
kept in the odometry frame (``SeeThrough``) until the RADAR has looked there ``see_through_misses``
frames in a row and found nothing, or ``see_through_keep_s`` has passed: the LIDAR's view says
nothing about them, and a robot rounding a glass panel has it beside it, out of the RADAR's ±60°,
for seconds. A surface is an obstacle once found in ``see_through_confirm`` frames: a ghost or a
clutter point of one frame is not (in the metal corridor, single ghosts in the way kept the robot
from a gap until its time ran out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from omniant.core.config import check_fields
from omniant.core.sensors import SensorFov, in_view
from omniant.core.types import BoolArray, Clusters, FloatArray, LaserScan
from omniant.perception.detection import to_robot_frame
from omniant.perception.radar import RadarDetections


@dataclass(frozen=True, slots=True)
class FusionParams:
    """How moving RADAR detections are matched to LIDAR clusters.

    - ``match_distance_m = 0.20``: **assumption**. A detection matches the cluster whose disk surface
      is nearest, if that gap ``|p - c| - r`` (negative inside) is at most this. One 14° azimuth bin of the
      AWR1642 (8 virtual antennas) is +-0.12 m wide at 1 m, and the LIDAR scan and RADAR frame are up
      to one 0.1 s frame apart (0.03 m at 0.3 m/s relative speed). With LIDAR clusters of radius
      <= 0.10 m this is up to 0.30 m from the centroid.
    - ``add_unmatched = True``, ``unmatched_range_m = 0.7`` (the avoidance's default warning zone,
      ``AvoidanceParams.warning_zone_m``; keep them in step), ``unmatched_radius_m = 0.10`` (the
      RADAR radius floor, ``RadarClusteringParams.min_radius_m``).
    - ``see_through = False`` (on in the ``omniant`` preset): static detections the LIDAR sees
      through become clusters of ``unmatched_radius_m`` (module docstring).
      ``see_through_window_deg = 7``: half of one 14° azimuth bin of the AWR1642's 8 virtual
      antennas (docs/perception.md), the uncertainty of a return's bearing.
      ``see_through_margin_m = 0.15``: **assumption**, a LIDAR return this much nearer than, or
      beyond, the RADAR return (its range bins are 4.4 cm, the URG-04LX's error ±3 % of range) is
      the same surface. ``see_through_range_m = 1.5``: the avoidance's 1 m gate and a period of
      travel; farther returns do not steer it. ``see_through_keep_s = 5``: **assumption**, how long
      such a surface is kept while the RADAR does not look at it (rounding a panel at 0.3 m/s takes
      3-4 s). ``see_through_misses = 5``: **assumption**; the AWR1642 model detects a given patch
      of a static surface in some frames only (7-12 points a frame in the real capture,
      docs/sensors.md), so one frame without it is no evidence it has gone. A kept point is found
      again by a new one within ``match_distance_m``. ``see_through_confirm = 2``: **assumption**,
      the frames it must be found in before it is an obstacle.
    """

    match_distance_m: float = field(
        default=0.20,
        metadata={
            "min": 0.0,
            "max": 10.0,
            "doc": "a moving detection matches the nearest LIDAR disk if its surface is this close (m)",
        },
    )
    add_unmatched: bool = field(
        default=True,
        metadata={"doc": "append unmatched moving detections that are near or approaching as clusters"},
    )
    unmatched_range_m: float = field(
        default=0.7,
        metadata={
            "min": 0.0,
            "max": 100.0,
            "doc": "add an unmatched moving detection if |p| - radius <= this from the robot centre (m)",
        },
    )
    unmatched_radius_m: float = field(
        default=0.10,
        metadata={"min": 0.0, "max": 10.0, "doc": "radius of a cluster made from one RADAR detection (m)"},
    )

    see_through: bool = field(
        default=False,
        metadata={"doc": "static RADAR returns the LIDAR sees through (glass) become obstacles"},
    )
    see_through_window_deg: float = field(
        default=7.0,
        metadata={"min": 0.0, "max": 90.0, "doc": "LIDAR beams within this of its bearing are asked (deg)"},
    )
    see_through_margin_m: float = field(
        default=0.15,
        metadata={"min": 0.0, "max": 10.0, "doc": "a LIDAR return this near is the same surface (m)"},
    )
    see_through_range_m: float = field(
        default=1.5,
        metadata={"min": 0.0, "max": 100.0, "doc": "static RADAR returns this near are asked (m)"},
    )

    see_through_keep_s: float = field(
        default=5.0,
        metadata={"min": 0.0, "max": 1e4, "doc": "such a surface is kept this long unseen (s)"},
    )

    see_through_confirm: int = field(
        default=2, metadata={"min": 1, "max": 1000, "doc": "RADAR frames it must be found in to count"}
    )
    see_through_misses: int = field(
        default=5,
        metadata={"min": 1, "max": 1000, "doc": "RADAR frames in a row looking and not finding it drop it"},
    )

    def __post_init__(self) -> None:
        check_fields(self)


class SeeThrough:
    """The static RADAR returns the LIDAR saw through, kept in the odometry frame.

    ``update(pose, points)`` each cycle with that cycle's (robot frame, ``lidar_sees_through``) and
    returns every kept point in the robot frame: the new ones, and the older ones that are neither
    older than ``keep_steps`` cycles nor looked for ``misses`` cycles in a row in vain: in the
    RADAR's view (``view``: ``radar_mount`` ``[x, y, yaw]``, ``half_fov_rad``, out to ``reach_m``)
    with no new point within ``match_m`` (a ghost, or something that left). A new point within
    ``match_m`` of kept ones stands for them and counts one find more than the most of theirs; only
    points found ``confirm`` times are returned. ``None`` points: the RADAR gave nothing this cycle,
    so nothing is looked for."""

    def __init__(
        self, radar_mount: FloatArray, half_fov_rad: float, reach_m: float, keep_steps: int, match_m: float,
        misses: int = 1, confirm: int = 1,
    ) -> None:  # fmt: skip
        x, y, yaw = (float(v) for v in radar_mount[:3])
        self.view = SensorFov(x, y, yaw, float(half_fov_rad), float(reach_m))
        self.keep_steps, self.match_m, self.misses = int(keep_steps), float(match_m), int(misses)
        self.confirm = int(confirm)
        self.clear()

    def clear(self) -> None:
        self._world = np.zeros((0, 2))
        self._age = np.zeros(0, dtype=np.int64)
        self._miss = np.zeros(0, dtype=np.int64)
        self._found = np.zeros(0, dtype=np.int64)

    def update(self, pose: FloatArray, points: FloatArray | None) -> FloatArray:
        w, age, miss, found = self._world, self._age + 1, self._miss.copy(), self._found
        new = None if points is None else to_robot_frame(points, pose)  # this cycle's, odometry frame
        gap = np.zeros((w.shape[0], 0))  # old to new
        if new is not None and w.shape[0] and new.shape[0]:
            gap = np.hypot(w[:, None, 0] - new[None, :, 0], w[:, None, 1] - new[None, :, 1])
        if w.shape[0]:
            if new is not None:
                looked = in_view(w, pose, self.view)
                if new.shape[0]:
                    looked &= gap.min(axis=1) > self.match_m
                miss = np.where(looked, miss + 1, 0)
            keep = (age <= self.keep_steps) & (miss < self.misses)
            w, age, miss, found, gap = w[keep], age[keep], miss[keep], found[keep], gap[keep]
        if new is not None and new.shape[0]:
            finds = np.ones(new.shape[0], dtype=np.int64)
            if w.shape[0]:  # a new point stands for the old ones it lies on
                near = gap <= self.match_m
                finds += np.max(np.where(near, found[:, None], 0), axis=0)
                stale = near.any(axis=1)
                w, age, miss, found = w[~stale], age[~stale], miss[~stale], found[~stale]
            zeros = np.zeros(new.shape[0], dtype=np.int64)
            w, age = np.concatenate((w, new)), np.concatenate((age, zeros))
            miss, found = np.concatenate((miss, zeros)), np.concatenate((found, finds))
        self._world, self._age, self._miss, self._found = w, age, miss, found
        c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
        d = w[found >= self.confirm] - np.asarray(pose[:2], dtype=np.float64)
        out: FloatArray = np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))
        return out


def lidar_sees_through(
    points: FloatArray, scan: LaserScan, mount_pose: FloatArray, params: FusionParams
) -> BoolArray:
    """Which robot-frame RADAR ``points`` ``(N, 2)`` lie on a surface the LIDAR ``scan`` (from
    ``mount_pose`` ``[x, y, yaw]`` in the robot frame) sees through: within ``see_through_range_m``
    of the robot centre, in the scan's field of view, and every beam within
    ``see_through_window_deg`` of the point's bearing from the LIDAR returns nothing (+inf) or
    lies more than ``see_through_margin_m`` beyond it. An error beam (nan) or one too close (-inf)
    tells nothing: it does not contradict the RADAR. (FusionParams' docstring gives the figures.)"""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    out = np.zeros(p.shape[0], dtype=np.bool_)
    r = np.asarray(scan.ranges, dtype=np.float64)
    if p.shape[0] == 0 or r.shape[0] == 0:
        return out
    dx, dy = p[:, 0] - float(mount_pose[0]), p[:, 1] - float(mount_pose[1])
    dist = np.hypot(dx, dy)
    bearing = (np.arctan2(dy, dx) - float(mount_pose[2]) + np.pi) % (2.0 * np.pi) - np.pi
    near = np.hypot(p[:, 0], p[:, 1]) <= params.see_through_range_m
    half = np.radians(params.see_through_window_deg)
    lo = np.ceil((bearing - half - scan.angle_min) / scan.angle_increment).astype(np.int64)
    hi = np.floor((bearing + half - scan.angle_min) / scan.angle_increment).astype(np.int64)
    inside = near & (lo >= 0) & (hi < r.shape[0]) & (hi >= lo)
    beyond = np.where(np.isnan(r) | (r == -np.inf), np.inf, r)  # nan, -inf: no say
    for i in np.flatnonzero(inside).tolist():
        out[i] = bool(np.min(beyond[lo[i] : hi[i] + 1]) > dist[i] + params.see_through_margin_m)
    return out


@dataclass(frozen=True, slots=True)
class FusionResult:
    """Outcome of ``fuse``.

    - ``clusters``: the ``K`` LIDAR clusters, in input order, followed by any extra RADAR clusters.
    - ``matched`` ``(K,)``: LIDAR clusters that received a RADAR velocity.
    - ``unmatched_moving`` ``(M, 2)``: every moving detection that matched no LIDAR cluster.
    - ``added`` ``(M,)``: which of those were appended to ``clusters`` (in that order).
    """

    clusters: Clusters
    matched: BoolArray
    unmatched_moving: FloatArray
    added: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))


def fuse(lidar: Clusters, det: RadarDetections, params: FusionParams) -> FusionResult:
    """Give LIDAR clusters the velocities of the moving RADAR detections on them.

    With moving detections ``p_j`` ``(M, 2)``, their velocity vectors ``w_j = radial_velocity_j *
    los_j`` and the LIDAR disks ``(c_k, r_k)`` ``(K,)``:

    - signed gap ``g_jk = |p_j - c_k| - r_k`` ``(M, K)`` (negative inside the disk); ``k*(j) =
      argmin_k g_jk`` (ties: lower ``k``; inside several disks, the deepest); ``j`` matches ``k*(j)``
      if ``g_jk* <= match_distance_m``;
    - a matched cluster gets ``velocity_k = mean_{j -> k} w_j`` and ``has_velocity_k = True``; the
      others keep their input velocity and flag;
    - an unmatched detection is appended (when ``add_unmatched``) as a disk ``(p_j,
      unmatched_radius_m)`` moving at ``w_j`` if ``|p_j| - unmatched_radius_m <= unmatched_range_m``
      or it approaches the sensor (``radial_velocity_j < 0``: moving points are past the threshold).

    Frames: both inputs in the robot frame. Cost: ``M K`` gaps, in one compiled pass
    (``fusion_kernels.fuse``).
    """
    k = len(lidar)
    moving = det.moving
    if not np.count_nonzero(moving):  # most frames (faster than moving.any())
        return FusionResult(lidar, np.zeros(k, dtype=np.bool_), np.zeros((0, 2)))
    from omniant.perception import fusion_kernels  # first use: compiles or loads numba's cache

    n = moving.shape[0]
    cv, rad, has = np.empty((2, k + n, 2)), np.empty(k + n), np.empty(k + n, dtype=np.bool_)
    matched, un, added = np.empty(k, dtype=np.bool_), np.empty((n, 2)), np.empty(n, dtype=np.bool_)
    n_un, n_add, any_matched = fusion_kernels.fuse(
        det.points, det.radial_velocity, det.los, moving, lidar.centroid, lidar.radius,
        lidar.velocity, lidar.has_velocity, float(params.match_distance_m), bool(params.add_unmatched),
        float(params.unmatched_range_m), float(params.unmatched_radius_m), cv, rad, has, matched, un,
        added, np.empty((3, k)),
    )  # fmt: skip
    if n_add:
        end = k + n_add
        out = Clusters(cv[0, :end], rad[:end], cv[1, :end], has[:end])
    elif any_matched:
        out = Clusters(lidar.centroid, lidar.radius, cv[1, :k], has[:k])
    else:
        out = lidar
    return FusionResult(out, matched, un[:n_un], added[:n_un])
