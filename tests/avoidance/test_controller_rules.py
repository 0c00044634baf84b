"""AvoidanceController, rule by rule: what each mode commands and reports, the reverse manoeuvre's
checks, the evade fallback, turning to look, the obstacle memory and "seen recently" through the
controller, and goals given up as unreachable (docs/avoidance.md, "The controller", "Blind
directions").

Every step goes through ``step``, which also checks what holds for every ``Decision``: a ``(2,)``
velocity, plain ``bool`` flags, a zero deviation for a zero velocity, ``look_rad`` 0 outside
``"look"``, and the controller's current motion (``heading``) equal to the velocity it commanded
in the modes that move by MDVO's choice, zero when it stands to look or gave up.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniant.avoidance.controller import PROGRESS_M, AvoidanceController, Decision
from omniant.avoidance.mdvo import _obstacles, fov_table
from omniant.avoidance.params import AvoidanceParams
from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorFov
from omniant.core.types import Clusters, FloatArray

BODY = 0.15
LIDAR = SensorFov(0.08, 0.0, 0.0, math.radians(120.0), 1.0)  # covers +-100° of the heading at 0.5 m
EVERYWHERE = SensorFov(0.0, 0.0, 0.0, math.pi, 100.0)
# a rear bumper sensor: it sees what is within 0.35 m behind, but no direction is covered by it (the
# coverage rule asks for the point 0.5 m along a direction to be in view)
BUMPER = SensorFov(-0.1, 0.0, math.pi, math.radians(90.0), 0.35)
THESIS = AvoidanceParams(coverage_distance_m=0.0, memory_s=0.0, unreachable_after_s=0.0)
MODES = {"clear", "avoid", "look", "reverse", "evade", "stopped"}


def cl(c: list[list[float]], r: list[float]) -> Clusters:
    k = len(r)
    return Clusters(
        np.asarray(c, dtype=float).reshape(k, 2), np.asarray(r, dtype=float), np.zeros((k, 2)),
        np.zeros(k, dtype=bool),
    )


def ring(d: float, degs: list[float] | range, r: float = 0.05) -> Clusters:
    return cl([[d * math.cos(math.radians(a)), d * math.sin(math.radians(a))] for a in degs], [r] * len(degs))


def join(*scenes: Clusters) -> Clusters:
    return Clusters(
        np.concatenate([s.centroid for s in scenes]), np.concatenate([s.radius for s in scenes]),
        np.concatenate([s.velocity for s in scenes]), np.concatenate([s.has_velocity for s in scenes]),
    )


def unit(deg: float, speed: float = 0.2) -> FloatArray:
    return np.array([speed * math.cos(math.radians(deg)), speed * math.sin(math.radians(deg))])


def deg(v: FloatArray) -> float:
    return math.degrees(math.atan2(float(v[1]), float(v[0])))


def signed(from_deg: float, to_deg: float) -> float:
    """The signed angle (rad, counter-clockwise positive) from one direction to another (degrees)."""
    return math.radians((to_deg - from_deg + 180.0) % 360.0 - 180.0)


def make(params: AvoidanceParams, fovs: list[SensorFov], period_s: float = 0.1) -> AvoidanceController:
    ctl = AvoidanceController(params, BODY, fovs, period_s=period_s)
    assert ctl.reversing is False and ctl.reverse_count == 0
    np.testing.assert_array_equal(ctl.heading, [0.0, 0.0])
    return ctl


def step(
    ctl: AvoidanceController,
    pref: FloatArray,
    scene: Clusters | None = None,
    pose: FloatArray | None = None,
    goal: FloatArray | None = None,
    *,
    may_look: bool = False,
) -> Decision:
    """``ctl.step`` and the invariants of every decision."""
    before = ctl.heading
    d = ctl.step(pref, Clusters() if scene is None else scene, pose, goal, may_look=may_look)
    assert d.mode in MODES
    assert isinstance(d.velocity, np.ndarray) and d.velocity.shape == (2,) and d.velocity.dtype == np.float64
    for flag in (d.feasible, d.goal_unsafe, d.goal_unreachable):
        assert type(flag) is bool
    for count in (d.n_considered, d.n_remembered, d.n_blind):
        assert type(count) is int and count >= 0
    assert type(d.deviation_rad) is float and type(d.look_rad) is float
    moving = bool(np.any(d.velocity != 0.0))
    if not moving:
        assert d.deviation_rad == 0.0
    if d.mode != "look":
        assert d.look_rad == 0.0
    if goal is None:
        assert not d.goal_unsafe and not d.goal_unreachable
    if d.mode in ("stopped",):
        assert not moving
    if d.mode in ("clear", "avoid"):
        assert d.feasible and moving
    assert type(ctl.reversing) is bool and ctl.reversing == (d.mode == "reverse")
    heading = ctl.heading
    assert heading.shape == (2,)
    if d.mode in ("clear", "avoid", "evade") or (d.mode == "look" and moving):
        np.testing.assert_array_equal(heading, d.velocity)
    elif d.mode == "look" or d.goal_unreachable or not np.any(pref):
        np.testing.assert_array_equal(heading, [0.0, 0.0])
    elif d.mode == "reverse":
        np.testing.assert_array_equal(heading, before)  # the axis of the manoeuvre is kept
    return d


# --- construction -------------------------------------------------------------------------------------


@pytest.mark.parametrize("radius", [0.0, -0.1, math.inf, math.nan])
def test_a_bad_robot_radius_is_a_one_line_error(radius: float) -> None:
    with pytest.raises(ConfigError) as err:
        AvoidanceController(AvoidanceParams(), radius, [LIDAR])
    assert str(err.value) == f"AvoidanceController.robot_radius_m: must be a positive number, got {radius!r}"


@pytest.mark.parametrize("period", [0.0, -0.1, math.inf, math.nan])
def test_a_bad_period_is_a_one_line_error(period: float) -> None:
    with pytest.raises(ConfigError) as err:
        AvoidanceController(AvoidanceParams(), BODY, [LIDAR], period_s=period)
    assert str(err.value) == f"AvoidanceController.period_s: must be a positive number, got {period!r}"
    assert err.value.where == "AvoidanceController.period_s"


# --- stopping at the goal, the reverse manoeuvre ------------------------------------------------------


def test_a_zero_preferred_velocity_stops_and_ends_a_reverse() -> None:
    ctl = make(AvoidanceParams(), [EVERYWHERE])
    step(ctl, unit(0.0))
    assert step(ctl, unit(0.0), ring(0.36, range(0, 360, 30))).mode == "reverse"
    d = step(ctl, np.zeros(2))
    assert (d.mode, d.feasible, d.n_considered, d.deviation_rad) == ("stopped", True, 0, 0.0)
    assert not ctl.reversing
    # and it does not go on reversing afterwards: the motion to reverse was forgotten
    assert step(ctl, unit(0.0), ring(0.36, range(0, 360, 30))).mode == "stopped"


def test_the_reverse_deviation_is_the_signed_angle_from_the_preferred_velocity() -> None:
    ctl = make(AvoidanceParams(), [EVERYWHERE])
    step(ctl, unit(30.0))
    d = step(ctl, unit(120.0), ring(0.36, range(0, 360, 30)))
    assert d.mode == "reverse" and not d.feasible
    assert deg(d.velocity) == pytest.approx(-150.0) and math.hypot(*d.velocity) == pytest.approx(0.1)
    assert d.deviation_rad == pytest.approx(math.pi / 2)  # from 120° counter-clockwise to 210°
    d = step(ctl, unit(-80.0), ring(0.36, range(0, 360, 30)))
    assert d.mode == "reverse" and d.deviation_rad == pytest.approx(math.radians(-70.0))


def test_a_reverse_goes_on_for_its_minimum_steps_while_reporting_the_way_ahead_free() -> None:
    ctl = make(AvoidanceParams(reverse_min_steps=4), [EVERYWHERE])
    step(ctl, unit(0.0))
    d = step(ctl, unit(0.0), ring(0.36, range(0, 360, 30)))
    assert d.mode == "reverse" and not d.feasible
    for _ in range(3):  # the way cleared, the manoeuvre is not over yet: the preferred velocity is feasible
        d = step(ctl, unit(0.0))
        assert d.mode == "reverse" and d.feasible and d.deviation_rad == pytest.approx(math.pi)
    assert step(ctl, unit(0.0)).mode == "clear" and ctl.reverse_count == 1


def test_with_a_zero_reverse_speed_a_blocked_robot_stops() -> None:
    ctl = make(AvoidanceParams(reverse_speed_mps=0.0), [EVERYWHERE])
    step(ctl, unit(0.0))
    d = step(ctl, unit(0.0), ring(0.36, range(0, 360, 30)))
    assert d.mode == "stopped" and not d.feasible and ctl.reverse_count == 0


def test_a_way_back_in_view_that_enters_a_widened_disk_within_the_manoeuvre_is_not_taken() -> None:
    around = ring(0.36, range(0, 360, 30))
    ctl = make(AvoidanceParams(), [EVERYWHERE])
    step(ctl, unit(0.0))
    assert step(ctl, unit(0.0), around).mode == "reverse"  # the control: 0.06 m to the disk behind, 0.6 s
    # the post behind 0.03 m from its widened disk (0.3 s at 0.1 m/s), 0.13 m from its body disk
    near_back = join(ring(0.36, [a for a in range(0, 360, 30) if a != 180]), cl([[-0.33, 0.0]], [0.05]))
    ctl = make(AvoidanceParams(), [EVERYWHERE])
    step(ctl, unit(0.0))
    d = step(ctl, unit(0.0), near_back)
    assert d.mode == "stopped" and not d.feasible and ctl.reverse_count == 0 and not ctl.reversing


# --- the evade fallback ---------------------------------------------------------------------------------


def test_evading_keeps_to_covered_directions() -> None:
    # a post remembered right behind (seen before the robot turned about) blocks the reverse; the goal
    # is behind and the caller cannot turn: the robot evades along a covered direction, never blind
    # (seen_free_s = 0: the ground behind, seen before the turn, does not count as covered)
    ctl = make(AvoidanceParams(seen_free_s=0.0), [LIDAR])
    step(ctl, unit(90.0), cl([[0.22, 0.0]], [0.05]), np.array([0.0, 0.0, math.pi]))
    here = np.zeros(3)
    step(ctl, unit(0.0), None, here)
    front = ring(0.6, range(-90, 91, 30))
    d = step(ctl, unit(180.0), front, here)
    assert d.mode == "evade" and not d.feasible and d.n_remembered == 1 and d.n_considered == 7
    assert d.n_blind > 0
    assert abs(deg(d.velocity)) <= 100.0 + 1e-9 and math.hypot(*d.velocity) == pytest.approx(0.2)
    assert d.deviation_rad == pytest.approx(signed(180.0, deg(d.velocity)))
    assert not ctl.reversing and ctl.reverse_count == 0


def four_way_scene(front_m: float) -> Clusters:
    """Posts ahead at ``front_m``, left and right at 0.35 m, and one right behind (its body disk 0.04 m
    away: no reverse)."""
    return cl([[front_m, 0.0], [0.0, 0.35], [0.0, -0.35], [-0.24, 0.0]], [0.05] * 4)


def test_evade_takes_a_way_in_that_is_exactly_reverse_min_steps_away() -> None:
    p = AvoidanceParams(n_candidates=4)  # candidates ahead, left, behind, right
    rows = fov_table([EVERYWHERE]).tolist()
    horizon = p.reverse_min_steps * 0.1

    def entry(front_m: float) -> float:
        obs = _obstacles(four_way_scene(front_m), BODY, rows, p)
        assert obs is not None
        return float(obs.entry_times(np.array([[0.2, 0.0]]))[0])

    front = 0.4  # the widened disk (0.3 m) 0.1 m ahead: entered after 0.5 s; find the float where exactly
    while entry(front) > horizon:
        front = math.nextafter(front, 0.0)
    while entry(front) < horizon:
        front = math.nextafter(front, 1.0)
    assert entry(front) == horizon
    ctl = make(p, [EVERYWHERE])
    step(ctl, unit(0.0))
    d = step(ctl, unit(0.0), four_way_scene(front))
    assert d.mode == "evade" and d.deviation_rad == 0.0 and not d.feasible
    np.testing.assert_array_equal(d.velocity, [0.2, 0.0])
    nearer = math.nextafter(front, 0.0)
    while entry(nearer) >= horizon:
        nearer = math.nextafter(nearer, 0.0)
    ctl = make(p, [EVERYWHERE])
    step(ctl, unit(0.0))
    assert step(ctl, unit(0.0), four_way_scene(nearer)).mode == "stopped"


def test_the_thesis_controller_enclosed_at_a_standstill_stops() -> None:
    # the ring is far enough (1.5 s) that evading would buy time; the thesis' controller has no evade
    ctl = make(THESIS, [EVERYWHERE])
    d = step(ctl, unit(0.0), ring(0.6, range(0, 360, 30)))
    assert d.mode == "stopped" and not d.feasible and d.n_considered == 12


def test_with_no_direction_covered_a_standing_robot_does_not_move_blind() -> None:
    # coverage asked 2 m out, the LIDAR reaches 1 m: no direction is covered
    p = AvoidanceParams(coverage_distance_m=2.0)
    d = step(make(p, [LIDAR]), unit(90.0))
    assert d.mode == "stopped" and not d.feasible and d.n_blind == p.n_candidates
    d = step(make(p, [LIDAR]), unit(90.0), may_look=True)
    assert d.mode == "look" and not d.feasible and d.look_rad == pytest.approx(math.pi / 2)
    assert d.n_blind == p.n_candidates


# --- turning to look ------------------------------------------------------------------------------------


def test_a_goal_behind_with_every_covered_way_blocked_stands_and_looks_at_it() -> None:
    front = ring(0.36, range(-90, 91, 30))  # blocks -146°..146°
    pref = unit(-160.0)
    ctl = make(AvoidanceParams(), [LIDAR])
    d = step(ctl, pref, front, may_look=True)
    assert (d.mode, d.feasible, d.n_considered) == ("look", False, 7)
    assert d.look_rad == pytest.approx(math.radians(-160.0)) and d.n_blind > 0
    np.testing.assert_array_equal(d.velocity, [0.0, 0.0])
    # while moving, too: it stops, and its motion is forgotten
    ctl = make(AvoidanceParams(), [LIDAR])
    step(ctl, unit(0.0))
    d = step(ctl, pref, front, may_look=True)
    assert d.mode == "look" and not d.feasible and not np.any(ctl.heading)
    # the caller cannot turn: it stands
    ctl = make(AvoidanceParams(), [LIDAR])
    d = step(ctl, pref, front)
    assert d.mode == "stopped" and not d.feasible


def test_looking_while_moving_reports_the_deviation_and_keeps_the_motion() -> None:
    ctl = make(AvoidanceParams(), [LIDAR])
    d = step(ctl, unit(170.0), may_look=True)
    assert d.mode == "look" and d.feasible and d.look_rad == pytest.approx(math.radians(170.0))
    assert deg(d.velocity) == pytest.approx(100.0)  # the covered direction nearest the goal
    assert d.deviation_rad == pytest.approx(math.radians(-70.0))
    # the goal moves past the back: the path term keeps the robot on the side it took
    d = step(ctl, unit(-175.0), may_look=True)
    assert d.mode == "look" and deg(d.velocity) == pytest.approx(100.0)
    assert d.deviation_rad == pytest.approx(math.radians(-85.0))
    assert step(make(AvoidanceParams(), [LIDAR]), unit(-175.0), may_look=True).deviation_rad == pytest.approx(
        math.radians(75.0)
    )


def test_the_goal_straight_to_the_side_is_not_behind() -> None:
    # 90° off the heading is not "more than 90°": MDVO as the thesis', no turning
    d = step(make(AvoidanceParams(), [LIDAR]), np.array([0.0, 0.2]), may_look=True)
    assert d.mode == "clear" and d.n_blind == 0
    assert step(make(AvoidanceParams(), [LIDAR]), unit(90.5), may_look=True).mode == "look"


def test_a_goal_ahead_in_view_next_to_a_blind_direction_is_driven_to_directly() -> None:
    radar = SensorFov(0.0, 0.0, 0.0, math.radians(60.0), 2.0)  # covers +-60°
    d = step(make(AvoidanceParams(), [radar]), unit(57.5), may_look=True)  # 5° to its left is not covered
    assert d.mode == "clear" and d.n_blind == 0
    d = step(make(AvoidanceParams(), [radar]), unit(62.5), may_look=True)
    assert d.mode == "look" and deg(d.velocity) == pytest.approx(57.5)


def reversing_left(params: AvoidanceParams) -> AvoidanceController:
    """A controller (LIDAR and the rear bumper) that moved left, got enclosed and backs off to the right."""
    ctl = make(params, [LIDAR, BUMPER])
    step(ctl, unit(90.0))
    around = join(ring(0.35, [a for a in range(0, 360, 30) if a != 270]), cl([[0.0, -0.5]], [0.05]))
    d = step(ctl, unit(90.0), around)
    assert d.mode == "reverse" and d.n_considered == 12 and deg(d.velocity) == pytest.approx(-90.0)
    assert d.deviation_rad == pytest.approx(math.pi)
    return ctl


# blocked in view ahead and to the right, where the way back now enters a post's widened disk at once
BLOCKED_RIGHT = join(ring(0.35, [0, 30, 60, 90, -30]), cl([[0.0, -0.33]], [0.05]))


@pytest.mark.parametrize(("goal_deg", "look_deg"), [(180.0, 180.0), (-150.0, -160.0)])
def test_a_reverse_blocked_in_view_turns_to_look_where_the_way_may_be_free(
    goal_deg: float, look_deg: float
) -> None:
    # the new goal is behind; backing off is blocked, every covered direction too, and evading buys no
    # time: the robot stands and turns to the nearest direction out of view not known to be blocked
    # (the goal's own, or past the right-hand post's cone, which reaches -155.4°)
    ctl = reversing_left(AvoidanceParams())
    d = step(ctl, unit(goal_deg), BLOCKED_RIGHT, may_look=True)
    assert (d.mode, d.feasible, d.n_considered) == ("look", True, 6)
    assert d.look_rad == pytest.approx(math.radians(look_deg))
    assert not ctl.reversing and ctl.reverse_count == 1
    # the caller cannot turn: it stops
    ctl = reversing_left(AvoidanceParams())
    d = step(ctl, unit(goal_deg), BLOCKED_RIGHT)
    assert (d.mode, d.feasible) == ("stopped", False)


# --- goals closer to an obstacle than the robot may stand -------------------------------------------------


def to_world(pose: FloatArray, q: list[float]) -> FloatArray:
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    return np.array([pose[0] + c * q[0] - s * q[1], pose[1] + s * q[0] + c * q[1]])


@pytest.mark.parametrize("theta", [0.0, 2.0, -2.5])
def test_goal_unsafe_is_judged_in_the_robot_frame_of_the_pose(theta: float) -> None:
    pose = np.array([1.0, -2.0, theta])
    post = cl([[0.5, 0.2]], [0.05])  # robot frame; widened radius 0.3
    for q, unsafe in (([0.5, 0.2], True), ([0.6, 0.0], True), ([0.5, -0.15], False), ([0.1, 0.5], False)):
        ctl = make(AvoidanceParams(), [LIDAR])
        pref = np.array(q) / math.hypot(*q) * 0.2
        d = step(ctl, pref, post, pose, to_world(pose, q))
        assert d.goal_unsafe is unsafe and not d.goal_unreachable, q


def stall_at(params: AvoidanceParams, steps: int) -> list[Decision]:
    """A robot held still (its pose does not change) short of a goal inside a post (the post at 0.6 m
    ahead, the goal at its centre)."""
    ctl = make(params, [LIDAR])
    post, goal = cl([[0.6, 0.0]], [0.05]), np.array([0.6, 0.0])
    return [step(ctl, unit(0.0), post, np.zeros(3), goal) for _ in range(steps)]


def test_a_goal_inside_a_disk_is_given_up_after_unreachable_after_s_without_progress() -> None:
    # 0.3 s = 3 control periods: the first step sets the distance to beat, 3 more without 2 cm of
    # progress, then the goal is given up
    out = stall_at(AvoidanceParams(unreachable_after_s=0.3), 7)
    assert [d.goal_unreachable for d in out] == [False] * 4 + [True] * 3
    assert all(d.goal_unsafe for d in out)
    assert [d.mode for d in out[:4]] == ["avoid"] * 4
    for d in out[4:]:
        assert (d.mode, d.feasible, d.deviation_rad) == ("stopped", True, 0.0)
        assert d.n_considered == 1
    # a single period: one step without progress is enough
    out = stall_at(AvoidanceParams(unreachable_after_s=0.1), 3)
    assert [d.goal_unreachable for d in out] == [False, False, True]
    # a period of its own: 0.6 s at 0.2 s
    ctl = make(AvoidanceParams(unreachable_after_s=0.6), [LIDAR], period_s=0.2)
    got = [step(ctl, unit(0.0), cl([[0.6, 0.0]], [0.05]), np.zeros(3), np.array([0.6, 0.0])).goal_unreachable
           for _ in range(5)]
    assert got == [False] * 4 + [True]
    # never, with 0
    assert not any(d.goal_unreachable for d in stall_at(AvoidanceParams(unreachable_after_s=0.0), 40))


def test_a_goal_inside_a_disk_is_not_given_up_while_the_robot_comes_nearer() -> None:
    # driving along +y (robot frame = world axes) towards a goal inside a post, 3 cm a period: progress
    # every step, even with a give-up time of one period
    ctl = make(AvoidanceParams(unreachable_after_s=0.1), [LIDAR])
    post, goal = np.array([0.0, 0.6]), np.array([0.0, 0.6])
    for i in range(8):
        pose = np.array([0.0, 0.03 * i, 0.0])
        d = step(ctl, unit(90.0), cl([list(post - pose[:2])], [0.05]), pose, goal)
        assert d.goal_unsafe and not d.goal_unreachable, i


def approach(dists: list[float]) -> list[bool]:
    """``goal_unreachable`` of each step of a robot ``dists`` away from a goal inside a post (the goal
    at the world origin, the robot on the -x axis facing it), given up after one period."""
    ctl = make(AvoidanceParams(unreachable_after_s=0.1), [LIDAR])
    out = []
    for dist in dists:
        d = step(ctl, unit(0.0), cl([[dist, 0.0]], [0.05]), np.array([-dist, 0.0, 0.0]), np.zeros(2))
        assert d.goal_unsafe
        out.append(d.goal_unreachable)
    return out


def test_coming_2_cm_nearer_is_progress() -> None:
    # PROGRESS_M: coming 2 cm nearer the goal (one period at cruise speed) counts as progress
    at_cruise = [0.5 - PROGRESS_M * i for i in range(8)]
    assert not any(approach(at_cruise))
    # exactly 2 cm nearer once, then no nearer: the stall counts from the progress
    two_cm = 0.5 - PROGRESS_M
    assert approach([0.5, two_cm, two_cm, two_cm]) == [False, False, False, True]
    # 1.9 cm is not progress: the stall counts from the first step
    assert approach([0.5, 0.481, 0.481]) == [False, False, True]


def test_a_goal_given_up_is_tried_afresh_once_it_changes() -> None:
    ctl = make(AvoidanceParams(unreachable_after_s=0.2), [LIDAR])
    post = cl([[0.6, 0.0]], [0.05])
    given_up = [step(ctl, unit(0.0), post, np.zeros(3), np.array([0.6, 0.0])) for _ in range(5)]
    assert given_up[-1].goal_unreachable and not np.any(ctl.heading)
    for goal in ([1.5, 0.0], [0.0, 0.6], [0.6, 0.0]):  # beyond the post, to the left, the first one again
        ctl_b = make(AvoidanceParams(unreachable_after_s=0.2), [LIDAR])
        for _ in range(5):
            step(ctl_b, unit(0.0), post, np.zeros(3), np.array([0.6, 0.0]))
        pref = np.array(goal) / math.hypot(*goal) * 0.2
        d = step(ctl_b, pref, post, np.zeros(3), np.array(goal))
        if goal == [0.6, 0.0]:
            assert d.goal_unreachable and d.mode == "stopped"  # the same goal: still given up
        else:
            assert not d.goal_unreachable and d.mode in ("clear", "avoid"), goal
    # the same goal sent again (forget_goal): tried afresh
    ctl.forget_goal()
    d = step(ctl, unit(0.0), post, np.zeros(3), np.array([0.6, 0.0]))
    assert d.mode == "avoid" and d.goal_unsafe and not d.goal_unreachable


def test_a_goal_behind_inside_a_remembered_post_is_given_up_while_looking() -> None:
    # seen ahead before the robot turned about, the post is remembered behind it; the goal is inside
    # it, the robot turns to look without coming nearer, moving along the direction nearest the goal
    # outside the post's cone (143.1°): the ground there was seen before the turn
    ctl = make(AvoidanceParams(unreachable_after_s=0.3), [LIDAR])
    step(ctl, unit(90.0), cl([[0.5, 0.0]], [0.05]), np.array([0.0, 0.0, math.pi]))
    goal = np.array([-0.5, 0.0])
    out = [step(ctl, unit(180.0), None, np.zeros(3), goal, may_look=True) for _ in range(6)]
    assert [d.mode for d in out] == ["look"] * 4 + ["stopped"] * 2
    assert [d.goal_unreachable for d in out] == [False] * 4 + [True] * 2
    assert all(d.goal_unsafe and d.n_remembered == 1 for d in out)
    assert all(abs(deg(d.velocity)) == pytest.approx(140.0) for d in out[:4])


# --- the obstacle memory and the coverage history, through the controller ----------------------------------


def test_an_obstacle_out_of_view_is_remembered_for_memory_s_and_dropped_once_back_in_view() -> None:
    ahead, turned = np.zeros(3), np.array([0.0, 0.0, math.pi])
    seen = cl([[0.5, 0.0]], [0.05])
    ctl = make(AvoidanceParams(), [LIDAR])
    assert step(ctl, unit(90.0), seen, ahead).n_remembered == 0  # in view: the scan has it
    assert step(ctl, unit(90.0), None, turned).n_remembered == 1  # behind now: remembered
    assert step(ctl, unit(90.0), None, ahead).n_remembered == 0  # in view again, not there: dropped
    # memory_s = 0.5 s at 0.05 s a period: remembered for 10 steps after it was seen
    ctl = make(AvoidanceParams(memory_s=0.5), [LIDAR], period_s=0.05)
    step(ctl, unit(90.0), seen, ahead)
    counts = [step(ctl, unit(90.0), None, turned).n_remembered for _ in range(12)]
    assert counts == [1] * 10 + [0] * 2


def test_a_direction_seen_recently_counts_as_covered_for_seen_free_s() -> None:
    # facing +x for a while, then turned 90° right: the goal at 150° (robot frame) lies at world 60°,
    # ground seen a moment ago, so the robot may drive there directly; once seen_free_s (1 s, 10
    # periods) has passed without a pose that saw it, it keeps to what the LIDAR covers now (100°)
    ctl = make(AvoidanceParams(seen_free_s=1.0), [LIDAR])
    for _ in range(3):
        step(ctl, unit(0.0), None, np.zeros(3))
    turned = np.array([0.0, 0.0, -math.pi / 2])
    got = []
    for _ in range(12):
        d = step(ctl, unit(150.0), None, turned)
        got.append((d.mode, round(deg(d.velocity))))
    assert got[0] == ("clear", 150) and got[-1] == ("avoid", 100)
    assert got == [("clear", 150)] * 10 + [("avoid", 100)] * 2
    # without the history (seen_free_s = 0) it is blind at once
    ctl = make(AvoidanceParams(seen_free_s=0.0), [LIDAR])
    for _ in range(3):
        step(ctl, unit(0.0), None, np.zeros(3))
    assert step(ctl, unit(150.0), None, turned).mode == "avoid"


def test_a_remembered_obstacle_does_not_block_a_direction_in_view() -> None:
    # a post straddling the edge of the LIDAR's view (118°) is remembered; the scan no longer shows it
    # (it moved off): towards 80°, which its widened cone (62°..174°) contains but the LIDAR covers, what
    # the sensor sees now decides
    edge = math.radians(118.0)
    ctl = make(AvoidanceParams(), [LIDAR])
    step(ctl, unit(0.0), cl([[0.4 * math.cos(edge), 0.4 * math.sin(edge)]], [0.08]), np.zeros(3))
    d = step(ctl, unit(80.0), None, np.zeros(3))
    assert (d.mode, d.n_remembered, d.n_blind) == ("clear", 1, 0)
    # towards 120°, out of view, the memory blocks it
    d = step(ctl, unit(120.0), None, np.zeros(3))
    assert d.mode == "avoid" and d.n_remembered == 1


URG = SensorFov(0.08, 0.0, 0.0, 681 * math.pi / 1024, 4.0)  # the URG-04LX as mounted


def test_with_flanks_the_robot_does_not_slide_its_unseen_side_into_the_ground_beside_it() -> None:
    # cluttered world 11: sliding at 64° to its heading, the robot pushed its left side into a box
    # corner 0.16 m from its centre at 102°, which the URG 0.08 m ahead never showed (bearing 126°
    # from the sensor). With 45° flanks the body's boundary up to 64° + 45° must be in view: it is not
    # (the boundary is in view to 92°), so 64° is no longer a candidate; the robot turns to look at it
    # (may_look) or takes the nearest covered direction, 45° (47.1° is the limit, candidates every 5°)
    plain = make(AvoidanceParams(seen_free_s=0.0), [URG])
    assert (step(plain, unit(64.0), None, np.zeros(3)).mode, round(deg(plain.heading))) == ("clear", 64)
    flank = make(AvoidanceParams(seen_free_s=0.0, flank_angle_deg=45.0), [URG])
    d = step(flank, unit(64.0), None, np.zeros(3))
    assert (d.mode, round(deg(d.velocity)), d.n_blind > 0) == ("avoid", 44, True)
    looker = make(AvoidanceParams(seen_free_s=0.0, flank_angle_deg=45.0), [URG])
    assert step(looker, unit(64.0), None, np.zeros(3), may_look=True).mode == "look"
    # straight ahead and up to 45° either side nothing changes
    for a in (0.0, 30.0, -40.0):
        ctl = make(AvoidanceParams(seen_free_s=0.0, flank_angle_deg=45.0), [URG])
        assert (step(ctl, unit(a), None, np.zeros(3)).mode, round(deg(ctl.heading))) == ("clear", round(a))


def test_no_blind_reverse_with_the_coverage_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    """``reversing_left``'s robot backs off because the rear bumper's view covers the way back. Were
    that way out of every view (``Coverage.covers`` False for it), the robot would not back off
    there, since a mover may stand behind, unremembered: it evades, turns to look or stops instead."""
    from omniant.avoidance.memory import Coverage

    around = join(ring(0.35, [a for a in range(0, 360, 30) if a != 270]), cl([[0.0, -0.5]], [0.05]))
    real = Coverage.covers
    monkeypatch.setattr(Coverage, "covers", lambda self, v: False if float(v[1]) < -0.05 else real(self, v))
    for may_look in (False, True):
        ctl = make(AvoidanceParams(), [LIDAR, BUMPER])
        step(ctl, unit(90.0))
        d = step(ctl, unit(90.0), around, may_look=may_look)
        assert d.mode in ("evade", "look", "stopped"), d.mode
    monkeypatch.setattr(Coverage, "covers", real)
    reversing_left(AvoidanceParams())  # and with the way back covered it reverses (asserted there)


# --- covered directions only (avoidance.covered_only; first built for the RADAR alone) ---------------

RADAR = SensorFov(0.0, 0.0, 0.0, math.radians(60.0), 2.0)  # the AWR1642's +-60°
# posts across the way ahead within the RADAR's view, the sides free
AHEAD_WALL = ring(0.45, range(-50, 51, 10))


def test_with_the_goal_ahead_the_thesis_rule_slides_out_of_view_and_covered_only_does_not() -> None:
    pref = unit(0.0)
    d = step(make(AvoidanceParams(), [RADAR]), pref, AHEAD_WALL, may_look=True)
    assert d.mode == "avoid" and abs(deg(d.velocity)) > 60.0  # MDVO over every direction: out of view
    ctl = AvoidanceController(AvoidanceParams(), BODY, [RADAR], covered_only=True)
    d = step(ctl, pref, AHEAD_WALL, may_look=True)
    assert d.mode != "avoid" and d.mode != "clear"
    if np.any(d.velocity):
        assert ctl._coverage is not None and ctl._coverage.covers(d.velocity)


def test_covered_only_leaves_a_free_way_ahead_as_it_is() -> None:
    pref = unit(10.0)
    a = step(make(AvoidanceParams(), [RADAR]), pref, cl([[0.6, 0.5]], [0.05]), may_look=True)
    ctl = AvoidanceController(AvoidanceParams(), BODY, [RADAR], covered_only=True)
    b = step(ctl, pref, cl([[0.6, 0.5]], [0.05]), may_look=True)
    assert a.mode == b.mode == "clear"
    np.testing.assert_array_equal(a.velocity, b.velocity)


def covered(ctl: AvoidanceController, v: FloatArray, pose: FloatArray) -> bool:
    """The coverage rule's own test of ``v``'s direction at ``pose`` (in view now, or each point from a
    pose of the last ``seen_free_s``), as the step that commanded it judged."""
    assert ctl._coverage is not None
    _, blind = ctl._coverage.blind_now_and_recently(float(v[0]), float(v[1]), pose)
    return not bool(blind[0])


@pytest.mark.parametrize("seed", range(4))
def test_covered_only_never_commands_a_direction_no_sensor_covers(seed: int) -> None:
    """Over seeded random scenes and goals, each run for 30 steps along a random walk of poses: every
    velocity the controller commands with ``covered_only`` lies in a direction the coverage rule
    counts as covered (30° flanks, the ``omniant`` preset's), and without the rule some do (so the
    property is not empty)."""
    rng = np.random.default_rng(seed)
    params = AvoidanceParams(flank_angle_deg=30.0)
    blind_without = 0
    for _case in range(20):
        n = int(rng.integers(3, 14))
        ang, dist = rng.uniform(-math.pi, math.pi, n), rng.uniform(0.3, 1.0, n)
        centres = np.column_stack((dist * np.cos(ang), dist * np.sin(ang)))
        scene = cl(centres.tolist(), rng.uniform(0.03, 0.15, n).tolist())
        goal_deg = float(rng.uniform(-180.0, 180.0))
        ruled = AvoidanceController(params, BODY, [RADAR], covered_only=True)
        free = AvoidanceController(params, BODY, [RADAR])
        pose = np.zeros(3)
        for _ in range(30):
            pose = pose + np.array([*rng.normal(0.0, 0.01, 2), rng.normal(0.0, 0.05)])
            d = step(ruled, unit(goal_deg), scene, pose, may_look=True)
            if np.any(d.velocity):
                assert covered(ruled, d.velocity, pose), (d.mode, deg(d.velocity))
            e = step(free, unit(goal_deg), scene, pose, may_look=True)
            if np.any(e.velocity) and not covered(free, e.velocity, pose):
                blind_without += 1
    assert blind_without > 0
