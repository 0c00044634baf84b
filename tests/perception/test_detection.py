"""Detection: valid beams, the 1 m range gate (from the sensor), the sensor-to-robot transform."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.core.types import LaserScan
from omniant.perception.detection import detect_lidar, median_ranges, scan_points, to_robot_frame
from omniant.perception.params import DetectionParams


def make_scan(ranges: list[float] | np.ndarray, range_max: float = 5.6) -> LaserScan:
    r = np.asarray(ranges, dtype=np.float64)
    inc = 2.0 * math.pi / 1024.0
    amin = -0.5 * inc * (r.shape[0] - 1)
    return LaserScan(0.0, "laser", amin, -amin, inc, 0.0, 0.1, 0.02, range_max, r)


def slow_points(scan: LaserScan, gate: float = math.inf) -> list[tuple[float, float]]:
    out = []
    for i, r in enumerate(scan.ranges):
        if math.isfinite(r) and scan.range_min <= r <= scan.range_max and r <= gate:
            a = scan.angle_min + i * scan.angle_increment
            out.append((r * math.cos(a), r * math.sin(a)))
    return out


def test_scan_points_drops_invalid_beams_and_keeps_order() -> None:
    ranges = [0.5, math.inf, math.nan, 0.01, 6.0, 1.5, 0.02, 5.6, 0.7]
    scan = make_scan(ranges)
    pts = scan_points(scan)
    ref = np.array(slow_points(scan))
    assert pts.shape == (5, 2)
    np.testing.assert_allclose(pts, ref, atol=1e-15)
    # beam order: ranges 0.5, 1.5, 0.02, 5.6, 0.7 in that order
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), [0.5, 1.5, 0.02, 5.6, 0.7])


def test_scan_points_with_infinite_range_max_still_drops_inf() -> None:
    scan = make_scan([1.0, math.inf, 2.0], range_max=math.inf)
    assert scan_points(scan).shape == (2, 2)


def test_to_robot_frame_matches_a_per_point_rotation() -> None:
    rng = np.random.default_rng(3)
    pts = rng.uniform(-2, 2, size=(20, 2))
    for mount in (
        np.array([0.08, 0.0, 0.0]),
        np.array([0.1, -0.05, math.pi / 2]),
        np.array([-0.2, 0.3, -2.5]),
    ):
        out = to_robot_frame(pts, mount)
        c, s = math.cos(mount[2]), math.sin(mount[2])
        for p, q in zip(pts, out, strict=True):
            expect = (c * p[0] - s * p[1] + mount[0], s * p[0] + c * p[1] + mount[1])
            assert q == pytest.approx(expect, abs=1e-12)


def test_to_robot_frame_quarter_turn() -> None:
    out = to_robot_frame(np.array([[1.0, 0.0]]), np.array([0.5, 0.0, math.pi / 2]))
    np.testing.assert_allclose(out, [[0.5, 1.0]], atol=1e-15)


def test_detect_lidar_gates_on_the_sensor_range_inclusive() -> None:
    n = 683
    ranges = np.full(n, 3.0)
    mid = n // 2  # straight ahead of the sensor
    ranges[mid] = 0.98  # 1.06 m from the robot centre but 0.98 m from the sensor: kept
    ranges[mid + 10] = 1.0  # exactly on the gate: kept
    ranges[mid + 20] = 1.0 + 1e-9  # just beyond: dropped
    ranges[0] = 0.4
    scan = make_scan(ranges)
    mount = np.array([0.08, 0.0, 0.0])
    pts = detect_lidar(scan, mount, DetectionParams())
    assert pts.shape == (3, 2)
    # beam order: beam 0 first, then the straight-ahead beam, then the one on the gate
    assert pts[1] == pytest.approx((0.08 + 0.98, 0.0), abs=1e-12)
    assert math.hypot(*pts[1]) > 1.0
    ref = to_robot_frame(np.array(slow_points(scan, 1.0)), mount)
    np.testing.assert_allclose(pts, ref, atol=1e-12)


def test_detect_lidar_custom_gate_and_empty() -> None:
    scan = make_scan([0.5, 1.5, 2.5])
    assert detect_lidar(scan, np.zeros(3), DetectionParams(range_gate_m=2.0)).shape == (2, 2)
    assert detect_lidar(make_scan([math.inf, math.nan]), np.zeros(3), DetectionParams()).shape == (0, 2)
    assert detect_lidar(make_scan([]), np.zeros(3), DetectionParams()).shape == (0, 2)


def per_beam_reference(scan: LaserScan, mount: np.ndarray, gate: float) -> np.ndarray:
    """Robot-frame points of the gated valid beams, one beam at a time: R(yaw) r [cos a, sin a] + t."""
    x, y, yaw = (float(v) for v in mount)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([(c * px - s * py + x, s * px + c * py + y) for px, py in slow_points(scan, gate)])


@pytest.mark.parametrize(
    "mount",
    [
        (0.08, 0.05, 0.0),  # offset sideways: the fused shift must add y too
        (1.0, 1.0, 0.0),  # offsets of exactly 1 m
        (0.0, -0.04, 0.0),
        (0.05, 0.02, 1.0),  # a yaw of exactly 1 rad
        (-0.1, 0.03, 0.3),
        (0.0, 0.0, -2.5),
    ],
)
def test_detect_lidar_on_any_mount_matches_the_per_beam_reference(mount: tuple[float, float, float]) -> None:
    rng = np.random.default_rng(9)
    ranges = rng.uniform(0.0, 2.0, 683)
    ranges[rng.random(683) < 0.1] = math.inf
    scan = make_scan(ranges)
    m = np.array(mount)
    pts = detect_lidar(scan, m, DetectionParams())
    ref = per_beam_reference(scan, m, 1.0)
    assert pts.shape == ref.shape and pts.shape[0] > 200
    np.testing.assert_allclose(pts, ref, rtol=0, atol=1e-12)
    # the same points as the sensor-frame points mapped by to_robot_frame
    np.testing.assert_allclose(to_robot_frame(np.array(slow_points(scan, 1.0)), m), ref, rtol=0, atol=1e-12)


def test_to_robot_frame_takes_integer_points_and_a_yaw_of_one_radian() -> None:
    out = to_robot_frame([[1, 0], [0, 2]], np.array([0.5, -0.5, 1.0]))
    c, s = math.cos(1.0), math.sin(1.0)
    np.testing.assert_allclose(out, [[c + 0.5, s - 0.5], [-2 * s + 0.5, 2 * c - 0.5]], rtol=0, atol=1e-15)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(to_robot_frame([[1, 0]], np.array([0.5, 0.25, 0.0])), [[1.5, 0.25]])


def test_with_no_upper_bound_the_lower_bound_still_applies() -> None:
    # range_max = inf and no gate (scan_points): inf and nan drop out, and so does a beam under range_min
    scan = make_scan([0.01, 1.0, math.inf, math.nan, 3.0], range_max=math.inf)
    np.testing.assert_allclose(np.hypot(*scan_points(scan).T), [1.0, 3.0])


# ---------------------------------------------------------------- the running median (median_beams)


def test_median_ranges_known_values_nan_as_no_return_and_ends_repeated() -> None:
    r = np.array([1.0, 2.0, np.nan, np.inf, 0.5, 0.6, 0.7])
    got = median_ranges(r, 3)
    np.testing.assert_array_equal(got, [1.0, 2.0, np.inf, np.inf, 0.6, 0.6, 0.7])
    np.testing.assert_array_equal(median_ranges(np.array([0.4, np.nan, 0.5]), 3), [0.4, 0.5, 0.5])


def test_median_beams_must_be_odd_and_bounded() -> None:
    for bad in (0, 2, 4, 17):
        with pytest.raises(ConfigError, match="median_beams"):
            DetectionParams(median_beams=bad)


def test_median_of_one_beam_is_the_raw_detection_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    scan = make_scan(rng.uniform(0.1, 1.5, 400))
    mount = np.array([0.05, 0.0, 0.0])
    raw = detect_lidar(scan, mount, DetectionParams())
    np.testing.assert_array_equal(detect_lidar(scan, mount, DetectionParams(median_beams=1)), raw)
    assert not np.array_equal(detect_lidar(scan, mount, DetectionParams(median_beams=5)), raw)


def test_median_brings_the_nearest_return_of_a_noisy_wall_nearer_its_true_distance() -> None:
    """A flat wall 0.3 m ahead seen through the URG-04LX's noise (sigma 15 mm): the nearest raw return
    lies about 2.7 sigma (40 mm) in front of it, the nearest median of 5 about half as far."""
    rng = np.random.default_rng(11)
    n = 301
    geometry = make_scan(np.ones(n))
    angles = geometry.angle_min + np.arange(n) * geometry.angle_increment
    true = 0.3 / np.cos(angles)
    errors_raw, errors_med = [], []
    for _ in range(20):
        scan = make_scan(true + rng.normal(0.0, 0.015, n))
        raw = detect_lidar(scan, np.zeros(3), DetectionParams())
        med = detect_lidar(scan, np.zeros(3), DetectionParams(median_beams=5))
        errors_raw.append(0.3 - raw[:, 0].min())
        errors_med.append(0.3 - med[:, 0].min())
    assert np.mean(errors_raw) > 0.035
    assert np.mean(errors_med) < 0.6 * np.mean(errors_raw)


def test_median_drops_an_object_narrower_than_half_the_window_and_keeps_a_wider_one() -> None:
    r = np.full(50, np.inf)
    r[10:12] = 0.5  # seen by 2 beams
    r[30:33] = 0.5  # seen by 3 beams
    points = detect_lidar(make_scan(r), np.zeros(3), DetectionParams(median_beams=5))
    assert len(points) == 3
    np.testing.assert_allclose(np.hypot(points[:, 0], points[:, 1]), 0.5)


@pytest.mark.parametrize("window", [3, 5, 9, 15])
def test_median_kernel_equals_scipy_median_filter_on_seeded_scans(window: int) -> None:
    from scipy.ndimage import median_filter

    rng = np.random.default_rng(window)
    for n in (1, 2, 4, 5, 6, 7, 682):  # a window of 5 over 5 beams or more: the kernel's network
        r = rng.uniform(0.02, 5.0, n)
        r[rng.random(n) < 0.1] = np.inf
        r[rng.random(n) < 0.05] = np.nan
        r[rng.random(n) < 0.1] = 0.5  # ties
        want = median_filter(np.where(np.isnan(r), np.inf, r), size=window, mode="nearest")
        np.testing.assert_array_equal(median_ranges(r, window), want)
