"""``LocalGrid.update_points`` (static RADAR detections) against its numpy reference twin
(reference_grid_points.py: the implementation with ``np.unique``), bit for bit: log odds, seen and
values after every call, on seeded random point sets (repeated cells, points outside the window, on
its edges, nan and inf) over a moving window, and on a recorded trial."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from tests.navigation.reference_grid_points import reference_update_points

from omniant.core.types import LaserScan
from omniant.navigation.grid import LocalGrid
from omniant.navigation.params import NavigationParams
from omniant.sim.course import load_course
from omniant.trials.config import resolve_config
from omniant.trials.runner import simulate

# garbage in (nan, inf) makes the reference warn in its integer cast; the grid doesn't
pytestmark = pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")


def state(g: LocalGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return g.log_odds.copy(), g.seen.copy(), g.values().copy()


def checked(g: LocalGrid, pts: np.ndarray, log_odds: float) -> bool:
    """Update ``g`` and a copy of its state by the reference; whether the two agree to the bit."""
    lo, seen, values = state(g)
    reference_update_points(g, lo, seen, values, pts, log_odds)
    g.update_points(pts, log_odds)
    a, b, c = state(g)
    return a.tobytes() == lo.tobytes() and np.array_equal(b, seen) and np.array_equal(c, values)


def random_points(rng: np.random.Generator, g: LocalGrid) -> np.ndarray:
    n = int(rng.choice([1, 2, 13, 40]))
    half = g.n * g.cell_m / 2.0
    centre = g.origin + half
    pts = centre + rng.uniform(-1.2 * half, 1.2 * half, (n, 2))
    if rng.random() < 0.5:  # several points in one cell
        pts[: n // 2 + 1] = pts[0] + rng.uniform(0.0, g.cell_m / 4, (n // 2 + 1, 2))
    edges = rng.random(n) < 0.1  # on the window's edges and cell boundaries
    pts[edges] = g.origin + g.cell_m * rng.integers(-1, g.n + 2, (int(edges.sum()), 2))
    for value, p in ((np.nan, 0.03), (np.inf, 0.02), (-np.inf, 0.02), (1e300, 0.02)):
        pts[rng.random((n, 2)) < p] = value
    return pts


@pytest.mark.parametrize("seed", range(6))
def test_update_points_equals_its_reference_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(600 + seed)
    cell, size = float(rng.choice([0.05, 0.1, 0.07])), float(rng.choice([4.0, 3.0]))
    params = NavigationParams(cell_m=cell, size_m=size)
    g = LocalGrid(params, rng.uniform(-1.0, 1.0, 2))
    raised, pts = 0, random_points(rng, g)
    for _ in range(60):
        if rng.random() < 0.2:
            g.follow(g.origin + g.n * g.cell_m / 2.0 + rng.uniform(-2.0, 2.0, 2))
        log_odds = float(rng.choice([params.radar_log_odds, 0.0, -0.4, 3.0, rng.uniform(-1.0, 2.0)]))
        before = g.log_odds.copy()
        if rng.random() < 0.6:  # else the last call's points again: cells raised to the clamp
            pts = random_points(rng, g)
        assert checked(g, pts, log_odds)
        raised += int(np.count_nonzero(g.log_odds != before))
    assert raised > 100
    diagonal = g.origin + g.cell_m * (np.arange(5.0)[:, None] + 0.5)
    for _ in range(3):
        assert checked(g, diagonal, 3.0)
    assert np.all(g.log_odds.diagonal()[:5] == params.max_log_odds)  # clamped cells too


def test_update_points_on_a_recorded_trial(monkeypatch: pytest.MonkeyPatch) -> None:
    course = load_course("course2")
    overrides = {"navigation": {"planner": "omniant"}, "loop": {"timeout_s": 8.0}}
    config = resolve_config(course, "ideal", overrides)
    real = LocalGrid.update_points
    calls = [0]

    def check(self: LocalGrid, points: Any, log_odds: float) -> None:
        lo, seen, values = state(self)
        reference_update_points(self, lo, seen, values, points, log_odds)
        real(self, points, log_odds)
        assert self.log_odds.tobytes() == lo.tobytes()
        assert np.array_equal(self.seen, seen) and np.array_equal(self.values(), values)
        calls[0] += 1

    monkeypatch.setattr(LocalGrid, "update_points", check)
    simulate(course, config, moving=True, seed=2, sensors="fusion")
    assert calls[0] > 50


def test_a_broken_update_is_seen(monkeypatch: pytest.MonkeyPatch) -> None:
    """A grid that raised a cell once per point in it, or by one ulp more, would fail."""
    rng = np.random.default_rng(0)
    g = LocalGrid(NavigationParams(), np.zeros(2))
    pts = np.concatenate((random_points(rng, g), [[0.01, 0.01], [0.02, 0.02]]))  # one cell twice
    assert checked(g, pts, 0.4)
    real = LocalGrid._cell_indices

    def per_point(self: LocalGrid, points: Any, log_odds: float) -> None:
        cells = real(self, np.asarray(points, dtype=np.float64))
        np.add.at(self._lo.reshape(-1), cells, log_odds)
        self._seen.reshape(-1)[cells] = True
        self._refresh(cells)

    def one_ulp(self: LocalGrid, points: Any, log_odds: float) -> None:
        cells = real(self, np.asarray(points, dtype=np.float64))
        lo = self._lo.reshape(-1)
        lo[cells] = np.nextafter(np.minimum(lo[cells] + log_odds, self.params.max_log_odds), np.inf)
        self._seen.reshape(-1)[cells] = True
        self._refresh(cells)

    for broken in (per_point, one_ulp):
        with monkeypatch.context() as m:
            m.setattr(LocalGrid, "update_points", broken)
            assert not checked(g, pts, 0.4)


def test_the_kept_beam_angles_are_each_scans_to_the_bit() -> None:
    """The grid keeps a scan's beam angles while the next scan's are the same; a scan with other
    angles (another start, a signed zero, another increment or beam count) gets its own."""
    g = LocalGrid(NavigationParams(), np.zeros(2))
    cases = [(0.0, -0.01, 5), (-0.0, -0.01, 5), (-0.0, -0.01, 5), (0.0, 0.01, 5), (0.0, 0.01, 6)]
    cases += [(0.0, -0.0, 4), (0.0, 0.0, 4), (math.nan, 0.01, 3), (-2.0, 0.006, 682), (-2.0, 0.006, 682)]
    for a0, da, n in cases:
        scan = LaserScan(0.0, "laser", a0, a0 + da * n, da, 0.0, 0.1, 0.02, 5.6, np.ones(n))
        got, want = g._beam_angles(scan), scan.angles
        assert got.tobytes() == want.tobytes() or (np.isnan(want).all() and np.isnan(got).all())
