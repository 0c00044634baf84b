"""The compiled RADAR detection and fusion kernels against their numpy reference twins, bit for bit
(every value, signed zeros too; any nan for a nan), on seeded random frames, scenes and parameters
and on a recorded trial: ``detect_radar`` (reference_radar.py) and ``fuse`` (reference_fusion.py).
Each twin is the implementation the kernel replaced, kept verbatim.

The checks would fail on a broken kernel: the last tests break each kernel by one ulp on purpose."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from tests.perception.reference_fusion import reference_fuse
from tests.perception.reference_radar import reference_detect_radar
from tests.perception.test_perception_kernels import same, same_clusters

import omniant.control.pipeline as pipeline
from omniant.core.types import Clusters, RadarPointCloud
from omniant.perception.fusion import FusionParams, FusionResult, fuse
from omniant.perception.radar import RadarDetectionParams, RadarDetections, detect_radar
from omniant.sim.course import load_course
from omniant.trials.config import resolve_config
from omniant.trials.runner import simulate

# garbage in (points at infinity, nan) makes the references warn; the kernels don't
pytestmark = pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")

FIELDS = ("points", "doppler", "radial_velocity", "los", "moving", "snr")


def same_detections(a: RadarDetections, b: RadarDetections) -> bool:
    return all(same(getattr(a, f), getattr(b, f)) for f in FIELDS)


def same_fusion(a: FusionResult, b: FusionResult) -> bool:
    return (
        same_clusters(a.clusters, b.clusters)
        and same(a.matched, b.matched)
        and same(a.unmatched_moving, b.unmatched_moving)
        and same(a.added, b.added)
    )


def random_cloud(rng: np.random.Generator) -> RadarPointCloud:
    """Points around the sensor (some on the gate, at the origin, at -0.0), Doppler of static and
    moving points, now and then nan, inf or a huge coordinate; random size."""
    n = int(rng.choice([0, 1, 2, 5, 34, 57, 300]))
    pts = np.empty((n, 3))
    rho = rng.choice([rng.uniform(0.05, 6.0), 1.0, 0.5], n) * rng.uniform(0.2, 1.2, n)
    az = rng.uniform(-1.2, 1.2, n)
    pts[:, 0], pts[:, 1], pts[:, 2] = rho * np.cos(az), rho * np.sin(az), rng.uniform(-0.2, 0.2, n)
    dop = rng.choice([0.0, 0.05, 0.3], n) * rng.standard_normal(n)
    dop[rng.random(n) < 0.2] = rng.choice([0.0, -0.0, 0.1, -0.1])
    snr = rng.uniform(5.0, 40.0, n)
    for value, p in ((0.0, 0.04), (-0.0, 0.04), (np.nan, 0.03), (np.inf, 0.02), (1e308, 0.01)):
        pts[rng.random((n, 3)) < p] = value
    pts[rng.random(n) < 0.05, :2] = 0.0
    on_gate = rng.random(n) < 0.05
    pts[on_gate, 0], pts[on_gate, 1] = 1.0, 0.0
    dop[rng.random(n) < 0.02] = rng.choice([np.nan, np.inf, -np.inf])
    snr[rng.random(n) < 0.02] = np.nan
    return RadarPointCloud(0.0, "radar", pts, dop, snr)


def random_mount(rng: np.random.Generator) -> np.ndarray:
    x = float(rng.choice([0.1, 0.0, -0.0, rng.uniform(-0.2, 0.2)]))
    y = float(rng.choice([0.0, -0.0, rng.uniform(-0.2, 0.2)]))
    yaw = float(rng.choice([0.0, -0.0, math.pi / 2, rng.uniform(-math.pi, math.pi)]))
    return np.array([x, y, yaw])


def random_twist(rng: np.random.Generator) -> np.ndarray:
    if rng.random() < 0.2:
        return np.array([0.0, -0.0, 0.0])
    return np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-1.5, 1.5)])


def random_detection_params(rng: np.random.Generator) -> RadarDetectionParams:
    return RadarDetectionParams(
        range_gate_m=float(rng.choice([1.0, 0.0, rng.uniform(0.0, 8.0)])),
        moving_threshold_mps=float(rng.choice([0.10, 0.0, rng.uniform(0.0, 0.5)])),
    )


# --- detection ----------------------------------------------------------------------------------------


def detection_matches(seed: int) -> tuple[bool, int]:
    """(all equal, detections seen) over the seed's frames."""
    rng = np.random.default_rng(400 + seed)
    seen = 0
    for _ in range(40):
        args = (random_cloud(rng), random_mount(rng), random_twist(rng), random_detection_params(rng))
        want = reference_detect_radar(*args)
        seen += len(want)
        if not same_detections(detect_radar(*args), want):
            return False, seen
    return True, seen


