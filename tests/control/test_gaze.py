"""The gaze (``avoidance.gaze_range_m``, ``gaze_margin_deg``) in the controller's cycle: a tracked
walker closing from behind-right turns the heading reference so that it comes into the LIDAR's view
with the way ahead; with the gaze off, or the walker leaving, the heading holds. Over seeded walker
positions the walker and the way both end up inside the view less the margin. A long turn goes the
way round that keeps a closing walker in view (``control.movers.turn_way``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from omniant.control.factory import build_controller
from omniant.control.movers import _out_of_view, turn_way
from omniant.core.types import Clusters
from omniant.perception.tracking import Tracks
from omniant.trials.config import TrialConfig, control_config, with_preset


def _tracks(pos: tuple[float, float], vel: tuple[float, float]) -> Tracks:
    return Tracks(
        id=np.arange(1), position=np.array([pos]), velocity=np.array([vel]), covariance=np.zeros((1, 4, 4)),
        radius=np.full(1, 0.25), confirmed=np.ones(1, dtype=np.bool_), moving=np.ones(1, dtype=np.bool_),
        hits=np.full(1, 10), misses=np.zeros(1, dtype=np.int64), age=np.full(1, 10),
    )  # fmt: skip


def _turned(pos: tuple[float, float], vel: tuple[float, float], **avoidance: float) -> float:
    """The heading reference after one cycle at the origin facing +x, goal 4 m ahead, with one
    tracked walker (odometry frame = world here)."""
    config = with_preset(TrialConfig(), {"navigation": {"planner": "omniant"}, "avoidance": avoidance})
    ctl = build_controller(control_config(config), "lidar", np.array([[4.0, 0.0]]), np.zeros(3))
    ctl.plan(np.zeros(3), Clusters(), _tracks(pos, vel))
    return float(ctl._theta_ref)


def test_a_walker_closing_from_behind_turns_the_heading_and_off_it_holds() -> None:
    pos, vel = (-1.2, -1.0), (0.3, 0.25)  # bearing -140 deg, closing at 0.39 m/s
    turned = math.degrees(_turned(pos, vel))
    assert -41.0 <= turned <= -39.0  # -140 deg comes to -100 deg (120 less the 20 deg margin)
    assert _turned(pos, vel, gaze_range_m=0.0) == 0.0
    assert _turned(pos, (-0.3, -0.25)) == 0.0  # leaving: no turn
    assert math.degrees(_turned(pos, vel, gaze_margin_deg=40.0)) == pytest.approx(turned - 20.0, abs=1.01)
    assert _turned((-3.5, -3.0), (0.3, 0.25)) == 0.0  # its surface beyond gaze_range_m (3 m)


@pytest.mark.parametrize("seed", range(5))
def test_seeded_walkers_end_up_in_view_with_the_way(seed: int) -> None:
    """A walker 0.8-2.5 m away at any bearing behind the view's edge, closing: after the turn its
    bearing and the goal's lie within 100 deg of the heading (the reference, which the heading hold
    then follows)."""
    rng = np.random.default_rng(seed)
    for _ in range(8):
        b = math.radians(rng.uniform(125.0, 175.0)) * rng.choice([-1.0, 1.0])
        d = rng.uniform(0.8, 2.5)
        pos = (d * math.cos(b), d * math.sin(b))
        vel = (-0.4 * math.cos(b), -0.4 * math.sin(b))
        ref = _turned(pos, vel)
        for bearing in (b, 0.0):
            assert abs((bearing - ref + math.pi) % (2 * math.pi) - math.pi) <= math.radians(100.0) + 1e-9


# -- the way round of a long turn (control.movers.turn_way) --------------------------------------------


def test_a_long_turn_goes_the_way_round_that_keeps_a_closing_walker_in_view() -> None:
    r = math.radians
    assert math.degrees(turn_way(r(173.0), [r(-107.0)], r(120.0))) == pytest.approx(-170.0)
    assert turn_way(r(173.0), [r(107.0)], r(120.0)) == r(173.0)  # the short way keeps it in view
    assert turn_way(r(173.0), [], r(120.0)) == r(173.0)
    assert turn_way(r(60.0), [r(-107.0)], r(120.0)) == r(60.0)  # short turns are not weighed
    assert math.degrees(turn_way(r(-150.0), [r(100.0)], r(120.0))) == pytest.approx(170.0)


@pytest.mark.parametrize("seed", range(5))
def test_seeded_turns_never_hold_walkers_longer_out_of_view(seed: int) -> None:
    """Over seeded turns and walkers: the way given holds the walkers outside the view for no more
    degrees than the short way; a long way is given as at most 170 degrees of it, the other sign."""
    rng = np.random.default_rng(seed)
    half = math.radians(120.0)
    longs = 0
    for _ in range(40):
        turn = math.radians(rng.uniform(90.0, 180.0)) * rng.choice([-1.0, 1.0])
        bearings = list(np.radians(rng.uniform(-180.0, 180.0, int(rng.integers(1, 4)))))
        way = turn_way(turn, bearings, half)
        if way == turn:
            continue
        longs += 1
        assert math.copysign(1.0, way) != math.copysign(1.0, turn) and abs(way) <= math.radians(170.0) + 1e-12
        long = turn - math.copysign(2 * math.pi, turn)
        assert _out_of_view(long, bearings, half) < _out_of_view(turn, bearings, half)
    assert longs >= 3  # the cases do include long ways


def test_the_controller_turns_to_look_behind_the_way_round_that_keeps_the_walker() -> None:
    """The goal behind and a little to the left: the robot turns left (the short way) to look; with
    a walker closing from its right, it turns right, which keeps the walker in view, where the left
    turn would sweep it through the blind sector behind; a track the tracker is not sure moves (a
    mover by its estimated speed only) does not turn it the long way."""
    config = with_preset(TrialConfig(), {"navigation": {"planner": "omniant"}})

    def omega(tracks: Tracks | None) -> float:
        ctl = build_controller(control_config(config), "lidar", np.array([[-4.0, 0.4]]), np.zeros(3))
        out = ctl.plan(np.zeros(3), Clusters(), tracks)
        assert out.decision.mode == "look"
        return float(out.twist[2])

    walker = _tracks((0.3, -1.5), (0.0, 0.3))  # at -79 deg, closing at 0.3 m/s
    assert omega(None) > 0.0 and omega(_tracks((0.3, 1.5), (0.0, -0.3))) > 0.0  # left, or from the left
    assert omega(walker) < 0.0
    unsure = dataclasses.replace(walker, moving=np.zeros(1, dtype=np.bool_))  # a mover by its speed only
    assert omega(unsure) > 0.0  # the way round is kept for the movers the tracker is sure of
