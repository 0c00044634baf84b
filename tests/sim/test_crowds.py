"""Generated crowd scenes (omniant.sim.crowds): seeded, walkers in the stated numbers and speeds,
appearing and leaving, crossing or approaching the robot's path near the time the robot is there,
avoiding each other (ORCA), and the course checks they pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.sim.crowds import ROBOT_SPEED_MPS, CrowdParams, crowd_scene, crowd_scenes
from omniant.sim.motion import Lifetime, TrajectoryMotion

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
