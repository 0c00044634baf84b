"""The tracker's compiled kernels against its numpy reference twin (reference_tracking.py, the tracker
before the kernels, verbatim), bit for bit: every field of every ``Tracks`` (ids, counts, flags,
positions, velocities, covariances, radii; signed zeros too) after every update of seeded random
runs: walkers, static objects and clutter seen from a moving, turning robot, clusters from the
LIDAR or the RADAR, RADAR radial velocities (aliased ones too), random parameters (gates, M of N,
track limits), repeated times and empty cycles.

Bit for bit holds where numpy sums its small products the way the kernels do (tracking_kernels'
docstring: OpenBLAS's fused multiply-adds, LAPACK's 2x2 solve, einsum's orders). ``NUMPY_AS_KERNELS``
checks that on the machine: where it fails (another BLAS or numpy), the floats can only agree to
rounding, ``RTOL`` (each update is a few dozen roundings of O(1) numbers), and the decisions exactly.
The last tests show the checks are sharp: a kernel off by one ulp, or summing in plain order, fails.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from tests.perception.reference_tracking import ReferenceTracker

from omniant.core.sensors import SensorFov
from omniant.core.types import Clusters
from omniant.perception.radar import RadarDetections
from omniant.perception.tracking import NO_VIEW, Tracker, TrackerParams, Tracks

RTOL = 1e-9
FIELDS = (
    "id",
    "position",
    "velocity",
    "covariance",
    "radius",
    "confirmed",
    "moving",
    "hits",
    "misses",
    "age",
)


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shape, dtype and values, signed zeros included."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype or not np.array_equal(a, b, equal_nan=True):
        return False
    return a.dtype.kind != "f" or bool(np.array_equal(np.signbit(a), np.signbit(b)))


def _numpy_as_kernels() -> bool:
    """numpy sums like the kernels here: the primitives of tracking_kernels on random inputs."""
    from omniant.perception import tracking_kernels as k

    rng = np.random.default_rng(99)
    for _ in range(200):
        a, b = rng.normal(size=(4, 4)), rng.normal(size=(4, 4))
        out = np.empty((1, 4, 4))
        k.mm(a[None], 0, b[None], 0, out, 0, 4, 4, 4, False)
        s = a[:2, :2] @ a[:2, :2].T + 0.1 * np.eye(2)
        inv = np.empty((1, 2, 2))
        k.inv2(s[0, 0], s[0, 1], s[1, 0], s[1, 1], inv, 0)
        v = rng.normal(size=(1, 4))
        w = v[0]  # a vector times a matrix, dgemv, as step writes it
        row = np.array([0.0 + ((w[0] * r[0] + w[2] * r[2]) + (w[1] * r[1] + w[3] * r[3])) for r in b])
        out, inv = out[0], inv[0]
        if not (same(out, a @ b) and same(inv, np.linalg.inv(s)) and same(row, (v @ b.T)[0])):
            return False
    return True


NUMPY_AS_KERNELS = _numpy_as_kernels()


def assert_same_tracks(got: Tracks, want: Tracks, where: str) -> None:
    for f in FIELDS:
        a, b = getattr(got, f), getattr(want, f)
        if NUMPY_AS_KERNELS or b.dtype.kind != "f":
            assert same(a, b), f"{where}: {f} differs"
        else:
            np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL, err_msg=f"{where}: {f}")


def _hold_factor(gate: float) -> float:
    """``moving_hold_chi2 / gate_chi2``: 1 (no hysteresis) or less, from a generator of its own
    seeded by the gate (the scenarios' stream keeps its draws)."""
    side = np.random.default_rng([int(gate * 1e6) % 2**32, 7])
    return 1.0 if side.random() < 0.4 else float(side.uniform(0.0, 1.0))


def random_params(rng: np.random.Generator) -> TrackerParams:
    hits = int(rng.integers(1, 4))
    gate = float(rng.choice([9.21, rng.uniform(1.0, 40.0)]))
    return TrackerParams(
        accel_sigma_mps2=float(rng.choice([0.5, rng.uniform(0.05, 3.0)])),
        lidar_sigma_m=float(rng.choice([0.05, rng.uniform(0.01, 0.3)])),
        radar_sigma_m=float(rng.choice([0.15, rng.uniform(0.02, 0.5)])),
        radial_sigma_mps=float(rng.choice([0.07, rng.uniform(0.01, 0.5)])),
        gate_chi2=gate,
        moving_hold_chi2=gate * _hold_factor(gate),
        radial_gate_chi2=float(rng.choice([6.63, 1e4, rng.uniform(0.5, 20.0)])),
        radar_unambiguous_mps=float(rng.choice([0.970, 0.0, rng.uniform(0.3, 3.0)])),
        init_speed_sigma_mps=float(rng.choice([0.6, rng.uniform(0.05, 2.0)])),
        confirm_hits=hits,
        confirm_window=hits + int(rng.integers(0, 3)),
        max_misses=int(rng.integers(1, 7)),
        moving_speed_mps=float(rng.choice([0.05, rng.uniform(0.0, 0.5)])),
        max_tracks=int(rng.choice([256, 2, 5])),
    )


def detections(
    rng: np.random.Generator, rel: list[np.ndarray], vel: list[np.ndarray], th: float
) -> RadarDetections:
    """RADAR points near the robot-frame targets ``rel`` (world velocities ``vel``, robot heading
    ``th``), their lines of sight and radial velocities, aliased into +-1 m/s now and then, clutter."""
    pts, vr = [], []
    for p, v in zip(rel, vel, strict=True):
        for _ in range(int(rng.integers(0, 4))):
            pts.append(p + 0.05 * rng.standard_normal(2))
            u = pts[-1] / max(float(np.hypot(*pts[-1])), 1e-6)
            uw = np.array(
                [math.cos(th) * u[0] - math.sin(th) * u[1], math.sin(th) * u[0] + math.cos(th) * u[1]]
            )
            r = float(uw @ v) + 0.05 * float(rng.standard_normal())
            vr.append((r + 1.0) % 2.0 - 1.0 if rng.random() < 0.3 else r)
    for _ in range(int(rng.integers(0, 3))):
        pts.append(rng.uniform(-4.0, 4.0, 2))
        vr.append(float(rng.uniform(-1.0, 1.0)))
    n = len(pts)
    p = np.array(pts).reshape(n, 2)
    los = p / np.maximum(np.hypot(p[:, 0], p[:, 1]), 1e-6)[:, None]
    r = np.array(vr, dtype=np.float64)
    return RadarDetections(p, r.copy(), r, los, np.abs(r) > 0.1, np.full(n, 20.0))


def run(seed: int, cycles: int = 60, tracker: Tracker | None = None, check: bool = True) -> dict[str, int]:
    """A random run on a Tracker and a ReferenceTracker side by side; returns coverage counts (or
    raises on the first difference); ``check=False``: returns {"differ": 1} at the first instead."""
    rng = np.random.default_rng(seed)
    vrng = np.random.default_rng(seed + 10_000)  # the views (apart, so the other draws stay as they were)
    params = random_params(rng)
    if tracker is None:
        params = dataclasses.replace(params, max_coast_misses=int(vrng.integers(params.max_misses, 25)))
    ours, ref = tracker or Tracker(params), ReferenceTracker(tracker.params if tracker else params)
    n_obj = 1 if rng.random() < 0.3 else int(rng.integers(1, 7))  # a lone walker: one track, one cluster
    pos = [rng.uniform(-3.0, 3.0, 2) for _ in range(n_obj)]
    vel = [np.zeros(2) if rng.random() < 0.4 else rng.uniform(-1.5, 1.5, 2) for _ in range(n_obj)]
    pose = np.array([*rng.uniform(-1.0, 1.0, 2), rng.uniform(-math.pi, math.pi)])
    radar = rng.random() < 0.6
    source = str(rng.choice(["lidar", "radar"]))
    seen = {
        "cycles": 0,
        "tracks": 0,
        "one_one": 0,
        "two_clusters": 0,
        "radar": 0,
        "confirmed": 0,
        "moving": 0,
        "coasted": 0,
        "held": 0,
    }
    t = 0.0
    for k in range(cycles):
        dt = float(rng.choice([0.1, 0.1, 0.1, 0.0, rng.uniform(0.02, 0.4)]))
        t += dt
        pose += np.array([0.05 * dt, 0.02 * dt, float(rng.uniform(-0.3, 0.3)) * dt])
        c, s = math.cos(pose[2]), math.sin(pose[2])
        rel, rvel = [], []
        for i in range(n_obj):
            pos[i] = pos[i] + vel[i] * dt
            if rng.random() < 0.85:
                d = pos[i] - pose[:2]
                rel.append(
                    np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]]) + 0.03 * rng.standard_normal(2)
                )
                rvel.append(vel[i])
        clutter = 0 if n_obj == 1 and rng.random() < 0.8 else int(rng.integers(0, 3))
        cen = rel + [rng.uniform(-4.0, 4.0, 2) for _ in range(clutter)]
        order = rng.permutation(len(cen))
        m = len(cen)
        cl = Clusters(
            np.array([cen[j] for j in order]).reshape(m, 2),
            rng.uniform(0.03, 0.3, m),
            np.zeros((m, 2)),
            np.zeros(m, bool),
        )
        if rng.random() < 0.1:
            cl = Clusters()
        det = detections(rng, rel, rvel, float(pose[2])) if radar and rng.random() < 0.7 else None
        src = source if rng.random() < 0.9 else "radar"
        n_before = len(ours._x)
        u = vrng.random()
        x0, yaw = float(vrng.uniform(-0.1, 0.1)), float(vrng.uniform(-3.0, 3.0))
        half, reach = float(vrng.uniform(0.3, 2.5)), float(vrng.uniform(1.0, 5.0))
        view = None if u < 0.3 else NO_VIEW if u < 0.4 else SensorFov(x0, 0.0, yaw, half, reach)
        got = ours.update(t, pose.copy(), cl, det, source=src, view=view)  # type: ignore[arg-type]
        want = ref.update(t, pose.copy(), cl, det, source=src, view=view)  # type: ignore[arg-type]
        if not check:
            if not all(same(getattr(got, f), getattr(want, f)) for f in FIELDS):
                return {"differ": 1}
            continue
        assert_same_tracks(got, want, f"seed {seed}, cycle {k}")
        seen["cycles"] += 1
        seen["tracks"] += len(want)
        seen["one_one"] += n_before == 1 and len(cl) == 1
        seen["two_clusters"] += n_before > 0 and len(cl) == 2
        seen["radar"] += det is not None and len(det) > 0 and n_before > 0
        seen["confirmed"] += int(want.confirmed.sum())
        seen["moving"] += int(want.moving.sum())
        seen["coasted"] += int((want.confirmed & (want.misses >= ref.params.max_misses)).sum())
        seen["held"] += int((want.moving & (want.misses > 0)).sum())
    return seen if check else {}


