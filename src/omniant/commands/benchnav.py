"""``omniant bench-nav``: the navigation benchmark on generated cluttered worlds and crowd scenes
(docs/avoidance.md, "Navigation benchmark").

Each run is one ``simulate`` of a navigation preset (``navigation.planner``: ``thesis``, ``reactive``,
``omniant``; docs/navigation.md) on one of ``cluttered_worlds(--worlds, WORLD_SEED)`` (BARN-style,
start (0, 0), goal 10 m ahead, static obstacles) or, with ``--scenes crowds``, of
``crowd_scenes(--worlds, WORLD_SEED)`` (walkers crossing and approaching the path), for one seed of
the simulation's noise, ``loop.timeout_s`` = ``--timeout``. ``--planner straight`` is the baseline
with no avoidance: the thesis controller blind to every obstacle, driving straight at the goal.
``--goal-changes [MAX]`` (cluttered worlds) redirects each run 1 to MAX times (default 3) at seeded
random times to seeded random goals (``goal_changes``: the same for every planner), as ``omniant
send-waypoint`` redirects a running robot; the run is judged on its last goal.
Runs go to worker processes as ``omniant trials``' do; results do not depend on how many.

Wiring into ``omniant.cli`` (one line each): ``add_bench_nav_parser(sub)`` in ``_parser`` and
``if args.command == "bench-nav": return run_bench_nav(args)`` in ``_dispatch``. Exit codes: 0 the
benchmark ran to the end (failed runs are results); 1 it stopped (a worker died), nothing written;
2 bad input, before any run.

Over 400 lines because it is one command from options to files: the options and their checks, the
runs (cluttered worlds, crowd scenes, goal changes, the straight baseline), the collision classes
and the summary, tested together in ``tests/test_bench_nav.py``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omniant.core.errors import OmniantError
from omniant.core.sensors import SENSOR_SETS
from omniant.navigation.params import PLANNERS
from omniant.sim.course import Course

if TYPE_CHECKING:
    from omniant.trials.redirect import GoalChange

__all__ = [
    "DEFAULT_PLANNERS",
    "add_bench_nav_parser",
    "failed_runs",
    "goal_changes",
    "run_bench_nav",
    "summary_rows",
    "summary_table",
]

WORLD_SEED = 0
"""The seed of ``cluttered_worlds``: world ``i`` is the same world in every benchmark."""
MAX_WORLDS = 10_000
MAX_SEEDS = 10_000
DEFAULT_PLANNERS: tuple[str, ...] = ("thesis", "omniant")
"""The presets compared when no ``--planner`` is given: the thesis' method and the new stack."""
BASELINE = "straight"
"""``--planner straight``: no avoidance (a baseline, not a navigation preset)."""
SCENES = ("cluttered", "crowds")
WALKERS = ("replay", "reactive")
"""How crowd scenes' walkers move (``--walkers``): a replay, or reacting to the robot."""
RUN_KEYS = ("world", "seed", "planner", "end_reason", "success", "time_s", "path_length_m",
            "min_distance_m", "collided", "collision")  # fmt: skip
"""The keys of each run in ``results.json``."""
GOAL_CHANGE_KEYS = ("goal_changes", "goal_changes_given", "goal", "goal_error_m")
"""The keys a run has besides ``RUN_KEYS`` with ``--goal-changes``."""
MAX_GOAL_CHANGES = 10
GOAL_CHANGE_STREAM = 1
"""Leads the goal changes' seed (``goal_changes``), so that they are a stream of their own."""
COLLISION_KINDS = ("towards", "unseen", "walked_into")
"""How a collision with a walker happened (``collision_kind``)."""

EXAMPLES = """\
examples:
  omniant bench-nav                                   (36 worlds, presets thesis and omniant)
  omniant bench-nav --worlds 12 --jobs 2 --out out/bench12
  omniant bench-nav --planner omniant --set robot.body_radius_m=0.25 --seeds 3
  omniant bench-nav --planner thesis --planner reactive --planner omniant
  omniant bench-nav --goal-changes --planner straight --planner omniant   (1-3 new goals per run)
"""


