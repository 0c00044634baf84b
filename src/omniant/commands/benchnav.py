"""``omniant bench-nav``: the navigation benchmark on generated cluttered worlds (docs/avoidance.md,
"Navigation benchmark").

Each run is one ``simulate`` of a navigation preset (``navigation.planner``: ``thesis``, ``reactive``,
``omniant``; docs/navigation.md) on one of ``cluttered_worlds(--worlds, WORLD_SEED)`` (BARN-style,
start (0, 0), goal 10 m ahead) for one seed of the simulation's noise, static obstacles,
``loop.timeout_s`` = ``--timeout``. Runs go to worker processes as ``omniant trials``' do; results do
not depend on how many.

Wiring into ``omniant.cli`` (one line each): ``add_bench_nav_parser(sub)`` in ``_parser`` and
``if args.command == "bench-nav": return run_bench_nav(args)`` in ``_dispatch``. Exit codes: 0 the
benchmark ran to the end (failed runs are results); 1 it stopped (a worker died), nothing written;
2 bad input, before any run.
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
from typing import Any

from omniant.core.errors import OmniantError
from omniant.core.sensors import SENSOR_SETS
from omniant.navigation.params import PLANNERS
from omniant.sim.course import Course

__all__ = ["DEFAULT_PLANNERS", "add_bench_nav_parser", "run_bench_nav", "summary_rows", "summary_table"]

WORLD_SEED = 0
"""The seed of ``cluttered_worlds``: world ``i`` is the same world in every benchmark."""
MAX_WORLDS = 10_000
MAX_SEEDS = 10_000
DEFAULT_PLANNERS: tuple[str, ...] = ("thesis", "omniant")
"""The presets compared when no ``--planner`` is given: the thesis' method and the new stack."""
RUN_KEYS = ("world", "seed", "planner", "end_reason", "success", "time_s", "path_length_m",
            "min_distance_m", "collided")  # fmt: skip
"""The keys of each run in ``results.json``."""

EXAMPLES = """\
examples:
  omniant bench-nav                                   (36 worlds, presets thesis and omniant)
  omniant bench-nav --worlds 12 --jobs 2 --out out/bench12
  omniant bench-nav --planner omniant --set robot.body_radius_m=0.25 --seeds 3
  omniant bench-nav --planner thesis --planner reactive --planner omniant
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
        choices=PLANNERS,
        default=None,
        help="navigation preset to run (repeatable; default: thesis and omniant); it wins over a "
        "--set navigation.planner",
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


def _run_job(job: Job) -> dict[str, Any]:
    """One ``simulate``; the run's row of ``results.json``."""
    import numpy as np

    from omniant.trials.config import resolve_config
    from omniant.trials.metrics import compute_metrics
    from omniant.trials.runner import simulate

    config = resolve_config(job.course, job.plant, job.overrides)
    trace = simulate(job.course, config, moving=False, seed=job.seed, sensors=job.sensors)
    goal = np.asarray(job.course.waypoints, dtype=np.float64)[-1]
    m = compute_metrics(trace, config.robot.body_radius_m, goal)
    row = {"world": job.course.name, "seed": job.seed, "planner": job.planner, **m}
    return {k: row[k] for k in RUN_KEYS}


def _wilson(successes: int, runs: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate."""
    from scipy.stats import binomtest

    ci = binomtest(successes, runs).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def summary_rows(runs: Sequence[Mapping[str, Any]], planners: Sequence[str]) -> list[dict[str, Any]]:
    """One row per preset: counts, success rate with its 95 % Wilson interval, and the medians of
    the time to goal and the path length over the successful runs (None when none succeeded)."""
    out = []
    for name in planners:
        mine = [r for r in runs if r["planner"] == name]
        ok = [r for r in mine if r["success"]]
        low, high = _wilson(len(ok), len(mine)) if mine else (0.0, 1.0)
        out.append(
            {
                "planner": name,
                "runs": len(mine),
                "successes": len(ok),
                "success_rate": len(ok) / len(mine) if mine else 0.0,
                "success_ci95": [low, high],
                "collisions": sum(bool(r["collided"]) for r in mine),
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
        "| planner | runs | success | 95 % CI (Wilson) | collisions | timeouts | stalls | gave up "
        "| median time to goal | median path length |",
        "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    for r in rows:
        low, high = r["success_ci95"]
        lines.append(
            f"| {r['planner']} | {r['runs']} | {100 * r['success_rate']:.1f} % ({r['successes']}) "
            f"| {100 * low:.1f}–{100 * high:.1f} % | {r['collisions']} | {r['timeouts']} | {r['stalls']} "
            f"| {r['gave_up']} | {median(r['median_time_s'], 's')} "
            f"| {median(r['median_path_length_m'], 'm')} |"
        )
    return "\n".join(lines) + "\n"


def _check_args(args: argparse.Namespace) -> int:
    if not 1 <= args.worlds <= MAX_WORLDS:
        raise OmniantError(f"--worlds: expected 1 to {MAX_WORLDS} worlds, got {args.worlds}")
    if not 1 <= args.seeds <= MAX_SEEDS:
        raise OmniantError(f"--seeds: expected 1 to {MAX_SEEDS} seeds per world, got {args.seeds}")
    if not (math.isfinite(args.timeout) and 0.1 <= args.timeout <= 3600.0):
        raise OmniantError(f"--timeout: expected 0.1 to 3600 s, got {args.timeout}")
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
    from omniant.sim.worlds import cluttered_worlds
    from omniant.trials.config import merge_overrides, parse_set_options, resolve_config
    from omniant.trials.matrix import in_workers

    # every input is checked before any output is opened or any run starts
    jobs = _check_args(args)
    user = parse_set_options(args.overrides)
    timeout = {"loop": {"timeout_s": float(args.timeout)}}
    planners = tuple(dict.fromkeys(args.planners or DEFAULT_PLANNERS))
    layers = {c: merge_overrides(user, timeout, {"navigation": {"planner": c}}) for c in planners}
    worlds = cluttered_worlds(args.worlds, WORLD_SEED)
    configs = {c: resolve_config(worlds[0], args.plant, layers[c]) for c in planners}
    check_output_dir(args.out, "--out")

    work = [
        Job(world, seed, c, layers[c], args.sensors, args.plant)
        for world in worlds
        for seed in range(args.seeds)
        for c in planners
    ]
    total, t0 = len(work), time.perf_counter()
    rows: list[dict[str, Any] | None] = [None] * total
    try:
        for done, (i, row) in enumerate(in_workers(_run_job, work, jobs), start=1):
            rows[i] = row
            verdict = "ok" if row["success"] else f"FAIL ({row['end_reason']})"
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
    settings = (
        f"{args.worlds} worlds (cluttered_worlds(n, seed={WORLD_SEED})) x {args.seeds} seeds, "
        f"sensors {args.sensors}, plant {args.plant}, timeout {args.timeout:g} s"
        + (f", --set {' '.join(args.overrides)}" if args.overrides else "")
    )
    document = {
        "omniant_version": __version__,
        "benchmark": "bench-nav",
        "worlds": args.worlds,
        "world_seed": WORLD_SEED,
        "seeds": args.seeds,
        "sensors": args.sensors,
        "plant": args.plant,
        "timeout_s": float(args.timeout),
        "set": list(args.overrides),
        "planners": {c: {"overrides": layers[c], "config": to_dict(configs[c])} for c in planners},
        "summary": summary,
        "runs": runs,
    }
    text = f"# Navigation benchmark (omniant bench-nav)\n\n{settings}.\n\n{table}"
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
