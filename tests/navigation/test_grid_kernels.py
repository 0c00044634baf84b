"""The grid's compiled scan update against its numpy reference twin (reference_grid.py), bit for bit,
over seeded random scans from random poses in a cluttered scene, with the window moving, RADAR
points and hand-set cells in between; and the incrementally kept ``values()`` against a full
recomputation. A broken kernel fails here: the last test breaks one on purpose."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest
from tests.navigation.reference_grid import reference_update, reference_values

from omniant.core.types import LaserScan
from omniant.navigation.grid import LocalGrid
from omniant.navigation.params import NavigationParams

P = NavigationParams(size_m=4.0, cell_m=0.05, free_merge_cells=0)  # the exact walk; merged: below


def random_scan(rng: np.random.Generator, n: int = 341) -> LaserScan:
    """A scan over 240 degrees whose ranges mix near and far returns, no returns and errors."""
    inc = np.deg2rad(240.0) / (n - 1)
    r = rng.uniform(0.01, 6.0, n)
    r[rng.random(n) < 0.1] = np.inf
    r[rng.random(n) < 0.05] = np.nan
    r[rng.random(n) < 0.05] = rng.uniform(0.0, 0.02)  # below range_min
    return LaserScan(0.0, "laser", -np.deg2rad(120.0), np.deg2rad(120.0), inc, 0.0, 0.1, 0.02, 5.6, r)


def run(grid: LocalGrid, rng: np.random.Generator, steps: int, check: bool = True) -> bool:
    """``steps`` random updates on ``grid`` and a reference copy; True when they stay equal."""
    lo, seen = grid.log_odds.copy(), grid.seen.copy()
    for k in range(steps):
        pose = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)])
        if k % 7 == 3:  # a jump that moves the window: the reference copy moves by the same cells
            pose[:2] += rng.uniform(-2.0, 2.0, 2)
        mount = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.3, 0.3)])
        s = random_scan(rng)
        grid.follow(pose)
        lo, seen = grid.log_odds.copy(), grid.seen.copy()  # the window as moved (tested in test_grid.py)
        reference_update(lo, seen, grid, pose, s, mount)
        grid.update_scan(pose, s, mount)
        if k % 5 == 2:
            pts = pose[:2] + rng.uniform(-1.0, 1.0, (4, 2))
            grid.update_points(pts, 0.4)
            lo, seen = grid.log_odds.copy(), grid.seen.copy()
        same = np.array_equal(grid.log_odds, lo) and np.array_equal(grid.seen, seen)
        same = same and np.array_equal(grid.values(), reference_values(grid.log_odds, grid.seen))
        if check:
            assert same, f"step {k}: the kernel and the reference differ"
        elif not same:
            return False
    return True


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_update_equals_the_reference_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = dataclasses.replace(P, map_range_m=float(rng.choice([1.0, 2.5, 4.0])))
    grid = LocalGrid(params, np.zeros(2))
    assert run(grid, rng, 40)
    assert np.count_nonzero(grid.seen) > 500 and (grid.log_odds > 0).any() and (grid.log_odds < 0).any()


def test_values_follow_hand_set_cells_and_the_values_are_read_only() -> None:
    grid = LocalGrid(P, np.zeros(2))
    mask = np.zeros((grid.n, grid.n), dtype=np.bool_)
    mask[10:12, 20:25] = True
    grid.set_cells(mask, 3.5)
    v = grid.values()
    assert (v[mask] == 97).all() and (v[~mask] == -1).all()
    assert np.array_equal(v, reference_values(grid.log_odds, grid.seen))
    for a in (v, grid.log_odds, grid.seen):
        with pytest.raises(ValueError, match="read-only"):
            a[0, 0] = 1
    with pytest.raises(ValueError, match=r"set_cells: mask shape \(3, 3\)"):
        grid.set_cells(np.zeros((3, 3), dtype=np.bool_), 1.0)


def test_a_broken_kernel_is_seen(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same check with the kernel's miss update off by one ulp's worth: it must fail."""
    grid = LocalGrid(P, np.zeros(2))
    grid.update_scan(np.zeros(3), random_scan(np.random.default_rng(0)), np.zeros(3))  # compile first
    grid = LocalGrid(dataclasses.replace(P, miss_log_odds=0.4), np.zeros(2))
    from omniant.navigation import grid_kernels

    real = grid_kernels.scan_update
    miss = list(inspect.signature(real.py_func).parameters).index("miss_lo")

    def off(*args: object) -> None:
        a = list(args)
        a[miss] = float(a[miss]) + 1e-12  # type: ignore[arg-type]
        real(*a)

    monkeypatch.setattr(grid_kernels, "scan_update", off)
    assert not run(grid, np.random.default_rng(1), 5, check=False)


def test_the_distance_kernel_equals_scipy_s_exact_transform() -> None:
    """``grid_kernels.squared_distances`` against ``scipy.ndimage.distance_transform_edt`` (its
    reference twin), equal to the last bit after the square root on seeded random masks of every
    density, shape and an empty one; the chessboard distance (a wrong transform) differs on them."""
    from scipy.ndimage import distance_transform_cdt, distance_transform_edt

    from omniant.navigation import grid_kernels

    wrong = 0
    for seed in range(60):
        rng = np.random.default_rng(seed)
        shape = (int(rng.integers(1, 50)), int(rng.integers(1, 50)))
        occ = rng.random(shape) < [0.0, 0.002, 0.02, 0.2, 0.9][seed % 5]
        d2 = grid_kernels.squared_distances(occ)
        if not occ.any():
            assert np.isinf(d2).all()
            continue
        want = distance_transform_edt(~occ)
        assert np.array_equal(np.sqrt(d2), want), seed
        wrong += not np.array_equal(distance_transform_cdt(~occ, metric="chessboard"), want)
    assert wrong > 20


