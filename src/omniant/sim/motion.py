"""Motions of moving obstacles: where an obstacle's origin is, and how fast it goes, at a time ``t``.

:class:`PathMotion` runs along a polyline at constant speed (looping or bouncing);
:class:`TrajectoryMotion` interpolates timestamped samples linearly; :class:`Lifetime` limits either
to the time between an obstacle's appearing and its leaving. A :class:`MovingObstacle` is a
shape given relative to its own origin plus one of these motions; obstacles translate, they never
rotate.

Those are fixed in advance. A :class:`LiveMotion` is not: it is one member of a :class:`LiveGroup`
(a crowd whose walkers also avoid the robot, ``sim.orca.ReactiveCrowd``) whose motion is computed
as the trial runs, from the robot's state. A course holds the group as drawn, at its start; every
world built from the course gets a fresh copy (:func:`fresh_movers`), which its run advances
(``World.advance``) and which answers only for the times it has been advanced to.

Every motion answers in two ways: vectorised over ``(n,)`` times (:meth:`positions_xy`,
:meth:`positions`, :meth:`velocities`), which the world's distance query uses for the physics
substeps of a control period, and for one time in plain Python floats (:meth:`state`), which is
what building a scene at one instant needs; numpy's per-call overhead would dominate there.

Over 400 lines because the world dispatches on these types: every kind of motion it takes, fixed
and live, and the batch that packs the fixed ones for its compiled kernel, belong together.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Literal, Protocol, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from omniant.core.types import FloatArray, IntArray
from omniant.sim.shapes import Shape

State: TypeAlias = tuple[float, float, float, float]
"""``(x, y, vx, vy)`` of an obstacle's origin at one time (m, m/s)."""


