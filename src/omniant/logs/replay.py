"""Replay a recorded run: the recorded sensor data and odometry through the controller's decisions.

A recording made by ``omniant run --record`` holds, per control cycle, ``/scan`` and/or
``/radar/points`` (the sensor data the controller used), ``/odom`` (its own pose estimate) and
``/cmd_vel`` (the twist it commanded), plus the run's identity as MCAP metadata ``omniant.run``
(course, sensor set, seed, plant, resolved configuration as JSON; see
:func:`omniant.rosio.record.run_metadata`). :func:`replay` rebuilds the controller for that sensor
set and configuration (with the caller's overrides on top), feeds each cycle's recorded pose and
newest sensor data to ``Controller.decide`` and compares the replayed twist with the recorded one.

The odometry is not re-run: the pose is the recorded one, so a replay isolates perception and
avoidance. The sensor data come back as the float32 values ROS messages carry.

This is the edge of the system (it reads a file); the decisions are the numerical core's.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from omniant.control.pipeline import Controller
from omniant.core.errors import OmniantError
from omniant.core.types import FloatArray, LaserScan, RadarPointCloud
from omniant.logs.recorded import recorded_config
from omniant.rosio.messages import (
    LASER_SCAN,
    ODOMETRY,
    POINT_CLOUD2,
    TWIST,
    laser_scan_from_msg,
    point_cloud_from_msg,
    yaw_from_quaternion,
)
from omniant.rosio.record import RUN_METADATA, read_recording

__all__ = ["DECISION_TOLERANCE", "CycleDiff", "ReplayError", "ReplayReport", "replay"]

DECISION_TOLERANCE = 1e-9
"""A cycle's decision differs when ``|dv| > 1e-9`` m/s (either component) or ``|domega| > 1e-9`` rad/s."""

_TOPICS = {
    "/scan": LASER_SCAN,
    "/radar/points": POINT_CLOUD2,
    "/odom": ODOMETRY,
    "/cmd_vel": TWIST,
    "/plan": "nav_msgs/msg/Path",
}


class ReplayError(OmniantError):
    """A file cannot be replayed (not MCAP, no run metadata, missing topics); the text says why."""


@dataclass(frozen=True, slots=True)
class CycleDiff:
    """One cycle whose replayed decision differs: time (s) and twists ``(3,)`` ``[vx, vy, omega]``."""

    index: int
    t: float
    recorded: FloatArray
    replayed: FloatArray


@dataclass(frozen=True, slots=True)
class ReplayReport:
    """The outcome of a replay: ``cycles`` replayed, every differing cycle, the largest gaps."""

    path: Path
    run: dict[str, str]
    cycles: int
    differences: tuple[CycleDiff, ...]
    max_dv_mps: float
    max_domega_rad_s: float

    @property
    def differing(self) -> int:
        """How many cycles decided differently."""
        return len(self.differences)

    def summary(self, first: int = 5) -> str:
        """A few lines a person reads: counts, largest gaps, the first ``first`` differing cycles."""
        r = self.run
        lines = [
            f"replayed {self.path}: course {r.get('course', '?')}, sensors {r.get('sensors', '?')}, "
            f"seed {r.get('seed', '?')}, plant {r.get('plant', '?')}"
            f"{', moving' if r.get('moving') == 'true' else ''}",
            f"{self.cycles} cycles, {self.differing} with a different decision "
            f"(max |dv| {self.max_dv_mps:.3g} m/s, max |domega| {self.max_domega_rad_s:.3g} rad/s)",
        ]
        for d in self.differences[:first]:
            rec, rep = d.recorded, d.replayed
            lines.append(
                f"  cycle {d.index} t={d.t:.3f} s: recorded v=({rec[0]:+.4f}, {rec[1]:+.4f}) m/s "
                f"w={rec[2]:+.4f}, replayed v=({rep[0]:+.4f}, {rep[1]:+.4f}) m/s w={rep[2]:+.4f}"
            )
        if self.differing > first:
            lines.append(f"  ... and {self.differing - first} more")
        return "\n".join(lines)


def _read(path: Path) -> tuple[dict[str, str], dict[str, list[tuple[int, object]]]]:
    """The run metadata and, per replayed topic, ``(log_time ns, decoded message)`` in log-time order."""
    meta, msgs = read_recording(path, _TOPICS, error=ReplayError, noun="recording")
    if meta is None:
        raise ReplayError(f"{path}: no {RUN_METADATA!r} metadata (record it with 'omniant run ... --record')")
    return meta, msgs


