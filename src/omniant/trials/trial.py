"""A trial as the thesis runs it: the robot on a course, next to the nominal model on the same course.

``run_trial`` simulates the requested plant (``ideal`` or ``prototype``) and, alongside, the
nominal model (the ``ideal`` plant: exactly the model the controller knows) on the same course with
the same seed (and the same fault, if any). On the ideal plant the nominal run is the trial itself
(the same configuration and seed: the same simulation, bit for bit), so it is not run again; with
``twin=False`` it is not run at all (``nominal`` None, its two metrics None). The thesis' three
trajectories map to: ground truth of the plant (its "tracked" trajectory), the robot's odometry, and
the nominal simulation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from omniant import __version__
from omniant.core.config import check_seed, to_dict
from omniant.core.files import staged_outputs, strict_json
from omniant.sim.course import Course
from omniant.sim.params import PlantParams
from omniant.sim.world import World
from omniant.trials.config import TrialConfig, resolve_config
from omniant.trials.faults import Fault, fault_metrics
from omniant.trials.metrics import compute_metrics
from omniant.trials.runner import Drive, Observer, TrialRun, TrialTrace, simulate


@dataclass(frozen=True, slots=True)
class TrialResult:
    """Metrics, the resolved configuration and both traces of one trial."""

    course: Course
    moving: bool
    sensors: str
    plant_preset: str
    seed: int
    config: TrialConfig
    metrics: dict[str, Any]
    trace: TrialTrace
    nominal: TrialTrace | None
    fault: Fault | None = None
    world: World | None = field(default=None, repr=False, compare=False)
    """The run's world: where its walkers went if they reacted to the robot (a ``LiveGroup``), which a
    world built afresh from the course cannot say; None: build it from the course."""

    def to_json(self, *, config: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The ``result.json`` document (as numbers: ``min_distance_m`` is ``inf`` when the course has
        nothing to be near; :func:`write_result` writes such a value as ``null``). ``config``:
        ``to_dict(self.config)`` when the caller has it already (``trials.campaign.config_document``),
        used as it is."""
        nominal = self.nominal
        return {
            "omniant_version": __version__,
            "course": self.course.name,
            "course_source": self.course.source,
            "moving": self.moving,
            "sensors": self.sensors,
            "plant": self.plant_preset,
            "seed": self.seed,
            **self.metrics,
            "fault": self.fault.label if self.fault is not None else None,
            "nominal_success": nominal.end_reason == "goal" if nominal is not None else None,
            "nominal_gap_m": trajectory_gap(self.trace, nominal) if nominal is not None else None,
            "config": to_dict(self.config) if config is None else config,
        }


def trajectory_gap(a: TrialTrace, b: TrialTrace) -> float:
    """Mean distance from each point of ``a``'s true path to the nearest point of ``b``'s (m)."""
    pa, pb = a.pose_true[:, :2], b.pose_true[:, :2]
    if pa.shape[0] == 0 or pb.shape[0] == 0:
        return 0.0
    if a is b and np.isfinite(pa).all():
        return 0.0  # a trace against itself (the ideal plant's nominal run is its run): every minimum is 0
    d = np.hypot(pa[:, None, 0] - pb[None, :, 0], pa[:, None, 1] - pb[None, :, 1])
    return float(d.min(axis=1).mean())


def run_trial(
    course: Course,
    *,
    sensors: str = "lidar",
    moving: bool = False,
    seed: int = 0,
    plant_preset: str = "ideal",
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    observer: Observer | None = None,
    drive: Drive | None = None,
    fault: Fault | None = None,
    twin: bool = True,
) -> TrialResult:
    """Simulate ``course`` with the given plant and, beside it, the nominal model (module docstring).

    ``observer`` sees every control cycle of the plant's run (not the nominal one); ``drive`` steps
    the plant in place of its controller (``simulate``; e.g. the node graph); ``fault``: what fails
    mid-trial (``trials.faults``); ``twin``: run the nominal model (on a non-ideal plant)."""
    seed = check_seed(seed, "seed")
    config = resolve_config(course, plant_preset, overrides)
    run = TrialRun(
        course, config, moving=moving, seed=seed, sensors=sensors, observer=observer, drive=drive, fault=fault
    )
    trace = run.run()
    nominal: TrialTrace | None = None
    if config.plant == PlantParams() and drive is None:
        nominal = trace  # the same configuration and seed: the same run
    elif twin:
        nominal_config = replace(config, plant=PlantParams())
        nominal = simulate(course, nominal_config, moving=moving, seed=seed, sensors=sensors, fault=fault)
    goal = np.asarray(course.waypoints, dtype=np.float64)[-1]
    metrics = compute_metrics(trace, config.robot.body_radius_m, goal)
    metrics.update(protective_stops=trace.protective_stops, stop_cycles=int(trace.stop_t.size))
    reached = bool(metrics["success"])
    metrics.update(fault_metrics(trace.fault_onset_s, trace.stop_t, trace.end_time_s, reached))
    live = run.world if run.world.live is not None else None  # a fixed world is rebuilt where needed
    return TrialResult(
        course, moving, sensors, plant_preset, seed, config, metrics, trace, nominal, fault, world=live
    )


def summary_line(result: TrialResult) -> str:
    """One line a person reads after a run."""
    m = result.metrics
    verdict = "SUCCESS" if m["success"] else f"FAIL ({m['end_reason']})"
    return (
        f"{result.course.name}{' +moving' if result.moving else ''} {result.sensors} "
        f"plant={result.plant_preset} seed={result.seed}: {verdict}; "
        f"time {m['time_s']:.1f} s, path {m['path_length_m']:.2f} m, "
        f"min distance {m['min_distance_m']:.3f} m (violations {m['safe_distance_violations']}), "
        f"odometry error {m['final_odometry_error_m'] * 1e3:.1f} mm final / "
        f"{m['max_odometry_error_m'] * 1e3:.1f} mm max, reverses {m['reverse_manoeuvres']}, "
        f"smoothness {m['smoothness']:.2f} rad/m"
    )


def write_result(result: TrialResult, out_dir: Path) -> tuple[Path, Path]:
    """Write ``result.json`` (strict JSON: a non-finite number is ``null``) and ``trial.png`` into
    ``out_dir``; return both paths.

    Both are written in a temporary folder inside ``out_dir`` and moved into place only when both
    are complete (``core.files.staged_outputs``): a failure midway leaves an older result as it was.
    """
    from omniant.trials.plot import plot_trial

    with staged_outputs(out_dir) as stage:
        (stage / "result.json").write_text(strict_json(result.to_json()))
        plot_trial(result, stage / "trial.png")
    return out_dir / "result.json", out_dir / "trial.png"
