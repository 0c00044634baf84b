"""The URG-04LX-UG01 model: geometry, conventions, mounting, noise statistics, determinism."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.core.types import Scene
from omniant.sim.lidar import LidarModel
from omniant.sim.params import LidarParams

INC = 2 * math.pi / 1024


make_scene = Scene.from_primitives


def room(half: float) -> list[list[float]]:
    h = half
    return [[-h, -h, h, -h], [h, -h, h, h], [h, h, -h, h], [-h, h, -h, -h]]


def exact_params(**kw: float) -> LidarParams:
    """No noise, no quantisation, sensor at the robot's centre unless overridden."""
    base: dict[str, Any] = {"noise_sigma_fraction_of_accuracy": 0.0, "resolution_m": 0.0, "mount_x_m": 0.0}
    base.update(kw)
    return dataclasses.replace(LidarParams(), **base)


def beam(step: int) -> int:
    return step - 44


def test_scan_header_follows_the_datasheet() -> None:
    model = LidarModel(LidarParams())
    scan = model.scan(np.zeros(3), make_scene(room(2.0)), 1.25, np.random.default_rng(0))
    # steps 44..725 inclusive are 682 beams (SCIP 2.0 spec, table 2: detection range 239.77 deg
    # = 682 x 360/1024); "683 steps" in some summaries is a miscount
    assert model.beam_count == 725 - 44 + 1 == 682
    assert scan.ranges.shape == (682,) and model.angles.shape == (682,)
    assert scan.angle_min == (44 - 384) * 2 * math.pi / 1024
    assert scan.angle_max == (725 - 384) * 2 * math.pi / 1024
    assert scan.angle_increment == INC
    assert math.degrees(scan.angle_max - scan.angle_min) == pytest.approx(681 * 360 / 1024)
    np.testing.assert_allclose(scan.angles, model.angles, rtol=0, atol=1e-15)
    assert model.angles[beam(384)] == 0.0  # step 384 straight ahead
    assert scan.frame_id == "laser" and scan.stamp == 1.25
    assert scan.scan_time == pytest.approx(0.1) and scan.time_increment == pytest.approx(0.1 / 1024)
    assert scan.range_min == 0.02 and scan.range_max == 5.6  # DMIN / DMAX, as the device reports them
    np.testing.assert_array_equal(model.mount_pose, [0.08, 0.0, 0.0])


def test_noise_free_scan_of_a_known_room() -> None:
    # sensor at (0.08, 0) facing +x in a 3 m x 3 m room, a 0.2 m circle 1 m ahead of the robot,
    # another 1 m to the left of the sensor (counter-clockwise bearings are positive)
    model = LidarModel(exact_params(mount_x_m=0.08))
    scene = make_scene(room(1.5), [[1.0, 0.0, 0.2], [0.08, 1.0, 0.2]])
    r = model.scan(np.zeros(3), scene, 0.0, np.random.default_rng(0)).ranges
    assert r[beam(384)] == pytest.approx(1.0 - 0.2 - 0.08, abs=1e-12)  # front: the circle
    assert r[beam(640)] == pytest.approx(0.8, abs=1e-12)  # +90 deg: the left circle
    assert r[beam(128)] == pytest.approx(1.5, abs=1e-12)  # -90 deg: right wall
    assert r[beam(512)] == pytest.approx((1.5 - 0.08) * math.sqrt(2), abs=1e-12)  # +45 deg: front wall
    # beams on the circle: near root of |(t cos a, t sin a) - (0.92, 0)| = 0.2
    for step in (380, 382, 386, 388):
        a = (step - 384) * INC
        expect = 0.92 * math.cos(a) - math.sqrt(0.2**2 - (0.92 * math.sin(a)) ** 2)
        assert r[beam(step)] == pytest.approx(expect, abs=1e-12)
    # the corner at (1.5, 1.5) seen from (0.08, 0) on the left, every beam has a wall within 4 m
    assert np.all(np.isfinite(r)) and np.all(r > 0.7) and np.all(r < 2.2)


