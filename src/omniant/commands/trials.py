"""``omniant trials``: the thesis' trial matrix, a preset campaign (docs/trials.md).

The matrix (courses 1 and 2, or ``--course FILE...``, × static and static+moving × the sensor sets ×
one plant × seeds ``0..K-1``, the ``thesis`` preset: ``trials.matrix.thesis_spec``) runs through the
campaign engine (``trials.campaign``): every trial stored in ``DIR/campaign.sqlite`` as it
finishes, the same command again resumes, and the exports are the campaign's (``results.csv``,
``results.json``, ``summary.md``, ``report.html``). ``--set``, ``--config`` and ``--planner`` go on top
of the thesis pin.

Wiring into ``omniant.cli``: ``add_trials_parser(sub)`` in ``_parser`` and ``run_trials_command`` in
``_dispatch``. Exit codes: 0 the experiment ran to the end, whatever its trials did; 1 it stopped (a
worker died): the stored trials stay and the same command goes on; 2 bad input, before anything is
written; 130 interrupted.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["add_trials_parser", "run_trials_command"]

EXAMPLES = """\
examples:
  omniant trials --seeds 5 --out out/matrix                 (every cell, seeds 0..4, prototype plant)
  omniant trials --sensors lidar --seeds 20 --jobs 2 --out out/lidar   (again: resumes)
  omniant trials --course my_course.yaml --set loop.timeout_s=60 --seeds 10 --out out/mine
  omniant trials --planner omniant --no-figures --no-twin --seeds 100 --out out/omniant
"""


def add_trials_parser(subparsers: Any) -> None:
    """Add the ``trials`` command to an ``argparse`` subparsers object."""
    from omniant.commands.params import add_parameter_args
    from omniant.core.sensors import SENSOR_SETS
    from omniant.sim.plant import PLANT_PRESETS
    from omniant.trials.executors import EXECUTORS

    p = subparsers.add_parser(
        "trials",
        help="run the thesis' trial matrix as a campaign (resumable) and write results, a summary and "
        "report.html",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--seeds", type=int, default=1, help="seeds 0..K-1 per cell (default: 1)")
    p.add_argument(
        "--out", type=Path, default=Path("out/trials"), help="the campaign's folder (default: out/trials)"
    )
    p.add_argument(
        "--course",
        nargs="+",
        default=None,
        metavar="FILE",
        help="the courses (shipped names or course files; default: course1 course2)",
    )
    p.add_argument(
        "--sensors",
        nargs="+",
        choices=SENSOR_SETS,
        default=list(SENSOR_SETS),
        help=f"sensor sets (default: all: {' '.join(SENSOR_SETS)})",
    )
    p.add_argument(
        "--plant", choices=tuple(PLANT_PRESETS), default="prototype", help="plant (default: prototype)"
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="worker processes (default: one per core); rows do not depend on it",
    )
    p.add_argument(
        "--executor",
        default="local",
        help=f"where the trials run: {'; '.join(f'{k}: {v}' for k, v in EXECUTORS.items())} (default: local)",
    )
    p.add_argument("--no-figures", action="store_true", help="draw no trial figures in the report")
    p.add_argument(
        "--no-twin",
        action="store_true",
        help="run no nominal model beside each trial (never run on the ideal plant, where it is the trial)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on standard error")
    p.add_argument("--open", action="store_true", help="print the report's file:// URL on the last line")
    add_parameter_args(p, on="every trial's, and over the matrix's navigation.planner=thesis")


def run_trials_command(args: argparse.Namespace) -> int:
    """Run ``omniant trials`` (parsed by :func:`add_trials_parser`); returns the exit code."""
    from omniant.commands.campaign import check_jobs, execute
    from omniant.commands.params import parameter_overrides
    from omniant.core.errors import OmniantError
    from omniant.core.files import check_output_dir
    from omniant.trials.campaign import plan_campaign
    from omniant.trials.executors import executor_for
    from omniant.trials.matrix import COURSES, MAX_SEEDS, thesis_spec

    if not 1 <= args.seeds <= MAX_SEEDS:
        raise OmniantError(f"--seeds: expected 1 to {MAX_SEEDS} seeds per cell, got {args.seeds}")
    jobs = check_jobs(args.jobs)
    spec = thesis_spec(
        args.course or COURSES, args.sensors, args.plant, args.seeds, parameter_overrides(args),
        figures=not args.no_figures, twin=not args.no_twin,
    )  # fmt: skip
    plan = plan_campaign(spec)  # every cell resolved and checked before --out is touched
    check_output_dir(args.out, "--out")
    executor = executor_for(args.executor, jobs)
    return execute(spec, plan, executor, out=args.out, quiet=args.quiet, open_url=args.open, command="trials")
