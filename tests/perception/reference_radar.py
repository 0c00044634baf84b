"""The numpy twin of ``omniant.perception.radar.detect_radar``: the detector before its compiled kernel
(``radar_kernels``), kept here verbatim as the reference the kernel is held to bit for bit in
``test_radar_fusion_kernels.py``."""

from __future__ import annotations

import math

import numpy as np

from omniant.core.types import BoolArray, FloatArray, RadarPointCloud
from omniant.perception.radar import RadarDetectionParams, RadarDetections, empty_detections


def reference_detect_radar(
    cloud: RadarPointCloud, mount_pose: FloatArray, ego_twist: FloatArray, params: RadarDetectionParams
) -> RadarDetections:
    """Ego-compensate and gate one RADAR frame; returns the kept points in the robot frame.

    With sensor-frame points ``q_i = [x_i, y_i]`` (``z`` ignored), planar range ``rho_i = |q_i|``,
    ``R = R(yaw)`` and ``t = [mx, my]`` from ``mount_pose``, and the twist ``[vx, vy, omega]``:

    - ``p_i = R q_i + t`` ``(N, 2)``; ``u_i = R q_i / rho_i`` ``(N, 2)``;
    - ``v_s = [vx - omega * my, vy + omega * mx]`` (the sensor's world velocity, robot axes);
    - ``radial_velocity_i = doppler_i + v_s . u_i`` (module docstring), ``moving_i = |.| > thr``.

    A point is kept if its values are finite, ``rho_i > 0`` and (``rho_i <= range_gate_m`` or it is
    moving). Order is the cloud's.
    """
    q = cloud.points
    if q.shape[0] == 0:
        return empty_detections()
    qx, qy = q[:, 0], q[:, 1]
    dop = cloud.doppler
    rho = np.hypot(qx, qy)
    mx, my, yaw = float(mount_pose[0]), float(mount_pose[1]), float(mount_pose[2])
    vx, vy, om = float(ego_twist[0]), float(ego_twist[1]), float(ego_twist[2])
    c, s = math.cos(yaw), math.sin(yaw)
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (c * qx - s * qy) / rho
        uy = (s * qx + c * qy) / rho
    svx, svy = vx - om * my, vy + om * mx
    comp = dop + svx * ux + svy * uy
    moving: BoolArray = np.abs(comp) > params.moving_threshold_mps
    with np.errstate(invalid="ignore"):
        keep: BoolArray = (rho > 0.0) & np.isfinite(comp)  # nan/inf in x, y or doppler make comp non-finite
        keep &= (rho <= params.range_gate_m) | moving
    idx = keep.nonzero()[0]
    r = rho[idx]
    pts = np.empty((idx.shape[0], 2))
    pts[:, 0] = ux[idx] * r + mx
    pts[:, 1] = uy[idx] * r + my
    los = np.stack([ux[idx], uy[idx]], axis=1)
    return RadarDetections(pts, dop[idx], comp[idx], los, moving[idx], cloud.snr[idx])
