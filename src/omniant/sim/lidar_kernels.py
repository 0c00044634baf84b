"""The compiled kernel of :meth:`omniant.sim.lidar.LidarModel.scan`'s measurement model.

Imported on first use (``omniant.core.jit``). Its numpy twin is ``tests/sim/reference_lidar.py``
(the implementation before this kernel); ``tests/sim/test_lidar_kernels.py`` holds the two equal,
bit for bit, on seeded random ranges and parameters (the same IEEE operations in the same order;
``np.maximum``'s and ``np.rint``'s rules written out), and breaks the kernel to see the difference.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def measure(
    true: np.ndarray,
    z: np.ndarray,
    far: float,
    near: float,
    frac: float,
    resolution: float,
    usable: float,
    range_min: float,
    out: np.ndarray,
) -> None:
    """``out[i]``: the measured range of beam ``i`` from its true range ``true[i]`` and standard
    normal ``z[i]``: ``m = max(far * true, near) * frac * z + true``, rounded to ``resolution``
    (when > 0, nearest, ties to even), ``+inf`` unless ``m <= usable``, ``-inf`` when ``true`` or
    the result is below ``range_min``."""
    for i in range(true.shape[0]):
        t = true[i]
        a = far * t
        m = a if (a >= near or a != a) else near  # np.maximum: nan propagates
        m = m * frac
        m = m * z[i]
        m = m + t
        if resolution > 0.0:
            m = m / resolution
            m = np.rint(m)
            m = m * resolution
        r = m if m <= usable else math.inf
        if t < range_min or r < range_min:
            r = -math.inf
        out[i] = r
