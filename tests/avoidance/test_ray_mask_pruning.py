"""``mdvo_kernels.ray_mask``, which leaves out the ray tests its cone and reach bounds prove ``FALSE``,
against the kernel as it was before (every candidate against every disk,
``reference_ray_mask.ray_mask``), bit for bit: the same status (``TRUE``: certain; ``UNSURE``: the
caller runs the numpy method) and, where ``TRUE``, the same mask, on seeded random inputs built to sit
on the bounds' edges: candidates on a disk's tangents and a hair either side of them, aimed at a
disk with a reach a hair either side of its nearest point, zero, tiny and huge candidates and
coordinates, disks holding the origin, points (``R = 0``), ``lim`` above ``|c|^2``, not considered
(``+inf``), moving; horizons zero, tiny, huge; and the obstacles the controller builds
(``test_ray_mask.scenes``). The same inputs, with the kernel run on a cone or a reach ``1e-9`` too
narrow, give other results: the comparison sees a pruning that is not conservative."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

import omniant.avoidance.mdvo_kernels as mk

from .reference_ray_mask import ray_mask as reference
from .test_ray_mask import scenes

Case = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, np.ndarray, np.ndarray, float, float]

NUDGES = (0.0, 1e-13, 1e-11, 1e-10, 3e-10, 1e-9, 1e-8, 1e-7, 2e-7, 1e-6, 1e-5, 1e-3)
"""Offsets (relative) of the candidates from a disk's tangents and of their reach from its nearest
point, either side: on the exact edge, within the kernel's margins, within and beyond its slacks."""


def _rot(x: float, y: float, a: float) -> tuple[float, float]:
    c, s = math.cos(a), math.sin(a)
    return c * x - s * y, s * x + c * y


def edge_candidates(
    rng: np.random.Generator, cen: np.ndarray, lim: np.ndarray, h: float
) -> list[list[float]]:
    """For a few disks: the candidates on both tangents of the disk's cone and nudged either side of
    them (in the cosine), and candidates aimed at its centre with a reach ``|v| h`` about its nearest
    distance ``D - R`` (nudged either side)."""
    out: list[list[float]] = []
    for j in rng.choice(cen.shape[0], size=min(cen.shape[0], 4), replace=False):
        cx, cy, lj = float(cen[j, 0]), float(cen[j, 1]), float(lim[j])
        d = math.hypot(cx, cy)
        if not (math.isfinite(lj) and d > 0.0):
            continue
        ux, uy = cx / d, cy / d
        v = float(rng.choice([0.3, 0.12, rng.uniform(0.01, 2.0)]))
        kc = math.sqrt(max(lj, 0.0)) / d
        # on the tangents (and within the kernel's margin of them) the kernel is UNSURE: in some cases
        # only, so that most compare whole masks
        nudges = NUDGES if rng.random() < 0.3 else NUDGES[3:]
        for nudge in nudges:
            for sign in (1.0, -1.0):
                cos = min(max(kc + sign * nudge, -1.0), 1.0)
                a = math.acos(cos)
                for side in (1.0, -1.0):
                    x, y = _rot(ux, uy, side * a)
                    out.append([v * x, v * y])
        if 0.0 < lj <= d * d and h > 0.0:
            near = d - math.sqrt(d * d - lj)
            for nudge in nudges:
                for sign in (1.0, -1.0):
                    s = near * (1.0 + sign * nudge) / h
                    out.append([s * ux, s * uy])
    return out