def add_bench_nav_parser(subparsers: Any) -> None:
    """Add the ``bench-nav`` command to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "bench-nav",
        help="run the navigation benchmark on generated cluttered worlds and write results.json, summary.md",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--worlds", type=int, default=36, help="worlds cluttered-0000.. (default: 36)")
    p.add_argument("--seeds", type=int, default=1, help="seeds 0..K-1 per world and preset (default: 1)")
    p.add_argument("--sensors", choices=SENSOR_SETS, default="lidar", help="sensor set (default: lidar)")
    p.add_argument("--plant", choices=("ideal", "prototype"), default="ideal", help="plant (default: ideal)")
    p.add_argument(
        "--planner",
        dest="planners",
        action="append",
        choices=(*PLANNERS, BASELINE),
        default=None,
        help="navigation preset to run (repeatable; default: thesis and omniant); it wins over a "
        "--set navigation.planner; 'straight' is the baseline with no avoidance",
    )
    p.add_argument(
        "--scenes",
        choices=SCENES,
        default="cluttered",
        help="cluttered: BARN-style static worlds; crowds: walkers crossing and approaching the path "
        "(needs the crowds extra) (default: cluttered)",
    )
    p.add_argument(
        "--walker-speed",
        type=float,
        nargs=2,
        default=(0.3, 1.4),
        metavar=("MIN", "MAX"),
        help="walkers' speeds in crowd scenes, m/s (default: 0.3 1.4)",
    )
    p.add_argument(
        "--walkers",
        choices=WALKERS,
        default="replay",
        help="crowd scenes: replay (walkers do not react to the robot, as recorded pedestrians) or "
        "reactive (they avoid it too: ORCA with the robot as one more agent) (default: replay)",
    )
    p.add_argument(
        "--goal-changes",
        type=int,
        nargs="?",
        const=3,
        default=0,
        metavar="MAX",
        help="cluttered worlds: give each run 1 to MAX new goals (default MAX: 3) at seeded random times, "
        "the first at 5-25 %% of the timeout, then after 2-10 %% each; the run is judged on the last goal",
    )
    p.add_argument(
        "--timeout", type=float, default=100.0, metavar="S", help="end a run after S s (default: 100)"
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="override a parameter of every preset, e.g. robot.body_radius_m=0.25 (repeatable)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="worker processes (default: one per core); results do not depend on it",
    )
    p.add_argument(
        "--out", type=Path, default=Path("out/bench-nav"), help="output folder (default: out/bench-nav)"
    )


@dataclass(frozen=True, slots=True)
class Job:
    """One run: preset ``planner`` on ``course`` for ``seed``."""

    course: Course
    seed: int
    planner: str
    overrides: Mapping[str, Mapping[str, Any]]
    sensors: str
    plant: str
    moving: bool = False
    changes: tuple[GoalChange, ...] = ()
    """The run's goal changes (``--goal-changes``), in time order."""


def goal_changes(
    course: Course, world_index: int, seed: int, timeout_s: float, max_changes: int = 3
) -> list[GoalChange]:
    """The goal changes of the runs on world ``world_index`` (``course``) for noise ``seed``, the
    same for every planner: 1 to ``max_changes`` of them, the first at 5-25 % of ``timeout_s``, each
    next 2-10 % of it later (so the last goal comes by 45 % of the timeout with 3 changes), to goals
    drawn by ``random_goal_changes`` (half near or inside a static obstacle, the others anywhere in
    the arena widened by 0.2 m, some beyond its walls). Drawn from
    ``default_rng([GOAL_CHANGE_STREAM, WORLD_SEED, world_index, seed])``."""
    import numpy as np

    from omniant.trials.redirect import random_goal_changes

    rng = np.random.default_rng([GOAL_CHANGE_STREAM, WORLD_SEED, world_index, seed])
    n = int(rng.integers(1, max_changes + 1))
    t0 = float(rng.uniform(0.05, 0.25)) * timeout_s
    gaps = (0.02 * timeout_s, 0.1 * timeout_s)
    return random_goal_changes(course, rng, t0_s=t0, n_changes=n, gap_s=gaps)


def _run_job(job: Job) -> dict[str, Any]:
    """One run (a ``TrialRun``, given ``job.changes`` on the way); the run's row
    of ``results.json``."""
    import numpy as np

    from omniant.trials.config import resolve_config
    from omniant.trials.metrics import compute_metrics
    from omniant.trials.redirect import apply_goal_changes
    from omniant.trials.runner import TrialRun

    config = resolve_config(job.course, job.plant, job.overrides)
    drive = _blind if job.planner == BASELINE else None
    goal = np.asarray(job.course.waypoints, dtype=np.float64)[-1]
    run = TrialRun(job.course, config, moving=job.moving, seed=job.seed, sensors=job.sensors, drive=drive)
    if job.changes:
        given = apply_goal_changes(run, job.changes)
        goal = job.changes[-1].waypoints[-1]
    trace = run.run()
    m = compute_metrics(trace, config.robot.body_radius_m, goal)
    collision = _collision_kind(job, config, trace, run.world) if m["collided"] else None
    row = {"world": job.course.name, "seed": job.seed, "planner": job.planner, **m, "collision": collision}
    out = {k: row[k] for k in RUN_KEYS}
    if job.changes:
        out["goal_changes"] = [{"t_s": c.t_s, "waypoints": c.waypoints.tolist()} for c in job.changes]
        out["goal_changes_given"] = given
        out["goal"] = goal.tolist()
        out["goal_error_m"] = m["goal_error_m"]
    return out


