"""The plan on the local occupancy grid (docs/navigation.md), a search that can pause.

**The plan** (:func:`plan_path`). The grid's obstacle cells (unknown cells are free: optimistic)
give each cell a lower bound of its surface clearance (``grid.surface_clearance``'s, computed with the
costs in one compiled pass, ``planner_kernels.box_costs``). A cell is
passable when that clearance is at least the body radius plus ``clearance_m``; a passable cell costs
``1 + comfort_cost * f`` per cell length, ``f`` growing linearly from 0 at ``comfort_m`` of clearance
beyond the body to 1 at ``clearance_m``, plus the stuck monitor's penalty. The least-cost path over
8-connected cells (A* with Euclidean step lengths, ``planner_kernels.least_cost_path``) runs from
the robot's cell to the goal's, inside the box spanned by both and 2 m around them. A goal that is
not passable (inside an obstacle or too near one) is replaced by the passable cell nearest it, and
the plan says so (``reaches_goal`` False). A robot that stands where the grid says it may not (too
near an obstacle) may leave through the cells around it at a high cost.

**A plan in steps** (:class:`PlanSearch`): the search expands a bounded number of cells a call and
goes on where it stopped at the next, so a navigator can spread a long plan over cycles
(``plan_expansions``) and no cycle waits for a whole plan; :func:`plan_path` runs it to its end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omniant.core.types import BoolArray, FloatArray
from omniant.navigation.grid import LocalGrid

__all__ = ["ESCAPE_RADIUS_M", "GridPath", "PlanSearch", "plan_path"]

PLAN_BORDER_M = 2.0
"""The plan's box reaches this far beyond the robot and the goal."""

ESCAPE_RADIUS_M = 0.3
"""Around a robot that stands too near an obstacle, cells this near it may be crossed to get out."""

TIGHT_SLACK = 0.75
"""A tight plan accepts this fraction of a cell less clearance (``plan_path``)."""

Search = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""A paused search: ``planner_kernels.search_start``'s ``(g, came, closed, keys, order, cells, state)``."""


@dataclass(frozen=True, slots=True)
class GridPath:
    """A planned path in the odometry frame.

    ``points`` ``(P, 2)`` from the robot to the target; ``clearance`` ``(P,)`` each point's surface
    clearance (lower bound, m); ``reaches_goal``: the target is the goal itself (not the passable
    point nearest it); ``along`` ``(P,)``: path length from the start to each point; ``box_origin``,
    ``passable``: the planning
    box's lower left corner (odometry frame) and its passable cells, for straight-line checks;
    ``tight``: the plan needed the tight clearance bound (``plan_path``); ``read``: the grid cells
    ``[r0:r1, c0:c1]`` whose obstacles the plan depended on (the box and the margin round it whose
    obstacles bound the box's clearance), in the window as it stood."""

    points: FloatArray
    clearance: FloatArray
    reaches_goal: bool
    along: FloatArray
    box_origin: FloatArray
    passable: BoolArray
    cell_m: float
    tight: bool = False
    read: tuple[int, int, int, int] = (0, 0, 0, 0)

    @property
    def length_m(self) -> float:
        """The path's length."""
        return float(self.along[-1])

    def free_line(self, a: FloatArray, b: FloatArray) -> bool:
        """Whether the segment ``a``–``b`` crosses passable cells only (sampled every half cell)."""
        d = math.hypot(float(b[0] - a[0]), float(b[1] - a[1]))
        n = max(2, math.ceil(d / (self.cell_m / 2.0)) + 1)
        t = np.linspace(0.0, 1.0, n)
        x = float(a[0]) + t * float(b[0] - a[0])
        y = float(a[1]) + t * float(b[1] - a[1])
        j = np.floor((x - self.box_origin[0]) / self.cell_m).astype(np.int64)
        i = np.floor((y - self.box_origin[1]) / self.cell_m).astype(np.int64)
        rows, cols = self.passable.shape
        if i.min() < 0 or j.min() < 0 or i.max() >= rows or j.max() >= cols:
            return False
        return bool(self.passable[i, j].all())