def merged_and_exact(merge: int, seed: int, scans: int = 10) -> tuple[list[float], bool, int]:
    """Per seeded random scan, from a blank grid each: the fraction of the exact walk's free cells
    the merged walk (``free_merge_cells=merge``) lowers; whether the hit cells and every log odds
    of the merged walk's cells are the exact walk's; how many free cells it lowers that the exact
    walk does not."""
    rng = np.random.default_rng(seed)
    merged = dataclasses.replace(P, free_merge_cells=merge)
    coverage, same, extra = [], True, 0
    for _ in range(scans):
        pose = np.array([rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-np.pi, np.pi)])
        mount = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.3, 0.3)])
        s = random_scan(rng, 682)
        a, b = LocalGrid(P, np.zeros(2)), LocalGrid(merged, np.zeros(2))
        a.update_scan(pose, s, mount)
        b.update_scan(pose, s, mount)
        free_a, free_b = a.log_odds < 0.0, b.log_odds < 0.0
        coverage.append(float(np.count_nonzero(free_a & free_b) / np.count_nonzero(free_a)))
        same &= np.array_equal(a.log_odds > 0.0, b.log_odds > 0.0)
        same &= np.array_equal(a.log_odds[b.seen], b.log_odds[b.seen])
        extra += int(np.count_nonzero(free_b & ~free_a))
    return coverage, same, extra


@pytest.mark.parametrize("seed", range(3))
def test_a_walk_back_that_never_merges_crosses_the_exact_walk_s_cells(seed: int) -> None:
    """Walked back from each return and never stopped early, the beams lower exactly the cells the
    exact (forward) walk lowers: the walk back is the same traversal."""
    coverage, same, extra = merged_and_exact(1000, seed)
    assert same and extra == 0 and min(coverage) == 1.0


@pytest.mark.parametrize("seed", range(3))
def test_the_merged_walk_keeps_every_hit_and_lowers_only_cells_the_exact_walk_lowers(seed: int) -> None:
    """``free_merge_cells`` > 0: every hit as the exact walk's, no free cell the exact walk would
    not lower, and most of the exact walk's free cells (these scans jump between near and far
    returns from beam to beam, the merge's worst case; docs/navigation.md gives the coverage on
    trial scans); the longer the merge, the more it covers, and a merge of 1 cell misses cells, so
    the comparison sees a walk that stops early."""
    cov1, same1, extra1 = merged_and_exact(1, seed)
    cov2, same2, extra2 = merged_and_exact(2, seed)
    cov3, same3, extra3 = merged_and_exact(3, seed)
    assert same1 and same2 and same3 and extra1 == extra2 == extra3 == 0
    assert min(cov2) >= 0.85 and min(cov3) >= 0.92
    assert np.mean(cov1) < np.mean(cov2) < np.mean(cov3) < 1.0
    assert max(cov1) < 0.8


def inline_and_called(seed: int, merge: int, shift: int = 0) -> bool:
    """Seeded random scans (in angle order, near and far returns, none, errors) from random sensor
    positions over a grid of random log odds: whether ``grid_kernels.scan_update``, whose merged walk
    runs inline, leaves every array (log odds, seen, marks, values) as the function-per-beam kernel
    before it (reference_merge_walk.py) with ``merge + shift`` does, scan after scan."""
    from tests.navigation.reference_merge_walk import reference_scan_update

    from omniant.navigation import grid_kernels

    rng = np.random.default_rng(seed)
    n, cell = 80, 0.05
    lo = np.where(rng.random(n * n) < 0.3, rng.uniform(-2.0, 3.5, n * n), 0.0)
    seen = lo != 0.0
    values = np.where(seen, np.rint(100.0 / (1.0 + np.exp(-lo))), -1).astype(np.int8)
    state = [lo, seen, np.zeros(n * n, dtype=np.int32), values]
    ref = [a.copy() for a in state]
    for stamp in range(1, 16):
        beams = int(rng.choice([1, 50, 341, 682]))
        a = np.sort(rng.uniform(-2.1, 2.1, beams))
        r = rng.uniform(0.0, 4.5, beams)
        r[rng.random(beams) < 0.1] = np.inf
        r[rng.random(beams) < 0.05] = np.nan
        rx, ry = rng.uniform(-0.5, n * cell + 0.5, 2)  # now and then outside the window
        args = (np.cos(a), np.sin(a), r, 0.02, 4.0, float(rx), float(ry), cell, n, 3.5, 0.85, 0.4, -2.0, 3.5)
        grid_kernels.scan_update(state[0], state[1], state[2], stamp, state[3], *args, merge)
        reference_scan_update(ref[0], ref[1], ref[2], stamp, ref[3], *args, merge + shift)
        if not all(np.array_equal(x, y) for x, y in zip(state, ref, strict=True)):
            return False
    return True


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("merge", [1, 2, 3])
def test_the_inline_merged_walk_is_the_called_one_bit_for_bit(seed: int, merge: int) -> None:
    assert inline_and_called(seed, merge)


def test_a_merged_walk_one_cell_longer_fails_the_comparison() -> None:
    assert not all(inline_and_called(seed, 2, shift=1) for seed in range(3))
