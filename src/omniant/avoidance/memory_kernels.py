"""Compiled kernels of the obstacle memory and the coverage rule (``omniant.avoidance.memory``):
``ObstacleMemory.recall`` / ``store`` and ``Coverage.blind``'s "seen recently".

The same operations in the same order as the numpy code they replace, with field-of-view tests
three-valued and certified against numpy's ``arctan2`` / ``arcsin`` as ``mdvo_kernels``' (see
there; ``wholly_row`` is ``memory.wholly_in_view``'s twin): a kernel that meets an ``UNSURE`` test
returns ``UNSURE`` and the caller runs the numpy code, which stays in ``memory`` (the fallback).
``hypot`` and ``sqrt`` are the C library's in numpy and in a kernel alike; the cosines and sines of
"seen recently" (the directions, the recorded headings) are the C library's here and numpy's there,
which may differ by an ulp: its points carry ``POS_TOL``.

Self-contained (numba caches a kernel by its own file only, so nothing here calls another file's
kernel): the three-valued constants are ``mdvo_kernels``' values again, and a test holds them equal.

Imported on first use (``omniant.core.jit``); ``tests/avoidance/test_step_kernels.py`` compares them
with the numpy code on seeded random sequences.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit

__all__ = [
    "ANGLE_TOL", "COS_TOL", "FALSE", "TRUE", "UNSURE",
    "blind_masks", "recall", "store", "wholly_one", "wholly_row",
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
def wholly_row(
    x: float, y: float, r: float, fx: float, fy: float, yaw: float, half: float, reach: float, cw: float,
    sw: float, ch: float, sh: float,
) -> int:  # fmt: skip
    """``memory.wholly_in_view`` of one finite disk in one field of view (a row of
    ``memory.view_table``: ``cw, sw, ch, sh`` the cosines and sines of its yaw and half angle),
    three-valued: the bearing test ``|wrap(atan2 - yaw)| + asin(r / d) <= half`` by cosines first
    (``cos(half - asin(rho))``), by the angles, as numpy's code computes them, only within
    ``COS_TOL`` of the edge (``mdvo_kernels.seen_row``)."""
    rx = x - fx
    ry = y - fy
    d = math.hypot(rx, ry)
    if not (d > r) or not (d + r <= reach):
        return FALSE
    rho = min(1.0, r / d)
    q = math.sqrt((1.0 - rho) * (1.0 + rho))  # cos(asin(rho)), accurate near rho = 1
    cb, cosb, sinb = (rx * cw + ry * sw) / d, ch * q + sh * rho, sh * q - ch * rho  # bound: half - asin
    if sinb > COS_TOL:  # the bound in (0, pi): judged by cosines, as mdvo_kernels._cos_test
        if cb >= cosb + COS_TOL:
            return TRUE
        if cb <= cosb - COS_TOL:
            return FALSE
    off = abs((math.atan2(ry, rx) - yaw + math.pi) % TWO_PI - math.pi)
    v = off + math.asin(rho)
    if v <= half - ANGLE_TOL:
        return TRUE
    if v > half + ANGLE_TOL:
        return FALSE
    return UNSURE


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


@njit
def recall(
    xy: np.ndarray, r: np.ndarray, born: np.ndarray, last_xy: np.ndarray, last_r: np.ndarray,
    step: int, horizon: int, x: float, y: float, c: float, s: float, view: np.ndarray, zone: float,
    capacity: int, dedup: float,
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """``ObstacleMemory.recall`` on its state (``m + k > 0`` entries): ``(status, rel, xy, r, born)``,
    the robot-frame centroids ``rel`` of what is remembered and the new state, which is the old one
    (the same arrays) when nothing changed; ``status`` ``TRUE``, or ``UNSURE`` (nothing computed).
    ``view``: the fields of view (``memory.view_table``)."""
    m = r.shape[0]
    k = last_r.shape[0]
    n = m + k
    axy = np.empty((n, 2))
    ar = np.empty(n)
    axy[:m] = xy
    axy[m:] = last_xy
    ar[:m] = r
    ar[m:] = last_r
    rel = np.empty((n, 2))
    keep = np.ones(n, dtype=np.bool_)
    for i in range(n):
        dx = axy[i, 0] - x
        dy = axy[i, 1] - y
        rel[i, 0] = c * dx + s * dy
        rel[i, 1] = -s * dx + c * dy
        if i < m:
            keep[i] = step - born[i] <= horizon
    nf = view.shape[0]
    if nf > 0:
        for i in range(n):
            px, py, pr = rel[i, 0], rel[i, 1], ar[i]
            if not (keep[i] and math.hypot(px, py) - pr <= zone):
                continue
            t = FALSE if math.isfinite(px) and math.isfinite(py) and math.isfinite(pr) else UNSURE
            for f in range(nf if t == FALSE else 0):  # wholly in some field of view (wholly_row)
                u = wholly_row(px, py, pr, view[f, 0], view[f, 1], view[f, 2], view[f, 3], view[f, 4],
                               view[f, 5], view[f, 6], view[f, 7], view[f, 8])  # fmt: skip
                if u == TRUE:
                    t = TRUE
                    break
                if u == UNSURE:
                    t = UNSURE
            if t == UNSURE:
                return UNSURE, rel, xy, r, born
            if t == TRUE:
                keep[i] = False
    if k > 0 and m > 0:  # an older entry that a newly remembered one covers is the same thing
        for i in range(m):
            if not keep[i]:
                continue
            for j in range(m, n):
                if not keep[j]:
                    continue
                dx = axy[i, 0] - axy[j, 0]
                dy = axy[i, 1] - axy[j, 1]
                reach = dedup - ar[i] + ar[j] + 1e-9  # hypot >= max(|dx|, |dy|): farther cannot be within
                if abs(dx) > reach or abs(dy) > reach:
                    continue
                gap = math.hypot(dx, dy)
                gap += ar[i]
                gap -= ar[j]
                if gap <= dedup:
                    keep[i] = False
                    break
    n_keep = 0
    for i in range(n):
        if keep[i]:
            n_keep += 1
    if k == 0 and n_keep == n:
        return TRUE, rel, xy, r, born
    skip = max(0, n_keep - capacity)  # the newest ``capacity`` kept entries
    n_out = n_keep - skip
    oxy = np.empty((n_out, 2))
    orr = np.empty(n_out)
    ob = np.empty(n_out, dtype=np.int64)
    orel = np.empty((n_out, 2))
    o = -skip
    for i in range(n):
        if not keep[i]:
            continue
        if o >= 0:
            oxy[o, 0] = axy[i, 0]
            oxy[o, 1] = axy[i, 1]
            orr[o] = ar[i]
            ob[o] = born[i] if i < m else step - 1
            orel[o, 0] = rel[i, 0]
            orel[o, 1] = rel[i, 1]
        o += 1
    return TRUE, orel, oxy, orr, ob


@njit
def store(
    cen: np.ndarray, rad: np.ndarray, zone: float, x: float, y: float, c: float, s: float
) -> tuple[np.ndarray, np.ndarray]:
    """``ObstacleMemory.store``: the clusters ``(K, 2)``, ``(K,)`` (robot frame) inside the zone, in
    the world frame of the pose ``(x, y)`` with ``c, s = cos, sin`` of its heading, and their radii."""
    n = 0
    near = np.zeros(rad.shape[0], dtype=np.bool_)
    for j in range(rad.shape[0]):
        if math.hypot(cen[j, 0], cen[j, 1]) - rad[j] <= zone:
            near[j] = True
            n += 1
    world = np.empty((n, 2))
    rr = np.empty(n)
    o = 0
    for j in range(rad.shape[0]):
        if near[j]:
            cx, cy = cen[j, 0], cen[j, 1]
            world[o, 0] = x + c * cx - s * cy
            world[o, 1] = y + s * cx + c * cy
            rr[o] = rad[j]
            o += 1
    return world, rr


POS_TOL = 1e-13
"""Allowance, relative to the coordinates' magnitude (plus 1 m), for a point computed from C-library
cosines and sines where numpy's may differ by an ulp or so (4.4e-16 would do)."""


