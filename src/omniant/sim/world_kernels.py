"""The compiled kernel of :meth:`omniant.sim.world.World.distance`: signed distances of points to
the static surfaces and to the moving obstacles, in one pass.

Imported on first use (``omniant.core.jit``). Its numpy twin is ``World.distance(..., cull=False)``
(every primitive for every point, :func:`omniant.sim.shapes.surface_g`); ``tests/sim/test_world.py``
and ``tests/sim/test_lifetimes.py`` hold the two equal, bit for bit, on seeded random worlds,
clusters of points like a control period's substeps, points inside big solids and across
lifetimes, and break the kernel on purpose to see the difference. Bit for bit because every
``g`` is the same IEEE operations in the same order as ``surface_g`` (no ``fastmath``), a minimum
is exact whatever the order, and the cull below only leaves out primitives that cannot be the
nearest (the argument of ``World.distance``'s docstring, with the same ``CULL_EPS_M`` slack).

Static cull: with ``c`` the centre of the points' bounding box and ``R`` its half-diagonal, ``m``
the smallest ``|g|`` at ``c``: when ``m > R`` (plus the slack) only the primitives with ``|g(c)| <=
m + 2R`` are evaluated per point and every point has ``c``'s insideness; otherwise every static
primitive is evaluated for every point. Moving obstacles (a few) are evaluated for every point.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def _g(rows: np.ndarray, j: int, x: float, y: float) -> float:
    """``g_j`` of ``surface_g`` for one point ``(x, y)`` as column ``j`` of the table ``rows``
    ``(8, P)`` sees it (rows ``ax, ay, dx, dy, ux, uy, r, xslope``)."""
    rx = x - rows[0, j]
    ry = y - rows[1, j]
    t = rx * rows[4, j]
    tmp = ry * rows[5, j]
    t += tmp
    t = t if t >= 0.0 or t != t else 0.0  # np.maximum(t, 0): nan propagates
    t = t if t <= 1.0 or t != t else 1.0  # np.minimum(t, 1)
    rx -= t * rows[2, j]
    ry -= t * rows[3, j]
    g: float = math.hypot(rx, ry) - rows[6, j]
    return g


@njit
def _inside_polygons(rows: np.ndarray, n_edges: int, starts: np.ndarray, x: float, y: float) -> bool:
    """Whether ``(x, y)`` lies in some polygon of the first ``n_edges`` columns (polygon ``i``'s
    edges from ``starts[i]``): the crossing parity of ``surface_g``."""
    k = starts.shape[0]
    for i in range(k):
        a = starts[i]
        b = starts[i + 1] if i + 1 < k else n_edges
        parity = False
        for j in range(a, b):
            rx = x - rows[0, j]
            ry = y - rows[1, j]
            ay = rows[1, j]  # the ends' heights compared with y itself: y - ay can round away
            if ((y < ay) != (y < ay + rows[3, j])) and rx < ry * rows[7, j]:
                parity = not parity
        if parity:
            return True
    return False


@njit
def distance(
    px: np.ndarray,
    py: np.ndarray,
    srows: np.ndarray,
    s_edges: int,
    s_starts: np.ndarray,
    mrows: np.ndarray,
    m_edges: int,
    m_starts: np.ndarray,
    m_owner: np.ndarray,
    ox: np.ndarray,
    oy: np.ndarray,
    eps: float,
    gc: np.ndarray,
    keep: np.ndarray,
    out: np.ndarray,
) -> None:
    """``out[i]``: the signed distance of point ``(px[i], py[i])``: the smallest ``|g|`` over the
    static table ``srows`` ``(8, P)`` and the moving table ``mrows`` ``(8, Q)``, negative when the
    point is inside a circle (``g < 0``) or a polygon of either. Moving column ``q`` belongs to the
    obstacle ``m_owner[q]``, whose origin is at ``(ox[k, i], oy[k, i])`` at point ``i``'s time
    (``ox``, ``oy`` ``(K, n)``); ``+inf`` with no surface at all. ``gc`` ``(P,)`` float and ``keep``
    ``(P,)`` int64 are scratch."""
    n = px.shape[0]
    p_static = srows.shape[1]
    n_cull = 0
    inside_all = False
    culled = False
    if p_static and n:
        x0 = x1 = px[0]
        y0 = y1 = py[0]
        for i in range(1, n):
            x0, x1 = min(x0, px[i]), max(x1, px[i])
            y0, y1 = min(y0, py[i]), max(y1, py[i])
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        radius = 0.5 * math.hypot(x1 - x0, y1 - y0)
        m = math.inf
        in_circle = False
        for j in range(p_static):
            g = _g(srows, j, cx, cy)
            gc[j] = g
            if g < 0.0:
                in_circle = True
            if abs(g) < m:
                m = abs(g)
        if m > radius + eps:
            culled = True
            inside_all = in_circle or _inside_polygons(srows, s_edges, s_starts, cx, cy)
            bound = m + 2.0 * radius + eps
            for j in range(p_static):
                if abs(gc[j]) <= bound:
                    keep[n_cull] = j
                    n_cull += 1
    q_moving = mrows.shape[1]
    for i in range(n):
        x, y = px[i], py[i]
        d = math.inf
        inside = False
        if culled:
            for c in range(n_cull):
                g = _g(srows, keep[c], x, y)
                d = min(d, abs(g))
            inside = inside_all
        elif p_static:
            for j in range(p_static):
                g = _g(srows, j, x, y)
                if g < 0.0:
                    inside = True
                d = min(d, abs(g))
            if not inside and s_edges:
                inside = _inside_polygons(srows, s_edges, s_starts, x, y)
        if q_moving:
            for q in range(q_moving):
                k = m_owner[q]
                g = _g(mrows, q, x - ox[k, i], y - oy[k, i])
                if g < 0.0:
                    inside = True
                d = min(d, abs(g))
            if not inside and m_edges:
                # each polygon's own origin: polygon i's columns share one owner
                kk = m_starts.shape[0]
                for pi in range(kk):
                    a = m_starts[pi]
                    b = m_starts[pi + 1] if pi + 1 < kk else m_edges
                    k = m_owner[a]
                    rx0, ry0 = x - ox[k, i], y - oy[k, i]
                    parity = False
                    for j in range(a, b):
                        rx = rx0 - mrows[0, j]
                        ry = ry0 - mrows[1, j]
                        ay = mrows[1, j]
                        if ((ry0 < ay) != (ry0 < ay + mrows[3, j])) and rx < ry * mrows[7, j]:
                            parity = not parity
                    if parity:
                        inside = True
                        break
        out[i] = -d if inside else d
