"""Solid shapes and the packed-primitive distance kernel the world's queries are built on.

Shapes are solid: a :class:`Circle` or a simple :class:`Polygon` (vertices counter-clockwise after
normalisation; rectangles are built by :func:`rectangle`).

Every surface, polygon edge, wall or circle, is one row of a *primitive table* (:func:`primitive_table`):
a segment from ``a`` along ``d`` with a radius ``r`` around it (``r = 0`` for edges and walls, ``d = 0``
for circles, as in the ray caster). The distance from a point ``p`` to row ``j``'s surface is then
``|g_j(p)|`` with

    g_j(p) = |p - a_j - clip((p - a_j)·u_j, 0, 1) d_j| - r_j,     u_j = d_j / |d_j|²  (0 when d_j = 0)

and ``g_j(p) < 0`` exactly when ``p`` lies inside circle ``j`` (edges and walls have ``g >= 0``).
Insideness of polygons is the parity of the crossings of the ray from ``p`` towards ``+x``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from omniant.core.types import BoolArray, FloatArray, IntArray

# ---------------------------------------------------------------------------------------------- shapes


def polygon_problem(vertices: ArrayLike) -> str | None:
    """Why ``vertices`` (N, 2) do not form a simple polygon with area, or ``None`` if they do.

    Checks: at least 3 finite vertices, no zero-length edge, |area| > 1e-9 m², and no two non-adjacent
    edges touching or crossing (an O(N²) segment test, fine for course-sized polygons).
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2:
        return f"vertices must be a list of [x, y] pairs, got shape {v.shape}"
    n = v.shape[0]
    if n < 3:
        return f"a polygon needs at least 3 vertices, got {n}"
    if not np.all(np.isfinite(v)):
        return "vertices must be finite numbers"
    w = np.roll(v, -1, axis=0)
    if np.any(np.hypot(*(w - v).T) < 1e-12):
        return "two consecutive vertices coincide (zero-length edge)"
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue  # adjacent edges share a vertex
            if _segments_touch(v[i], w[i], v[j], w[j]):
                return f"the polygon intersects itself (edges {i} and {j} cross)"
    if abs(_signed_area(v)) <= 1e-9:
        return "the polygon has zero area (collinear vertices)"
    return None


def _signed_area(v: FloatArray) -> float:
    """Shoelace formula: positive for counter-clockwise vertices ``(N, 2)``."""
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _segments_touch(a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray) -> bool:
    """Whether closed segments ab and cd share a point (orientation test with collinear cases)."""

    def orient(p: FloatArray, q: FloatArray, r: FloatArray) -> float:
        return float((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    def on(p: FloatArray, q: FloatArray, r: FloatArray) -> bool:  # r on segment pq, given collinear
        return bool(min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1]))

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return True
    return any(
        abs(o) <= 1e-12 and on(p, q, r)
        for o, p, q, r in ((o1, a, b, c), (o2, a, b, d), (o3, c, d, a), (o4, c, d, b))
    )


@dataclass(frozen=True, eq=False)
class Circle:
    """A solid disk: ``center`` (2,) in m, ``radius`` > 0 in m."""

    center: FloatArray
    radius: float

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=np.float64).reshape(2)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radius", float(self.radius))
        if not (np.isfinite(self.radius) and self.radius > 0.0) or not np.all(np.isfinite(c)):
            raise ValueError(f"Circle needs a finite centre and a radius > 0, got {c}, {self.radius}")

    def translated(self, offset: ArrayLike) -> Circle:
        """The same disk moved by ``offset`` (2,)."""
        return Circle(self.center + np.asarray(offset, dtype=np.float64), self.radius)

    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned ``(xmin, ymin, xmax, ymax)``."""
        (x, y), r = self.center, self.radius
        return (x - r, y - r, x + r, y + r)

    def signed_distance(self, points: ArrayLike) -> FloatArray:
        """``|p - c| - r`` for points ``(n, 2)`` -> ``(n,)`` (negative inside)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return np.asarray(np.hypot(p[:, 0] - self.center[0], p[:, 1] - self.center[1]) - self.radius)


@dataclass(frozen=True, eq=False)
class Polygon:
    """A solid simple polygon; ``vertices`` (N, 2) are stored counter-clockwise (reversed if given CW)."""

    vertices: FloatArray

    def __post_init__(self) -> None:
        problem = polygon_problem(self.vertices)
        if problem is not None:
            raise ValueError(f"Polygon: {problem}")
        v = np.asarray(self.vertices, dtype=np.float64).copy()
        if _signed_area(v) < 0.0:
            v = v[::-1].copy()
        object.__setattr__(self, "vertices", v)

    @property
    def area(self) -> float:
        """Enclosed area in m² (> 0)."""
        return _signed_area(self.vertices)

    def edges(self) -> FloatArray:
        """Edges ``(N, 4)`` ``[x1, y1, x2, y2]`` in counter-clockwise order (the inside is on the left)."""
        return np.hstack([self.vertices, np.roll(self.vertices, -1, axis=0)])

    def translated(self, offset: ArrayLike) -> Polygon:
        """The same polygon moved by ``offset`` (2,)."""
        return Polygon(self.vertices + np.asarray(offset, dtype=np.float64))

    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned ``(xmin, ymin, xmax, ymax)``."""
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def signed_distance(self, points: ArrayLike) -> FloatArray:
        """Distance from points ``(n, 2)`` to the boundary, negated inside -> ``(n,)``."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        edges = [self.edges()]
        table = primitive_table(edges, np.zeros((0, 4)), np.zeros((0, 3)))[:, :, None]
        g, parity = surface_g(table, p[None, :, 0], p[None, :, 1], table.shape[1], polygon_starts(edges))
        d = g.min(axis=0)
        return np.asarray(np.where(parity[0] if parity is not None else False, -d, d))


