"""The simulated world: walls, static obstacles and moving obstacles, queried at a time ``t``.

Shapes (:class:`Circle`, :class:`Polygon`, :func:`rectangle`) live in :mod:`omniant.sim.shapes`,
motions (:class:`PathMotion`, :class:`TrajectoryMotion`, :class:`MovingObstacle`) in
:mod:`omniant.sim.motion`; both are re-exported here. Walls are bare segments with no inside.

Obstacle numbering (``Scene.*_obstacle`` and the ``owner`` of every primitive): static obstacles are
``0 .. S-1`` in the order given, moving obstacles ``S .. S+K-1``; walls are ``-1``.

The two queries the trial loop makes every control period are built for small calls:
:meth:`World.scene_at` copies precomputed static arrays and writes only the moving rows, from
scalar motion states; :meth:`World.distance` is a compiled kernel that culls the static
primitives with the points' bounding circle (exact, see :meth:`World.distance`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from omniant.core.types import BoolArray, FloatArray, IntArray, Scene
from omniant.sim.motion import (
    Lifetime,
    LiveGroup,
    LiveMotion,
    Motion,
    MotionBatch,
    MovingObstacle,
    PathMotion,
    State,
    TrajectoryMotion,
)
from omniant.sim.shapes import (
    TABLE_ROWS,
    Circle,
    Polygon,
    Shape,
    polygon_problem,
    polygon_starts,
    primitive_table,
    rectangle,
    surface_g,
)

__all__ = [
    "Circle", "Lifetime", "Motion", "MotionBatch", "MovingObstacle", "PathMotion", "Polygon",
    "Shape", "State", "TrajectoryMotion", "World", "polygon_problem", "rectangle",
]  # fmt: skip

CULL_EPS_M = 1e-9
"""Slack (m) added to the cull thresholds so that rounding can only keep a primitive, never drop
one. An assumption about scale: coordinates well under 1e5 m, where float64 rounding of a distance
stays far below it."""


def _split(shapes: Sequence[Shape]) -> tuple[list[int], list[FloatArray], list[int], FloatArray]:
    """Indices and edge arrays of the polygons, indices and ``(C, 3)`` rows of the circles."""
    poly_idx = [i for i, s in enumerate(shapes) if isinstance(s, Polygon)]
    edges = [s.edges() for s in shapes if isinstance(s, Polygon)]
    circ_idx = [i for i, s in enumerate(shapes) if isinstance(s, Circle)]
    circles = np.array([[*s.center, s.radius] for s in shapes if isinstance(s, Circle)]).reshape(-1, 3)
    return poly_idx, edges, circ_idx, circles


def _owners(indices: Sequence[int], edges: Sequence[FloatArray]) -> IntArray:
    """Owner index of every edge ``(E,)``: ``indices[k]`` repeated ``len(edges[k])`` times."""
    return np.repeat(np.asarray(indices, dtype=np.int64), [len(e) for e in edges]).astype(np.int64)


@dataclass(frozen=True, eq=False)
class _Surfaces:
    """A primitive table (:func:`~omniant.sim.shapes.primitive_table`) with its views.

    ``cols`` ``(8, P, 1)`` for per-point queries (primitives down, points across), ``flat`` its 8
    rows as ``(P,)`` views (one point), ``rows`` as ``(P, 1)`` views. The first ``n_edges``
    columns are polygon edges, polygon ``i`` starting at ``starts[i]``.
    """

    cols: FloatArray
    flat: tuple[FloatArray, ...]
    rows: tuple[FloatArray, ...]
    n_edges: int
    n_segments: int
    starts: IntArray
    table: FloatArray

    @staticmethod
    def build(edges: Sequence[FloatArray], walls: FloatArray, circles: FloatArray) -> _Surfaces:
        table = np.ascontiguousarray(primitive_table(edges, walls, circles))
        cols = table[:, :, None]
        n_edges = sum(len(e) for e in edges)
        return _Surfaces(
            cols=cols,
            flat=tuple(table),
            rows=tuple(cols),
            n_edges=n_edges,
            n_segments=n_edges + len(walls),
            starts=polygon_starts(edges),
            table=table,
        )

    @property
    def size(self) -> int:
        return int(self.cols.shape[1])


@dataclass(frozen=True, eq=False)
class _MovingGroup:
    """Some moving obstacles' surfaces relative to their origins, for one vectorised query.

    ``owner`` ``(P,)`` maps each column to its obstacle's place in ``motions`` (``None`` when that
    is the identity: one column per obstacle, in order).
    """

    surfaces: _Surfaces
    owner: IntArray | None
    motions: MotionBatch

    @staticmethod
    def build(moving: Sequence[MovingObstacle]) -> _MovingGroup:
        pidx, edges, cidx, circles = _split([m.shape for m in moving])
        own = np.concatenate([_owners(pidx, edges), np.asarray(cidx, dtype=np.int64)])
        identity = np.array_equal(own, np.arange(len(moving)))
        surfaces = _Surfaces.build(edges, np.zeros((0, 4)), circles)
        return _MovingGroup(surfaces, None if identity else own, MotionBatch(tuple(m.motion for m in moving)))


class World:
    """Walls ``(M, 4)`` plus static and moving obstacles; see the module docstring for numbering.

    Signed distance: the magnitude is the distance to the nearest surface (wall, obstacle boundary),
    the sign negative when the point lies inside any solid obstacle. Outside every obstacle that is
    the exact distance; inside overlapping obstacles it may be smaller in magnitude than the true
    depth (any negative value is a collision either way).

    Everything a query needs is packed once here; nothing changes afterwards, so queries are pure
    functions of their input (and a world may be shared between threads). The exception is a world
    with a :class:`LiveGroup` (walkers that react to the robot, ``sim.orca.ReactiveCrowd``): its
    run moves it on with :meth:`advance`, and it answers only for times up to there. Such a world
    belongs to one run.
    """

    def __init__(
        self, walls: ArrayLike, static: Sequence[Shape] = (), moving: Sequence[MovingObstacle] = ()
    ) -> None:
        self.walls: FloatArray = np.asarray(walls, dtype=np.float64).reshape(-1, 4).copy()
        self.static_shapes: tuple[Shape, ...] = tuple(static)
        self.moving: tuple[MovingObstacle, ...] = tuple(moving)
        n_static, n_moving = len(self.static_shapes), len(self.moving)
        s_pidx, s_edges, s_cidx, s_circles = _split(self.static_shapes)
        m_pidx, m_edges, m_cidx, m_circles = _split([m.shape for m in self.moving])
        # distance: static surfaces in world coordinates, moving ones relative to their origins;
        # the members of a live group (disks) apart, the group giving all their origins at once
        self._static = _Surfaces.build(s_edges, self.walls, s_circles)
        fixed = [m for m in self.moving if not isinstance(m.motion, LiveMotion)]
        self._moving_all = _MovingGroup.build(fixed)
        self.live: LiveGroup | None = None
        self._live_disks = np.zeros((0, 3))  # per member: its disk's centre relative to its origin, radius
        members = [(m.motion, m.shape) for m in self.moving if isinstance(m.motion, LiveMotion)]
        if members:
            group = self.live = members[0][0].group
            if any(motion.group is not group for motion, _ in members):
                raise ValueError("a world takes one live group; these movers belong to two")
            if sorted(motion.index for motion, _ in members) != list(range(group.size)):
                raise ValueError("a live group's members must each be in the world once")
            disks = {}
            for motion, shape in members:
                if not isinstance(shape, Circle):
                    raise ValueError("a live group's members are disks (Circle shapes)")
                disks[motion.index] = (shape.center[0], shape.center[1], shape.radius)
            self._live_disks = np.array([disks[k] for k in range(group.size)], dtype=np.float64)
        own = self._moving_all.owner
        self._owner = np.arange(len(fixed), dtype=np.int64) if own is None else np.ascontiguousarray(own)
        # the kernel's empty arguments (a world without movers, distance_static)
        self._no_rows = np.zeros((TABLE_ROWS, 0))
        self._no_starts = np.zeros(0, dtype=np.int64)
        self._no_origins = np.zeros((0, 0))
        # scene: static rows first, then the moving templates, which scene_at shifts in copies
        self._motions: tuple[Motion, ...] = tuple(m.motion for m in self.moving)
        self._scene_segments = np.vstack([self.walls, *s_edges, *m_edges])
        self._scene_circles = np.vstack([s_circles, m_circles])
        self._scene_segment_owner = np.concatenate(
            [np.full(len(self.walls), -1), _owners(s_pidx, s_edges), _owners(m_pidx, m_edges) + n_static]
        ).astype(np.int64)
        self._scene_circle_owner = np.concatenate(
            [np.asarray(s_cidx, dtype=np.int64), np.asarray(m_cidx, dtype=np.int64) + n_static]
        )
        # per moving obstacle: its rows in the scene, (first, stop) segments and (first, stop) circles
        first_seg, first_circ = len(self.walls) + sum(len(e) for e in s_edges), len(s_circles)
        seg_of, circ_of = dict(zip(m_pidx, m_edges, strict=True)), {k: i for i, k in enumerate(m_cidx)}
        rows: list[tuple[int, int, int, int]] = []
        for k in range(n_moving):
            a = first_seg + sum(len(seg_of[j]) for j in m_pidx if j < k)
            b = a + (len(seg_of[k]) if k in seg_of else 0)
            c = first_circ + circ_of[k] if k in circ_of else 0
            rows.append((a, b, c, c + 1 if k in circ_of else c))
        self._scene_rows: tuple[tuple[int, int, int, int], ...] = tuple(rows)

    def advance(
        self, t_s: float, xy: tuple[float, float], velocity: tuple[float, float], radius_m: float
    ) -> None:
        """Move a live group on to time ``t_s`` with the robot at ``xy`` (m) going at ``velocity``
        (m/s, world frame), a disk of ``radius_m``: what the trial loop calls once a cycle, before
        it asks for that cycle's times. Nothing for a world without a live group."""
        if self.live is not None:
            self.live.advance(t_s, xy, velocity, radius_m)

    def _live_distance(self, p: FloatArray, t: FloatArray | None, d: FloatArray) -> FloatArray:
        """``d`` lowered to the signed distance to a live group's disks where they are nearer."""
        if self.live is None or t is None:
            return d
        ox, oy = self.live.positions_xy(np.ascontiguousarray(t, dtype=np.float64))
        c = self._live_disks
        g = np.hypot(p[None, :, 0] - ox - c[:, 0:1], p[None, :, 1] - oy - c[:, 1:2]) - c[:, 2:3]
        out: FloatArray = np.minimum(d, g.min(axis=0))
        return out

    # -- geometry at one instant -------------------------------------------------------------------
    def scene_at(self, t: float) -> Scene:
        """Every surface at time ``t``: segments are walls, then static polygon edges, then moving
        ones; circles static then moving; with per-primitive world velocity and owner index.

        Every array of the returned scene is the scene's own (a fresh copy), so callers may keep
        or modify it.
        """
        seg, circ = self._scene_segments.copy(), self._scene_circles.copy()
        seg_v, circ_v = np.zeros((seg.shape[0], 2)), np.zeros((circ.shape[0], 2))
        t = float(t)
        for motion, (a, b, c, d) in zip(self._motions, self._scene_rows, strict=True):
            x, y, vx, vy = motion.state(t)
            if b > a:
                block = seg[a:b]
                block[:, 0::2] += x
                block[:, 1::2] += y
                seg_v[a:b] = (vx, vy)
            if d > c:
                circ[c, 0] += x
                circ[c, 1] += y
                circ_v[c, 0] = vx
                circ_v[c, 1] = vy
        return Scene(
            segments=seg,
            circles=circ,
            segment_velocity=seg_v,
            circle_velocity=circ_v,
            segment_obstacle=self._scene_segment_owner.copy(),
            circle_obstacle=self._scene_circle_owner.copy(),
        )

    def moving_shapes_at(self, t: float) -> list[Shape]:
        """The shapes in world coordinates of the moving obstacles in the scene at time ``t`` (for
        plotting: not those outside their lifetime)."""
        return [m.shape_at(t) for m in self.moving if m.alive(t)]

    # -- signed distance ---------------------------------------------------------------------------
    def distance_static(self, points: ArrayLike, *, cull: bool = True) -> FloatArray:
        """Signed distance ``(n,)`` from points ``(n, 2)`` to walls and static obstacles (``+inf`` if
        there are none). ``cull`` as in :meth:`distance`."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return self._culled(p, None) if cull else self._unculled(p, None)

    def distance(self, points: ArrayLike, times: ArrayLike, *, cull: bool = True) -> FloatArray:
        """Signed distance ``(n,)`` from each point ``(n, 2)`` to every surface at that point's own time
        (``times`` ``(n,)`` or a scalar). A moving obstacle is queried in its own frame: the point
        minus the obstacle's origin at that time.

        ``cull=False`` evaluates every primitive for every point, ``O(P n)``, in numpy; the
        default is a compiled kernel (``sim.world_kernels``) that culls the static primitives
        first and gives the same result, bit for bit (tested against the numpy twin). Let ``c``
        be the centre of the points' bounding box and ``R`` its half-diagonal (``|p - c| <= R``
        for every point), ``m`` the distance from ``c`` to the nearest static surface. Distances
        are 1-Lipschitz in the point, so:

        - a static primitive farther than ``m + 2R`` from ``c`` is farther from every point than
          the nearest one: only the others are evaluated per point;
        - when ``m > R``, no point lies on a static boundary, so each lies inside the static
          solids ``c`` lies in: insideness is ``c``'s;
        - moving obstacles (a few primitives each) are evaluated for every point, in the frame of
          their origin at the point's time.

        When some static surface is within ``R`` of ``c`` (a point touching it) every static
        primitive is evaluated for every point. Cost ``O(P + k n + Q n)`` with ``k`` surviving
        static primitives and ``Q`` moving ones; for the trial loop's substeps of one period, a
        few centimetres apart, ``k`` is 1 to 3.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        t = None
        if self.moving:
            t = np.asarray(times, dtype=np.float64)
            if t.shape != (p.shape[0],):
                t = np.full(p.shape[0], float(t)) if t.ndim == 0 else np.broadcast_to(t, (p.shape[0],))
        d = self._culled(p, t) if cull else self._unculled(p, t)
        return self._live_distance(p, t, d)

    def _unculled(self, p: FloatArray, t: FloatArray | None) -> FloatArray:
        """Every primitive for every point: points ``p`` ``(n, 2)``, times ``t`` ``(n,)`` or ``None``
        (static surfaces only)."""
        px, py = p[None, :, 0], p[None, :, 1]
        gs: list[FloatArray] = []
        insides: list[BoolArray] = []
        st = self._static
        if st.size:
            g, parity = surface_g(st.rows, px, py, st.n_edges, st.starts)
            gs.append(g)
            if parity is not None:
                insides.append(np.logical_or.reduce(parity, axis=0))
        if t is not None and self._moving_all.surfaces.size:
            g, parity = self._moving_g(self._moving_all, px, py, t)
            gs.append(g)
            if parity is not None:
                insides.append(np.logical_or.reduce(parity, axis=0))
        if not gs:
            return np.full(p.shape[0], np.inf)
        g_all = gs[0] if len(gs) == 1 else np.concatenate(gs)
        d: FloatArray = np.minimum.reduce(np.abs(g_all), axis=0)
        inside = np.minimum.reduce(g_all, axis=0) < 0.0
        for more in insides:
            inside |= more
        np.negative(d, out=d, where=inside)
        return d

    @staticmethod
    def _moving_g(
        group: _MovingGroup, px: FloatArray, py: FloatArray, t: FloatArray, parity: bool = True
    ) -> tuple[FloatArray, BoolArray | None]:
        """``g`` ``(P, n)`` of a group's surfaces for points ``(1, n)`` at times ``(n,)``, and with
        ``parity`` the crossing parity of its polygons."""
        ox, oy = group.motions.positions_xy(t)
        if group.owner is not None:
            ox, oy = ox[group.owner], oy[group.owner]
        s = group.surfaces
        n_cross = s.n_edges if parity else 0
        return surface_g(s.rows, px - ox, py - oy, n_cross, s.starts, s.n_segments == 0)

    def _culled(self, p: FloatArray, t: FloatArray | None) -> FloatArray:
        """:meth:`_unculled`'s result by the compiled kernel (``world_kernels.distance``, loaded on
        first use), which culls the static primitives as :meth:`distance` says."""
        from omniant.sim import world_kernels  # first use: compiles or loads numba's cache

        n = p.shape[0]
        px, py = np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1])
        st, mv = self._static, self._moving_all
        if t is not None and mv.surfaces.size:
            ox, oy = mv.motions.positions_xy(t)
            mrows, m_edges, m_starts, owner = (
                mv.surfaces.table,
                mv.surfaces.n_edges,
                mv.surfaces.starts,
                self._owner,
            )
        else:
            ox = oy = self._no_origins
            mrows, m_edges, m_starts, owner = self._no_rows, 0, self._no_starts, self._no_starts
        out = np.empty(n)
        gc, keep = np.empty(st.size), np.empty(st.size, dtype=np.int64)  # the kernel's scratch
        world_kernels.distance(
            px, py, st.table, st.n_edges, st.starts, mrows, m_edges, m_starts, owner,
            np.ascontiguousarray(ox), np.ascontiguousarray(oy), CULL_EPS_M, gc, keep, out,
        )  # fmt: skip
        return out

    # -- plotting helpers --------------------------------------------------------------------------
    @property
    def arena_bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` enclosing the walls, static shapes and every moving obstacle's
        shape at its path points or trajectory samples; ``(0, 0, 0, 0)`` for an empty world."""
        boxes = [s.bounds() for s in self.static_shapes]
        boxes += [(w[0], w[1], w[2], w[3]) for w in self.walls]
        boxes += [(w[2], w[3], w[0], w[1]) for w in self.walls]
        for m in self.moving:
            b = m.shape.bounds()
            boxes += [(b[0] + x, b[1] + y, b[2] + x, b[3] + y) for x, y in m.motion.points]
        if not boxes:
            return (0.0, 0.0, 0.0, 0.0)
        arr = np.array(boxes, dtype=np.float64)
        lo, hi = arr[:, :2].min(axis=0), arr[:, 2:].max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
