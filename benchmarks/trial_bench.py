"""Where a whole trial's time goes, per stage, and whole trials against IR-SIM's own ``env.step``.

Run: ``python benchmarks/trial_bench.py`` (per-stage table of a course-1 LIDAR trial on the
prototype plant and of course 2 with its movers), or ``python benchmarks/trial_bench.py --cprofile``
(the same trials under cProfile, the 25 functions with the most own time).

The per-stage timer wraps the bound methods of one :class:`~omniant.trials.runner.TrialRun`'s
parts (instance attributes shadowing the class's methods; nothing in the package changes) and
charges each call its own time, less the time of the wrapped calls inside it:

- ray casting: ``LidarModel.cast`` (the exact caster, ``core.raycast``);
- LIDAR model: the rest of ``LidarModel.scan`` (noise, quantisation, the ``LaserScan``);
- world: ``World.scene_at`` and ``World.distance`` (moving obstacles, the ground-truth distance at
  every physics step);
- plant and motors: ``Plant.command``, ``Plant.advance``, ``Plant.encoder_counts``;
- perception: ``Controller.perceive`` (detection, clustering, tracking where the preset has it);
- avoidance: ``Controller.plan`` (waypoint, avoidance, heading hold, inverse kinematics);
- control overhead: the rest of ``Controller.step`` (odometry, copies);
- trace recording and loop: the rest of ``TrialRun.run`` (the trial loop's bookkeeping, the
  per-cycle records and ``TrialRun.trace``).

The timer costs about a microsecond a wrapped call (a few per cycle): the shares are of a
trial that is that much slower than an untimed one.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from collections.abc import Callable
from typing import Any

from omniant.sim.course import load_course
from omniant.trials.config import resolve_config
from omniant.trials.runner import TrialRun, simulate

Row = tuple[str, float, str]

STAGES = (
    "ray casting",
    "LIDAR model (noise, message)",
    "world (scene, distance)",
    "plant and motors",
    "perception",
    "avoidance",
    "control overhead",
    "trace recording and loop",
)

TRIALS = (("course1", False), ("course2", True))


class StageTimer:
    """Exclusive wall time per stage of nested wrapped calls (a stack of running stages)."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self._inner: list[float] = []  # per running call: time spent in wrapped calls inside it

    def wrap(self, stage: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        clock, inner, seconds = time.perf_counter, self._inner, self.seconds

        def timed(*args: Any, **kwargs: Any) -> Any:
            inner.append(0.0)
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = clock() - t0
                nested = inner.pop()
                seconds[stage] += dt - nested
                if inner:
                    inner[-1] += dt

        return timed


def stage_profile(
    name: str, moving: bool, seed: int = 0, plant: str = "prototype"
) -> tuple[dict[str, float], float, float]:
    """``(seconds per stage, wall seconds, simulated seconds)`` of one LIDAR trial."""
    course = load_course(name)
    config = resolve_config(course, plant)
    run = TrialRun(course, config, moving=moving, seed=seed, sensors="lidar")
    timer = StageTimer()
    lidar, world, pl, ctl = run.lidar, run.world, run.plant, run.controller
    lidar.cast = timer.wrap("ray casting", lidar.cast)  # type: ignore[method-assign]
    lidar.scan = timer.wrap("LIDAR model (noise, message)", lidar.scan)  # type: ignore[method-assign]
    world.scene_at = timer.wrap("world (scene, distance)", world.scene_at)  # type: ignore[method-assign]
    world.distance = timer.wrap("world (scene, distance)", world.distance)  # type: ignore[method-assign]
    for attr in ("command", "advance", "encoder_counts"):
        setattr(pl, attr, timer.wrap("plant and motors", getattr(pl, attr)))
    ctl.perceive = timer.wrap("perception", ctl.perceive)
    ctl.plan = timer.wrap("avoidance", ctl.plan)
    ctl.step = timer.wrap("control overhead", ctl.step)
    whole = timer.wrap("trace recording and loop", run.run)
    t0 = time.perf_counter()
    trace = whole()
    wall = time.perf_counter() - t0
    return timer.seconds, wall, trace.end_time_s


def stage_rows(repeat: int = 3) -> list[Row]:
    """Per-stage shares (%) of each trial of ``TRIALS`` (the median over ``repeat`` runs after a
    warm-up run) and the real-time factor the timed runs reached."""
    rows: list[Row] = []
    for name, moving in TRIALS:
        stage_profile(name, moving)  # warm-up: kernels loaded, caches filled
        runs = [stage_profile(name, moving, seed=s) for s in range(repeat)]
        label = f"{name}{' +moving' if moving else ''}"
        walls = sorted(r[1] for r in runs)
        for stage in STAGES:
            shares = sorted(100.0 * r[0][stage] / r[1] for r in runs)
            rows.append((f"{label}: {stage}", shares[len(shares) // 2], "%"))
        sims = sorted(r[2] / r[1] for r in runs)
        rows.append(
            (
                f"{label}: timed trial ({walls[len(walls) // 2]:.3f} s wall)",
                sims[len(sims) // 2],
                "x real time",
            )
        )
    return rows


def cprofile_report(top: int = 25) -> str:
    """The ``top`` functions by own time over the trials of ``TRIALS`` (one warm-up run each first)."""
    prepared = []
    for name, moving in TRIALS:
        course = load_course(name)
        config = resolve_config(course, "prototype")
        simulate(course, config, moving=moving, seed=0)
        prepared.append((course, config, moving))
    prof = cProfile.Profile()
    prof.enable()
    for course, config, moving in prepared:
        simulate(course, config, moving=moving, seed=1)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def main(argv: list[str] | None = None) -> list[Row]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cprofile", action="store_true", help="the top functions by own time instead")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per trial (default 3)")
    args = parser.parse_args(argv)
    if args.cprofile:
        print(cprofile_report())
        return []
    rows = stage_rows(args.repeat)
    for label, value, unit in rows:
        print(f"{label:60s} {value:8.1f} {unit}")
    return rows


if __name__ == "__main__":
    main()
