"""The cost of one control cycle of the ``omniant`` navigation preset (issue 10, item 7: the whole
cycle, with tracking, the map update, planning when due and the avoidance, <= 1 ms median on a
2-core machine), next to the ``thesis`` preset's cycle on the same inputs.

A trial runs once and its cycles' inputs (encoder counts, scans, RADAR frames) are recorded; fresh
controllers then run the same sequence, each cycle timed alone. Printed per preset: the median,
95th percentile and worst cycle, the median and worst cycle that planned, and the median time of
each stage (stages timed in a separate pass, through wrappers that cost about a microsecond each),
and whether the cycle meets its two bounds: a median of at most ``MEDIAN_MS`` and a worst cycle
(planning or not) of at most ``WORST_MS``.

Side by side in the same run (issue 10, item 7: old and new code): the ``omniant`` cycle with the
map update's exact walk (``navigation.free_merge_cells=0``, the code before the merged walk) and
with the preset's merged walk, their passes taken in turn, and the worst cycle of a plan that has
to search a whole disc (an enclosed robot whose goal lies outside) without a bound on the search
(``navigation.plan_expansions=0``, the code before the bound) and with the preset's bound.

Run: ``python benchmarks/navigation_bench.py`` (also part of ``python benchmarks/run.py``);
``--scene TEXT`` (repeatable) keeps the scenes whose title holds it, ``--no-plan-bound`` leaves the
enclosed robot out. ``--against REV [--rounds N]`` measures the code of git revision ``REV`` (``git
archive`` into a temporary directory, put first on ``PYTHONPATH``) and this tree's, each in its own
process, in turn (REV, this tree, REV, ...) ``N`` times, and prints each row's median over the rounds
for both and the median of the rounds' ratios (this tree / REV), with the load average before and
after: old and new code under the same load. ``--profile`` runs ``cProfile`` instead, over five
passes of fresh ``omniant`` controllers through each selected scene's recorded cycles (after two
untimed ones), and prints the functions of most cumulative time, per cycle.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import json
import math
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import omniant.control.pipeline as pipeline
from omniant.avoidance.controller import AvoidanceController
from omniant.navigation.params import NavigationParams
from omniant.navigation.planner import Navigator
from omniant.perception.tracking import Tracker
from omniant.sim.course import load_course
from omniant.sim.worlds import cluttered_worlds
from omniant.trials.config import resolve_config
from omniant.trials.runner import simulate

MEDIAN_MS = 1.0
"""Issue 10, item 7: the whole cycle's median on this (2-core) machine."""

WORST_MS = 10.0
"""The worst cycle, planning included: a Pi 3-class CPU is about ten times slower (issue 10, item 7)
and the LIDAR's period is 100 ms (URG-04LX-UG01 datasheet: 100 ms/scan), so a tenth of it here."""

Row = tuple[str, float, str]
Inputs = list[tuple[Any, Any, Any]]


def record(course: Any, config: Any, moving: bool, sensors: str) -> tuple[Callable[[], Any], Inputs]:
    """Run the trial once; the controller factory and every cycle's ``step`` arguments."""
    inputs: Inputs = []
    factory: list[Callable[[], Any]] = []

    class Recorder:
        def __init__(self, inner: Any) -> None:
            self.inner = inner

        def step(self, counts: Any, scan: Any = None, cloud: Any = None) -> Any:
            inputs.append((np.array(counts, copy=True), scan, cloud))
            return self.inner.step(counts, scan, cloud)

        def __getattr__(self, name: str) -> Any:
            return getattr(self.inner, name)

    def drive(build: Callable[[], Any], period_s: float) -> Any:
        factory.append(build)
        return Recorder(build())

    simulate(course, config, moving=moving, seed=0, sensors=sensors, drive=drive)
    return factory[0], inputs


