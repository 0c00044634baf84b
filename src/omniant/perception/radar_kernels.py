"""The compiled kernel of ``omniant.perception.radar.detect_radar``: compensation and gate in one pass.

Imported on first use (``omniant.core.jit``). Its numpy reference twin (the implementation before
this kernel) is ``tests/perception/reference_radar.py``;
``tests/perception/test_radar_fusion_kernels.py`` holds the two equal, bit for bit, on seeded random
frames and recorded runs (the same IEEE operations in the same order; ``math.hypot`` is the C
library's ``hypot``, as numpy's is).
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def detect(
    q: np.ndarray,
    dop: np.ndarray,
    snr: np.ndarray,
    mx: float,
    my: float,
    c: float,
    s: float,
    svx: float,
    svy: float,
    gate: float,
    threshold: float,
    sigma_k: float,
    n_virt: int,
    xy: np.ndarray,
    out: np.ndarray,
    moving: np.ndarray,
) -> int:
    """The kept points of the frame ``q`` ``(N, 3)`` with ``dop``, ``snr`` ``(N,)``, in cloud order,
    in the first ``K`` rows of ``xy`` ``(2, N, 2)`` (points, lines of sight), ``out`` ``(3, N)``
    (doppler, compensated radial velocity, snr) and ``moving`` ``(N,)``; returns ``K``.

    Per point ``rho = hypot(x, y)``, ``u = ((c x - s y) / rho, (s x + c y) / rho)`` and ``v = dop +
    svx ux + svy uy``; kept if ``rho > 0``, ``v`` finite and (``rho <= gate`` or ``|v| >
    threshold``), at ``u rho + (mx, my)``. With ``sigma_k > 0`` the threshold of each point is
    ``threshold + sigma_k |svy ux - svx uy| sigma_u / max(|x| / rho, 0.1)``, ``sigma_u = sqrt(6 / (10^(snr /
    10) (n_virt^2 - 1))) / pi`` (``RadarDetectionParams.doppler_sigma_k``)."""
    k = 0
    for i in range(q.shape[0]):
        x, y = q[i, 0], q[i, 1]
        rho = math.hypot(x, y)
        if not rho > 0.0:  # also nan
            continue
        ux = (c * x - s * y) / rho
        uy = (s * x + c * y) / rho
        v = dop[i] + svx * ux + svy * uy
        if not math.isfinite(v):
            continue
        if sigma_k > 0.0:
            su = math.sqrt(6.0 / (10.0 ** (snr[i] / 10.0) * (n_virt * n_virt - 1))) / math.pi
            st = su / max(abs(x) / rho, 0.1)
            mov = abs(v) > threshold + sigma_k * abs(svy * ux - svx * uy) * st
        else:
            mov = abs(v) > threshold
        if rho <= gate or mov:
            xy[0, k, 0] = ux * rho + mx
            xy[0, k, 1] = uy * rho + my
            xy[1, k, 0] = ux
            xy[1, k, 1] = uy
            out[0, k] = dop[i]
            out[1, k] = v
            out[2, k] = snr[i]
            moving[k] = mov
            k += 1
    return k


@njit
def ego_fit(
    q: np.ndarray, dop: np.ndarray, c: float, s: float, svx0: float, svy0: float, lam: float, cutoff: float,
    iters: int,
) -> tuple[float, float]:  # fmt: skip
    """The sensor's velocity ``(svx, svy)`` (robot axes) that the frame's static points say, pulled
    toward the odometry's ``(svx0, svy0)``: ``iters`` rounds of Tukey-weighted least squares from the
    odometry's, each solving ``(lam I + sum w u u^T) v = lam v0 - sum w dop u`` with ``w = (1 -
    (r / cutoff)^2)^2`` for the residual ``r = dop + v . u`` under ``cutoff`` (else 0), ``u`` the robot-axes
    line of sight. A point that moves, or carries another path's range rate, gets no weight once its
    residual passes ``cutoff``; with no point the odometry's velocity comes back."""
    vx, vy = svx0, svy0
    for _ in range(iters):
        a11 = lam
        a12 = 0.0
        a22 = lam
        b1 = lam * svx0
        b2 = lam * svy0
        for i in range(q.shape[0]):
            x, y = q[i, 0], q[i, 1]
            rho = math.hypot(x, y)
            if not rho > 0.0 or not math.isfinite(dop[i]):
                continue
            ux = (c * x - s * y) / rho
            uy = (s * x + c * y) / rho
            r = dop[i] + vx * ux + vy * uy
            if not abs(r) < cutoff:
                continue
            t = r / cutoff
            w = (1.0 - t * t) * (1.0 - t * t)
            a11 += w * ux * ux
            a12 += w * ux * uy
            a22 += w * uy * uy
            b1 -= w * dop[i] * ux
            b2 -= w * dop[i] * uy
        det = a11 * a22 - a12 * a12
        vx = (a22 * b1 - a12 * b2) / det
        vy = (a11 * b2 - a12 * b1) / det
    return vx, vy
