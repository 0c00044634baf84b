"""``omniant campaign SPEC.yaml --out DIR``: run a campaign spec, resumably (docs/campaigns.md).

The spec is read and every cell's configuration resolved before ``DIR`` is touched (bad input: one
line, exit 2, nothing written); then ``trials.campaign.run_campaign`` runs the trials not yet in
``DIR/campaign.sqlite`` on the chosen executor, with a progress bar and ETA on standard error
(tqdm; none with ``--quiet``), and exports ``results.csv``, ``results.json``, ``summary.md`` and
``report.html``; ``--open`` prints the report's ``file://`` URL last (it starts no browser).

Wiring into ``omniant.cli``: ``add_campaign_parser(sub)`` in ``_parser`` and ``run_campaign_command``
in ``_dispatch``. Exit codes: 0 the campaign ran to the end (failed trials are results); 1 it
stopped (a worker process died): the trials stored so far stay in the database and a rerun goes on
from there, nothing exported; 2 bad input; 130 interrupted (the same: a rerun goes on).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_campaign_parser", "check_jobs", "execute", "run_campaign_command"]

EXAMPLES = """\
examples:
  omniant campaign my_spec.yaml --out out/campaign           (docs/campaigns.md: how to write one)
  omniant campaign my_spec.yaml --out out/c1 --jobs 2     (the same command again resumes)
  omniant campaign my_spec.yaml --out out/c1 --quiet --open   (prints the report's file:// URL)
  omniant campaign my_spec.yaml --out out/c1 --executor dask://lab-1:8786   (a Dask cluster)
"""


def add_campaign_parser(subparsers: Any) -> None:
    """Add the ``campaign`` command to an ``argparse`` subparsers object."""
    from omniant.trials.executors import EXECUTORS

    p = subparsers.add_parser(
        "campaign",
        help="run a campaign spec (courses x sensor sets x plants x planners x parameter grid x seeds) "
        "into DIR/campaign.sqlite, resumably, and export results.csv, results.json, summary.md and "
        "report.html",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec", type=Path, metavar="SPEC.yaml", help="the campaign spec (docs/campaigns.md)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="the campaign's folder")
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="worker processes (default: one per core); results do not depend on it",
    )
    p.add_argument(
        "--executor",
        default="local",
        help=f"where the trials run: {'; '.join(f'{k}: {v}' for k, v in EXECUTORS.items())} (default: local)",
    )
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="draw no trial figures in the report (the spec's figures: false; each costs a re-run)",
    )
    p.add_argument(
        "--no-twin",
        action="store_true",
        help="run no nominal model beside each trial (the spec's twin: false; never run on the ideal "
        "plant, where it is the trial itself): nominal_success and nominal_gap_m are empty",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on standard error")
    p.add_argument(
        "--open",
        action="store_true",
        help="print the report's file:// URL on the last line (to open it; no browser is started)",
    )


def run_campaign_command(args: argparse.Namespace) -> int:
    """Run ``omniant campaign`` (parsed by :func:`add_campaign_parser`); returns the exit code."""
    from omniant.core.files import check_output_dir
    from omniant.trials.campaign import plan_campaign
    from omniant.trials.executors import executor_for
    from omniant.trials.spec import load_spec

    jobs = check_jobs(args.jobs)
    spec = load_spec(args.spec)
    if args.no_figures or args.no_twin:
        spec = dataclasses.replace(spec, figures=spec.figures and not args.no_figures,
                                   twin=spec.twin and not args.no_twin)  # fmt: skip
    plan = plan_campaign(spec)  # every cell resolved and checked before DIR is touched
    check_output_dir(args.out, "--out")
    executor = executor_for(args.executor, jobs)  # a cluster: connected now, or bad input
    return execute(
        spec, plan, executor, out=args.out, quiet=args.quiet, open_url=args.open, command="campaign"
    )


def check_jobs(jobs: int | None) -> int:
    """``--jobs``, one per core when not given; below 1 is bad input."""
    from omniant.core.errors import OmniantError
    from omniant.trials.matrix import default_jobs

    n = default_jobs() if jobs is None else jobs
    if n < 1:
        raise OmniantError(f"--jobs: expected at least 1, got {n}")
    return n


def execute(
    spec: Any, plan: Any, executor: Any, *, out: Path, quiet: bool, open_url: bool, command: str
) -> int:
    """Run a planned campaign into ``out`` with a progress bar (none when ``quiet``), print what
    happened and what was written (and the report's URL with ``open_url``); the exit code. Shared by
    ``omniant campaign`` and ``omniant trials`` (``command`` names it in messages); the executor is
    closed."""
    from concurrent.futures.process import BrokenProcessPool

    from tqdm import tqdm

    from omniant.core.errors import OmniantError
    from omniant.trials.campaign import run_campaign
    from omniant.trials.store import DB_NAME

    bar: Any = None

    def on_start(planned: int, skipped: int) -> None:
        nonlocal bar
        if quiet:
            return
        print(
            f"{command} {spec.name}: {planned} trials, {skipped} already in {out / DB_NAME}; "
            f"running {planned - skipped} ({executor.description})",
            file=sys.stderr,
            flush=True,
        )
        bar = tqdm(total=planned, initial=skipped, unit="trial", file=sys.stderr, dynamic_ncols=True)

    def progress(row: dict[str, Any]) -> None:
        if bar is not None:
            bar.update(1)

    try:
        run = run_campaign(spec, out, executor, plan=plan, on_start=on_start, progress=progress)
    except BrokenProcessPool as e:
        print(
            f"omniant {command}: stopped: a worker process died ({e}); the trials stored so far stay in "
            f"{out / DB_NAME} and the same command goes on from there",
            file=sys.stderr,
        )
        return 1
    except OSError as e:
        raise OmniantError(f"{out}: cannot write the {command}: {e.strerror or e}") from None
    finally:
        if bar is not None:
            bar.close()
        executor.close()
    failed = sum(not r["success"] for r in run.rows)
    rate = f" ({run.ran / run.seconds:.2f} trials/s)" if run.ran and run.seconds > 0 else ""
    planners = ", ".join(sorted({str(r["planner"]) for r in run.rows}))
    print(
        f"{command} {spec.name}: {run.planned} trials: ran {run.ran} in {run.seconds:.1f} s{rate}, "
        f"{run.skipped} already stored; {run.planned - failed} reached the goal, {failed} failed "
        f"(navigation preset {planners})"
    )
    print(
        f"wrote {out / DB_NAME}, {run.paths['csv']}, {run.paths['json']}, {run.paths['summary']}, "
        f"{run.paths['report']}"
    )
    if open_url:
        print(run.paths["report"].resolve().as_uri())
    return 0  # the campaign ran: a failed trial is a result, not an error