def _controller(
    run: Mapping[str, str], overrides: Mapping[str, Mapping[str, Any]] | None, where: str
) -> Controller:
    """The controller of the recorded run: its course, sensor set and configuration (+ overrides)."""
    from omniant.control.factory import build_controller
    from omniant.sim.course import load_course
    from omniant.trials.config import control_config

    missing = [k for k in ("course", "sensors", "config") if k not in run]
    if missing:
        raise ReplayError(f"{where}: the run metadata lacks {', '.join(missing)}")
    config = recorded_config(run, where, overrides, error=ReplayError)
    sensors = run["sensors"]
    if "waypoints" in run:  # a robot or launch recording: its own waypoints and start pose
        try:
            wps = np.asarray(json.loads(run["waypoints"]), dtype=np.float64).reshape(-1, 2)
            start = np.asarray(json.loads(run.get("start_pose", "[0, 0, 0]")), dtype=np.float64).reshape(3)
        except (json.JSONDecodeError, ValueError) as exc:
            raise ReplayError(f"{where}: the recorded waypoints are unreadable ({exc})") from None
        return build_controller(control_config(config), sensors, wps, start)
    course = load_course(run["course"])
    return build_controller(control_config(config), sensors, course.waypoints, course.start_pose)


def replay(
    path: str | os.PathLike[str], overrides: Mapping[str, Mapping[str, Any]] | None = None
) -> ReplayReport:
    """Replay the recording at ``path`` through ``Controller.decide`` and compare decisions.

    ``overrides``: ``{section: {field: value}}`` applied on top of the recorded configuration (e.g.
    ``{"avoidance": {"safety_margin_m": 0.2}}``). For each ``/odom`` message (one per cycle), the
    newest ``/scan`` and ``/radar/points`` at or before its time go in with its pose; the replayed
    twist is compared with the ``/cmd_vel`` of the same time. Raises :class:`ReplayError` (or a
    ``ConfigError`` for a bad override) naming the file and what is wrong.
    """
    p = Path(path)
    run, msgs = _read(p)
    controller = _controller(run, overrides, str(p))
    odom, cmd = msgs["/odom"], msgs["/cmd_vel"]
    if not odom or not cmd:
        raise ReplayError(f"{p}: nothing to replay: {len(odom)} /odom and {len(cmd)} /cmd_vel messages")
    commanded = {t_ns: c for t_ns, c in cmd}
    if len(commanded) != len(cmd) or not set(commanded) <= {t for t, _ in odom}:
        raise ReplayError(f"{p}: every /cmd_vel must carry the stamp of one /odom (its cycle's)")
    plans = {
        t: np.array([[p.pose.position.x, p.pose.position.y] for p in m.poses], dtype=np.float64)  # type: ignore[attr-defined]
        for t, m in msgs["/plan"]
    }
    scans, clouds = msgs["/scan"], msgs["/radar/points"]
    i_scan = i_cloud = 0
    scan: LaserScan | None = None
    cloud: RadarPointCloud | None = None
    diffs: list[CycleDiff] = []
    max_dv = max_dw = 0.0
    k = 0
    for t_ns, o in odom:
        while i_scan < len(scans) and scans[i_scan][0] <= t_ns:
            scan = laser_scan_from_msg(scans[i_scan][1])  # type: ignore[arg-type]
            i_scan += 1
        while i_cloud < len(clouds) and clouds[i_cloud][0] <= t_ns:
            cloud = point_cloud_from_msg(clouds[i_cloud][1], frame_number=i_cloud)  # type: ignore[arg-type]
            i_cloud += 1
        pose = o.pose.pose  # type: ignore[attr-defined]
        est = np.array([pose.position.x, pose.position.y, yaw_from_quaternion(pose.orientation)])
        route = plans.get(t_ns)
        if route is not None:  # the planner took a new route at this cycle (a goal from another shell)
            controller.set_waypoints(route)
        c = commanded.get(t_ns)
        if c is None:  # a cycle that decided nothing (stale sensors): the perception only moved on
            controller.observe(est, None, None)
            continue
        out = controller.decide(est, scan, cloud)
        recorded = np.array([c.linear.x, c.linear.y, c.angular.z])  # type: ignore[attr-defined]
        dv = float(np.max(np.abs(out.twist[:2] - recorded[:2])))
        dw = abs(float(out.twist[2] - recorded[2]))
        max_dv, max_dw = max(max_dv, dv), max(max_dw, dw)
        if dv > DECISION_TOLERANCE or dw > DECISION_TOLERANCE or math.isnan(dv + dw):
            diffs.append(CycleDiff(k, t_ns * 1e-9, recorded, out.twist.copy()))
        k += 1
    return ReplayReport(p, dict(run), len(cmd), tuple(diffs), max_dv, max_dw)
