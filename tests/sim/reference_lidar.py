"""The numpy twin of ``omniant.sim.lidar_kernels.measure``: ``LidarModel.scan``'s measurement
model as it was written before the kernel (commit eaa1b85), array operations in place."""

from __future__ import annotations

import numpy as np

from omniant.sim.params import LidarParams


def measure(true: np.ndarray, z: np.ndarray, p: LidarParams) -> np.ndarray:
    """Measured ranges ``(N,)`` from true ranges ``(N,)`` and standard normals ``z`` ``(N,)``."""
    with np.errstate(invalid="ignore"):  # a miss: inf + inf * z is inf or nan, both -> +inf
        m = np.maximum(p.accuracy_far_fraction * true, p.accuracy_near_m)
        m *= p.noise_sigma_fraction_of_accuracy
        m *= z
        m += true
        if p.resolution_m > 0.0:
            m /= p.resolution_m
            np.rint(m, out=m)
            m *= p.resolution_m
        measured = np.where(m <= p.usable_range_m, m, np.inf)
    measured[np.minimum(true, measured) < p.range_min_m] = -np.inf
    return measured
