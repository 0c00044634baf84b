"""MDVO: candidates, the ray/cone test against a slow twin, filtering, and the least-deviation choice.

Over 400 lines because MDVO has two paths to one answer (``choose_velocity`` / ``infeasible_candidates``
and the controller's ``decide``), and each behaviour is checked on both against the same slow twins.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniant.avoidance.mdvo import (
    SensorFov,
    candidate_offsets,
    candidate_velocities,
    choose_velocity,
    considered_mask,
    decide,
    fov_table,
    in_fov,
    infeasible_candidates,
    widened_radius,
)
from omniant.avoidance.params import AvoidanceParams
from omniant.core.types import Clusters

BODY = 0.15
P = AvoidanceParams()
LIDAR = SensorFov(0.08, 0.0, 0.0, math.radians(120.0), 1.0)
EVERYWHERE = SensorFov(0.0, 0.0, 0.0, math.pi, 100.0)


def clusters(c: list[list[float]], r: list[float], v: list[list[float]] | None = None) -> Clusters:
    k = len(r)
    vel = np.zeros((k, 2)) if v is None else np.asarray(v, dtype=np.float64)
    return Clusters(
        np.asarray(c, dtype=np.float64).reshape(k, 2),
        np.asarray(r, dtype=np.float64),
        vel,
        np.zeros(k, dtype=bool) if v is None else np.ones(k, dtype=bool),
    )


def slow_hit(w: np.ndarray, c: np.ndarray, R: float) -> tuple[bool, float]:
    """Does the ray t w (t >= 0) enter the open disk (c, R)? Also how far from the boundary."""
    d = math.hypot(c[0], c[1])
    dot = w[0] * c[0] + w[1] * c[1]
    if d <= R:  # inside: only moving away (or tangentially) is allowed
        return dot > 0.0, abs(dot) / max(math.hypot(w[0], w[1]), 1e-300)
    nw = math.hypot(w[0], w[1])
    closest = d if dot <= 0.0 or nw == 0.0 else abs(w[0] * c[1] - w[1] * c[0]) / nw
    return closest < R, abs(closest - R) if dot > 0.0 else math.inf


def slow_infeasible(cands, cen, rad, vel, body, params) -> tuple[np.ndarray, np.ndarray]:
    R = [(r + body) * params.safety_factor + params.safety_margin_m for r in rad]
    out = np.zeros(len(cands), dtype=bool)
    margin = np.full(len(cands), np.inf)
    for i, v in enumerate(cands):
        for c, Rk, vo in zip(cen, R, vel, strict=True):
            hit, m = slow_hit(np.asarray(v) - vo, np.asarray(c), Rk)
            out[i] |= hit
            margin[i] = min(margin[i], m)
    return out, margin


def test_candidates_include_the_preferred_velocity_exactly_and_are_evenly_spaced() -> None:
    pref = np.array([0.123, -0.0456])
    cand = candidate_velocities(pref, 72, math.hypot(*pref))
    assert cand.shape == (72, 2)
    assert np.array_equal(cand[0], pref) or np.allclose(cand[0], pref, rtol=0, atol=1e-17)
    ang = np.arctan2(cand[:, 1], cand[:, 0]) - math.atan2(pref[1], pref[0])
    np.testing.assert_allclose(
        np.sort((ang + 1e-9) % (2 * math.pi)), np.arange(72) * 2 * math.pi / 72, atol=1e-8
    )
    off = candidate_offsets(72)
    np.testing.assert_array_equal(np.abs(off[1:36]), np.abs(off[71:36:-1]))  # exactly symmetric


def test_head_on_static_obstacle_forces_a_side_step_that_clears_the_widened_disk() -> None:
    cl = clusters([[0.5, 0.0]], [0.05])
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), cl, BODY, [LIDAR], P)
    assert res.feasible and res.index != 0 and res.n_obstacles_considered == 1
    R = float(widened_radius(np.array([0.05]), BODY, P)[0])
    v = res.velocity
    assert math.hypot(*v) == pytest.approx(0.2)
    # the straight path along v passes the centroid at a distance >= R
    closest = abs(v[0] * 0.0 - v[1] * 0.5) / math.hypot(*v)
    assert closest >= R
    # and it is the smallest such deviation: one candidate step less would hit
    dev = abs(math.atan2(v[1], v[0]))
    assert dev == pytest.approx(math.ceil(math.asin(R / 0.5) / math.radians(5.0) - 1e-12) * math.radians(5.0))
    assert res.infeasible[res.index - 1 if res.index < 36 else (res.index + 1) % 72]


def test_moving_obstacle_makes_a_statically_clear_direction_infeasible() -> None:
    pref = np.array([0.2, 0.0])
    cand = candidate_velocities(pref, 72, 0.2)
    cen, rad = np.array([[0.5, 0.5]]), np.array([0.05])
    still = infeasible_candidates(cand, cen, rad, np.zeros((1, 2)), BODY, P)
    moving = infeasible_candidates(cand, cen, rad, np.array([[0.0, -0.3]]), BODY, P)
    assert not still[0] and moving[0]
    res_still = choose_velocity(pref, np.zeros(2), clusters([[0.5, 0.5]], [0.05]), BODY, [LIDAR], P)
    res_moving = choose_velocity(
        pref, np.zeros(2), clusters([[0.5, 0.5]], [0.05], [[0.0, -0.3]]), BODY, [LIDAR], P
    )
    assert res_still.index == 0 and res_moving.index != 0
    # the chosen velocity is clear in relative terms
    w = res_moving.velocity - np.array([0.0, -0.3])
    assert not slow_hit(w, cen[0], float(widened_radius(rad, BODY, P)[0]))[0]


def test_obstacles_behind_the_lidar_or_beyond_the_warning_zone_are_ignored() -> None:
    back = clusters([[-0.4, 0.0]], [0.05])
    res = choose_velocity(np.array([-0.2, 0.0]), np.zeros(2), back, BODY, [LIDAR], P)
    assert res.index == 0 and res.n_obstacles_considered == 0
    res = choose_velocity(np.array([-0.2, 0.0]), np.zeros(2), back, BODY, [LIDAR, EVERYWHERE], P)
    assert res.index != 0 and res.n_obstacles_considered == 1
    far = clusters([[0.9, 0.0]], [0.05])  # surface 0.85 m > 0.7 m
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), far, BODY, [LIDAR], P)
    assert res.index == 0 and res.n_obstacles_considered == 0
    # the zone is measured to the surface: a big cluster with its centroid beyond 0.7 m counts
    big = clusters([[0.9, 0.0]], [0.25])
    assert considered_mask(big.centroid, big.radius, [LIDAR], P).tolist() == [True]
    assert choose_velocity(np.array([0.2, 0.0]), np.zeros(2), big, BODY, [LIDAR], P).index != 0
    # no active sensor: nothing is considered
    assert considered_mask(big.centroid, big.radius, [], P).tolist() == [False]


def test_fov_bearing_is_widened_by_the_angular_radius() -> None:
    narrow = [SensorFov(0.0, 0.0, 0.0, math.radians(30.0), 2.0)]
    # bearing 35 deg at 0.5 m: outside 30 deg for a point, inside for a 0.1 m disk (asin(0.2) = 11.5 deg)
    c = np.array([[0.5 * math.cos(math.radians(35)), 0.5 * math.sin(math.radians(35))]])
    assert in_fov(c, np.array([0.0]), narrow).tolist() == [False]
    assert in_fov(c, np.array([0.1]), narrow).tolist() == [True]
    # range: the near surface must be within the sensor range
    assert in_fov(np.array([[2.05, 0.0]]), np.array([0.1]), narrow).tolist() == [True]
    assert in_fov(np.array([[2.2, 0.0]]), np.array([0.1]), narrow).tolist() == [False]
    # a sensor origin inside the disk sees it whatever the bearing
    assert in_fov(np.array([[-0.05, 0.0]]), np.array([0.1]), narrow).tolist() == [True]
    # a rotated, offset sensor
    side = [SensorFov(0.0, 0.1, math.pi / 2, math.radians(10.0), 1.0)]
    assert in_fov(np.array([[0.0, 0.6], [0.6, 0.0]]), np.zeros(2), side).tolist() == [True, False]


def test_inside_the_widened_disk_only_moving_away_is_allowed() -> None:
    cand = candidate_velocities(np.array([0.2, 0.0]), 72, 0.2)
    c = np.array([[0.2, 0.1]])  # well inside R = 0.3
    inf = infeasible_candidates(cand, c, np.array([0.05]), np.zeros((1, 2)), BODY, P)
    toward = cand @ c[0] > 1e-12
    away = cand @ c[0] < -1e-12
    assert np.all(inf[toward]) and not np.any(inf[away])


def test_no_feasible_candidate() -> None:
    ring = [[0.35 * math.cos(a), 0.35 * math.sin(a)] for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    res = choose_velocity(
        np.array([0.2, 0.0]), np.zeros(2), clusters(ring, [0.05] * 12), BODY, [EVERYWHERE], P
    )
    assert not res.feasible and res.index == -1 and np.all(res.velocity == 0.0) and res.infeasible.all()


def test_zero_preferred_velocity_gives_zero() -> None:
    res = choose_velocity(np.zeros(2), np.array([0.2, 0.0]), clusters([[0.3, 0.0]], [0.05]), BODY, [LIDAR], P)
    assert res.feasible and res.index == -1 and np.all(res.velocity == 0.0)


def test_speed_is_capped_at_cruise() -> None:
    res = choose_velocity(np.array([1.0, 1.0]), np.zeros(2), Clusters(), BODY, [LIDAR], P)
    assert math.hypot(*res.velocity) == pytest.approx(P.cruise_speed_mps)
    res = choose_velocity(np.array([0.05, 0.0]), np.zeros(2), Clusters(), BODY, [LIDAR], P)
    np.testing.assert_allclose(res.velocity, [0.05, 0.0])


def random_scene(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    k = int(rng.integers(0, 8))
    cen = rng.uniform(-1.0, 1.0, size=(k, 2))
    rad = rng.uniform(0.0, 0.2, size=k)
    vel = rng.uniform(-0.3, 0.3, size=(k, 2)) * (rng.uniform(size=(k, 1)) < 0.5)
    pref = rng.uniform(-0.3, 0.3, size=2)
    return cen, rad, vel, pref


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_ray_test_matches_a_slow_geometric_twin(seed: int) -> None:
    cen, rad, vel, pref = random_scene(seed)
    cand = candidate_velocities(pref, 36, 0.2)
    fast = infeasible_candidates(cand, cen, rad, vel, BODY, P)
    slow, margin = slow_infeasible(cand, cen, rad, vel, BODY, P)
    clear = margin > 1e-9
    np.testing.assert_array_equal(fast[clear], slow[clear])


def brute_force_choice(pref, current, cl, body, fovs, params) -> int:
    n = params.n_candidates
    speed = min(math.hypot(*pref), params.cruise_speed_mps)
    th = math.atan2(pref[1], pref[0])
    cons = considered_mask(cl.centroid, cl.radius, fovs, params)
    best, best_cost = -1, math.inf
    for k in range(n):
        a = 2 * math.pi * k / n
        v = np.array([speed * math.cos(th + a), speed * math.sin(th + a)])
        bad = False
        for j in np.flatnonzero(cons):
            R = (cl.radius[j] + body) * params.safety_factor + params.safety_margin_m
            bad |= slow_hit(v - cl.velocity[j], cl.centroid[j], R)[0]
        if bad:
            continue
        dev = min(k, n - k) * 2 * math.pi / n
        cost = dev
        if math.hypot(*current) > 0:
            dcur = abs((th + a - math.atan2(current[1], current[0]) + math.pi) % (2 * math.pi) - math.pi)
            cost += params.path_weight * dcur
        if cost < best_cost - 1e-12:
            best, best_cost = k, cost
    return best


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), weight=st.sampled_from([0.0, 0.25, 0.9]))
def test_choice_is_the_least_cost_feasible_candidate(seed: int, weight: float) -> None:
    cen, rad, vel, pref = random_scene(seed)
    if math.hypot(*pref) < 1e-6:
        return
    rng = np.random.default_rng(seed + 1)
    current = rng.uniform(-0.2, 0.2, size=2) * (rng.uniform() < 0.7)
    params = AvoidanceParams(path_weight=weight, n_candidates=36)
    cl = Clusters(cen, rad, vel, np.zeros(len(rad), dtype=bool))
    res = choose_velocity(pref, current, cl, BODY, [LIDAR], params)
    cand = candidate_velocities(pref, 36, min(math.hypot(*pref), params.cruise_speed_mps))
    cons = considered_mask(cen, rad, [LIDAR], params)
    _, margin = slow_infeasible(cand, cen[cons], rad[cons], vel[cons], BODY, params)
    if np.any(margin < 1e-9):
        return  # a candidate on a cone boundary: the two tests may legitimately differ
    assert res.index == brute_force_choice(pref, current, cl, BODY, [LIDAR], params)
    if weight == 0.0 and res.feasible:
        dev = np.abs(candidate_offsets(36))
        assert dev[res.index] == dev[~res.infeasible].min()


def slow_in_fov(c: np.ndarray, r: float, fovs: list[SensorFov]) -> tuple[bool, float]:
    """Scalar twin of ``in_fov`` for one obstacle; also the distance of the decision to a boundary."""
    seen, margin = False, math.inf
    for f in fovs:
        d = math.hypot(c[0] - f.x, c[1] - f.y)
        margin = min(margin, abs(d - r))
        if d <= r:
            seen = True
            continue
        bearing = abs((math.atan2(c[1] - f.y, c[0] - f.x) - f.yaw + math.pi) % (2 * math.pi) - math.pi)
        ang = math.asin(min(1.0, r / d))
        margin = min(margin, abs(bearing - f.half_angle_rad - ang), abs(d - r - f.range_m))
        seen |= bearing <= f.half_angle_rad + ang and d - r <= f.range_m
    return seen, margin


@pytest.mark.parametrize("seed", range(30))
def test_in_fov_matches_a_scalar_twin_for_several_sensors_without_fp_errors(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 30))
    cen = rng.uniform(-1.5, 1.5, size=(k, 2))
    rad = rng.uniform(0.0, 0.3, size=k)
    rad[0] = 0.0
    lo, hi = [-0.1, -0.1, -3.2, 0.1, 0.2], [0.1, 0.1, 3.2, 3.2, 2.0]  # x, y, yaw, half angle, range
    fovs = [SensorFov(*(float(v) for v in row)) for row in rng.uniform(lo, hi, (2, 5))]
    fovs.append(SensorFov(float(cen[0, 0]), float(cen[0, 1]), 0.0, 0.5, 1.0))  # on a zero-radius obstacle
    with np.errstate(all="raise"):  # no 0 / 0 or asin(> 1) anywhere
        both = in_fov(cen, rad, fovs)
        parts = [in_fov(cen, rad, [f]) for f in fovs]
    np.testing.assert_array_equal(both, np.logical_or.reduce(parts))
    assert both[0]  # a sensor inside (on) the disk sees it
    for j in range(k):
        seen, margin = slow_in_fov(cen[j], float(rad[j]), fovs)
        if margin > 1e-9:
            assert bool(both[j]) == seen, j


@pytest.mark.parametrize("seed", range(30))
def test_static_obstacles_take_the_zero_velocity_branch_with_the_same_answer(seed: int) -> None:
    # all-static scenes (every LIDAR cluster) skip the v_o terms; check them against the slow twin,
    # and against the moving branch fed a velocity too small to matter
    rng = np.random.default_rng(100 + seed)
    k = int(rng.integers(1, 10))
    cen = rng.uniform(-1.0, 1.0, size=(k, 2))
    rad = rng.uniform(0.0, 0.2, size=k)
    cand = candidate_velocities(rng.uniform(-0.3, 0.3, size=2), 72, 0.2)
    fast = infeasible_candidates(cand, cen, rad, np.zeros((k, 2)), BODY, P)
    slow, margin = slow_infeasible(cand, cen, rad, np.zeros((k, 2)), BODY, P)
    clear = margin > 1e-9
    np.testing.assert_array_equal(fast[clear], slow[clear])
    tiny = np.zeros((k, 2))
    tiny[0, 0] = 1e-15
    np.testing.assert_array_equal(infeasible_candidates(cand, cen, rad, tiny, BODY, P)[clear], fast[clear])


def _entry_time_reference(v: np.ndarray, c: np.ndarray, vo: np.ndarray, big_r: float) -> float:
    """Slow twin: first t >= 0 with |t (v - vo) - c| <= R (inf if never), by the quadratic."""
    wx, wy = float(v[0] - vo[0]), float(v[1] - vo[1])
    cx, cy = float(c[0]), float(c[1])
    a = wx * wx + wy * wy
    b = -2.0 * (wx * cx + wy * cy)
    k = cx * cx + cy * cy - big_r * big_r
    if k <= 0.0:
        return 0.0 if (wx * cx + wy * cy) > 0.0 else math.inf  # inside: only moving away is allowed
    disc = b * b - 4.0 * a * k
    if a == 0.0 or disc <= 0.0:
        return math.inf
    t1 = (-b - math.sqrt(disc)) / (2.0 * a)
    return t1 if t1 >= 0.0 else math.inf


@pytest.mark.parametrize("seed", range(6))
def test_time_horizon_blocks_only_collisions_within_it(seed: int) -> None:
    rng = np.random.default_rng(seed)
    horizon = float(rng.uniform(0.5, 6.0))
    params = AvoidanceParams(time_horizon_s=horizon)
    k = 6
    centroids = rng.uniform(-2.0, 2.0, (k, 2))
    radii = rng.uniform(0.0, 0.2, k)
    velocities = rng.uniform(-0.15, 0.15, (k, 2)) * (rng.uniform(size=(k, 1)) < 0.5)
    candidates = candidate_velocities(np.array([0.2, 0.0]), 72, 0.2)
    got = infeasible_candidates(candidates, centroids, radii, velocities, 0.15, params)
    widened = widened_radius(radii, 0.15, params)
    checked = 0
    for i, v in enumerate(candidates):
        times = [_entry_time_reference(v, centroids[j], velocities[j], float(widened[j])) for j in range(k)]
        t_min = min(times)
        if abs(t_min - horizon) < 1e-6:
            continue  # on the horizon's edge: rounding decides
        checked += 1
        assert bool(got[i]) == (t_min <= horizon), (i, t_min, horizon)
    assert checked > 60


def test_time_horizon_frees_a_far_obstacle_dead_ahead() -> None:
    centroid, radius = np.array([[2.0, 0.0]]), np.array([0.1])
    ahead = np.array([[0.2, 0.0]])
    # widened radius 0.1 + 0.15 + 0.10 = 0.35: entered after (2 - 0.35) / 0.2 = 8.25 s
    for horizon, blocked in ((0.0, True), (5.0, False), (8.0, False), (8.5, True)):
        params = AvoidanceParams(time_horizon_s=horizon)
        got = infeasible_candidates(ahead, centroid, radius, np.zeros((1, 2)), 0.15, params)
        assert bool(got[0]) is blocked, horizon


# --- static scenes with obstacles out of consideration, and the controller's kernel ``decide`` ---

RADAR_LIKE = SensorFov(0.08, 0.0, 0.0, math.radians(60.0), 1.0)


def polar(d: float, deg: float) -> list[float]:
    return [d * math.cos(math.radians(deg)), d * math.sin(math.radians(deg))]


# preferred (0.2, 0); widened radii R = r + 0.15 + 0.10:
#   C (0.5 m, 0 deg, r 0.05): considered; R 0.30 blocks |direction| < asin(0.3 / 0.5) = 36.87 deg
#   A (1.0 m, 40 deg, r 0.05): in the field of view, surface 0.95 m > 0.7 m warning zone: ignored;
#     if considered it would block 40 +- asin(0.3) = 22.5..57.5 deg
#   B (0.5 m, 70 deg, r 0.02): surface 0.48 m, but at 79 deg from the sensor (> 60 + 2.4 deg): unseen;
#     if seen it would block 70 +- asin(0.27 / 0.5) = 37.3..102.7 deg
SCENE = (np.array([[0.5, 0.0], polar(1.0, 40.0), polar(0.5, 70.0)]), np.array([0.05, 0.05, 0.02]))


def static_scene(keep: list[int] | None = None) -> Clusters:
    cen, rad = SCENE
    idx = list(range(3)) if keep is None else keep
    return clusters(cen[idx].tolist(), rad[idx].tolist())


def test_static_scene_ignores_obstacles_outside_the_warning_zone_and_every_fov() -> None:
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), static_scene(), BODY, [RADAR_LIKE], P)
    # C alone decides: +-5..35 deg blocked, so the least deviation is 40 deg, left on the tie (index 8)
    blocked = [k for k in range(72) if min(k, 72 - k) * 5 < 36.87]
    assert np.flatnonzero(res.infeasible).tolist() == blocked
    assert (res.index, res.n_obstacles_considered, res.feasible) == (8, 1, True)
    np.testing.assert_allclose(
        res.velocity, [0.2 * math.cos(math.radians(40)), 0.2 * math.sin(math.radians(40))]
    )
    alone = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), static_scene([0]), BODY, [RADAR_LIKE], P)
    np.testing.assert_array_equal(res.infeasible, alone.infeasible)
    np.testing.assert_array_equal(res.velocity, alone.velocity)


def test_the_ignored_obstacles_would_change_the_choice_if_considered() -> None:
    # the difference the filtering makes: each ignored obstacle, once considered, blocks the 40 deg side
    wide_zone = AvoidanceParams(warning_zone_m=2.0)  # A now considered: left blocked to 55 deg
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), static_scene(), BODY, [RADAR_LIKE], wide_zone)
    assert (res.index, res.n_obstacles_considered) == (64, 2)  # 40 deg right beats 60 deg left
    assert np.flatnonzero(res.infeasible[:36]).tolist() == list(range(12))
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), static_scene(), BODY, [EVERYWHERE], P)
    assert (res.index, res.n_obstacles_considered) == (64, 2)  # B now seen: left blocked to 100 deg
    assert np.flatnonzero(res.infeasible[:36]).tolist() == list(range(21))


def test_an_ignored_moving_obstacle_takes_the_masked_branch_with_the_same_answer() -> None:
    cen, rad = SCENE
    moving = clusters(cen.tolist(), rad.tolist(), [[0.0, 0.0], [-0.3, 0.0], [0.0, -0.3]])
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), moving, BODY, [RADAR_LIKE], P)
    ref = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), static_scene([0]), BODY, [RADAR_LIKE], P)
    assert (res.index, res.n_obstacles_considered) == (8, 1)
    np.testing.assert_array_equal(res.infeasible, ref.infeasible)


def test_nothing_considered_when_every_obstacle_is_far_or_unseen() -> None:
    far_or_unseen = static_scene([1, 2])
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), far_or_unseen, BODY, [RADAR_LIKE], P)
    assert (res.index, res.n_obstacles_considered) == (0, 0) and not res.infeasible.any()
    np.testing.assert_array_equal(res.velocity, [0.2, 0.0])


def kernel_constants(params: AvoidanceParams) -> tuple[np.ndarray, ...]:
    off = candidate_offsets(params.n_candidates)
    return off, np.abs(off), np.cos(off), np.sin(off)


def call_decide(
    pref: list[float],
    current: tuple[float, float],
    cl: Clusters,
    fovs: list[SensorFov],
    params: AvoidanceParams,
) -> tuple[int, int, np.ndarray | None]:
    off, abs_off, cos_k, sin_k = kernel_constants(params)
    rows = fov_table(fovs).tolist()
    out = decide(pref[0], pref[1], current, cl, BODY, rows, off, abs_off, cos_k, sin_k, params)
    # decide returns (index, n_considered, velocity); a Choice with those fields (and remembered
    # obstacles and coverage) is on its way in: read both, so this holds while that change lands
    if isinstance(out, tuple):
        return out
    return out.index, out.n_considered, out.velocity


def test_decide_on_the_static_scene() -> None:
    idx, n_cons, vel = call_decide([0.2, 0.0], (0.0, 0.0), static_scene(), [RADAR_LIKE], P)
    assert (idx, n_cons) == (8, 1)
    assert vel is not None
    np.testing.assert_allclose(vel, [0.2 * math.cos(math.radians(40)), 0.2 * math.sin(math.radians(40))])
    # moving right already: the 40 deg right candidate now costs 40 + 0.25 * 0 < 40 + 0.25 * 80
    idx, _, vel = call_decide([0.2, 0.0], (0.15, -0.13), static_scene(), [RADAR_LIKE], P)
    assert idx == 64 and vel is not None and vel[1] < 0.0
    # the preferred velocity is kept exactly when clear (speed below cruise: not rescaled)
    idx, n_cons, vel = call_decide([0.05, 0.12], (0.0, 0.0), static_scene([1]), [RADAR_LIKE], P)
    assert (idx, n_cons) == (0, 0) and vel is not None and vel.tolist() == [0.05, 0.12]
    # faster than cruise: capped at the cruise speed, same direction
    idx, _, vel = call_decide([3.0, 4.0], (0.0, 0.0), Clusters(), [RADAR_LIKE], P)
    assert idx == 0 and vel is not None
    np.testing.assert_allclose(vel, [0.12, 0.16], rtol=1e-15)


def test_decide_when_blocked_and_at_zero_cruise() -> None:
    ring = [polar(0.35, a) for a in range(0, 360, 30)]
    idx, n_cons, vel = call_decide([0.2, 0.0], (0.0, 0.0), clusters(ring, [0.05] * 12), [EVERYWHERE], P)
    assert (idx, n_cons, vel) == (-1, 12, None)
    # zero cruise speed: feasible but not moving, nothing evaluated
    still = AvoidanceParams(cruise_speed_mps=0.0)
    idx, n_cons, vel = call_decide([0.2, 0.0], (0.0, 0.0), static_scene(), [RADAR_LIKE], still)
    assert (idx, n_cons) == (-1, 0) and vel is not None and vel.tolist() == [0.0, 0.0]
    # no sensor: nothing is considered, the preferred velocity goes through
    idx, n_cons, vel = call_decide([0.2, 0.0], (0.0, 0.0), static_scene(), [], P)
    assert (idx, n_cons) == (0, 0) and vel is not None and vel.tolist() == [0.2, 0.0]


@pytest.mark.parametrize("seed", range(40))
def test_decide_is_choose_bit_for_bit(seed: int) -> None:
    cen, rad, vel, pref = random_scene(seed)
    rng = np.random.default_rng(500 + seed)
    current = rng.uniform(-0.2, 0.2, size=2) * (rng.uniform() < 0.7)
    if seed % 3 == 0:
        vel = np.zeros_like(vel)  # all static: the inf-masking branch
    params = AvoidanceParams(path_weight=float(rng.choice([0.0, 0.25, 0.9])), n_candidates=36)
    fovs = [LIDAR] if seed % 2 else [RADAR_LIKE, SensorFov(-0.05, 0.0, math.pi, math.radians(60.0), 1.0)]
    cl = Clusters(cen, rad, vel, np.zeros(len(rad), dtype=bool))
    res = choose_velocity(pref, current, cl, BODY, fovs, params)
    idx, n_cons, v = call_decide(pref.tolist(), (float(current[0]), float(current[1])), cl, fovs, params)
    assert (idx, n_cons) == (res.index, res.n_obstacles_considered)
    if res.feasible:
        assert v is not None and v.tolist() == res.velocity.tolist()
    else:
        assert v is None
    assert n_cons == int(np.count_nonzero(considered_mask(cen, rad, fovs, params)))


def test_in_fov_takes_a_prepared_table_or_the_fields_of_view() -> None:
    rng = np.random.default_rng(12)
    cen, rad = rng.uniform(-1.5, 1.5, (40, 2)), rng.uniform(0.0, 0.2, 40)
    fovs = [LIDAR, RADAR_LIKE, SensorFov(-0.05, 0.02, 2.5, 0.4, 0.8)]
    np.testing.assert_array_equal(in_fov(cen, rad, fov_table(fovs)), in_fov(cen, rad, fovs))
    assert fov_table([]).shape == (0, 5) and not in_fov(cen, rad, fov_table([])).any()


def test_the_warning_zone_bound_is_inclusive() -> None:
    # binary-exact: surface |c| - r = 0.75 - 0.125 = 0.625 = the zone
    zone = AvoidanceParams(warning_zone_m=0.625)
    c, r = np.array([[0.75, 0.0]]), np.array([0.125])
    assert considered_mask(c, r, [EVERYWHERE], zone).tolist() == [True]
    assert considered_mask(c * 1.0001, r, [EVERYWHERE], zone).tolist() == [False]


def test_every_result_field_in_each_outcome() -> None:
    params = AvoidanceParams(n_candidates=36)
    # zero preferred velocity: feasible, nothing considered, no candidate blocked
    res = choose_velocity(np.zeros(2), np.zeros(2), static_scene(), BODY, [EVERYWHERE], params)
    assert (res.feasible, res.index, res.n_obstacles_considered) == (True, -1, 0)
    assert res.velocity.shape == (2,) and not res.velocity.any()
    assert res.infeasible.shape == (36,) and res.infeasible.dtype == np.bool_ and not res.infeasible.any()
    assert res.candidates.shape == (0, 2)
    # boxed in: infeasible, the candidates and the obstacles it considered are still reported
    ring = [polar(0.35, a) for a in range(0, 360, 30)]
    res = choose_velocity(
        np.array([0.2, 0.0]), np.zeros(2), clusters(ring, [0.05] * 12), BODY, [EVERYWHERE], params
    )
    assert res.feasible is False and res.index == -1 and res.n_obstacles_considered == 12
    assert res.velocity.shape == (2,) and not res.velocity.any() and res.infeasible.all()
    np.testing.assert_array_equal(res.candidates, candidate_velocities(np.array([0.2, 0.0]), 36, 0.2))
    # a choice: its candidate row, and the rows it chose among
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), static_scene(), BODY, [RADAR_LIKE], params)
    assert res.feasible is True and res.index == 4  # 10 deg steps now: 40 deg left
    np.testing.assert_array_equal(res.candidates, candidate_velocities(np.array([0.2, 0.0]), 36, 0.2))
    np.testing.assert_array_equal(res.velocity, res.candidates[4])


def test_candidate_offsets_wrap_to_minus_pi_inclusive() -> None:
    np.testing.assert_allclose(np.degrees(candidate_offsets(4)), [0.0, 90.0, -180.0, -90.0], atol=1e-12)
    np.testing.assert_allclose(
        np.degrees(candidate_offsets(5)), [0.0, 72.0, 144.0, -144.0, -72.0], atol=1e-12
    )
    assert candidate_offsets(72)[36] == -math.pi  # the opposite direction is -pi, not +pi


def test_the_safety_factor_widens_the_disk_on_every_path() -> None:
    params = AvoidanceParams(safety_factor=1.5)
    np.testing.assert_allclose(widened_radius(np.array([0.05]), BODY, params), [(0.05 + BODY) * 1.5 + 0.1])
    rng = np.random.default_rng(77)
    for _ in range(10):
        cen, rad, vel, pref = random_scene(int(rng.integers(0, 2**31)))
        if math.hypot(*pref) < 1e-6:
            continue
        cl = Clusters(cen, rad, vel * 0.0, np.zeros(len(rad), dtype=bool))
        res = choose_velocity(pref, np.zeros(2), cl, BODY, [EVERYWHERE], params)
        cons = considered_mask(cen, rad, [EVERYWHERE], params)
        ref, margin = slow_infeasible(res.candidates, cen[cons], rad[cons], vel[cons] * 0.0, BODY, params)
        clear = margin > 1e-9
        np.testing.assert_array_equal(res.infeasible[clear], ref[clear])


def test_the_time_horizon_applies_on_the_controller_path_too() -> None:
    # choose (the controller's path, _evaluate) against infeasible_candidates (the reference path)
    rng = np.random.default_rng(5)
    checked = 0
    for horizon in (0.5, 2.0, 6.0):
        params = AvoidanceParams(time_horizon_s=horizon, warning_zone_m=5.0)
        for trial in range(6):
            cen = rng.uniform(-2.0, 2.0, (5, 2))
            rad = rng.uniform(0.0, 0.2, 5)
            vel = rng.uniform(-0.15, 0.15, (5, 2)) * (rng.uniform(size=(5, 1)) < 0.5)
            if trial % 2:
                vel[:] = 0.0  # all static: the controller path's static branch
            cl = Clusters(cen, rad, vel, np.zeros(5, dtype=bool))
            res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), cl, BODY, [EVERYWHERE], params)
            ref = infeasible_candidates(res.candidates, cen, rad, vel, BODY, params)
            np.testing.assert_array_equal(res.infeasible, ref)
            untruncated = infeasible_candidates(res.candidates, cen, rad, vel, BODY, AvoidanceParams())
            checked += int(np.count_nonzero(untruncated & ~ref))  # freed by the horizon
    assert checked > 0


def test_tangent_rays_are_feasible_and_an_entry_exactly_at_the_horizon_counts() -> None:
    # binary-exact: R = (0.0625 + 0.125) * 1 + 0.0625 = 0.25; the ray along x at unit speed grazes
    # the disk at (0.5, 0.25) (s^2 = |w|^2 (|c|^2 - R^2) = 0.25 exactly)
    exact = dict(safety_margin_m=0.0625, warning_zone_m=5.0)
    for horizon in (0.0, 10.0):
        p = AvoidanceParams(time_horizon_s=horizon, **exact)  # type: ignore[arg-type]
        got = infeasible_candidates(
            np.array([[1.0, 0.0]]), np.array([[0.5, 0.25]]), np.array([0.0625]), np.zeros((1, 2)), 0.125, p
        )
        assert got.tolist() == [False], horizon
    # a disk of R = 0.5 at 1.5 m dead ahead is entered at t = 1.0 s: blocked with a 1.0 s horizon
    p = AvoidanceParams(time_horizon_s=1.0, safety_margin_m=0.125, warning_zone_m=5.0)
    got = infeasible_candidates(
        np.array([[1.0, 0.0]]), np.array([[1.5, 0.0]]), np.array([0.25]), np.zeros((1, 2)), 0.125, p
    )
    assert got.tolist() == [True]
    p = AvoidanceParams(time_horizon_s=0.75, safety_margin_m=0.125, warning_zone_m=5.0)
    got = infeasible_candidates(
        np.array([[1.0, 0.0]]), np.array([[1.5, 0.0]]), np.array([0.25]), np.zeros((1, 2)), 0.125, p
    )
    assert got.tolist() == [False]  # a horizon under 1 s: not yet
    empty = infeasible_candidates(
        np.array([[1.0, 0.0]]), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)), 0.125, p
    )
    assert empty.tolist() == [False] and empty.dtype == np.bool_


def test_the_kernels_raise_no_floating_point_errors() -> None:
    # a sensor inside a disk wider than 1 m (r / d > 1), rays missing disks (negative discriminants)
    # with a horizon: the kernels keep their invalid values to themselves
    big = np.array([[0.2, 0.0], [2.0, 1.5]])
    with np.errstate(all="raise"):
        assert in_fov(big, np.array([1.5, 0.1]), [LIDAR]).tolist() == [True, False]
        p = AvoidanceParams(time_horizon_s=3.0, warning_zone_m=5.0)
        infeasible_candidates(
            candidate_velocities(np.array([0.2, 0.0]), 72, 0.2),
            big,
            np.array([0.05, 0.05]),
            np.zeros((2, 2)),
            BODY,
            p,
        )


def test_fov_edges_are_inclusive_and_a_sensor_offset_or_yaw_of_exactly_one_counts() -> None:
    quarter = [SensorFov(0.0, 0.0, 0.0, math.pi / 4, 1.0)]
    # bearing exactly pi/4 (atan2(1, 1)), zero radius: on the edge, seen; the near surface exactly at range
    assert in_fov(np.array([[0.5, 0.5]]), np.zeros(1), quarter).tolist() == [True]
    assert in_fov(np.array([[1.25, 0.0]]), np.array([0.25]), quarter).tolist() == [True]
    # a sensor at (1, 1) with yaw 1 rad: offsets and yaw are applied whatever their value
    odd = [SensorFov(1.0, 1.0, 1.0, 0.2, 0.5)]
    ahead = np.array([[1.0 + 0.3 * math.cos(1.0), 1.0 + 0.3 * math.sin(1.0)]])
    assert in_fov(ahead, np.zeros(1), odd).tolist() == [True]
    assert in_fov(np.array([[1.3, 1.0]]), np.zeros(1), odd).tolist() == [False]  # 57 deg off its axis
    assert in_fov(np.array([[0.3 * math.cos(1.0), 0.3 * math.sin(1.0)]]), np.zeros(1), odd).tolist() == [
        False
    ]
    # the bearing test is widened by asin(r / d), not by r / d: asin(0.5) = 30 deg, 0.5 rad = 28.6 deg
    narrow = [SensorFov(0.0, 0.0, 0.0, math.radians(30.0), 2.0)]
    c = 0.5 * np.array([[math.cos(math.radians(59.0)), math.sin(math.radians(59.0))]])
    assert in_fov(c, np.array([0.25]), narrow).tolist() == [True]


def test_the_path_weight_uses_the_whole_current_direction() -> None:
    # an obstacle dead ahead: the candidates 40 deg left and right tie on deviation; the current
    # motion breaks the tie towards its own side, whichever of its components are 0 or 1
    cases = [
        ((0.0, 0.2), (0.2, 0.0), "right"),  # preferred north, moving east
        ((0.0, 0.2), (1.0, 0.0), "right"),
        ((0.0, 0.2), (-0.2, 0.0), "left"),
        ((-0.2, 0.0), (0.0, 1.0), "right"),  # preferred west, moving north
        ((-0.2, 0.0), (0.0, -0.2), "left"),
    ]
    for pref, current, side in cases:
        p = np.array(pref)
        ahead = clusters([(2.5 * p).tolist()], [0.05])
        res = choose_velocity(p, np.array(current), ahead, BODY, [EVERYWHERE], P)
        assert res.feasible and res.index != 0
        turn = p[0] * res.velocity[1] - p[1] * res.velocity[0]  # > 0: counter-clockwise, left
        assert (turn > 0) == (side == "left"), (pref, current)
    # preferred north-east, moving along x: the path term sees the current direction relative to the preferred
    ne = clusters([[0.35, 0.35]], [0.05])
    res = choose_velocity(np.array([0.2, 0.2]), np.array([0.2, 0.0]), ne, BODY, [EVERYWHERE], P)
    ref = brute_force_choice(np.array([0.2, 0.2]), np.array([0.2, 0.0]), ne, BODY, [EVERYWHERE], P)
    assert res.index == ref and res.velocity[1] < res.velocity[0]  # the side nearer the current motion


def test_the_controller_path_keeps_the_warning_zone_bound_inclusive() -> None:
    zone = AvoidanceParams(warning_zone_m=0.625)
    ahead = clusters([[0.75, 0.0]], [0.125])  # surface exactly 0.625 m away
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), ahead, BODY, [EVERYWHERE], zone)
    assert res.n_obstacles_considered == 1 and res.index != 0


def test_the_preferred_velocity_is_kept_only_when_it_is_itself_feasible() -> None:
    # 8 candidates (45 deg apart): the obstacle ahead blocks candidate 0 (36.9 deg each side) only
    params = AvoidanceParams(n_candidates=8)
    res = choose_velocity(np.array([0.2, 0.0]), np.zeros(2), static_scene([0]), BODY, [EVERYWHERE], params)
    assert res.infeasible.tolist() == [True, False, False, False, False, False, False, False]
    assert res.index == 1
    idx, _, _ = call_decide([0.2, 0.0], (0.0, 0.0), static_scene([0]), [EVERYWHERE], params)
    assert idx == 1


@pytest.mark.parametrize("current", [(0.05, -0.2), (-0.1, 0.15), (0.12, 0.09)])
def test_the_tie_break_measures_the_current_direction_from_the_preferred_one(
    current: tuple[float, float],
) -> None:
    pref = np.array([0.2, 0.1])
    ahead = clusters([(2.5 * pref).tolist()], [0.05])
    for weight in (0.25, 0.9):
        params = AvoidanceParams(path_weight=weight)
        res = choose_velocity(pref, np.array(current), ahead, BODY, [EVERYWHERE], params)
        assert res.index == brute_force_choice(pref, np.array(current), ahead, BODY, [EVERYWHERE], params)
