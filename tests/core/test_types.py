"""The shared message and scene types: shapes checked on construction, derived fields, angle helpers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from omniant.core.errors import ConfigError, OmniantError
from omniant.core.types import Clusters, LaserScan, RadarPointCloud, Scene, rotation, wrap_angle


def scan(ranges: list[float], range_min: float = 0.02, range_max: float = 4.0) -> LaserScan:
    return LaserScan(0.0, "laser", -0.5, 0.5, 0.25, 0.0, 0.1, range_min, range_max, np.array(ranges))


def test_laser_scan_angles_and_valid_beams() -> None:
    s = scan([1.0, 0.01, 4.0, 4.5, math.inf, math.nan, 0.02])
    np.testing.assert_allclose(s.angles, [-0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0], rtol=0, atol=1e-15)
    assert s.angles.dtype == np.float64
    # REP 117: inf (no return) and nan (error) are never distances; the limits are inclusive
    assert s.valid().tolist() == [True, False, True, False, False, False, True]
    assert s.intensities.shape == (0,)
    with np.errstate(invalid="raise"):  # comparing nan raises nothing
        s.valid()


def test_with_ranges_is_replace_on_every_field() -> None:
    """``LaserScan.with_ranges`` gives what ``dataclasses.replace(scan, ranges=...)`` gives, field for
    field (the same objects): a field added to ``LaserScan`` and left out of it fails here."""
    fields = [f.name for f in dataclasses.fields(LaserScan)]
    values = {name: object() for name in fields}  # a distinct value per field
    s = LaserScan(**values)  # type: ignore[arg-type]
    new = np.array([1.0, 2.0])
    got, want = s.with_ranges(new), dataclasses.replace(s, ranges=new)
    assert all(getattr(got, name) is getattr(want, name) for name in fields)
    assert got.ranges is new


def test_scene_from_primitives_marks_walls_and_numbers_circles() -> None:
    sc = Scene.from_primitives([[0, 0, 1, 0], [1, 0, 1, 1]], [(2, 2, 0.5), (3, 3, 0.25), (4, 4, 1.0)])
    assert sc.segments.shape == (2, 4) and sc.circles.shape == (3, 3)
    assert sc.segments.dtype == np.float64 and sc.circles[1].tolist() == [3.0, 3.0, 0.25]
    assert sc.segment_obstacle.tolist() == [-1, -1]
    assert sc.circle_obstacle.tolist() == [0, 1, 2] and sc.circle_obstacle.dtype == np.int64
    assert sc.segment_velocity.shape == (2, 2) and sc.circle_velocity.shape == (3, 2)
    assert not sc.segment_velocity.any() and not sc.circle_velocity.any()
    flat = Scene.from_primitives([0, 0, 1, 1, 2, 2, 3, 3])  # any array-like, reshaped to (M, 4)
    assert flat.segments.tolist() == [[0.0, 0.0, 1.0, 1.0], [2.0, 2.0, 3.0, 3.0]]
    ints = Scene.from_primitives([[0, 0, 1, 1]], [[2, 2, 1]])  # integers are coordinates too
    assert ints.segments.dtype == ints.circles.dtype == np.float64
    empty = Scene.from_primitives()
    assert empty.segments.shape == (0, 4) and empty.circles.shape == (0, 3)
    assert Scene().segment_obstacle.shape == (0,) and Scene().circle_velocity.shape == (0, 2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"segments": np.zeros((2, 3))},
            r"^Scene: segments must be \(M, 4\) and circles \(K, 3\), got \(2, 3\)",
        ),
        ({"circles": np.zeros((1, 4))}, r"^Scene: segments .* got \(0, 4\) and \(1, 4\)$"),
        (
            {"segment_velocity": np.zeros((1, 2))},
            r"^Scene: segment_velocity must have shape \(0, 2\), got \(1, 2\)$",
        ),
        (
            {"circle_velocity": np.zeros((0, 3))},
            r"^Scene: circle_velocity must have shape \(0, 2\), got \(0, 3\)$",
        ),
        ({"segment_obstacle": np.zeros(1)}, r"^Scene: segment_obstacle must have shape \(0,\), got \(1,\)$"),
        ({"circle_obstacle": np.zeros(2)}, r"^Scene: circle_obstacle must have shape \(0,\), got \(2,\)$"),
    ],
)
def test_scene_rejects_mismatched_shapes_naming_the_field(
    kwargs: dict[str, np.ndarray], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        Scene(**kwargs)


def test_clusters_and_radar_cloud_lengths_and_shapes() -> None:
    assert len(Clusters()) == 0
    cl = Clusters(np.zeros((3, 2)), np.zeros(3), np.zeros((3, 2)), np.zeros(3, dtype=bool))
    assert len(cl) == 3
    cloud = RadarPointCloud(1.5, "radar", np.zeros((4, 3)), np.zeros(4), np.ones(4), frame_number=7)
    assert len(cloud) == 4 and cloud.frame_number == 7 and len(RadarPointCloud(0.0, "radar")) == 0
    for points, doppler, snr in (
        (np.zeros((4, 2)), np.zeros(4), np.zeros(4)),
        (np.zeros((4, 3)), np.zeros(3), np.zeros(4)),
        (np.zeros((4, 3)), np.zeros(4), np.zeros(5)),
    ):
        with pytest.raises(
            ValueError, match=r"^RadarPointCloud: points must be \(N, 3\) with doppler and snr"
        ):
            RadarPointCloud(0.0, "radar", points, doppler, snr)


def test_rotation_is_counter_clockwise_robot_to_world() -> None:
    np.testing.assert_allclose(rotation(math.pi / 2) @ [1.0, 0.0], [0.0, 1.0], atol=1e-16)
    np.testing.assert_allclose(rotation(math.pi / 2) @ [0.0, 1.0], [-1.0, 0.0], atol=1e-16)
    r = rotation(0.3)
    assert r.dtype == np.float64 and r.shape == (2, 2)
    assert r.tolist() == [[math.cos(0.3), -math.sin(0.3)], [math.sin(0.3), math.cos(0.3)]]


def test_wrap_angle_to_minus_pi_inclusive_pi_exclusive() -> None:
    assert float(wrap_angle(math.pi)) == -math.pi
    assert float(wrap_angle(-math.pi)) == -math.pi
    assert float(wrap_angle(0.0)) == 0.0
    np.testing.assert_allclose(
        wrap_angle([3 * math.pi / 2, -3 * math.pi / 2, 7.0]), [-math.pi / 2, math.pi / 2, 7.0 - 2 * math.pi]
    )
    a = np.random.default_rng(1).uniform(-50.0, 50.0, 1000)
    w = wrap_angle(a)
    assert w.dtype == np.float64 and np.all(w >= -math.pi) and np.all(w < math.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert wrap_angle(np.array([1, 2])).dtype == np.float64  # integers are angles too
    assert wrap_angle(np.array([1.0, 4.0], dtype=np.float32)).dtype == np.float64  # computed in float64


def test_wrap_angle_is_the_scalar_formula_bit_for_bit() -> None:
    # one angle wrap in the project: (a + pi) mod 2 pi - pi, the same floats as Python's scalar %
    a = np.random.default_rng(4).uniform(-20.0, 20.0, 5000)
    scalar = [(x + math.pi) % (2.0 * math.pi) - math.pi for x in a.tolist()]
    assert wrap_angle(a).tolist() == scalar


def test_config_error_carries_where_and_message() -> None:
    e = ConfigError("course1.yaml: robot.wheel_radius_m", "must be >= 0.001")
    assert (e.where, e.message) == ("course1.yaml: robot.wheel_radius_m", "must be >= 0.001")
    assert str(e) == "course1.yaml: robot.wheel_radius_m: must be >= 0.001"
    bare = ConfigError("", "no file")
    assert str(bare) == "no file" and bare.where == ""
    assert isinstance(e, OmniantError)