@pytest.mark.parametrize("seed", range(30))
def test_the_tracker_equals_its_reference_bit_for_bit(seed: int) -> None:
    run(seed)


def test_the_runs_cover_every_case() -> None:
    """Across the seeds: one track and one cluster, two clusters (einsum's other order), RADAR
    updates, confirmed and moving tracks, many tracks."""
    total: dict[str, int] = {}
    for seed in range(100, 112):
        for k, v in run(seed, cycles=80).items():
            total[k] = total.get(k, 0) + v
    assert total["one_one"] > 50 and total["two_clusters"] > 20 and total["radar"] > 200
    assert total["confirmed"] > 1000 and total["moving"] > 300 and total["tracks"] > 2000
    assert total["coasted"] > 100 and total["held"] > 100  # out of view; moving kept without a cluster


def test_the_primitives_equal_numpys_products() -> None:
    """The kernels' products against numpy's on random shapes of the tracker's: matmul (with a
    vector on either side), 2x2 inverse, the gate's einsum for every track and cluster count."""
    from omniant.perception import tracking_kernels as k

    rng = np.random.default_rng(1)
    if not NUMPY_AS_KERNELS:
        pytest.skip("numpy sums otherwise on this machine (another BLAS): see the module docstring")
    for n in [1, 2, 3, 7]:
        pts, th = rng.normal(size=(n, 2)), float(rng.uniform(-3, 3))
        c, s = math.cos(th), math.sin(th)
        out, work = np.empty((n, 2)), np.empty((12, 4, 4))
        no_tracks = (np.zeros((0, 4)), np.zeros((0, 4, 4)))
        assert k.gate(*no_tracks, pts, out, np.empty((0, n)), work, c, s, 0.3, -0.2, 0.01, 0)
        assert same(out, pts @ np.array([[c, -s], [s, c]]).T + np.array([0.3, -0.2]))
    for nt in range(1, 6):
        for nz in range(1, 6):
            x, z = rng.normal(size=(nt, 4)), rng.normal(size=(nz, 2))
            a = rng.normal(size=(nt, 4, 4))
            p = a @ np.transpose(a, (0, 2, 1))
            zt, d2 = np.empty((nz, 2)), np.empty((nt, nz))
            assert k.gate(x, p, z, zt, d2, np.empty((12, 4, 4)), 1.0, 0.0, -0.0, -0.0, 0.01, 0)
            assert same(zt, z)  # (x + -0.0 is x)
            ref = ReferenceTracker()
            ref._x, ref._p = x, p
            assert same(d2, ref._gate(z, 0.1)), (nt, nz)