def test_ranges_are_quantised_to_whole_millimetres() -> None:
    model = LidarModel(exact_params(resolution_m=0.001, mount_x_m=0.08))
    scene = make_scene(room(1.5), [[1.0, 0.3, 0.25]])
    scan = model.scan(np.array([0.1, -0.2, 0.3]), scene, 0.0, np.random.default_rng(0))
    true, _ = model.cast(np.array([0.1, -0.2, 0.3]), scene)
    mm = scan.ranges / 0.001
    np.testing.assert_allclose(mm, np.round(mm), rtol=0, atol=1e-6)
    assert np.max(np.abs(scan.ranges - true)) <= 0.0005 + 1e-12
    assert np.max(np.abs(scan.ranges - true)) > 0.0001  # it did round


def test_mounting_offset_and_yaw() -> None:
    params = dataclasses.replace(LidarParams(), mount_x_m=0.1, mount_y_m=0.05, mount_yaw_rad=0.3)
    mounted = LidarModel(params)
    pose = np.array([0.3, -0.2, 0.7])
    sp = mounted.sensor_pose(pose)
    c, s = math.cos(0.7), math.sin(0.7)
    np.testing.assert_allclose(sp, [0.3 + 0.1 * c - 0.05 * s, -0.2 + 0.1 * s + 0.05 * c, 1.0], atol=1e-15)
    np.testing.assert_array_equal(mounted.mount_pose, [0.1, 0.05, 0.3])
    # the same sensor carried at the origin of a robot standing at the sensor pose
    bare = LidarModel(dataclasses.replace(params, mount_x_m=0.0, mount_y_m=0.0, mount_yaw_rad=0.0))
    scene = make_scene(room(2.0), [[1.0, 0.6, 0.2], [-0.5, 1.2, 0.3]])
    a = mounted.scan(pose, scene, 0.0, np.random.default_rng(5)).ranges
    b = bare.scan(sp, scene, 0.0, np.random.default_rng(5)).ranges
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    # and it is not the scan of an unmounted sensor at the robot pose
    c_ = bare.scan(pose, scene, 0.0, np.random.default_rng(5)).ranges
    assert np.max(np.abs(np.nan_to_num(a - c_, posinf=0, neginf=0))) > 0.05


def _residuals(
    model: LidarModel, scene: Scene, pose: np.ndarray, scans: int
) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1234)
    true, _ = model.cast(pose, scene)
    meas = np.stack([model.scan(pose, scene, 0.0, rng).ranges for _ in range(scans)])
    return np.broadcast_to(true, meas.shape), meas


def test_noise_statistics_match_the_datasheet() -> None:
    model = LidarModel(LidarParams())  # 2 sigma = +-30 mm below 1 m, +-3 % beyond; 1 mm steps
    pose = np.zeros(3)
    near = make_scene([[0.6, -3.0, 0.6, 3.0]])  # wall 0.52 m ahead of the sensor
    true, meas = _residuals(model, near, pose, 150)
    sel = np.isfinite(true) & (true < 0.9)
    err = meas[sel] - true[sel]
    assert err.size > 20_000
    assert np.std(err) == pytest.approx(0.015, rel=0.03)
    assert abs(np.mean(err)) < 0.0005
    far = make_scene([[2.5, -3.0, 2.5, 3.0]])  # 2.42 m ahead: 3 sigma-percent of the reading
    true, meas = _residuals(model, far, pose, 150)
    sel = np.isfinite(true) & (true > 2.0) & (true < 3.4)
    rel_err = (meas[sel] - true[sel]) / true[sel]
    assert rel_err.size > 10_000
    assert np.std(rel_err) == pytest.approx(0.015, rel=0.03)
    # sigma itself: continuous at 1 m, and the 3 % regime scales with range
    np.testing.assert_allclose(model.noise_sigma(np.array([0.1, 1.0, 2.0, 4.0])), [0.015, 0.015, 0.03, 0.06])


def test_same_seed_same_scan_and_seed_matters() -> None:
    model = LidarModel(LidarParams())
    scene = make_scene(room(2.5), [[1.0, 0.4, 0.2]])
    pose = np.array([0.2, 0.1, -0.4])
    a = model.scan(pose, scene, 0.0, np.random.default_rng(99)).ranges
    b = model.scan(pose, scene, 0.0, np.random.default_rng(99)).ranges
    c = model.scan(pose, scene, 0.0, np.random.default_rng(100)).ranges
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # one normal per beam, whatever the scene: the stream after a scan does not depend on it
    g1, g2 = np.random.default_rng(3), np.random.default_rng(3)
    model.scan(pose, scene, 0.0, g1)
    model.scan(pose, make_scene(), 0.0, g2)
    assert g1.standard_normal() == g2.standard_normal()


