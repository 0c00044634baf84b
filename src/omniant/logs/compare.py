"""``omniant compare``: a logged run (simulated, emulated or the real robot) against its simulation.

The thesis' real-versus-simulated figure. The log gives ``/odom`` (required: the robot's own pose
estimate), ``/ground_truth`` (optional: the true pose, which simulated and emulated runs carry and the
real robot does not) and ``/cmd_vel`` (optional). The run metadata ``omniant.run``, when present,
names the course, sensor set, seed, plant and resolved configuration; otherwise (a rosbag of a ROS
robot, say) the user names the course and the rest defaults. The same course is then simulated with
that configuration (plus ``--config`` / ``--set`` overrides) and both are drawn and measured.

Times: every logged stamp (``header.stamp``, or the MCAP log time when all header stamps are zero)
is taken relative to the first ``/odom`` stamp, so a wall-clock log lines up with the simulation's
``t = 0``. The *logged path* is the ground truth when the log has it, else the odometry; the
*simulated path* is the simulated plant's true pose at the control cycles (and its final pose).
Figures (metres; see :func:`nearest_distances`, :func:`time_aligned_distances`, :func:`compare`):

- nearest gap: for each logged pose, the distance to the nearest point of the simulated polyline
  (one-sided, Hausdorff-style); its max and mean; ``hausdorff_m`` is the larger of both one-sided
  maxima (logged to simulated, simulated to logged);
- time-aligned gap: ``|p_log(t_i) - p_sim(t_i)|`` at each logged stamp ``t_i``, the simulated path
  linearly interpolated in time and held at its ends; its max and mean; ``final_distance_m`` between
  the two paths' last points;
- per path: final position, distance to the last waypoint, length, duration (last stamp);
- odometry error: ``|odom(t_i) - truth(t_i)|`` (logged: truth interpolated at the odometry stamps it
  spans; simulated: at the control cycles); final and max;
- reached goal: the final position of the logged path (ground truth if present, else odometry) lies
  within the course's ``goal_tolerance_m`` of its last waypoint; the same rule on the simulated path.

This is the edge of the system (files, a figure); the distances are small pure functions.

Over 400 lines because it is one command from log to report: reading the log, rebuilding the recorded
run's configuration, the distances, the figures' JSON that :func:`summary` prints from, and the
``compare`` parser and runner, whose defaults are the recorded values ``_setup`` falls back to. The
log, the distances and the result are in ``omniant.logs.comparison``, the figure's layout in
``omniant.logs.compare_plot``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from omniant.logs.comparison import (
    CompareError,
    Comparison,
    LoggedRun,
    _align_to_start,
    _path_figures,
    nearest_distances,
    read_log,
    time_aligned_distances,
)
from omniant.logs.recorded import recorded_config
from omniant.rosio.record import RUN_METADATA
from omniant.sim.course import Course
from omniant.trials.config import TrialConfig

__all__ = [
    "CompareError",
    "Comparison",
    "LoggedRun",
    "add_compare_parser",
    "compare",
    "nearest_distances",
    "plot_comparison",
    "read_log",
    "run_compare",
    "summary",
    "time_aligned_distances",
]


def _same_course(recorded: str, chosen: Course) -> bool:
    """Whether the recorded course id names the same course file as ``chosen``."""
    from omniant.core.errors import ConfigError
    from omniant.sim.course import load_course

    try:
        return Path(load_course(recorded).source).resolve() == Path(chosen.source).resolve()
    except ConfigError:
        return False


def _setup(
    log: LoggedRun,
    course: str | None,
    sensors: str | None,
    moving: bool | None,
    seed: int | None,
    plant: str | None,
    overrides: dict[str, dict[str, Any]] | None,
) -> tuple[Course, str, bool, int, str, TrialConfig, list[str]]:
    from omniant.sim.course import load_course
    from omniant.sim.plant import PLANT_PRESETS
    from omniant.trials.config import resolve_config

    run, where, warnings = log.run or {}, str(log.path), []
    recorded_course = run.get("course") if run.get("course") not in (None, "", "none") else None
    if course is None and recorded_course is None:
        raise CompareError(
            f"{where}: no {RUN_METADATA!r} metadata names the course; give --course (a shipped course or a"
            " course file)"
        )
    chosen = course if course is not None else str(recorded_course)
    crs = load_course(chosen)
    if (
        recorded_course is not None
        and course not in (None, recorded_course)
        and not _same_course(recorded_course, crs)
    ):
        warnings.append(f"warning: --course {course} differs from the recorded course {recorded_course}")
    sensors = sensors if sensors is not None else run.get("sensors", "fusion")
    moving = moving if moving is not None else run.get("moving", "false") == "true"
    try:
        seed = seed if seed is not None else int(run.get("seed", "0"))
    except ValueError:
        raise CompareError(f"{where}: the recorded seed {run['seed']!r} is not an integer") from None
    recorded_plant = run.get("plant")  # "robot" for the real robot: simulate the ideal plant then
    plant = plant if plant is not None else (recorded_plant if recorded_plant in PLANT_PRESETS else "ideal")
    if "config" in run:
        swap = plant if plant != recorded_plant else None
        config = recorded_config(
            run, where, overrides, error=CompareError, plant=swap, plant_overrides=crs.plant_overrides
        )
    else:
        config = resolve_config(crs, plant, overrides)
    return crs, sensors, moving, seed, plant, config, warnings


def compare(
    path: str | Path,
    *,
    course: str | None = None,
    sensors: str | None = None,
    moving: bool | None = None,
    seed: int | None = None,
    plant: str | None = None,
    overrides: dict[str, dict[str, Any]] | None = None,
    align_start: bool = False,
    seeds: int = 1,
) -> Comparison:
    """Compare the log at ``path`` with the simulation of its course (see the module docstring).

    ``None`` arguments default to the recorded run (``course`` is then required without metadata;
    sensors ``fusion``, not moving, seed 0, plant ``ideal`` and the course's resolved configuration).
    ``align_start`` moves the logged odometry rigidly so it starts at the course's start pose (for a
    robot whose odom frame starts at its own origin).

    ``seeds`` > 1 simulates seeds ``seed .. seed + seeds - 1`` and compares with the one closest to
    the log (smallest Hausdorff distance between true paths): an emulated or real run is one draw of
    the noise, not the simulation's draw, and where a course lets the robot pass an obstacle on either
    side a single seed may simply have chosen the other side. ``figures["seeds"]`` lists every seed's
    distance, the median and how many reached the goal."""
    from omniant.trials.runner import simulate

    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise CompareError(f"--seeds: expected a positive number of seeds, got {seeds!r}")
    log = read_log(path)
    crs, sensors, moving, seed, plant, config, warnings = _setup(
        log, course, sensors, moving, seed, plant, overrides
    )
    start = np.asarray(crs.start_pose, dtype=np.float64)
    odom = _align_to_start(log.odom, start) if align_start else log.odom
    logged_xy = log.truth[:, :2] if log.truth is not None else odom[:, :2]
    trials = []
    for k in range(seeds):
        trace = simulate(crs, config, moving=moving, seed=seed + k, sensors=sensors)
        xy = trace.pose_true[:, :2]
        distance = float(max(nearest_distances(logged_xy, xy).max(), nearest_distances(xy, logged_xy).max()))
        trials.append((distance, seed + k, trace))
    best = min(trials, key=lambda item: item[0])
    sim, seed = best[2], best[1]
    alternates = tuple((s_, tr.pose_true[:, :2]) for _, s_, tr in trials if s_ != seed)
    goal = np.asarray(crs.waypoints, dtype=np.float64).reshape(-1, 2)[-1]
    tol = float(crs.goal_tolerance_m)

    sim_t, sim_xy = sim.t, sim.pose_true[:, :2]
    if sim.end_time_s > sim_t[-1]:  # ended inside a period (collision, timeout): its final pose
        sim_t, sim_xy = np.append(sim_t, sim.end_time_s), np.vstack([sim_xy, sim.phys_pose[-1, :2]])
    truth_t, truth = log.truth_t, log.truth
    has_truth = truth is not None and truth_t is not None
    paths = {"logged_odometry": _path_figures(log.odom_t, odom[:, :2], goal)}
    log_t, log_xy = log.odom_t, odom[:, :2]
    err_t = err = None
    if truth is not None and truth_t is not None:
        log_t, log_xy = truth_t, truth[:, :2]
        paths["logged_ground_truth"] = _path_figures(truth_t, log_xy, goal)
        inside = (log.odom_t >= truth_t[0]) & (log.odom_t <= truth_t[-1])
        if np.any(inside):
            err_t = log.odom_t[inside]
            err = time_aligned_distances(err_t, odom[inside, :2], truth_t, log_xy)
    paths["simulated_true"] = {**_path_figures(sim_t, sim_xy, goal), "end_reason": sim.end_reason}
    paths["simulated_odometry"] = _path_figures(sim.t, sim.pose_est[:, :2], goal)
    gap_near = nearest_distances(log_xy, sim_xy)
    gap_back = nearest_distances(sim_xy, log_xy)
    gap_time = time_aligned_distances(log_t, log_xy, sim_t, sim_xy)
    sim_err = np.hypot(*(sim.pose_est[:, :2] - sim.pose_true[:, :2]).T)
    judged = "logged_ground_truth" if has_truth else "logged_odometry"
    run = log.run or {}
    figures: dict[str, Any] = {
        "log": str(log.path),
        "metadata": log.run is not None,
        "source": run.get("source", "simulated") if log.run is not None else "unknown",
        "course": crs.name,
        "course_source": crs.source,
        "sensors": sensors,
        "moving": moving,
        "seed": seed,
        "plant": plant,
        "recorded": {k: v for k, v in run.items() if k != "config"},
        "overrides": overrides or {},
        "align_start": align_start,
        "goal_xy_m": [float(goal[0]), float(goal[1])],
        "goal_tolerance_m": tol,
        "logged_path": "ground_truth" if has_truth else "odometry",
        "paths": paths,
        "gap": {
            "nearest_max_m": float(gap_near.max()),
            "nearest_mean_m": float(gap_near.mean()),
            "hausdorff_m": float(max(gap_near.max(), gap_back.max())),
            "time_aligned_max_m": float(gap_time.max()),
            "time_aligned_mean_m": float(gap_time.mean()),
            "final_distance_m": float(np.hypot(*(log_xy[-1] - sim_xy[-1]))),
        },
        "odometry_error": {
            "logged_final_m": float(err[-1]) if err is not None else None,
            "logged_max_m": float(err.max()) if err is not None else None,
            "simulated_final_m": float(sim_err[-1]),
            "simulated_max_m": float(sim_err.max()),
        },
        "reached_goal": {
            "log": paths[judged]["goal_distance_m"] <= tol,
            "log_judged_on": judged,
            "simulated": paths["simulated_true"]["goal_distance_m"] <= tol,
            "simulated_end_reason": sim.end_reason,
        },
    }
    if seeds > 1:
        figures["seeds"] = {
            "tried": [s_ for _, s_, _ in trials],
            "hausdorff_m": [d for d, _, _ in trials],
            "closest_seed": seed,
            "median_hausdorff_m": float(np.median([d for d, _, _ in trials])),
            "reached_goal": sum(tr.end_reason == "goal" for _, _, tr in trials),
        }
    return Comparison(
        log, crs, sensors, moving, seed, plant, config, sim, odom, log_t, log_xy, sim_t, sim_xy,
        gap_near, gap_time, err_t, err, sim_err, figures, tuple(warnings), alternates,
    )  # fmt: skip


def summary(c: Comparison) -> str:
    """The lines ``omniant compare`` prints."""
    f = c.figures
    g, e, r = f["gap"], f["odometry_error"], f["reached_goal"]
    lines = [
        f"compared {f['log']} ({f['source']} run, {'with' if c.log.truth is not None else 'no'} ground truth)"
        f" with a simulation of {f['course']}{' + moving' if c.moving else ''}: {c.sensors}, seed {c.seed},"
        f" plant {c.plant}",
        f"  {'path':20s} {'final (x, y) [m]':>18s} {'to goal [m]':>12s} {'length [m]':>11s}"
        f" {'duration [s]':>13s}",
    ]
    now = {"sensors": c.sensors, "moving": str(c.moving).lower(), "seed": str(c.seed), "plant": c.plant}
    changed = [f"{k} {f['recorded'][k]} -> {v}" for k, v in now.items() if f["recorded"].get(k, v) != v]
    if changed or f["overrides"]:
        sets = [f"{sec}.{k}={v}" for sec, fields in f["overrides"].items() for k, v in fields.items()]
        lines.insert(1, f"  not as recorded: {', '.join(changed + sets)}")
    for name, p in f["paths"].items():
        x, y = p["final_xy_m"]
        lines.append(
            f"  {name.replace('_', ' '):20s} {f'({x:+.3f}, {y:+.3f})':>18s} {p['goal_distance_m']:12.3f}"
            f" {p['length_m']:11.3f} {p['duration_s']:13.2f}"
        )
    lines.append(
        f"gap, logged {f['logged_path'].replace('_', ' ')} to simulated true path: nearest max "
        f"{g['nearest_max_m']:.4g} m, mean {g['nearest_mean_m']:.4g} m; Hausdorff {g['hausdorff_m']:.4g} m; "
        f"time-aligned max {g['time_aligned_max_m']:.4g} m, mean {g['time_aligned_mean_m']:.4g} m"
    )
    logged = (
        f"logged final {e['logged_final_m'] * 1e3:.1f} mm (max {e['logged_max_m'] * 1e3:.1f} mm)"
        if e["logged_final_m"] is not None
        else "logged unknown (no ground truth)"
    )
    lines.append(
        f"odometry error: {logged}, simulated final {e['simulated_final_m'] * 1e3:.1f} mm "
        f"(max {e['simulated_max_m'] * 1e3:.1f} mm)"
    )
    if "seeds" in f:
        k = f["seeds"]
        lines.append(
            f"seeds {k['tried'][0]}..{k['tried'][-1]} simulated: closest seed {k['closest_seed']} "
            f"(Hausdorff {min(k['hausdorff_m']):.4g} m), median {k['median_hausdorff_m']:.4g} m, "
            f"max {max(k['hausdorff_m']):.4g} m; {k['reached_goal']} of {len(k['tried'])} reached the goal"
        )
    gx, gy = f["goal_xy_m"]
    lines.append(
        f"goal ({gx:.3f}, {gy:.3f}) m within {f['goal_tolerance_m']:g} m: the log "
        f"{'reached' if r['log'] else 'did not reach'} it (judged on {r['log_judged_on'].replace('_', ' ')}),"
        f" the simulation {'reached' if r['simulated'] else 'did not reach'} it"
        f" (end: {r['simulated_end_reason']})"
    )
    return "\n".join(lines)


# ------------------------------------------------------------------------------------- figure


def plot_comparison(c: Comparison, path: Path) -> None:
    """Draw ``c`` as a PNG at ``path`` (``omniant.logs.compare_plot``, where the figure is laid out)."""
    from omniant.logs.compare_plot import draw_comparison

    draw_comparison(c, path)


def add_compare_parser(subparsers: Any) -> None:
    """Add the ``compare`` subcommand to an ``argparse`` subparsers object."""
    from omniant.core.sensors import SENSOR_SETS

    p = subparsers.add_parser(
        "compare",
        help="draw a logged run (simulated, emulated or the real robot) against the simulation of its course",
        description="Compare a logged run with the simulation of the same course: one figure (paths, gaps,"
        " odometry error) and the figures as JSON.",
        epilog="examples:\n  omniant run course1 --sensors lidar --record out/run.mcap\n"
        "  omniant compare out/run.mcap                  # writes out/run.compare.png and .json\n"
        "  omniant compare out/run.mcap --seed 1 --set avoidance.safety_margin_m=0.2\n"
        "  omniant compare robot.mcap --course course1 --sensors lidar --align-start\n"
        "  omniant compare launch.mcap --seeds 10   # the closest of 10 simulated seeds",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("log", type=Path, metavar="LOG.mcap", help="an MCAP log with /odom (and /ground_truth)")
    p.add_argument("--course", default=None, help="course name or YAML file (default: the recorded one)")
    p.add_argument("--sensors", choices=SENSOR_SETS, default=None, help="default: recorded, else fusion")
    p.add_argument(
        "--moving", action=argparse.BooleanOptionalAction, default=None, help="default: recorded, else off"
    )
    p.add_argument("--seed", type=int, default=None, help="simulation seed (default: recorded, else 0)")
    p.add_argument(
        "--seeds",
        type=int,
        default=1,
        metavar="K",
        help="simulate seeds SEED..SEED+K-1 and compare with the closest (default 1: the seed alone)",
    )
    p.add_argument(
        "--plant", choices=("ideal", "prototype"), default=None, help="default: recorded, else ideal"
    )
    p.add_argument(
        "--align-start",
        action="store_true",
        help="move the logged odometry rigidly to start at the course's start pose (ROS odom frame)",
    )
    p.add_argument("--out", type=Path, default=None, metavar="FIG.png", help="default: LOG.compare.png")
    p.add_argument(
        "--config", type=Path, default=None, metavar="FILE.yaml", help="parameter file; --set wins"
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="override a simulation parameter, e.g. avoidance.safety_margin_m=0.2 (repeatable)",
    )


def run_compare(args: argparse.Namespace) -> int:
    """Run ``omniant compare``: print the figures, write the PNG and the JSON; 0 when done."""
    from omniant.trials.config import load_config_file, merge_overrides, parse_set_options

    from_file = load_config_file(args.config) if args.config is not None else {}
    overrides = merge_overrides(from_file, parse_set_options(args.overrides))
    c = compare(
        args.log,
        course=args.course,
        sensors=args.sensors,
        moving=args.moving,
        seed=args.seed,
        plant=args.plant,
        overrides=overrides or None,
        align_start=args.align_start,
        seeds=args.seeds,
    )
    log = Path(args.log)
    out = Path(args.out) if args.out is not None else log.with_name(f"{log.stem}.compare.png")
    json_path = out.with_suffix(".json")
    for w in c.warnings:
        print(w)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        plot_comparison(c, out)
        json_path.write_text(json.dumps(c.figures, indent=2) + "\n")
    except OSError as exc:
        raise CompareError(f"{out}: cannot write the figure or its JSON ({exc.strerror or exc})") from None
    print(summary(c))
    print(f"wrote {out} and {json_path}")
    return 0
