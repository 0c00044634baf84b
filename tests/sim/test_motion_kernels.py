"""``MotionBatch.positions_xy`` (the compiled ``sim.motion_kernels``) against each motion's own
numpy ``positions_xy``, bit for bit; its ``interp`` against ``np.interp``; a broken kernel is seen."""

from __future__ import annotations

import numpy as np
import pytest

from omniant.sim import motion_kernels
from omniant.sim.motion import Lifetime, Motion, MotionBatch, PathMotion, TrajectoryMotion


def _motions(rng: np.random.Generator) -> list[Motion]:
    out: list[Motion] = []
    for _ in range(8):
        kind = int(rng.integers(0, 4))
        if kind == 0:  # one-leg bounce (the usual mover)
            pts = rng.uniform(-3.0, 3.0, (2, 2))
            out.append(PathMotion(pts, float(rng.uniform(0.05, 1.5)), "bounce", float(rng.uniform(0.0, 4.0))))
        elif kind == 1:  # a polyline, loop or bounce
            pts = rng.uniform(-3.0, 3.0, (int(rng.integers(3, 6)), 2))
            mode = "loop" if rng.random() < 0.5 else "bounce"
            out.append(PathMotion(pts, float(rng.uniform(0.05, 1.5)), mode, float(rng.uniform(0.0, 4.0))))
        elif kind == 2:  # samples, some repeated positions (zero slopes)
            t = np.cumsum(rng.uniform(0.1, 3.0, int(rng.integers(1, 6))))
            p = rng.uniform(-3.0, 3.0, (t.shape[0], 2))
            if t.shape[0] > 2:
                p[2] = p[1]
            out.append(TrajectoryMotion(t, p))
        else:  # either, with a lifetime
            inner = PathMotion(rng.uniform(-3.0, 3.0, (2, 2)), 0.5, "loop")
            appear = float(rng.uniform(0.0, 5.0))
            out.append(Lifetime(inner, appear, appear + float(rng.uniform(0.5, 10.0))))
    return out


def _times(rng: np.random.Generator, motions: list[Motion]) -> np.ndarray:
    """Ordinary times, and every knot, start and lifetime bound exactly (where branches meet)."""
    special = [0.0, 1e-300, 60.0]
    for m in motions:
        inner = m.motion if isinstance(m, Lifetime) else m
        if isinstance(m, Lifetime):
            special += [m.appear_s, m.leave_s, np.nextafter(m.leave_s, 0.0)]
        if isinstance(inner, TrajectoryMotion):
            special += inner.times.tolist()
        else:
            special += [inner.start_time_s, inner.start_time_s + inner.length_m / inner.speed_mps]
    return np.concatenate((special, rng.uniform(-1.0, 40.0, 300)))


@pytest.mark.parametrize("seed", range(8))
def test_the_batch_gives_each_motions_own_bytes(seed: int) -> None:
    rng = np.random.default_rng(70 + seed)
    motions = _motions(rng)
    t = _times(rng, motions)
    x, y = MotionBatch(tuple(motions)).positions_xy(t)
    for k, m in enumerate(motions):
        mx, my = m.positions_xy(t.copy())
        assert x[k].tobytes() == np.asarray(mx).tobytes(), (k, m)
        assert y[k].tobytes() == np.asarray(my).tobytes(), (k, m)


def test_interp_is_numpys() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        xp = np.cumsum(rng.uniform(1e-3, 2.0, int(rng.integers(1, 9))))
        fp = rng.normal(size=xp.shape[0]) * 10.0 ** rng.integers(-3, 4)
        xs = np.concatenate((xp, rng.uniform(xp[0] - 1.0, xp[-1] + 1.0, 40)))
        want = np.interp(xs, xp, fp)
        got = np.array([motion_kernels.interp(float(v), xp, fp, 0, xp.shape[0]) for v in xs])
        assert got.tobytes() == want.tobytes()


def test_a_broken_kernel_is_seen(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(70)
    motions = _motions(rng)
    t = _times(rng, motions)
    real = motion_kernels.positions
    monkeypatch.setattr(motion_kernels, "positions", lambda times, *a: real(times + 1e-12, *a))
    x, _ = MotionBatch(tuple(motions)).positions_xy(t)
    assert any(
        x[k].tobytes() != np.asarray(m.positions_xy(t.copy())[0]).tobytes() for k, m in enumerate(motions)
    )
