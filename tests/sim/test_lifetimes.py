"""Movers that appear and leave mid-run (``Lifetime``), and trajectories read from CSV files: the
motion, the world's distance (culled equal to unculled across the jumps), the scene a sensor sees,
the course format and its errors (docs/courses.md, "Lifetimes and trajectory files")."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.sim.course import load_course, parse_course
from omniant.sim.lidar import LidarModel
from omniant.sim.motion import PARKED_XY, Lifetime, PathMotion, TrajectoryMotion
from omniant.sim.params import LidarParams
from omniant.sim.world import Circle, MovingObstacle, World

WALKER = TrajectoryMotion(np.array([0.0, 10.0]), np.array([[1.0, -2.0], [1.0, 2.0]]))  # 0.4 m/s up x = 1


def test_a_lifetime_parks_the_obstacle_outside_it_and_is_the_motion_inside() -> None:
    m = Lifetime(WALKER, 2.0, 6.0)
    assert m.state(1.999) == (*PARKED_XY, 0.0, 0.0) and m.state(6.0) == (*PARKED_XY, 0.0, 0.0)
    assert m.state(4.0) == WALKER.state(4.0) == pytest.approx((1.0, -0.4, 0.0, 0.4))
    t = np.array([0.0, 2.0, 5.9, 6.0, 9.0])
    np.testing.assert_array_equal(m.positions(t)[[1, 2]], WALKER.positions(t)[[1, 2]])
    assert (m.positions(t)[[0, 3, 4]] == PARKED_XY).all()
    assert m.velocities(t)[:, 1].tolist() == [0.0, 0.4, 0.4, 0.0, 0.0]
    assert m.jumps(1.9, 2.1) and m.jumps(5.95, 6.05) and not m.jumps(2.1, 5.9)
    assert m.max_speed_mps == pytest.approx(0.4) and m.points is WALKER.points
    with pytest.raises(ValueError, match="appear_s < leave_s"):
        Lifetime(WALKER, 3.0, 3.0)


def test_the_distance_sees_the_walker_only_while_it_is_there_and_culling_agrees() -> None:
    """A robot-sized query at (1.3, 0): the walker (radius 0.2) passes x = 1 at y = 0 at t = 5,
    0.1 m from the point's circle; before it appears and after it leaves only the wall counts."""
    wall = np.array([[3.0, -5.0, 3.0, 5.0]])
    walker = MovingObstacle(Circle(np.zeros(2), 0.2), Lifetime(WALKER, 4.0, 5.5))
    w = World(wall, (), [walker])
    p = np.array([[1.3, 0.0]])
    assert w.distance(p, 3.9)[0] == pytest.approx(1.7)  # the wall
    assert w.distance(p, 5.0)[0] == pytest.approx(0.1)
    assert w.distance(p, 5.5)[0] == pytest.approx(1.7)
    rng = np.random.default_rng(7)
    for t0 in (3.95, 3.999, 5.45, 5.499):  # substeps across the jumps, a few cm of points
        centre = np.array([1.3, -2.0 + 0.4 * t0])  # beside the walker's place at t0
        pts = centre + rng.uniform(-0.05, 0.05, (20, 2))
        times = t0 + np.sort(rng.uniform(0.0, 0.1, 20))
        np.testing.assert_array_equal(w.distance(pts, times), w.distance(pts, times, cull=False))
        if t0 in (3.95, 5.45):  # most of these points' times are in its lifetime
            assert (w.distance(pts, times) < 1.0).any()


def test_a_scan_sees_the_walker_only_during_its_lifetime() -> None:
    walker = MovingObstacle(Circle(np.zeros(2), 0.2), Lifetime(WALKER, 4.0, 5.5))
    w = World(np.zeros((0, 4)), (), [walker])
    lidar = LidarModel(LidarParams())
    pose = np.array([0.0, 0.0, 0.0])
    seen = {t: int(np.isfinite(lidar.scan(pose, w.scene_at(t), t, np.random.default_rng(0)).ranges).sum())
            for t in (3.0, 5.0, 6.0)}  # fmt: skip
    assert seen[3.0] == 0 and seen[6.0] == 0 and seen[5.0] > 20
    assert len(w.moving_shapes_at(3.0)) == 0 and len(w.moving_shapes_at(5.0)) == 1


