"""Three-valued field-of-view tests of one disk or point, compiled: the twins of ``mdvo._seen`` (some
part in view) and ``memory.wholly_in_view`` (all of it), for the kernels of the controller's step
(``mdvo_kernels``, ``memory_kernels``).

**Certified, not copied.** numpy's ``arctan2`` and ``arcsin`` are SIMD implementations, within a
few ulps of the C library's that a kernel calls, so an angle a kernel computes may differ from
numpy's in its last bits; the tests only ever compare angles, so each comparison is decided where
that cannot matter and left ``UNSURE`` where it might: a bearing is first compared by its cosine
(``cos(bearing) = (r . u_yaw) / |r|`` against the cosine of the bound, exact trigonometric identities
of ``half_angle +- asin(r / d)``; cosine is 1-Lipschitz, so a cosine gap of ``COS_TOL`` is at least
as wide in angle), and only within ``COS_TOL`` by the angles themselves, computed as numpy's code
computes them, certified outside ``ANGLE_TOL`` (1e-11 rad; the two libraries differ by about
1e-15). The callers hand an ``UNSURE`` outcome to the numpy code. Distances (``sqrt``, ``hypot``)
are the C library's in numpy too: the same numbers.

Imported on first use (``omniant.core.jit``); ``tests/avoidance/test_step_kernels.py`` compares the
tests with numpy on random disks and on the edges.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit

__all__ = ["ANGLE_TOL", "COS_TOL", "FALSE", "TRUE", "TWO_PI", "UNSURE", "seen_one", "view_trig", "wholly_one"]

TWO_PI = 2.0 * math.pi
TRUE = 1
FALSE = 0
UNSURE = -1
ANGLE_TOL = 1e-11
"""Angles closer than this (rad) to the bound they are compared with are ``UNSURE``."""
COS_TOL = 1e-9
"""Cosines closer than this to the bound they are compared with go to the angle test (``atan2``)."""


@njit
def view_trig(rows: np.ndarray) -> np.ndarray:
    """``(F, 4)``: the cosine and sine of each field of view's yaw and of its half angle."""
    out = np.empty((rows.shape[0], 4))
    for f in range(rows.shape[0]):
        out[f, 0] = math.cos(rows[f, 2])
        out[f, 1] = math.sin(rows[f, 2])
        out[f, 2] = math.cos(rows[f, 3])
        out[f, 3] = math.sin(rows[f, 3])
    return out


@njit
def _cos_test(cb: float, ca: float, sa: float) -> int:
    """An angle of cosine ``cb`` (in ``[0, pi]``) against a bound of cosine ``ca`` and sine ``sa``
    (``sa > 0``: the bound lies in ``(0, pi)``): ``TRUE`` below it, ``FALSE`` above, ``UNSURE`` within
    ``COS_TOL`` (cosine is 1-Lipschitz, so a cosine gap is at least as wide in angle)."""
    if not (sa > COS_TOL):
        return UNSURE
    if cb >= ca + COS_TOL:
        return TRUE
    if cb <= ca - COS_TOL:
        return FALSE
    return UNSURE


@njit
def seen_one(x: float, y: float, r: float, rows: np.ndarray, trig: np.ndarray) -> int:
    """``mdvo._seen`` of one disk (centre ``(x, y)``, radius ``r``), three-valued; ``rows`` ``(F, 5)``,
    ``trig = view_trig(rows)``.

    The bearing test ``|wrap(atan2 - yaw)| <= half + asin(rho)`` (``rho = min(r / d, 1)``) is first
    judged by cosines, ``cos(bearing) = (r_s . u_yaw) / d`` against ``cos(half + asin(rho))``, and by
    the angles themselves only where that is within ``COS_TOL``."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(r)):
        return UNSURE
    out = FALSE
    for f in range(rows.shape[0]):
        fx, fy, yaw, half, reach = rows[f, 0], rows[f, 1], rows[f, 2], rows[f, 3], rows[f, 4]
        rx = x - fx if fx != 0.0 else x
        ry = y - fy if fy != 0.0 else y
        d = rx * rx
        d += ry * ry
        d = math.sqrt(d)
        if d <= r:
            return TRUE
        if not (d - r <= reach):
            continue
        if half >= math.pi and r >= 0.0:  # |wrap(.)| <= pi <= half + asin(rho): seen
            return TRUE
        rho = min(r / d, 1.0)
        q = math.sqrt((1.0 - rho) * (1.0 + rho))  # cos(asin(rho)), accurate near rho = 1
        ch, sh = trig[f, 2], trig[f, 3]
        t = _cos_test((rx * trig[f, 0] + ry * trig[f, 1]) / d, ch * q - sh * rho, sh * q + ch * rho)
        if t == UNSURE:  # near the edge: the angles, as numpy's code computes them
            b = math.atan2(ry, rx)
            if yaw != 0.0:
                b -= yaw
            b += math.pi
            b %= TWO_PI
            b -= math.pi
            b = abs(b)
            a = math.asin(rho) + half
            if b <= a - ANGLE_TOL:
                t = TRUE
            elif b > a + ANGLE_TOL:
                t = FALSE
        if t == TRUE:
            return TRUE
        if t == UNSURE:
            out = UNSURE
    return out


@njit
def wholly_one(x: float, y: float, r: float, rows: np.ndarray, trig: np.ndarray) -> int:
    """``memory.wholly_in_view`` of one disk, three-valued (``trig = view_trig(rows)``): the bearing
    test ``|wrap(atan2 - yaw)| + asin(r / d) <= half`` by cosines first, as in ``seen_one``."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(r)):
        return UNSURE
    out = FALSE
    for f in range(rows.shape[0]):
        fx, fy, yaw, half, reach = rows[f, 0], rows[f, 1], rows[f, 2], rows[f, 3], rows[f, 4]
        rx = x - fx
        ry = y - fy
        d = math.hypot(rx, ry)
        if not (d > r) or not (d + r <= reach):
            continue
        rho = min(1.0, r / d)
        q = math.sqrt((1.0 - rho) * (1.0 + rho))  # cos(asin(rho)), accurate near rho = 1
        ch, sh = trig[f, 2], trig[f, 3]
        t = _cos_test((rx * trig[f, 0] + ry * trig[f, 1]) / d, ch * q + sh * rho, sh * q - ch * rho)
        if t == UNSURE:
            off = abs((math.atan2(ry, rx) - yaw + math.pi) % TWO_PI - math.pi)
            v = off + math.asin(rho)
            if v <= half - ANGLE_TOL:
                t = TRUE
            elif v > half + ANGLE_TOL:
                t = FALSE
        if t == TRUE:
            return TRUE
        if t == UNSURE:
            out = UNSURE
    return out
