"""The simulated world: walls, static obstacles and moving obstacles, queried at a time ``t``.

Shapes (:class:`Circle`, :class:`Polygon`, :func:`rectangle`) live in :mod:`omniant.sim.shapes`,
motions (:class:`PathMotion`, :class:`TrajectoryMotion`, :class:`MovingObstacle`) in
:mod:`omniant.sim.motion`; both are re-exported here. Walls are bare segments with no inside.

Obstacle numbering (``Scene.*_obstacle`` and the ``owner`` of every primitive): static obstacles are
``0 .. S-1`` in the order given, moving obstacles ``S .. S+K-1``; walls are ``-1``.

The two queries the trial loop makes every control period are built for small calls:
:meth:`World.scene_at` copies precomputed static arrays and writes only the moving rows, from
scalar motion states; :meth:`World.distance` culls the static primitives with the points' bounding
circle before it broadcasts (exact, see :meth:`World.distance`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from omniant.core.types import BoolArray, FloatArray, IntArray, Scene
from omniant.sim.motion import (
    Lifetime,
    Motion,
    MotionBatch,
    MovingObstacle,
    PathMotion,
    State,
    TrajectoryMotion,
)
from omniant.sim.shapes import (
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

    @staticmethod
    def build(edges: Sequence[FloatArray], walls: FloatArray, circles: FloatArray) -> _Surfaces:
        cols = primitive_table(edges, walls, circles)[:, :, None]
        n_edges = sum(len(e) for e in edges)
        return _Surfaces(
            cols=cols,
            flat=tuple(cols[:, :, 0]),
            rows=tuple(cols),
            n_edges=n_edges,
            n_segments=n_edges + len(walls),
            starts=polygon_starts(edges),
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


def _bounding_circle(shape: Shape) -> tuple[float, float, float]:
    """``(x, y, r)`` of a disk holding ``shape``: the circle itself, or around a polygon's box centre."""
    if isinstance(shape, Circle):
        return (float(shape.center[0]), float(shape.center[1]), shape.radius)
    x0, y0, x1, y1 = shape.bounds()
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    return (cx, cy, float(np.hypot(shape.vertices[:, 0] - cx, shape.vertices[:, 1] - cy).max()))