COURSE = """format: 1
start: {{x: 0, y: 0}}
waypoints: [[3, 0]]
moving_obstacles:
  - shape: {{type: circle, center: [0, 0], radius: 0.2}}
    {motion}
"""


def test_a_course_gives_lifetimes_and_reads_trajectory_files_relative_to_itself(tmp_path: Path) -> None:
    (tmp_path / "walkers").mkdir()
    (tmp_path / "walkers" / "w1.csv").write_text("t,x,y\n0, 1.5, -2\n# a comment\n10, 1.5, 2\n\n")
    text = COURSE.format(motion="trajectory_file: walkers/w1.csv\n    appear_s: 2\n    leave_s: 8.5")
    (tmp_path / "c.yaml").write_text(text)
    c = load_course(tmp_path / "c.yaml")
    m = c.moving[0].motion
    assert isinstance(m, Lifetime) and (m.appear_s, m.leave_s) == (2.0, 8.5)
    assert isinstance(m.motion, TrajectoryMotion) and m.motion.times.tolist() == [0.0, 10.0]
    assert m.state(5.0) == pytest.approx((1.5, 0.0, 0.0, 0.4))
    # a path motion with only appear_s lives for ever after
    text = COURSE.format(motion="path: [[1, -1], [1, 1]]\n    speed_mps: 0.5\n    appear_s: 3")
    m2 = parse_course(text).moving[0].motion
    assert isinstance(m2, Lifetime) and m2.leave_s == math.inf and isinstance(m2.motion, PathMotion)
    # without either key the motion is as before
    plain = parse_course(COURSE.format(motion="path: [[1, -1], [1, 1]]\n    speed_mps: 0.5"))
    assert isinstance(plain.moving[0].motion, PathMotion)


F = "trajectory_file: w.csv"
K = "\n    "  # the next key of the same obstacle


@pytest.mark.parametrize(
    ("motion", "csv", "message"),
    [
        (F + K + "appear_s: 5\n    leave_s: 5", None, r"moving_obstacles\[0\]\.leave_s.*later than appear_s"),
        (F + K + "appear_s: -1", None, r"appear_s.*>= 0"),
        (F + K + "path: [[0, 0], [1, 1]]", None, "give one of 'path'.*not 'path' and 'trajectory_file'"),
        (F + K + "speed_mps: 1", None, "'speed_mps' applies to 'path' motions, not 'trajectory_file'"),
        ("trajectory_file: nothere.csv", None, r"nothere\.csv: no such trajectory file"),
        (F, "t,x,y\n0,1,2\n1,1\n", r"w\.csv:3: expected three finite numbers t,x,y, got '1,1'"),
        (F, "0,1,2\n0,1,3\n", r"w\.csv:2: times must increase strictly"),
        (F, "0,nan,2\n", r"w\.csv:1: expected three finite numbers"),
        (F, "t,x,y\n", r"w\.csv: the trajectory file holds no t,x,y rows"),
        ("trajectory_file: 3", None, "expected the path of a CSV file"),
    ],
)  # fmt: skip
def test_bad_lifetimes_and_trajectory_files_name_the_file_and_where(
    tmp_path: Path, motion: str, csv: str | None, message: str
) -> None:
    (tmp_path / "w.csv").write_text(csv if csv is not None else "0,1,-2\n10,1,2\n")
    (tmp_path / "c.yaml").write_text(COURSE.format(motion=motion))
    with pytest.raises(ConfigError, match=message):
        load_course(tmp_path / "c.yaml")


def test_a_course_given_as_text_cannot_name_a_relative_trajectory_file() -> None:
    with pytest.raises(ConfigError, match="relative, and a course given as text has no folder"):
        parse_course(COURSE.format(motion="trajectory_file: w.csv"))
