"""Where a batch of trials runs: the executors behind ``omniant campaign`` (and the trial matrix).

An executor takes a picklable function and a sequence of picklable work items and yields
``(index, fn(work[index]))`` for every item as it finishes, in whatever order they finish. It never
writes anything: the coordinating process that iterates it stores each result as it arrives
(``trials.campaign``), so what an executor does on its side cannot lose or duplicate a stored row.

``local`` (:class:`LocalExecutor`) runs the items in this process when one job is asked (or there is
one item), else in up to ``jobs`` worker processes (``concurrent.futures.ProcessPoolExecutor``),
with at most ``IN_FLIGHT_PER_WORKER`` items per worker submitted at a time, so a campaign of many
thousands of trials holds a bounded number of pending items; a worker whose coordinator was killed
exits within about half a second. :func:`executor_for` turns an ``--executor`` value into an
executor; a new kind is a new entry of ``EXECUTORS``: ``dask://HOST:PORT`` is
``trials.dask_executor.DaskExecutor`` (the ``cluster`` extra), trials as tasks of a Dask
distributed scheduler.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Protocol, TypeVar

from omniant.core.errors import ConfigError

__all__ = ["EXECUTORS", "IN_FLIGHT_PER_WORKER", "Executor", "LocalExecutor", "executor_for"]

J = TypeVar("J")
R = TypeVar("R")

IN_FLIGHT_PER_WORKER = 4
"""Items submitted ahead per worker process: enough to keep a worker busy while the coordinator
stores a result, few enough that pending work stays small."""


class Executor(Protocol):
    """Runs work items somewhere and reports each result as it finishes."""

    @property
    def description(self) -> str:
        """What it is, for a progress line (``local, 2 worker processes``)."""
        ...

    def map_unordered(self, fn: Callable[[J], R], work: Sequence[J]) -> Iterator[tuple[int, R]]:
        """``(index, fn(work[index]))`` for every item, as each finishes."""
        ...

    def close(self) -> None:
        """Let go of what it holds (a connection to a cluster)."""
        ...


class LocalExecutor:
    """This machine: the coordinator's own process for one job, else worker processes."""

    def __init__(self, jobs: int) -> None:
        if jobs < 1:
            raise ValueError(f"jobs must be at least 1, got {jobs}")
        self.jobs = jobs

    @property
    def description(self) -> str:
        return "local, in this process" if self.jobs == 1 else f"local, {self.jobs} worker processes"

    def map_unordered(self, fn: Callable[[J], R], work: Sequence[J]) -> Iterator[tuple[int, R]]:
        """In this process when ``jobs`` (or the work) is 1, else in worker processes (``fn`` and the
        items must pickle). A worker that dies raises ``concurrent.futures.process.BrokenProcessPool``;
        when the caller stops iterating, items not yet started are cancelled."""
        n_workers = max(1, min(self.jobs, len(work)))
        if n_workers == 1:
            yield from ((i, fn(item)) for i, item in enumerate(work))
            return
        pool = ProcessPoolExecutor(max_workers=n_workers, initializer=_watch_parent, initargs=(os.getpid(),))
        try:
            todo = iter(enumerate(work))
            running: dict[Future[R], int] = {}

            def submit() -> None:
                for i, item in todo:
                    running[pool.submit(fn, item)] = i
                    if len(running) >= n_workers * IN_FLIGHT_PER_WORKER:
                        return

            submit()
            while running:
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for f in sorted(done, key=running.__getitem__):
                    yield running.pop(f), f.result()
                submit()
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        """Nothing to let go: each ``map_unordered`` makes and ends its own pool."""


def _watch_parent(parent: int, period_s: float = 0.5) -> None:
    """In a worker process: exit when the coordinator ``parent`` is gone (killed with ``kill -9``, its
    pool never says goodbye, and an idle worker would wait for work forever). A daemon thread that
    looks every ``period_s``; a trial it interrupts was not stored, so a rerun runs it."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(period_s)
        os._exit(1)

    threading.Thread(target=watch, name="omniant-parent-watch", daemon=True).start()


EXECUTORS: dict[str, str] = {
    "local": "this machine: --jobs worker processes (or this process for one)",
    "dask://HOST:PORT": "the Dask distributed scheduler at HOST:PORT and its workers (the cluster extra; "
    "--jobs is not used)",
}
"""The ``--executor`` kinds and what each is."""


def executor_for(spec: str, jobs: int, where: str = "--executor") -> Executor:
    """The executor an ``--executor`` value names (connected, for a cluster); ``ConfigError`` at
    ``where`` for an unknown one, a bad address or a scheduler that cannot be reached."""
    if spec == "local":
        return LocalExecutor(jobs)
    from omniant.trials.dask_executor import DASK_SCHEME, DaskExecutor, scheduler_address

    if spec.startswith(DASK_SCHEME):
        return DaskExecutor(scheduler_address(spec, where), where)
    raise ConfigError(where, f"unknown executor {spec!r}; known: local, dask://HOST:PORT")
