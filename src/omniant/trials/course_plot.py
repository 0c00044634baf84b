"""A course drawn without running a trial (``omniant courses --show``, docs/courses.md).

What the figure holds: the walls (black lines), the static obstacles (grey), each moving obstacle
where it is at t = 0 (pink) with the path it follows (dashed: a ``path`` motion's polyline, closed
for ``loop``; a trajectory's samples, with the times of its first and last sample and the file it
came from when it is a ``trajectory_file``) and a label giving its motion and, for a mover with a
lifetime, when it appears and leaves; the robot at its start pose (its body circle and a heading
arrow), the waypoints in order, and the two sensors' fields of view from their mounts at the start
pose (the LIDAR's span to ``usable_range_m``, the RADAR's ± ``half_fov_deg`` to the range its chirp
profile allows: ``trials.config.sensor_layout`` of the course's resolved configuration, so a course's
``sensors:`` section shows) and, dashed, the LIDAR's detection gate (``detection.range_gate_m``, 1 m:
the obstacles the avoidance considers).

Like ``trials.plot`` the figure is a ``matplotlib.figure.Figure`` made directly: drawing it never
switches the process's matplotlib backend.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from omniant.sim.course import Course
from omniant.sim.motion import Lifetime, PathMotion, TrajectoryMotion
from omniant.trials.config import TrialConfig, resolve_config, sensor_layout
from omniant.trials.plot import MOVING_COLOR, STATIC_COLOR, _draw_shape

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["LIDAR_COLOR", "RADAR_COLOR", "course_bounds", "draw_course", "plot_course"]

LIDAR_COLOR = "tab:blue"
RADAR_COLOR = "tab:orange"
MARGIN_M = 0.3
"""Room left around the course's bounds in the figure (m)."""


def course_bounds(course: Course) -> tuple[float, float, float, float]:
    """``(x_min, y_min, x_max, y_max)`` of everything a course places: walls, obstacles, movers'
    paths (their shapes around every point of it), start and waypoints."""
    pts = [
        np.asarray(course.walls, dtype=np.float64).reshape(-1, 2),
        course.start_pose[None, :2],
        np.asarray(course.waypoints, dtype=np.float64).reshape(-1, 2),
    ]
    for shape in course.static:
        b = shape.bounds()
        pts.append(np.array([[b[0], b[1]], [b[2], b[3]]]))
    for mover in course.moving:
        b = mover.shape.bounds()
        path = np.asarray(mover.motion.points, dtype=np.float64)
        pts.extend([path + np.array(b[:2]), path + np.array(b[2:])])
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _trajectory_files(course: Course) -> dict[int, str]:
    """``{moving index: trajectory_file as written}`` read from the course's file, where it is one
    (the parsed course keeps the samples, not the file's name; a course given as text has none)."""
    from omniant.core.files import load_yaml, read_text_capped

    source = Path(course.source)
    if not any(k.endswith(".trajectory_file") for k in course.lines) or not source.is_file():
        return {}
    doc = load_yaml(read_text_capped(source, "course file"), str(source))
    movers = doc.get("moving_obstacles") if isinstance(doc, Mapping) else None
    return {
        i: str(m["trajectory_file"])
        for i, m in enumerate(movers or [])
        if isinstance(m, Mapping) and "trajectory_file" in m
    }


def _motion_label(motion: Any) -> str:
    life = ""
    if isinstance(motion, Lifetime):
        leave = "" if math.isinf(motion.leave_s) else f", leaves {motion.leave_s:g} s"
        life = f"; appears {motion.appear_s:g} s{leave}"
        motion = motion.motion
    if isinstance(motion, PathMotion):
        start = f" from {motion.start_time_s:g} s" if motion.start_time_s > 0 else ""
        return f"{motion.mode} {motion.speed_mps:g} m/s{start}{life}"
    times = np.asarray(motion.times)
    return f"trajectory {times[0]:g}-{times[-1]:g} s{life}"


def _draw_fov(ax: Axes, pose: np.ndarray, fov: Any, color: str, label: str, *, outline: bool = False) -> None:
    """A sensor's field of view (``SensorFov``, robot frame) drawn from the robot at ``pose`` (3,):
    filled, or with ``outline`` a dashed edge only."""
    from matplotlib.patches import Wedge

    x, y, th = (float(v) for v in pose)
    c, s = math.cos(th), math.sin(th)
    ox, oy = x + c * fov.x - s * fov.y, y + s * fov.x + c * fov.y
    centre = math.degrees(th + fov.yaw)
    half = math.degrees(fov.half_angle_rad)
    style: dict[str, Any] = (
        {"facecolor": "none", "edgecolor": color, "ls": "--", "lw": 1.0}
        if outline
        else {"facecolor": color, "edgecolor": color, "alpha": 0.12, "lw": 1.0}
    )
    ax.add_patch(Wedge((ox, oy), fov.range_m, centre - half, centre + half, label=label, zorder=0.5, **style))


