"""Seeded cluttered worlds after the BARN benchmark's method (docs/courses.md, "Generated cluttered worlds").

Sources (facts used here; everything else is marked *assumption* with its reason):

- Perille, Truong, Xiao, Stone, "Benchmarking Metric Ground Navigation", IEEE SSRR 2020
  (arXiv:2008.13315): the BARN dataset is 300 environments made by a cellular automaton, each kept
  only if a path exists for the robot's footprint; the authors publish the generator's source.
- That source, github.com/dperille/jackal-map-creation (``gen_world_ca.py``, ``generator.py``,
  ``world_writer.py``): a 30 x 30 grid whose cells are 0.15 m (obstacle cylinders of radius
  0.075 m, map resolution 0.15 m), so the field is 4.5 m square; the top and bottom rows (the
  field's two sides) are filled, every other cell is filled with probability ``fill``; one
  smoothing step fills a cell with >= 5 of its 8 neighbours filled, empties one with <= 1 and leaves
  the rest, neighbours beyond the filled sides counting as filled and those beyond the open ends as
  empty; the 300 worlds use fill 0.15, 0.20, 0.25, 0.30 and 2, 3, 4 smoothing steps (12 sets of
  25); a world without a path for the robot is not used and a new one is drawn; a containment wall
  (5 m along both sides and one across) closes the start area so that the robot must go through
  the field.
- The BARN Challenge (Xiao et al., ICRA 2022; its evaluation code, github.com/Daffan/the-barn-challenge):
  the goal lies 10 m from the start, along the field.

Assumptions:

- Frame: start at the origin facing +x (the project's course frame); the field's columns run
  along x, its rows across y; rows 0 and 29 lie against the arena's side walls at y = -+2.25 m.
- The field starts 0.9 m (6 cells) ahead of the start and the arena's back wall is 0.9 m behind
  it: the start is 0.9 m clear of every obstacle and wall (well beyond the 0.15 m body) and the
  robot sees the field from the start. The goal is at (10, 0), 4.6 m beyond the field; the arena ends 0.8 m
  past it. The arena is exactly as wide as the field, so its walls are BARN's containment wall and
  there is no way round the field. (Where the BARN Challenge puts the field between its start and
  goal is not stated in the sources found.)
- Path check: BARN inflates by whole cells for the Jackal (a 5 x 5 cell kernel) and searches the
  cell grid. Here the robot is a disk of ``RobotParams.body_radius_m`` (0.15 m, one cell), so the
  check runs on a grid ``SUBCELLS`` times finer (over the field and 0.3 m before and after it; the
  rest of the arena holds no obstacle) and keeps a centre position
  free only when a bound on its true distance to every filled cell and wall is at least the body
  radius plus ``clearance_margin_m`` (below). The margin (default 0.02 m) keeps out passages that
  fit the robot with nothing to spare, which a reactive planner with sensor noise cannot use.
- Obstacles: BARN places a cylinder of radius 0.075 m on each filled cell; here each filled cell
  is its 0.15 m square and runs of them are merged into rectangles (few primitives for the
  simulator). A square holds its cylinder, so a path that clears the squares clears the cylinders.
- Defaults fill 0.20 and 4 smoothing steps: the sample world of BARN's generator README.
- ``cluttered_worlds`` cycles through BARN's 12 parameter sets (world ``i`` uses set ``i % 12``)
  rather than 25 consecutive worlds per set, so that any ``n`` covers them evenly.

The path guarantee: with ``h`` the fine grid's spacing and ``d`` the distance from a fine cell's
centre to the nearest filled fine cell's centre (``scipy.ndimage.distance_transform_edt``), the
centre's distance to the filled area is at least ``d - h / sqrt(2)``, and every point of the segment
to a 4-neighbour centre is within ``h / 2`` of one of the two ends. So centres with
``d - h (1 / sqrt(2) + 1 / 2) >= r + margin`` joined by 4-neighbour steps form a polyline from start
to goal whose every point keeps ``r + margin`` from every obstacle and wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from scipy import ndimage

from omniant.core.errors import ConfigError
from omniant.core.types import BoolArray
from omniant.robot.params import RobotParams
from omniant.sim.course import Course
from omniant.sim.params import LidarParams
from omniant.sim.world import Polygon, rectangle

CELL_M = 0.15
"""Cell size (m), BARN's."""
FIELD_CELLS = 30
"""The field is ``FIELD_CELLS`` x ``FIELD_CELLS`` cells (BARN's 30 x 30)."""
FIELD_M = CELL_M * FIELD_CELLS
"""The field's side, 4.5 m."""
PEN_CELLS = 6
"""Cells between the arena's back wall and the start, and between the start and the field (assumption)."""
GOAL_DISTANCE_M = 10.0
"""Start to goal, along x (the BARN Challenge's 10 m)."""
ARENA_CELLS = 78
"""The arena's length in cells: 11.7 m, from x = -0.9 m to 10.8 m (0.8 m past the goal)."""
SUBCELLS = 5
"""Path check: fine cells per cell side (0.03 m)."""
BARN_SETS: tuple[tuple[float, int], ...] = tuple(
    (fill, smoothing) for fill in (0.15, 0.20, 0.25, 0.30) for smoothing in (2, 3, 4)
)
"""BARN's 12 ``(fill, smoothing)`` sets, in its generator's order."""
FILL_RANGE = (0.0, 0.5)
SMOOTHING_MAX = 20
FILL_THRESHOLD = 5
"""A cell with at least this many filled neighbours becomes filled (BARN)."""
CLEAR_THRESHOLD = 1
"""A cell with at most this many filled neighbours becomes empty (BARN)."""

