"""The navigator's compiled look-ahead against ``GridPath.free_line`` (its reference twin), and the
stuck penalty's bounded box against the whole-grid computation it replaced, on seeded random
obstacle fields and paths. A broken kernel fails: the look-ahead test also runs one that samples
the line too coarsely."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from omniant.navigation.grid import LocalGrid
from omniant.navigation.params import NavigationParams
from omniant.navigation.planner import PENALTY_RADIUS_M, Navigator, plan_path

P = NavigationParams(size_m=6.0, cell_m=0.05, comfort_cost=0.0)


def random_field(rng: np.random.Generator) -> LocalGrid:
    """A grid centred on the origin with random blobs of obstacle cells (the origin kept clear)."""
    g = LocalGrid(P, np.zeros(2))
    rows, cols = np.indices((g.n, g.n))
    occ = np.zeros((g.n, g.n), dtype=np.bool_)
    for _ in range(int(rng.integers(10, 30))):
        ci, cj = rng.integers(0, g.n, 2)
        occ |= (rows - ci) ** 2 + (cols - cj) ** 2 <= int(rng.integers(1, 16))
    c = g.n // 2
    occ[c - 8 : c + 8, c - 8 : c + 8] = False
    g.set_cells(occ, 3.5)
    return g


def farthest_by_reference(path: object, xy: np.ndarray, k: int, last: int) -> int:
    for m in range(last, k, -1):
        if path.free_line(xy, path.points[m]):  # type: ignore[attr-defined]
            return m
    return -1


def test_the_look_ahead_kernel_equals_free_line_on_random_paths() -> None:
    from omniant.navigation import planner_kernels

    checked = found = missed = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        g = random_field(rng)
        goal = rng.uniform(-2.5, 2.5, 2)
        path = plan_path(g, g.occupied(), np.zeros(2), goal, 0.15)
        if path is None or len(path.points) < 4:
            continue
        for _ in range(20):
            k = int(rng.integers(0, len(path.points) - 1))
            last = int(rng.integers(k + 1, len(path.points)))
            xy = path.points[k] + rng.normal(0.0, 0.2, 2)
            want = farthest_by_reference(path, xy, k, last)
            got = planner_kernels.farthest_free(
                path.passable, float(path.box_origin[0]), float(path.box_origin[1]), path.cell_m,
                float(xy[0]), float(xy[1]), path.points, k, last,
            )  # fmt: skip
            assert got == want, (seed, k, last, xy)
            coarse = planner_kernels.farthest_free(
                path.passable, float(path.box_origin[0]), float(path.box_origin[1]), path.cell_m * 8,
                float(xy[0]), float(xy[1]), path.points, k, last,
            )  # fmt: skip
            missed += coarse != want
            checked += 1
            found += want >= 0
    assert checked > 150 and found > 50 and checked - found > 20  # both outcomes are exercised
    assert missed > 0  # a kernel on the wrong cells is seen


def penalise_by_reference(nav: Navigator, k: int) -> np.ndarray:
    """The penalty the stuck monitor adds, computed over the whole grid."""
    assert nav.path is not None
    stretch = nav.path.points[k : nav._ahead(k) + 1]
    g = nav.grid
    rows, cols = np.indices((g.n, g.n))
    cx, cy = g.origin[0] + (cols + 0.5) * g.cell_m, g.origin[1] + (rows + 0.5) * g.cell_m
    near = np.zeros((g.n, g.n), dtype=np.bool_)
    for px, py in stretch[:: max(1, len(stretch) // 10)]:
        near |= (cx - px) ** 2 + (cy - py) ** 2 <= PENALTY_RADIUS_M**2
    out = g.penalty.copy()
    out[near] += nav.params.stuck_penalty
    return out


@pytest.mark.parametrize("seed", range(6))
def test_the_stuck_penalty_in_its_box_equals_the_whole_grid_computation(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    nav = Navigator(dataclasses.replace(P, stuck_penalty=20.0), 0.15, np.zeros(3), 0.1)
    g = random_field(rng)
    nav.grid.set_cells(g.occupied(), 3.5)
    nav.grid.follow(rng.uniform(-2.0, 2.0, 2))  # the window moved: the origin is not round
    goal = rng.uniform(-2.5, 2.5, 2)
    nav.path = plan_path(nav.grid, nav.grid.occupied(), np.zeros(2), goal, 0.15)
    assert nav.path is not None
    for k in (0, len(nav.path.points) // 2, len(nav.path.points) - 1):
        want = penalise_by_reference(nav, k)
        nav._penalise(k)
        assert np.array_equal(nav.grid.penalty, want)
    assert np.count_nonzero(nav.grid.penalty) > 50
