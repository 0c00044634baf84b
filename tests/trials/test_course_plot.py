"""Courses you can see and copy: ``omniant courses`` (listing, ``--show``, ``--export``) and
``trials.course_plot``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pytest

from omniant.cli import main
from omniant.commands.courses import shipped_course_text
from omniant.sim.course import Course, load_course, parse_course, shipped_courses
from omniant.sim.motion import Lifetime, PathMotion, TrajectoryMotion
from omniant.sim.shapes import Circle
from omniant.trials.config import resolve_config, sensor_layout
from omniant.trials.course_plot import course_bounds, plot_course

SHIPPED = [name for name, _ in shipped_courses()]

COURSE = """\
format: 1
name: mine
description: a course with every kind of mover
arena: {x_min: -1, x_max: 5, y_min: -2, y_max: 2}
start: {x: 0, y: 0, theta_deg: 90}
waypoints: [[2, 1], [4, 0]]
sensors:
  lidar: {usable_range_m: 3.0}
static_obstacles:
  - {type: circle, center: [1.5, -1], radius: 0.2}
moving_obstacles:
  - shape: {type: circle, radius: 0.1}
    path: [[3, -1], [3, 1], [3.5, 1]]
    speed_mps: 0.2
    mode: loop
  - shape: {type: rectangle, size: [0.2, 0.2]}
    trajectory_file: walk.csv
    appear_s: 2.0
    leave_s: 9.0
