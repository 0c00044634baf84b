"""The LIDAR model's compiled measurement kernel against its numpy twin (``reference_lidar``), bit
for bit, and a whole scan against the twin's scan; a broken kernel is seen."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from tests.sim.reference_lidar import measure as reference_measure

from omniant.core.types import Scene
from omniant.sim import lidar_kernels
from omniant.sim.lidar import LidarModel
from omniant.sim.params import LidarParams


def _kernel(true: np.ndarray, z: np.ndarray, p: LidarParams) -> np.ndarray:
    out = np.empty(true.shape[0])
    lidar_kernels.measure(
        true, z, p.accuracy_far_fraction, p.accuracy_near_m, p.noise_sigma_fraction_of_accuracy,
        p.resolution_m, p.usable_range_m, p.range_min_m, out,
    )  # fmt: skip
    return out


def _ranges(rng: np.random.Generator, p: LidarParams) -> np.ndarray:
    """True ranges with every case: misses, zeros (inside an obstacle), the blind zone and its
    edge, the usable range and its neighbours, exact half-millimetre ties, ordinary values."""
    special = [np.inf, 0.0, 0.005, p.range_min_m, np.nextafter(p.range_min_m, 0.0), p.usable_range_m,
               np.nextafter(p.usable_range_m, 0.0), 1.0005, 0.0125, 2.5, 3.9995]  # fmt: skip
    return np.concatenate((special, rng.uniform(0.0, 4.2, 500), np.full(20, np.inf)))


PARAMS = [
    LidarParams(),
    dataclasses.replace(LidarParams(), resolution_m=0.0),
    dataclasses.replace(LidarParams(), noise_sigma_fraction_of_accuracy=0.0),
    dataclasses.replace(LidarParams(), accuracy_far_fraction=0.0, accuracy_near_m=0.0),
    dataclasses.replace(LidarParams(), resolution_m=0.01, range_min_m=0.1, usable_range_m=2.0),
]


@pytest.mark.parametrize("k", range(len(PARAMS)))
def test_the_kernel_gives_the_numpy_twins_bytes(k: int) -> None:
    p = PARAMS[k]
    rng = np.random.default_rng(40 + k)
    true = _ranges(rng, p)
    for z in (rng.standard_normal(true.shape[0]), np.zeros(true.shape[0]), np.full(true.shape[0], -3.0)):
        ref = reference_measure(true, z, p)
        got = _kernel(true, z, p)
        assert got.tobytes() == ref.tobytes()
    assert np.isneginf(got).any() and np.isposinf(got).any() and np.isfinite(got).any()


def test_a_scan_is_the_twins_scan() -> None:
    scene = Scene.from_primitives([[1.0, -3.0, 1.0, 3.0], [-2.0, -3.0, -2.0, 3.0]], [[0.0, 0.8, 0.2]])
    model = LidarModel()
    pose = np.array([0.1, -0.2, 0.3])
    scan = model.scan(pose, scene, 1.5, np.random.default_rng(7))
    true, _ = model.cast(pose, scene)
    ref = reference_measure(true, np.random.default_rng(7).standard_normal(true.shape[0]), model.params)
    assert scan.ranges.tobytes() == ref.tobytes()
    assert np.isfinite(scan.ranges).sum() > 400


def test_a_broken_kernel_is_seen(monkeypatch: pytest.MonkeyPatch) -> None:
    p = PARAMS[1]  # unquantised: a hair shows
    rng = np.random.default_rng(3)
    true = _ranges(rng, p)
    z = rng.standard_normal(true.shape[0])
    real = lidar_kernels.measure
    monkeypatch.setattr(lidar_kernels, "measure", lambda t, z, *a: real(t, z * (1.0 + 1e-12), *a))
    assert _kernel(true, z, p).tobytes() != reference_measure(true, z, p).tobytes()
