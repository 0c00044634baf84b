"""The thesis' trial figure.

Left: trajectories in the world frame (ground truth blue, odometry red, the nominal model on the same
course green); static obstacles black, moving obstacles pink, drawn where they were (faded at a few
instants, solid when the robot passed closest to them). Top right: centre-to-obstacle distance over
time with the 0.2 m line. Bottom right: odometry position error over time.

The figure is a ``matplotlib.figure.Figure`` made directly, not through ``pyplot``: drawing it
never switches the process's backend (a notebook's inline backend stays as it was) and registers
nothing in pyplot's list of open figures, so nothing has to be closed.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from omniant.trials.metrics import SAFE_DISTANCE_M

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from omniant.trials.trial import TrialResult

STATIC_COLOR = "black"
MOVING_COLOR = "#e377c2"


def _draw_shape(ax: Any, shape: Any, **style: Any) -> None:
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch

    if hasattr(shape, "radius"):
        ax.add_patch(CirclePatch(tuple(np.asarray(shape.center)), float(shape.radius), **style))
    else:
        ax.add_patch(PolygonPatch(np.asarray(shape.vertices), closed=True, **style))


def plot_trial(result: TrialResult, path: Path | None = None) -> Figure:
    """Draw ``result`` in the thesis' layout and return the figure; with ``path``, also save it
    there as a PNG (110 dpi). The process's matplotlib backend is left as it was."""
    from matplotlib.figure import Figure

    trace, nominal = result.trace, result.nominal
    world = result.world if result.world is not None else result.course.world(result.moving)
    fig = Figure(figsize=(13, 6.2), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1.0])
    ax = fig.add_subplot(grid[:, 0])
    ax_d = fig.add_subplot(grid[0, 1])
    ax_e = fig.add_subplot(grid[1, 1])

    walls = np.asarray(result.course.walls, dtype=np.float64).reshape(-1, 4)
    for x1, y1, x2, y2 in walls:
        ax.plot([x1, x2], [y1, y2], color=STATIC_COLOR, lw=2.0)
    for shape in world.static_shapes:
        _draw_shape(ax, shape, facecolor="0.25", edgecolor=STATIC_COLOR, alpha=0.9)
    if world.moving:
        t_end = float(trace.end_time_s)
        for t in np.linspace(0.0, t_end, 6):
            for shape in world.moving_shapes_at(float(t)):
                _draw_shape(ax, shape, facecolor=MOVING_COLOR, edgecolor="none", alpha=0.15)
        # Solid at the instant the robot came closest to anything.
        k = int(np.argmin(trace.phys_distance))
        for shape in world.moving_shapes_at(float(trace.phys_t[k])):
            _draw_shape(ax, shape, facecolor=MOVING_COLOR, edgecolor="#a0307e", alpha=0.8)

    if nominal is not None:  # None: the trial ran without its nominal twin
        ax.plot(
            nominal.phys_pose[:, 0],
            nominal.phys_pose[:, 1],
            color="tab:green",
            lw=1.4,
            label="simulated (nominal model)",
        )
    ax.plot(trace.phys_pose[:, 0], trace.phys_pose[:, 1], color="tab:blue", lw=1.8, label="ground truth")
    ax.plot(trace.pose_est[:, 0], trace.pose_est[:, 1], color="tab:red", lw=1.2, ls="--", label="odometry")
    wps = np.asarray(result.course.waypoints, dtype=np.float64).reshape(-1, 2)
    ax.scatter(
        wps[:, 0], wps[:, 1], marker="*", s=180, color="gold", edgecolor="k", zorder=5, label="waypoint"
    )
    start = np.asarray(result.course.start_pose, dtype=np.float64)
    ax.scatter([start[0]], [start[1]], marker="o", s=50, color="k", zorder=5, label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    m = result.metrics
    verdict = "reached waypoint" if m["success"] else f"failed: {m['end_reason']}"
    ax.set_title(
        f"{result.course.name}{' + moving' if result.moving else ''} · {result.sensors} · "
        f"plant {result.plant_preset} · seed {result.seed}: {verdict}"
    )
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    ax.grid(alpha=0.3)

    ax_d.plot(trace.phys_t, trace.phys_distance, color="tab:blue", lw=1.2, label="ground truth")
    if nominal is not None:
        ax_d.plot(
            nominal.phys_t, nominal.phys_distance, color="tab:green", lw=1.0, alpha=0.8, label="nominal"
        )
    ax_d.axhline(SAFE_DISTANCE_M, color="tab:red", ls="--", lw=1.0, label=f"{SAFE_DISTANCE_M} m")
    ax_d.set_ylim(0.0, min(1.5, float(np.max(trace.phys_distance)) * 1.05 + 0.05))
    ax_d.set_xlabel("time [s]")
    ax_d.set_ylabel("distance to nearest obstacle [m]")
    ax_d.set_title(f"minimum distance {m['min_distance_m']:.3f} m")
    ax_d.legend(fontsize=8)
    ax_d.grid(alpha=0.3)

    err = np.hypot(*(trace.pose_true[:, :2] - trace.pose_est[:, :2]).T)
    ax_e.plot(trace.t, err * 1e3, color="tab:red", lw=1.2)
    ax_e.set_xlabel("time [s]")
    ax_e.set_ylabel("odometry error [mm]")
    ax_e.set_title(
        f"final {m['final_odometry_error_m'] * 1e3:.1f} mm, max {m['max_odometry_error_m'] * 1e3:.1f} mm"
    )
    ax_e.grid(alpha=0.3)

    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