"""


def _write_course(folder: Path) -> Path:
    (folder / "walk.csv").write_text("t,x,y\n1.0,2.0,-1.5\n6.0,2.0,1.5\n")
    path = folder / "mine.yaml"
    path.write_text(COURSE)
    return path


def _texts(fig: Any) -> list[str]:
    ax = fig.axes[0]
    return [t.get_text() for t in ax.texts] + [t.get_text() for t in ax.get_legend().get_texts()]


def test_the_figure_draws_what_the_course_holds(tmp_path: Path) -> None:
    from matplotlib.patches import Wedge

    course = load_course(_write_course(tmp_path))
    backend = matplotlib.get_backend()
    fig = plot_course(course)
    assert matplotlib.get_backend() == backend
    ax = fig.axes[0]
    # fields of view at the start pose (facing +y): the course's 3 m LIDAR, the RADAR's own range
    wedges = [p for p in ax.patches if isinstance(p, Wedge)]
    layout = sensor_layout(resolve_config(course, "ideal"))
    assert [w.r for w in wedges] == [3.0, layout.radar.range_m, 1.0]  # and the 1 m detection gate, dashed
    assert wedges[2].get_linestyle() == "--" and wedges[2].get_facecolor()[3] == 0.0
    lidar = wedges[0]
    half = math.degrees(layout.lidar.half_angle_rad)
    assert (lidar.theta1, lidar.theta2) == pytest.approx((90 - half, 90 + half))
    assert lidar.center == pytest.approx((0.0 - layout.lidar.y, layout.lidar.x))  # the mount, turned 90°
    # each mover's path: the loop closed, the trajectory file's samples; labels give motion and lifetime
    paths = [line for line in ax.lines if line.get_linestyle() == "--"]
    np.testing.assert_allclose(paths[0].get_xydata(), [[3, -1], [3, 1], [3.5, 1], [3, -1]])
    np.testing.assert_allclose(paths[1].get_xydata(), [[2.0, -1.5], [2.0, 1.5]])
    texts = "\n".join(_texts(fig))
    assert "mover 0: loop 0.2 m/s" in texts
    assert "mover 1: trajectory 1-6 s; appears 2 s, leaves 9 s (walk.csv)" in texts
    assert "LIDAR field of view (3 m" in texts
    # the waypoints, numbered, and the course inside the axes
    (stars,) = ax.collections
    np.testing.assert_allclose(stars.get_offsets(), course.waypoints)
    assert {"1", "2"} <= set(_texts(fig))
    x0, y0, x1, y1 = course_bounds(course)
    assert ax.get_xlim()[0] < x0 and ax.get_xlim()[1] > x1 and (x0, x1) == (-1.0, 5.0)
    assert (y0, y1) == (-2.0, 2.0)


def test_the_first_place_of_a_mover_is_where_it_appears() -> None:
    course = load_course("course1")
    mover = course.moving[1]  # a trajectory starting at t = 5 s
    assert isinstance(mover.motion, TrajectoryMotion) and mover.motion.times[0] == 5.0
    from matplotlib.colors import to_rgb

    fig = plot_course(course)
    pink = [p for p in fig.axes[0].patches if tuple(p.get_facecolor()[:3]) == to_rgb("#e377c2")]
    assert len(pink) == 2
    np.testing.assert_allclose(pink[1].get_xy()[:4].mean(axis=0), [3.05, -0.85], atol=1e-9)


def test_show_writes_the_figure_and_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["courses", "--show", "course2"]) == 0
    out = capsys.readouterr().out
    assert (
        out == "wrote course2.png (course2: 4 wall segments, 11 static and 2 moving obstacles, 1 waypoint)\n"
    )
    assert (tmp_path / "course2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    path = _write_course(tmp_path)
    assert main(["courses", "--show", str(path), "--out", "fig/m.png"]) == 2  # no folder fig
    assert "--out: the folder fig does not exist" in capsys.readouterr().err
    (tmp_path / "fig").mkdir()
    assert main(["courses", "--show", str(path), "--out", "fig/m.png"]) == 0
    assert capsys.readouterr().out.startswith("wrote fig/m.png (mine: 4 wall segments, 1 static and 2 moving")
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == ["m.png"]  # no temporary left


@pytest.mark.parametrize(
    ("argv", "expect"),
    [
        (["--show", "coarse1"], "unknown course 'coarse1' (did you mean 'course1'?)"),
        (["--show", "course1", "--out", "c.jpg"], "--out: c.jpg: the figure is a PNG"),
        (["--export", "course1", "--out", "c.png"], "--out: goes with --show"),
        (["--export", "nope"], "unknown course 'nope'"),
        (["--export", "my.yaml"], "--export: 'my.yaml' is not a shipped course's name"),
        (["--show", "bad.yaml"], "bad.yaml: waypoints: expected a list of [x, y]"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_nothing_written(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    argv: list[str],
    expect: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.yaml").write_text("format: 1\nstart: {x: 0, y: 0}\nwaypoints: 3\n")
    assert main(["courses", *argv]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and expect in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def _signature(c: Course) -> list[Any]:
    """Everything a course holds, as plain numbers and names (to compare two loads)."""

    def motion(m: Any) -> Any:
        if isinstance(m, Lifetime):
            return ("life", m.appear_s, m.leave_s, motion(m.motion))
        if isinstance(m, PathMotion):
            return ("path", m.points.tolist(), m.speed_mps, m.mode, m.start_time_s)
        return ("traj", m.times.tolist(), m.points.tolist())

    def shape(s: Any) -> Any:
        return (
            ("circle", s.center.tolist(), s.radius)
            if isinstance(s, Circle)
            else ("poly", s.vertices.tolist())
        )

    return [
        c.name, c.description, c.walls.tolist(), [shape(s) for s in c.static],
        [(shape(m.shape), motion(m.motion)) for m in c.moving], c.start_pose.tolist(), c.waypoints.tolist(),
        c.goal_tolerance_m, c.robot, c.plant_overrides, c.lidar, c.radar_overrides, c.arena,
        c.navigation_overrides,
    ]  # fmt: skip


@pytest.mark.parametrize("name", SHIPPED)
def test_an_exported_course_loads_back_to_the_same_course(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["courses", "--export", name]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    copy = tmp_path / "my.yaml"
    copy.write_text(out)
    assert _signature(load_course(copy)) == _signature(load_course(name))
    # the comparison sees an edit: one obstacle more
    edited = out.replace(
        "static_obstacles:\n", "static_obstacles:\n  - {type: circle, center: [9, 9], radius: 0.01}\n"
    )
    assert edited != out and _signature(parse_course(edited)) != _signature(load_course(name))


def test_an_exported_course_names_the_trajectory_files_to_copy(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import omniant.sim.course as course_module

    shipped = tmp_path / "courses"
    shipped.mkdir()
    _write_course(shipped)
    monkeypatch.setattr(course_module, "_shipped_dir", lambda: shipped)
    text, files = shipped_course_text("mine")
    assert text == COURSE and files == ["walk.csv"]
    assert main(["courses", "--export", "mine"]) == 0
    out, err = capsys.readouterr()
    assert out == COURSE
    assert (
        err
        == "omniant courses: the course reads trajectory file walk.csv relative to its folder: copy it too\n"
    )


def test_the_listing_gives_each_file_and_how_to_copy(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["courses"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for name in SHIPPED:
        (i,) = [k for k, line in enumerate(lines) if line.startswith(f"{name} ")]
        assert Path(lines[i + 1].strip()).read_text() == shipped_course_text(name)[0]
    assert lines[-1].startswith("copy one to edit: omniant courses --export NAME > my.yaml")


def test_the_detection_gate_follows_the_configuration(tmp_path: Path) -> None:
    from matplotlib.patches import Wedge

    course = load_course("course1")
    config = resolve_config(course, "ideal", {"detection": {"range_gate_m": 1.5}})
    wedges = [p for p in plot_course(course, config=config).axes[0].patches if isinstance(p, Wedge)]
    assert [w.r for w in wedges][2] == 1.5
    assert "LIDAR detection gate (1.5 m)" in _texts(plot_course(course, config=config))
