"""Clustering: linking, bounded-radius splitting of walls, passages kept open, fast vs slow twins.

Over 400 lines because it holds the slow twins of both splitting methods (the loop references of
the ordered chain splitter and of the general slab method) beside the cases they are checked on;
splitting them from the module they mirror would only scatter one module's tests.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniant.perception.clustering import (
    ARC_HALF_WINDOW,
    FILL,
    ORDERED_FILL,
    cluster_labels,
    cluster_points,
    clusters_from_labels,
    link_groups,
    slab_cluster_labels,
)
from omniant.perception.params import ClusteringParams

BEAM = 2.0 * math.pi / 1024.0  # URG-04LX angular step


def scan_segments(segments: np.ndarray, noise: float = 0.0, seed: int = 0, gate: float = 1.0) -> np.ndarray:
    """Points a 683-beam scanner at the origin sees on segments ``(M, 4)``, in beam order."""
    rng = np.random.default_rng(seed)
    a = (np.arange(683) - 341) * BEAM
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    best = np.full(683, np.inf)
    for x1, y1, x2, y2 in segments:
        e = np.array([x2 - x1, y2 - y1])
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (x1 * (-e[1]) - y1 * (-e[0])) / den
            u = (d[:, 0] * y1 - d[:, 1] * x1) / den
        ok = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        best = np.where(ok & (t < best), t, best)
    r = best + noise * rng.standard_normal(683)
    keep = np.isfinite(r) & (r <= gate)
    return (r[keep, None] * d[keep]).astype(np.float64)


def partition(labels: np.ndarray) -> set[frozenset[int]]:
    groups: dict[int, set[int]] = {}
    for i, lab in enumerate(labels):
        groups.setdefault(int(lab), set()).add(i)
    return {frozenset(g) for k, g in groups.items() if k >= 0}


def slow_single_linkage(points: np.ndarray, link: float) -> np.ndarray:
    """O(N^2) union-find reference."""
    n = points.shape[0]
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if math.dist(points[i], points[j]) <= link:
                parent[find(i)] = find(j)
    return np.array([find(i) for i in range(n)])


def check_invariants(points: np.ndarray, params: ClusteringParams, ordered: bool) -> None:
    labels = cluster_labels(points, params, ordered)
    cl = cluster_points(points, params, ordered)
    ref = clusters_from_labels(points, labels)
    np.testing.assert_allclose(cl.centroid, ref.centroid, atol=1e-12)
    np.testing.assert_allclose(cl.radius, ref.radius, atol=1e-12)
    assert np.all(cl.radius <= params.max_cluster_radius_m + 1e-12)
    kept = labels >= 0
    dist = np.hypot(*(points[kept] - cl.centroid[labels[kept]]).T)
    assert np.all(dist <= cl.radius[labels[kept]] + 1e-12)  # every kept point inside its disk
    assert set(np.unique(labels[kept])) == set(range(len(cl)))  # no empty cluster
    assert not cl.has_velocity.any() and np.all(cl.velocity == 0.0)


def test_two_objects_two_clusters() -> None:
    # two round posts of radius 0.05 m, 0.6 m and 0.8 m ahead, seen from the origin
    pts = []
    for cx, cy in ((0.6, 0.3), (0.8, -0.3)):
        ang = np.linspace(-1.2, 1.2, 15)
        pts.append(np.stack([cx - 0.05 * np.cos(ang), cy - 0.05 * np.sin(ang)], axis=1))
    points = np.concatenate(pts)
    for ordered in (True, False):
        cl = cluster_points(points, ClusteringParams(), ordered=ordered)
        assert len(cl) == 2
        for k, chunk in enumerate(pts):
            c = chunk.mean(axis=0)
            np.testing.assert_allclose(cl.centroid[k], c, atol=1e-12)
            assert cl.radius[k] == pytest.approx(np.hypot(*(chunk - c).T).max(), abs=1e-12)


@pytest.mark.parametrize("ordered", [True, False])
@pytest.mark.parametrize("max_r", [0.05, 0.15, 0.25])
def test_long_wall_is_split_into_bounded_disks_that_cover_it(ordered: bool, max_r: float) -> None:
    x = np.linspace(-1.5, 1.5, 600)
    wall = np.stack([x, np.full_like(x, 0.4)], axis=1)  # 3 m wall, 5 mm spacing
    params = ClusteringParams(max_cluster_radius_m=max_r)
    cl = cluster_points(wall, params, ordered=ordered)
    assert np.all(cl.radius <= max_r + 1e-12)
    assert len(cl) >= math.ceil(3.0 / (2.0 * max_r))
    # the union of the disks covers every wall point
    d = np.hypot(wall[:, None, 0] - cl.centroid[None, :, 0], wall[:, None, 1] - cl.centroid[None, :, 1])
    assert np.all((d <= cl.radius[None, :] + 1e-12).any(axis=1))
    # and the disks hug the wall: none reaches farther than max_r from it
    assert np.all(np.abs(cl.centroid[:, 1] - 0.4) + cl.radius <= max_r + 1e-12)
    check_invariants(wall, params, ordered)


def test_noisy_scanned_walls_and_a_corner() -> None:
    segs = np.array([[0.2, 0.5, 1.0, 0.5], [0.9, 0.5, 0.9, -0.5], [0.2, -0.5, 0.9, -0.5]])  # a U ahead
    for seed in range(3):
        pts = scan_segments(segs, noise=0.015, seed=seed, gate=1.2)
        for max_r in (0.05, 0.1, 0.2):
            for ordered in (True, False):
                check_invariants(pts, ClusteringParams(max_cluster_radius_m=max_r), ordered)


def test_an_l_shaped_group_forces_bisection() -> None:
    leg = np.linspace(0.0, 0.3, 31)
    pts = np.concatenate([np.stack([leg, np.zeros(31)], 1), np.stack([np.zeros(30), leg[1:]], 1)])
    check_invariants(pts, ClusteringParams(max_cluster_radius_m=0.04), ordered=False)


def test_a_0p6_m_passage_between_walls_stays_open() -> None:
    # corridor walls at y = +-0.3, scanned from the origin with noise-free returns
    segs = np.array([[-0.5, 0.3, 1.5, 0.3], [-0.5, -0.3, 1.5, -0.3]])
    pts = scan_segments(segs, gate=1.0)
    params = ClusteringParams(max_cluster_radius_m=0.15)
    labels = cluster_labels(pts, params, ordered=True)
    cl = cluster_points(pts, params, ordered=True)
    assert len(cl) > 2
    for k in range(len(cl)):
        side = np.sign(pts[labels == k, 1])
        assert np.all(side == side[0])  # no cluster mixes the two walls
    # exact geometry: every disk stays within max_r of its wall, so the open band around the
    # centre line is at least 0.6 - 2 max_r wide
    upper = cl.centroid[:, 1] > 0
    low_edge_of_upper = (cl.centroid[upper, 1] - cl.radius[upper]).min()
    high_edge_of_lower = (cl.centroid[~upper, 1] + cl.radius[~upper]).max()
    assert low_edge_of_upper >= 0.3 - 0.15 - 1e-12
    assert high_edge_of_lower <= -0.3 + 0.15 + 1e-12
    assert low_edge_of_upper - high_edge_of_lower >= 0.6 - 2 * 0.15 - 1e-12
    # without splitting, each wall would be one big disk crossing the centre line: the passage closes
    whole = cluster_points(pts, ClusteringParams(max_cluster_radius_m=10.0), ordered=True)
    assert len(whole) == 2
    assert np.all(np.abs(whole.centroid[:, 1]) - whole.radius < 0.0)


def random_blobs(seed: int, link: float) -> np.ndarray | None:
    """Random-walk blobs (steps < link), kept only if blobs are > link apart; in blob order."""
    rng = np.random.default_rng(seed)
    blobs = []
    for _ in range(int(rng.integers(1, 7))):
        start = rng.uniform(-2, 2, size=2)
        steps = rng.uniform(-1, 1, size=(int(rng.integers(1, 25)), 2))
        steps *= (0.95 * link * rng.uniform(0.05, 1.0, size=(steps.shape[0], 1))) / np.hypot(*steps.T)[
            :, None
        ]
        steps[0] = 0.0
        blobs.append(start + np.cumsum(steps, axis=0))
    for i in range(len(blobs)):
        for j in range(i + 1, len(blobs)):
            d = np.hypot(*(blobs[i][:, None, :] - blobs[j][None, :, :]).transpose(2, 0, 1))
            if d.min() <= 1.05 * link:
                return None
    return np.concatenate(blobs)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_ordered_and_unordered_agree_and_match_slow_linkage(seed: int) -> None:
    link = 0.1
    pts = random_blobs(seed, link)
    if pts is None:
        return
    params = ClusteringParams(link_distance_m=link, max_cluster_radius_m=10.0)
    a = cluster_labels(pts, params, ordered=True)
    b = cluster_labels(pts, params, ordered=False)
    assert partition(a) == partition(b) == partition(slow_single_linkage(pts, link))
    ca, cb = cluster_points(pts, params, True), cluster_points(pts, params, False)
    np.testing.assert_allclose(ca.centroid, cb.centroid, atol=1e-12)
    np.testing.assert_allclose(ca.radius, cb.radius, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), max_r=st.floats(0.01, 0.5))
def test_unordered_linking_matches_slow_union_find_and_radius_bound_holds(seed: int, max_r: float) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, size=(int(rng.integers(1, 80)), 2))
    g, k = link_groups(pts, 0.15, ordered=False)
    assert partition(g) == partition(slow_single_linkage(pts, 0.15))
    assert k == len(partition(g))
    check_invariants(pts, ClusteringParams(link_distance_m=0.15, max_cluster_radius_m=max_r), ordered=False)


def test_min_points_drops_small_groups() -> None:
    pts = np.array([[0.0, 0.0], [0.01, 0.0], [0.02, 0.0], [1.0, 1.0], [2.0, 2.0], [2.01, 2.0]])
    params = ClusteringParams(min_points=2)
    for ordered in (True, False):
        labels = cluster_labels(pts, params, ordered)
        assert labels[3] == -1 and np.all(labels[[0, 1, 2, 4, 5]] >= 0)
        cl = cluster_points(pts, params, ordered)
        assert len(cl) == 2
        np.testing.assert_allclose(cl.centroid, [[0.01, 0.0], [2.005, 2.0]], atol=1e-12)
    assert len(cluster_points(pts[3:4], params)) == 0
    assert np.all(cluster_labels(pts[3:4], params) == -1)


def test_empty_input() -> None:
    for ordered in (True, False):
        cl = cluster_points(np.zeros((0, 2)), ClusteringParams(), ordered)
        assert len(cl) == 0 and cl.centroid.shape == (0, 2) and cl.radius.shape == (0,)
        assert cluster_labels(np.zeros((0, 2)), ClusteringParams(), ordered).shape == (0,)


def test_single_point_and_duplicates() -> None:
    cl = cluster_points(np.array([[0.5, 0.5]]), ClusteringParams())
    assert len(cl) == 1 and cl.radius[0] == 0.0
    dup = np.repeat(np.array([[0.3, 0.1]]), 5, axis=0)
    cl = cluster_points(dup, ClusteringParams(max_cluster_radius_m=0.001), ordered=True)
    assert len(cl) == 1 and cl.radius[0] == 0.0


def scan_scene(rng: np.random.Generator, noise: float) -> np.ndarray:
    """A 683-beam scan (origin, beam order, 1.2 m gate) of random walls at random angles and posts."""
    a = (np.arange(683) - 341) * BEAM
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    best = np.full(683, np.inf)
    for _ in range(int(rng.integers(1, 4))):  # walls: a point 0.25-1 m away, a random direction
        mid = rng.uniform(0.25, 1.0) * np.array([math.cos(t := rng.uniform(-2, 2)), math.sin(t)])
        u = np.array([math.cos(phi := rng.uniform(0, math.pi)), math.sin(phi)])
        half = rng.uniform(0.1, 1.5)
        p1, e = mid - half * u, 2 * half * u
        den = d[:, 0] * (-e[1]) + d[:, 1] * e[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_hit = (p1[0] * (-e[1]) + p1[1] * e[0]) / den
            s_hit = (d[:, 0] * p1[1] - d[:, 1] * p1[0]) / den
        ok = (np.abs(den) > 1e-12) & (t_hit > 0) & (s_hit >= 0) & (s_hit <= 1)
        best = np.where(ok & (t_hit < best), t_hit, best)
    for _ in range(int(rng.integers(0, 5))):  # posts of radius 0.02-0.25 m
        c = rng.uniform(0.3, 1.0) * np.array([math.cos(t := rng.uniform(-2, 2)), math.sin(t)])
        r = rng.uniform(0.02, 0.25)
        b = d @ c
        disc = b * b - (c @ c - r * r)
        with np.errstate(invalid="ignore"):
            t_hit = b - np.sqrt(disc)
        ok = (disc >= 0) & (t_hit > 0)
        best = np.where(ok & (t_hit < best), t_hit, best)
    rng_ = best + noise * rng.standard_normal(683)
    keep = np.isfinite(rng_) & (rng_ <= 1.2) & (rng_ > 0.02)
    return (rng_[keep, None] * d[keep]).astype(np.float64)


def random_params(rng: np.random.Generator) -> ClusteringParams:
    return ClusteringParams(
        link_distance_m=float(rng.uniform(0.03, 0.15)),
        max_cluster_radius_m=float(rng.uniform(0.03, 0.3)),
        min_points=int(rng.choice([1, 1, 3])),
    )


@pytest.mark.parametrize("seed", range(40))
def test_fast_ordered_path_bounds_radius_covers_every_point_and_keeps_chains_apart(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts = scan_scene(rng, noise=float(rng.choice([0.0, 0.005, 0.015])))
    params = random_params(rng)
    check_invariants(pts, params, ordered=True)  # radius bound, every kept point in its own disk
    labels = cluster_labels(pts, params, ordered=True)
    groups, _ = link_groups(pts, params.link_distance_m, ordered=True)
    sizes = np.bincount(groups)
    kept = labels >= 0
    # exactly the points of chains shorter than min_points are dropped
    np.testing.assert_array_equal(kept, sizes[groups] >= params.min_points)
    lab = labels[kept]
    # clusters are runs of consecutive beams numbered in beam order ...
    assert lab.shape[0] == 0 or (lab[0] == 0 and set(np.diff(lab).tolist()) <= {0, 1})
    # ... that never bridge a gap wider than the link distance (each lies inside one chain)
    assert all(len(set(groups[labels == k].tolist())) == 1 for k in range(int(lab.max(initial=-1)) + 1))
    # a chain already within the bound is one cluster, as in the general method
    whole = clusters_from_labels(pts, groups)
    for g in np.flatnonzero((whole.radius <= params.max_cluster_radius_m) & (sizes >= params.min_points)):
        assert len(set(labels[groups == g].tolist())) == 1


@pytest.mark.parametrize("seed", range(20))
def test_fast_ordered_path_matches_the_reference_partition_when_nothing_needs_splitting(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    pts = scan_scene(rng, noise=0.015)
    params = ClusteringParams(link_distance_m=float(rng.uniform(0.03, 0.15)), max_cluster_radius_m=10.0)
    fast = cluster_labels(pts, params, ordered=True)
    slow = slab_cluster_labels(pts, params, ordered=True)
    groups, _ = link_groups(pts, params.link_distance_m, ordered=True)
    assert partition(fast) == partition(slow) == partition(groups)
    ref = clusters_from_labels(pts, slow)
    cl = cluster_points(pts, params, ordered=True)
    np.testing.assert_allclose(cl.centroid, ref.centroid, atol=1e-12)
    np.testing.assert_allclose(cl.radius, ref.radius, atol=1e-12)


def test_reference_and_fast_path_agree_on_which_walls_need_splitting() -> None:
    # the general method keeps a group whole iff its radius is within the bound; so does the fast one
    for seed in range(10):
        rng = np.random.default_rng(2000 + seed)
        pts = scan_scene(rng, noise=0.015)
        params = ClusteringParams(max_cluster_radius_m=0.1)
        groups, k = link_groups(pts, params.link_distance_m, ordered=True)
        fast, slow = cluster_labels(pts, params, True), slab_cluster_labels(pts, params, True)
        for g in range(k):
            members = groups == g
            assert (len(set(fast[members].tolist())) == 1) == (len(set(slow[members].tolist())) == 1)


@pytest.mark.parametrize("max_r", [0.05, 0.1, 0.2])
def test_a_straight_wall_is_cut_into_balanced_chunks_without_a_sliver(max_r: float) -> None:
    # noise-free walls at several angles, 2 m long, scanned from the origin
    for phi in np.linspace(0.0, math.pi, 7, endpoint=False):
        u = np.array([math.cos(phi), math.sin(phi)])
        mid = 0.45 * np.array([math.cos(phi + math.pi / 2), math.sin(phi + math.pi / 2)])
        if mid[0] < 0:
            mid = -mid
        seg = np.concatenate([mid - u, mid + u])[None, :]
        pts = scan_segments(seg, gate=1.2)
        params = ClusteringParams(max_cluster_radius_m=max_r)
        labels = cluster_labels(pts, params, ordered=True)
        cl = cluster_points(pts, params, ordered=True)
        assert np.all(cl.radius <= max_r + 1e-12)
        ext = np.array([np.ptp(pts[labels == k] @ u) for k in range(len(cl))])
        run = 2.0 * ORDERED_FILL * max_r
        assert ext.max() <= run + 1e-9  # runs of equal arc length, at most `run`
        # balanced: the fewest runs of that length, all about equally long, none a sliver at the end
        assert len(cl) == math.ceil(float(np.ptp(pts @ u)) / run)
        assert ext.min() >= 0.6 * ext.max()


def test_a_chain_longer_than_one_run_but_within_the_bound_stays_whole() -> None:
    # the near side of a 0.08 m post: arc 0.25 m (more than one run), yet every point is within
    # 0.1 m of the centroid, so the ordered path must keep it whole (its exact radius test), like
    # the reference does; and a straight 0.5 m wall (end points 0.5 m apart) must be split
    params = ClusteringParams()
    a = np.linspace(np.pi / 2, 3 * np.pi / 2, 60)
    post = np.stack([0.6 + 0.08 * np.cos(a), 0.08 * np.sin(a)], axis=1)
    assert partition(cluster_labels(post, params, ordered=True)) == {frozenset(range(60))}
    assert partition(slab_cluster_labels(post, params, ordered=True)) == {frozenset(range(60))}
    wall = np.stack([np.full(80, 0.5), np.linspace(-0.25, 0.25, 80)], axis=1)
    both = np.concatenate([post, wall])
    cl = cluster_points(both, params, ordered=True)
    assert len(cl) > 2 and np.all(cl.radius <= params.max_cluster_radius_m)
    check_invariants(both, params, ordered=True)


# --- oblique walls: where the cuts fall --------------------------------------------------------


def even_wall(deg: float, n: int, length: float) -> np.ndarray:
    """``n`` evenly spaced points on a straight wall of ``length`` at ``deg`` to the x axis, in order."""
    u = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
    return np.array([0.3, -0.2]) + np.arange(n)[:, None] * (length / (n - 1)) * u


@pytest.mark.parametrize("deg", [0.0, 17.0, 30.0, 90.0, 135.0, -60.0])
@pytest.mark.parametrize("ordered", [True, False])
def test_an_oblique_wall_is_cut_at_known_indices(deg: float, ordered: bool) -> None:
    # 1.1 m, 111 points 1 cm apart, max radius 0.1 m. Ordered: runs of at most 2 * 0.8 * 0.1 = 0.16 m,
    # n = ceil(1.1 / 0.16) = 7; general: slabs of at most 2 * 0.85 * 0.1 = 0.17 m, n = ceil(1.1 / 0.17)
    # = 7. Both cut at 1.1 k / 7 m (k = 1..6): after points 15, 31, 47, 62, 78, 94 (110 k / 7 = 15.7,
    # 31.4, 47.1, 62.9, 78.6, 94.3), whatever the wall's direction.
    pts = even_wall(deg, 111, 1.1)
    labels = cluster_labels(pts, ClusteringParams(), ordered)
    bounds = [0, 16, 32, 48, 63, 79, 95, 111]
    assert partition(labels) == {frozenset(range(a, b)) for a, b in itertools.pairwise(bounds)}
    cl = cluster_points(pts, ClusteringParams(), ordered)
    order = np.argsort(cl.centroid @ (pts[-1] - pts[0]))
    for k, (a, b) in zip(order, itertools.pairwise(bounds), strict=True):
        np.testing.assert_allclose(cl.centroid[k], pts[a:b].mean(axis=0), atol=1e-12)
        assert cl.radius[k] == pytest.approx(0.01 * (b - a - 1) / 2, abs=1e-12)  # half the run's length


@pytest.mark.parametrize("deg", [0.0, 25.0, 120.0])
def test_ordered_runs_and_general_slabs_differ_where_their_fill_factors_do(deg: float) -> None:
    # 1 m, 80 points (79 gaps). Ordered: n = ceil(1 / 0.16) = 7, cuts at 79 k / 7 = 11.3, 22.6, 33.9,
    # 45.1, 56.4, 67.7; general: n = ceil(1 / 0.17) = 6, cuts at 79 k / 6 = 13.2, 26.3, 39.5, 52.7, 65.8
    pts = even_wall(deg, 80, 1.0)
    params = ClusteringParams()
    runs = [0, 12, 23, 34, 46, 57, 68, 80]
    slabs = [0, 14, 27, 40, 53, 66, 80]
    assert partition(cluster_labels(pts, params, True)) == {
        frozenset(range(a, b)) for a, b in itertools.pairwise(runs)
    }
    assert partition(cluster_labels(pts, params, False)) == {
        frozenset(range(a, b)) for a, b in itertools.pairwise(slabs)
    }
    # the general method linked in beam order splits the same way as unordered
    assert partition(slab_cluster_labels(pts, params, True)) == partition(cluster_labels(pts, params, False))


def test_a_wall_exactly_one_run_long_is_not_cut_and_a_hair_longer_is() -> None:
    # ordered: runs of 0.16 m at max radius 0.1; a 0.16 m wall (radius 0.08) is one cluster even
    # before the exact radius test; 0.4 m (radius 0.2) needs ceil(0.4 / 0.16) = 3 runs of 0.133 m
    params = ClusteringParams()
    for ordered in (True, False):
        assert len(cluster_points(even_wall(45.0, 17, 0.16), params, ordered)) == 1
    pts = even_wall(45.0, 41, 0.4)
    # 40 gaps: cuts at 40 k / 3 = 13.3, 26.7
    assert partition(cluster_labels(pts, params, True)) == {
        frozenset(range(0, 14)),
        frozenset(range(14, 27)),
        frozenset(range(27, 41)),
    }
    # general: n = ceil(0.4 / 0.17) = 3 as well, same cuts
    assert partition(cluster_labels(pts, params, False)) == partition(cluster_labels(pts, params, True))


def test_oblique_walls_hug_their_line_and_the_two_methods_agree_on_coverage() -> None:
    # scanned (uneven spacing, 15 mm noise) oblique walls: every disk stays within max_r of its wall
    for phi in (20.0, 50.0, 110.0, 160.0):
        u = np.array([math.cos(math.radians(phi)), math.sin(math.radians(phi))])
        normal = np.array([-u[1], u[0]])
        mid = 0.5 * (normal if normal[0] > 0 else -normal)
        pts = scan_segments(np.concatenate([mid - 1.2 * u, mid + 1.2 * u])[None, :], noise=0.0, gate=1.2)
        for ordered in (True, False):
            for max_r in (0.05, 0.1):
                params = ClusteringParams(max_cluster_radius_m=max_r)
                cl = cluster_points(pts, params, ordered)
                off_line = np.abs((cl.centroid - mid) @ normal)
                assert np.all(off_line + cl.radius <= max_r + 1e-12), (phi, ordered, max_r)
                check_invariants(pts, params, ordered)


# --- the ordered fast path against a plain, loop-by-loop reference of its documented method -------


def slow_ordered_labels(points: np.ndarray, params: ClusteringParams) -> np.ndarray:
    """``_cluster_ordered`` as its docstring states it, one point at a time.

    Chains break at gaps over the link distance; chains under ``min_points`` are dropped; over the
    kept points ``s`` accumulates the smoothed steps (mean step over a chord of up to
    ``2 ARC_HALF_WINDOW - 1`` steps, clamped to the chain; 0 across a chain break); a chain within
    the radius bound is one run, any other is cut into ``ceil(S / (2 ORDERED_FILL max_r))`` runs of
    equal ``s``-length; a run over the bound is cut at the first point with ``s`` at or past its
    ``s``-midpoint, kept between its first and last quarter, until none is over."""
    n, link, max_r, h = len(points), params.link_distance_m, params.max_cluster_radius_m, ARC_HALF_WINDOW
    chains, lo = [], 0
    for i in range(1, n + 1):
        if i == n or math.dist(points[i - 1], points[i]) > link:
            if i - lo >= params.min_points:
                chains.append(list(range(lo, i)))
            lo = i
    kept = [i for c in chains for i in c]
    p = points[kept]
    bounds, start = [], 0
    for c in chains:
        bounds.append((start, start + len(c) - 1))
        start += len(c)
    s = [0.0]
    for first, last in bounds:
        for k in range(first, last + 1):
            if k == len(p) - 1:
                break
            if k == last:  # the step into the next chain
                s.append(s[-1] + 0.0)
                continue
            a, e = max(k - h + 1, first), min(k + h, last)
            dx, dy = p[e, 0] - p[a, 0], p[e, 1] - p[a, 1]
            s.append(s[-1] + math.sqrt(dx * dx + dy * dy) / (e - a))

    def radius(a: int, b: int) -> float:  # of p[a..b] inclusive
        m = p[a : b + 1]
        return float(np.hypot(*(m - m.mean(axis=0)).T).max())

    runs: list[tuple[int, int]] = []
    for first, last in bounds:
        length = s[last] - s[first]
        n_runs = (
            1 if radius(first, last) <= max_r else max(1, math.ceil(length / (2.0 * ORDERED_FILL * max_r)))
        )
        width = length * (1.0 + 1e-9) / n_runs if length > 0 else 1.0
        run_of = [math.floor((s[j] - s[first]) / width) for j in range(first, last + 1)]
        a = first
        for j in range(first + 1, last + 2):
            if j == last + 1 or run_of[j - first] != run_of[j - 1 - first]:
                runs.append((a, j - 1))
                a = j
    done: list[tuple[int, int]] = []
    while runs:
        a, b = runs.pop()
        if radius(a, b) <= max_r:
            done.append((a, b))
            continue
        c = b - a + 1
        q = max(c // 4, 1)
        target = 0.5 * (s[a] + s[b])
        mid = next(j for j in range(a, b + 1) if s[j] >= target)
        mid = min(max(mid, a + q), a + c - q)
        runs += [(a, mid - 1), (mid, b)]
    labels = np.full(n, -1)
    for k, (a, b) in enumerate(sorted(done)):
        labels[kept[a : b + 1]] = k
    return labels


@pytest.mark.parametrize("seed", range(24))
def test_fast_ordered_path_matches_the_loop_reference(seed: int) -> None:
    rng = np.random.default_rng(3000 + seed)
    pts = scan_scene(rng, noise=float(rng.choice([0.0, 0.005, 0.015, 0.03])))
    params = random_params(rng)
    np.testing.assert_array_equal(cluster_labels(pts, params, ordered=True), slow_ordered_labels(pts, params))


# --- the general method (slabs, then bisection) against a loop-by-loop reference -----------------


def slow_general_partition(
    points: np.ndarray, params: ClusteringParams, ordered: bool
) -> set[frozenset[int]]:
    """``_cluster`` as its docstring states it: single-linkage groups (dropping those under
    ``min_points``); a group within the radius bound stays whole; any other is cut into ``n =
    max(1, ceil(extent / (2 FILL max_r)))`` equal slabs across its principal axis (the major axis of
    its scatter matrix about its centroid), ``extent`` its span along that axis; a slab still over
    the bound is bisected at the middle of its own principal extent (``t < mid`` on the low side),
    recursively."""
    max_r = params.max_cluster_radius_m

    def radius(idx: list[int]) -> float:
        m = points[idx]
        return float(np.hypot(*(m - m.mean(axis=0)).T).max())

    def axis_coord(idx: list[int]) -> np.ndarray:
        d = points[idx] - points[idx].mean(axis=0)
        sxx, sxy, syy = float(d[:, 0] @ d[:, 0]), float(d[:, 0] @ d[:, 1]), float(d[:, 1] @ d[:, 1])
        ang = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
        return d[:, 0] * math.cos(ang) + d[:, 1] * math.sin(ang)

    if ordered:  # chains break at gaps over the link distance
        gaps = [math.dist(points[i - 1], points[i]) > params.link_distance_m for i in range(1, len(points))]
        labels = np.cumsum([0, *gaps])
    else:
        labels = slow_single_linkage(points, params.link_distance_m)
    groups: dict[int, list[int]] = {}
    for i, lab in enumerate(labels.tolist()):
        groups.setdefault(int(lab), []).append(i)
    out: set[frozenset[int]] = set()
    for members in groups.values():
        if len(members) < params.min_points:
            continue
        if radius(members) <= max_r:
            out.add(frozenset(members))
            continue
        t = axis_coord(members)
        extent = float(t.max() - t.min())
        n = max(1, math.ceil(extent / (2.0 * FILL * max_r)))
        width = extent / n if extent > 0 else 1.0
        slabs: dict[int, list[int]] = {}
        for i, ti in zip(members, t.tolist(), strict=True):
            slabs.setdefault(min(int((ti - float(t.min())) / width), n - 1), []).append(i)
        stack = list(slabs.values())
        while stack:
            part = stack.pop()
            if len(part) < 2 or radius(part) <= max_r:
                out.add(frozenset(part))
                continue
            tp = axis_coord(part)
            mid = 0.5 * (float(tp.min()) + float(tp.max()))
            stack.append([i for i, v in zip(part, tp.tolist(), strict=True) if v < mid])
            stack.append([i for i, v in zip(part, tp.tolist(), strict=True) if v >= mid])
    return out


@pytest.mark.parametrize("seed", range(16))
def test_general_method_matches_the_loop_reference(seed: int) -> None:
    rng = np.random.default_rng(4000 + seed)
    if seed % 2:
        pts = scan_scene(rng, noise=float(rng.choice([0.0, 0.015])))
    else:  # bent and compact groups, where slabs alone leave parts over the bound
        legs = []
        for _ in range(int(rng.integers(1, 4))):
            corner = rng.uniform(-1.0, 1.0, 2)
            a, b = rng.uniform(0.05, 0.4, 2)
            phi = rng.uniform(0.0, math.pi)
            u, v = np.array([math.cos(phi), math.sin(phi)]), np.array([-math.sin(phi), math.cos(phi)])
            s = np.linspace(0.0, 1.0, int(rng.integers(8, 40)))[:, None]
            legs += [corner + s * a * u, corner + s[1:] * b * v]
        pts = np.concatenate(legs) + 0.003 * rng.standard_normal((sum(len(x) for x in legs), 2))
    params = random_params(rng)
    ordered = bool(seed % 2)
    got = partition(slab_cluster_labels(pts, params, ordered))
    assert got == slow_general_partition(pts, params, ordered)
    if not ordered:
        assert partition(cluster_labels(pts, params)) == got  # cluster_labels' default: unordered


def test_slab_labels_default_to_unordered_linking() -> None:
    # out of beam order: consecutive points far apart, the same points close in space
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.05, 0.0], [1.05, 0.0]])
    params = ClusteringParams()
    assert partition(slab_cluster_labels(pts, params)) == {frozenset({0, 2}), frozenset({1, 3})}
    assert len(partition(slab_cluster_labels(pts, params, ordered=True))) == 4


def test_clusters_from_labels_edge_cases() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 1.0], [3.0, 3.0], [2.0, 0.0]])
    cl = clusters_from_labels(pts, np.array([0, -1, 2, 0]))  # label 1 has no member, -1 is ignored
    assert len(cl) == 3
    np.testing.assert_array_equal(cl.centroid, [[1.0, 0.0], [0.0, 0.0], [3.0, 3.0]])
    np.testing.assert_array_equal(cl.radius, [1.0, 0.0, 0.0])
    assert cl.velocity.shape == (3, 2) and not cl.velocity.any()
    assert cl.has_velocity.dtype == np.bool_ and cl.has_velocity.shape == (3,) and not cl.has_velocity.any()
    empty = clusters_from_labels(np.zeros((0, 2)), np.zeros(0, dtype=np.int64))
    assert len(empty) == 0 and empty.velocity.shape == (0, 2) and empty.has_velocity.shape == (0,)
    listed = clusters_from_labels([[0, 0], [2, 0]], [0, 0])  # plain lists of integers
    assert listed.centroid.tolist() == [[1.0, 0.0]] and listed.radius.tolist() == [1.0]


# --- exact bounds, empty and all-dropped inputs, output types ---------------------------------------


def test_the_link_and_radius_bounds_are_inclusive_on_both_paths() -> None:
    # binary-exact: neighbours exactly the link distance apart are linked, and the three points'
    # radius is exactly the bound (0.25): one cluster, on the ordered and on the general path
    pts = np.array([[1.0, 0.0], [1.25, 0.0], [1.5, 0.0]])
    params = ClusteringParams(link_distance_m=0.25, max_cluster_radius_m=0.25)
    for ordered in (True, False):
        assert cluster_labels(pts, params, ordered).tolist() == [0, 0, 0], ordered
        cl = cluster_points(pts, params, ordered)
        assert cl.radius.tolist() == [0.25] and cl.centroid.tolist() == [[1.25, 0.0]]
        g, k = link_groups(pts, 0.25, ordered)
        assert (g.tolist(), k) == ([0, 0, 0], 1)
    # a hair apart more: two groups
    apart = pts * np.array([[1.0], [1.0], [1.0001]])
    g, k = link_groups(apart, 0.25, ordered=True)
    assert (g.tolist(), k) == ([0, 0, 1], 2)


def test_empty_and_all_dropped_inputs_keep_their_types() -> None:
    for ordered in (True, False):
        g, k = link_groups(np.zeros((0, 2)), 0.1, ordered)
        assert (g.shape, g.dtype, k) == ((0,), np.int64, 0)
        lab = cluster_labels(np.zeros((0, 2)), ClusteringParams(), ordered)
        assert lab.dtype == np.int64
    lone = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])  # three isolated points
    params = ClusteringParams(min_points=2)
    for ordered in (True, False):
        lab = cluster_labels(lone, params, ordered)
        assert lab.tolist() == [-1, -1, -1] and lab.dtype == np.int64
        cl = cluster_points(lone, params, ordered)
        assert len(cl) == 0 and cl.centroid.shape == (0, 2) and cl.radius.shape == (0,)
    # some dropped, some kept: -1 and int64 labels
    mixed = np.array([[0.0, 0.0], [0.05, 0.0], [1.0, 0.0]])
    for ordered in (True, False):
        lab = cluster_labels(mixed, params, ordered)
        assert lab.tolist() == [0, 0, -1] and lab.dtype == np.int64


def test_linking_defaults_to_unordered_and_labels_are_int64() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.05, 0.0], [1.05, 0.0]])  # close pairs, not consecutive
    g, k = link_groups(pts, 0.1)
    assert (g.tolist(), k, g.dtype) == ([0, 1, 0, 1], 2, np.int64)
    assert len(cluster_points(pts, ClusteringParams())) == 2  # cluster_points' default: unordered
    assert len(cluster_points(pts, ClusteringParams(), ordered=True)) == 4


def test_clusters_carry_no_velocity_in_the_documented_shapes() -> None:
    pts = np.array([[0.5, 0.0], [0.55, 0.0], [1.5, 0.2]])
    for ordered in (True, False):
        cl = cluster_points(pts, ClusteringParams(), ordered)
        assert cl.velocity.shape == (2, 2) and cl.velocity.dtype == np.float64 and not cl.velocity.any()
        assert (
            cl.has_velocity.shape == (2,) and cl.has_velocity.dtype == np.bool_ and not cl.has_velocity.any()
        )


def test_a_chain_of_coincident_points_beside_a_long_wall_stays_one_cluster_without_fp_errors() -> None:
    # a zero-length chain (one spot seen by several beams) next to a chain that needs cutting: the
    # run width of the zero-length chain is 0 / n, which must not turn into 0 / 0
    wall = np.column_stack([np.linspace(0.0, 1.0, 101), np.full(101, 0.5)])
    spot = np.repeat(np.array([[2.0, 0.5]]), 4, axis=0)
    pts = np.concatenate([wall, spot])
    with np.errstate(all="raise"):
        lab = cluster_labels(pts, ClusteringParams(), ordered=True)
    assert len(set(lab[101:].tolist())) == 1 and len(set(lab[:101].tolist())) == 7  # ceil(1 / 0.16)


def test_integer_points_are_points_on_both_paths() -> None:
    pts = [[0, 0], [0, 1], [5, 5], [5, 6]]  # plain lists of integers
    params = ClusteringParams(link_distance_m=1.0, max_cluster_radius_m=1.0)
    for ordered in (True, False):
        cl = cluster_points(pts, params, ordered)  # type: ignore[arg-type]
        assert cl.centroid.tolist() == [[0.0, 0.5], [5.0, 5.5]] and cl.radius.tolist() == [0.5, 0.5]