_APRON = 3
"""Open cells checked before and after the field (0.45 m: farther than ``MAX_CLEARANCE_M`` from it)."""
MAX_CLEARANCE_M = 0.4
"""The most :func:`traversable` handles: the apron's first column must be clear of the field."""
_X0 = -PEN_CELLS * CELL_M  # the arena's back wall
_FIELD_X0 = PEN_CELLS * CELL_M  # the field's first column
_Y0 = -FIELD_M / 2


@dataclass(frozen=True, eq=False)
class Field:
    """A kept draw: ``grid`` (30, 30) bool, True = filled, row ``i`` across y (row 0 at y = -2.25 m),
    column ``j`` along x; ``attempts`` draws were made (the last one kept)."""

    grid: BoolArray
    attempts: int


# ---------------------------------------------------------------------------------- the automaton


def random_grid(rng: np.random.Generator, fill: float, cells: int = FIELD_CELLS) -> BoolArray:
    """BARN's initial fill: the first and last rows filled, every other cell with probability ``fill``."""
    grid = rng.random((cells, cells)) < fill
    grid[0, :] = True
    grid[-1, :] = True
    return grid


def filled_neighbours(grid: BoolArray) -> np.ndarray:
    """Filled cells among each cell's 8 neighbours; beyond the first and last row count as filled,
    beyond the first and last column as empty (BARN's rule)."""
    rows, cols = grid.shape
    padded = np.zeros((rows + 2, cols + 2), dtype=np.int64)
    padded[0, :] = 1
    padded[-1, :] = 1
    padded[1:-1, 1:-1] = grid
    total = sum(padded[a : a + rows, b : b + cols] for a in range(3) for b in range(3))
    return np.asarray(total - padded[1:-1, 1:-1], dtype=np.int64)


def smooth(grid: BoolArray, steps: int = 1) -> BoolArray:
    """``steps`` automaton steps: filled with >= 5 filled neighbours, empty with <= 1, else unchanged."""
    out = np.array(grid, dtype=bool)
    for _ in range(steps):
        n = filled_neighbours(out)
        out = np.where(n >= FILL_THRESHOLD, True, np.where(n <= CLEAR_THRESHOLD, False, out))
    return out


# --------------------------------------------------------------------------------- the path check