def raw_cases(seed: int, n: int) -> Iterator[Case]:
    """Inputs as ``ray_mask`` takes them, built to sit on its bounds' edges (the module docstring)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        t = int(rng.integers(1, 12))
        d = rng.uniform(0.05, 2.0, t)
        a = rng.uniform(-math.pi, math.pi, t)
        cen = np.column_stack((d * np.cos(a), d * np.sin(a)))
        axis = rng.random(t) < 0.15  # on an axis: exact zeros in the products
        cen[axis, 1] = 0.0
        r = rng.uniform(0.0, 0.5, t) * (rng.random(t) > 0.15)  # some points (R = 0)
        inside = rng.random(t) < 0.1
        r[inside] = d[inside] * rng.uniform(1.0, 2.0, int(inside.sum()))  # the origin within
        lim = cen[:, 0] * cen[:, 0] + cen[:, 1] * cen[:, 1] - r * r
        lim[rng.random(t) < 0.1] = math.inf  # not considered
        above = rng.random(t) < 0.05
        lim[above] = (d[above] * d[above]) * (1.0 + rng.choice([1e-12, 1e-6, 0.1], int(above.sum())))
        scale = float(rng.choice([1.0, 1.0, 1.0, 1e-70, 1e-30, 1e30, 1e70]))  # far outside and inside SAFE_*
        cen *= scale
        lim *= scale * scale
        h = float(rng.choice([0.0, 1.0, rng.uniform(0.1, 4.0), 1e-300, 1e300, -1.0]))
        near = float(rng.choice([0.0, 0.5, rng.uniform(0.1, 4.0), 1e300]))
        dirs = int(rng.choice([72, 16, 5]))
        off = rng.uniform(-math.pi, math.pi) + np.arange(dirs) * (2.0 * math.pi / dirs)
        speeds = rng.choice([0.3, 0.12, rng.uniform(0.01, 2.0)], dirs)
        cand = [[s * math.cos(o), s * math.sin(o)] for s, o in zip(speeds, off, strict=True)]
        cand += edge_candidates(rng, cen, lim, h if h > 0.0 else near)
        cand += [[0.0, 0.0], [0.3, 0.0], [0.0, -0.2]]  # zero, and exact zeros in the products
        if rng.random() < 0.2:  # underflow (UNSURE), and beyond SAFE_MIN / SAFE_MAX
            cand += [[1e-200, 1e-200], [1e-70, 0.1], [1e100, -1e100]]
        with np.errstate(over="ignore"):  # a reach over a tiny horizon, scaled up: inf (UNSURE)
            cand_a = np.array(cand) * float(rng.choice([1.0, 1.0, 1e-70, 1e70]))
        cand_a = cand_a[rng.permutation(cand_a.shape[0])]
        k = int(rng.integers(0, t + 1))
        vel = np.zeros((0, 2))
        if rng.random() < 0.3:
            vel = rng.normal(0.0, 0.2, (t, 2)) * (rng.random((t, 1)) < 0.5)
            if rng.random() < 0.7:
                vel[k:] = 0.0  # the remembered disks are static (else: tested as static all the same)
        gate = rng.random(cand_a.shape[0]) < 0.5 if rng.random() < 0.7 else np.zeros(0, dtype=np.bool_)
        hidden = rng.random(t - k) < 0.5 if rng.random() < 0.7 else np.zeros(0, dtype=np.bool_)
        yield cand_a, cen, lim, vel, k, gate, hidden, h, near


def controller_cases(seed: int, n: int) -> Iterator[Case]:
    """The obstacles the controller builds (``test_ray_mask.scenes``), the candidates of those scenes
    and the tangent and reach edges of their disks, as ``mdvo_kernels.blocks_outside_view`` hands
    them to ``ray_mask``."""
    rng = np.random.default_rng(seed + 1000)
    for obs, cand, oov, h, hh, _ in scenes(seed, n):
        k = obs.cen.shape[0] - obs.n_remembered
        hid = obs.hidden if obs.hidden is not None and hh > 0.0 and np.any(obs.hidden) else mk._NO_MASK
        near = hh if h <= 0.0 else min(h, hh)
        vel = mk._NO_XY if obs.vel is None else obs.vel
        extra = edge_candidates(rng, obs.cen, obs.lim, h if h > 0.0 else near)
        c = np.concatenate((cand, np.array(extra).reshape(-1, 2)))
        gate = np.concatenate((oov, rng.random(len(extra)) < 0.5)) if obs.n_remembered else mk._NO_MASK
        yield c, obs.cen, obs.lim, vel, k, gate, hid, h, near


def outcome(
    case: Case, kernel: str, cone: float = mk.CONE_SLACK, inner: float = mk.INNER_SLACK,
    reach: float = mk.REACH_SLACK,
) -> tuple[int, list[bool] | None]:  # fmt: skip
    """``(status, the mask where the status is TRUE)`` of the pruned kernel (with these slacks) or of
    the reference."""
    out = np.zeros(case[0].shape[0], dtype=np.bool_)
    status = reference(*case, out) if kernel == "reference" else mk.ray_mask(*case, out, cone, inner, reach)
    return status, out.tolist() if status == mk.TRUE else None


def each_candidate(case: Case, kernel: str, **slacks: float) -> list[tuple[int, list[bool] | None]]:
    """``outcome`` of each candidate alone (its own status: ``UNSURE``, or ``TRUE`` with its mask bit),
    so that one candidate's ``UNSURE`` does not hide another's difference."""
    cand, gate = case[0], case[5]
    return [
        outcome(
            (cand[i : i + 1], *case[1:5], gate[i : i + 1] if gate.shape[0] else gate, *case[6:]),
            kernel,
            **slacks,
        )
        for i in range(cand.shape[0])
    ]


def all_cases() -> Iterator[Case]:
    yield from raw_cases(31, 500)
    yield from controller_cases(32, 300)


def test_the_pruned_ray_tests_are_the_unpruned_ones_bit_for_bit() -> None:
    n = sure = unsure = mixed = 0
    for case in all_cases():
        want = outcome(case, "reference")
        assert outcome(case, "pruned") == want
        assert each_candidate(case, "pruned") == each_candidate(case, "reference")
        n += 1
        sure += want[0] == mk.TRUE
        unsure += want[0] == mk.UNSURE
        mixed += want[1] is not None and any(want[1]) and not all(want[1])
    # both statuses, and masks that say something, were compared
    assert sure > n // 3 and unsure > n // 10 and mixed > n // 4


def test_a_cone_or_a_reach_too_narrow_by_1e_9_or_no_inner_cone_is_caught() -> None:
    # the same inputs, the kernel's cone narrowed by 1e-9 in the cosine (or its reach by 1e-9 of the
    # distance) past the exact bound, or a reach that counts on grazing rays too (no inner cone):
    # results the unpruned kernel does not give
    cone = reach = grazing = 0
    for case in all_cases():
        want = each_candidate(case, "reference")
        cone += each_candidate(case, "pruned", cone=-1e-9) != want
        reach += each_candidate(case, "pruned", reach=-1e-9) != want
        grazing += each_candidate(case, "pruned", inner=-math.inf) != want
    assert cone > 20 and reach > 20 and grazing > 20


def test_the_slacks_are_what_the_bounds_need() -> None:
    # the derivation in ray_mask's docstring: a cone slack far above the rounding and the kernel's
    # margin of s^2 > |v|^2 lim (3.1e-12), a reach slack above the horizon test's margins (2.2e-6)
    assert mk.CONE_SLACK / 2.0 > 3.1e-12 and mk.CONE_SLACK <= 1e-7
    assert (0.99 * mk.INNER_SLACK) ** 2 > 10 * 4.4e-12
    assert 2 * (2.2e-6 + 2.1e-6) < mk.REACH_SLACK <= 1e-5
    assert mk.SAFE_MIN**2 > 1e100 * mk.TINY and (2.0 * mk.SAFE_MAX**2) ** 2 < 1e300
