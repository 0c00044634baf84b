"""``--executor dask://HOST:PORT``: a campaign's trials on a Dask distributed cluster (the ``cluster``
extra: ``pip install 'omniant[cluster]'``; docs/campaigns.md, "On a cluster").

:class:`DaskExecutor` connects to the scheduler when it is made (so a wrong address is bad input,
reported before the campaign's folder is touched), submits at most ``IN_FLIGHT_PER_THREAD`` trials
per worker thread at a time, and yields each result as it finishes; the coordinator stores it
(``trials.campaign``), so results are written only by the coordinating process. Each trial is a task
the scheduler may run again elsewhere: a worker lost mid-trial (killed, out of memory, its machine
gone) loses nothing, the scheduler hands its tasks to the workers left (up to its
``distributed.scheduler.allowed-failures`` times, 3 by default; more raises
``BrokenProcessPool``, as a dead local worker does: the campaign stops, exit 1, every stored trial
kept). Trials are pure (same inputs, same row), so a rerun is the
same trial.

Every worker needs omniant at the coordinator's version (``pip install 'omniant[cluster]'``) and, for
courses given as files, nothing else: the course travels with the trial.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from omniant.core.errors import ConfigError

__all__ = ["DASK_SCHEME", "IN_FLIGHT_PER_THREAD", "DaskExecutor", "scheduler_address"]

J = TypeVar("J")
R = TypeVar("R")

DASK_SCHEME = "dask://"
IN_FLIGHT_PER_THREAD = 2
CONNECT_TIMEOUT_S = 10.0


def scheduler_address(spec: str, where: str = "--executor") -> str:
    """``dask://HOST:PORT`` -> ``tcp://HOST:PORT``; ``ConfigError`` for anything else."""
    rest = spec[len(DASK_SCHEME) :] if spec.startswith(DASK_SCHEME) else ""
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536 or "/" in rest:
        raise ConfigError(where, f"expected dask://HOST:PORT (the Dask scheduler), got {spec!r}")
    return f"tcp://{host}:{int(port)}"


class DaskExecutor:
    """Trials as tasks of a Dask distributed scheduler at ``address`` (``tcp://HOST:PORT`` or a
    ``distributed`` cluster object's ``scheduler_address``)."""

    def __init__(self, address: str, where: str = "--executor", timeout_s: float = CONNECT_TIMEOUT_S) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError(
                where, "the Dask executor needs the cluster extra: pip install 'omniant[cluster]'"
            ) from None
        self.address = address
        try:
            self.client: Any = Client(address, timeout=timeout_s, set_as_default=False)  # type: ignore[no-untyped-call]
        except (OSError, TimeoutError) as e:
            raise ConfigError(where, f"cannot reach the Dask scheduler at {address}: {e}") from None

    @property
    def threads(self) -> int:
        """Worker threads the scheduler has now (at least 1)."""
        return max(1, int(sum(self.client.nthreads().values())))

    @property
    def description(self) -> str:
        workers = len(self.client.nthreads())
        return f"dask scheduler {self.address}, {workers} workers, {self.threads} threads"

    def map_unordered(self, fn: Callable[[J], R], work: Sequence[J]) -> Iterator[tuple[int, R]]:
        """Each item a task (``pure=False``: every call runs); ``(index, result)`` as each finishes.
        Stopping the iteration cancels the tasks not yet reported."""
        from distributed import KilledWorker, as_completed

        run = uuid.uuid4().hex[:8]
        todo = iter(enumerate(work))
        live: dict[str, tuple[int, Any]] = {}
        pending = as_completed(loop=self.client.loop)  # type: ignore[no-untyped-call]

        def submit() -> None:
            for i, item in todo:
                future = self.client.submit(fn, item, key=f"omniant-trial-{run}-{i}", pure=False)
                live[future.key] = (i, future)
                pending.add(future)  # type: ignore[no-untyped-call]
                if len(live) >= self.threads * IN_FLIGHT_PER_THREAD:
                    return

        try:
            submit()
            for future in pending:
                try:
                    result = future.result()
                except KilledWorker as e:  # lost with its worker more often than the scheduler allows
                    raise BrokenProcessPool(f"Dask: {e}") from None
                i, _ = live.pop(future.key)
                future.release()
                yield i, result
                submit()
        finally:
            if live:
                self.client.cancel([f for _, f in live.values()])

    def close(self) -> None:
        self.client.close()
