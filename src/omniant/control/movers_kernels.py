"""The compiled kernel of ``omniant.control.movers.split_movers``'s first step: which tracks are movers.

``mover_mask`` runs every control cycle of the ``omniant`` preset; as numpy it was nine small array
calls (about 20 us a cycle, most of them the calls' fixed cost, for a handful of tracks).

Imported on first use (``omniant.core.jit``). Its numpy reference twin (the code before this kernel)
is ``tests/control/reference_movers.py``; ``tests/control/test_movers_kernels.py`` holds the two equal,
mask for mask, on seeded random tracks: each float is the same IEEE operation on the same operands
(``hypot`` is the C library's in both; numpy's ``einsum`` of two columns adds the two products from
0.0 in column order, which gives the same number as their sum but for the sign of a zero, and a
zero's sign does not change the comparison that follows).
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def mover_mask(
    position: np.ndarray, velocity: np.ndarray, radius: np.ndarray, confirmed: np.ndarray,
    moving: np.ndarray, x: float, y: float, min_speed: float, closing: float, near: float,
    out: np.ndarray,
) -> int:  # fmt: skip
    """Per track ``k`` of ``position``, ``velocity`` ``(K, 2)``, ``radius``, ``confirmed``, ``moving``
    ``(K,)``, whether it is a mover for the robot at ``(x, y)`` (odometry frame), written to ``out``
    ``(K,)``; returns how many are.

    A mover is confirmed and either ``moving`` or fast: ``|v| >= min_speed``, or, with the robot at
    ``d = max(|p_robot - p|, 1e-9)`` and its surface ``d - radius <= near``, closing on the robot at
    ``v . (p_robot - p) / d >= closing``."""
    count = 0
    for k in range(position.shape[0]):
        vx, vy = velocity[k, 0], velocity[k, 1]
        fast = math.hypot(vx, vy) >= min_speed
        rx, ry = x - position[k, 0], y - position[k, 1]
        d = math.hypot(rx, ry)
        dist = 1e-9 if d < 1e-9 else d  # np.maximum's: nan stays nan
        if (vx * rx + vy * ry) / dist >= closing and dist - radius[k] <= near:
            fast = True
        keep = confirmed[k] and (moving[k] or fast)
        out[k] = keep
        if keep:
            count += 1
    return count


@njit
def gaze_offset(bearings: np.ndarray, keep: int, half: float, steps: np.ndarray) -> float:
    """``omniant.control.movers.gaze_offset`` of ``bearings`` ``(B,)`` over the headings ``steps``
    ``(S,)``: the same tests in the same order (``abs((b - step + pi) % 2 pi - pi) <= half + 1e-9``,
    the remainder Python's, as numpy's), and the first of the smallest ``|step|`` among the
    headings left, as ``argmin`` takes it; 0 when none is left."""
    n = steps.shape[0]
    ok = np.ones(n, dtype=np.bool_)
    both = np.empty(n, dtype=np.bool_)
    bound = half + 1e-9
    tau = 2.0 * math.pi
    for i in range(bearings.shape[0]):
        b = bearings[i]
        some = False
        for k in range(n):
            both[k] = ok[k] and abs((b - steps[k] + math.pi) % tau - math.pi) <= bound
            some = some or both[k]
        if i < keep or some:
            ok[:] = both
    best, cost = -1, math.inf
    for k in range(n):
        if ok[k] and (best < 0 or abs(steps[k]) < cost):
            best, cost = k, abs(steps[k])
    return 0.0 if best < 0 else float(steps[best])
