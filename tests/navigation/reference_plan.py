"""The numpy reference twin of ``planner_kernels.box_costs``: the lines of ``plan._prepare`` before the
kernel, kept verbatim (``test_plan_costs.py`` holds the kernel to them)."""

from __future__ import annotations

import numpy as np

from omniant.core.types import BoolArray, FloatArray
from omniant.navigation.grid import surface_clearance


def reference_box_costs(
    occupied: BoolArray, box: tuple[int, int, int, int], pad: tuple[int, int, int, int], c: float,
    body_radius_m: float, clearance_m: float, comfort_m: float, comfort_cost: float, penalty: FloatArray,
) -> tuple[FloatArray, BoolArray, FloatArray]:  # fmt: skip
    """``(clear, passable, cost)`` of the box ``(r0, r1, c0, c1)`` of ``occupied``, its obstacles
    read over ``pad = (q0, q1, k0, k1)``, ``penalty`` the whole window's."""
    r0, r1, c0, c1 = box
    q0, q1, k0, k1 = pad
    occ = occupied[r0:r1, c0:c1]
    clear = surface_clearance(occupied[q0:q1, k0:k1], c)[r0 - q0 : r1 - q0, c0 - k0 : c1 - k0]
    spare = clear - body_radius_m
    passable = spare >= clearance_m
    cost = np.ones(occ.shape)
    if comfort_cost > 0.0 and comfort_m > clearance_m:
        f = np.clip((comfort_m - spare) / (comfort_m - clearance_m), 0.0, 1.0)
        cost += comfort_cost * f
    cost += penalty[r0:r1, c0:c1]
    return clear, passable, cost