Shape: TypeAlias = Circle | Polygon


def rectangle(center: ArrayLike, size: ArrayLike, angle_rad: float = 0.0) -> Polygon:
    """The rectangle of ``size`` ``[w, h]`` (w along its own x axis) centred at ``center``, rotated by
    ``angle_rad`` counter-clockwise."""
    w, h = (float(s) for s in np.asarray(size, dtype=np.float64).reshape(2))
    corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2.0
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return Polygon(corners @ np.array([[c, s], [-s, c]]) + np.asarray(center, dtype=np.float64))


# ---------------------------------------------------------------------------------------------- kernel

TABLE_ROWS = 8
"""Rows of a primitive table: ``ax, ay, dx, dy, ux, uy, r, xslope`` (see :func:`primitive_table`)."""


def primitive_table(poly_edges: Sequence[FloatArray], walls: FloatArray, circles: FloatArray) -> FloatArray:
    """Pack surfaces into a ``(8, P)`` table, one column per primitive.

    Columns: the polygon edges first (``poly_edges``: one ``(E_k, 4)`` array of ``[x1, y1, x2, y2]``
    per polygon, kept contiguous and in order), then the walls ``(W, 4)``, then the circles
    ``(C, 3)`` ``[cx, cy, r]``. Rows: ``ax, ay`` (start or centre), ``dx, dy`` (segment vector, 0 for
    circles), ``ux, uy = d / |d|²`` (0 for circles), ``r`` (0 for segments) and ``xslope = dx / dy``
    (0 for horizontal segments and circles; the crossing test's slope).
    """
    seg = np.vstack([np.zeros((0, 4)), *poly_edges, walls.reshape(-1, 4)])
    circ = circles.reshape(-1, 3)
    n_seg, n_circ = seg.shape[0], circ.shape[0]
    table = np.zeros((TABLE_ROWS, n_seg + n_circ))
    ax, ay, dx, dy, ux, uy, r, xslope = table
    ax[:n_seg], ay[:n_seg] = seg[:, 0], seg[:, 1]
    dx[:n_seg], dy[:n_seg] = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
    ax[n_seg:], ay[n_seg:], r[n_seg:] = circ[:, 0], circ[:, 1], circ[:, 2]
    length2 = dx * dx + dy * dy
    nonzero = length2 > 0.0
    ux[nonzero], uy[nonzero] = dx[nonzero] / length2[nonzero], dy[nonzero] / length2[nonzero]
    sloped = dy != 0.0
    xslope[sloped] = dx[sloped] / dy[sloped]
    return table


def polygon_starts(poly_edges: Sequence[FloatArray]) -> IntArray:
    """Index ``(K,)`` of each polygon's first column in a :func:`primitive_table`."""
    sizes = np.array([len(e) for e in poly_edges], dtype=np.int64)
    return np.asarray(np.cumsum(sizes) - sizes, dtype=np.int64)


def surface_g(
    rows: FloatArray | Sequence[FloatArray],
    sx: FloatArray | float,
    sy: FloatArray | float,
    n_cross: int = 0,
    starts: IntArray | None = None,
    circles_only: bool = False,
) -> tuple[FloatArray, BoolArray | None]:
    """``g`` of every primitive for every point, and the crossing parity of the first polygons.

    ``rows`` are the 8 rows of a table (or of a selection of its columns), each ``(k,)`` for one
    point or ``(k, 1)`` for many; ``sx, sy`` the point(s) as the primitives see them: floats for
    one point, ``(1, n)`` for ``n`` points, ``(k, n)`` when every primitive has its own frame.
    Returns ``g`` (``(k,)`` or ``(k, n)``, the formula in the module docstring) and, when
    ``n_cross > 0``, the parity ``(K,)`` or ``(K, n)`` of the ray crossings of the polygons whose
    complete edge lists are the first ``n_cross`` columns, polygon ``i`` starting at ``starts[i]``
    (True: the point is inside that polygon); ``None`` otherwise. ``circles_only`` promises that
    every column is a circle (``d = 0``), which skips the projection: ``g = |p - a| - r``.
    """
    ax, ay, dx, dy, ux, uy, r, xslope = rows
    rx = sx - ax
    ry = sy - ay
    if circles_only:
        g = np.hypot(rx, ry, out=rx)
        g -= r
        return g, None
    parity: BoolArray | None = None
    if n_cross:
        assert starts is not None, "surface_g: n_cross > 0 needs the polygons' starts"
        rxp, ryp = rx[:n_cross], ry[:n_cross]
        # the ends' heights against the point's own y, not ``ry < 0`` and ``ry < dy``: ``sy - ay``
        # rounds a point 6e-22 below a vertex at y = 0 to 0.15 - 0 against the edge from -0.15, so
        # a box [a, b] x [-0.15, 0] on the ray counted one crossing and a robot at the origin of a
        # cluttered world read as inside it (a collision at 0.1 s)
        ayp = ay[:n_cross]
        syp = sy if np.ndim(sy) < 2 or np.shape(sy)[0] == 1 else np.asarray(sy)[:n_cross]
        cross = (syp < ayp) != (syp < ayp + dy[:n_cross])
        cross &= rxp < ryp * xslope[:n_cross]
        parity = np.bitwise_xor.reduceat(cross.view(np.uint8), starts, axis=0).view(np.bool_)
    t = rx * ux
    tmp = ry * uy
    t += tmp
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    np.multiply(t, dx, out=tmp)
    rx -= tmp
    np.multiply(t, dy, out=tmp)
    ry -= tmp
    g = np.hypot(rx, ry, out=rx)
    g -= r
    return g, parity
