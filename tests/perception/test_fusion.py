"""LIDAR-RADAR fusion: RADAR velocities onto LIDAR clusters, unmatched moving detections."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniant.core.types import Clusters, RadarPointCloud
from omniant.perception.fusion import FusionParams, fuse
from omniant.perception.radar import RadarDetectionParams, RadarDetections, detect_radar


def lidar_clusters(centroids: list[list[float]], radii: list[float]) -> Clusters:
    c = np.asarray(centroids, dtype=np.float64).reshape(-1, 2)
    k = c.shape[0]
    return Clusters(c, np.asarray(radii, dtype=np.float64), np.zeros((k, 2)), np.zeros(k, dtype=bool))


def dets(points: list[list[float]], vr: list[float], moving: list[bool]) -> RadarDetections:
    """Detections seen from a sensor at the robot centre."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    u = p / np.linalg.norm(p, axis=1)[:, None]
    v = np.asarray(vr, dtype=np.float64)
    return RadarDetections(p, v, v.copy(), u, np.asarray(moving, dtype=bool), np.zeros(p.shape[0]))


def slow_fuse(lidar: Clusters, det: RadarDetections, p: FusionParams) -> tuple[np.ndarray, ...]:
    """Per-detection loop: velocities (K, 2), matched (K,), unmatched moving points, added mask."""
    sums: dict[int, list[np.ndarray]] = {}
    unmatched, added = [], []
    for j in range(len(det)):
        if not det.moving[j]:
            continue
        w = det.radial_velocity[j] * det.los[j]
        disks = zip(lidar.centroid, lidar.radius, strict=True)
        gaps = [math.dist(det.points[j], c) - r for c, r in disks]  # signed: deepest inside wins
        if gaps and min(gaps) <= p.match_distance_m:
            sums.setdefault(int(np.argmin(gaps)), []).append(w)
        else:
            unmatched.append(det.points[j])
            near = math.hypot(*det.points[j]) - p.unmatched_radius_m <= p.unmatched_range_m
            added.append(p.add_unmatched and (near or det.radial_velocity[j] < 0))
    vel = lidar.velocity.copy()
    matched = np.zeros(len(lidar), dtype=bool)
    for k, ws in sums.items():
        vel[k] = np.mean(ws, axis=0)
        matched[k] = True
    return vel, matched, np.array(unmatched).reshape(-1, 2), np.array(added, dtype=bool)


def test_matched_cluster_gets_mean_velocity_of_its_detections() -> None:
    lidar = lidar_clusters([[0.8, 0.0], [0.5, 0.5], [0.2, -0.6]], [0.1, 0.05, 0.1])
    det = dets([[0.7, 0.02], [0.72, -0.05], [0.5, 0.45]], [-0.3, -0.5, 0.2], [True, True, True])
    res = fuse(lidar, det, FusionParams())
    np.testing.assert_array_equal(res.matched, [True, True, False])
    w = det.velocity
    np.testing.assert_allclose(res.clusters.velocity[0], (w[0] + w[1]) / 2)
    np.testing.assert_allclose(res.clusters.velocity[1], w[2])
    np.testing.assert_allclose(res.clusters.velocity[2], 0.0)
    np.testing.assert_array_equal(res.clusters.has_velocity, [True, True, False])
    assert len(res.clusters) == 3 and res.unmatched_moving.shape == (0, 2)
    np.testing.assert_allclose(res.clusters.centroid, lidar.centroid)  # geometry is the LIDAR's


def test_match_threshold_uses_the_disk_surface() -> None:
    lidar = lidar_clusters([[0.5, 0.0]], [0.1])
    p = FusionParams(match_distance_m=0.2, add_unmatched=False)
    inside = fuse(lidar, dets([[0.5 + 0.1 + 0.199, 0.0]], [0.4], [True]), p)
    outside = fuse(lidar, dets([[0.5 + 0.1 + 0.201, 0.0]], [0.4], [True]), p)
    assert inside.matched[0] and not outside.matched[0]
    assert not outside.clusters.has_velocity[0] and not outside.clusters.velocity.any()
    np.testing.assert_allclose(outside.unmatched_moving, [[0.801, 0.0]])
    assert len(outside.clusters) == 1  # add_unmatched=False: dropped


