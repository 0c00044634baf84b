"""Standard VO (translated collision cones, half-plane test) against MDVO's ray test."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from omniant.avoidance.mdvo import candidate_velocities, infeasible_candidates, widened_radius
from omniant.avoidance.params import AvoidanceParams
from omniant.avoidance.vo import standard_vo_infeasible, velocity_obstacles, vo_contains, vo_membership

BODY = 0.15
P = AvoidanceParams()


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def test_cone_boundaries_are_tangent_to_the_widened_disk_and_the_apex_is_the_obstacle_velocity() -> None:
    c = np.array([[0.6, 0.2], [-0.3, 0.9]])
    r = np.array([0.05, 0.1])
    v = np.array([[0.1, -0.2], [0.0, 0.0]])
    apex, left, right = velocity_obstacles(c, r, v, BODY, P)
    R = widened_radius(r, BODY, P)
    np.testing.assert_array_equal(apex, v)
    np.testing.assert_allclose(np.hypot(*left.T), 1.0)
    np.testing.assert_allclose(np.hypot(*right.T), 1.0)
    # distance from the centroid to each boundary line through the origin equals R (tangency)
    np.testing.assert_allclose(np.abs(cross(left, c)), R, atol=1e-12)
    np.testing.assert_allclose(np.abs(cross(right, c)), R, atol=1e-12)
    # left is counter-clockwise of the centre direction, right clockwise
    assert np.all(cross(c, left) > 0) and np.all(cross(c, right) < 0)


def test_membership_of_simple_points() -> None:
    apex, left, right = velocity_obstacles(np.array([[1.0, 0.0]]), np.array([0.0]), np.zeros((1, 2)), BODY, P)
    # R = 0.25 at distance 1: half angle asin(0.25) = 14.5 deg
    pts = np.array([[0.2, 0.0], [0.2, 0.04], [0.2, 0.06], [-0.2, 0.0], [0.0, 0.0], [0.2, -0.04]])
    assert vo_membership(pts, apex, left, right)[:, 0].tolist() == [True, True, False, False, False, True]
    assert vo_contains(pts, apex, left, right).tolist() == [True, True, False, False, False, True]


def scene(seed: int, inside_allowed: bool):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 7))
    rad = rng.uniform(0.0, 0.2, size=k)
    R = widened_radius(rad, BODY, P)
    ang = rng.uniform(-math.pi, math.pi, size=k)
    lo = 0.0 if inside_allowed else 1.0
    dist = R * rng.uniform(lo + 1e-3, 4.0, size=k) if not inside_allowed else rng.uniform(0.0, 1.5, size=k)
    cen = np.stack([dist * np.cos(ang), dist * np.sin(ang)], axis=1)
    vel = rng.uniform(-0.3, 0.3, size=(k, 2)) * (rng.uniform(size=(k, 1)) < 0.6)
    cand = candidate_velocities(rng.uniform(-1, 1, size=2) + 1e-3, 72, 0.2)
    return cand, cen, rad, vel


def near_boundary(cand, cen, rad, vel) -> np.ndarray:
    apex, left, right = velocity_obstacles(cen, rad, vel, BODY, P)
    w = cand[:, None, :] - apex[None, :, :]
    m = np.minimum(np.abs(cross(right[None], w)), np.abs(cross(w, left[None])))
    m = np.minimum(m, np.abs((w * cen[None]).sum(axis=2)))  # the inside rule's half-plane boundary
    return (m < 1e-9).any(axis=1)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_standard_vo_and_mdvo_flag_the_same_candidates(seed: int) -> None:
    cand, cen, rad, vel = scene(seed, inside_allowed=False)
    a = standard_vo_infeasible(cand, cen, rad, vel, BODY, P)
    b = infeasible_candidates(cand, cen, rad, vel, BODY, P)
    ok = ~near_boundary(cand, cen, rad, vel)
    np.testing.assert_array_equal(a[ok], b[ok])


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_they_also_agree_when_the_robot_is_inside_a_widened_disk(seed: int) -> None:
    cand, cen, rad, vel = scene(seed, inside_allowed=True)
    a = standard_vo_infeasible(cand, cen, rad, vel, BODY, P)
    b = infeasible_candidates(cand, cen, rad, vel, BODY, P)
    ok = ~near_boundary(cand, cen, rad, vel)
    np.testing.assert_array_equal(a[ok], b[ok])


def test_centroid_at_the_robot_centre_gives_an_empty_vo() -> None:
    cand = candidate_velocities(np.array([1.0, 0.0]), 8, 0.2)
    assert not standard_vo_infeasible(
        cand, np.zeros((1, 2)), np.array([0.1]), np.zeros((1, 2)), BODY, P
    ).any()
    assert not infeasible_candidates(cand, np.zeros((1, 2)), np.array([0.1]), np.zeros((1, 2)), BODY, P).any()


def test_at_the_robot_centre_both_boundaries_are_the_same_unit_vector() -> None:
    with np.errstate(all="raise"):  # and without a 0 / 0 on the way
        apex, left, right = velocity_obstacles(
            np.zeros((1, 2)), np.array([0.1]), np.array([[0.1, -0.2]]), BODY, P
        )
    np.testing.assert_array_equal(left, [[1.0, 0.0]])
    np.testing.assert_array_equal(right, left)  # coincident: no direction leads in
    np.testing.assert_array_equal(apex, [[0.1, -0.2]])


def test_a_velocity_exactly_on_a_boundary_is_outside_the_open_cone() -> None:
    apex, left, right = velocity_obstacles(
        np.array([[1.0, 0.3]]), np.array([0.05]), np.zeros((1, 2)), BODY, P
    )
    # twice a boundary direction (a power of two: every product exact): the cross product is exactly 0
    on_edges = np.concatenate([2.0 * right, 2.0 * left])
    assert vo_membership(on_edges, apex, left, right)[:, 0].tolist() == [False, False]
    inside = 2.0 * (left + right)  # between the two: strictly inside
    assert vo_membership(inside, apex, left, right)[:, 0].tolist() == [True]