@pytest.mark.parametrize("seed", range(8))
def test_detection_equals_its_reference_bit_for_bit(seed: int) -> None:
    ok, seen = detection_matches(seed)
    assert ok and seen > 100


def test_detection_edge_cases_equal_the_reference() -> None:
    params = RadarDetectionParams()
    mount, twist = np.array([0.1, 0.0, 0.0]), np.array([0.2, 0.0, 0.5])
    frames = [
        (np.zeros((0, 3)), np.zeros(0)),
        (np.zeros((3, 3)), np.zeros(3)),  # rho = 0: dropped
        (np.full((2, 3), -0.0), np.full(2, -0.0)),
        (np.array([[1.0, 0.0, 0.0], [3.0, 0.0, 0.0]]), np.array([0.0, -1.0])),  # on the gate; moving
        (np.arange(24.0).reshape(4, 6)[:, ::2] / 10.0, np.arange(4.0)),  # not contiguous
    ]
    for pts, dop in frames:
        cloud = RadarPointCloud(0.0, "radar", pts, dop, np.ones(dop.shape[0]))
        got = detect_radar(cloud, mount, twist, params)
        assert same_detections(got, reference_detect_radar(cloud, mount, twist, params))


# --- fusion -------------------------------------------------------------------------------------------


def random_lidar(rng: np.random.Generator) -> Clusters:
    """LIDAR disks around the robot, now and then coincident ones (ties), overlapping ones (inside
    several), one with a velocity already, or a nan centroid."""
    k = int(rng.choice([0, 1, 3, 20, 74, 200]))
    cen = rng.uniform(-2.0, 2.0, (k, 2))
    rad = rng.uniform(0.0, 0.12, k)
    if k >= 3 and rng.random() < 0.5:
        cen[1], rad[1] = cen[0], rad[0]  # a tie: the lower index wins
        cen[2], rad[2] = cen[0] + 0.01, rad[0] + 0.05  # deeper
    vel = np.zeros((k, 2))
    has = np.zeros(k, dtype=np.bool_)
    if k and rng.random() < 0.3:
        vel[-1], has[-1] = rng.uniform(-0.3, 0.3, 2), True
    if k and rng.random() < 0.1:
        cen[int(rng.integers(0, k)), int(rng.integers(0, 2))] = np.nan
    return Clusters(cen, rad, vel, has)


def random_detections(rng: np.random.Generator, lidar: Clusters) -> RadarDetections:
    """Detections on, near and off the LIDAR disks, approaching and receding, some moving."""
    n = int(rng.choice([0, 1, 4, 17, 57]))
    pts = rng.uniform(-3.0, 3.0, (n, 2))
    k = len(lidar)
    if k:
        on = rng.random(n) < 0.6
        pick = rng.integers(0, k, n)
        pts[on] = lidar.centroid[pick[on]] + rng.uniform(-0.3, 0.3, (int(on.sum()), 2))
    az = rng.uniform(-math.pi, math.pi, n)
    los = np.stack((np.cos(az), np.sin(az)), axis=1)
    vr = rng.choice([-1.0, 1.0], n) * rng.uniform(0.1, 0.9, n)
    vr[rng.random(n) < 0.05] = -0.0
    moving = rng.random(n) < float(rng.choice([0.3, 1.0]))
    return RadarDetections(pts, vr.copy(), vr, los, moving, np.ones(n))


def random_fusion_params(rng: np.random.Generator) -> FusionParams:
    return FusionParams(
        match_distance_m=float(rng.choice([0.20, 0.0, rng.uniform(0.0, 1.0)])),
        add_unmatched=bool(rng.random() < 0.8),
        unmatched_range_m=float(rng.choice([0.7, 0.0, rng.uniform(0.0, 4.0)])),
        unmatched_radius_m=float(rng.choice([0.10, 0.0, rng.uniform(0.0, 0.5)])),
    )


def fusion_matches(seed: int, kernel_fuse: Callable[..., FusionResult] = fuse) -> tuple[bool, int, int]:
    """(all equal, matched clusters seen, added detections seen) over the seed's scenes."""
    rng = np.random.default_rng(500 + seed)
    matched = added = 0
    for _ in range(40):
        lidar = random_lidar(rng)
        args = (lidar, random_detections(rng, lidar), random_fusion_params(rng))
        want = reference_fuse(*args)
        matched += int(want.matched.sum())
        added += int(want.added.sum())
        if not same_fusion(kernel_fuse(*args), want):
            return False, matched, added
    return True, matched, added


