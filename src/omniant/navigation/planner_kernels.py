"""The planner's compiled kernels: the navigator's path following (``nearest_point``, and
``guide_point`` with its look-ahead ``farthest_free``: the farthest path point the robot sees along
a straight line of passable cells) and the plan's search (``least_cost_path``, A* on the planning
box).

Imported on first use (``omniant.core.jit``). The look-ahead samples each line as
``GridPath.free_line`` does (every half cell, ``numpy.linspace``'s arithmetic), which stays its
reference twin; ``nearest_point``'s and ``guide_point``'s is the navigator's numpy code before
them (``tests/navigation/reference_guidance.py``); the search's twin is the ``heapq`` A* of
``tests/navigation/reference_planner.py``, and its least cost is ``skimage.graph.MCP_Geometric``'s.
``tests/navigation/test_planner_kernels.py`` holds them equal on seeded random paths and cost
fields.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def farthest_free(
    passable: np.ndarray, ox: float, oy: float, cell: float, x: float, y: float, points: np.ndarray,
    k: int, last: int,
) -> int:  # fmt: skip
    """The largest ``m`` in ``(k, last]`` whose segment from ``(x, y)`` to ``points[m]`` crosses
    passable cells only (the box's cells ``passable``, lower left corner ``(ox, oy)``); ``-1`` if
    none does."""
    rows, cols = passable.shape
    for m in range(last, k, -1):
        bx, by = points[m, 0], points[m, 1]
        d = math.hypot(bx - x, by - y)
        n = max(2, math.ceil(d / (cell / 2.0)) + 1)
        step = 1.0 / (n - 1)
        ok = True
        for s in range(n):
            t = 1.0 if s == n - 1 else s * step + 0.0  # numpy.linspace(0, 1, n)
            j = math.floor((x + t * (bx - x) - ox) / cell)
            i = math.floor((y + t * (by - y) - oy) / cell)
            if i < 0 or j < 0 or i >= rows or j >= cols or not passable[i, j]:
                ok = False
                break
        if ok:
            return m
    return -1


@njit
def nearest_point(points: np.ndarray, along: np.ndarray, start: int, x: float, y: float) -> tuple[int, float]:
    """The index ``k >= start`` of the path point of ``points`` ``(P, 2)`` nearest ``(x, y)`` (the
    first of equals), and the path length still to go from ``(x, y)`` by it: to ``points[k]``, then
    ``along[-1] - along[k]`` along the path (``along`` ``(P,)``: the length from the start to each
    point)."""
    best, k = math.inf, start
    for m in range(start, points.shape[0]):
        d = math.hypot(points[m, 0] - x, points[m, 1] - y)
        if d < best:
            best, k = d, m
    return k, (along[-1] - along[k]) + math.hypot(points[k, 0] - x, points[k, 1] - y)


@njit
def _upper(s: np.ndarray, v: float) -> int:
    """The number of entries of the ascending ``s`` that are at most ``v`` (``numpy.searchsorted``
    with ``side="right"``)."""
    lo, hi = 0, s.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if s[mid] <= v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit
def guide_point(
    passable: np.ndarray, ox: float, oy: float, cell: float, x: float, y: float, points: np.ndarray,
    along: np.ndarray, clearance: np.ndarray, k: int, lookahead: float, ahead: float,
) -> tuple[int, float]:  # fmt: skip
    """The navigator's intermediate goal and margin from ``(x, y)``, whose nearest path point is
    ``k``: the index of the farthest point within ``lookahead`` of path length after ``k`` that it
    sees in a straight line of passable cells (:func:`farthest_free`), else of the next point; and
    the least ``clearance`` over the points within ``ahead`` of path length from ``k``."""
    n = points.shape[0]
    last = max(_upper(along, along[k] + lookahead) - 1, min(k + 1, n - 1))
    m = farthest_free(passable, ox, oy, cell, x, y, points, k, last)
    end = _upper(along, along[k] + ahead)
    least = clearance[k]
    for i in range(k + 1, end):
        least = min(least, clearance[i])
    return (m if m >= 0 else min(k + 1, n - 1)), least


DIAGONAL = math.sqrt(2.0)
"""Length of a diagonal step, in cells."""


@njit
def _push(
    keys: np.ndarray, order: np.ndarray, cells: np.ndarray, size: int, key: float, tie: int, cell: int
) -> int:
    """Push ``(key, tie, cell)`` on the binary min-heap of the first ``size`` entries (ordered by
    ``key``, then ``tie``); the new size."""
    k = size
    while k > 0:
        parent = (k - 1) // 2
        if keys[parent] < key or (keys[parent] == key and order[parent] < tie):
            break
        keys[k], order[k], cells[k] = keys[parent], order[parent], cells[parent]
        k = parent
    keys[k], order[k], cells[k] = key, tie, cell
    return size + 1


@njit
def _pop(keys: np.ndarray, order: np.ndarray, cells: np.ndarray, size: int) -> int:
    """Remove the heap's least entry (read it at index 0 before); the new size."""
    size -= 1
    key, tie, cell = keys[size], order[size], cells[size]
    k = 0
    while True:
        child = 2 * k + 1
        if child >= size:
            break
        if child + 1 < size and (
            keys[child + 1] < keys[child]
            or (keys[child + 1] == keys[child] and order[child + 1] < order[child])
        ):
            child += 1
        if key < keys[child] or (key == keys[child] and tie < order[child]):
            break
        keys[k], order[k], cells[k] = keys[child], order[child], cells[child]
        k = child
    keys[k], order[k], cells[k] = key, tie, cell
    return size


@njit
def search_start(
    cost: np.ndarray, si: int, sj: int, gi: int, gj: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A new A* search from ``(si, sj)`` to ``(gi, gj)`` on ``cost`` (``least_cost_path``): its state
    ``(g, came, closed, keys, order, cells, state)``, the start pushed on the heap. ``state`` holds
    ``[heap size, pushes, cells expanded, start, goal, finished]``; :func:`search_run` advances it."""
    rows, cols = cost.shape
    n = rows * cols
    g = np.full(n, math.inf)
    came = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    cap = 8 * n + 1
    keys = np.empty(cap, dtype=np.float64)
    order = np.empty(cap, dtype=np.int64)
    cells = np.empty(cap, dtype=np.int64)
    start, goal = si * cols + sj, gi * cols + gj
    g[start] = 0.0
    dy, dx = abs(gi - si), abs(gj - sj)
    size = _push(keys, order, cells, 0, (max(dy, dx) - min(dy, dx)) + DIAGONAL * min(dy, dx), 0, start)
    state = np.array([size, 1, 0, start, goal, 0], dtype=np.int64)
    return g, came, closed, keys, order, cells, state


@njit
def search_run(
    cost: np.ndarray, g: np.ndarray, came: np.ndarray, closed: np.ndarray, keys: np.ndarray,
    order: np.ndarray, cells: np.ndarray, state: np.ndarray, budget: int,
) -> int:  # fmt: skip
    """Advance the search of :func:`search_start` by at most ``budget`` expanded cells (``< 0``:
    no bound) and return how many it expanded; ``state[5]`` is 1 once the search is finished (the
    goal expanded, or nothing left to expand). Paused and resumed, a search does what it does in
    one run, step for step: its whole state is in the arrays."""
    rows, cols = cost.shape
    size, pushes, expanded, goal = state[0], state[1], state[2], state[4]
    gi, gj = goal // cols, goal % cols
    done = 0
    while size > 0 and state[5] == 0:
        if budget >= 0 and done >= budget:
            break
        cur = cells[0]
        size = _pop(keys, order, cells, size)
        if closed[cur]:
            continue
        closed[cur] = True
        expanded += 1
        done += 1
        if cur == goal:
            state[5] = 1
            break
        i, j = cur // cols, cur % cols
        here = cost[i, j]
        for di in range(-1, 2):
            for dj in range(-1, 2):
                if di == 0 and dj == 0:
                    continue
                a, b = i + di, j + dj
                if a < 0 or b < 0 or a >= rows or b >= cols:
                    continue
                nxt = a * cols + b
                c = cost[a, b]
                if closed[nxt] or c == math.inf:
                    continue
                step = DIAGONAL if di != 0 and dj != 0 else 1.0
                t = g[cur] + 0.5 * (here + c) * step
                if t < g[nxt]:
                    g[nxt] = t
                    came[nxt] = cur
                    dy, dx = abs(gi - a), abs(gj - b)
                    h = (max(dy, dx) - min(dy, dx)) + DIAGONAL * min(dy, dx)
                    size = _push(keys, order, cells, size, t + h, pushes, nxt)
                    pushes += 1
    if size == 0:
        state[5] = 1
    state[0], state[1], state[2] = size, pushes, expanded
    return done


@njit
def search_result(
    g: np.ndarray, came: np.ndarray, closed: np.ndarray, state: np.ndarray, cols: int
) -> tuple[np.ndarray, float, int]:
    """The path of a finished search (:func:`search_run`): as :func:`least_cost_path` returns it."""
    start, goal, expanded = state[3], state[4], state[2]
    if not closed[goal]:
        return np.zeros((0, 2), dtype=np.int64), math.inf, expanded
    length = 1
    k = goal
    while k != start:
        k = came[k]
        length += 1
    out = np.empty((length, 2), dtype=np.int64)
    k = goal
    for m in range(length - 1, -1, -1):
        out[m, 0], out[m, 1] = k // cols, k % cols
        if m:
            k = came[k]
    return out, g[goal], expanded


@njit
def least_cost_path(cost: np.ndarray, si: int, sj: int, gi: int, gj: int) -> tuple[np.ndarray, float, int]:
    """The least-cost 8-connected path of cells from ``(si, sj)`` to ``(gi, gj)`` on ``cost``
    ``(rows, cols)`` (per cell, ``>= 1``; ``inf``: not crossable), a step between neighbours ``a``
    and ``b`` costing ``(cost[a] + cost[b]) / 2`` times its length in cells (1 or ``sqrt(2)``), as
    ``skimage.graph.MCP_Geometric`` counts it. A* (P. Hart, N. Nilsson and B. Raphael, "A formal
    basis for the heuristic determination of minimum cost paths", IEEE Trans. SSC 4(2), 1968) with
    the octile distance, which never overestimates when every cost is at least 1, so the path is a
    least-cost one. Ties are taken first come, first served (the heap orders equal keys by push
    order), so the path is one definite least-cost path. The search in one run:
    :func:`search_start`, :func:`search_run` without a bound, :func:`search_result` (the navigator
    spreads a search over cycles with a bound per cycle).

    Returns the cells ``(P, 2)`` from start to goal, the path's cost and the number of cells
    expanded; ``(0, 2)`` cells and ``inf`` when no path joins them."""
    g, came, closed, keys, order, cells, state = search_start(cost, si, sj, gi, gj)
    search_run(cost, g, came, closed, keys, order, cells, state, -1)
    return search_result(g, came, closed, state, cost.shape[1])


@njit
def box_costs(
    d2: np.ndarray, ro: int, co: int, cell: float, half_diagonal: float, body: float, clearance: float,
    comfort_m: float, comfort_cost: float, comfort: bool, penalty: np.ndarray, clear: np.ndarray,
    passable: np.ndarray, cost: np.ndarray,
) -> None:  # fmt: skip
    """One try's clearances and costs over the planning box (``plan._prepare``), written to ``clear``,
    ``passable`` and ``cost`` ``(R, C)``, from the squared distances ``d2`` of the padded box
    (``grid_kernels.squared_distances``; the box starts at its row ``ro``, column ``co``):
    ``clear = max(sqrt(d2) cell - half_diagonal, 0)`` (``grid.surface_clearance``), ``passable =
    clear - body >= clearance``, and ``cost = 1 + comfort_cost f + penalty`` with ``f`` the comfort
    term ``(comfort_m - spare) / (comfort_m - clearance)`` clipped to ``[0, 1]`` (``comfort``: the
    term counts) and the stuck ``penalty`` ``(R, C)`` (empty: none). The numpy code's operations in
    its order, elementwise, so the same numbers (``np.maximum`` and ``np.clip`` are selections);
    its twin, that code, is ``tests/navigation/reference_plan.py``."""
    rows, cols = clear.shape
    use_penalty = penalty.shape[0] > 0
    denom = comfort_m - clearance
    for i in range(rows):
        for j in range(cols):
            x = math.sqrt(d2[i + ro, j + co]) * cell - half_diagonal
            cl = x if (x >= 0.0 or math.isnan(x)) else 0.0  # np.maximum(x, 0.0)
            clear[i, j] = cl
            spare = cl - body
            passable[i, j] = spare >= clearance
            c = 1.0
            if comfort:
                f = (comfort_m - spare) / denom
                f = f if (f > 0.0 or math.isnan(f)) else 0.0  # np.clip(f, 0.0, 1.0)
                f = f if (f < 1.0 or math.isnan(f)) else 1.0
                c += comfort_cost * f
            if use_penalty:
                c += penalty[i, j]
            cost[i, j] = c