class World:
    """Walls ``(M, 4)`` plus static and moving obstacles; see the module docstring for numbering.

    Signed distance: the magnitude is the distance to the nearest surface (wall, obstacle boundary),
    the sign negative when the point lies inside any solid obstacle. Outside every obstacle that is
    the exact distance; inside overlapping obstacles it may be smaller in magnitude than the true
    depth (any negative value is a collision either way).

    Everything a query needs is packed once here. The only state that changes afterwards is a memo
    of the primitive tables for the subsets of moving obstacles that :meth:`distance` has had to
    evaluate (at most ``2^K``); it holds no results, so queries stay pure functions of their input.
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
        # distance: static surfaces in world coordinates, moving ones relative to their origins
        self._static = _Surfaces.build(s_edges, self.walls, s_circles)
        self._polygon_boxes = [s.bounds() for s in self.static_shapes if isinstance(s, Polygon)]
        self._moving_all = _MovingGroup.build(self.moving)
        self._moving_groups: dict[tuple[bool, ...], _MovingGroup] = {(True,) * n_moving: self._moving_all}
        self._moving_bounds = [(*_bounding_circle(m.shape), m.motion.max_speed_mps) for m in self.moving]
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

        ``cull=False`` evaluates every primitive for every point, ``O(P n)``; the default culls
        first and gives the same result. Let ``c`` be the centre of the points' bounding box and
        ``R`` its half-diagonal (``|p - c| <= R`` for every point), ``m`` the distance from ``c``
        to the nearest static surface. Distances are 1-Lipschitz in the point, so:

        - a static primitive farther than ``m + 2R`` from ``c`` is farther from every point than
          the nearest one: only the others are evaluated per point;
        - when ``m > R``, no point lies on a static boundary, so each lies inside the static
          solids ``c`` lies in: insideness is ``c``'s;
        - a moving obstacle whose origin moves at most ``v`` (m/s) and whose shape fits in a disk
          of radius ``b`` is, over the times ``[t0, t1]``, at least ``|c - centre(t_mid)| - b - R
          - v (t1 - t0) / 2`` from every point; when that exceeds ``m + R`` (which every point's
          static distance is within) it is neither nearest nor around a point, and is skipped.

        When some static surface is within ``R`` of ``c`` (a point touching it) everything is
        evaluated. Cost ``O(P + k n)`` with ``k`` surviving primitives; for the trial loop's
        substeps of one period, a few centimetres apart, ``k`` is 1 to 3.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        t = None
        if self.moving:
            t = np.asarray(times, dtype=np.float64)
            if t.shape != (p.shape[0],):
                t = np.full(p.shape[0], float(t)) if t.ndim == 0 else np.broadcast_to(t, (p.shape[0],))
        return self._culled(p, t) if cull else self._unculled(p, t)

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
        """:meth:`_unculled`'s result by the culling of :meth:`distance`."""
        n = p.shape[0]
        st = self._static
        if n == 0 or not st.size:
            return self._unculled(p, t)
        (x0, y0), (x1, y1) = np.minimum.reduce(p, axis=0).tolist(), np.maximum.reduce(p, axis=0).tolist()
        cx, cy, radius = 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * math.hypot(x1 - x0, y1 - y0)
        g, _ = surface_g(st.flat, cx, cy)
        a = np.abs(g)
        m = float(np.minimum.reduce(a))
        if m <= radius + CULL_EPS_M:
            return self._unculled(p, t)
        # every point is inside the circles and polygons c is inside, and no other static solid;
        # if c is in no circle, every kept g is > R at c, so > 0 at every point: no abs needed
        in_circle = float(np.minimum.reduce(g)) < 0.0
        inside_all = in_circle or self._in_static_polygon(cx, cy)
        cols = np.flatnonzero(a <= m + 2.0 * radius + CULL_EPS_M)
        px, py = p[None, :, 0], p[None, :, 1]
        g, _ = surface_g(st.cols.take(cols, axis=1), px, py, 0, None, cols[0] >= st.n_segments)
        if in_circle:
            np.abs(g, out=g)
        d: FloatArray = g[0] if g.shape[0] == 1 else np.minimum.reduce(g, axis=0)
        if t is not None:
            near = self._near_moving(cx, cy, radius, t, m + radius)
            if near is not None:
                group, may_contain = near
                g, parity = self._moving_g(group, px, py, t, may_contain and not inside_all)
                if may_contain:
                    inside = np.minimum.reduce(g, axis=0) < 0.0
                    np.minimum(d, np.minimum.reduce(np.abs(g, out=g), axis=0), out=d)
                    if not inside_all:
                        if parity is not None:
                            inside |= np.logical_or.reduce(parity, axis=0)
                        return np.asarray(np.where(inside, -d, d))
                else:  # no point in any moving obstacle's bounding disk: every g > 0
                    np.minimum(d, g[0] if g.shape[0] == 1 else np.minimum.reduce(g, axis=0), out=d)
        if inside_all:
            np.negative(d, out=d)
        return d

    def _in_static_polygon(self, x: float, y: float) -> bool:
        """Whether the point ``(x, y)``, far from every static boundary, lies in a static polygon."""
        if not any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in self._polygon_boxes):
            return False
        st = self._static
        _, parity = surface_g(st.flat, x, y, st.n_edges, st.starts)
        return parity is not None and bool(parity.any())

    def _near_moving(
        self, cx: float, cy: float, radius: float, t: FloatArray, static_bound: float
    ) -> tuple[_MovingGroup, bool] | None:
        """The moving obstacles that may be nearest to, or around, some point within ``radius`` of
        ``(cx, cy)`` at some of the times ``t`` (see :meth:`distance`), given that every point's
        static distance is at most ``static_bound``, and whether any of them may hold a point;
        ``None`` if there are none."""
        t0, t1 = float(np.minimum.reduce(t)), float(np.maximum.reduce(t))
        tm, half = 0.5 * (t0 + t1), 0.5 * (t1 - t0)
        kept_list = []
        may_contain = False
        for motion, (bx, by, b, v) in zip(self._motions, self._moving_bounds, strict=True):
            x, y, _, _ = motion.state(tm)
            if isinstance(motion, Lifetime) and motion.jumps(t0, t1):  # no speed bound across a jump
                kept_list.append(True)
                may_contain = True
                continue
            lower = math.hypot(cx - x - bx, cy - y - by) - b - v * half - radius  # over all points
            kept_list.append(lower <= static_bound + CULL_EPS_M)
            may_contain = may_contain or lower <= CULL_EPS_M
        if not any(kept_list):
            return None
        kept = tuple(kept_list)
        group = self._moving_groups.get(kept)
        if group is None:
            group = _MovingGroup.build([m for m, k in zip(self.moving, kept, strict=True) if k])
            self._moving_groups[kept] = group
        return group, may_contain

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
