"""The numpy reference twins of ``omniant.control.movers_kernels``: ``mover_mask`` (the first lines of
``split_movers`` before the kernel) and ``gaze_offset``, kept verbatim (``test_movers_kernels.py``
holds the kernels to them)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from omniant.control.movers import _GAZE_STEPS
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


def reference_gaze_offset(bearings: Sequence[float], keep: int, half_rad: float) -> float:
    """``movers.gaze_offset`` before its kernel (``movers_kernels.gaze_offset``), verbatim."""
    steps = _GAZE_STEPS
    ok = np.ones(steps.shape[0], dtype=np.bool_)
    for i, b in enumerate(bearings):
        inside = np.abs((b - steps + math.pi) % (2.0 * math.pi) - math.pi) <= half_rad + 1e-9
        both = ok & inside
        if i < keep or bool(np.any(both)):
            ok = both
    if not bool(np.any(ok)):
        return 0.0
    cost = np.where(ok, np.abs(steps), np.inf)
    return float(steps[int(np.argmin(cost))])
