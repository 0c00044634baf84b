"""Generated crowd scenes (omniant.sim.crowds): seeded, walkers in the stated numbers and speeds,
appearing and leaving, crossing or approaching the robot's path near the time the robot is there,
avoiding each other (ORCA), and the course checks they pass."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.sim.course import Course
from omniant.sim.crowds import ROBOT_SPEED_MPS, CrowdParams, crowd_scene, crowd_scenes
from omniant.sim.motion import Lifetime, LiveMotion, TrajectoryMotion
from omniant.sim.world import World

pytest.importorskip("pyrvo")


def test_the_same_seed_gives_the_same_scene_and_another_seed_another() -> None:
    a, b, c = crowd_scene(3, seed=0), crowd_scene(3, seed=0), crowd_scene(3, seed=1)
    assert a.name == "crowd-0003" and len(a.moving) == len(b.moving)
    for ma, mb in zip(a.moving, b.moving, strict=True):
        assert np.array_equal(ma.motion.points, mb.motion.points)
    assert len(a.moving) != len(c.moving) or not all(
        np.array_equal(x.motion.points, y.motion.points) for x, y in zip(a.moving, c.moving, strict=True)
    )


def test_walkers_are_in_number_and_speed_appear_leave_and_meet_the_robot_in_time() -> None:
    p = CrowdParams(min_speed_mps=0.6, max_speed_mps=1.0)
    scenes = crowd_scenes(8, seed=5, params=p)
    met = total = 0
    for scene in scenes:
        assert p.min_walkers - 1 <= len(scene.moving) <= p.max_walkers  # one may never get in
        for m in scene.moving:
            life = m.motion
            assert isinstance(life, Lifetime) and isinstance(life.motion, TrajectoryMotion)
            traj = life.motion
            assert traj.times[0] == pytest.approx(life.appear_s) and life.leave_s <= p.duration_s + 1e-9
            v = np.hypot(*np.diff(traj.points, axis=0).T) / np.diff(traj.times)
            assert v.max() <= p.max_speed_mps + 1e-3  # ORCA keeps each walker's own top speed
            assert traj.points[0] @ traj.points[0] > 2.9**2  # it starts away from the robot's start
            # where it comes nearest the robot's path, and when: within the spread of the robot's time
            k = int(np.argmin(np.abs(traj.points[:, 1])))
            if abs(traj.points[k, 1]) < 0.9 and 0.0 < traj.points[k, 0] < 10.0:
                total += 1
                met += abs(traj.times[k] - traj.points[k, 0] / ROBOT_SPEED_MPS) <= p.timing_spread_s + 6.0
    assert total > 40 and met / total > 0.6


def live_gaps(params: CrowdParams, n: int = 4, seed: int = 2) -> np.ndarray:
    """Distances between the centres of every two walkers in scenes ``0 .. n-1``, at each sample
    time both are in the scene and each has been for a second (ORCA resolves in its first steps
    the overlaps walkers may appear in)."""
    gaps = []
    t = np.arange(0.0, params.duration_s, params.sample_s)
    for scene in crowd_scenes(n, seed=seed, params=params):
        live = []
        for m in scene.moving:
            life = m.motion
            assert isinstance(life, Lifetime)
            live.append(((t >= life.appear_s + 1.0) & (t < life.leave_s), life.positions(t)))
        for i, (alive_i, pos_i) in enumerate(live):
            for alive_j, pos_j in live[i + 1 :]:
                both = alive_i & alive_j
                gaps.append(np.hypot(*(pos_i[both] - pos_j[both]).T))
    return np.concatenate(gaps)


def test_walkers_avoid_each_other() -> None:
    """ORCA: two live walkers' centres stay two radii apart (up to its time step), where the same
    walkers without it (neighbour distance 0) walk into each other."""
    with_orca = CrowdParams()
    without = CrowdParams(neighbour_distance_m=0.0)
    contact = 2 * with_orca.radius_m
    avoided, unavoided = live_gaps(with_orca), live_gaps(without)
    assert avoided.size > 10_000 and unavoided.size > 10_000
    assert (unavoided < contact).sum() > 100 and unavoided.min() < contact / 2  # they do overlap
    assert avoided.min() > contact - 0.02  # with ORCA they do not


def test_a_scene_is_a_valid_course_with_the_goal_ten_metres_ahead() -> None:
    scene = crowd_scene(0)
    assert scene.waypoints.tolist() == [[10.0, 0.0]] and scene.start_pose.tolist() == [0.0, 0.0, 0.0]
    world = scene.world(True)
    assert world.distance([[0.0, 0.0]], 0.0)[0] > 0.5  # nobody stands on the start
    assert math.isinf(world.distance_static([[0.0, 0.0]])[0])  # an open floor


def test_bad_crowd_parameters_are_refused_where_they_are_built() -> None:
    for bad in (dict(min_walkers=0), dict(min_walkers=5, max_walkers=4), dict(min_speed_mps=0.0),
                dict(min_speed_mps=1.0, max_speed_mps=0.5), dict(radius_m=0.0), dict(approach_share=1.5),
                dict(sample_s=0.0), dict(neighbour_distance_m=-1.0)):  # fmt: skip
        with pytest.raises(ConfigError, match=r"^CrowdParams\."):
            CrowdParams(**bad)  # type: ignore[arg-type]


# -- walkers that react to the robot (CrowdParams.reactive, sim.crowds.ReactiveCrowd) ------------------


def standing_robot_gaps(scene: Course, spots: list[tuple[float, float]], t_end: float = 100.0) -> list[float]:
    """For a robot (0.15 m) standing still at each of ``spots`` through a run of ``scene``, the least
    distance from its centre to a walker's surface: a world of its own per spot, advanced every
    0.1 s as the trial loop does."""
    out = []
    for xy in spots:
        world = scene.world(True)
        t, least = 0.0, math.inf
        while t < t_end - 1e-9:
            world.advance(t + 0.1, xy, (0.0, 0.0), 0.15)
            times = np.linspace(t, t + 0.1, 11)
            least = min(least, float(world.distance(np.tile(xy, (11, 1)), times).min()))
            t += 0.1
        out.append(least)
    return out


def crossing_spots(scene: Course, n: int) -> list[tuple[float, float]]:
    """Where the first ``n`` crossing walkers of a replay scene cross the robot's path (y = 0)."""
    spots = []
    for m in scene.moving:
        pts = m.motion.points
        k = int(np.argmin(np.abs(pts[:, 1])))
        if abs(pts[k, 1]) < 0.05 and 0.5 < pts[k, 0] < 10.0:
            spots.append((float(pts[k, 0]), 0.0))
        if len(spots) == n:
            break
    return spots


