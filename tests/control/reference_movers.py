"""The numpy reference twin of ``omniant.control.movers_kernels.mover_mask``: the first lines of
``split_movers`` before the kernel, kept verbatim (``test_movers_kernels.py`` holds the kernel to it)."""

from __future__ import annotations

import numpy as np

from omniant.core.types import BoolArray, FloatArray
from omniant.perception.tracking import Tracks


def reference_mover_mask(
    tracks: Tracks, est: FloatArray, min_speed_mps: float, closing_mps: float, near_m: float
) -> BoolArray:
    """Which ``tracks`` are movers at pose ``est`` (``split_movers``' ``keep``)."""
    fast = np.hypot(tracks.velocity[:, 0], tracks.velocity[:, 1]) >= min_speed_mps
    rel = np.asarray(est[:2]) - tracks.position
    dist = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
    closing = np.einsum("ij,ij->i", tracks.velocity, rel) / dist >= closing_mps
    fast |= closing & (dist - tracks.radius <= near_m)
    keep: BoolArray = tracks.confirmed & (tracks.moving | fast)
    return keep
