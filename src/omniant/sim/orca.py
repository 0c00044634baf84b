"""ORCA for crowd scenes (``sim.crowds``): the walkers' steps, replayed or run along with a trial.

:class:`OrcaSteps` steps RVO2's simulator (``pyrvo``, the optional ``crowds`` extra) one sample at a
time: walkers appear, walk to their goals avoiding each other, and leave. A replay scene runs it to
the end before the trial; :class:`ReactiveCrowd` runs it with the trial, the robot one more agent,
so that the walkers avoid the robot too (a ``sim.motion.LiveGroup``; docs/courses.md, "Generated
crowd scenes").

ORCA: J. van den Berg, S. J. Guy, M. Lin, D. Manocha, "Reciprocal n-body collision avoidance", ISRR
2009. Settings (``CrowdParams``): neighbour distance ``neighbour_distance_m``, 10 neighbours, time
horizon 2 s, radius ``radius_m``, the step ``sample_s``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Protocol, TypeAlias

import numpy as np

from omniant.core.errors import ConfigError
from omniant.core.types import FloatArray, IntArray
from omniant.sim.motion import PARKED_XY, State

__all__ = ["OrcaSteps", "ReactiveCrowd", "Sample", "Walker", "require_pyrvo"]

_PARK_SPACING_M = 50.0
"""Walkers not yet in the scene wait this far apart in ORCA's simulation, out of each other's reach."""


Agent: TypeAlias = tuple[float, float, float, float, float, float, float]
"""An ORCA agent between steps: position, velocity, preferred velocity (m, m/s), radius (m)."""


class OrcaSettings(Protocol):
    """What ORCA's steps need of ``sim.crowds.CrowdParams``."""

    @property
    def sample_s(self) -> float: ...
    @property
    def duration_s(self) -> float: ...
    @property
    def neighbour_distance_m(self) -> float: ...
    @property
    def radius_m(self) -> float: ...


@dataclass(frozen=True, slots=True)
class Walker:
    """One walker as drawn: from ``start`` to ``goal`` (m) at ``speed`` (m/s), appearing at ``appear_s``."""

    start: tuple[float, float]
    goal: tuple[float, float]
    speed: float
    appear_s: float


def require_pyrvo() -> Any:
    """RVO2's bindings, or a ``ConfigError`` saying how to install them (the ``crowds`` extra)."""
    try:
        import pyrvo
    except ImportError:
        raise ConfigError(
            "crowd", "crowd scenes need RVO2's bindings: pip install 'omniant[crowds]' (pyrvo)"
        ) from None
    return pyrvo


@dataclass(frozen=True, slots=True)
class Sample:
    """One sample of :meth:`OrcaSteps.record`: its time ``t_s``; ``where``: ``(walker, x, y)`` of each
    walker in the scene then (one that leaves at it included, at its goal); ``appeared`` and
    ``left``: the walkers that appeared and left at it."""

    t_s: float
    where: list[tuple[int, float, float]]
    appeared: list[int]
    left: list[int]