@njit
def _point_row(
    x: float, y: float, e: float, fx: float, fy: float, half: float, reach: float, cw: float, sw: float,
    ch: float, sh: float,
) -> int:  # fmt: skip
    """``mdvo._seen`` of a finite point (zero radius) known within ``e`` in each coordinate, in one
    field of view (a row of ``memory.view_table``), three-valued: by cosines only (``mdvo_kernels.seen_row``),
    ``UNSURE`` within ``COS_TOL`` (plus the turn ``e`` may make) of the edge."""
    rx = x - fx if fx != 0.0 else x
    ry = y - fy if fy != 0.0 else y
    d = rx * rx
    d += ry * ry
    d = math.sqrt(d)
    if d <= 8.0 * e:  # at the sensor (seen), or too near to tell
        return TRUE if e == 0.0 else UNSURE
    if d > reach + 2.0 * e:
        return FALSE
    t = UNSURE
    if half >= math.pi:
        t = TRUE
    else:
        tol = COS_TOL + 2.0 * e / d  # moved by e (each coordinate), it turns by less than 2 e / d
        cb = (rx * cw + ry * sw) / d
        if sh > tol:
            if cb >= ch + tol:
                t = TRUE
            elif cb <= ch - tol:
                t = FALSE
    if t == TRUE and e > 0.0 and not (d < reach - 2.0 * e):
        t = UNSURE
    return t