class _Blind:
    """The baseline: a controller that gets no sensor data, so no obstacle (``--planner straight``)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def step(self, counts: Any, scan: Any = None, cloud: Any = None) -> Any:
        return self.inner.step(counts, None, None)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def _blind(build: Any, period_s: float) -> _Blind:
    return _Blind(build())


def _collision_kind(job: Job, config: Any, trace: Any, world: Any) -> str:
    """How the run's collision happened: ``static`` (an obstacle that does not move), or with the
    walker nearest the robot then: ``towards`` (the robot's commanded velocity had a component
    towards the walker's centre), ``unseen`` (else: it moved into a direction outside every active
    sensor's field of view) or ``walked_into`` (it was still or moving away, and the walker came).
    ``world`` is the run's (its walkers where they went, if they reacted to the robot)."""
    import math

    from omniant.trials.config import control_config

    t = float(trace.end_time_s)
    x, y, th = (float(v) for v in trace.phys_pose[-1])
    if world.distance_static([[x, y]])[0] <= float(trace.phys_distance[-1]) + 1e-9:
        return "static"
    alive = [m for m in world.moving if m.alive(t)]
    if not alive:
        return "static"
    nearest = min(alive, key=lambda m: math.dist((x, y), m.motion.position(t)))
    cx, cy = (float(v) for v in nearest.motion.position(t))
    vx, vy = (float(v) for v in trace.cmd_velocity[-1])  # robot frame
    speed = math.hypot(vx, vy)
    wx, wy = math.cos(th) * vx - math.sin(th) * vy, math.sin(th) * vx + math.cos(th) * vy
    if speed > 1e-3 and wx * (cx - x) + wy * (cy - y) > 0.0:
        return "towards"
    if speed > 1e-3:
        bearing = math.atan2(vy, vx)
        fovs = control_config(config).layout.fovs(job.sensors)
        seen = any(
            abs((bearing - f.yaw + math.pi) % (2 * math.pi) - math.pi) <= f.half_angle_rad for f in fovs
        )
        if not seen:
            return "unseen"
    return "walked_into"


def summary_rows(runs: Sequence[Mapping[str, Any]], planners: Sequence[str]) -> list[dict[str, Any]]:
    """One row per preset: counts, success rate with its 95 % Wilson interval, and the medians of
    the time to goal and the path length over the successful runs (None when none succeeded)."""
    from omniant.trials.stats import wilson

    out = []
    for name in planners:
        mine = [r for r in runs if r["planner"] == name]
        ok = [r for r in mine if r["success"]]
        low, high = wilson(len(ok), len(mine)) if mine else (0.0, 1.0)
        out.append(
            {
                "planner": name,
                "runs": len(mine),
                "successes": len(ok),
                "success_rate": len(ok) / len(mine) if mine else 0.0,
                "success_ci95": [low, high],
                "collisions": sum(bool(r["collided"]) for r in mine),
                "collisions_by_kind": {
                    k: sum(r.get("collision") == k for r in mine) for k in (*COLLISION_KINDS, "static")
                },
                "timeouts": sum(r["end_reason"] == "timeout" for r in mine),
                "stalls": sum(r["end_reason"] == "stalled" for r in mine),
                "gave_up": sum(r["end_reason"] == "goal_unreachable" for r in mine),
                "median_time_s": statistics.median(r["time_s"] for r in ok) if ok else None,
                "median_path_length_m": statistics.median(r["path_length_m"] for r in ok) if ok else None,
            }
        )
    return out


def summary_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The summary rows as a Markdown table."""

    def median(v: float | None, unit: str) -> str:
        return "–" if v is None else f"{v:.1f} {unit}" if unit == "s" else f"{v:.2f} {unit}"

    lines = [
        "| planner | runs | success | 95 % CI (Wilson) | collisions "
        "| towards · unseen · walked into · static "
        "| timeouts | stalls | gave up | median time to goal | median path length |",
        "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    for r in rows:
        low, high = r["success_ci95"]
        lines.append(
            f"| {r['planner']} | {r['runs']} | {100 * r['success_rate']:.1f} % ({r['successes']}) "
            f"| {100 * low:.1f}–{100 * high:.1f} % | {r['collisions']} "
            f"| {' · '.join(str(v) for v in r['collisions_by_kind'].values())} "
            f"| {r['timeouts']} | {r['stalls']} "
            f"| {r['gave_up']} | {median(r['median_time_s'], 's')} "
            f"| {median(r['median_path_length_m'], 'm')} |"
        )
    return "\n".join(lines) + "\n"


def failed_runs(runs: Sequence[Mapping[str, Any]]) -> str:
    """The runs that did not succeed, as a Markdown table in the runs' order (what to replay first);
    an empty string when every run succeeded."""
    bad = [r for r in runs if not r["success"]]
    if not bad:
        return ""
    lines = [
        "## Runs that failed",
        "",
        "| planner | world | seed | end | collision | at |",
        "|---|---|--:|---|---|--:|",
        *(
            f"| {r['planner']} | {r['world']} | {r['seed']} | {r['end_reason']} | {r['collision'] or '–'} "
            f"| {r['time_s']:.1f} s |"
            for r in bad
        ),
    ]
    return "\n".join(lines) + "\n"


def _check_args(args: argparse.Namespace) -> int:
    if not 1 <= args.worlds <= MAX_WORLDS:
        raise OmniantError(f"--worlds: expected 1 to {MAX_WORLDS} worlds, got {args.worlds}")
    if not 1 <= args.seeds <= MAX_SEEDS:
        raise OmniantError(f"--seeds: expected 1 to {MAX_SEEDS} seeds per world, got {args.seeds}")
    if not (math.isfinite(args.timeout) and 0.1 <= args.timeout <= 3600.0):
        raise OmniantError(f"--timeout: expected 0.1 to 3600 s, got {args.timeout}")
    lo, hi = args.walker_speed
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi <= 3.0):
        raise OmniantError(f"--walker-speed: expected 0 < MIN <= MAX <= 3 m/s, got {lo:g} {hi:g}")
    if not 0 <= args.goal_changes <= MAX_GOAL_CHANGES:
        raise OmniantError(
            f"--goal-changes: expected 0 (none) to {MAX_GOAL_CHANGES} changes, got {args.goal_changes}"
        )
    if args.walkers != "replay" and args.scenes != "crowds":
        raise OmniantError(
            f"--walkers {args.walkers}: for --scenes crowds only (the cluttered worlds have no walkers)"
        )
    if args.goal_changes and args.scenes == "crowds":
        raise OmniantError(
            "--goal-changes: for the cluttered worlds only (crowd scenes have no static obstacles to put "
            "goals near, and their walkers are timed to the straight path)"
        )
    from omniant.trials.matrix import default_jobs

    jobs = default_jobs() if args.jobs is None else args.jobs
    if jobs < 1:
        raise OmniantError(f"--jobs: expected at least 1, got {jobs}")
    return int(jobs)


def run_bench_nav(args: argparse.Namespace) -> int:
    """Run ``omniant bench-nav`` (parsed by :func:`add_bench_nav_parser`); returns the exit code."""
    from concurrent.futures.process import BrokenProcessPool

    from omniant import __version__
    from omniant.core.config import to_dict
    from omniant.core.files import check_output_dir, staged_outputs, strict_json
    from omniant.robot.params import RobotParams
    from omniant.sim.worlds import cluttered_worlds
    from omniant.trials.config import merge_overrides, parse_set_options, resolve_config
    from omniant.trials.matrix import in_workers

    # every input is checked before any output is opened or any run starts
    jobs = _check_args(args)
    user = parse_set_options(args.overrides)
    timeout = {"loop": {"timeout_s": float(args.timeout)}}
    planners = tuple(dict.fromkeys(args.planners or DEFAULT_PLANNERS))
    preset = {c: "thesis" if c == BASELINE else c for c in planners}
    layers = {c: merge_overrides(user, timeout, {"navigation": {"planner": preset[c]}}) for c in planners}
    moving = args.scenes == "crowds"
    if moving:
        from omniant.sim.crowds import CrowdParams, crowd_scenes

        lo, hi = args.walker_speed
        crowd = CrowdParams(min_speed_mps=lo, max_speed_mps=hi, reactive=args.walkers == "reactive")
        worlds = crowd_scenes(args.worlds, WORLD_SEED, crowd)
    else:  # worlds with a path for the robot that runs them (--set robot.body_radius_m)
        worlds = cluttered_worlds(args.worlds, WORLD_SEED)
        radius = resolve_config(worlds[0], args.plant, layers[planners[0]]).robot.body_radius_m
        if radius != worlds[0].robot.body_radius_m:
            worlds = cluttered_worlds(args.worlds, WORLD_SEED, body_radius_m=radius)
    configs = {c: resolve_config(worlds[0], args.plant, layers[c]) for c in planners}
    check_output_dir(args.out, "--out")

    n_changes, timeout_s = int(args.goal_changes), float(args.timeout)
    changes = {
        (i, seed): tuple(goal_changes(world, i, seed, timeout_s, n_changes)) if n_changes else ()
        for i, world in enumerate(worlds)
        for seed in range(args.seeds)
    }
    work = [
        Job(world, seed, c, layers[c], args.sensors, args.plant, moving, changes[i, seed])
        for i, world in enumerate(worlds)
        for seed in range(args.seeds)
        for c in planners
    ]
    total, t0 = len(work), time.perf_counter()
    rows: list[dict[str, Any] | None] = [None] * total
    try:
        for done, (i, row) in enumerate(in_workers(_run_job, work, jobs), start=1):
            rows[i] = row
            verdict = "ok" if row["success"] else f"FAIL ({row['end_reason']})"
            if n_changes:
                verdict += f" ({row['goal_changes_given']}/{len(row['goal_changes'])} goal changes)"
            print(
                f"[{done:>{len(str(total))}}/{total}] {row['world']} seed {row['seed']} {row['planner']}: "
                f"{verdict} at {row['time_s']:.1f} s  ({time.perf_counter() - t0:.1f} s)",
                file=sys.stderr,
                flush=True,
            )
    except BrokenProcessPool as e:
        print(f"omniant bench-nav: stopped: a worker process died ({e}); nothing written", file=sys.stderr)
        return 1
    runs = [r for r in rows if r is not None]
    summary = summary_rows(runs, planners)
    table = summary_table(summary)
    r = worlds[0].robot.body_radius_m if worlds else RobotParams().body_radius_m
    for_robot = "" if r == RobotParams().body_radius_m else f", body_radius_m={r:g}"
    what = (
        f"{args.worlds} crowd scenes (crowd_scenes(n, seed={WORLD_SEED}), walkers "
        f"{args.walker_speed[0]:g}-{args.walker_speed[1]:g} m/s"
        + (", reacting to the robot)" if args.walkers == "reactive" else ")")
        if moving
        else f"{args.worlds} worlds (cluttered_worlds(n, seed={WORLD_SEED}{for_robot}))"
    )
    redirected = (
        f", 1-{n_changes} goal changes per run (the first at 5-25 % of the timeout, then every 2-10 %; "
        "judged on the last goal)"
        if n_changes
        else ""
    )
    settings = (
        f"{what} x {args.seeds} seeds, "
        f"sensors {args.sensors}, plant {args.plant}, timeout {args.timeout:g} s{redirected}"
        + (f", --set {' '.join(args.overrides)}" if args.overrides else "")
    )
    document = {
        "omniant_version": __version__,
        "benchmark": "bench-nav",
        "scenes": args.scenes,
        "worlds": args.worlds,
        "world_seed": WORLD_SEED,
        "walker_speed_mps": list(args.walker_speed) if moving else None,
        "walkers": args.walkers if moving else None,
        "goal_changes": n_changes or None,
        "seeds": args.seeds,
        "sensors": args.sensors,
        "plant": args.plant,
        "timeout_s": float(args.timeout),
        "set": list(args.overrides),
        "planners": {c: {"overrides": layers[c], "config": to_dict(configs[c])} for c in planners},
        "summary": summary,
        "runs": runs,
    }
    failed = failed_runs(runs)
    text = f"# Navigation benchmark (omniant bench-nav)\n\n{settings}.\n\n{table}"
    text += f"\n{failed}" if failed else ""
    try:
        with staged_outputs(args.out) as stage:
            (stage / "results.json").write_text(strict_json(document), encoding="utf-8")
            (stage / "summary.md").write_text(text, encoding="utf-8")
    except OSError as e:
        raise OmniantError(f"{args.out}: cannot write the outputs: {e.strerror or e}") from None
    print(f"{settings}; {total} runs in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    print(table, end="")
    print(f"wrote {args.out / 'results.json'} and {args.out / 'summary.md'}")
    return 0  # the benchmark ran: a failed run is a result, not an error
