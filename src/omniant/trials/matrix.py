"""The thesis' trial matrix: courses × obstacle sets × sensor sets × seeds, on the prototype plant.

``run_matrix`` runs every cell for seeds ``0..K-1`` (each trial beside the nominal model on the same
course), in worker processes when asked, and returns one row per trial. Rows are identical for any
number of workers: each trial depends only on its own cell and seed.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omniant.sim.course import load_course
from omniant.trials.trial import run_trial

COURSES: tuple[str, ...] = ("course1", "course2")
OBSTACLE_SETS: tuple[bool, ...] = (False, True)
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


def _run_job(job: Job) -> dict[str, Any]:
    """Run one trial; write its figure if asked. Returns the ``result.json`` document."""
    course = load_course(job.cell.course)
    result = run_trial(
        course, sensors=job.cell.sensors, moving=job.cell.moving, seed=job.seed, plant_preset=job.plant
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
) -> list[dict[str, Any]]:
    """Run every cell for seeds ``0..seeds-1``; one figure per cell (its first seed) if asked.

    Rows come back in cell-then-seed order whatever ``jobs`` is; ``progress(done, total, row)`` is
    called as each trial finishes.
    """
    work = [
        Job(
            cell,
            seed,
            plant,
            figures_dir / f"{cell.name}.png" if figures_dir is not None and seed == 0 else None,
        )
        for cell in cell_list
        for seed in range(seeds)
    ]
    total = len(work)
    rows: list[dict[str, Any] | None] = [None] * total

    def finished(results: Iterator[tuple[int, dict[str, Any]]]) -> None:
        for done, (i, row) in enumerate(results, start=1):
            rows[i] = row
            if progress is not None:
                progress(done, total, row)

    n_workers = max(1, min(jobs, total))
    if n_workers == 1:
        finished((i, _run_job(job)) for i, job in enumerate(work))
    else:
        with ProcessPoolExecutor(max_workers=n_workers) as pool:
            futures = {pool.submit(_run_job, job): i for i, job in enumerate(work)}
            from concurrent.futures import as_completed

            finished((futures[f], f.result()) for f in as_completed(futures))
    return [r for r in rows if r is not None]


def default_jobs() -> int:
    """Worker processes to use by default: the machine's cores."""
    return max(1, os.cpu_count() or 1)
