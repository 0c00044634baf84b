"""The avoidance step's compiled kernels (``mdvo_kernels``, ``memory_kernels``) against their numpy
twins, bit for bit, on seeded random scenes: ``decide``
against ``mdvo.decide``; the three-valued field-of-view and ray tests against ``mdvo._seen``,
``memory.wholly_in_view`` and ``mdvo._ray_test`` (wherever a kernel is sure; ``UNSURE``, which sends
the step to the numpy code, only on exact edges);
the memory and the coverage rule against ``reference_avoidance``'s copies of the numpy code; the
controller, step after step, against ``RefController``; and a whole simulated trial.

Each random comparison also counts the steps the numpy fallback decided (a kernel that could not
certify a test): they must be rare, so that the kernels themselves are what is compared; scenes on
an exact edge of a field of view show the fallback at work.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Callable, Generator, Iterator
from typing import Any

import numpy as np
import pytest

import omniant.avoidance.mdvo_kernels as mk
import omniant.avoidance.memory_kernels as memk
from omniant.avoidance.controller import AvoidanceController, Decision, _consts
from omniant.avoidance.mdvo import _ray_test, _seen, candidate_offsets, decide
from omniant.avoidance.memory import Coverage, ObstacleMemory, view_table, wholly_in_view
from omniant.avoidance.params import AvoidanceParams
from omniant.core.sensors import SensorFov
from omniant.core.types import Clusters

from .reference_avoidance import RefController, RefCoverage, RefObstacleMemory, ref_wholly_in_view

BODY = 0.15
LIDAR = [0.08, 0.0, 0.0, math.radians(120.0), 1.0]
RADAR = [0.1, 0.0, 0.0, math.radians(60.0), 4.0]
EVERYWHERE = [0.0, 0.0, 0.0, math.pi, 100.0]


# --- random scenes ------------------------------------------------------------------------------------


def random_rows(rng: np.random.Generator) -> list[list[float]]:
    """One or two fields of view: the LIDAR's, the RADAR's, all round, or anything."""
    out = []
    for _ in range(int(rng.integers(1, 3))):
        kind = int(rng.integers(4))
        if kind == 0:
            out.append(list(LIDAR))
        elif kind == 1:
            out.append(list(RADAR))
        elif kind == 2:
            out.append(list(EVERYWHERE))
        else:
            out.append([
                float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.1, 0.1)),
                float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(0.2, math.pi)),
                float(rng.uniform(0.5, 5.0)),
            ])  # fmt: skip
    return out


def random_params(rng: np.random.Generator) -> AvoidanceParams:
    return AvoidanceParams(
        cruise_speed_mps=float(rng.choice([0.2, rng.uniform(0.05, 0.5)])),
        n_candidates=int(rng.choice([72, 72, 36, 16, 7])),
        warning_zone_m=float(rng.uniform(0.3, 1.0)),
        safety_factor=float(rng.choice([1.0, rng.uniform(1.0, 1.5)])),
        safety_margin_m=float(rng.uniform(0.0, 0.15)),
        time_horizon_s=float(rng.choice([0.0, 0.0, rng.uniform(0.3, 5.0)])),
        path_weight=float(rng.choice([0.25, 0.0, rng.uniform(0.0, 0.9)])),
        reverse_min_steps=int(rng.integers(1, 8)),
        coverage_distance_m=float(rng.choice([0.5, 0.0, rng.uniform(0.2, 1.0)])),
        seen_free_s=float(rng.choice([0.5, 0.0, rng.uniform(0.1, 2.0)])),
        flank_angle_deg=float(rng.choice([0.0, 45.0, rng.uniform(0.0, 90.0)])),
        memory_s=float(rng.choice([20.0, 0.0, rng.uniform(0.2, 5.0)])),
        unreachable_after_s=float(rng.choice([3.0, 0.0, rng.uniform(0.2, 2.0)])),
    )


def random_clusters(rng: np.random.Generator, k: int, moving: float = 0.0, reach: float = 1.2) -> Clusters:
    """``k`` disks around the robot (some moving, with probability ``moving`` each)."""
    d = rng.uniform(0.0, reach, k)
    a = rng.uniform(-math.pi, math.pi, k)
    cen = np.stack((d * np.cos(a), d * np.sin(a)), axis=1)
    rad = rng.uniform(0.0, 0.12, k) * (rng.random(k) > 0.1)
    has = rng.random(k) < moving
    vel = np.where(has[:, None], rng.normal(0.0, 0.2, (k, 2)), 0.0)
    return Clusters(cen, rad, vel, has)


def bits(a: Any) -> Any:
    """A value as its exact bits (arrays by dtype, shape and bytes; floats by their IEEE double)."""
    if isinstance(a, np.ndarray):
        return (a.dtype.str, a.shape, a.tobytes())
    if isinstance(a, float):
        return ("float", struct.pack("<d", a))
    return (type(a).__name__, a)


def decision_bits(d: Decision) -> tuple[Any, ...]:
    return tuple((f.name, bits(getattr(d, f.name))) for f in dataclasses.fields(d))


@pytest.fixture
def fallbacks(monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """Counts of the numpy fallbacks taken: ``decide``, ``recall`` and ``seen`` (coverage)."""
    count = {"decide": 0, "recall": 0, "seen": 0}

    def counting(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def wrapped(*args: Any, **kwargs: Any) -> Any:
            count[name] += 1
            return fn(*args, **kwargs)

        return wrapped

    monkeypatch.setattr(mk, "decide_numpy", counting("decide", mk.decide_numpy))
    monkeypatch.setattr(ObstacleMemory, "_recall_numpy", counting("recall", ObstacleMemory._recall_numpy))
    monkeypatch.setattr(Coverage, "_seen_recently", counting("seen", Coverage._seen_recently))
    return count


# --- decide -------------------------------------------------------------------------------------------


def decide_cases(seed: int, n: int) -> Iterator[tuple[Any, ...]]:
    rng = np.random.default_rng(seed)
    for _ in range(n):
        p = random_params(rng)
        rows = random_rows(rng) if rng.random() > 0.05 else []
        cl = random_clusters(rng, int(rng.integers(0, 60)), moving=float(rng.choice([0.0, 0.3])))
        rem = None
        if rng.random() < 0.6:
            r = random_clusters(rng, int(rng.integers(0, 40)), reach=1.5)
            rem = (r.centroid, r.radius)
        c = p.n_candidates
        blind = (rng.random(c) < rng.uniform(0.0, 0.6)) if rng.random() < 0.5 else None
        oov = (rng.random(c) < rng.uniform(0.0, 0.6)) if rng.random() < 0.5 else None
        a = rng.uniform(-math.pi, math.pi)
        s = float(rng.choice([p.cruise_speed_mps, rng.uniform(0.01, 0.4)]))
        px, py = s * math.cos(a), s * math.sin(a)
        if rng.random() < 0.1:
            px, py = s, 0.0  # along the axis: exact zeros in the products
        current = (0.0, 0.0) if rng.random() < 0.3 else tuple(rng.normal(0.0, 0.15, 2).tolist())
        goal = None if rng.random() < 0.3 else tuple(rng.uniform(-1.0, 1.0, 2).tolist())
        yield p, rows, cl, rem, blind, oov, px, py, current, goal


def test_decide_gives_the_numpy_decide_on_random_scenes(fallbacks: dict[str, int]) -> None:
    n = 1500
    avoided = looked = unsafe = 0
    for p, rows, cl, rem, blind, oov, px, py, current, goal in decide_cases(11, n):
        off = candidate_offsets(p.n_candidates)
        tables = np.stack((off, np.abs(off), np.cos(off), np.sin(off)))
        ch = decide(
            px, py, current, cl, BODY, rows, off, np.abs(off), np.cos(off), np.sin(off), p, rem, blind, oov
        )
        got = mk.decide_step(
            px, py, current, cl, BODY, rows, view_table(rows), tables, p, _consts(p, BODY), rem, blind, oov,
            goal,
        )  # fmt: skip
        assert got.index == ch.index and got.look_index == ch.look_index
        assert bits(got.velocity) == bits(ch.velocity)
        assert got.n_considered == ch.n_considered and got.n_remembered == ch.n_remembered
        assert got.n_blind == ch.n_blind
        assert bits(got.candidates) == bits(ch.candidates)
        assert got.blind is ch.blind
        assert got.has_obstacles == (ch.obstacles is not None)
        want_unsafe = goal is not None and ch.obstacles is not None and ch.obstacles.contains(np.array(goal))
        assert got.unsafe == want_unsafe
        if ch.obstacles is not None:  # the lazily built obstacles are decide's
            obs = got.obstacles
            assert obs is not None
            assert bits(obs.cen) == bits(ch.obstacles.cen) and bits(obs.lim) == bits(ch.obstacles.lim)
        avoided += ch.index > 0
        looked += ch.look_index >= 0
        unsafe += want_unsafe
    assert avoided > n // 5 and looked > 5 and unsafe > 50  # the scenes decide something
    assert fallbacks["decide"] <= n // 100


def test_decide_falls_back_to_numpy_on_an_exact_edge_and_agrees(fallbacks: dict[str, int]) -> None:
    # a cluster centred on the edge of a +-90° view (atan2 = pi/2 exactly): only the angles decide it
    rows = [[0.0, 0.0, 0.0, math.pi / 2.0, 2.0]]
    cl = Clusters(np.array([[0.0, 0.5]]), np.array([0.0]), np.zeros((1, 2)), np.zeros(1, dtype=bool))
    p = AvoidanceParams()
    off = candidate_offsets(p.n_candidates)
    tables = np.stack((off, np.abs(off), np.cos(off), np.sin(off)))
    got = mk.decide_step(
        0.0, 0.2, (0.0, 0.0), cl, BODY, rows, view_table(rows), tables, p, _consts(p, BODY), None, None,
        None, (0.0, 0.5),
    )  # fmt: skip
    ch = decide(0.0, 0.2, (0.0, 0.0), cl, BODY, rows, off, np.abs(off), np.cos(off), np.sin(off), p)
    assert fallbacks["decide"] == 1
    assert got.index == ch.index > 0 and bits(got.velocity) == bits(ch.velocity) and got.n_considered == 1
    assert got.unsafe


# --- the three-valued tests ---------------------------------------------------------------------------


def test_the_field_of_view_tests_agree_with_numpy_wherever_they_are_sure() -> None:
    rng = np.random.default_rng(5)
    unsure = total = 0
    for _ in range(300):
        rows = random_rows(rng)
        tab = view_table(rows)
        k = 200
        d = rng.uniform(0.0, 3.0, k)
        a = rng.uniform(-math.pi, math.pi, k)
        x, y, r = d * np.cos(a), d * np.sin(a), rng.uniform(0.0, 0.5, k) * (rng.random(k) > 0.2)
        seen, wholly = _seen(x, y, r, rows), wholly_in_view(np.stack((x, y), axis=1), r, rows)
        assert (wholly == ref_wholly_in_view(np.stack((x, y), axis=1), r, rows)).all()
        for i in range(k):
            for fn, want in ((mk.seen_one, seen[i]), (memk.wholly_one, wholly[i])):
                t = fn(float(x[i]), float(y[i]), float(r[i]), tab)
                total += 1
                if t == mk.UNSURE:
                    unsure += 1
                else:
                    assert t == int(want), (fn, x[i], y[i], r[i], rows)
    assert unsure <= total // 10000


def test_the_two_kernel_modules_share_their_constants() -> None:
    # each module is self-contained for numba's cache (a kernel's cache follows its own file only)
    for name in ("TRUE", "FALSE", "UNSURE", "ANGLE_TOL", "COS_TOL", "TWO_PI"):
        assert getattr(memk, name) == getattr(mk, name), name


def test_the_field_of_view_tests_are_unsure_only_on_the_edge() -> None:
    rows = [[0.0, 0.0, 0.0, math.pi / 2.0, 2.0]]
    tab = view_table(rows)
    assert mk.seen_one(0.0, 0.5, 0.0, tab) == mk.UNSURE  # bearing pi/2 = the half angle exactly
    assert mk.seen_one(1e-6, 0.5, 0.0, tab) == mk.TRUE
    assert mk.seen_one(-1e-6, 0.5, 0.0, tab) == mk.FALSE
    assert mk.seen_one(-0.5, 0.0, 0.0, tab) == mk.FALSE
    assert mk.seen_one(0.0, 0.0, 0.0, tab) == mk.TRUE  # at the sensor
    assert mk.seen_one(0.0, 3.0, 0.0, tab) == mk.FALSE  # out of range
    assert mk.seen_one(float("nan"), 0.5, 0.0, tab) == mk.UNSURE


def test_the_ray_test_agrees_with_numpy_wherever_it_is_sure() -> None:
    rng = np.random.default_rng(8)
    unsure = total = hits = 0
    for _ in range(400):
        c = int(rng.choice([72, 16]))
        k = int(rng.integers(1, 40))
        a = rng.uniform(-math.pi, math.pi)
        off = candidate_offsets(c)
        speed = float(rng.uniform(0.05, 0.5))
        cand = np.stack((speed * np.cos(a + off), speed * np.sin(a + off)), axis=1)
        cl = random_clusters(rng, k, moving=float(rng.choice([0.0, 0.5])))
        radius = cl.radius + BODY + rng.uniform(0.0, 0.15)
        lim = (cl.centroid**2).sum(axis=1) - radius * radius
        h = float(rng.choice([0.0, rng.uniform(0.2, 5.0)]))
        moving = bool(np.count_nonzero(cl.velocity))
        want = _ray_test(cand, cl.centroid, lim, cl.velocity if moving else None, h)
        for i in range(c):
            vx, vy = float(cand[i, 0]), float(cand[i, 1])
            vv = vx * vx + vy * vy
            if moving:
                t = mk.moving_any(vx, vy, vv, cl.centroid[:, 0].copy(), cl.centroid[:, 1].copy(), lim,
                                   cl.velocity[:, 0].copy(), cl.velocity[:, 1].copy(), k, h)  # fmt: skip
            else:
                t = mk.static_any(vx, vy, vv, cl.centroid[:, 0].copy(), cl.centroid[:, 1].copy(), lim, k, h)
            total += 1
            if t == mk.UNSURE:
                unsure += 1
            else:
                assert t == int(want[i])
                hits += t
    assert hits > total // 5 and unsure <= total // 10000


def test_the_ray_test_is_unsure_on_a_tangent_and_exact_with_zero_products() -> None:
    # a disk of radius 0.6 at (0.6, 0.6) touches the axes: the candidate along +y only grazes it
    # (numpy: s^2 == |v|^2 lim, not blocked; BLAS may round either way), the one towards its centre
    # enters it; products with exact zeros are exact
    cx, cy, lim = np.array([0.6]), np.array([0.6]), np.array([0.6 * 0.6 + 0.6 * 0.6 - 0.36])
    grazing = mk.static_any(0.0, 0.2, 0.04, cx, cy, lim, 1, 0.0)
    assert grazing in (mk.UNSURE, mk.FALSE)
    assert mk.static_any(0.1, 0.1, 0.02, cx, cy, lim, 1, 0.0) == mk.TRUE
    across = mk.static_any(0.0, 0.2, 0.04, np.array([0.7]), np.array([0.0]), np.array([0.3]), 1, 0.0)
    assert across == mk.FALSE


def test_contains_agrees_with_numpy_wherever_it_is_sure() -> None:
    rng = np.random.default_rng(2)
    unsure = 0
    for _ in range(3000):
        c = rng.uniform(-1.0, 1.0, 2)
        radius = float(rng.uniform(0.1, 0.6))
        lim = float(c @ c) - radius * radius
        g = rng.uniform(-1.5, 1.5, 2)
        want = bool((c @ np.array([-2.0 * g[0], -2.0 * g[1]])) + lim + (g[0] * g[0] + g[1] * g[1]) < 0.0)
        t = mk.contains_one(float(g[0]), float(g[1]), float(c[0]), float(c[1]), lim)
        if t == mk.UNSURE:
            unsure += 1
        else:
            assert t == int(want)
    assert unsure <= 3


# --- the memory and the coverage rule -----------------------------------------------------------------


def world_run(seed: int, n_steps: int) -> Iterator[tuple[tuple[float, float, float], Clusters]]:
    """A robot wandering among fixed disks: each step its pose and the disks within 1.5 m, robot
    frame, with a little noise (so that what it saw before comes back slightly moved)."""
    rng = np.random.default_rng(seed)
    world = rng.uniform(-2.0, 2.0, (40, 2))
    radii = rng.uniform(0.0, 0.1, 40)
    x = y = 0.0
    th = float(rng.uniform(-math.pi, math.pi))
    for _ in range(n_steps):
        x += float(rng.normal(0.0, 0.05))
        y += float(rng.normal(0.0, 0.05))
        th += float(rng.choice([0.0, rng.normal(0.0, 0.3)]))
        c, s = math.cos(th), math.sin(th)
        dx, dy = world[:, 0] - x, world[:, 1] - y
        rel = np.stack((c * dx + s * dy, -s * dx + c * dy), axis=1) + rng.normal(0.0, 0.004, (40, 2))
        near = np.hypot(rel[:, 0], rel[:, 1]) < 1.5
        k = int(near.sum())
        yield (x, y, th), Clusters(rel[near], radii[near], np.zeros((k, 2)), np.zeros(k, dtype=bool))


def test_the_memory_gives_the_numpy_memory_step_by_step(fallbacks: dict[str, int]) -> None:
    steps = changed = 0
    for seed in range(12):
        rng = np.random.default_rng(100 + seed)
        rows = random_rows(rng) if seed % 6 else []
        horizon, zone = int(rng.integers(0, 30)), float(rng.uniform(0.3, 1.0))
        capacity = int(rng.choice([512, 3, 12]))
        mem = ObstacleMemory(rows, horizon, zone, capacity)
        ref = RefObstacleMemory(rows, horizon, zone, capacity)
        for pose, cl in world_run(seed, 150):
            pose_arr = np.array(pose)
            before = len(ref)
            got, want = mem.recall(pose_arr if seed % 2 else pose), ref.recall(pose_arr)
            assert bits(got[0]) == bits(want[0]) and bits(got[1]) == bits(want[1])
            mem.store(pose, cl)
            ref.store(pose_arr, cl)
            for name in ("_xy", "_r", "_born", "_last_xy", "_last_r", "_step"):
                assert bits(getattr(mem, name)) == bits(getattr(ref, name)), name
            steps += 1
            changed += len(ref) != before
    assert changed > steps // 10
    assert fallbacks["recall"] <= steps // 200


def test_the_coverage_rule_gives_the_numpy_masks_step_by_step(fallbacks: dict[str, int]) -> None:
    steps = cleared = 0
    for seed in range(10):
        rng = np.random.default_rng(200 + seed)
        rows = random_rows(rng)
        c, dist = int(rng.choice([72, 36, 16])), float(rng.uniform(0.2, 1.0))
        hist, max_poses = int(rng.choice([5, 0, 1, 3, 41])), int(rng.choice([40, 2, 1]))
        cov = Coverage(rows, dist, c, history_steps=hist, max_poses=max_poses)
        ref = RefCoverage(rows, dist, c, history_steps=hist, max_poses=max_poses)
        for pose, _ in world_run(seed, 120):
            pose_arr = np.array(pose)
            cov.record(pose)
            ref.record(pose_arr)
            assert bits(cov._poses) == bits(ref._poses)
            a = rng.uniform(-math.pi, math.pi)
            px, py = (math.cos(a), math.sin(a)) if rng.random() > 0.1 else (-1.0, 0.0)
            now, recently = cov.blind_now_and_recently(px, py, pose)
            want_now, want = ref.blind(px, py), ref.blind(px, py, pose_arr)
            assert bits(now) == bits(want_now) and bits(recently) == bits(want)
            assert bits(cov.blind(px, py, pose_arr)) == bits(want)
            assert bits(cov.blind(px, py)) == bits(want_now)
            steps += 1
            cleared += int(np.count_nonzero(want_now & ~want))
    assert cleared > steps // 4
    assert fallbacks["seen"] <= steps // 100


def test_the_coverage_rule_falls_back_to_numpy_on_an_exact_edge(fallbacks: dict[str, int]) -> None:
    # a +-90° view: from the same pose, the candidate at +90° has its points exactly on the edge
    rows = [[0.0, 0.0, 0.0, math.pi / 2.0, 2.0]]
    cov, ref = Coverage(rows, 0.5, 4, history_steps=2), RefCoverage(rows, 0.5, 4, history_steps=2)
    for c in (cov, ref):
        c.record(np.zeros(3))
    now, recently = cov.blind_now_and_recently(1.0, 0.0, (0.0, 0.0, 0.0))
    assert bits(recently) == bits(ref.blind(1.0, 0.0, np.zeros(3))) and bits(now) == bits(ref.blind(1.0, 0.0))
    assert fallbacks["seen"] == 1


# --- the controller -----------------------------------------------------------------------------------


def controller_run(
    seed: int, n_steps: int, moving: bool, n_disks: int
) -> Generator[tuple[Any, ...], Any, None]:
    """Steps of a robot driven by what its controller commands through ``n_disks`` disks (some
    moving): ``(preferred, clusters, pose, goal, may_look, margin_m)``; ``send`` the commanded
    velocity back."""
    rng = np.random.default_rng(seed)
    world = rng.uniform(-2.5, 2.5, (n_disks, 2))
    radii = rng.uniform(0.0, 0.1, n_disks)
    movers = rng.random((n_disks, 1)) < (0.3 if moving else 0.0)
    vel = np.where(movers, rng.normal(0.0, 0.1, (n_disks, 2)), 0.0)
    pose = np.array([0.0, 0.0, float(rng.uniform(-math.pi, math.pi))])
    goal = rng.uniform(-2.0, 2.0, 2)
    may_look = bool(rng.random() < 0.5)
    for i in range(n_steps):
        if rng.random() < 0.03:
            goal = rng.uniform(-2.0, 2.0, 2)
        world = world + vel * 0.1
        c, s = math.cos(pose[2]), math.sin(pose[2])
        d = goal - pose[:2]
        pref = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        n = float(np.hypot(*pref))
        pref = np.zeros(2) if n < 0.05 or rng.random() < 0.02 else pref / n * 0.2
        dx, dy = world[:, 0] - pose[0], world[:, 1] - pose[1]
        rel = np.stack((c * dx + s * dy, -s * dx + c * dy), axis=1)
        rv = np.stack((c * vel[:, 0] + s * vel[:, 1], -s * vel[:, 0] + c * vel[:, 1]), axis=1)
        near = np.hypot(rel[:, 0], rel[:, 1]) < 1.5
        k = int(near.sum())
        has = (np.abs(rv[near]).sum(axis=1) > 0.0) & (rng.random(k) < 0.7)
        cl = Clusters(rel[near], radii[near], np.where(has[:, None], rv[near], 0.0), has)
        margin = None if rng.random() < 0.8 else float(rng.uniform(0.0, 0.12))
        with_pose = i % 50 != 49
        v = yield pref, cl, pose.copy() if with_pose else None, goal.copy(), may_look, margin
        pose = pose + np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], rng.normal(0.0, 0.02)]) * 0.1


@pytest.mark.parametrize("case", range(12))
def test_the_controller_decides_as_the_numpy_controller_step_by_step(
    case: int, fallbacks: dict[str, int]
) -> None:
    rng = np.random.default_rng(300 + case)
    params = AvoidanceParams() if case < 2 else random_params(rng)
    fovs = [SensorFov(*LIDAR)] if case % 2 == 0 else [SensorFov(*LIDAR), SensorFov(*RADAR)]
    if case == 7:
        fovs = []
    only = case in (3, 8)  # covered directions only (avoidance.covered_only)
    new = AvoidanceController(params, BODY, fovs, covered_only=only)
    ref = RefController(params, BODY, fovs, covered_only=only)
    run = controller_run(300 + case, 400, moving=case % 3 == 1, n_disks=45 if case < 6 else 160)
    args = next(run)
    modes: set[str] = set()
    for _ in range(400):
        pref, cl, pose, goal, may_look, margin = args
        got = new.step(pref, cl, pose, goal, may_look=may_look, margin_m=margin)
        want = ref.step(pref, cl, pose, goal, may_look=may_look, margin_m=margin)
        assert decision_bits(got) == decision_bits(want)
        assert new.reverse_count == ref.reverse_count and new.reversing == ref.reversing
        assert bits(new.heading) == bits(ref.heading)
        modes.add(got.mode)
        try:
            args = run.send(got.velocity)
        except StopIteration:
            break
    assert len(modes) >= 2
    assert sum(fallbacks.values()) <= 8


def test_a_simulated_trial_is_the_numpy_controllers_trial(monkeypatch: pytest.MonkeyPatch) -> None:
    from omniant.control import pipeline
    from omniant.sim.course import load_course
    from omniant.trials.config import resolve_config
    from omniant.trials.runner import simulate

    class Ref(RefController):  # the frozen numpy controller knows no movers: the time-aware part is off
        def step(self, *args: Any, movers: Clusters | None = None, **kw: Any) -> Decision:
            assert movers is None
            return super().step(*args, **kw)

    course = load_course("course1")
    overrides = {"navigation": {"planner": "omniant"}, "avoidance": {"ttc_warning_s": 0.0}}
    config = resolve_config(course, "ideal", overrides)
    got = simulate(course, config, moving=True, seed=3, sensors="fusion")
    monkeypatch.setattr(pipeline, "AvoidanceController", Ref)
    want = simulate(course, config, moving=True, seed=3, sensors="fusion")
    for f in dataclasses.fields(got):
        if f.name != "cycle_time_s":
            assert bits(getattr(got, f.name)) == bits(getattr(want, f.name)), f.name
    assert len(set(got.mode)) >= 2
