"""``movers_kernels`` against their numpy twins (reference_movers.py): ``mover_mask``, mask for mask,
on seeded random tracks (speeds and distances scattered round the thresholds and exactly on them,
signed zeros, a robot on a track's position), and ``gaze_offset``, turn for turn, on seeded random
bearings (on the 1 degree lattice, at +-pi, round the half-angle); each check fails for a kernel
broken by a hair."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.control.reference_movers import reference_gaze_offset, reference_mover_mask

from omniant.control import movers_kernels
from omniant.control.movers import _GAZE_STEPS, gaze_offset, split_movers
from omniant.core.types import Clusters
from omniant.perception.tracking import Tracks


def random_tracks(rng: np.random.Generator, est: np.ndarray) -> Tracks:
    k = int(rng.choice([0, 1, 2, 5, 17, 40]))
    scale = rng.choice([0.01, 0.5, 3.0])
    position = est[:2] + rng.normal(size=(k, 2)) * scale
    if k:
        position[rng.random(k) < 0.1] = est[:2]  # the robot on a track: dist at its 1e-9 floor
    velocity = rng.normal(size=(k, 2)) * rng.choice([0.02, 0.3, 1.5])
    velocity[rng.random((k, 2)) < 0.15] = 0.0
    velocity[rng.random((k, 2)) < 0.05] = -0.0
    radius = rng.uniform(0.0, 0.4, k)
    ints = np.zeros(k, dtype=np.int64)
    return Tracks(
        np.arange(k), position, velocity, np.zeros((k, 4, 4)), radius, rng.random(k) < 0.7,
        rng.random(k) < 0.3, ints, ints, ints + 1,
    )  # fmt: skip


def kernel_mask(tracks: Tracks, est: np.ndarray, min_speed: float, closing: float, near: float) -> np.ndarray:
    out = np.empty(len(tracks), dtype=np.bool_)
    n = movers_kernels.mover_mask(
        tracks.position, tracks.velocity, tracks.radius, tracks.confirmed, tracks.moving,
        float(est[0]), float(est[1]), min_speed, closing, near, out,
    )  # fmt: skip
    assert n == int(out.sum())
    return out


def cases(seed: int = 0, n: int = 3000):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        est = np.array([rng.normal() * 3, rng.normal() * 3, rng.uniform(-math.pi, math.pi)])
        tracks = random_tracks(rng, est)
        min_speed = float(rng.choice([0.0, 0.05, 0.3, math.inf]))
        closing = float(rng.choice([0.0, 0.05, 0.2, math.inf, -math.inf]))
        near = float(rng.choice([0.0, 0.3, 1.0, math.inf]))
        if len(tracks) and rng.random() < 0.3:  # a speed exactly on the threshold
            min_speed = float(np.hypot(*tracks.velocity[0]))
        yield tracks, est, min_speed, closing, near


def test_the_kernel_gives_the_numpy_masks() -> None:
    for tracks, est, min_speed, closing, near in cases():
        want = reference_mover_mask(tracks, est, min_speed, closing, near)
        assert np.array_equal(kernel_mask(tracks, est, min_speed, closing, near), want)


def test_split_movers_keeps_the_masks_movers() -> None:
    """``split_movers`` takes as movers exactly the tracks of the twin's mask."""
    rng = np.random.default_rng(5)
    for tracks, est, min_speed, closing, near in cases(seed=1, n=500):
        cen = rng.normal(size=(3, 2))
        clusters = Clusters(cen, np.full(3, 0.1), np.zeros((3, 2)), np.zeros(3, dtype=np.bool_))
        movers, _ = split_movers(tracks, est, clusters, min_speed, closing, near)
        want = reference_mover_mask(tracks, est, min_speed, closing, near)
        assert np.array_equal(movers.radius, tracks.radius[want])


def test_a_kernel_broken_by_a_hair_fails_the_check() -> None:
    """The cases are sharp enough to see a threshold moved by one ulp (``>=`` made ``>``)."""
    broken = movers_kernels.mover_mask.py_func
    differs = 0
    for tracks, est, min_speed, closing, near in cases(n=600):
        out = np.empty(len(tracks), dtype=np.bool_)
        broken(
            tracks.position, tracks.velocity, tracks.radius, tracks.confirmed, tracks.moving,
            float(est[0]), float(est[1]), math.nextafter(min_speed, math.inf), closing, near, out,
        )  # fmt: skip
        differs += not np.array_equal(out, reference_mover_mask(tracks, est, min_speed, closing, near))
    assert differs > 0


@pytest.mark.parametrize("k", [0, 3])
def test_an_empty_or_static_set_has_no_movers(k: int) -> None:
    est = np.zeros(3)
    z = np.zeros(k, dtype=np.int64)
    tracks = Tracks(
        np.arange(k), np.ones((k, 2)), np.zeros((k, 2)), np.zeros((k, 4, 4)), np.full(k, 0.1),
        np.ones(k, dtype=np.bool_), np.zeros(k, dtype=np.bool_), z, z, z + 1,
    )  # fmt: skip
    assert not kernel_mask(tracks, est, 0.3, 0.05, 0.3).any()


def gaze_cases(seed: int = 0, n: int = 3000):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        b = int(rng.integers(0, 7))
        kind = rng.random()
        if kind < 0.3:  # on the lattice of the headings tried, where the tests are on their edge
            bearings = np.radians(rng.integers(-200, 200, b).astype(np.float64))
        elif kind < 0.4:
            bearings = rng.choice([math.pi, -math.pi, 0.0, -0.0, 2 * math.pi], b)
        else:
            bearings = rng.uniform(-4.0, 4.0, b)
        halves = [0.0, 0.1, math.radians(105.0), math.radians(120.0), math.pi, rng.uniform(0, 2)]
        half = float(rng.choice(halves))
        yield [float(x) for x in bearings], int(rng.integers(0, 4)), half


def test_the_gaze_kernel_gives_the_numpy_turns() -> None:
    for bearings, keep, half in gaze_cases():
        want = reference_gaze_offset(bearings, keep, half)
        got = gaze_offset(bearings, keep, half)
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)


def test_a_gaze_kernel_broken_by_a_hair_fails_the_check() -> None:
    """The 1e-9 tolerance left out of the test: some turn differs."""
    broken = movers_kernels.gaze_offset.py_func
    differs = sum(
        broken(np.array(b, dtype=np.float64), keep, half - 1e-9, _GAZE_STEPS)
        != reference_gaze_offset(b, keep, half)
        for b, keep, half in gaze_cases(n=1500)
    )
    assert differs > 0
