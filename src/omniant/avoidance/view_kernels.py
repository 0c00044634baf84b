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

__all__ = [
    "ANGLE_TOL", "COS_TOL", "FALSE", "TRUE", "TWO_PI", "UNSURE",
    "seen_one", "seen_row", "wholly_one", "wholly_row",
]  # fmt: skip

TWO_PI = 2.0 * math.pi
TRUE = 1
FALSE = 0
UNSURE = -1
ANGLE_TOL = 1e-11
"""Angles closer than this (rad) to the bound they are compared with are ``UNSURE``."""
COS_TOL = 1e-9
"""Cosines closer than this to the bound they are compared with go to the angle test (``atan2``)."""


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
def seen_row(
    x: float, y: float, r: float, fx: float, fy: float, yaw: float, half: float, reach: float, cw: float,
    sw: float, ch: float, sh: float,
) -> int:  # fmt: skip
    """``mdvo._seen`` of one finite disk (centre ``(x, y)``, radius ``r``) in one field of view (a row
    of ``memory.view_table``: ``cw, sw, ch, sh`` the cosines and sines of its yaw and half angle),
    three-valued.

    The bearing test ``|wrap(atan2 - yaw)| <= half + asin(rho)`` (``rho = min(r / d, 1)``) is first
    judged by cosines, ``cos(bearing) = (r_s . u_yaw) / d`` against ``cos(half + asin(rho))``, and by
    the angles themselves only where that is within ``COS_TOL``. Only scalars: a call with arrays
    costs a kernel far more than this test."""
    rx = x - fx if fx != 0.0 else x
    ry = y - fy if fy != 0.0 else y
    d = rx * rx
    d += ry * ry
    d = math.sqrt(d)
    if d <= r:
        return TRUE
    if not (d - r <= reach):
        return FALSE
    if half >= math.pi and r >= 0.0:  # |wrap(.)| <= pi <= half + asin(rho): seen
        return TRUE
    rho = min(r / d, 1.0)
    q = math.sqrt((1.0 - rho) * (1.0 + rho))  # cos(asin(rho)), accurate near rho = 1
    t = _cos_test((rx * cw + ry * sw) / d, ch * q - sh * rho, sh * q + ch * rho)
    if t != UNSURE:
        return t
    b = math.atan2(ry, rx)  # near the edge: the angles, as numpy's code computes them
    if yaw != 0.0:
        b -= yaw
    b += math.pi
    b %= TWO_PI
    b -= math.pi
    b = abs(b)
    a = math.asin(rho) + half
    if b <= a - ANGLE_TOL:
        return TRUE
    if b > a + ANGLE_TOL:
        return FALSE
    return UNSURE


@njit
def wholly_row(
    x: float, y: float, r: float, fx: float, fy: float, yaw: float, half: float, reach: float, cw: float,
    sw: float, ch: float, sh: float,
) -> int:  # fmt: skip
    """``memory.wholly_in_view`` of one finite disk in one field of view, three-valued: the bearing test
    ``|wrap(atan2 - yaw)| + asin(r / d) <= half`` by cosines first, as in ``seen_row``."""
    rx = x - fx
    ry = y - fy
    d = math.hypot(rx, ry)
    if not (d > r) or not (d + r <= reach):
        return FALSE
    rho = min(1.0, r / d)
    q = math.sqrt((1.0 - rho) * (1.0 + rho))  # cos(asin(rho)), accurate near rho = 1
    t = _cos_test((rx * cw + ry * sw) / d, ch * q + sh * rho, sh * q - ch * rho)
    if t != UNSURE:
        return t
    off = abs((math.atan2(ry, rx) - yaw + math.pi) % TWO_PI - math.pi)
    v = off + math.asin(rho)
    if v <= half - ANGLE_TOL:
        return TRUE
    if v > half + ANGLE_TOL:
        return FALSE
    return UNSURE


@njit
def seen_one(x: float, y: float, r: float, table: np.ndarray) -> int:
    """``mdvo._seen`` of one disk in the fields of view ``table`` (``memory.view_table``): some
    ``seen_row``, three-valued (a non-finite disk is ``UNSURE``)."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(r)):
        return UNSURE
    out = FALSE
    for f in range(table.shape[0]):
        t = seen_row(x, y, r, table[f, 0], table[f, 1], table[f, 2], table[f, 3], table[f, 4], table[f, 5],
                     table[f, 6], table[f, 7], table[f, 8])  # fmt: skip
        if t == TRUE:
            return TRUE
        if t == UNSURE:
            out = UNSURE
    return out


@njit
def wholly_one(x: float, y: float, r: float, table: np.ndarray) -> int:
    """``memory.wholly_in_view`` of one disk in the fields of view ``table``: some ``wholly_row``."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(r)):
        return UNSURE
    out = FALSE
    for f in range(table.shape[0]):
        t = wholly_row(x, y, r, table[f, 0], table[f, 1], table[f, 2], table[f, 3], table[f, 4], table[f, 5],
                       table[f, 6], table[f, 7], table[f, 8])  # fmt: skip
        if t == TRUE:
            return TRUE
        if t == UNSURE:
            out = UNSURE
    return out
