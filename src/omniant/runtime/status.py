"""The status line of a real-time run (``omniant robot``, ``omniant launch``), about once a second.

``status_line`` formats what an operator watches: the cycle, the time since the start, the pose
estimate, the distance to the last waypoint, the protective stops and the rejected goals or messages so
far. ``StatusThrottle`` lets a line through at most once per period of its clock, so a hook called every
control cycle prints once a second. No I/O here: the caller says where a line goes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["STATUS_PERIOD_S", "StatusThrottle", "status_line"]

STATUS_PERIOD_S = 1.0
"""Seconds between two status lines of ``robot`` and ``launch``."""


def status_line(
    command: str, cycle: int, t_s: float, pose: Any, goal_m: float | None, stops: int, rejects: int
) -> str:
    """``COMMAND: cycle N, t T s, pose (X, Y) m YAW deg, goal D m, stops S, rejects R``: pose
    ``(3,)`` ``[x, y, theta]`` (m, rad; ``None`` before the first estimate: ``pose -``), ``goal_m`` the
    distance to the last waypoint (``goal -`` when unknown)."""
    if pose is None:
        where = "pose -"
    else:
        x, y, theta = (float(v) for v in np.asarray(pose, dtype=np.float64).reshape(3))
        where = f"pose ({x:+.3f}, {y:+.3f}) m {math.degrees(theta):+.1f} deg"
    goal = "goal -" if goal_m is None else f"goal {goal_m:.3f} m"
    return f"{command}: cycle {cycle}, t {t_s:.1f} s, {where}, {goal}, stops {stops}, rejects {rejects}"


class StatusThrottle:
    """Calls ``emit(text())`` at most once per ``period_s`` of ``clock`` (the first call emits)."""

    def __init__(
        self,
        emit: Callable[[str], None],
        period_s: float = STATUS_PERIOD_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.emit, self.period_s, self.clock = emit, period_s, clock
        self._next = -math.inf

    def __call__(self, text: Callable[[], str]) -> None:
        now = self.clock()
        if now >= self._next:
            self._next = now + self.period_s
            self.emit(text())