def test_a_singular_covariance_raises_as_numpy_did() -> None:
    ours, ref = Tracker(), ReferenceTracker()
    cl = Clusters(np.array([[1.0, 0.0]]), np.array([0.1]), np.zeros((1, 2)), np.zeros(1, bool))
    for tr in (ours, ref):
        tr.update(0.0, np.zeros(3), cl)
        tr._p[0, :2, :2] = -(0.05**2) * np.eye(2)  # P + R = 0
        with pytest.raises(np.linalg.LinAlgError, match="Singular matrix"):
            tr.update(0.0, np.zeros(3), cl)


# --- the checks are sharp ----------------------------------------------------------------------------


def test_a_kernel_off_by_one_ulp_is_seen(monkeypatch: pytest.MonkeyPatch) -> None:
    from omniant.perception import tracking_kernels

    if not NUMPY_AS_KERNELS:
        pytest.skip("bit-for-bit only where numpy sums like the kernels")
    assert run(3, check=False) == {}
    real = tracking_kernels.back

    def off(*a: object) -> bool:
        b = list(a)
        b[30] = float(np.nextafter(float(b[30]), np.inf))  # type: ignore[arg-type]  # the variance, one ulp up
        return bool(real(*b))

    monkeypatch.setattr(tracking_kernels, "back", off)
    assert run(3, check=False) == {"differ": 1}