def plan_path(
    grid: LocalGrid,
    occupied: BoolArray,
    start: FloatArray,
    goal: FloatArray,
    body_radius_m: float,
) -> GridPath | None:
    """The least-cost path from ``start`` to ``goal`` (odometry frame ``(2,)``) on ``grid``'s window
    with obstacle cells ``occupied`` ``(n, n)``; ``None`` when no passable way joins them.

    When no path keeps ``clearance_m``, a second, *tight* plan is tried (``GridPath.tight``): the
    clearance bound is conservative by up to a cell (the surface may lie anywhere in an obstacle
    cell), so it accepts ``TIGHT_SLACK`` of a cell less, and the robot may leave from twice as far
    round its start. :class:`PlanSearch` run to its end."""
    search = PlanSearch(grid, occupied, start, goal, body_radius_m)
    search.run(-1)
    return search.result


class PlanSearch:
    """:func:`plan_path` as a search that can pause: :meth:`run` expands at most a given number of
    cells and returns whether the plan is finished (then in :attr:`result`). What the plan reads of
    the grid (its obstacles ``occupied``, the window's origin, the stuck penalties) is taken when it
    is made, so a plan finished cycles later is the plan of the grid as it stood then, step for step
    the plan :func:`plan_path` makes of it."""

    def __init__(
        self, grid: LocalGrid, occupied: BoolArray, start: FloatArray, goal: FloatArray, body_radius_m: float
    ) -> None:
        self.grid, self.occupied, self.body_radius_m = grid, occupied, float(body_radius_m)
        self.start = np.array((float(start[0]), float(start[1])))
        self.goal = np.array((float(goal[0]), float(goal[1])))
        self.origin = grid.origin.copy()
        self._cells = _box_cells(self.origin, self.start, self.goal, grid.cell_m, grid.n)
        r0, r1, c0, c1 = self._cells[4:]
        self.penalty = grid.penalty[r0:r1, c0:c1].copy()
        """The stuck penalties of the planning box (the window's rows ``r0:r1``, columns ``c0:c1``,
        which both tries plan in) as the plan found them: all a plan reads of them."""
        self.finished = False
        self.result: GridPath | None = None
        self.expanded = 0
        """Cells expanded so far, over both tries."""
        p = grid.params
        self._tries = [(p.clearance_m - slack * grid.cell_m, escape, tight)
                       for slack, escape, tight in ((0.0, ESCAPE_RADIUS_M, False),
                                                    (TIGHT_SLACK, 2 * ESCAPE_RADIUS_M, True))]  # fmt: skip
        self._box: _Box | None = None

    def run(self, budget: int) -> bool:
        """Expand at most ``budget`` cells (``< 0``: no bound); whether the plan is finished."""
        from omniant.navigation import planner_kernels  # first use: compiles or loads numba's cache

        spent = 0
        while not self.finished:
            if self._box is None:
                if not self._tries:  # no try found a path
                    self.finished = True
                    break
                self._box = _prepare(self, *self._tries.pop(0))
                continue
            box = self._box
            if 0 <= budget <= spent:
                return False
            n = planner_kernels.search_run(box.cost, *box.search, -1 if budget < 0 else budget - spent)
            spent += n
            self.expanded += n
            if box.search[6][5] == 0:
                return False
            g, came, closed, _, _, _, state = box.search
            cells, total, _ = planner_kernels.search_result(g, came, closed, state, box.cost.shape[1])
            self._box = None
            if math.isfinite(total):
                self.result, self.finished = _path(self, box, cells), True
        return True


@dataclass(slots=True)
class _Box:
    """One try of a :class:`PlanSearch`: the planning box, its costs and its paused search."""

    r0: int
    c0: int
    read: tuple[int, int, int, int]
    clear: FloatArray
    passable: BoolArray
    usable: BoolArray
    cost: FloatArray
    reaches: bool
    search: Search
    tight: bool


def _box_cells(
    origin: FloatArray, start: FloatArray, goal: FloatArray, c: float, n: int
) -> tuple[int, int, int, int, int, int, int, int]:
    """``(si, sj, gi, gj, r0, r1, c0, c1)``: the start's and the goal's cells in the window at
    ``origin`` (cell ``c``, side ``n``; they may lie outside) and the planning box, the cells spanned
    by both and ``PLAN_BORDER_M`` round them, clipped to the window."""
    ox, oy = float(origin[0]), float(origin[1])
    si, sj = math.floor((float(start[1]) - oy) / c), math.floor((float(start[0]) - ox) / c)
    gi, gj = math.floor((float(goal[1]) - oy) / c), math.floor((float(goal[0]) - ox) / c)
    border = math.ceil(PLAN_BORDER_M / c)
    r0 = max(0, min(si, gi) - border)
    r1 = min(n, max(si, gi) + border + 1)
    c0 = max(0, min(sj, gj) - border)
    c1 = min(n, max(sj, gj) + border + 1)
    return si, sj, gi, gj, r0, r1, c0, c1