class _Queries:
    """``positions``, ``position`` and ``velocity`` of a motion, from its ``positions_xy`` and
    ``state`` (which every motion defines)."""

    def positions_xy(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        raise NotImplementedError

    def state(self, t: float) -> State:
        raise NotImplementedError

    def positions(self, times: ArrayLike) -> FloatArray:
        """Origin positions ``(n, 2)`` at ``times`` ``(n,)``."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64)).reshape(-1)
        x, y = self.positions_xy(t)
        return np.stack([x, y], axis=-1)

    def position(self, t: float) -> FloatArray:
        """Origin position ``(2,)`` at time ``t``."""
        x, y, _, _ = self.state(float(t))
        return np.array([x, y])

    def velocity(self, t: float) -> FloatArray:
        """Origin velocity ``(2,)`` at time ``t``."""
        _, _, vx, vy = self.state(float(t))
        return np.array([vx, vy])


@dataclass(frozen=True, eq=False)
class PathMotion(_Queries):
    """Constant-speed motion along the polyline ``points`` (P, 2), P >= 2, starting at ``points[0]``.

    ``loop`` closes the path (last point back to the first) and goes round; ``bounce`` runs to the
    end and back. Before ``start_time_s`` the origin holds at ``points[0]``. With arc length ``s(t) =
    speed * max(t - t0, 0)`` and path length ``L``: loop uses ``s mod L``, bounce folds ``s mod 2L``
    back onto ``[0, L]`` (``2L - s`` on the way back: a triangle wave).
    """

    points: FloatArray
    speed_mps: float
    mode: Literal["loop", "bounce"] = "loop"
    start_time_s: float = 0.0
    _cum: FloatArray = field(init=False, repr=False)
    _dirs: FloatArray = field(init=False, repr=False)
    _xs: FloatArray = field(init=False, repr=False)
    _ys: FloatArray = field(init=False, repr=False)
    _cum_list: list[float] = field(init=False, repr=False)
    _pts_list: list[tuple[float, float]] = field(init=False, repr=False)
    _dirs_list: list[tuple[float, float]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2 or not np.all(np.isfinite(p)):
            raise ValueError(f"PathMotion needs at least 2 finite [x, y] points, got shape {p.shape}")
        if self.mode not in ("loop", "bounce"):
            raise ValueError(f"PathMotion mode must be 'loop' or 'bounce', got {self.mode!r}")
        if not (np.isfinite(self.speed_mps) and self.speed_mps > 0.0):
            raise ValueError(f"PathMotion speed must be > 0, got {self.speed_mps}")
        if self.mode == "loop":
            p = np.vstack([p, p[:1]])
        steps = np.diff(p, axis=0)
        lengths = np.hypot(steps[:, 0], steps[:, 1])
        if np.any(lengths < 1e-12):
            raise ValueError("PathMotion: two consecutive points coincide (zero-length leg)")
        cum = np.concatenate([[0.0], np.cumsum(lengths)])
        dirs = steps / lengths[:, None]
        setattr_ = object.__setattr__
        setattr_(self, "points", p if self.mode == "bounce" else p[:-1])
        setattr_(self, "speed_mps", float(self.speed_mps))
        setattr_(self, "start_time_s", float(self.start_time_s))
        setattr_(self, "_cum", cum)
        setattr_(self, "_dirs", dirs)
        setattr_(self, "_xs", p[:, 0].copy())  # the closed polyline's vertices, one per entry of _cum
        setattr_(self, "_ys", p[:, 1].copy())
        setattr_(self, "_cum_list", cum.tolist())
        setattr_(self, "_pts_list", [(float(x), float(y)) for x, y in p])
        setattr_(self, "_dirs_list", [(float(x), float(y)) for x, y in dirs])

    @property
    def length_m(self) -> float:
        """Length of one traversal (for loop, including the closing leg)."""
        return float(self._cum[-1])

    @property
    def max_speed_mps(self) -> float:
        """Upper bound of the origin's speed (m/s): ``|p(t1) - p(t2)| <= max_speed * |t1 - t2|``."""
        return self.speed_mps

    def _arc(self, t: FloatArray) -> FloatArray:
        """Arc length ``s`` ``(n,)`` travelled at times ``t`` ``(n,)``, modulo one lap (loop: ``L``;
        bounce: ``2L``, there and back, not folded yet)."""
        s = t - self.start_time_s
        np.maximum(s, 0.0, out=s)
        s *= self.speed_mps
        length = float(self._cum[-1])
        np.fmod(s, length if self.mode == "loop" else 2.0 * length, out=s)  # s >= 0: equals mod
        return s

    def positions_xy(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Origin coordinates ``x`` ``(n,)`` and ``y`` ``(n,)`` at float64 ``times`` ``(n,)``.

        The vectorised core of :meth:`positions`: ``p(s)`` by linear interpolation in the cumulative
        arc lengths, or ``p0 + s u`` directly for a one-leg bounce; a bounce folds ``s`` onto
        ``[0, L]`` as ``min(s, 2L - s)``.
        """
        s = self._arc(times)
        if self.mode == "bounce":
            np.minimum(s, 2.0 * float(self._cum[-1]) - s, out=s)
            if self._dirs.shape[0] == 1:
                ux, uy = self._dirs_list[0]
                x0, y0 = self._pts_list[0]
                x = s * ux
                x += x0
                y = s * uy
                y += y0
                return x, y
        return np.interp(s, self._cum, self._xs), np.interp(s, self._cum, self._ys)

    def velocities(self, times: ArrayLike) -> FloatArray:
        """Origin velocities ``(n, 2)`` (the right derivative at a corner; zero before the start)."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64)).reshape(-1)
        s = self._arc(t)
        length = float(self._cum[-1])
        sign = np.ones_like(s)
        if self.mode == "bounce":
            going_back = s > length
            s = np.where(going_back, 2.0 * length - s, s)
            sign[going_back] = -1.0
        n_legs = self._dirs.shape[0]
        # going forward a leg starts at its first vertex; going back the leg ends at its last vertex
        right, left = np.searchsorted(self._cum, s, "right"), np.searchsorted(self._cum, s, "left")
        side = np.where(sign > 0, right, left)
        leg = np.clip(side - 1, 0, n_legs - 1)
        v = self._dirs[leg] * (self.speed_mps * sign)[:, None]
        return np.where((t >= self.start_time_s)[:, None], v, 0.0)

    def state(self, t: float) -> State:
        """``(x, y, vx, vy)`` of the origin at one time ``t``, in Python floats (same rules as the
        vectorised methods: hold before the start, right derivative at a corner)."""
        tau = t - self.start_time_s
        if not tau >= 0.0:
            x0, y0 = self._pts_list[0]
            return (x0, y0, 0.0, 0.0)
        cum = self._cum_list
        length = cum[-1]
        s = (self.speed_mps * tau) % (length if self.mode == "loop" else 2.0 * length)
        speed = self.speed_mps
        if s > length:  # bounce, on the way back
            s = 2.0 * length - s
            speed = -speed
            leg = bisect.bisect_left(cum, s) - 1
        else:
            leg = bisect.bisect_right(cum, s) - 1
        leg = min(max(leg, 0), len(self._dirs_list) - 1)
        (x0, y0), (ux, uy) = self._pts_list[leg], self._dirs_list[leg]
        ds = s - cum[leg]
        return (x0 + ds * ux, y0 + ds * uy, speed * ux, speed * uy)


@dataclass(frozen=True, eq=False)
class TrajectoryMotion(_Queries):
    """Timestamped samples ``times`` (T,) strictly increasing, ``points`` (T, 2), linearly interpolated;
    held at the first sample before it and at the last after it (zero velocity there)."""

    times: FloatArray
    points: FloatArray
    _xs: FloatArray = field(init=False, repr=False)
    _ys: FloatArray = field(init=False, repr=False)
    _slopes: FloatArray = field(init=False, repr=False)
    _t_list: list[float] = field(init=False, repr=False)
    _p_list: list[tuple[float, float]] = field(init=False, repr=False)
    _v_list: list[tuple[float, float]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=np.float64).reshape(-1)
        p = np.asarray(self.points, dtype=np.float64)
        if p.shape != (t.shape[0], 2) or t.shape[0] < 1:
            raise ValueError(f"TrajectoryMotion needs T >= 1 times, (T, 2) points; got {t.shape}, {p.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))) or np.any(np.diff(t) <= 0.0):
            raise ValueError("TrajectoryMotion times must be finite and strictly increasing")
        slopes = np.diff(p, axis=0) / np.diff(t)[:, None]
        setattr_ = object.__setattr__
        setattr_(self, "times", t)
        setattr_(self, "points", p)
        setattr_(self, "_xs", p[:, 0].copy())
        setattr_(self, "_ys", p[:, 1].copy())
        setattr_(self, "_slopes", slopes)
        setattr_(self, "_t_list", t.tolist())
        setattr_(self, "_p_list", [(float(x), float(y)) for x, y in p])
        setattr_(self, "_v_list", [(float(x), float(y)) for x, y in slopes])

    @property
    def max_speed_mps(self) -> float:
        """Upper bound of the origin's speed (m/s): the fastest sample interval's."""
        s = self._slopes
        return float(np.hypot(s[:, 0], s[:, 1]).max()) if s.shape[0] else 0.0

    def positions_xy(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Origin coordinates ``x`` ``(n,)`` and ``y`` ``(n,)`` at float64 ``times`` ``(n,)``."""
        return np.interp(times, self.times, self._xs), np.interp(times, self.times, self._ys)

    def velocities(self, times: ArrayLike) -> FloatArray:
        """Origin velocities ``(n, 2)``: the slope of the sample interval holding ``t`` (right derivative)."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64)).reshape(-1)
        if self.times.shape[0] < 2:
            return np.zeros((t.shape[0], 2))
        k = np.clip(np.searchsorted(self.times, t, "right") - 1, 0, self._slopes.shape[0] - 1)
        inside = (t >= self.times[0]) & (t < self.times[-1])
        return np.where(inside[:, None], self._slopes[k], 0.0)

    def state(self, t: float) -> State:
        """``(x, y, vx, vy)`` of the origin at one time ``t``, in Python floats."""
        ts = self._t_list
        if not t > ts[0]:
            x, y = self._p_list[0]
            return (x, y, *(self._v_list[0] if t == ts[0] and len(ts) > 1 else (0.0, 0.0)))
        if t >= ts[-1]:
            x, y = self._p_list[-1]
            return (x, y, 0.0, 0.0)
        k = bisect.bisect_right(ts, t) - 1
        (x0, y0), (x1, y1) = self._p_list[k], self._p_list[k + 1]
        w = (t - ts[k]) / (ts[k + 1] - ts[k])
        vx, vy = self._v_list[k]
        return (x0 + w * (x1 - x0), y0 + w * (y1 - y0), vx, vy)


PARKED_XY = (1.0e4, 1.0e4)
"""Where an obstacle is outside its lifetime: 10 km away, beyond every sensor and every course."""


@dataclass(frozen=True, eq=False)
class Lifetime(_Queries):
    """``motion`` while ``appear_s <= t < leave_s``; outside that the obstacle is gone: parked at
    :data:`PARKED_XY`, still. A walker that enters a scene and leaves it, or a door that opens.

    The jump in and out is not a motion with a bounded speed: :meth:`jumps` tells the world's
    distance culling (which bounds how far an obstacle can go in a time) where it must not trust
    ``max_speed_mps``."""

    motion: PathMotion | TrajectoryMotion
    appear_s: float = 0.0
    leave_s: float = float("inf")

    def __post_init__(self) -> None:
        if not (self.appear_s >= 0.0 and self.leave_s > self.appear_s):
            raise ValueError(f"Lifetime needs 0 <= appear_s < leave_s, got {self.appear_s}, {self.leave_s}")

    @property
    def points(self) -> FloatArray:
        """The inner motion's path points or trajectory samples (where the obstacle can be)."""
        return self.motion.points

    @property
    def max_speed_mps(self) -> float:
        """The inner motion's speed bound (between the jumps)."""
        return self.motion.max_speed_mps

    def jumps(self, t0: float, t1: float) -> bool:
        """Whether the obstacle appears or leaves at some time in ``[t0, t1]``."""
        return t0 <= self.appear_s <= t1 or t0 <= self.leave_s <= t1

    def alive(self, t: float) -> bool:
        """Whether the obstacle is in the scene at time ``t``."""
        return self.appear_s <= t < self.leave_s

    def positions_xy(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Origin coordinates ``x``, ``y`` ``(n,)`` at ``times`` ``(n,)``; parked outside the lifetime."""
        x, y = self.motion.positions_xy(times)
        gone = (times < self.appear_s) | (times >= self.leave_s)
        return np.where(gone, PARKED_XY[0], x), np.where(gone, PARKED_XY[1], y)

    def velocities(self, times: ArrayLike) -> FloatArray:
        """Origin velocities ``(n, 2)``; zero outside the lifetime."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64)).reshape(-1)
        gone = (t < self.appear_s) | (t >= self.leave_s)
        return np.where(gone[:, None], 0.0, self.motion.velocities(t))

    def state(self, t: float) -> State:
        """``(x, y, vx, vy)`` at one time ``t``."""
        if self.appear_s <= t < self.leave_s:
            return self.motion.state(t)
        return (*PARKED_XY, 0.0, 0.0)


class LiveGroup(Protocol):
    """Obstacles whose motion depends on the robot, computed as a run goes (``sim.orca.ReactiveCrowd``).

    A group answers for times up to :attr:`time_s`, how far it has been advanced, and raises
    ``RuntimeError`` beyond (a programming error: the run advances its world before it asks)."""

    @property
    def time_s(self) -> float:
        """The latest time the group can answer for (s)."""
        ...

    @property
    def size(self) -> int:
        """The number of members."""
        ...

    def fresh(self) -> LiveGroup:
        """The same group at its start, with nothing of any run: what a new world gets."""
        ...

    def advance(
        self, t_s: float, xy: tuple[float, float], velocity: tuple[float, float], radius_m: float
    ) -> None:
        """Go on to time ``t_s`` with the robot at ``xy`` (m), moving at ``velocity`` (m/s, world frame),
        a disk of ``radius_m``; nothing if the group is there already."""
        ...

    def positions_xy(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Every member's origin ``x`` and ``y`` ``(K, n)`` at ``times`` ``(n,)``; parked
        (:data:`PARKED_XY`) outside its lifetime."""
        ...

    def member_state(self, k: int, t: float) -> State:
        """``(x, y, vx, vy)`` of member ``k`` at ``t``."""
        ...

    def member_alive(self, k: int, t: float) -> bool:
        """Whether member ``k`` is in the scene at ``t``."""
        ...

    def member_points(self, k: int) -> FloatArray:
        """Where member ``k`` can be, as far as is known: ``(m, 2)`` points."""
        ...

    def member_max_speed_mps(self, k: int) -> float:
        """Member ``k``'s speed bound (m/s)."""
        ...


@dataclass(frozen=True, eq=False)
class LiveMotion(_Queries):
    """Member ``index`` of ``group``: its motion as the group computes it (see the module docstring)."""

    group: LiveGroup
    index: int

    @property
    def points(self) -> FloatArray:
        """Where the member can be, as far as is known (its path so far, its start and its goal)."""
        return self.group.member_points(self.index)

    @property
    def max_speed_mps(self) -> float:
        """The member's speed bound (m/s)."""
        return self.group.member_max_speed_mps(self.index)

    def alive(self, t: float) -> bool:
        """Whether the member is in the scene at ``t``."""
        return self.group.member_alive(self.index, t)

    def positions_xy(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Origin coordinates ``x``, ``y`` ``(n,)`` at ``times`` ``(n,)``."""
        x, y = self.group.positions_xy(np.asarray(times, dtype=np.float64).reshape(-1))
        return x[self.index], y[self.index]

    def state(self, t: float) -> State:
        """``(x, y, vx, vy)`` at one time ``t``."""
        return self.group.member_state(self.index, t)


def fresh_movers(moving: tuple[MovingObstacle, ...]) -> tuple[MovingObstacle, ...]:
    """``moving`` with every :class:`LiveGroup` replaced by a fresh copy at its start (one copy per
    group, shared by its members), for a new world; the other obstacles as they are."""
    copies: dict[int, LiveGroup] = {}
    out = []
    for m in moving:
        if isinstance(m.motion, LiveMotion):
            g = m.motion.group
            if id(g) not in copies:
                copies[id(g)] = g.fresh()
            out.append(MovingObstacle(m.shape, LiveMotion(copies[id(g)], m.motion.index)))
        else:
            out.append(m)
    return tuple(out)


Motion: TypeAlias = PathMotion | TrajectoryMotion | Lifetime | LiveMotion


@dataclass(frozen=True, eq=False)
class MovingObstacle:
    """``shape`` given relative to the obstacle's origin, which ``motion`` places in the world."""

    shape: Shape
    motion: Motion

    def shape_at(self, t: float) -> Shape:
        """The shape in world coordinates at time ``t``."""
        return self.shape.translated(self.motion.position(t))

    def alive(self, t: float) -> bool:
        """Whether the obstacle is in the scene at time ``t`` (always, without a :class:`Lifetime` or
        a :class:`LiveMotion`)."""
        return not isinstance(self.motion, Lifetime | LiveMotion) or self.motion.alive(t)


@dataclass(frozen=True, eq=False)
class MotionBatch:
    """Several motions evaluated at the same times: :meth:`positions_xy` gives ``(K, n)`` arrays.

    One call of a compiled kernel (``sim.motion_kernels.positions``, loaded on first use) for all
    ``K`` motions, with the same IEEE operations as each motion's own ``positions_xy`` (its numpy
    twin; the two are held equal, bit for bit, in ``tests/sim/test_motion_kernels.py``).
    """

    motions: tuple[Motion, ...]
    _packed: tuple[FloatArray, IntArray, FloatArray, FloatArray, FloatArray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        rows, knots, xs, ys, offsets = [], [], [], [], [0]
        for m in self.motions:
            if isinstance(m, LiveMotion):
                raise ValueError(
                    "MotionBatch packs motions fixed in advance; a LiveMotion's group answers itself"
                )
            appear, leave = (m.appear_s, m.leave_s) if isinstance(m, Lifetime) else (-math.inf, math.inf)
            inner = m.motion if isinstance(m, Lifetime) else m
            if isinstance(inner, PathMotion):
                one_leg = inner.mode == "bounce" and inner._dirs.shape[0] == 1
                ux, uy = inner._dirs_list[0]
                rows.append([0.0, inner.start_time_s, inner.speed_mps, float(inner.mode == "bounce"),
                             inner.length_m, float(one_leg), ux, uy, appear, leave])  # fmt: skip
                knots.append(inner._cum)
            else:
                rows.append([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, appear, leave])
                knots.append(inner.times)
            xs.append(inner._xs)
            ys.append(inner._ys)
            offsets.append(offsets[-1] + knots[-1].shape[0])
        packed = (
            np.array(rows, dtype=np.float64).reshape(-1, 10),
            np.array(offsets, dtype=np.int64),
            np.concatenate([np.zeros(0), *knots]),
            np.concatenate([np.zeros(0), *xs]),
            np.concatenate([np.zeros(0), *ys]),
        )
        object.__setattr__(self, "_packed", packed)

    def positions_xy(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Origin coordinates ``x`` ``(K, n)`` and ``y`` ``(K, n)`` at float64 ``times`` ``(n,)``."""
        from omniant.sim import motion_kernels  # first use: compiles or loads numba's cache

        t = np.ascontiguousarray(times, dtype=np.float64)
        params, offsets, knots, xs, ys = self._packed
        x, y = np.empty((params.shape[0], t.shape[0])), np.empty((params.shape[0], t.shape[0]))
        motion_kernels.positions(t, params, offsets, knots, xs, ys, PARKED_XY[0], PARKED_XY[1], x, y)
        return x, y