def test_plain_sums_would_not_pass() -> None:
    """Without fused multiply-adds (numpy's BLAS uses them) the covariances differ in the last bits:
    the comparison above is sharp enough to tell."""
    if not NUMPY_AS_KERNELS:
        pytest.skip("bit-for-bit only where numpy sums like the kernels")
    rng = np.random.default_rng(2)
    differ = 0
    for _ in range(50):
        a, b = rng.normal(size=(4, 4)), rng.normal(size=(4, 4))
        plain = np.array(
            [[sum(float(a[i, q] * b[q, j]) for q in range(4)) for j in range(4)] for i in range(4)]
        )
        differ += not same(plain, a @ b)
    assert differ > 10


def test_integer_times_and_parameters_give_the_references_numbers() -> None:
    """Ints where floats are expected (whole seconds, whole-number parameters) are the same numbers."""
    params = TrackerParams(accel_sigma_mps2=1, lidar_sigma_m=1, gate_chi2=30, moving_speed_mps=0)  # type: ignore[arg-type]
    ours, ref = Tracker(params), ReferenceTracker(params)
    rng = np.random.default_rng(4)
    for t in range(12):
        cen = np.array([[0.5 * t, 1.0], [2.0, -0.3 * t]]) + 0.05 * rng.standard_normal((2, 2))
        cl = Clusters(cen, np.full(2, 0.1), np.zeros((2, 2)), np.zeros(2, bool))
        pose = np.array([0.1 * t, 0.0, 0.05 * t])
        assert_same_tracks(ours.update(t, pose, cl), ref.update(t, pose, cl), f"t={t}")
