"""Where a whole trial's time goes, per stage, and whole trials against IR-SIM's own ``env.step``.

Run: ``python benchmarks/trial_bench.py`` (per-stage table of a course-1 LIDAR trial on the
prototype plant, of course 2 with its movers, and of the same fused (LIDAR and RADAR); whole
trials in simulated seconds per wall second, and against IR-SIM's own ``env.step`` on a scene of
the same size, same obstacles and the same 682 LIDAR beams, built from a world YAML written here,
when IR-SIM is installed), or ``python benchmarks/trial_bench.py --cprofile`` (the same trials
under cProfile, the 25 functions with the most own time), or ``--against REV [--rounds N]`` (the
whole trials, in wall and in CPU time, of git revision ``REV`` and of this tree, each in its own
process, in turn: ``benchmarks/_against.py``).

The per-stage timer wraps the bound methods of one :class:`~omniant.trials.runner.TrialRun`'s
parts (instance attributes shadowing the class's methods; nothing in the package changes) and
charges each call its own time, less the time of the wrapped calls inside it:

- RADAR model: ``RadarModel.frame`` (its own cast, the phenomena, the frame; fused trial only);
- ray casting: ``LidarModel.cast`` (the exact caster, ``core.raycast``);
- LIDAR model: the rest of ``LidarModel.scan`` (noise, quantisation, the ``LaserScan``);
- world: ``World.scene_at`` and ``World.distance`` (moving obstacles, the ground-truth distance at
  every physics step);
- plant and motors: ``Plant.command``, ``Plant.advance``, ``Plant.encoder_counts``;
- perception: ``Controller.perceive`` (detection, clustering, tracking where the preset has it);
- avoidance: ``Controller.plan`` (waypoint, avoidance, heading hold, inverse kinematics);
- control overhead: the rest of ``Controller.step`` (odometry, copies);
- trace recording and loop: the rest of ``TrialRun.run`` (the trial loop's bookkeeping, the
  per-cycle records and ``TrialRun.trace``), the protective stop rule (``StopRule.decide`` and
  ``commanded``, with the wheel judge's motor model) included: it is not wrapped.

The timer costs about a microsecond a wrapped call (a few per cycle): the shares are of a
trial that is that much slower than an untimed one.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import json
import math
import pstats
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from omniant.sim.course import Course, load_course
from omniant.sim.lidar import LidarModel
from omniant.sim.shapes import Circle
from omniant.trials.config import resolve_config
from omniant.trials.runner import TrialRun, simulate

Row = tuple[str, float, str]

STAGES = (
    "RADAR model (cast, phenomena, frame)",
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
STAGE_TRIALS = (("course1", False, "lidar"), ("course2", True, "lidar"), ("course2", True, "fusion"))
"""The per-stage table's trials: the two LIDAR trials of ``TRIALS`` and course 2 with movers fused
(LIDAR and RADAR), where the RADAR model's share shows."""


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
    name: str, moving: bool, seed: int = 0, plant: str = "prototype", sensors: str = "lidar"
) -> tuple[dict[str, float], float, float]:
    """``(seconds per stage, wall seconds, simulated seconds)`` of one trial (``sensors``: ``lidar``
    or ``fusion``)."""
    course = load_course(name)
    config = resolve_config(course, plant)
    run = TrialRun(course, config, moving=moving, seed=seed, sensors=sensors)
    timer = StageTimer()
    if sensors != "lidar":
        run.radar.frame = timer.wrap("RADAR model (cast, phenomena, frame)", run.radar.frame)  # type: ignore[method-assign]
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
    for name, moving, sensors in STAGE_TRIALS:
        stage_profile(name, moving, sensors=sensors)  # warm-up: kernels loaded, caches filled
        runs = [stage_profile(name, moving, seed=s, sensors=sensors) for s in range(repeat)]
        label = f"{name}{' +moving' if moving else ''}{'' if sensors == 'lidar' else ' ' + sensors}"
        walls = sorted(r[1] for r in runs)
        for stage in STAGES:
            if stage.startswith("RADAR") and sensors == "lidar":
                continue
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