def test_nearest_disk_wins() -> None:
    # the detection is 0.25 m from the big disk's centre (gap 0.05) and 0.12 m from the small one's (gap 0.1)
    lidar = lidar_clusters([[0.8, 0.25], [0.8, -0.12]], [0.2, 0.02])
    res = fuse(lidar, dets([[0.8, 0.0]], [0.3], [True]), FusionParams())
    np.testing.assert_array_equal(res.matched, [True, False])
    # inside two overlapping disks: the one it is deeper inside wins
    both = lidar_clusters([[0.8, 0.05], [0.8, -0.02]], [0.1, 0.1])
    deep = fuse(both, dets([[0.8, 0.0]], [0.3], [True]), FusionParams())
    np.testing.assert_array_equal(deep.matched, [False, True])


def test_static_detections_never_carry_velocity() -> None:
    lidar = lidar_clusters([[0.8, 0.0]], [0.1])
    det = dets([[0.75, 0.0], [0.8, 0.05]], [0.09, -0.09], [False, False])
    res = fuse(lidar, det, FusionParams())
    assert not res.matched.any() and not res.clusters.has_velocity.any()
    assert not res.clusters.velocity.any() and res.unmatched_moving.shape == (0, 2)
    # static detections far from any cluster are not added either
    far = fuse(lidar, dets([[0.3, 0.3]], [-0.09], [False]), FusionParams())
    assert len(far.clusters) == 1


def test_unmatched_moving_detections_near_or_approaching_are_added() -> None:
    lidar = lidar_clusters([[0.8, 0.0]], [0.1])
    det = dets(
        [[0.3, 0.4], [2.0, 1.0], [2.0, -1.0]],  # near; far and receding; far and approaching
        [0.3, 0.3, -0.3],
        [True, True, True],
    )
    res = fuse(lidar, det, FusionParams())
    assert not res.matched.any()
    np.testing.assert_array_equal(res.added, [True, False, True])
    cl = res.clusters
    assert len(cl) == 3
    np.testing.assert_allclose(cl.centroid[1:], det.points[[0, 2]])
    np.testing.assert_allclose(cl.radius[1:], 0.1)
    np.testing.assert_allclose(cl.velocity[1:], det.velocity[[0, 2]])
    np.testing.assert_array_equal(cl.has_velocity, [False, True, True])
    off = fuse(lidar, det, FusionParams(add_unmatched=False))
    assert len(off.clusters) == 1 and off.unmatched_moving.shape == (3, 2) and not off.added.any()


def test_unmatched_clusters_keep_their_input_velocity() -> None:
    lidar = Clusters(
        np.array([[0.8, 0.0], [0.2, 0.7]]),
        np.array([0.1, 0.1]),
        np.array([[0.0, 0.0], [0.1, 0.2]]),
        np.array([False, True]),
    )
    res = fuse(lidar, dets([[0.7, 0.0]], [-0.2], [True]), FusionParams())
    np.testing.assert_allclose(res.clusters.velocity, [[-0.2, 0.0], [0.1, 0.2]])
    np.testing.assert_array_equal(res.clusters.has_velocity, [True, True])


def test_empty_inputs() -> None:
    none = lidar_clusters([], [])
    det = dets([[0.3, 0.1]], [-0.3], [True])
    res = fuse(none, det, FusionParams())
    assert res.matched.shape == (0,) and len(res.clusters) == 1
    empty_det = RadarDetections(
        np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros((0, 2)), np.zeros(0, dtype=bool), np.zeros(0)
    )
    lidar = lidar_clusters([[0.8, 0.0]], [0.1])
    res2 = fuse(lidar, empty_det, FusionParams())
    assert res2.clusters is lidar and not res2.matched.any()


def test_fuse_matches_slow_loop_on_random_scenes() -> None:
    rng = np.random.default_rng(8)
    for trial in range(40):
        k = int(rng.integers(0, 20))
        m = int(rng.integers(0, 30))
        cen = rng.uniform([0.1, -1.0], [1.1, 1.0], (k, 2))
        lidar = lidar_clusters(cen.tolist(), rng.uniform(0, 0.1, k).tolist())
        pts = rng.uniform([0.1, -1.5], [2.0, 1.5], (m, 2))
        vr = rng.uniform(-0.6, 0.6, m)
        det = dets(pts.tolist(), vr.tolist(), (np.abs(vr) > 0.1).tolist())
        params = FusionParams(add_unmatched=bool(trial % 2))
        res = fuse(lidar, det, params)
        vel, matched, un, added = slow_fuse(lidar, det, params)
        np.testing.assert_array_equal(res.matched, matched)
        np.testing.assert_allclose(res.clusters.velocity[:k], vel, atol=1e-12)
        np.testing.assert_allclose(res.unmatched_moving, un)
        np.testing.assert_array_equal(res.added, added)
        assert len(res.clusters) == k + int(added.sum())


