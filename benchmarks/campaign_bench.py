"""The campaign engine's cost (issue 12 item 7): ``python benchmarks/campaign_bench.py [--memory]``
(``--against REV [--rounds N]``: git revision ``REV`` and this tree in turn, ``benchmarks/_against.py``).

- **throughput**: a campaign of course-1 LIDAR trials (ideal plant, the ``thesis`` preset, each to
  its end: the goal at about 23 s of simulated time), without trial figures and without the nominal
  twin (never run on the ideal plant anyway), on 2 worker processes; trials per hour of wall time,
  the exports included;
- **overhead**: the same trials run by ``run_trial`` in a loop in this process against the campaign
  engine running them in this process (``--jobs 1``), in three rounds of the two in turn (the
  medians of the rounds), both timed by this process's CPU time
  (``time.process_time``: another process's load on the shared machine does not count): the
  engine's share (planning, keys, the configuration check, rows, the SQLite store) and the exports'
  (statistics, CSV/JSON, the report's charts and page), each as a percentage of the trials' own. A
  two-trial campaign runs first, untimed, so that both timed campaigns find the exports warm
  (matplotlib's fonts and the report's templates are loaded at a process's first export: before,
  that first-use cost, paid inside the timed campaign but not by the export timed after it, was
  counted as the engine's);
- **memory** (``--memory``, about 3 minutes of CPU): the peak resident memory (``VmHWM``) of a
  coordinator that runs 1000 and then 10 000 short trials (``loop.timeout_s: 0.1``, one control
  cycle each) on 2 worker processes, each in a fresh process.

Seeded (seeds 0..N-1); the figures depend on the machine and its load, never a CI gate.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

Row = tuple[str, float, str]

SPEC = """\
format: 1
name: bench
courses: [course1]
sensors: [lidar]
plants: [ideal]
planners: [thesis]
{extra}figures: false
twin: false
seeds: {seeds}
"""


def _spec(seeds: int, extra: str = "") -> object:
    from omniant.trials.spec import parse_spec

    return parse_spec(SPEC.format(seeds=seeds, extra=extra), source="campaign_bench")


def overhead(n: int = 40, rounds: int = 3) -> list[Row]:
    """The engine's and the exports' CPU time against ``run_trial`` in a loop, ``n`` trials, in
    ``rounds`` rounds of (loop, campaign, export) in turn; the medians (a load that comes and goes
    slows a loop and the campaign after it alike, so each round's overhead is a paired figure)."""
    import statistics

    import jinja2  # noqa: F401  (imports the exports need, outside the timed part)
    import matplotlib.figure  # noqa: F401
    import scipy.stats  # noqa: F401

    import omniant.trials.campaign_report  # noqa: F401
    from omniant.trials.campaign import export_rows, plan_campaign, run_campaign
    from omniant.trials.executors import LocalExecutor
    from omniant.trials.store import DB_NAME, CampaignStore
    from omniant.trials.trial import run_trial

    spec = _spec(n)
    plan = plan_campaign(spec)  # type: ignore[arg-type]
    run_trial(
        plan[0].course, sensors="lidar", seed=0, plant_preset="ideal", overrides=plan[0].overrides
    )  # warm
    with tempfile.TemporaryDirectory() as tmp:  # warm: the store, a first export (fonts, templates)
        run_campaign(_spec(2), Path(tmp) / "w", LocalExecutor(1))  # type: ignore[arg-type]
    loops, campaigns, engines, exports = [], [], [], []
    for _ in range(rounds):
        c0 = time.process_time()
        for t in plan:
            run_trial(t.course, sensors=t.sensors, moving=t.moving, seed=t.seed, plant_preset=t.plant,
                      overrides=t.overrides, fault=t.fault, twin=t.twin)  # fmt: skip
        loop = time.process_time() - c0
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "c"
            c0 = time.process_time()
            run = run_campaign(spec, out, LocalExecutor(1))  # type: ignore[arg-type]
            campaign = time.process_time() - c0
            with CampaignStore(out / DB_NAME) as store:
                rows = store.rows([t.key for t in plan])
                configs = store.configs(r["config_sha256"] for r in rows)
            c0 = time.process_time()
            export_rows(rows, configs, out, spec, plan=plan)  # type: ignore[arg-type]
            export = time.process_time() - c0
        assert run.ran == n
        loops.append(loop)
        campaigns.append(campaign)
        engines.append(100 * (campaign - export - loop) / loop)
        exports.append(100 * export / loop)
    med = statistics.median
    return [
        (f"campaign: {n} trials by run_trial in a loop (CPU, median of {rounds})", med(loops), "s"),
        (f"campaign: the same {n} trials by the engine, exports included (CPU)", med(campaigns), "s"),
        ("campaign engine overhead (plan, keys, store) over the trials' own CPU", med(engines), "%"),
        ("campaign exports (statistics, CSV/JSON, report) over the trials' own CPU", med(exports), "%"),
    ]


def throughput(n: int = 60, jobs: int = 2) -> list[Row]:
    """Trials per hour of a campaign of ``n`` course-1 LIDAR trials on ``jobs`` worker processes."""
    from omniant.trials.campaign import run_campaign
    from omniant.trials.executors import LocalExecutor

    spec = _spec(n)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run = run_campaign(spec, Path(tmp) / "c", LocalExecutor(jobs))  # type: ignore[arg-type]
        wall = time.perf_counter() - t0
    assert run.ran == n
    reached = sum(bool(r["success"]) for r in run.rows)
    return [
        (f"campaign throughput: {n} course-1 LIDAR trials ({reached} reached the goal), {jobs} workers, "
         "no figures, no twin", 3600 * n / wall, "trials/h"),
    ]  # fmt: skip


_COORDINATOR = """\
import sys
from pathlib import Path
from omniant.trials.campaign import run_campaign
from omniant.trials.executors import LocalExecutor
from omniant.trials.spec import parse_spec
run = run_campaign(parse_spec(sys.argv[1], source="campaign_bench"), Path(sys.argv[2]), LocalExecutor(2))
hwm = [l for l in Path("/proc/self/status").read_text().splitlines() if l.startswith("VmHWM")][0]
print(run.ran, int(hwm.split()[1]))
"""


def memory(counts: tuple[int, ...] = (1000, 10_000)) -> list[Row]:
    """Peak resident memory of the coordinating process for each count of short trials."""
    rows: list[Row] = []
    for n in counts:
        text = SPEC.format(seeds=n, extra="set: {loop.timeout_s: 0.1}\n")
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            done = subprocess.run([sys.executable, "-c", _COORDINATOR, text, str(Path(tmp) / "c")],
                                  capture_output=True, text=True, check=True)  # fmt: skip
            wall = time.perf_counter() - t0
        ran, kib = (int(x) for x in done.stdout.split())
        assert ran == n, done.stdout
        rows.append(
            (f"campaign coordinator peak RSS, {n} short trials ({wall:.0f} s wall)", kib / 1024, "MiB")
        )
    return rows


def main(argv: list[str] | None = None) -> list[Row]:
    args = sys.argv[1:] if argv is None else argv
    if "--against" in args:  # --against REV [--rounds N]: benchmarks/_against.py
        rev = args[args.index("--against") + 1]
        rounds = int(args[args.index("--rounds") + 1]) if "--rounds" in args else 2
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _against import against

        return against(__file__, rev, rounds, [])
    rows = overhead() + throughput()
    if "--memory" in args:
        rows += memory()
    for name, value, unit in rows:
        print(f"{name:80s} {value:10.2f} {unit}")
    if "--json" in args:
        print(json.dumps(rows))
    return rows


if __name__ == "__main__":
    main()