def test_reactive_walkers_go_round_a_robot_standing_in_their_way_replayed_ones_walk_through_it() -> None:
    """A robot that stands where replayed walkers cross the path is walked through (their surface
    reaches its centre); the same walkers reacting to it (ORCA, the robot one more agent) keep it
    outside their disk plus most of its body."""
    p, robot_radius = CrowdParams(min_speed_mps=0.3, max_speed_mps=0.5), 0.15
    replay = crowd_scene(1, seed=0, params=p)
    spots = crossing_spots(replay, 4)
    assert len(spots) == 4
    through = standing_robot_gaps(replay, spots)
    reactive = crowd_scene(1, seed=0, params=dataclasses.replace(p, reactive=True))
    around = standing_robot_gaps(reactive, spots)
    assert max(through) < 0.0  # every replayed walker went over the spot
    assert min(around) > robot_radius - 0.03  # ORCA's step may let a walker graze, not walk into it


def test_a_reactive_scene_moves_only_as_far_as_its_run_has_advanced_it() -> None:
    scene = crowd_scene(2, seed=0, params=CrowdParams(reactive=True))
    assert all(isinstance(m.motion, LiveMotion) for m in scene.moving)
    a, b = scene.world(True), scene.world(True)  # each world its own crowd, at the start
    assert a.live is not None and b.live is not None and a.live is not b.live
    for k in range(300):
        a.advance(0.1 * (k + 1), (0.02 * k, 0.0), (0.2, 0.0), 0.15)
    assert a.live.time_s == pytest.approx(30.0) and b.live.time_s == 0.0
    with pytest.raises(RuntimeError, match=r"at 0\.000 s; asked for 1\.000 s"):
        b.distance([[0.0, 0.0]], 1.0)
    with pytest.raises(RuntimeError, match=r"at 30\.000 s"):
        a.scene_at(30.5)
    a.advance(20.0, (0.0, 0.0), (0.0, 0.0), 0.15)  # behind it: nothing moves
    assert a.live.time_s == pytest.approx(30.0)