def free_space(field: BoolArray, clearance_m: float) -> BoolArray:
    """Fine cells (``SUBCELLS`` per cell, one ring of wall above and below) over the field and
    ``_APRON`` open cells before and after it, where the robot's centre keeps at least ``clearance_m``
    from every filled cell and side wall (a lower bound, see the module docstring)."""
    cells = np.zeros((FIELD_CELLS, FIELD_CELLS + 2 * _APRON), dtype=bool)
    cells[:, _APRON : _APRON + FIELD_CELLS] = field
    fine = np.kron(cells, np.ones((SUBCELLS, SUBCELLS), dtype=bool))
    occupied = np.pad(fine, ((1, 1), (0, 0)), constant_values=True)  # the side walls
    h = CELL_M / SUBCELLS
    distance = ndimage.distance_transform_edt(~occupied) * h
    return np.asarray(distance - h * (math.sqrt(0.5) + 0.5) >= clearance_m, dtype=bool)


def traversable(field: BoolArray, clearance_m: float) -> bool:
    """Whether the robot's centre can cross the field keeping ``clearance_m`` (<= ``MAX_CLEARANCE_M``)
    from every obstacle and wall: 4-connected free fine cells join the first column of
    :func:`free_space` to its last. Before and after the apron the arena is open (no obstacle, side
    walls 2.25 m from its axis), so that is the same as a path from the start to the goal."""
    free = free_space(field, clearance_m)
    labels, _ = ndimage.label(free)
    entry, exit_ = set(labels[:, 0].tolist()), set(labels[:, -1].tolist())
    return bool((entry & exit_) - {0})


def draw_field(
    rng: np.random.Generator, fill: float, smoothing: int, clearance_m: float, max_attempts: int
) -> Field:
    """Draw, smooth and check fields from ``rng`` until one is traversable (at most ``max_attempts``)."""
    for attempt in range(1, max_attempts + 1):
        grid = smooth(random_grid(rng, fill), smoothing)
        if traversable(grid, clearance_m):
            return Field(grid, attempt)
    raise ConfigError(
        "cluttered_world: fill",
        f"no world with a path for the robot in {max_attempts} draws (fill {fill:g}, smoothing "
        f"{smoothing}); lower fill or raise max_attempts",
    )


# -------------------------------------------------------------------------------- grid to course