@njit
def blind_masks(
    table: np.ndarray, bins: np.ndarray, b0: int, t: float, offsets: np.ndarray, x: float, y: float,
    distance: float, poses: np.ndarray, view: np.ndarray, flank_m: float = 0.0, flank_rad: float = 0.0,
) -> tuple[int, np.ndarray, np.ndarray]:  # fmt: skip
    """``Coverage.blind_now_and_recently``: ``(status, now, recently)``; ``now = table[(bins + b0) %
    N]`` and, if ``poses`` ``(H, 3)`` is non-empty, ``recently`` is ``now`` without the candidates
    whose points (``distance / 2`` and ``distance`` from ``(x, y)`` along the world direction
    ``offsets[i] + t``, and with ``flank_rad > 0`` the two at ``flank_m`` along ``offsets[i] + t
    +- flank_rad``) were each in view from some recorded pose (else the same array). ``status``:
    ``TRUE``, or ``UNSURE`` (``recently`` not computed). ``view``: the fields of view
    (``memory.view_table``)."""
    nd = table.shape[0]
    nc = bins.shape[0]
    now = np.empty(nc, dtype=np.bool_)
    n_blind = 0
    for i in range(nc):
        now[i] = table[(bins[i] + b0) % nd]
        if now[i]:
            n_blind += 1
    if poses.shape[0] == 0 or n_blind == 0:
        return TRUE, now, now
    nh = poses.shape[0]
    nf = view.shape[0]
    pc = np.empty(nh)
    ps = np.empty(nh)
    for h in range(nh):
        pc[h] = math.cos(poses[h, 2])
        ps[h] = math.sin(poses[h, 2])
    out = now.copy()
    half = 0.5 * distance
    for i in range(nc):
        if not now[i]:
            continue
        wa = offsets[i] + t
        ca, sa = math.cos(wa), math.sin(wa)
        both = TRUE
        for p in range(4 if flank_rad > 0.0 else 2):
            if p < 2:
                lp = half if p == 0 else distance
                qx = x + lp * ca
                qy = y + lp * sa
            else:
                lp = flank_m
                fa = wa + flank_rad if p == 2 else wa - flank_rad
                qx = x + lp * math.cos(fa)
                qy = y + lp * math.sin(fa)
            seen = FALSE
            for h in range(nh):
                c, s = pc[h], ps[h]
                dx = qx - poses[h, 0]
                dy = qy - poses[h, 1]
                e = POS_TOL * (1.0 + abs(x) + abs(y) + lp + abs(dx) + abs(dy))
                rx, ry = c * dx + s * dy, -s * dx + c * dy
                if not (math.isfinite(rx) and math.isfinite(ry)):
                    seen = UNSURE
                    continue
                for f in range(nf):
                    u = _point_row(rx, ry, e, view[f, 0], view[f, 1], view[f, 3], view[f, 4], view[f, 5],
                                   view[f, 6], view[f, 7], view[f, 8])  # fmt: skip
                    if u == TRUE:
                        seen = TRUE
                        break
                    if u == UNSURE:
                        seen = UNSURE
                if seen == TRUE:
                    break
            if seen == FALSE:
                both = FALSE
                break
            if seen == UNSURE:
                both = UNSURE
        if both == UNSURE:
            return UNSURE, now, out
        if both == TRUE:
            out[i] = False
    return TRUE, now, out