@pytest.mark.parametrize("seed", range(8))
def test_fusion_equals_its_reference_bit_for_bit(seed: int) -> None:
    ok, matched, added = fusion_matches(seed)
    assert ok and matched > 10 and added > 3


def test_fusion_edge_cases_equal_the_reference() -> None:
    params = FusionParams()
    one = Clusters(np.array([[1.0, 0.0]]), np.array([0.1]), np.zeros((1, 2)), np.zeros(1, dtype=np.bool_))
    pts = np.array([[1.0, 0.05], [1.0, -0.05], [0.5, 0.0], [3.0, 3.0]])
    los = np.array([[1.0, 0.0], [1.0, 0.0], [-0.0, 1.0], [0.6, 0.8]])
    vr = np.array([-0.3, 0.2, 0.4, 0.5])
    det = RadarDetections(pts, np.zeros(4), vr, los, np.array([True, True, True, False]), np.ones(4))
    static = RadarDetections(pts, np.zeros(4), vr, los, np.zeros(4, dtype=np.bool_), np.ones(4))
    for lidar in (one, Clusters()):
        for d in (det, static, RadarDetections(*(getattr(det, f)[:0] for f in FIELDS))):
            assert same_fusion(fuse(lidar, d, params), reference_fuse(lidar, d, params))


# --- a recorded trial ---------------------------------------------------------------------------------


def test_a_fused_trial_gives_the_references_numbers_every_cycle(monkeypatch: pytest.MonkeyPatch) -> None:
    """Course 2 with its movers, fused sensors, the omniant preset: every frame's detections and
    every fusion equal the references', and the trial run on the references is the same trial."""
    course = load_course("course2")
    overrides = {"navigation": {"planner": "omniant"}, "loop": {"timeout_s": 12.0}}
    config = resolve_config(course, "ideal", overrides)
    calls = {"detect": 0, "fuse": 0, "matched": 0}

    def checked_detect(*args: Any) -> RadarDetections:
        got = detect_radar(*args)
        assert same_detections(got, reference_detect_radar(*args))
        calls["detect"] += 1
        return got

    def checked_fuse(*args: Any) -> FusionResult:
        got = fuse(*args)
        assert same_fusion(got, reference_fuse(*args))
        calls["fuse"] += 1
        calls["matched"] += int(got.matched.sum())
        return got

    monkeypatch.setattr(pipeline, "detect_radar", checked_detect)
    monkeypatch.setattr(pipeline, "fuse", checked_fuse)
    a = simulate(course, config, moving=True, seed=1, sensors="fusion")
    assert calls["detect"] > 100 and calls["fuse"] > 100 and calls["matched"] > 10, calls
    monkeypatch.setattr(pipeline, "detect_radar", reference_detect_radar)
    monkeypatch.setattr(pipeline, "fuse", reference_fuse)
    b = simulate(course, config, moving=True, seed=1, sensors="fusion")
    assert np.array_equal(a.pose_true, b.pose_true) and np.array_equal(a.cmd_velocity, b.cmd_velocity)


# --- the checks are sharp ----------------------------------------------------------------------------


def test_a_broken_detection_kernel_is_seen(monkeypatch: pytest.MonkeyPatch) -> None:
    from omniant.perception import radar_kernels

    assert detection_matches(0)[0]
    real = radar_kernels.detect

    def off(*a: Any) -> int:
        k = int(real(*a))
        out = a[-2]  # doppler, radial velocity, snr
        out[1, :k] = np.nextafter(out[1, :k], np.inf)  # one ulp on every radial velocity
        return k

    monkeypatch.setattr(radar_kernels, "detect", off)
    assert not detection_matches(0)[0]


def test_a_broken_fusion_kernel_is_seen(monkeypatch: pytest.MonkeyPatch) -> None:
    from omniant.perception import fusion_kernels

    assert fusion_matches(0)[0]
    real = fusion_kernels.fuse

    def off(*a: Any) -> tuple[int, int, bool]:
        n_un, n_add, any_matched = real(*a)
        cv, matched = a[12], a[15]
        cv[1, : matched.shape[0]][matched] = np.nextafter(cv[1, : matched.shape[0]][matched], np.inf)
        return n_un, n_add, any_matched

    monkeypatch.setattr(fusion_kernels, "fuse", off)
    assert not fusion_matches(0)[0]
