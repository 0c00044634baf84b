"""Stopping a run by a signal as cleanly as by Ctrl-C.

:func:`interrupt_on_signals` turns SIGINT and SIGTERM into ``KeyboardInterrupt`` on the main
thread, so ``kill PID`` (what a service manager or a launcher sends) runs the same ``finally``
blocks as Ctrl-C: motors stopped, recordings closed with their summary. :func:`held_signals` marks
a stretch that must not be cut in two (a recorder writing a record): a signal that arrives inside
it is raised when it ends.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager

__all__ = ["held_signals", "interrupt_on_signals"]


class _SignalGate:
    """SIGINT and SIGTERM as ``KeyboardInterrupt``, held back while the main thread is inside a
    recorder's write or close (:func:`interrupt_on_signals`), so an interrupt never lands between
    two halves of a record."""

    def __init__(self) -> None:
        self.depth = 0
        self.pending: int | None = None

    def handler(self, signum: int, _frame: object) -> None:
        if self.depth > 0:
            self.pending = signum
            return
        raise KeyboardInterrupt(signal.Signals(signum).name)

    @contextmanager
    def held(self) -> Iterator[None]:
        """Within this block (main thread), a signal handled by :meth:`handler` waits for its end."""
        if threading.current_thread() is not threading.main_thread():
            yield  # signals run their handlers on the main thread only
            return
        self.depth += 1
        try:
            yield
        finally:
            self.depth -= 1
            if self.depth == 0 and self.pending is not None:
                signum, self.pending = self.pending, None
                raise KeyboardInterrupt(signal.Signals(signum).name)


_GATE = _SignalGate()


@contextmanager
def interrupt_on_signals() -> Iterator[None]:
    """Within this block (main thread), SIGINT and SIGTERM raise ``KeyboardInterrupt``, so a
    ``kill`` ends a run the way Ctrl-C does: through its ``finally`` blocks (motors stopped,
    recordings closed). A signal that arrives while a recorder writes or closes is raised when it
    is done. A SIGINT ignored at start-up (a background job) stays ignored. Outside the main thread
    this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(signum) is signal.SIG_IGN:
            continue
        previous[signum] = signal.signal(signum, _GATE.handler)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def held_signals() -> AbstractContextManager[None]:
    """A block a signal must not cut (see the module docstring); nests; other threads: no effect."""
    return _GATE.held()