def test_a_copy_of_a_reactive_crowd_goes_on_as_the_original_does() -> None:
    """copy.deepcopy and pickle mid-run carry ORCA's whole state: both go on to the same positions
    given the same robot; given another robot they differ (so the comparison can see a difference)."""
    scene = crowd_scene(4, seed=0, params=CrowdParams(min_speed_mps=0.3, max_speed_mps=0.5, reactive=True))
    world = scene.world(True)

    def drive(w: World, t0: float, t1: float, dy: float = 0.0) -> None:
        t = t0
        while t < t1 - 1e-9:
            w.advance(t + 0.1, (0.2 * t, dy), (0.2, 0.0), 0.15)
            t += 0.1

    drive(world, 0.0, 25.0)
    twins = [copy.deepcopy(world), pickle.loads(pickle.dumps(world)), copy.deepcopy(world)]
    for w in (world, *twins[:2]):
        drive(w, 25.0, 60.0)
    drive(twins[2], 25.0, 60.0, dy=0.3)  # another robot
    t = np.arange(0.0, 60.0, 0.05)
    x0, y0 = world.live.positions_xy(t)  # type: ignore[union-attr]
    for w in twins[:2]:
        x, y = w.live.positions_xy(t)  # type: ignore[union-attr]
        assert np.array_equal(x, x0) and np.array_equal(y, y0)
    x, y = twins[2].live.positions_xy(t)  # type: ignore[union-attr]
    assert not np.array_equal(x, x0)


def test_replayed_scenes_are_the_same_whatever_the_robot_does() -> None:
    """The default scene is a replay: its walkers are fixed trajectories, and a world of it has
    nothing to advance."""
    scene = crowd_scene(2, seed=0)
    world = scene.world(True)
    assert world.live is None and all(isinstance(m.motion, Lifetime) for m in scene.moving)
    before = world.distance([[3.0, 0.0]] * 5, [10.0, 20.0, 30.0, 40.0, 50.0])
    world.advance(60.0, (3.0, 0.0), (0.0, 0.0), 0.15)
    assert np.array_equal(before, world.distance([[3.0, 0.0]] * 5, [10.0, 20.0, 30.0, 40.0, 50.0]))


def test_a_trial_among_reactive_walkers_advances_them_and_its_fork_has_its_own() -> None:
    """The trial loop moves the walkers on each cycle to its period's end; a fork of the run copies
    them (a replay's world, which never changes, is shared) and goes on as the run does."""
    from omniant.trials.config import resolve_config
    from omniant.trials.runner import TrialRun

    p = CrowdParams(min_speed_mps=0.3, max_speed_mps=0.5)
    scene = crowd_scene(1, seed=0, params=dataclasses.replace(p, reactive=True))
    config = resolve_config(scene, "ideal", {"loop": {"timeout_s": 40.0}})
    run = TrialRun(scene, config, moving=True, seed=0)
    run.run_until(15.0)
    assert run.world.live is not None
    assert run.world.live.time_s == pytest.approx(run.t)  # the last period's end
    twin = run.fork()
    assert twin.world is not run.world and twin.world.live is not run.world.live
    a, b = run.run(), twin.run()
    assert np.array_equal(a.phys_pose, b.phys_pose) and a.end_reason == b.end_reason
    replay = TrialRun(crowd_scene(1, seed=0, params=p), config, moving=True, seed=0)
    assert replay.fork().world is replay.world


def test_one_long_advance_is_the_advances_of_its_samples_with_the_robot_moved_on() -> None:
    """A cycle of three samples (a 3.3 Hz loop) gives the walkers the steps that three cycles of one
    sample would, the robot's agent moved on at its velocity; holding it still for the three gives
    others (so the comparison sees the robot's position)."""
    scene = crowd_scene(4, seed=0, params=CrowdParams(min_speed_mps=0.3, max_speed_mps=0.5, reactive=True))
    long, short, still = scene.world(True), scene.world(True), scene.world(True)
    v = (0.25, 0.05)
    for c in range(100):
        t0 = 0.3 * c
        xy = (v[0] * t0, v[1] * t0)
        long.advance(t0 + 0.3, xy, v, 0.15)
        for k in range(3):
            short.advance(t0 + 0.1 * (k + 1), (xy[0] + v[0] * 0.1 * k, xy[1] + v[1] * 0.1 * k), v, 0.15)
            still.advance(t0 + 0.1 * (k + 1), xy, v, 0.15)
    t = np.arange(0.0, 30.0, 0.05)
    a, b, c_ = (w.live.positions_xy(t) for w in (long, short, still))  # type: ignore[union-attr]
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c_[0])
