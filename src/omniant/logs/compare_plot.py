"""The figure of ``omniant compare``: the thesis' real-versus-simulated layout.

Left, the course with four paths (logged ground truth and odometry, simulated true path and
odometry); top right, the gap between the logged and simulated paths over time; bottom right, the
odometry error over time. Drawing only: every number comes from :func:`omniant.logs.compare.compare`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from omniant.logs.comparison import Comparison

__all__ = ["draw_comparison"]


def draw_comparison(c: Comparison, path: Path) -> None:
    """Draw ``c`` as a PNG at ``path``: the course with the four paths (left), the gap between the
    logged and simulated paths over time (top right), odometry error over time (bottom right).

    The simulated paths are drawn wide and pale under the logged ones, so where they coincide both
    stay visible."""
    from matplotlib.figure import Figure  # not pyplot: the caller's backend stays as it is
    from matplotlib.patches import Circle as CirclePatch

    from omniant.trials.plot import MOVING_COLOR, STATIC_COLOR, _draw_shape

    f, log, sim = c.figures, c.log, c.sim
    world = c.course.world(c.moving)
    fig = Figure(figsize=(14, 6.6), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=[1.55, 1.0])
    ax, ax_g, ax_e = fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])

    for x1, y1, x2, y2 in np.asarray(c.course.walls, dtype=np.float64).reshape(-1, 4):
        ax.plot([x1, x2], [y1, y2], color=STATIC_COLOR, lw=2.0)
    for shape in world.static_shapes:
        _draw_shape(ax, shape, facecolor="0.25", edgecolor=STATIC_COLOR, alpha=0.9)
    if world.moving:  # each mover's track over the run, its shape at t = 0 outlined, faded later
        t_end = max(float(c.log_t[-1]), float(c.sim_t[-1]), 1e-3)
        times = np.linspace(0.0, t_end, 200)
        for k, m in enumerate(world.moving):
            track = np.array([m.motion.position(float(t)) for t in times if m.alive(float(t))]).reshape(-1, 2)
            label = "moving obstacle track" if k == 0 else None
            ax.plot(track[:, 0], track[:, 1], color=MOVING_COLOR, lw=1.2, ls=":", label=label)
        for t in np.linspace(0.0, t_end, 5)[1:]:
            for shape in world.moving_shapes_at(float(t)):
                _draw_shape(ax, shape, facecolor=MOVING_COLOR, edgecolor="none", alpha=0.15)
        for shape in world.moving_shapes_at(0.0):
            _draw_shape(ax, shape, facecolor=MOVING_COLOR, edgecolor="#a0307e", alpha=0.6)

    for k, (other_seed, xy) in enumerate(c.alternates):  # the other simulated seeds, faint
        label = f"simulated: other seeds ({len(c.alternates)})" if k == 0 else None
        ax.plot(xy[:, 0], xy[:, 1], color="0.55", lw=0.8, alpha=0.6, label=label, gid=f"seed{other_seed}")
    closest = f" (closest, seed {c.seed})" if c.alternates else ""
    ax.plot(sim.phys_pose[:, 0], sim.phys_pose[:, 1], color="tab:green", lw=4.0, alpha=0.45,
            solid_capstyle="round", label="simulated: true path" + closest)  # fmt: skip
    ax.plot(sim.pose_est[:, 0], sim.pose_est[:, 1], color="tab:olive", lw=1.2, ls=":",
            label="simulated: odometry")  # fmt: skip
    if log.truth is not None:
        ax.plot(log.truth[:, 0], log.truth[:, 1], color="tab:blue", lw=1.5, label="logged: ground truth")
    ax.plot(c.odom[:, 0], c.odom[:, 1], color="tab:red", lw=1.1, ls="--", label="logged: odometry")
    wps = np.asarray(c.course.waypoints, dtype=np.float64).reshape(-1, 2)
    ax.scatter(wps[:, 0], wps[:, 1], marker="*", s=180, color="gold", edgecolor="k", zorder=5,
               label=f"waypoint (goal within {f['goal_tolerance_m']:g} m)")  # fmt: skip
    ax.add_patch(CirclePatch(tuple(wps[-1]), f["goal_tolerance_m"], fill=False, ec="goldenrod", ls="--"))
    start = np.asarray(c.course.start_pose, dtype=np.float64)
    ax.scatter([start[0]], [start[1]], marker="o", s=50, color="k", zorder=5, label="start")
    log_color = "tab:blue" if log.truth is not None else "tab:red"
    for xy, color in ((c.sim_xy[-1], "tab:green"), (c.log_xy[-1], log_color)):
        ax.scatter([xy[0]], [xy[1]], marker="x", s=60, color=color, zorder=6)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    r = f["reached_goal"]
    recorded = f["recorded"]
    rec_plant = f", plant {recorded['plant']}" if recorded.get("plant", c.plant) != c.plant else ""
    ax.set_title(
        f"{c.course.name}{' + moving' if c.moving else ''} · {c.sensors} · seed {c.seed} · plant {c.plant}\n"
        f"log ({f['source']}{rec_plant}): {'reached' if r['log'] else 'did not reach'} the goal · "
        f"simulation: {'reached' if r['simulated'] else 'did not reach'} it ({r['simulated_end_reason']})"
    )
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    ax.grid(alpha=0.3)

    g = f["gap"]
    big = max(g["nearest_max_m"], g["time_aligned_max_m"])
    scale, unit = (1.0, "m") if big >= 0.05 else (1e3, "mm")
    near = f"max {g['nearest_max_m'] * scale:.3g} {unit}, mean {g['nearest_mean_m'] * scale:.3g} {unit}"
    aligned = f"max {g['time_aligned_max_m'] * scale:.3g} {unit}"
    ax_g.plot(c.log_t, c.gap_nearest * scale, color="tab:purple", lw=1.4, label=f"to nearest point: {near}")
    ax_g.plot(
        c.log_t, c.gap_time * scale, color="tab:gray", lw=1.1, ls="--", label=f"at same time: {aligned}"
    )
    ax_g.set_ylim(bottom=0.0, top=max(1.0 if unit == "mm" else 0.05, 1.15 * big * scale))
    ax_g.set_xlabel("time since the first /odom [s]")
    ax_g.set_ylabel(f"distance [{unit}]")
    ax_g.set_title(f"logged {f['logged_path'].replace('_', ' ')} vs simulated true path")
    ax_g.legend(fontsize=8, loc="upper left")
    ax_g.grid(alpha=0.3)

    e = f["odometry_error"]
    ax_e.plot(sim.t, c.sim_odom_error * 1e3, color="tab:olive", lw=3.0, alpha=0.5,
              label=f"simulated: final {e['simulated_final_m'] * 1e3:.1f} mm")  # fmt: skip
    if c.log_odom_error is not None and c.log_odom_error_t is not None:
        ax_e.plot(c.log_odom_error_t, c.log_odom_error * 1e3, color="tab:red", lw=1.1,
                  label=f"logged: final {e['logged_final_m'] * 1e3:.1f} mm")  # fmt: skip
        ax_e.set_title("odometry error (odometry vs true pose)")
    else:
        ax_e.set_title("odometry error (the log has no ground truth: simulated only)")
    ax_e.set_ylim(bottom=0.0)
    ax_e.set_xlabel("time [s]")
    ax_e.set_ylabel("position error [mm]")
    ax_e.legend(fontsize=8, loc="upper left")
    ax_e.grid(alpha=0.3)

    fig.savefig(path, dpi=110, format="png")


# ------------------------------------------------------------------------------------- CLI
