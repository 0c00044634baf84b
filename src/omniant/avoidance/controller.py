"""The avoidance controller: MDVO each control step, plus the reverse manoeuvre.

State kept between steps (and nothing else): the current motion direction (the last velocity
chosen by MDVO, used for the ``path_weight`` tie-break and as the axis of a reverse manoeuvre),
whether a reverse manoeuvre is under way and for how many steps, and the number of reverse
manoeuvres so far.

Modes of a ``Decision``:

- ``"clear"``: the preferred velocity is feasible and is commanded as is.
- ``"avoid"``: the preferred velocity is blocked; the feasible candidate of least cost is commanded.
- ``"reverse"``: no candidate is feasible (or a reverse manoeuvre has not yet lasted
  ``reverse_min_steps``); the robot moves at ``reverse_speed_mps`` opposite to the motion it had
  when it got blocked. The thesis' behaviour: the URG-04LX sees 240° ahead, so the robot may back
  into what it cannot see.
- ``"stopped"``: zero preferred velocity (goal reached), or blocked with no motion to reverse.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from omniant.avoidance.mdvo import candidate_offsets, decide, fov_table
from omniant.avoidance.params import AvoidanceParams
from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorFov
from omniant.core.types import Clusters, FloatArray

Mode = Literal["clear", "avoid", "reverse", "stopped"]


@dataclass(frozen=True, slots=True)
class Decision:
    """One control step's output, robot frame.

    ``velocity`` ``(2,)`` to command; ``mode`` (see the module docstring); ``feasible``: some
    candidate was feasible (True also when stopped at the goal); ``n_considered``: obstacles inside
    the warning zone and a field of view; ``deviation_rad``: signed angle from the preferred
    velocity to ``velocity`` (counter-clockwise positive; 0 when the velocity is zero).
    """

    velocity: FloatArray
    mode: Mode
    feasible: bool
    n_considered: int
    deviation_rad: float


class AvoidanceController:
    """MDVO with a remembered motion direction and the reverse manoeuvre.

    ``robot_radius_m`` is ``RobotParams.body_radius_m``; ``fovs`` are the active sensors' fields of
    view in the robot frame (an empty sequence means no sensor: nothing is ever considered).
    """

    def __init__(self, params: AvoidanceParams, robot_radius_m: float, fovs: Sequence[SensorFov]) -> None:
        if not (robot_radius_m > 0.0 and math.isfinite(robot_radius_m)):
            raise ConfigError(
                "AvoidanceController.robot_radius_m", f"must be a positive number, got {robot_radius_m!r}"
            )
        self.params = params
        self.robot_radius_m = float(robot_radius_m)
        self.fovs = tuple(fovs)
        self._fov_rows = fov_table(self.fovs).tolist()
        self._offsets = candidate_offsets(params.n_candidates)
        self._abs_offsets = np.abs(self._offsets)
        self._dev = self._offsets.tolist()
        self._cos = np.cos(self._offsets)
        self._sin = np.sin(self._offsets)
        self.reset()

    def reset(self) -> None:
        """Forget the motion direction and any manoeuvre; zero the reverse count."""
        self._heading = (0.0, 0.0)
        self._reversing = False
        self._reverse_steps = 0
        self._reverse_count = 0

    @property
    def reverse_count(self) -> int:
        """Number of times the controller entered a reverse manoeuvre."""
        return self._reverse_count

    @property
    def heading(self) -> FloatArray:
        """Current motion direction (last MDVO velocity, ``(2,)``; zero if none)."""
        return np.array(self._heading)

    @property
    def reversing(self) -> bool:
        """A reverse manoeuvre is under way."""
        return self._reversing

    def step(self, preferred_velocity: FloatArray, clusters: Clusters) -> Decision:
        """Choose the velocity ``(2,)`` for this control step (robot frame, see ``Decision``)."""
        px, py = float(preferred_velocity[0]), float(preferred_velocity[1])
        if px == 0.0 and py == 0.0:
            self._heading = (0.0, 0.0)
            self._reversing = False
            return Decision(np.zeros(2), "stopped", True, 0, 0.0)
        p = self.params
        idx, n_cons, vel = decide(
            px, py, self._heading, clusters, self.robot_radius_m, self._fov_rows,
            self._offsets, self._abs_offsets, self._cos, self._sin, p,
        )
        feasible = idx >= 0
        keep_reversing = self._reversing and self._reverse_steps < p.reverse_min_steps
        if vel is not None and not keep_reversing:
            self._reversing = False
            self._heading = (float(vel[0]), float(vel[1]))
            return Decision(vel, "clear" if idx == 0 else "avoid", True, n_cons, self._dev[idx])
        hx, hy = self._heading
        hn = math.hypot(hx, hy)
        if hn == 0.0 or p.reverse_speed_mps == 0.0:
            self._reversing = False
            return Decision(np.zeros(2), "stopped", feasible, n_cons, 0.0)
        if not self._reversing:
            self._reversing = True
            self._reverse_steps = 0
            self._reverse_count += 1
        self._reverse_steps += 1
        k = p.reverse_speed_mps / hn
        vx, vy = -hx * k, -hy * k
        dev = math.atan2(px * vy - py * vx, px * vx + py * vy)
        return Decision(np.array((vx, vy)), "reverse", feasible, n_cons, dev)
