"""A log read for ``omniant compare``, the distances between two paths, and the comparison's result.

``read_log`` takes ``/odom``, ``/ground_truth``, ``/cmd_vel`` and the run metadata of an MCAP log, times
relative to the first ``/odom`` stamp; :func:`nearest_distances` and :func:`time_aligned_distances`
are the gaps between the logged and simulated paths (metres; see ``omniant.logs.compare`` for how
each figure is defined); :class:`Comparison` is what ``compare`` returns and ``compare_plot`` draws.
Apart from ``compare`` (the command: the simulation, the figures' JSON, the summary and the parser)
so that the figure's module can name the result without importing the command.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from omniant.core.errors import OmniantError
from omniant.core.types import FloatArray, rotation
from omniant.rosio.messages import GROUND_TRUTH_TOPIC, ODOMETRY, TWIST, yaw_from_quaternion
from omniant.rosio.record import read_recording
from omniant.sim.course import Course
from omniant.trials.config import TrialConfig
from omniant.trials.runner import TrialTrace

__all__ = [
    "CompareError",
    "Comparison",
    "LoggedRun",
    "nearest_distances",
    "read_log",
    "time_aligned_distances",
]

_TOPICS = {"/odom": ODOMETRY, GROUND_TRUTH_TOPIC: ODOMETRY, "/cmd_vel": TWIST}
_CHUNK = 2048


class CompareError(OmniantError):
    """A log cannot be compared (not MCAP, no /odom, no course); the text names the file and why."""


@dataclass(frozen=True, slots=True)
class LoggedRun:
    """A log's content: run metadata (None without it) and, relative to the first ``/odom`` stamp,
    ``odom_t`` (N,) with ``odom`` (N, 3) poses, ``truth_t`` (G,) with ``truth`` (G, 3) (None without
    ground truth), ``cmd_t`` (C,) with ``cmd`` (C, 3) robot-frame twists; ``t0_s`` the first stamp."""

    path: Path
    run: dict[str, str] | None
    t0_s: float
    odom_t: FloatArray
    odom: FloatArray
    truth_t: FloatArray | None
    truth: FloatArray | None
    cmd_t: FloatArray
    cmd: FloatArray


def _pose(msg: Any) -> tuple[float, float, float]:
    p = msg.pose.pose
    return float(p.position.x), float(p.position.y), yaw_from_quaternion(p.orientation)


def read_log(path: str | Path) -> LoggedRun:
    """Read ``/odom``, ``/ground_truth``, ``/cmd_vel`` and the run metadata of an MCAP log."""
    p = Path(path)
    meta, msgs = read_recording(p, _TOPICS, error=CompareError, noun="log")
    rows: dict[str, list[tuple[float, int, tuple[float, float, float]]]] = {t: [] for t in _TOPICS}
    for topic, entries in msgs.items():
        for log_time, msg in entries:
            if _TOPICS[topic] == TWIST:
                stamp, vals = 0.0, (float(msg.linear.x), float(msg.linear.y), float(msg.angular.z))
            else:
                stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                vals = _pose(msg)
            rows[topic].append((stamp, log_time, vals))
    if not rows["/odom"]:
        raise CompareError(f"{p}: no /odom messages (nav_msgs/msg/Odometry); nothing to compare")

    def series(topic: str) -> tuple[FloatArray, FloatArray]:
        r = rows[topic]
        use_header = any(s != 0.0 for s, _, _ in r)
        t = np.array([s if use_header else ns * 1e-9 for s, ns, _ in r], dtype=np.float64)
        order = np.argsort(t, kind="stable")
        return t[order], np.array([v for _, _, v in r], dtype=np.float64).reshape(-1, 3)[order]

    odom_t, odom = series("/odom")
    t0 = float(odom_t[0])
    truth_t = truth = None
    if rows[GROUND_TRUTH_TOPIC]:
        truth_t, truth = series(GROUND_TRUTH_TOPIC)
        truth_t = truth_t - t0
    cmd_t = np.array([ns * 1e-9 for _, ns, _ in rows["/cmd_vel"]]) - (t0 if rows["/cmd_vel"] else 0.0)
    cmd = np.array([v for _, _, v in rows["/cmd_vel"]], dtype=np.float64).reshape(-1, 3)
    return LoggedRun(p, meta, t0, odom_t - t0, odom, truth_t, truth, cmd_t, cmd)


# ------------------------------------------------------------------------------------- distances


def nearest_distances(points: FloatArray, path: FloatArray) -> FloatArray:
    """Distance from each point ``(N, 2)`` to the nearest point of the polyline ``path`` ``(M, 2)``.

    Per segment ``a -> b``: ``u = clip(((p - a) . (b - a)) / |b - a|^2, 0, 1)``, distance
    ``|p - a - u (b - a)|`` (``u = 0`` for a zero-length segment); the minimum over segments, ``(N,)``.
    A one-point path is that point. Points are processed in chunks to bound the ``(n, M-1)`` arrays.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    pth = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if pth.shape[0] == 0:
        raise ValueError("nearest_distances: empty path")
    if pth.shape[0] == 1:
        pth = np.vstack([pth, pth])
    a, ab = pth[:-1], np.diff(pth, axis=0)
    l2 = np.einsum("ij,ij->i", ab, ab)
    safe = np.where(l2 > 0.0, l2, 1.0)
    out = np.empty(pts.shape[0])
    for s in range(0, pts.shape[0], _CHUNK):
        p = pts[s : s + _CHUNK, None, :]  # (n, 1, 2)
        ap = p - a[None]  # (n, M-1, 2)
        u = np.where(l2 > 0.0, np.clip(np.einsum("nmk,mk->nm", ap, ab) / safe, 0.0, 1.0), 0.0)
        d = ap - u[..., None] * ab[None]
        out[s : s + _CHUNK] = np.sqrt(np.min(np.einsum("nmk,nmk->nm", d, d), axis=1))
    return out


