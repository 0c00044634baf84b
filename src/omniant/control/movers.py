"""Which tracks the time-aware avoidance takes as movers, and how fast the robot may go among them.

Pure functions of the tracks, the pose estimate and the cycle's clusters (``Controller.plan`` calls
them; tests/control/test_movers.py)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from omniant.core.types import Clusters, FloatArray
from omniant.perception.tracking import Tracks

__all__ = [
    "LONG_TURN_RAD", "MOVER_MATCH_M", "crowd_limited", "gaze_bearings", "gaze_offset", "split_movers",
    "turn_way",
]  # fmt: skip


def crowd_limited(preferred: FloatArray, movers: Clusters, speed_mps: float, range_m: float) -> FloatArray:
    """``preferred`` (robot frame ``(2,)``) at most ``speed_mps`` fast while some mover's surface
    (robot-frame centroid less its radius) lies within ``range_m`` of the robot's centre; else as
    it is. A robot slows among people: the ``omniant`` preset's 0.3 m/s cruise is for static scenes
    (docs/avoidance.md, "Crowds")."""
    v = np.asarray(preferred, dtype=np.float64)
    if len(movers) == 0:
        return v
    gap = np.hypot(movers.centroid[:, 0], movers.centroid[:, 1]) - movers.radius
    norm = math.hypot(float(v[0]), float(v[1]))
    if norm <= speed_mps or not bool(np.any(gap <= range_m)):
        return v
    return v * (speed_mps / norm)


MOVER_MATCH_M = 0.1
"""A cluster belongs to a moving track when its centroid lies within the track's radius plus its own
plus this: the tracker follows whole objects whose centroid is the mean of their visible points,
so a chunk of the same object lies within the object's radius of it; the rest covers the track's
filtered position lagging the newest scan (0.1 m: 0.08 s at 1.3 m/s)."""


def split_movers(
    tracks: Tracks, est: FloatArray, clusters: Clusters, min_speed_mps: float, closing_mps: float = math.inf,
    near_m: float = 0.0,
) -> tuple[Clusters, Clusters]:
    """The time-aware avoidance's movers and static obstacles at pose ``est``.

    Movers: the confirmed ``tracks`` the tracker found moving (``Tracks.moving``: fast enough and
    significantly so) or whose estimated speed is at least ``min_speed_mps``, as robot-frame clusters
    with their velocities; a mover's ``has_velocity`` says the tracker found it significantly moving
    (a *sure* mover: the time-aware avoidance then asks only the centre line of a direction, not its
    flanks, ``omniant.avoidance.controller``). Static: the ``clusters``, less those that belong to a
    track the tracker found *significantly* moving (``Tracks.moving``; ``MOVER_MATCH_M``). A track
    whose speed is not significant (a slow walker, or the shifting face of a box) stays among the
    static obstacles as well, so that the avoidance keeps clear of it either way. A track whose surface
    is within ``near_m`` of the robot and whose estimated velocity closes on it at ``closing_mps`` or
    more is a mover too (a bin pushed at 0.07 m/s, too slow to test significant, into a robot that
    stands to look; the shifting faces of static things slide across the line of sight instead)."""
    from omniant.control import movers_kernels  # first use: compiles or loads numba's cache

    x, y, th = float(est[0]), float(est[1]), float(est[2])
    keep = np.empty(len(tracks), dtype=np.bool_)
    n = movers_kernels.mover_mask(
        _f64(tracks.position), _f64(tracks.velocity), _f64(tracks.radius), _bool(tracks.confirmed),
        _bool(tracks.moving), x, y, float(min_speed_mps), float(closing_mps), float(near_m), keep,
    )  # fmt: skip
    if n == 0:
        return Clusters(), clusters
    c, s = math.cos(th), math.sin(th)
    d = tracks.position[keep] - np.array([x, y])
    v = tracks.velocity[keep]
    movers = Clusters(
        np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1])),
        tracks.radius[keep].copy(),
        np.column_stack((c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1])),
        tracks.moving[keep].copy(),
    )
    sure = tracks.moving[keep]
    if len(clusters) == 0 or not bool(np.any(sure)):
        return movers, clusters
    mc, mr = movers.centroid[sure], movers.radius[sure]
    cc = clusters.centroid
    gap = np.hypot(cc[:, None, 0] - mc[None, :, 0], cc[:, None, 1] - mc[None, :, 1])
    part = np.any(gap <= clusters.radius[:, None] + mr[None, :] + MOVER_MATCH_M, axis=1)
    if not bool(np.any(part)):
        return movers, clusters
    rest = ~part
    static = Clusters(
        clusters.centroid[rest], clusters.radius[rest], clusters.velocity[rest], clusters.has_velocity[rest]
    )
    return movers, static


def _f64(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def _bool(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.bool_)


_GAZE_STEPS = np.radians(np.arange(-180.0, 180.0))
"""The headings :func:`gaze_offset` tries, 1 degree apart, the smallest turn first on ties."""


def gaze_bearings(movers: Clusters, range_m: float) -> list[float]:
    """Robot-frame bearings (rad) of the ``movers`` whose surface is within ``range_m`` and whose
    velocity closes on the robot (a robot standing still), nearest first: the ones the heading keeps
    in view (:func:`gaze_offset`)."""
    if len(movers) == 0 or range_m <= 0.0:
        return []
    c, v = movers.centroid, movers.velocity
    dist = np.hypot(c[:, 0], c[:, 1])
    gap = dist - movers.radius
    closing = -(v[:, 0] * c[:, 0] + v[:, 1] * c[:, 1]) > 0.0
    pick = np.flatnonzero((gap <= range_m) & closing)
    order = pick[np.argsort(gap[pick], kind="stable")]
    return [math.atan2(float(c[i, 1]), float(c[i, 0])) for i in order]


def gaze_offset(bearings: Sequence[float], keep: int, half_rad: float) -> float:
    """The smallest turn of the heading (rad, in ``[-pi, pi)``, 1 degree steps) after which every
    one of ``bearings`` (rad, relative to the heading; the most important first) lies within
    ``half_rad`` of it: the first ``keep`` whatever it costs (0 if even they do not fit together),
    then as many of the rest, in order, as still fit. 0 when they all lie within ``half_rad`` now.

    A holonomic robot's heading is free of its motion: turning it keeps a walker that closes from
    the side or from behind in the LIDAR's 240 degrees, where its track would die unseen after
    ``max_misses`` scans (docs/avoidance.md, "Gaze")."""
    from omniant.control import movers_kernels  # first use: compiles or loads numba's cache

    b = np.array(bearings, dtype=np.float64).reshape(-1)
    return float(movers_kernels.gaze_offset(b, int(keep), float(half_rad), _GAZE_STEPS))


LONG_TURN_RAD = math.radians(90.0)
"""A turn at least this large is weighed both ways round by :func:`turn_way`; below it the long way
is over three times as long."""
LONG_WAY_STEP_RAD = math.radians(170.0)
"""The most of a long way round :func:`turn_way` gives at once: below 180 degrees, so that the
heading hold, which turns the short way to any reference, turns the way it is given."""


def _out_of_view(turn: float, bearings: Sequence[float], half_rad: float) -> int:
    """Degree steps, summed over ``bearings``, that a turn through ``turn`` (rad) holds them outside
    ``half_rad`` of the heading (the start and every whole degree on the way, the end included)."""
    n = max(1, math.ceil(abs(turn) / math.radians(1.0)))
    phi = turn * np.arange(n + 1) / n
    rel = (np.asarray(bearings, dtype=np.float64)[:, None] - phi[None, :] + math.pi) % (2.0 * math.pi)
    return int(np.count_nonzero(np.abs(rel - math.pi) > half_rad))


def turn_way(turn: float, bearings: Sequence[float], half_rad: float) -> float:
    """The turn to give the heading hold for a reference ``turn`` (rad, the short way, in
    ``[-pi, pi]``) away: ``turn`` itself, unless turning the long way round holds the ``bearings``
    (rad, relative to the view's centre now: the closing movers) less outside ``half_rad`` on the
    way; then the first :data:`LONG_WAY_STEP_RAD` of the long way (the rest comes as the robot turns).

    The heading hold turns the short way. A robot that turns to look behind it, or to keep one
    walker in view, may so sweep another walker, closing on it, through the blind sector behind
    (crowd 4 seed 2 of the reactive crowd scenes: a tracked walker at -107 degrees, a turn of +173
    degrees, the walker then behind it until it touched): the other way round keeps it in view."""
    if not bearings or abs(turn) < LONG_TURN_RAD:
        return turn
    long = turn - math.copysign(2.0 * math.pi, turn)
    if _out_of_view(long, bearings, half_rad) < _out_of_view(turn, bearings, half_rad):
        return math.copysign(min(abs(long), LONG_WAY_STEP_RAD), long)
    return turn