def draw_course(
    ax: Axes,
    course: Course,
    config: TrialConfig | None = None,
    *,
    sensors: bool = True,
    moving: bool = True,
    mover_shapes: bool = True,
) -> None:
    """Draw ``course`` on ``ax``: walls, static obstacles, start and waypoints; with ``moving`` the
    movers' paths (and, with ``mover_shapes``, each mover where it first is); with ``sensors`` the
    fields of view at the start pose from ``config``'s sensor layout (default: the course's resolved
    configuration on the ideal plant)."""
    walls = np.asarray(course.walls, dtype=np.float64).reshape(-1, 4)
    for i, (x1, y1, x2, y2) in enumerate(walls):
        ax.plot([x1, x2], [y1, y2], color=STATIC_COLOR, lw=2.0, label="walls" if i == 0 else None)
    for i, shape in enumerate(course.static):
        _draw_shape(
            ax,
            shape,
            facecolor="0.35",
            edgecolor=STATIC_COLOR,
            alpha=0.9,
            label="static obstacle" if i == 0 else None,
        )
    files = _trajectory_files(course) if course.moving and moving else {}
    for j, mover in enumerate(course.moving if moving else ()):
        motion = mover.motion
        inner = motion.motion if isinstance(motion, Lifetime) else motion
        t0 = inner.times[0] if isinstance(inner, TrajectoryMotion) else 0.0
        t_shown = max(float(t0), motion.appear_s if isinstance(motion, Lifetime) else 0.0)
        if mover_shapes:
            _draw_shape(
                ax,
                mover.shape_at(t_shown),
                facecolor=MOVING_COLOR,
                edgecolor="#a0307e",
                alpha=0.6,
                label="moving obstacle (first seen)" if j == 0 else None,
            )
        pts = np.asarray(inner.points, dtype=np.float64)
        if isinstance(inner, PathMotion) and inner.mode == "loop":
            pts = np.vstack([pts, pts[:1]])
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            color="#a0307e",
            lw=1.2,
            ls="--",
            marker=".",
            ms=4,
            label="mover's path" if j == 0 else None,
        )
        label = f"mover {j}: {_motion_label(motion)}"
        if j in files:
            label += f" ({files[j]})"
        ax.annotate(
            label, tuple(pts[0]), textcoords="offset points", xytext=(4, 4), fontsize=7, color="#a0307e"
        )
        if isinstance(inner, TrajectoryMotion) and len(inner.times) > 1:
            ax.annotate(
                f"t = {inner.times[-1]:g} s",
                tuple(pts[-1]),
                textcoords="offset points",
                xytext=(4, -10),
                fontsize=7,
                color="#a0307e",
            )
    start = np.asarray(course.start_pose, dtype=np.float64)
    if sensors:
        deg = math.degrees
        cfg = config if config is not None else resolve_config(course, "ideal")
        layout = sensor_layout(cfg)
        _draw_fov(
            ax,
            start,
            layout.lidar,
            LIDAR_COLOR,
            f"LIDAR field of view ({layout.lidar.range_m:g} m, ±{deg(layout.lidar.half_angle_rad):.1f}°)",
        )
        _draw_fov(
            ax,
            start,
            layout.radar,
            RADAR_COLOR,
            f"RADAR field of view ({layout.radar.range_m:.2f} m, ±{deg(layout.radar.half_angle_rad):.0f}°)",
        )
        gate = cfg.detection.range_gate_m  # the LIDAR obstacles the avoidance considers
        _draw_fov(ax, start, replace(layout.lidar, range_m=gate), LIDAR_COLOR,
                  f"LIDAR detection gate ({gate:g} m)", outline=True)  # fmt: skip
    from matplotlib.patches import Circle as CirclePatch

    r = course.robot.body_radius_m
    ax.add_patch(
        CirclePatch((start[0], start[1]), r, facecolor="none", edgecolor="k", lw=1.5, label="robot at start")
    )
    ax.annotate(
        "",
        xy=(start[0] + 2 * r * math.cos(start[2]), start[1] + 2 * r * math.sin(start[2])),
        xytext=(start[0], start[1]),
        arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.5},
    )
    wps = np.asarray(course.waypoints, dtype=np.float64).reshape(-1, 2)
    ax.plot(wps[:, 0], wps[:, 1], color="goldenrod", lw=0.8, ls=":")
    ax.scatter(
        wps[:, 0], wps[:, 1], marker="*", s=180, color="gold", edgecolor="k", zorder=5, label="waypoint"
    )
    if len(wps) > 1:
        for i, (x, y) in enumerate(wps):
            ax.annotate(str(i + 1), (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8)
    x0, y0, x1, y1 = course_bounds(course)
    ax.set_xlim(x0 - MARGIN_M, x1 + MARGIN_M)  # the course, not the LIDAR's 4 m beyond it
    ax.set_ylim(y0 - MARGIN_M, y1 + MARGIN_M)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)


def plot_course(course: Course, path: Path | None = None, config: TrialConfig | None = None) -> Figure:
    """The figure of ``course`` (``draw_course``) with its name and description as the title; with
    ``path``, also saved there as a PNG (110 dpi). The process's matplotlib backend is left as it was."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 6.5), layout="constrained")
    ax = fig.add_subplot()
    draw_course(ax, course, config)
    first = course.description.splitlines()[0] if course.description else ""
    ax.set_title(f"{course.name}: {first}" if first else course.name, fontsize=10, wrap=True)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.85)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
