"""LIDAR-RADAR fusion: RADAR velocities onto LIDAR clusters (docs/perception.md, "LIDAR–RADAR fusion").

The LIDAR gives the shape (clusters of bounded radius, no velocity); the RADAR gives, for its moving
points, the line-of-sight component of their world velocity (``radar.detect_radar``). Fusion lends each
LIDAR cluster the velocity of the moving RADAR detections that fall on it. Static detections never
lend anything: their compensated radial velocity is noise around zero.

Moving detections that fall on no LIDAR cluster are appended as extra clusters when they could matter
(within ``unmatched_range_m`` of the robot, or approaching it): a ghost costs a detour, a missed
target may cost a collision (docs: why that side is the safer one).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from omniant.core.config import check_fields
from omniant.core.types import BoolArray, Clusters, FloatArray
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

    def __post_init__(self) -> None:
        check_fields(self)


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
