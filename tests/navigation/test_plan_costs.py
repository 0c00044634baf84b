"""``planner_kernels.box_costs`` (the planning box's clearances, passable cells and costs, one
compiled pass) against its numpy twin (reference_plan.py), bit for bit, on seeded random obstacle
fields, boxes, paddings, clearances, comfort terms and stuck penalties (none, and some); and a
kernel broken by a hair fails the check."""

from __future__ import annotations

import math

import numpy as np
from tests.navigation.reference_plan import reference_box_costs

from omniant.navigation import grid_kernels, planner_kernels


def kernel_box_costs(occupied, box, pad, c, body, clearance, comfort_m, comfort_cost, penalty, fn=None):
    r0, r1, c0, c1 = box
    q0, q1, k0, k1 = pad
    d2 = grid_kernels.squared_distances(np.asarray(occupied[q0:q1, k0:k1], dtype=np.bool_))
    shape = (r1 - r0, c1 - c0)
    clear, passable, cost = np.empty(shape), np.empty(shape, dtype=np.bool_), np.empty(shape)
    pen = np.zeros((0, 0)) if penalty is None else penalty[r0:r1, c0:c1]
    (fn or planner_kernels.box_costs)(
        d2, r0 - q0, c0 - k0, c, c * math.sqrt(0.5), body, clearance, comfort_m, comfort_cost,
        comfort_cost > 0.0 and comfort_m > clearance, pen, clear, passable, cost,
    )  # fmt: skip
    return clear, passable, cost


def cases(seed: int = 0, n: int = 300):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        size = int(rng.integers(4, 60))
        occ = rng.random((size, size)) < rng.choice([0.0, 0.005, 0.05, 0.3])
        r0, c0 = (int(x) for x in rng.integers(0, size, 2))
        r1, c1 = int(rng.integers(r0 + 1, size + 1)), int(rng.integers(c0 + 1, size + 1))
        pad = int(rng.integers(0, 10))
        q0, q1, k0, k1 = max(0, r0 - pad), min(size, r1 + pad), max(0, c0 - pad), min(size, c1 + pad)
        c = float(rng.choice([0.05, 0.1, 0.037]))
        clearance = float(rng.choice([0.0, 0.05, 0.12, -0.01]))
        comfort_m = float(rng.choice([0.0, 0.3, clearance, rng.uniform(0, 1)]))
        comfort_cost = float(rng.choice([0.0, 2.0, 5.5]))
        penalty = None
        if rng.random() < 0.5:
            penalty = np.where(rng.random((size, size)) < 0.2, rng.choice([3.0, 10.0, 0.1]), 0.0)
        yield occ, (r0, r1, c0, c1), (q0, q1, k0, k1), c, 0.15, clearance, comfort_m, comfort_cost, penalty


def test_the_kernel_gives_the_numpy_clearances_and_costs() -> None:
    for occ, box, pad, c, body, clearance, comfort_m, comfort_cost, penalty in cases():
        pen = np.zeros(occ.shape) if penalty is None else penalty  # the numpy code added zeros
        want = reference_box_costs(occ, box, pad, c, body, clearance, comfort_m, comfort_cost, pen)
        got = kernel_box_costs(occ, box, pad, c, body, clearance, comfort_m, comfort_cost, penalty)
        for w, g in zip(want, got, strict=True):
            assert w.dtype == g.dtype and w.shape == g.shape
            assert np.array_equal(w, g) and np.array_equal(np.signbit(w), np.signbit(g))


def test_a_kernel_broken_by_a_hair_fails_the_check() -> None:
    """The comfort cost a millionth off: some cost differs (the cases tell such a hair)."""
    src = planner_kernels.box_costs.py_func

    def broken(d2, ro, co, cell, hd, body, clearance, comfort_m, comfort_cost, comfort, pen, clear, ok, cost):
        off = comfort_cost * 1.000001
        src(d2, ro, co, cell, hd, body, clearance, comfort_m, off, comfort, pen, clear, ok, cost)

    differs = 0
    for occ, box, pad, c, body, clearance, comfort_m, comfort_cost, penalty in cases(n=60):
        pen = np.zeros(occ.shape) if penalty is None else penalty
        want = reference_box_costs(occ, box, pad, c, body, clearance, comfort_m, comfort_cost, pen)[2]
        got = kernel_box_costs(occ, box, pad, c, body, clearance, comfort_m, comfort_cost, penalty, broken)[2]
        differs += not np.array_equal(want, got)
    assert differs > 0