def grid_rectangles(grid: BoolArray) -> list[tuple[int, int, int, int]]:
    """Filled cells as few axis-aligned rectangles ``(row0, row1, col0, col1)`` (half-open): each
    row's runs of filled cells, a run merged with the same run in the rows below it."""
    done: list[tuple[int, int, int, int]] = []
    open_: dict[tuple[int, int], int] = {}  # (col0, col1) -> first row
    for i, row in enumerate(np.asarray(grid, dtype=bool)):
        edges = np.flatnonzero(np.diff(np.concatenate(([0], row.astype(np.int8), [0]))))
        runs = set(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
        for run in [r for r in open_ if r not in runs]:
            done.append((open_.pop(run), i, *run))
        for run in sorted(runs):
            open_.setdefault(run, i)
    rows = len(grid)
    done.extend((first, rows, *run) for run, first in open_.items())
    return sorted(done, key=lambda r: (r[0], r[2]))


@lru_cache(maxsize=16384)
def _cell_rectangle(i0: int, i1: int, j0: int, j1: int) -> Polygon:
    """Cells ``[i0, i1) x [j0, j1)`` of the field as a world-frame rectangle (shared: shapes are
    immutable, and building one validates it, which costs more than the rest of a world)."""
    size = np.array([(j1 - j0) * CELL_M, (i1 - i0) * CELL_M])
    corner = np.array([_FIELD_X0 + j0 * CELL_M, _Y0 + i0 * CELL_M])
    return rectangle(corner + size / 2, size)


def field_shapes(grid: BoolArray) -> tuple[Polygon, ...]:
    """The field's rectangles in the world frame."""
    return tuple(_cell_rectangle(*r) for r in grid_rectangles(grid))


def arena_bounds() -> tuple[float, float, float, float]:
    """``(x_min, y_min, x_max, y_max)`` of every generated world's arena."""
    return (_X0, _Y0, _X0 + ARENA_CELLS * CELL_M, -_Y0)


def _check(name: str, value: object, low: float, high: float, *, integer: bool = False) -> None:
    kind = int if integer else (int, float)
    ok = isinstance(value, kind) and not isinstance(value, bool)
    if ok and not integer:
        ok = math.isfinite(float(value))  # type: ignore[arg-type]
    if not ok or not low <= value <= high:  # type: ignore[operator]
        what = "an integer" if integer else "a finite number"
        raise ConfigError(f"cluttered_world: {name}", f"must be {what} in [{low:g}, {high:g}], got {value!r}")


def cluttered_world(
    seed: int,
    *,
    fill: float = 0.20,
    smoothing: int = 4,
    clearance_margin_m: float = 0.02,
    max_attempts: int = 2000,
    name: str | None = None,
    body_radius_m: float | None = None,
) -> Course:
    """A BARN-style cluttered world from ``seed`` (same seed and parameters, same world).

    ``fill``: initial fill fraction in [0, 0.5]; ``smoothing``: automaton steps in [0, 20];
    ``clearance_margin_m``: what the guaranteed path keeps beyond the body radius, in [0, 0.5];
    ``max_attempts``: draws before giving up (ConfigError); ``name`` defaults to ``cluttered-NNNN``;
    ``body_radius_m``: the robot the path is guaranteed for and the course's robot (default
    ``RobotParams``'s 0.15 m), as BARN keeps a world only if a path exists for its robot's footprint.
    Start (0, 0) facing +x, one waypoint at (10, 0), the field x in [0.9, 5.4], y in [-2.25, 2.25],
    the arena x in [-0.9, 10.8] with the same width.
    """
    _check("seed", seed, 0, 2**63 - 1, integer=True)
    _check("fill", fill, *FILL_RANGE)
    _check("smoothing", smoothing, 0, SMOOTHING_MAX, integer=True)
    robot = RobotParams()
    if body_radius_m is not None:
        _check("body_radius_m", body_radius_m, 0.01, MAX_CLEARANCE_M)
        robot = replace(robot, body_radius_m=float(body_radius_m))
    _check("clearance_margin_m", clearance_margin_m, 0.0, MAX_CLEARANCE_M - robot.body_radius_m)
    _check("max_attempts", max_attempts, 1, 10**6, integer=True)
    drawn = draw_field(
        np.random.default_rng(seed),
        float(fill),
        smoothing,
        robot.body_radius_m + clearance_margin_m,
        max_attempts,
    )
    shapes = field_shapes(drawn.grid)
    x0, y0, x1, y1 = arena_bounds()
    walls = np.array([[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]])
    label = name if name is not None else f"cluttered-{seed:04d}"
    radius = "" if body_radius_m is None else f", body_radius_m={robot.body_radius_m!r}"
    return Course(
        name=label,
        description=(
            f"BARN-style cluttered field: seed {seed}, fill {fill:g}, smoothing {smoothing}, "
            f"{len(shapes)} rectangles, draw {drawn.attempts}"
            + ("" if body_radius_m is None else f", a path for a {robot.body_radius_m:g} m body")
        ),
        source=f"omniant.sim.worlds.cluttered_world({seed}, fill={fill!r}, smoothing={smoothing}{radius})",
        walls=walls,
        static=shapes,
        moving=(),
        start_pose=np.zeros(3),
        waypoints=np.array([[GOAL_DISTANCE_M, 0.0]]),
        goal_tolerance_m=0.1,
        robot=robot,
        plant_overrides={},
        lidar=LidarParams(),
        radar_overrides={},
        arena=(x0, y0, x1, y1),
    )


def world_seed(seed: int, index: int) -> int:
    """The seed of world ``index`` of ``cluttered_worlds(n, seed)``."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def cluttered_worlds(n: int, seed: int = 0, body_radius_m: float | None = None) -> list[Course]:
    """``n`` worlds: world ``i`` is ``cluttered_world(world_seed(seed, i), fill=f, smoothing=s,
    name=f"cluttered-{i:04d}", body_radius_m=body_radius_m)`` with ``(f, s) = BARN_SETS[i % 12]``."""
    _check("n", n, 0, 10**6, integer=True)
    _check("seed", seed, 0, 2**63 - 1, integer=True)
    out = []
    for i in range(n):
        fill, smoothing = BARN_SETS[i % len(BARN_SETS)]
        out.append(
            cluttered_world(
                world_seed(seed, i), fill=fill, smoothing=smoothing, name=f"cluttered-{i:04d}",
                body_radius_m=body_radius_m,
            )
        )
    return out