class OrcaSteps:
    """ORCA among the walkers, one sample at a time: :meth:`record` (walkers appear, are sampled,
    leave at their goals, and are steered to them), then :meth:`step`. With ``robot`` the robot is
    one more agent, placed and given its velocity before each step: the walkers avoid it, and it
    is not steered by ORCA."""

    def __init__(self, walkers: tuple[Walker, ...], p: OrcaSettings, *, robot: bool) -> None:
        pyrvo = require_pyrvo()
        vmax = max(w.speed for w in walkers)
        self.sim = pyrvo.RVOSimulator(p.sample_s, p.neighbour_distance_m, 10, 2.0, 2.0, p.radius_m, vmax)
        self.walkers, self.p = walkers, p
        self.park = [(1.0e4 + _PARK_SPACING_M * k, 1.0e4) for k in range(len(walkers))]
        self.ids = [self.sim.add_agent(list(xy)) for xy in self.park]
        for i, w in zip(self.ids, walkers, strict=True):
            self.sim.set_agent_max_speed(i, w.speed)
        self.robot = self.sim.add_agent([0.0, 0.0]) if robot else None
        self.steps = round(p.duration_s / p.sample_s)
        self.k = -1  # the last sample recorded
        self.active = [False] * len(walkers)
        self.done = [False] * len(walkers)
        self.leave = [p.duration_s] * len(walkers)

    def record(self) -> Sample:
        """The next sample ``k``, at ``k * sample_s``: where the walkers in the scene are, and which
        of them appeared and which left at it."""
        self.k += 1
        k, p, sim = self.k, self.p, self.sim
        t = k * p.sample_s
        out = Sample(t, [], [], [])
        if k > self.steps:
            return out  # the scene's duration is over: every walker has gone
        for n, (i, w) in enumerate(zip(self.ids, self.walkers, strict=True)):
            if not self.active[n] and not self.done[n] and t >= w.appear_s - 1e-9:
                self.active[n] = True
                out.appeared.append(n)
                sim.set_agent_position(i, list(w.start))
            if self.active[n]:
                x, y = sim.get_agent_position(i).to_tuple()
                out.where.append((n, float(x), float(y)))
                gx, gy = w.goal[0] - x, w.goal[1] - y
                d = math.hypot(gx, gy)
                if d < 0.1 or k == self.steps:
                    self.active[n], self.done[n], self.leave[n] = False, True, t
                    out.left.append(n)
                    sim.set_agent_position(i, list(self.park[n]))
                    sim.set_agent_pref_velocity(i, [0.0, 0.0])
                else:
                    s = min(w.speed, d / p.sample_s)
                    sim.set_agent_pref_velocity(i, [gx / d * s, gy / d * s])
        return out

    def step(self, robot: tuple[float, float, float, float, float] | None = None) -> None:
        """ORCA's step to the next sample; ``robot`` ``(x, y, vx, vy, radius)`` for the robot's agent."""
        if robot is not None and self.robot is not None:
            x, y, vx, vy, r = robot
            self.sim.set_agent_position(self.robot, [x, y])
            self.sim.set_agent_velocity(self.robot, [vx, vy])
            self.sim.set_agent_pref_velocity(self.robot, [vx, vy])
            self.sim.set_agent_radius(self.robot, r)
        self.sim.do_step()

    def agents(self) -> list[Agent]:
        """Every agent's position, velocity, preferred velocity and radius: all ORCA keeps between steps."""
        sim, out = self.sim, []
        for i in range(sim.get_num_agents()):
            x, y = sim.get_agent_position(i).to_tuple()
            vx, vy = sim.get_agent_velocity(i).to_tuple()
            px, py = sim.get_agent_pref_velocity(i).to_tuple()
            out.append((x, y, vx, vy, px, py, sim.get_agent_radius(i)))
        return out

    def restore(self, agents: list[Agent]) -> None:
        """Put back what :meth:`agents` gave (into a new simulator of the same walkers)."""
        for i, (x, y, vx, vy, px, py, r) in enumerate(agents):
            self.sim.set_agent_position(i, [x, y])
            self.sim.set_agent_velocity(i, [vx, vy])
            self.sim.set_agent_pref_velocity(i, [px, py])
            self.sim.set_agent_radius(i, r)