def _prepare(plan: PlanSearch, clearance_m: float, escape_m: float, tight: bool) -> _Box | None:
    """The box, clearances and costs of one try, and its search started; None when the start lies
    off the window or no cell of the box is passable."""
    from omniant.navigation import grid_kernels, planner_kernels  # first use: numba's cache

    grid, occupied, body_radius_m = plan.grid, plan.occupied, plan.body_radius_m
    p, c, n = grid.params, grid.cell_m, grid.n
    si, sj, gi, gj, r0, r1, c0, c1 = plan._cells
    if not (0 <= si < n and 0 <= sj < n):
        return None
    occ = occupied[r0:r1, c0:c1]
    pad = math.ceil((body_radius_m + max(p.comfort_m, clearance_m)) / c) + 2  # obstacles beyond the box count
    q0, q1, k0, k1 = max(0, r0 - pad), min(n, r1 + pad), max(0, c0 - pad), min(n, c1 + pad)
    d2 = grid_kernels.squared_distances(np.asarray(occupied[q0:q1, k0:k1], dtype=np.bool_))
    clear, passable, cost = np.empty(occ.shape), np.empty(occ.shape, dtype=np.bool_), np.empty(occ.shape)
    planner_kernels.box_costs(  # surface_clearance, the passable cells, the costs: numpy's numbers
        d2, r0 - q0, c0 - k0, c, c * math.sqrt(0.5), body_radius_m, float(clearance_m), float(p.comfort_m),
        float(p.comfort_cost), p.comfort_cost > 0.0 and p.comfort_m > clearance_m,
        plan.penalty, clear, passable, cost,
    )  # fmt: skip
    ls, lj = si - r0, sj - c0
    if not passable[ls, lj]:
        reach = math.floor(escape_m / c)  # the cells within escape_m of the start's lie in this square
        a0, a1 = max(0, ls - reach), min(occ.shape[0], ls + reach + 1)
        b0, b1 = max(0, lj - reach), min(occ.shape[1], lj + reach + 1)
        rows, cols = np.ogrid[a0:a1, b0:b1]
        near = (rows - ls) ** 2 + (cols - lj) ** 2 <= (escape_m / c) ** 2
        escape = np.zeros(occ.shape, dtype=np.bool_)
        escape[a0:a1, b0:b1] = near & ~passable[a0:a1, b0:b1] & ~occ[a0:a1, b0:b1]
        escape[ls, lj] = True  # the robot stands there, whatever the grid says
        cost[escape] = 1.0 + p.comfort_cost + 100.0
        usable = passable | escape
    else:
        usable = passable
    cost[~usable] = np.inf
    lg, lk = min(max(gi - r0, 0), occ.shape[0] - 1), min(max(gj - c0, 0), occ.shape[1] - 1)
    reaches = (lg, lk) == (gi - r0, gj - c0) and bool(passable[lg, lk])
    if not reaches:
        ok_r, ok_c = np.nonzero(passable)  # row-major order, as argmin over the box takes the first
        if len(ok_r) == 0:
            return None
        m = int(np.argmin((ok_r - (gi - r0)) ** 2 + (ok_c - (gj - c0)) ** 2))
        lg, lk = int(ok_r[m]), int(ok_c[m])
    search = planner_kernels.search_start(cost, ls, lj, lg, lk)
    return _Box(r0, c0, (q0, q1, k0, k1), clear, passable, usable, cost, reaches, search, tight)


def _path(plan: PlanSearch, box: _Box, cells: np.ndarray) -> GridPath:
    """The :class:`GridPath` of a finished try's ``cells``, in the window as it stood at the plan."""
    c = plan.grid.cell_m
    rows, cols = cells[:, 0] + box.r0, cells[:, 1] + box.c0
    pts = np.stack((plan.origin[0] + (cols + 0.5) * c, plan.origin[1] + (rows + 0.5) * c), axis=-1)
    pts[0] = (float(plan.start[0]), float(plan.start[1]))
    if box.reaches:
        pts[-1] = (float(plan.goal[0]), float(plan.goal[1]))
    along = np.concatenate(((0.0,), np.cumsum(np.hypot(*np.diff(pts, axis=0).T))))
    origin = plan.origin + np.array((box.c0 * c, box.r0 * c))
    clear = box.clear[cells[:, 0], cells[:, 1]]
    return GridPath(pts, clear, box.reaches, along, origin, box.usable, c, box.tight, box.read)