def cycle_times(
    builds: list[Callable[[], Any]], inputs: Inputs, passes: int = 3
) -> list[tuple[list[float], list[float], list[bool]]]:
    """Per controller factory of ``builds`` and cycle, the least wall time and the least CPU time
    of this thread over ``passes`` fresh controllers, and whether it planned; the factories' passes
    are taken in turn (A B A B ...), so a load that comes and goes slows each alike. On an idle
    machine wall and CPU time agree; on a loaded one the wall time also holds the time the process
    waited for a core, the CPU time does not."""
    n = len(inputs)
    best = [[float("inf")] * n for _ in builds]
    cpu = [[float("inf")] * n for _ in builds]
    planned = [[False] * n for _ in builds]
    clock, thread = time.perf_counter, time.thread_time
    for pass_no in range(passes + 1):  # pass 0 warms caches and compiled kernels, untimed
        for b, build in enumerate(builds):
            controller = build()
            for k, (counts, scan, cloud) in enumerate(inputs):
                c0, t0 = thread(), clock()
                out = controller.step(counts, scan, cloud)
                dt, dc = clock() - t0, thread() - c0
                if pass_no > 0:
                    best[b][k] = min(best[b][k], dt)
                    cpu[b][k] = min(cpu[b][k], dc)
                g = out.guidance
                planned[b][k] = bool(g is not None and g.replanned)
    return [(best[b], cpu[b], planned[b]) for b in range(len(builds))]


def plan_counts(build: Callable[[], Any], inputs: Inputs) -> tuple[int, int]:
    """The plans a fresh controller's navigator makes over ``inputs``, and the due replans it
    keeps."""
    controller = build()
    for counts, scan, cloud in inputs:
        controller.step(counts, scan, cloud)
    nav = controller.navigator
    return int(nav.plans), int(nav.kept)


STAGES: list[tuple[Any, str, str]] = [
    (pipeline, "detect_lidar", "LIDAR detection"),
    (pipeline, "cluster_points", "clustering"),
    (pipeline, "lidar_objects", "whole objects for tracking"),
    (Tracker, "update", "tracking"),
    (Navigator, "observe", "map update"),
    (Navigator, "guide", "guidance (planning when due)"),
    (AvoidanceController, "step", "avoidance"),
]


def stage_medians(build: Callable[[], Any], inputs: Inputs) -> list[tuple[str, float]]:
    """Median time per call of each stage over one pass (after a warm pass)."""
    times: dict[str, list[float]] = {label: [] for _, _, label in STAGES}
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in STAGES]
    clock = time.perf_counter

    def timed(fn: Callable[..., Any], label: str) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            t0 = clock()
            out = fn(*args, **kwargs)
            times[label].append(clock() - t0)
            return out

        return wrapper

    controller = build()
    for counts, scan, cloud in inputs:
        controller.step(counts, scan, cloud)
    try:
        for (owner, name, label), (_, _, fn) in zip(STAGES, saved, strict=True):
            setattr(owner, name, timed(fn, label))
        controller = build()
        for counts, scan, cloud in inputs:
            controller.step(counts, scan, cloud)
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)
    return [(label, statistics.median(v)) for label, v in times.items() if v]


def scenes() -> list[tuple[str, Any, bool, str]]:
    world = cluttered_worlds(2, seed=0)[1]
    return [
        ("cluttered world 1, LIDAR", world, False, "lidar"),
        ("cluttered world 1, fusion", world, False, "fusion"),
        ("course 1 with movers, LIDAR", load_course("course1"), True, "lidar"),
        ("course 2 with movers, fusion", load_course("course2"), True, "fusion"),
    ]


def _summary(title: str, ms: np.ndarray, cpu_ms: np.ndarray, planned: np.ndarray) -> None:
    plan_ms = ms[planned]
    print(f"{title}: {len(ms)} cycles")
    line = f"  cycle median {np.median(ms):.3f} ms, p95 {np.percentile(ms, 95):.3f}, worst {ms.max():.3f}"
    if len(plan_ms):
        line += f"; {len(plan_ms)} planned: median {np.median(plan_ms):.3f} ms, worst {plan_ms.max():.3f}"
    print(line)
    line = f"  CPU time: median {np.median(cpu_ms):.3f} ms, worst {cpu_ms.max():.3f}"
    if len(plan_ms):
        line += f"; planned: worst {cpu_ms[planned].max():.3f}"
    print(line)