def test_usable_range_is_respected() -> None:
    scene = make_scene([[4.5, -20.0, 4.5, 20.0]])  # wall 4.42 m ahead of the sensor
    default = LidarModel(LidarParams())
    r = default.scan(np.zeros(3), scene, 0.0, np.random.default_rng(0)).ranges
    assert np.all(r == np.inf)  # nothing within 4 m
    extended = LidarModel(dataclasses.replace(LidarParams(), usable_range_m=5.6))
    scan = extended.scan(np.zeros(3), scene, 0.0, np.random.default_rng(0))
    assert scan.range_max == 5.6
    assert scan.ranges[beam(384)] == pytest.approx(4.42, abs=0.5)
    # noise near the limit: any finite reading stays within the usable range
    edge = make_scene([[4.0, -20.0, 4.0, 20.0]])  # 3.92 m ahead: 1 sigma = 59 mm
    rng = np.random.default_rng(1)
    r = np.stack([default.scan(np.zeros(3), edge, 0.0, rng).ranges for _ in range(20)])
    finite = r[np.isfinite(r)]
    assert finite.size > 1000 and finite.max() <= 4.0
    assert np.any(np.isposinf(r[:, beam(384)]))  # some pushed beyond it read +inf, never 4.0x


def test_too_close_reads_minus_inf() -> None:
    model = LidarModel(exact_params())
    inside = make_scene(room(2.0), [[0.0, 0.0, 0.3]])  # sensor inside an obstacle
    r = model.scan(np.zeros(3), inside, 0.0, np.random.default_rng(0)).ranges
    assert np.all(r == -np.inf)
    close = make_scene([[0.01, -0.5, 0.01, 0.5]])  # 10 mm ahead, below range_min 20 mm
    r = model.scan(np.zeros(3), close, 0.0, np.random.default_rng(0)).ranges
    assert r[beam(384)] == -np.inf
    assert not np.any(np.isnan(r))
    scan = model.scan(np.zeros(3), close, 0.0, np.random.default_rng(0))
    assert not scan.valid()[beam(384)]
    # with the datasheet noise (sigma 15 mm) too: the blind zone is decided on the true range
    noisy = LidarModel(dataclasses.replace(LidarParams(), mount_x_m=0.0))
    for seed in range(5):
        r = noisy.scan(np.zeros(3), inside, 0.0, np.random.default_rng(seed)).ranges
        assert np.all(r == -np.inf)


@pytest.mark.parametrize(
    ("field", "value"),
    [("first_step", 800), ("usable_range_m", 6.0), ("front_step", 2000), ("rate_hz", 0.0)],
)
def test_bad_parameters_name_the_field(field: str, value: float) -> None:
    overrides: dict[str, Any] = {field: value}
    with pytest.raises(ConfigError, match=f"LidarParams.{field}"):
        LidarModel(dataclasses.replace(LidarParams(), **overrides))  # refused when the params are built


def test_cast_is_cast_rays_from_the_sensor_pose() -> None:
    # the model's precomputed fan must give exactly the generic caster's answer
    from omniant.core.raycast import cast_rays

    model = LidarModel(dataclasses.replace(LidarParams(), mount_y_m=0.03, mount_yaw_rad=0.2))
    scene = make_scene(room(2.0), [[1.0, 0.6, 0.2], [-0.5, 1.2, 0.3]])
    for pose in ([0.3, -0.2, 0.7], [-1.0, 0.5, -2.9], [0.0, 0.0, 25.0]):
        sp = model.sensor_pose(np.array(pose))
        c, s = math.cos(sp[2]), math.sin(sp[2])
        a = np.cos(model.angles), np.sin(model.angles)
        d = np.stack((a[0] * c - a[1] * s, a[1] * c + a[0] * s))
        r0, i0 = cast_rays(sp[:2], sp[2] + model.angles, scene, 4.0, directions=d)
        r1, i1 = model.cast(np.array(pose), scene)
        np.testing.assert_array_equal(r1, r0)
        np.testing.assert_array_equal(i1, i0)
        assert np.isfinite(r1).all()
