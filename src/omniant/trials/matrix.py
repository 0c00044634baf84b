"""The thesis' trial matrix: courses × obstacle sets × sensor sets × seeds, on the prototype plant.

:func:`thesis_spec` is the matrix as a campaign spec (``trials.spec.CampaignSpec``), what
``omniant trials`` runs through the campaign engine (stored, resumable, with statistics and the
report). ``run_matrix`` runs every cell for seeds ``0..K-1`` (each trial beside the nominal model on the same
course), in worker processes when asked, and returns one row per trial. Rows are identical for any
number of workers: each trial depends only on its own cell and seed.

The matrix is the thesis' experiment, so it runs the thesis' controller (``THESIS_PIN``:
``navigation.planner = thesis``) whatever the package's default preset is, and reproduces
docs/findings.md when that default changes; the caller's overrides (``--planner``, ``--set``,
``--config``) go on top of the pin and may choose another preset.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from omniant.sim.course import Course, load_course
from omniant.trials.config import merge_overrides, resolve_config
from omniant.trials.executors import LocalExecutor
from omniant.trials.spec import CampaignSpec
from omniant.trials.trial import run_trial

J = TypeVar("J")
R = TypeVar("R")

COURSES: tuple[str, ...] = ("course1", "course2")
OBSTACLE_SETS: tuple[bool, ...] = (False, True)
THESIS_PIN: dict[str, dict[str, Any]] = {"navigation": {"planner": "thesis"}}
"""The preset every trial of the matrix runs unless the caller's overrides choose another."""
MAX_SEEDS = 10_000
"""Most seeds per cell the ``trials`` command accepts: 10000 seeds of the 12 cells are 120 000
trials, days of computing on a workstation; more is a typo, not an experiment."""


@dataclass(frozen=True, slots=True)
class Cell:
    """One cell of the matrix."""

    course: str
    moving: bool
    sensors: str

    @property
    def name(self) -> str:
        return f"{self.course}-{'moving' if self.moving else 'static'}-{self.sensors}"

    @property
    def label(self) -> str:
        return f"{self.course} {'static+moving' if self.moving else 'static'} {self.sensors}"


def cells(
    sensors: Sequence[str], courses: Sequence[str] = COURSES, obstacle_sets: Sequence[bool] = OBSTACLE_SETS
) -> list[Cell]:
    """Every cell, in the thesis' order: course, then obstacle set, then sensor set."""
    return [Cell(c, m, s) for c, m, s in itertools.product(courses, obstacle_sets, sensors)]


@dataclass(frozen=True, slots=True)
class Job:
    cell: Cell
    seed: int
    plant: str
    figure: Path | None
    overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


def matrix_overrides(overrides: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, dict[str, Any]]:
    """The overrides of every trial of the matrix: ``THESIS_PIN`` under the caller's ``overrides``."""
    return merge_overrides(THESIS_PIN, overrides or {})


def thesis_spec(
    courses: Sequence[str], sensors: Sequence[str], plant: str, seeds: int,
    overrides: Mapping[str, Mapping[str, Any]] | None = None, *, figures: bool = True, twin: bool = True,
) -> CampaignSpec:  # fmt: skip
    """The matrix as a campaign spec: ``courses`` (shipped names or course files, each once) × static
    and static+moving × ``sensors`` × ``plant`` × seeds ``0..seeds-1``, every trial with
    :func:`matrix_overrides` of ``overrides`` (``THESIS_PIN`` under them). ``ConfigError`` for a course
    that does not load or is given twice (``--course``), a sensor set or plant that does not exist."""
    from omniant.core.errors import ConfigError
    from omniant.core.sensors import SensorSet
    from omniant.sim.plant import plant_params

    loaded: list[Course] = []
    for name in courses:
        try:
            course = load_course(name)
        except ConfigError as e:
            raise ConfigError(f"--course {name}" + (f": {e.where}" if e.where else ""), e.message) from None
        if any(c.name == course.name for c in loaded):
            raise ConfigError(f"--course {name}", f"course {course.name!r} is already in the list")
        loaded.append(course)
    plant_params(plant, None, "--plant")
    layers = matrix_overrides(overrides)
    for course in loaded:  # the options' names, values and relations, named as the options (--set: ...)
        resolve_config(course, plant, layers)
    return CampaignSpec(
        source="omniant trials", name="thesis-matrix", courses=tuple(loaded), moving=OBSTACLE_SETS,
        sensors=tuple(SensorSet.parse(s, "--sensors") for s in dict.fromkeys(sensors)), plants=(plant,),
        planners=(None,), grid=(), fixed=layers, seeds=tuple(range(seeds)),
        figures=figures, twin=twin,
    )  # fmt: skip


def _run_job(job: Job) -> dict[str, Any]:
    """Run one trial; write its figure if asked. Returns the ``result.json`` document."""
    course = load_course(job.cell.course)
    result = run_trial(
        course,
        sensors=job.cell.sensors,
        moving=job.cell.moving,
        seed=job.seed,
        plant_preset=job.plant,
        overrides=job.overrides,
    )
    if job.figure is not None:
        from omniant.trials.plot import plot_trial

        job.figure.parent.mkdir(parents=True, exist_ok=True)
        plot_trial(result, job.figure)
    row = result.to_json()
    row["cell"] = job.cell.name
    return row


def run_matrix(
    cell_list: Sequence[Cell],
    seeds: int,
    *,
    plant: str = "prototype",
    figures_dir: Path | None = None,
    jobs: int = 1,
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[dict[str, Any]]:
    """Run every cell for seeds ``0..seeds-1``; one figure per cell (its first seed) if asked.

    Rows come back in cell-then-seed order whatever ``jobs`` is; ``progress(done, total, row)`` is
    called as each trial finishes. Every trial runs with :func:`matrix_overrides` of ``overrides``.
    """
    layers = matrix_overrides(overrides)
    work = [
        Job(
            cell,
            seed,
            plant,
            figures_dir / f"{cell.name}.png" if figures_dir is not None and seed == 0 else None,
            layers,
        )
        for cell in cell_list
        for seed in range(seeds)
    ]
    total = len(work)
    rows: list[dict[str, Any] | None] = [None] * total

    for done, (i, row) in enumerate(in_workers(_run_job, work, jobs), start=1):
        rows[i] = row
        if progress is not None:
            progress(done, total, row)
    return [r for r in rows if r is not None]


def in_workers(fn: Callable[[J], R], work: Sequence[J], jobs: int) -> Iterator[tuple[int, R]]:
    """``(index, fn(work[index]))`` for every item as it finishes: in this process when ``jobs`` (or
    the work) is 1, else in up to ``jobs`` worker processes (``fn`` and the items must pickle): the
    campaign's local executor (``trials.executors.LocalExecutor``). A worker that dies raises
    ``concurrent.futures.process.BrokenProcessPool``."""
    return LocalExecutor(max(1, jobs)).map_unordered(fn, work)


def default_jobs() -> int:
    """Worker processes to use by default: the machine's cores."""
    return max(1, os.cpu_count() or 1)