def scene_rows(title: str, course: Any, moving: bool, sensors: str) -> list[Row]:
    """The thesis and omniant presets' cycles on one scene, and the omniant cycle with the exact
    walk (``free_merge_cells=0``) beside the preset's, their passes in turn."""
    rows: list[Row] = []
    thesis = resolve_config(course, "ideal", {"navigation": {"planner": "thesis"}})
    build, inputs = record(course, thesis, moving, sensors)
    ((times, cpu, planned),) = cycle_times([build], inputs)
    _summary(f"{title}, thesis", np.array(times) * 1e3, np.array(cpu) * 1e3, np.array(planned))
    rows.append((f"{title}, thesis: cycle median", float(np.median(times)) * 1e3, "ms"))
    omniant = resolve_config(course, "ideal", {"navigation": {"planner": "omniant"}})
    exact = resolve_config(course, "ideal", {"navigation": {"planner": "omniant", "free_merge_cells": 0}})
    build, inputs = record(course, omniant, moving, sensors)
    build_exact, _ = record(course, exact, moving, sensors)  # its factory; the preset's inputs drive both
    (times, cpu, planned), (times_x, cpu_x, _) = cycle_times([build, build_exact], inputs)
    ms, cpu_ms, planned_a = np.array(times) * 1e3, np.array(cpu) * 1e3, np.array(planned)
    _summary(f"{title}, omniant", ms, cpu_ms, planned_a)
    plans, kept = plan_counts(build, inputs)
    print(f"  {plans} plans made, {kept} due replans kept (the map the plan read had not changed)")
    med, top = float(np.median(ms)), float(ms.max())
    print(
        f"  median {med:.3f} ms {'meets' if med <= MEDIAN_MS else 'MISSES'} <= {MEDIAN_MS} ms;"
        f" worst {top:.3f} ms {'meets' if top <= WORST_MS else 'MISSES'} <= {WORST_MS} ms"
    )
    mx, cx = float(np.median(times_x)) * 1e3, float(np.median(cpu_x)) * 1e3
    print(
        f"  exact walk (free_merge_cells=0) on the same inputs: median {mx:.3f} ms (CPU {cx:.3f}),"
        f" {mx / med:.2f}x the preset's (CPU {cx / float(np.median(cpu_ms)):.2f}x)"
    )
    for label, t in stage_medians(build, inputs):
        print(f"    {label:<30} {t * 1e3:8.3f} ms")
        rows.append((f"{title}, omniant stage: {label}", t * 1e3, "ms"))
    rows.append((f"{title}, omniant: cycle median", med, "ms"))
    rows.append((f"{title}, omniant: cycle CPU median", float(np.median(cpu_ms)), "ms"))
    rows.append((f"{title}, omniant: worst cycle", top, "ms"))
    rows.append((f"{title}, exact walk / merged walk: cycle median", mx / med, "x"))
    return rows


def enclosed_navigator(expansions: int) -> tuple[Navigator, np.ndarray]:
    """A navigator (the package's 12.8 m window) whose robot stands inside a closed ring of
    obstacle cells 9 m across (4.5 m in radius), its goal outside: every plan searches the whole
    disc twice (the tight try too) and finds no path, so it plans again each cycle: the most a plan
    expands in this window short of a maze."""
    params = dataclasses.replace(
        resolve_config(load_course("course1"), "ideal", {"navigation": {"planner": "omniant"}}).navigation,
        plan_expansions=expansions,
    )
    nav = Navigator(params, 0.15, np.zeros(3), 0.1)
    n = nav.grid.n
    rows, cols = np.indices((n, n))
    ring = np.abs(np.hypot(rows - n / 2, cols - n / 2) - 90.0) < 1.5
    nav.grid.set_cells(ring, params.max_log_odds)
    return nav, np.array([6.0, 6.0])