class ReactiveCrowd:
    """Walkers that avoid the robot as well as each other: ORCA run along with the trial, the robot
    one more agent (a ``sim.motion.LiveGroup``; ``sim.crowds.CrowdParams.reactive``).

    Each control cycle the trial loop calls :meth:`advance` with the robot's true position and
    velocity; ORCA then steps to the next sample with the robot's agent there. ORCA is reciprocal:
    each walker takes half of the avoidance of the robot, expecting the robot to take the other half,
    as in the crowd-navigation benchmarks that put the robot among ORCA walkers (C. Chen, Y. Liu,
    S. Kreiss, A. Alahi, "Crowd-robot interaction", ICRA 2019). The walkers appear, walk and leave
    as in a replay scene; between samples a walker moves linearly, and its velocity is its current
    sample interval's (the right derivative, as ``TrajectoryMotion``'s).

    A copy (``copy.deepcopy``, pickling) carries the whole state: ORCA keeps only each agent's
    position, velocity, preferred velocity and radius between steps, which are put into a new
    simulator."""

    def __init__(self, walkers: tuple[Walker, ...], params: OrcaSettings) -> None:
        self._walkers, self._params = walkers, params
        self._orca: OrcaSteps | None = None
        n, cap = len(walkers), round(params.duration_s / params.sample_s) + 2
        self._x = np.full((n, cap), PARKED_XY[0])
        self._y = np.full((n, cap), PARKED_XY[1])
        self._appear = np.array([w.appear_s for w in walkers], dtype=np.float64)
        self._leave = np.full(n, math.inf)

    # -- the state: started on first use, copied whole -------------------------------------------
    def _sim(self) -> OrcaSteps:
        if self._orca is None:
            self._orca = OrcaSteps(self._walkers, self._params, robot=True)
            self._record()
        return self._orca

    def _record(self) -> None:
        orca = self._orca
        assert orca is not None
        sample = orca.record()
        k = orca.k
        if k + 2 > self._x.shape[1]:  # a run longer than the scene: room for more (parked) samples
            grow = self._x.shape[1]
            self._x = np.hstack([self._x, np.full((self._x.shape[0], grow), PARKED_XY[0])])
            self._y = np.hstack([self._y, np.full((self._y.shape[0], grow), PARKED_XY[1])])
        for n in sample.appeared:
            if k > 0:  # held at its start just before it appears, as a trajectory holds its first sample
                self._x[n, k - 1], self._y[n, k - 1] = orca.walkers[n].start
        for n, x, y in sample.where:
            self._x[n, k], self._y[n, k] = x, y
        for n in sample.left:
            self._leave[n] = sample.t_s

    def __getstate__(self) -> dict[str, Any]:
        state = {k: v for k, v in self.__dict__.items() if k != "_orca"}
        orca = self._orca
        if orca is not None:
            keep = ("k", "active", "done", "leave")
            state["_orca_state"] = (
                {name: copy.deepcopy(getattr(orca, name)) for name in keep},
                orca.agents(),
            )
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        saved: tuple[dict[str, Any], list[Agent]] | None = state.pop("_orca_state", None)
        self.__dict__.update(state)
        self._orca = None
        if saved is not None:
            fields, agents = saved
            orca = OrcaSteps(self._walkers, self._params, robot=True)
            for name, value in fields.items():
                setattr(orca, name, value)
            orca.restore(agents)
            self._orca = orca

    # -- LiveGroup --------------------------------------------------------------------------------
    @property
    def size(self) -> int:
        """The number of walkers."""
        return len(self._walkers)

    @property
    def time_s(self) -> float:
        """The latest time the crowd can answer for (s)."""
        return self._sim().k * self._params.sample_s

    def content(self) -> dict[str, Any]:
        """What the crowd is drawn as (its walkers and settings), whatever a run has done with it: a
        campaign's content hash of a course holds this."""
        return {"walkers": self._walkers, "params": self._params}

    def fresh(self) -> ReactiveCrowd:
        """The same walkers at the scene's start."""
        return ReactiveCrowd(self._walkers, self._params)

    def advance(
        self, t_s: float, xy: tuple[float, float], velocity: tuple[float, float], radius_m: float
    ) -> None:
        """ORCA's steps until the last sample reaches ``t_s``, the robot's agent a disk of
        ``radius_m`` going at ``velocity`` (m/s) from ``xy`` (m), where it is at the crowd's time now
        (the trial loop's cycle start: with the default 10 Hz, one sample a cycle); a cycle longer
        than a sample moves the agent on at that velocity for the steps after the first."""
        orca = self._sim()
        dt = self._params.sample_s
        x, y, vx, vy = float(xy[0]), float(xy[1]), float(velocity[0]), float(velocity[1])
        k0 = orca.k
        while orca.k * dt < t_s - 1e-9:
            ahead = (orca.k - k0) * dt
            orca.step((x + vx * ahead, y + vy * ahead, vx, vy, float(radius_m)))
            self._record()

    def _where(self, times: FloatArray) -> tuple[IntArray, FloatArray]:
        dt, last = self._params.sample_s, self._sim().k
        t_max = float(np.max(times)) if times.size else 0.0
        if t_max > last * dt + 1e-9:
            raise RuntimeError(f"the reactive crowd is at {last * dt:.3f} s; asked for {t_max:.3f} s")
        f = times / dt
        i = np.clip(np.floor(f).astype(np.int64), 0, max(last - 1, 0))
        return i, f - i

    def positions_xy(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Every walker's ``x`` and ``y`` ``(K, n)`` at ``times`` ``(n,)``; parked outside its lifetime."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        i, w = self._where(t)
        j = np.minimum(i + 1, self._x.shape[1] - 1)
        x = self._x[:, i] * (1.0 - w) + self._x[:, j] * w
        y = self._y[:, i] * (1.0 - w) + self._y[:, j] * w
        alive = (self._appear[:, None] <= t) & (t < self._leave[:, None])
        return np.where(alive, x, PARKED_XY[0]), np.where(alive, y, PARKED_XY[1])

    def member_alive(self, k: int, t: float) -> bool:
        """Whether walker ``k`` is in the scene at ``t``."""
        return bool(self._appear[k] <= t < self._leave[k])

    def member_state(self, k: int, t: float) -> State:
        """``(x, y, vx, vy)`` of walker ``k`` at ``t``."""
        if not self.member_alive(k, t):
            self._where(np.array([t]))  # still refuses a time the crowd is not at
            return (*PARKED_XY, 0.0, 0.0)
        i_arr, w_arr = self._where(np.array([float(t)]))
        i, w, dt = int(i_arr[0]), float(w_arr[0]), self._params.sample_s
        x0, y0, x1, y1 = self._x[k, i], self._y[k, i], self._x[k, i + 1], self._y[k, i + 1]
        if x1 == PARKED_XY[0]:  # no next sample in the scene (not yet known, or it leaves): held
            return (float(x0), float(y0), 0.0, 0.0)
        return (
            float(x0 + w * (x1 - x0)),
            float(y0 + w * (y1 - y0)),
            float((x1 - x0) / dt),
            float((y1 - y0) / dt),
        )

    def member_points(self, k: int) -> FloatArray:
        """Walker ``k``'s start, goal and samples so far."""
        w = self._walkers[k]
        last = self._sim().k
        xs, ys = self._x[k, : last + 1], self._y[k, : last + 1]
        keep = xs != PARKED_XY[0]
        return np.vstack([np.array([w.start, w.goal]), np.column_stack([xs[keep], ys[keep]])])

    def member_max_speed_mps(self, k: int) -> float:
        """Walker ``k``'s speed (ORCA's cap on it)."""
        return self._walkers[k].speed