def time_aligned_distances(
    t: FloatArray, points: FloatArray, path_t: FloatArray, path: FloatArray
) -> FloatArray:
    """``|points_i - path(t_i)|`` ``(N,)``: ``path`` ``(M, 2)`` at increasing times ``path_t`` ``(M,)``,
    linearly interpolated per coordinate and held at its first and last pose outside them."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    x = np.interp(t, path_t, path[:, 0])
    y = np.interp(t, path_t, path[:, 1])
    return np.asarray(np.hypot(pts[:, 0] - x, pts[:, 1] - y))


def _length(xy: FloatArray) -> float:
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if xy.shape[0] > 1 else 0.0


def _path_figures(t: FloatArray, xy: FloatArray, goal: FloatArray) -> dict[str, Any]:
    final = xy[-1]
    return {
        "final_xy_m": [float(final[0]), float(final[1])],
        "goal_distance_m": float(np.hypot(*(final - goal))),
        "length_m": _length(xy),
        "duration_s": float(t[-1]),
        "samples": int(xy.shape[0]),
    }


def _align_to_start(odom: FloatArray, start: FloatArray) -> FloatArray:
    """Move poses ``(N, 3)`` rigidly so the first one is ``start`` ``(3,)`` (a ROS odom frame)."""
    dtheta = float(start[2] - odom[0, 2])
    out = odom.copy()
    out[:, :2] = (odom[:, :2] - odom[0, :2]) @ rotation(dtheta).T + start[:2]
    out[:, 2] = odom[:, 2] + dtheta
    return out


# ------------------------------------------------------------------------------------- comparison


@dataclass(frozen=True, slots=True)
class Comparison:
    """A log, the simulation it was compared with, per-sample series for the figure, and ``figures``
    (the JSON document). Series: ``gap_nearest`` / ``gap_time`` (N,) at ``log_t`` (the logged path's
    stamps); ``log_odom_error`` (at ``log_odom_error_t``, None without ground truth); ``sim_odom_error``
    at ``sim.t``. ``sim_t`` (S,) / ``sim_xy`` (S, 2): the simulated true path the gaps are measured to."""

    log: LoggedRun
    course: Course
    sensors: str
    moving: bool
    seed: int
    plant: str
    config: TrialConfig
    sim: TrialTrace
    odom: FloatArray
    log_t: FloatArray
    log_xy: FloatArray
    sim_t: FloatArray
    sim_xy: FloatArray
    gap_nearest: FloatArray
    gap_time: FloatArray
    log_odom_error_t: FloatArray | None
    log_odom_error: FloatArray | None
    sim_odom_error: FloatArray
    figures: dict[str, Any]
    warnings: tuple[str, ...]
    alternates: tuple[tuple[int, FloatArray], ...] = ()
    """With ``seeds > 1``: ``(seed, simulated true path (S, 2))`` of every other seed simulated."""
