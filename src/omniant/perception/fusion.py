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

    Frames: both inputs in the robot frame. Cost: one ``(M, K)`` distance matrix.
    """
    k = len(lidar)
    sel = det.moving.nonzero()[0]
    m = sel.shape[0]
    if m == 0:
        return FusionResult(lidar, np.zeros(k, dtype=np.bool_), np.zeros((0, 2)))
    p = det.points[sel]
    vr = det.radial_velocity[sel]
    w = det.los[sel] * vr[:, None]
    if k:
        cen = lidar.centroid
        dx = p[:, 0][:, None] - cen[:, 0][None, :]
        dy = p[:, 1][:, None] - cen[:, 1][None, :]
        gap = np.sqrt(dx * dx + dy * dy)
        gap -= lidar.radius[None, :]
        best = gap.argmin(axis=1)
        hit = gap[np.arange(m), best] <= params.match_distance_m
        tgt = best[hit]
        cnt = np.bincount(tgt, minlength=k)
        matched: BoolArray = cnt > 0
    else:
        hit = np.zeros(m, dtype=np.bool_)
        matched = np.zeros(0, dtype=np.bool_)
    vel = lidar.velocity
    has = lidar.has_velocity
    if matched.any():
        vel = vel.copy()
        has = has | matched
        c = cnt[matched].astype(np.float64)
        vel[matched, 0] = np.bincount(tgt, weights=w[hit, 0], minlength=k)[matched] / c
        vel[matched, 1] = np.bincount(tgt, weights=w[hit, 1], minlength=k)[matched] / c
    miss = ~hit
    un = p[miss]
    if params.add_unmatched and un.shape[0]:
        rr = params.unmatched_radius_m
        add: BoolArray = np.hypot(un[:, 0], un[:, 1]) - rr <= params.unmatched_range_m
        add |= vr[miss] < 0.0
    else:
        add = np.zeros(un.shape[0], dtype=np.bool_)
    if add.any():
        n_add = int(np.count_nonzero(add))
        out = Clusters(
            np.concatenate([lidar.centroid, un[add]]),
            np.concatenate([lidar.radius, np.full(n_add, params.unmatched_radius_m)]),
            np.concatenate([vel, w[miss][add]]),
            np.concatenate([has, np.ones(n_add, dtype=np.bool_)]),
        )
    elif vel is lidar.velocity:
        out = lidar
    else:
        out = Clusters(lidar.centroid, lidar.radius, vel, has)
    return FusionResult(out, matched, un, add)