def frame(targets: np.ndarray, vel: np.ndarray, twist: np.ndarray) -> RadarPointCloud:
    """Sensor at the robot centre, robot at the origin: Doppler as the central difference of true range."""
    dt = 1e-6
    vs = np.array([twist[0], twist[1]])
    rp = np.linalg.norm(targets + dt * (vel - vs), axis=1)
    rm = np.linalg.norm(targets - dt * (vel - vs), axis=1)
    q = np.column_stack([targets, np.zeros(len(targets))])
    return RadarPointCloud(0.0, "radar", q, (rp - rm) / (2 * dt), np.zeros(len(targets)))


@pytest.mark.parametrize(
    ("target_vel", "expect"),
    [((-0.4, 0.0), (-0.4, 0.0)), ((0.0, 0.4), None)],  # along the beam: exact; across: nothing measured
)
def test_end_to_end_along_and_across_the_beam(target_vel: tuple[float, float], expect: tuple | None) -> None:
    twist = np.array([0.2, 0.05, 0.0])
    c = np.array([0.8, 0.0])
    lidar = lidar_clusters([c.tolist()], [0.08])
    ang = np.array([-0.06, 0.0, 0.06])
    pts = c - 0.08 * np.column_stack([np.cos(ang), np.sin(ang)])
    cloud = frame(pts, np.tile(np.array(target_vel), (3, 1)), twist)
    det = detect_radar(cloud, np.zeros(3), twist, RadarDetectionParams())
    res = fuse(lidar, det, FusionParams())
    if expect is None:
        assert not det.moving.any() and not res.matched.any()
        assert not res.clusters.velocity.any()
    else:
        assert res.matched[0]
        np.testing.assert_allclose(res.clusters.velocity[0], expect, atol=0.01)


def test_the_match_and_add_bounds_are_inclusive() -> None:
    # binary-exact values: the detection's gap to the disk is exactly match_distance_m (0.375 - 0.125)
    lidar = lidar_clusters([[1.0, 0.0]], [0.125])
    on_edge = fuse(lidar, dets([[1.375, 0.0]], [0.5], [True]), FusionParams(match_distance_m=0.25))
    assert on_edge.matched.tolist() == [True] and on_edge.unmatched_moving.shape == (0, 2)
    # an unmatched, receding detection exactly unmatched_range_m from the robot (|p| - r = 0.75 - 0.25)
    p = FusionParams(unmatched_range_m=0.5, unmatched_radius_m=0.25)
    res = fuse(lidar_clusters([], []), dets([[0.0, 0.75]], [0.5], [True]), p)
    assert res.added.tolist() == [True] and len(res.clusters) == 1
    beyond = fuse(lidar_clusters([], []), dets([[0.0, 0.875]], [0.5], [True]), p)
    assert beyond.added.tolist() == [False] and len(beyond.clusters) == 0


def test_result_arrays_are_typed_whatever_the_branch() -> None:
    lidar = lidar_clusters([[0.8, 0.0]], [0.1])
    cases = [
        fuse(lidar, dets([[0.5, 0.5]], [0.0], [False]), FusionParams()),  # nothing moving
        fuse(lidar_clusters([], []), dets([[0.3, 0.1]], [-0.3], [True]), FusionParams()),  # no LIDAR cluster
        fuse(lidar, dets([[0.3, 0.4]], [0.3], [True]), FusionParams()),  # one added
        fuse(lidar, dets([[3.0, 0.4]], [0.3], [True]), FusionParams()),  # far, receding: not added
        fuse(lidar, dets([[0.75, 0.0]], [0.3], [True]), FusionParams()),  # matched
    ]
    for res, k in zip(cases, (1, 0, 1, 1, 1), strict=True):
        assert res.matched.dtype == np.bool_ and res.added.dtype == np.bool_
        assert res.clusters.has_velocity.dtype == np.bool_
        assert res.matched.shape == (k,)
    assert cases[2].clusters.has_velocity.tolist() == [False, True]


def test_a_matched_cluster_keeps_its_geometry() -> None:
    lidar = lidar_clusters([[0.8, 0.0], [0.2, -0.6]], [0.1, 0.07])
    res = fuse(lidar, dets([[0.75, 0.0]], [-0.3], [True]), FusionParams())
    assert res.matched.tolist() == [True, False]
    np.testing.assert_array_equal(res.clusters.centroid, lidar.centroid)
    np.testing.assert_array_equal(res.clusters.radius, [0.1, 0.07])
    np.testing.assert_allclose(res.clusters.velocity[0], [-0.3, 0.0])
