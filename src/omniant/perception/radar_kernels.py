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
    xy: np.ndarray,
    out: np.ndarray,
    moving: np.ndarray,
) -> int:
    """The kept points of the frame ``q`` ``(N, 3)`` with ``dop``, ``snr`` ``(N,)``, in cloud order,
    in the first ``K`` rows of ``xy`` ``(2, N, 2)`` (points, lines of sight), ``out`` ``(3, N)``
    (doppler, compensated radial velocity, snr) and ``moving`` ``(N,)``; returns ``K``.

    Per point ``rho = hypot(x, y)``, ``u = ((c x - s y) / rho, (s x + c y) / rho)`` and ``v = dop +
    svx ux + svy uy``; kept if ``rho > 0``, ``v`` finite and (``rho <= gate`` or ``|v| >
    threshold``), at ``u rho + (mx, my)``."""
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
