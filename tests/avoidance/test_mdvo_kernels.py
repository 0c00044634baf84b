"""MDVO's lean kernels on hand-computed geometry: the ``Obstacles`` set (ray tests with and without a
horizon, remembered obstacles out of view, body-sweep blocking, entry times, point containment),
how ``_current`` / ``_obstacles`` build it from clusters and remembered disks, and ``decide``'s
coverage rule (blind candidates, ``look_index``) in constructed scenes.

Disks are given by ``lim = |c|^2 - R^2``; most values below are exact in binary floating point.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniant.avoidance.mdvo import (
    Choice,
    Obstacles,
    _current,
    _obstacles,
    _select,
    candidate_offsets,
    decide,
)
from omniant.avoidance.params import AvoidanceParams
from omniant.core.types import Clusters

BODY = 0.15
P = AvoidanceParams()
EVERYWHERE = [[0.0, 0.0, 0.0, math.pi, 100.0]]  # fov_table(...).tolist() of one sensor seeing all around
FRONT = [[0.0, 0.0, 0.0, math.radians(60.0), 2.0]]  # +-60 deg, 2 m


def arr(rows: list[list[float]] | list[float]) -> np.ndarray:
    out: np.ndarray = np.asarray(rows, dtype=np.float64)
    return out


def lim_of(c: list[list[float]], radii: list[float]) -> np.ndarray:
    cc = arr(c)
    out: np.ndarray = (cc * cc).sum(axis=1) - arr(radii) ** 2
    return out


def polar(d: float, deg: float) -> list[float]:
    return [d * math.cos(math.radians(deg)), d * math.sin(math.radians(deg))]


def clusters(c: list[list[float]], r: list[float], v: list[list[float]] | None = None) -> Clusters:
    k = len(r)
    vel = np.zeros((k, 2)) if v is None else arr(v).reshape(k, 2)
    measured = np.zeros(k, dtype=bool) if v is None else np.ones(k, dtype=bool)
    return Clusters(arr(c).reshape(k, 2), arr(r), vel, measured)


def offsets_deg(n: int = 72) -> np.ndarray:
    return np.degrees(candidate_offsets(n))


def run(
    pref: tuple[float, float],
    cl: Clusters,
    params: AvoidanceParams = P,
    current: tuple[float, float] = (0.0, 0.0),
    rows: list[list[float]] | None = None,
    remembered: tuple[np.ndarray, np.ndarray] | None = None,
    blind: np.ndarray | None = None,
    out_of_view: np.ndarray | None = None,
) -> Choice:
    off = candidate_offsets(params.n_candidates)
    return decide(
        pref[0], pref[1], current, cl, BODY, EVERYWHERE if rows is None else rows,
        off, np.abs(off), np.cos(off), np.sin(off), params, remembered, blind, out_of_view,
    )


# --- Obstacles.blocks / blocks_outside_view ---------------------------------------------------------

# a static disk of radius 0.5 at (1, 0): a ray at 0.2 m/s straight at it enters at x = 0.5, t = 2.5 s
AHEAD = Obstacles(arr([[1.0, 0.0]]), lim_of([[1.0, 0.0]], [0.5]), None, 1)
FWD = arr([[0.2, 0.0]])


def test_blocks_is_untruncated_by_default_and_the_horizon_cuts_late_entries() -> None:
    assert AHEAD.blocks(FWD).tolist() == [True]
    assert AHEAD.blocks(FWD, 1.0).tolist() == [False]
    assert AHEAD.blocks(FWD, 3.0).tolist() == [True]
    # without remembered obstacles, blocks_outside_view is blocks, horizon included
    assert AHEAD.blocks_outside_view(FWD, np.array([False])).tolist() == [True]
    assert AHEAD.blocks_outside_view(FWD, np.array([False]), 1.0).tolist() == [False]
    assert AHEAD.blocks_outside_view(FWD, np.array([True]), 3.0).tolist() == [True]


# one current disk ahead and one remembered disk behind, both radius 0.5 at 1 m
FRONT_BACK = Obstacles(
    arr([[1.0, 0.0], [-1.0, 0.0]]), lim_of([[1.0, 0.0], [-1.0, 0.0]], [0.5, 0.5]), None, 1, 1
)
FWD_BACK = arr([[0.2, 0.0], [-0.2, 0.0]])


def test_remembered_obstacles_block_only_the_velocities_out_of_view() -> None:
    both = np.array([True, True])
    assert FRONT_BACK.blocks_outside_view(FWD_BACK, both).tolist() == [True, True]
    assert FRONT_BACK.blocks_outside_view(FWD_BACK, np.array([True, False])).tolist() == [True, False]
    assert FRONT_BACK.blocks_outside_view(FWD_BACK, np.array([False, False])).tolist() == [True, False]
    # a horizon applies to both parts: each entry is at 2.5 s
    assert FRONT_BACK.blocks_outside_view(FWD_BACK, both, 1.0).tolist() == [False, False]
    assert FRONT_BACK.blocks_outside_view(FWD_BACK, both, 3.0).tolist() == [True, True]
    assert FRONT_BACK.blocks(FWD_BACK, 1.0).tolist() == [False, False]


# a disk of radius 0.5 at (0, 1) coming at the robot at 0.5 m/s: statically a ray along x only grazes
# it (s = 0), relative to it (w = (0.2, 0.5), s = 0.5, s^2 = 0.25 > 0.29 * 0.75) it enters
MOVER = ([[0.0, 1.0]], [[0.0, -0.5]])


def test_the_current_part_of_blocks_outside_view_keeps_the_obstacle_velocities() -> None:
    cen = arr(MOVER[0] + [[-1.0, 0.0]])
    obs = Obstacles(cen, lim_of(cen.tolist(), [0.5, 0.5]), arr(MOVER[1] + [[0.0, 0.0]]), 1, 1)
    assert obs.blocks_outside_view(FWD, np.array([False])).tolist() == [True]
    assert obs.blocks_outside_view(FWD, np.array([True]), 5.0).tolist() == [True]
    static = Obstacles(cen, obs.lim, None, 1, 1)
    assert static.blocks_outside_view(FWD, np.array([True])).tolist() == [False]


# --- Obstacles.body_block -----------------------------------------------------------------------------


def test_body_block_uses_the_body_disk_every_obstacle_and_the_horizon() -> None:
    # widened radius 0.5, body radius 0.4 at (1, 0): the body disk is entered at x = 0.6, t = 3 s
    obs = Obstacles(arr([[1.0, 0.0]]), lim_of([[1.0, 0.0]], [0.5]), None, 1, 0, lim_of([[1.0, 0.0]], [0.4]))
    v = arr([[0.2, 0.0], [0.0, 0.2], [-0.2, 0.0]])
    assert obs.body_block(v, 0.0).tolist() == [True, False, False]
    assert obs.body_block(v, 2.0).tolist() == [False, False, False]
    assert obs.body_block(v, 4.0).tolist() == [True, False, False]
    # no remembered obstacles: nothing blocks "remembered only"; a (3,) boolean mask all the same
    none = obs.body_block(v, 0.0, remembered_only=True)
    assert none.tolist() == [False, False, False] and none.dtype == np.bool_ and none.shape == (3,)
    # no body disks at all: nothing blocks
    bare = Obstacles(obs.cen, obs.lim, None, 1)
    for only in (False, True):
        out = bare.body_block(v, 0.0, remembered_only=only)
        assert out.tolist() == [False, False, False] and out.dtype == np.bool_


def test_body_block_of_the_remembered_obstacles_alone() -> None:
    # current disks left (0, 1) and right (0, -1), remembered one ahead (1, 0); body radius 0.4
    cen = [[0.0, 1.0], [0.0, -1.0], [1.0, 0.0]]
    obs = Obstacles(arr(cen), lim_of(cen, [0.5] * 3), None, 2, 1, lim_of(cen, [0.4] * 3))
    right, fwd = arr([[0.0, -0.2]]), FWD
    assert obs.body_block(right, 0.0).tolist() == [True]
    assert obs.body_block(right, 0.0, remembered_only=True).tolist() == [False]
    assert obs.body_block(fwd, 0.0, remembered_only=True).tolist() == [True]
    assert obs.body_block(fwd, 2.0, remembered_only=True).tolist() == [False]
    assert obs.body_block(fwd, 4.0, remembered_only=True).tolist() == [True]


def test_body_block_is_relative_to_a_moving_obstacle() -> None:
    cen = MOVER[0]
    obs = Obstacles(arr(cen), lim_of(cen, [0.5]), arr(MOVER[1]), 1, 0, lim_of(cen, [0.4]))
    # w = (0.2, 0.5): s = 0.5, s^2 = 0.25 > 0.29 * 0.84; statically s = 0
    assert obs.body_block(FWD, 0.0).tolist() == [True]
    assert Obstacles(obs.cen, obs.lim, None, 1, 0, obs.body_lim).body_block(FWD, 0.0).tolist() == [False]


# --- Obstacles.contains -----------------------------------------------------------------------------


def test_contains_is_strictly_inside_some_widened_disk() -> None:
    obs = Obstacles(arr([[1.0, 0.0]]), lim_of([[1.0, 0.0]], [0.5]), None, 1)
    assert obs.contains(arr([1.2, 0.3])) is True
    assert obs.contains(arr([0.5, 0.0])) is False  # on the boundary: |p|^2 - 2 p.c + lim = 0 exactly
    assert obs.contains(arr([0.50390625, 0.0])) is True
    assert obs.contains(arr([0.0, 0.0])) is False
    empty = Obstacles(np.zeros((0, 2)), np.zeros(0), None, 0)
    assert empty.contains(arr([0.0, 0.0])) is False
    never = Obstacles(arr([[0.2, 0.0]]), arr([np.inf]), None, 0)
    assert never.contains(arr([0.2, 0.0])) is False


@pytest.mark.parametrize("seed", range(5))
def test_contains_matches_the_distance_to_each_centre(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cen = rng.uniform(-1.0, 1.0, (3, 2))
    rad = rng.uniform(0.1, 0.4, 3)
    obs = Obstacles(cen, lim_of(cen.tolist(), rad.tolist()), None, 3)
    checked = 0
    for p in rng.uniform(-1.5, 1.5, (200, 2)):
        d2 = ((p - cen) ** 2).sum(axis=1) - rad**2
        if np.min(np.abs(d2)) < 1e-9:
            continue
        assert obs.contains(p) == bool((d2 < 0.0).any())
        checked += 1
    assert checked > 150


# --- Obstacles.entry_times --------------------------------------------------------------------------


def test_entry_times_by_hand() -> None:
    obs = Obstacles(arr([[1.0, 0.0]]), lim_of([[1.0, 0.0]], [0.5]), None, 1)
    v = arr([[0.5, 0.0], [0.25, 0.0], [0.0, 0.5], [-0.5, 0.0]])
    assert obs.entry_times(v).tolist() == [1.0, 2.0, math.inf, math.inf]
    # exactly tangent (s = 1, |w|^2 = 1, lim = 1): only touches, never enters
    tangent = Obstacles(arr([[1.0, 0.5]]), arr([1.0]), None, 1)
    assert tangent.entry_times(arr([[1.0, 0.0]])).tolist() == [math.inf]
    # already inside (0.1 m from the centre of a 0.5 m disk): moving in is 0, tangentially or out never
    inside = Obstacles(arr([[0.1, 0.0]]), lim_of([[0.1, 0.0]], [0.5]), None, 1)
    t = inside.entry_times(arr([[0.2, 0.0], [0.0, 0.2], [-0.2, 0.0]]))
    assert t.tolist() == [0.0, math.inf, math.inf]
    # the earliest of two disks
    two = Obstacles(arr([[1.0, 0.0], [2.0, 0.0]]), lim_of([[1.0, 0.0], [2.0, 0.0]], [0.5, 1.75]), None, 2)
    assert two.entry_times(arr([[0.5, 0.0]])).tolist() == [0.5]


def test_entry_times_relative_to_a_moving_obstacle() -> None:
    obs = Obstacles(arr(MOVER[0]), lim_of(MOVER[0], [0.5]), arr(MOVER[1]), 1)
    t = obs.entry_times(FWD)
    assert t.tolist() == pytest.approx([(0.5 - math.sqrt(0.25 - 0.29 * 0.75)) / 0.29], rel=1e-12)
    # a candidate moving with the obstacle: |w|^2 rounds to exactly 0 while s > 0 (5.6e-17): never, not nan
    along = Obstacles(arr([[1.0, 0.0]]), lim_of([[1.0, 0.0]], [0.5]), arr([[0.1, 0.0]]), 1)
    assert along.entry_times(arr([[0.1 + 5e-17, 0.0]])).tolist() == [math.inf]
    # all-zero velocities: the static answer
    still = Obstacles(arr([[1.0, 0.0]]), lim_of([[1.0, 0.0]], [0.5]), np.zeros((1, 2)), 1)
    assert still.entry_times(arr([[0.5, 0.0]])).tolist() == [1.0]


def test_entry_times_with_no_obstacle_are_infinite_for_each_velocity() -> None:
    empty = Obstacles(np.zeros((0, 2)), np.zeros(0), None, 0)
    t = empty.entry_times(arr([[0.2, 0.0], [0.0, 0.2], [0.1, 0.1]]))
    assert t.shape == (3,) and t.dtype == np.float64 and t.tolist() == [math.inf] * 3


def test_entry_times_raise_no_floating_point_errors() -> None:
    # a zero velocity against a not-considered disk (lim = +inf): |w|^2 * lim is 0 * inf, kept inside
    obs = Obstacles(arr([[1.0, 0.0], [0.5, 0.0]]), arr([np.inf, 0.25 - 0.09]), None, 1)
    with np.errstate(all="raise"):
        t = obs.entry_times(arr([[0.0, 0.0], [0.2, 0.0]]))
    assert t.tolist() == [math.inf, pytest.approx(1.0)]


def slow_entry(w: np.ndarray, c: np.ndarray, r: float) -> float:
    """First t >= 0 with |t w - c| < r (geometrically: closest approach and half chord); inf if none."""
    nw2 = float(w @ w)
    s = float(w @ c)
    if s <= 0.0 or nw2 == 0.0:
        return math.inf
    d2 = float(c @ c) - s * s / nw2  # squared distance of the closest approach
    if d2 >= r * r:
        return math.inf
    return max(0.0, s / nw2 - math.sqrt(r * r - d2) / math.sqrt(nw2))


@pytest.mark.parametrize("seed", range(6))
def test_entry_times_match_a_slow_geometric_twin(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    k = 4
    cen = rng.uniform(-1.5, 1.5, (k, 2))
    rad = rng.uniform(0.1, 0.5, k)
    vel = rng.uniform(-0.3, 0.3, (k, 2)) if seed % 2 else None
    obs = Obstacles(cen, lim_of(cen.tolist(), rad.tolist()), vel, k)
    v = rng.uniform(-0.4, 0.4, (60, 2))
    got = obs.entry_times(v)
    for i in range(v.shape[0]):
        vo = np.zeros((k, 2)) if vel is None else vel
        want = min(slow_entry(v[i] - vo[j], cen[j], float(rad[j])) for j in range(k))
        if math.isinf(want):
            assert math.isinf(got[i]) or got[i] > 1e6
        else:
            assert got[i] == pytest.approx(want, rel=1e-6, abs=1e-9)


# --- _current and _obstacles: the Obstacles of clusters and remembered disks ---------------------------


def test_current_static_obstacles_keep_every_cluster_with_inf_for_the_ignored() -> None:
    params = AvoidanceParams(safety_factor=2.0)  # R = (r + 0.15) * 2 + 0.1, R_b = (r + 0.15) * 2
    # considered (0.5, 0) r 0.05; beyond the 0.7 m zone (1.0, 0.5); outside the +-60 deg view (0, -0.4)
    cl = clusters([[0.5, 0.0], [1.0, 0.5], [0.0, -0.4]], [0.05, 0.05, 0.05])
    obs = _current(cl, BODY, FRONT, params)
    assert obs is not None
    assert (obs.n_considered, obs.n_remembered, obs.vel) == (1, 0, None)
    np.testing.assert_array_equal(obs.cen, cl.centroid)
    np.testing.assert_allclose(obs.lim[:1], [0.25 - 0.5**2], atol=1e-15)
    assert obs.body_lim is not None
    np.testing.assert_allclose(obs.body_lim[:1], [0.25 - 0.4**2], rtol=1e-12)
    assert obs.lim[1:].tolist() == [math.inf, math.inf]
    assert obs.body_lim[1:].tolist() == [math.inf, math.inf]
    # every cluster considered: nothing set to inf
    both = _current(clusters([[0.5, 0.0], [0.0, 0.6]], [0.05, 0.1]), BODY, EVERYWHERE, params)
    assert both is not None and both.n_considered == 2 and both.body_lim is not None
    np.testing.assert_allclose(both.lim, [0.25 - 0.25, 0.36 - 0.6**2], atol=1e-15)
    np.testing.assert_allclose(both.body_lim, [0.25 - 0.16, 0.36 - 0.25], rtol=1e-12)


def test_current_moving_obstacles_keep_only_the_considered_with_their_velocities() -> None:
    vel = [[-0.1, 0.0], [0.0, 0.0], [0.0, 0.2]]
    cl = clusters([[0.5, 0.0], [1.5, 0.0], [0.0, 0.6]], [0.05, 0.05, 0.1], vel)
    obs = _current(cl, BODY, EVERYWHERE, P)  # the one at 1.5 m is beyond the warning zone
    assert obs is not None
    assert (obs.n_considered, obs.n_remembered) == (2, 0)
    np.testing.assert_array_equal(obs.cen, [[0.5, 0.0], [0.0, 0.6]])
    assert obs.vel is not None
    np.testing.assert_array_equal(obs.vel, [[-0.1, 0.0], [0.0, 0.2]])
    np.testing.assert_allclose(obs.lim, [0.25 - 0.3**2, 0.36 - 0.35**2], rtol=1e-12)
    assert obs.body_lim is not None
    np.testing.assert_allclose(obs.body_lim, [0.25 - 0.2**2, 0.36 - 0.25**2], rtol=1e-12)
    # nothing at all, or no sensor: nothing considered
    assert _current(Clusters(), BODY, EVERYWHERE, P) is None
    assert _current(cl, BODY, [], P) is None


# remembered (robot frame), warning zone 0.5, safety factor 2: (0.3, 0.4) r 0.05 (surface 0.45, near),
# (0.75, 0) r 0.25 (surface exactly 0.5: near, the bound is inclusive), (2, 0) r 0.1 (far)
ZONE = AvoidanceParams(warning_zone_m=0.5, safety_factor=2.0)
MEM = (arr([[0.3, 0.4], [0.75, 0.0], [2.0, 0.0]]), arr([0.05, 0.25, 0.1]))


def test_remembered_obstacles_alone_take_the_warning_zone_only() -> None:
    obs = _obstacles(Clusters(), BODY, EVERYWHERE, ZONE, MEM)
    assert obs is not None
    assert (obs.n_considered, obs.n_remembered, obs.vel) == (0, 2, None)
    assert isinstance(obs.n_considered, int)
    np.testing.assert_array_equal(obs.cen, [[0.3, 0.4], [0.75, 0.0]])
    # R_b = (r + 0.15) * 2: 0.4 and 0.8; R = R_b + 0.1
    np.testing.assert_allclose(obs.lim, [0.25 - 0.5**2, 0.5625 - 0.9**2], atol=1e-15)
    assert obs.body_lim is not None
    np.testing.assert_allclose(obs.body_lim, [0.25 - 0.4**2, 0.5625 - 0.8**2], rtol=1e-12)
    # nothing near: nothing considered; no remembered ones: the current ones alone
    assert _obstacles(Clusters(), BODY, EVERYWHERE, ZONE, (MEM[0][2:], MEM[1][2:])) is None
    assert _obstacles(Clusters(), BODY, EVERYWHERE, ZONE, (np.zeros((0, 2)), np.zeros(0))) is None


def test_remembered_obstacles_come_after_the_current_static_ones() -> None:
    cl = clusters([[-0.5, 0.0], [3.0, 0.0]], [0.05, 0.05])  # considered; far
    cur = _current(cl, BODY, EVERYWHERE, ZONE)
    obs = _obstacles(cl, BODY, EVERYWHERE, ZONE, MEM)
    assert cur is not None and obs is not None and cur.body_lim is not None and obs.body_lim is not None
    assert (obs.n_considered, obs.n_remembered, obs.vel) == (1, 2, None)
    np.testing.assert_array_equal(obs.cen, [[-0.5, 0.0], [3.0, 0.0], [0.3, 0.4], [0.75, 0.0]])
    np.testing.assert_array_equal(obs.lim[:2], cur.lim)
    np.testing.assert_array_equal(obs.body_lim[:2], cur.body_lim)
    np.testing.assert_allclose(obs.body_lim[:1], [0.25 - 0.4**2], rtol=1e-12)
    np.testing.assert_allclose(obs.body_lim[2:], [0.25 - 0.4**2, 0.5625 - 0.8**2], rtol=1e-12)


def test_remembered_obstacles_with_moving_current_ones_are_static() -> None:
    cl = clusters(MOVER[0], [0.05], MOVER[1])  # surface 0.95 m, inside a 1 m zone; R = 0.5
    obs = _obstacles(cl, BODY, EVERYWHERE, AvoidanceParams(warning_zone_m=1.0, safety_factor=2.0), MEM)
    assert obs is not None and obs.vel is not None
    assert (obs.n_considered, obs.n_remembered) == (1, 2)
    np.testing.assert_array_equal(obs.vel, [[0.0, -0.5], [0.0, 0.0], [0.0, 0.0]])
    # the mover's velocity counts: statically x is clear of it (s = 0), relative to it it is not
    assert obs.blocks_outside_view(FWD, np.array([False])).tolist() == [True]
    # running from it faster than it comes (w = (0, -0.1)): clear of it
    assert obs.blocks_outside_view(arr([[0.0, -0.6]]), np.array([False])).tolist() == [False]


# --- _select ---------------------------------------------------------------------------------------------


def test_an_exact_tie_goes_left_with_no_current_motion_whatever_the_path_weight() -> None:
    # only 65 deg left (13) and 65 deg right (59) are free: with no current motion the path weight
    # plays no part and the tie goes to the lower index, the left
    off = candidate_offsets(72)
    infeasible = np.ones(72, dtype=bool)
    infeasible[[13, 59]] = False
    for w in (0.0, 0.25, 0.5, 0.999):
        assert _select(1.0, 0.0, (0.0, 0.0), infeasible, off, np.abs(off), w) == 13
        assert _select(-1.0, -0.5, (0.0, 0.0), infeasible, off, np.abs(off), w) == 13
    assert _select(1.0, 0.0, (0.1, -0.1), infeasible, off, np.abs(off), 0.5) == 59


# --- decide: horizon, coverage rule, look ---------------------------------------------------------------


def test_decide_applies_the_time_horizon_with_and_without_out_of_view() -> None:
    # (0.6, 0) r 0.05: R = 0.3, entered at 0.3 m, 1.5 s at 0.2 m/s
    cl = clusters([[0.6, 0.0]], [0.05])
    soon = AvoidanceParams(time_horizon_s=1.0)
    assert run((0.2, 0.0), cl, soon).index == 0
    assert run((0.2, 0.0), cl, soon, out_of_view=np.zeros(72, dtype=bool)).index == 0
    assert run((0.2, 0.0), cl).index != 0
    assert run((0.2, 0.0), cl, out_of_view=np.zeros(72, dtype=bool)).index != 0


def test_decide_without_a_coverage_rule_reports_nothing_blind() -> None:
    ch = run((0.2, 0.0), clusters([[0.5, 0.0]], [0.05]))
    assert ch.index == 8
    assert ch.preferred_blind is False and ch.n_blind == 0 and ch.look_index == -1 and ch.blind is None
    # blocked all around (a ring), still nothing blind and nothing to look at
    ring = clusters([polar(0.35, a) for a in range(0, 360, 30)], [0.05] * 12)
    ch = run((0.2, 0.0), ring)
    assert (ch.index, ch.velocity, ch.n_blind, ch.look_index, ch.preferred_blind) == (-1, None, 0, -1, False)


REAR = np.abs(offsets_deg()) > 90.0  # candidates 19..53 uncovered


def test_blind_candidates_are_excluded_together_with_the_blocked_ones() -> None:
    # (0.5, 0) r 0.05 blocks |offset| < 36.87 deg; the rear is blind: 40 deg left wins
    ch = run((0.2, 0.0), clusters([[0.5, 0.0]], [0.05]), blind=REAR)
    assert ch.index == 8 and ch.velocity is not None
    np.testing.assert_allclose(ch.velocity, polar(0.2, 40.0), atol=1e-15)
    assert ch.preferred_blind is False and ch.n_blind == 35 and ch.look_index == -1
    assert ch.blind is REAR
    # blind candidates, nothing considered: the preferred velocity, nothing to look at
    ch = run((0.2, 0.0), Clusters(), blind=REAR)
    assert (ch.index, ch.n_blind, ch.look_index, ch.preferred_blind) == (0, 35, -1, False)
    assert ch.obstacles is None and ch.blind is REAR
    # the blind mask all clear: no blind candidate counted
    ch = run((0.2, 0.0), Clusters(), blind=np.zeros(72, dtype=bool))
    assert (ch.index, ch.n_blind, ch.look_index, ch.preferred_blind) == (0, 0, -1, False)


def test_a_blind_preferred_direction_is_reported_and_avoided() -> None:
    blind = np.zeros(72, dtype=bool)
    blind[0] = True
    ch = run((0.2, 0.0), Clusters(), blind=blind)
    assert ch.preferred_blind is True and ch.n_blind == 1 and ch.index == 1 and ch.look_index == -1
    blind[1] = True  # 5 deg left too: 5 deg right
    ch = run((0.2, 0.0), Clusters(), blind=blind)
    assert ch.preferred_blind is True and ch.n_blind == 2 and ch.index == 71


def test_every_candidate_blind_and_nothing_considered_looks_at_the_preferred_one() -> None:
    ch = run((0.2, 0.0), Clusters(), blind=np.ones(72, dtype=bool))
    assert (ch.index, ch.velocity, ch.look_index, ch.n_blind, ch.preferred_blind) == (-1, None, 0, 72, True)


# disks of widened radius 0.35 at 0.4 m, 0 and +-60 deg: they block |offset| < 121.04 deg, every covered
# candidate (|offset| <= 90 deg); out of view, 125 deg left (25) and right (47) are the least deviations
HALF_RING = clusters([polar(0.4, 0.0), polar(0.4, 60.0), polar(0.4, -60.0)], [0.1, 0.1, 0.1])


def test_when_every_covered_candidate_is_blocked_look_is_the_best_one_out_of_view() -> None:
    ch = run((0.2, 0.0), HALF_RING, blind=REAR)
    assert (ch.index, ch.velocity, ch.n_blind, ch.preferred_blind) == (-1, None, 35, False)
    assert ch.look_index == 25  # the tie goes left
    assert ch.candidates is not None and ch.n_considered == 3
    # moving right-backwards (-135 deg): the path weight picks the right side
    ch = run((0.2, 0.0), HALF_RING, current=(-0.1, -0.1), blind=REAR)
    assert (ch.index, ch.look_index) == (-1, 47)
    ch = run((0.2, 0.0), HALF_RING, current=(-0.1, 0.1), blind=REAR)
    assert (ch.index, ch.look_index) == (-1, 25)
    # with no path weight the current motion plays no part
    ch = run((0.2, 0.0), HALF_RING, AvoidanceParams(path_weight=0.0), current=(-0.1, -0.1), blind=REAR)
    assert (ch.index, ch.look_index) == (-1, 25)
    # the preferred direction (0.2, 0.1) rotates every offset: look is 25 / 47 candidates from it
    ch = run((0.2, -0.1), HALF_RING, current=(-0.1, -0.1), blind=REAR)
    assert ch.index == -1 and ch.look_index >= 0
    assert ch.candidates is not None
    ang = math.degrees(math.atan2(ch.candidates[ch.look_index][1], ch.candidates[ch.look_index][0]))
    # the half ring blocks bearings |b| < 121.04 deg; look is the free bearing nearest the preferred
    # -26.6 deg direction, weighted towards -135 deg
    assert abs(ang) > 121.0


def test_remembered_obstacles_block_in_decide_out_of_view_and_on_the_near_flank() -> None:
    # goal behind, a remembered disk behind (-0.75, 0) r 0.05 (its surface at the warning zone's
    # edge), wholly out of the +-60 deg view: out of view it blocks; flagged in view, the ray towards
    # it enters its widened disk (0.3 m) after 0.45 m, 2.25 s at 0.2 m/s, beyond the stretch the
    # coverage rule leaves unchecked (0.25 m, 1.25 s): it does not
    far = (arr([[-0.75, 0.0]]), arr([0.05]))
    oov = ~REAR  # the candidates towards the goal, behind the robot
    ch = run((-0.2, 0.0), Clusters(), rows=FRONT, remembered=far, out_of_view=oov)
    assert ch.index == 5 and ch.n_remembered == 1 and ch.n_considered == 0
    in_view = np.zeros(72, dtype=bool)
    ch = run((-0.2, 0.0), Clusters(), rows=FRONT, remembered=far, out_of_view=in_view)
    assert ch.index == 0
    ch = run((-0.2, 0.0), Clusters(), rows=FRONT, remembered=far)
    assert ch.index == 5
    # at (-0.5, 0) the ray enters after 0.2 m (1 s): a hidden disk that near blocks the ways into it
    # within 1.25 s: up to 25 deg off (30 deg enters after 0.267 m), where out of view it blocks 35 deg
    near = (arr([[-0.5, 0.0]]), arr([0.05]))
    ch = run((-0.2, 0.0), Clusters(), rows=FRONT, remembered=near, out_of_view=in_view)
    assert ch.index == 6
    assert run((-0.2, 0.0), Clusters(), rows=FRONT, remembered=near, out_of_view=oov).index == 8
    # without the coverage rule (coverage_distance_m = 0) there is no unchecked stretch
    thesis_like = AvoidanceParams(coverage_distance_m=0.0)
    ch = run((-0.2, 0.0), Clusters(), thesis_like, rows=FRONT, remembered=near, out_of_view=in_view)
    assert ch.index == 0
    # a remembered disk that straddles the view (its other part is seen now) never blocks in view
    edge = (arr([[-0.5 * math.cos(math.radians(115.0)), 0.5 * math.sin(math.radians(62.0))]]), arr([0.05]))
    ch = run((-0.2, 0.0), Clusters(), rows=FRONT, remembered=edge, out_of_view=in_view)
    assert ch.n_remembered == 1 and ch.index == 0