def whole_trials(repeat: int = 3, cpu: bool = False) -> list[Row]:
    """Simulated seconds per wall second of whole LIDAR trials on the prototype plant (the median of
    ``repeat`` seeds after a warm-up run), untimed inside; with ``cpu`` also per CPU second of this
    process (``time.process_time``: on a shared machine, the wait for a core left out), in rows of
    unit ``x real time (CPU)``."""
    rows: list[Row] = []
    for name, moving in TRIALS:
        course = load_course(name)
        config = resolve_config(course, "prototype")
        simulate(course, config, moving=moving, seed=0)  # warm caches
        ratios, cpus = [], []
        for seed in range(repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            trace = simulate(course, config, moving=moving, seed=seed)
            ratios.append(trace.end_time_s / (time.perf_counter() - t0))
            cpus.append(trace.end_time_s / max(time.process_time() - c0, 1e-9))
        label = f"whole trial {name}{' +moving' if moving else ''} (prototype, lidar)"
        rows.append((label, float(np.median(ratios)), "x real time"))
        if cpu:
            rows.append((f"{label}, CPU time", float(np.median(cpus)), "x real time (CPU)"))
    return rows


def irsim_world(course: Course, moving: bool, lidar: LidarModel, step_time: float) -> dict[str, Any]:
    """An IR-SIM world of the course's size: the same walls, static obstacles and (``moving``)
    movers, one omnidirectional robot of the body radius at the start with a 2D LIDAR of the same
    beams and usable range, driving to the course's first waypoint by IR-SIM's own ``dash``
    behaviour. Movers get IR-SIM's ``dash`` to the far end of their path at their speed bound
    (IR-SIM has no path-following motion; the cost of moving an obstacle is what counts here)."""
    p = lidar.params
    inc = lidar.angle_increment
    n = lidar.beam_count
    yaw = (p.first_step + p.last_step - 2 * p.front_step) / 2 * inc + p.mount_yaw_rad
    world = course.world(moving)
    x0, y0, x1, y1 = world.arena_bounds

    def shape(s: Any) -> dict[str, Any]:
        if isinstance(s, Circle):
            return {"name": "circle", "radius": float(s.radius)}
        return {"name": "polygon", "vertices": s.vertices.tolist()}

    obstacles: list[dict[str, Any]] = []
    for s in world.static_shapes:
        state = [float(s.center[0]), float(s.center[1]), 0.0] if isinstance(s, Circle) else [0.0, 0.0, 0.0]
        obstacles.append({"shape": shape(s), "state": state})
    for w in world.walls.tolist():
        obstacles.append(
            {"shape": {"name": "linestring", "vertices": [w[:2], w[2:]]}, "state": [0.0, 0.0, 0.0]}
        )
    for m in world.moving:
        pts = np.asarray(m.motion.points)
        v = float(m.motion.max_speed_mps)
        obstacles.append({
            "kinematics": {"name": "omni"},
            "shape": shape(m.shape) if isinstance(m.shape, Circle) else {"name": "circle", "radius": 0.14},
            "state": [float(pts[0, 0]), float(pts[0, 1]), 0.0],
            "goal": [float(pts[-1, 0]), float(pts[-1, 1]), 0.0],
            "behavior": {"name": "dash"},
            "vel_max": [v, v],
        })  # fmt: skip
    goal = np.asarray(course.waypoints)[0]
    start = np.asarray(course.start_pose, dtype=np.float64)
    sensor = {
        "type": "lidar2d",
        "range_min": 0.0,
        "range_max": p.usable_range_m,
        "angle_range": (n - 1) * inc,
        "number": n,
        "noise": False,
        "offset": [p.mount_x_m, p.mount_y_m, yaw],
    }
    robot = {
        "kinematics": {"name": "omni"},
        "shape": {"name": "circle", "radius": 0.15},
        "state": start.tolist(),
        "goal": [float(goal[0]), float(goal[1]), 0.0],
        "behavior": {"name": "dash"},
        "vel_max": [0.2, 0.2],
        "sensors": [sensor],
    }
    size = {"height": y1 - y0, "width": x1 - x0, "offset": [x0, y0]}
    return {
        "world": {**size, "step_time": step_time, "collision_mode": "unobstructed"},
        "robot": [robot],
        "obstacle": obstacles,
    }


def irsim_steps(course: Course, moving: bool, steps: int = 150) -> float | None:
    """IR-SIM's simulated seconds per wall second: ``env.step()`` of :func:`irsim_world`, headless,
    ``steps`` steps of the LIDAR's period after 10 untimed ones; None without IR-SIM."""
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # it reports its matplotlib backend search
            import irsim
    except ImportError:
        return None
    config = resolve_config(course, "prototype")
    lidar = LidarModel(config.lidar)
    period = 1.0 / config.lidar.rate_hz
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "omniant_trial_bench.yaml"
        path.write_text(yaml.safe_dump(irsim_world(course, moving, lidar, period)))
        env = irsim.make(str(path), display=False, headless=True, log_level="ERROR")
    for _ in range(10):
        env.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step()
    wall = time.perf_counter() - t0
    beams = int(np.asarray(env.robot.lidar.range_data).shape[0])
    if beams != lidar.beam_count or math.isnan(wall):
        raise RuntimeError(f"IR-SIM's lidar has {beams} beams, not {lidar.beam_count}")
    return steps * period / wall


def irsim_rows(ours: list[Row]) -> list[Row]:
    """Whole trials against IR-SIM's own ``env.step`` in the same run: IR-SIM's real-time factor on
    each course and the ratio of ``ours`` (from :func:`whole_trials`) to it."""
    rows: list[Row] = []
    for (name, moving), (label, factor, _) in zip(TRIALS, ours, strict=True):
        theirs = irsim_steps(load_course(name), moving)
        if theirs is None:
            print("IR-SIM not installed: the whole-trial comparison is skipped (pip install -e '.[bench]')")
            return rows
        tag = f"{name}{' +moving' if moving else ''}"
        rows.append((f"IR-SIM env.step, {tag} scene (1 robot, 2D lidar)", theirs, "x real time"))
        rows.append((f"{label} / IR-SIM env.step", factor / theirs, "x"))
    return rows


def main(argv: list[str] | None = None) -> list[Row]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cprofile", action="store_true", help="the top functions by own time instead")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per trial (default 3)")
    parser.add_argument("--against", metavar="REV", help="git revision REV and this tree, in turn")
    parser.add_argument("--rounds", type=int, default=3, help="with --against: rounds of each (3)")
    parser.add_argument("--json", action="store_true", help="whole trials only, as JSON on the last line")
    args = parser.parse_args(argv)
    if args.cprofile:
        print(cprofile_report())
        return []
    if args.against:
        from _against import against

        return against(__file__, args.against, args.rounds, ["--repeat", str(args.repeat)])
    if args.json:
        rows = whole_trials(args.repeat, cpu=True)
        print(json.dumps(rows))
        return rows
    trials = whole_trials(args.repeat)
    rows = stage_rows(args.repeat) + trials + irsim_rows(trials)
    for label, value, unit in rows:
        print(f"{label:60s} {value:8.1f} {unit}")
    return rows


if __name__ == "__main__":
    main()
