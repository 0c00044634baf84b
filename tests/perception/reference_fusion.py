"""The numpy twin of ``omniant.perception.fusion.fuse``: the fusion before its compiled kernel
(``fusion_kernels``), kept here verbatim as the reference the kernel is held to bit for bit in
``test_radar_fusion_kernels.py``."""

from __future__ import annotations

import numpy as np

from omniant.core.types import BoolArray, Clusters
from omniant.perception.fusion import FusionParams, FusionResult
from omniant.perception.radar import RadarDetections


def reference_fuse(lidar: Clusters, det: RadarDetections, params: FusionParams) -> FusionResult:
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