def plan_bound_rows(cycles: int = 40) -> list[Row]:
    """The worst cycle of the enclosed robot's plans (``guide``, wall and CPU time) without a bound
    on the search and with the preset's, their runs in turn, the least of three per cycle."""
    rows: list[Row] = []
    pose = np.zeros(3)
    results: dict[int, tuple[list[float], list[float], int, int]] = {}
    default = NavigationParams().plan_expansions
    for rep in range(4):  # rep 0 warms the compiled kernels, untimed
        for expansions in (0, default):
            nav, goal = enclosed_navigator(expansions)
            wall, cpu = results.get(expansions, ([math.inf] * cycles, [math.inf] * cycles, 0, 0))[:2]
            for k in range(cycles):
                c0, t0 = time.thread_time(), time.perf_counter()
                nav.guide(pose, goal)
                dt, dc = time.perf_counter() - t0, time.thread_time() - c0
                if rep > 0:
                    wall[k], cpu[k] = min(wall[k], dt), min(cpu[k], dc)
            results[expansions] = (wall, cpu, nav.plans, nav.paused)
    for expansions, (wall, cpu, plans, paused) in results.items():
        name = "no bound (plan_expansions=0)" if expansions == 0 else f"plan_expansions={expansions}"
        w, c = max(wall) * 1e3, max(cpu) * 1e3
        print(
            f"enclosed robot, {name}: {cycles} cycles, {plans} plans ended, {paused} cycles paused;"
            f" worst cycle {w:.3f} ms wall, {c:.3f} ms CPU; median {np.median(wall) * 1e3:.3f} ms"
        )
        tag = "unbounded" if expansions == 0 else "omniant"
        rows.append((f"enclosed robot, {tag}: worst cycle", w, "ms"))
        rows.append((f"enclosed robot, {tag}: worst cycle CPU", c, "ms"))
    return rows


def against(rev: str, rounds: int, scene_args: list[str]) -> list[Row]:
    """The scenes' rows for the code of ``rev`` and for this tree, each run in its own process, in
    turn ``rounds`` times (module docstring; ``benchmarks/_against.py``); returns this tree's medians
    and the median ratios."""
    from _against import against as in_turn

    return in_turn(__file__, rev, rounds, [*scene_args, "--no-plan-bound"])


def profile(title: str, course: Any, moving: bool, sensors: str, passes: int = 5, top: int = 40) -> None:
    """``cProfile`` over ``passes`` fresh ``omniant`` controllers through the scene's recorded cycles
    (two untimed passes first): the ``top`` functions by cumulative time, in ms per cycle (the
    profiler's own cost included: about a third more than the cycle unprofiled)."""
    config = resolve_config(course, "ideal", {"navigation": {"planner": "omniant"}})
    build, inputs = record(course, config, moving, sensors)
    for _ in range(2):
        controller = build()
        for counts, scan, cloud in inputs:
            controller.step(counts, scan, cloud)
    prof = cProfile.Profile()
    for _ in range(passes):
        controller = build()
        prof.enable()
        for counts, scan, cloud in inputs:
            controller.step(counts, scan, cloud)
        prof.disable()
    cycles = passes * len(inputs)
    stats = pstats.Stats(prof)
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][3])[:top]  # type: ignore[attr-defined]
    print(f"{title}, omniant: cProfile over {passes} passes of {len(inputs)} cycles, ms per cycle")
    print(f"  {'cumulative':>10} {'own':>8} {'calls/cycle':>11}  function")
    for (path, line, name), (_, ncalls, own, cum, _) in rows:
        where = f"{Path(path).name}:{line}({name})" if line else name
        print(f"  {cum / cycles * 1e3:10.3f} {own / cycles * 1e3:8.3f} {ncalls / cycles:11.2f}  {where}")


def main(argv: list[str] | None = None) -> list[Row]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("--scene", action="append", default=[], help="only scenes whose title holds this")
    ap.add_argument("--no-plan-bound", action="store_true", help="leave the enclosed robot out")
    ap.add_argument("--against", metavar="REV", help="also measure git revision REV, in turn")
    ap.add_argument("--rounds", type=int, default=3, help="with --against: rounds of each (3)")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON on the last line")
    ap.add_argument("--profile", action="store_true", help="cProfile the omniant cycle instead")
    args = ap.parse_args([] if argv is None else argv)
    if args.rounds < 1:
        ap.error(f"--rounds must be >= 1, got {args.rounds}")
    if args.against:
        return against(args.against, args.rounds, [a for s in args.scene for a in ("--scene", s)])
    rows: list[Row] = []
    for title, course, moving, sensors in scenes():
        if args.scene and not any(s in title for s in args.scene):
            continue
        if args.profile:
            profile(title, course, moving, sensors)
        else:
            rows += scene_rows(title, course, moving, sensors)
    if args.profile:
        return rows
    if not args.no_plan_bound:
        rows += plan_bound_rows()
    if args.json:
        print(json.dumps(rows))
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
