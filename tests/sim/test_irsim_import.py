"""IR-SIM worlds into courses (``sim.irsim_import``, ``omniant courses --import-irsim``).

Checked against the world's own numbers (a world written here with every shape kind, groups,
an offset world and several goals; IR-SIM's example obstacle world, tests/data/irsim/), and, where
ir-sim is installed, against the geometry IR-SIM itself builds from the same files (in a child
process: ir-sim picks a matplotlib backend when it loads)."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omniant.cli import main
from omniant.core.errors import ConfigError
from omniant.sim.course import parse_course
from omniant.sim.irsim_import import convert_irsim_file, convert_irsim_text
from omniant.sim.shapes import Circle, Polygon, rectangle

EXAMPLE = Path(__file__).resolve().parents[1] / "data" / "irsim" / "obstacle_world.yaml"

WORLD = """\
world:
  width: 8
  height: 4
  offset: [-2, -1]
robot:
  - kinematics: {name: diff}
    shape: {name: circle, radius: 0.2}
    state: [0, 0, 0.5]
    goal: [[[3, 1, 0], [5, 0, 0]]]
    goal_threshold: 0.2
    sensors:
      - {name: lidar2d, range_max: 5}
  - kinematics: {name: omni}
    state: [-1, 2, 0]
obstacle:
  - shape: {name: circle, radius: 0.3, center: [0.1, 0]}
    state: [2, 1.5, 1.5707963267948966]
  - shape: {name: rectangle, length: 0.6, width: 0.2}
    state: [3, -0.5, 0.5235987755982988]
  - shape: {name: polygon, vertices: [[0, 0], [0.4, 0], [0, 0.3]]}
    state: [1, -0.8, 1.5707963267948966]
  - shape: {name: linestring, vertices: [[0, 0], [1, 0], [1, 1]]}
    state: [-1.5, 1.5, 0]
  - number: 3
    shape: {name: circle, radius: 0.1}
    state: [[4, 1.5, 0], [4.5, 1.5, 0]]
  - shape:
      name: compound
      parts:
        - {name: circle, radius: 0.1, pose: [0.2, 0, 0]}
        - {name: rectangle, length: 0.2, width: 0.1}
    state: [5, -0.5, 1.5707963267948966]
  - kinematics: {name: omni}
    behavior: {name: dash}
    shape: {name: circle, radius: 0.2}
    state: [1, 1, 0]
    goal: [5, 1, 0]
  - shape: {name: circle, radius: 0.2}
    state: [0, 2, 0]
    unobstructed: true
  - number: 2
    distribution: {name: random}
    shape: {name: circle, radius: 0.1}
"""


CIRCLE_WORLD = """\
world: {width: 12, height: 8, offset: [1, 2]}
robot:
  - number: 6
    distribution: {name: circle, radius: 3.0}
    kinematics: {name: omni}
obstacle:
  - number: 5
    distribution: {name: circle, radius: 1.5, center: [7.5, 6.5]}
    shape: {name: rectangle, length: 0.3, width: 0.2}
"""


def _rot(v: list[list[float]], pose: tuple[float, float, float]) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    a = np.asarray(v, dtype=np.float64)
    return np.column_stack([a[:, 0] * c - a[:, 1] * s + pose[0], a[:, 0] * s + a[:, 1] * c + pose[1]])


def _same_polygon(a: np.ndarray, b: np.ndarray, tol: float = 1e-7) -> bool:
    """The same vertices, in any order and orientation."""
    return a.shape == b.shape and all(np.min(np.hypot(*(b - p).T)) < tol for p in a)


def test_a_world_of_every_shape_becomes_the_course_of_its_numbers() -> None:
    conv = convert_irsim_text(WORLD, "w.yaml", "w")
    c = conv.course
    assert c.name == "w" and c.arena == (-2.0, -1.0, 6.0, 3.0)  # offset + width along x, height along y
    np.testing.assert_allclose(c.start_pose, [0.0, 0.0, 0.5], atol=1e-9)
    np.testing.assert_allclose(c.waypoints, [[3.0, 1.0], [5.0, 0.0]])
    assert c.goal_tolerance_m == 0.2
    # the circle's centre [0.1, 0] in its own frame, turned 90 degrees: 0.1 m up from its state
    s = c.static
    assert isinstance(s[0], Circle) and s[0].radius == 0.3
    np.testing.assert_allclose(s[0].center, [2.0, 1.6], atol=1e-9)
    assert isinstance(s[1], Polygon)  # rectangle: length along its x, turned 30 degrees
    assert _same_polygon(s[1].vertices, rectangle([3.0, -0.5], [0.6, 0.2], math.radians(30)).vertices)
    assert isinstance(s[2], Polygon)
    assert _same_polygon(s[2].vertices, _rot([[0, 0], [0.4, 0], [0, 0.3]], (1.0, -0.8, math.pi / 2)))
    np.testing.assert_allclose(s[2].vertices[:, 0].max(), 1.0, atol=1e-9)  # x of (0, 0.4) turned: 1 - 0
    # a group of 3 with 2 states: the last state is repeated (IR-SIM's convert_list_length)
    for k, x in zip((3, 4, 5), (4.0, 4.5, 4.5), strict=True):
        shape = s[k]
        assert isinstance(shape, Circle) and shape.radius == 0.1
        np.testing.assert_allclose(shape.center, [x, 1.5])
    # compound: each part placed by its pose, then by the object's state (turned 90 degrees)
    part0, part1 = s[6], s[7]
    assert isinstance(part0, Circle) and isinstance(part1, Polygon)
    np.testing.assert_allclose(part0.center, [5.0, -0.3], atol=1e-9)
    assert _same_polygon(part1.vertices, rectangle([5.0, -0.5], [0.2, 0.1], math.pi / 2).vertices)
    assert len(s) == 8  # the mover, the pass-through one and the random ones left out
    # the linestring: two wall segments after the arena's four
    np.testing.assert_allclose(c.walls[4:], [[-1.5, 1.5, -0.5, 1.5], [-0.5, 1.5, -0.5, 2.5]])
    notes = "\n".join(conv.notes)
    left_out = (
        "obstacle[6]: 1 obstacle moving by behaviour 'dash'",
        "obstacle[7]: 1 obstacle with unobstructed",
        "obstacle[8]: 2 obstacles placed by distribution 'random'",
        "robot: 1 more robot",
        "robot[0].kinematics: 'diff'",
        "robot[0].sensors: lidar2d",
        "robot[0].shape",
    )
    for what in left_out:
        assert what in notes, notes
    assert len(conv.notes) == 7
    # the text is a course file: comments say what was left out, and it parses to the same course
    again = parse_course(conv.text)
    assert [type(a) for a in again.static] == [type(b) for b in s]
    assert conv.text.count("# not converted:") == 7


def test_the_example_world_of_ir_sim() -> None:
    conv = convert_irsim_file(EXAMPLE)
    c = conv.course
    assert c.name == "obstacle_world" and c.arena == (0.0, 0.0, 10.0, 10.0)
    np.testing.assert_allclose(c.start_pose, [1.0, 1.0, 0.0])
    np.testing.assert_allclose(c.waypoints, [[9.0, 9.0]])
    circle, box = c.static
    assert isinstance(circle, Circle) and circle.radius == 1.0
    np.testing.assert_allclose(circle.center, [5.0, 5.0])
    assert isinstance(box, Polygon)
    assert _same_polygon(box.vertices, rectangle([6.0, 5.0], [1.5, 1.2], 1.0).vertices)
    assert len(c.walls) == 4  # the arena only: the linestring is unobstructed in that world
    assert any("obstacle[2]: 1 obstacle with unobstructed" in n for n in conv.notes)
    assert any("robot[0].behavior" in n for n in conv.notes)


_ORACLE = r"""
import json, sys
import irsim
out = []
for path in sys.argv[1:]:
    env = irsim.make(path, display=False, disable_all_plot=True)
    objs = []
    for o in env.obstacle_list:
        g = o.geometry
        if hasattr(o.gf, "part_vertices") and o.shape == "compound":
            objs.append({"shape": "compound", "parts": [v.T.tolist() for v in o.gf.part_vertices]})
        elif g.geom_type == "LineString":
            objs.append({"shape": o.shape, "line": [list(p) for p in g.coords]})
        else:
            objs.append({"shape": o.shape, "ring": [list(p) for p in g.exterior.coords][:-1]})
    r = env.robot_list[0]
    out.append({"objs": objs, "state": r.state.ravel().tolist(), "goals": [list(g) for g in r._goal]})
print(json.dumps(out))
"""


def _oracle_circle(ring: list[list[float]]) -> tuple[np.ndarray, float]:
    """IR-SIM's circle is a buffered point (a ring of vertices on the circle): centre and radius."""
    v = np.asarray(ring)
    centre = v.mean(axis=0)
    return centre, float(np.hypot(*(v - centre).T).mean())


@pytest.mark.skipif(
    importlib.util.find_spec("irsim") is None, reason="ir-sim is not installed (extra: bench)"
)
def test_the_shapes_are_those_ir_sim_builds(tmp_path: Path) -> None:
    """IR-SIM builds the same files: every converted shape matches its geometry (to 1e-6 m)."""
    static_world = tmp_path / "static.yaml"  # the written world without what is left out, for a 1:1 order
    static_world.write_text(WORLD.split("  - kinematics: {name: omni}\n    behavior")[0])
    circle_world = tmp_path / "circle.yaml"
    circle_world.write_text(CIRCLE_WORLD)
    proc = subprocess.run(
        [sys.executable, "-c", _ORACLE, str(EXAMPLE), str(static_world), str(circle_world)],
        capture_output=True, text=True, timeout=120, cwd=tmp_path, env={**os.environ, "MPLBACKEND": "Agg"},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    example, written, circle = json.loads(proc.stdout.strip().splitlines()[-1])
    files = ((example, EXAMPLE), (written, static_world), (circle, circle_world))
    for world, file in files:
        conv = convert_irsim_file(file)
        np.testing.assert_allclose(conv.course.start_pose[:2], world["state"][:2], atol=1e-9)
        turn = conv.course.start_pose[2] - world["state"][2]
        assert abs(math.remainder(turn, 2 * math.pi)) < 1e-9  # the same heading
        np.testing.assert_allclose(conv.course.waypoints, np.asarray(world["goals"])[:, :2], atol=1e-9)
        shapes = list(conv.course.static)
        walls = [w for w in conv.course.walls[4:]]
        for obj in world["objs"]:
            if "line" in obj:
                line = np.asarray(obj["line"])
                segs = np.hstack([line[:-1], line[1:]])
                if walls:  # the example's linestring is unobstructed: left out
                    got, walls = np.asarray(walls[: len(segs)]), walls[len(segs) :]
                    np.testing.assert_allclose(got, segs, atol=1e-6)
                continue
            rings = obj["parts"] if obj["shape"] == "compound" else [obj["ring"]]
            for ring in rings:
                shape = shapes.pop(0)
                if isinstance(shape, Circle):
                    centre, radius = _oracle_circle(ring)
                    np.testing.assert_allclose(shape.center, centre, atol=1e-6)
                    assert radius == pytest.approx(shape.radius, abs=1e-6)
                else:
                    assert _same_polygon(shape.vertices, np.asarray(ring), tol=1e-6), (shape.vertices, ring)
        assert not shapes and not walls


def test_the_command_prints_the_course_and_says_what_it_leaves_out(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    world = tmp_path / "w.yaml"
    world.write_text(WORLD)
    assert main(["courses", "--import-irsim", str(world)]) == 0
    out, err = capsys.readouterr()
    course = parse_course(out)
    assert course.name == "w" and len(course.static) == 8
    lines = err.splitlines()
    assert len(lines) == 7 and all(
        line.startswith("omniant courses --import-irsim: not converted: ") for line in lines
    )
    # the printed course runs
    (tmp_path / "c.yaml").write_text(out)
    assert main(["courses", "--show", str(tmp_path / "c.yaml"), "--out", str(tmp_path / "c.png")]) == 0


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        ("world: {width: 0}\nrobot: {state: [1, 1, 0]}\n", "w.yaml: world.width: must be > 0, got 0"),
        ("wrold: {}\nrobot: {state: [1, 1, 0]}\n", "w.yaml: wrold: unknown key 'wrold' (did you mean"),
        ("world: {}\n", "w.yaml: robot: the world has no robot"),
        ("robot: {state: [1, x, 0]}\n", "w.yaml: robot.state[1]: expected a finite number, got 'x' (line 1)"),
        ("robot:\n  - distribution: {name: random}\n", "the robot is placed by distribution 'random'"),
        ("robot:\n  - distribution: {name: circel}\n", "unknown distribution 'circel' (did you mean"),
        ("robot: {state: [1, 1, 0]}\nobstacle:\n  - shape: {name: ellipse}\n",
         "w.yaml: obstacle[0].shape.name: unknown shape 'ellipse'"),
        ("robot: {state: [1, 1, 0]}\nobstacle:\n  - shape: {name: circle, radius: 1}\n    state: [1, 1, 0]\n",
         "the course converted from w.yaml: start: the robot (body radius"),
        ("robot: {state: [1, 1, 0], goal: [20, 20, 0]}\n", "waypoints[0]: (20, 20) lies outside the arena"),
        ("robot: [1, 2\n", "w.yaml: malformed YAML"),
    ],
)  # fmt: skip
def test_a_bad_world_is_one_line_and_exit_2(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    text: str,
    expect: str,
) -> None:
    world = tmp_path / "w.yaml"
    world.write_text(text)
    with pytest.raises(ConfigError):
        convert_irsim_text(text, "w.yaml", "w")
    monkeypatch.chdir(tmp_path)
    assert main(["courses", "--import-irsim", "w.yaml"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith("omniant: error: "), err
    assert expect in err, err


def test_a_missing_world_file_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["courses", "--import-irsim", str(tmp_path / "none.yaml")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "none.yaml" in err and err.count("\n") == 1


def test_the_other_things_a_course_cannot_express_are_named() -> None:
    """Blocks under an ``irsim:`` key, a single obstacle group as a mapping, and each remaining kind of
    thing left out or changed: a pushable body, a mover by velocity, a random shape, a crossed
    polygon, a grid map."""
    nested = """\
irsim:
  world: {width: 6, height: 6, obstacle_map: cave.png}
  robot: {state: [1, 1, 0], goal: [5, 5, 0]}
  obstacle:
    - {shape: {name: circle, radius: 0.2}, state: [3, 1, 0], mass: 2.0}
    - {kinematics: {name: omni}, velocity: [0.5, 0], shape: {name: circle, radius: 0.2}, state: [3, 3, 0]}
    - {shape: {name: polygon, random_shape: true}, state: [2, 4, 0]}
    - {shape: {name: polygon, vertices: [[0, 0], [1, 1], [1, 0], [0, 1]]}, state: [4, 2, 0]}
"""
    conv = convert_irsim_text(nested, "n.yaml", "n")
    assert conv.course.arena == (0.0, 0.0, 6.0, 6.0)
    (pushed,) = conv.course.static  # only the pushable body, fixed
    assert isinstance(pushed, Circle) and list(pushed.center) == [3.0, 1.0]
    notes = conv.notes
    assert notes[0] == "not converted: world.obstacle_map: 'cave.png' (a course has no grid map)"
    assert "robot: no" not in " ".join(notes)  # the goal was given
    expected = [
        "note: obstacle[0]: pushable (mass 2.0): converted as fixed obstacles",
        "not converted: obstacle[1]: 1 obstacle moving at velocity [0.5, 0] by kinematics 'omni'",
        "not converted: obstacle[2].shape: a random polygon (IR-SIM draws its shape when the world loads)",
        "not converted: obstacle[3].shape: a polygon that is not simple (the polygon intersects itself",
    ]
    for want in expected:
        assert any(n.startswith(want) for n in notes), (want, notes)
    single = convert_irsim_text(
        "robot: {state: [1, 1, 0]}\nobstacle: {shape: {name: rectangle}, state: [3, 3, 0], number: 2}\n",
        "s.yaml",
        "s",
    )
    assert len(single.course.static) == 2 and single.notes == (
        "note: robot: no goal given: IR-SIM's default goal [1.0, 9.0, 0.0] used",
    )
    np.testing.assert_allclose(single.course.waypoints, [[1.0, 9.0]])


def test_a_groups_goals_are_one_per_robot() -> None:
    """As IR-SIM 2.12 reads them (checked there): ``goal: [[9, 9, 0], [9, 2, 0]]`` for a group of two
    is each robot's one goal; the first robot's several goals are a list in its place."""
    group = "robot:\n  - number: 2\n    state: [[1, 1, 0], [2, 1, 0]]\n    goal: [[9, 9, 0], [9, 2, 0]]\n"
    conv = convert_irsim_text(group, "g.yaml", "g")
    np.testing.assert_allclose(conv.course.waypoints, [[9.0, 9.0]])
    np.testing.assert_allclose(conv.course.start_pose, [1.0, 1.0, 0.0])
    assert conv.notes == ("not converted: robot: 1 more robot after the first (a course drives one robot)",)
    one = convert_irsim_text("robot: {state: [1, 1, 0], goal: [[3, 1, 0], [5, 5, 0]]}\n", "o.yaml", "o")
    np.testing.assert_allclose(one.course.waypoints, [[3.0, 1.0]])  # IR-SIM keeps the first only
    several = convert_irsim_text("robot: {state: [1, 1, 0], goal: [[[3, 1, 0], [5, 5, 0]]]}\n", "s.yaml", "s")
    np.testing.assert_allclose(several.course.waypoints, [[3.0, 1.0], [5.0, 5.0]])


def test_a_repeated_key_is_read_as_ir_sim_reads_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """IR-SIM's own multi_objects_world.yaml repeats ``plot:`` in one mapping; PyYAML keeps the last."""
    text = (
        "robot:\n  - state: [1, 1, 0]\n    goal: [4, 4, 0]\n    plot: {a: 1}\n    plot: {b: 2}\n"
        "obstacle:\n  - state: [x]\n"
    )
    with pytest.raises(ConfigError) as e:  # a later error names no line: the line index gave up
        convert_irsim_text(text, "d.yaml", "d")
    assert str(e.value) == "d.yaml: obstacle[0].state: expected a list of 3 numbers, got ['x']"
    conv = convert_irsim_text(text.split("obstacle:")[0], "d.yaml", "d")
    assert conv.notes[0] == (
        "note: robot[0].plot: duplicate key (line 5): the last is used, as IR-SIM (PyYAML) reads it; "
        "errors below name no lines"
    )
    np.testing.assert_allclose(conv.course.waypoints, [[4.0, 4.0]])


def test_a_circle_distribution_places_the_group_as_ir_sim_does() -> None:
    conv = convert_irsim_text(CIRCLE_WORLD, "c.yaml", "c")
    c = conv.course
    # robot 0 of 6 at angle 0 on the circle of radius 3 about the world's centre (1 + 6, 2 + 4),
    # facing the centre (angle - pi), its goal the opposite point
    np.testing.assert_allclose(c.start_pose, [10.0, 6.0, -math.pi], atol=1e-9)
    np.testing.assert_allclose(c.waypoints, [[4.0, 6.0]], atol=1e-9)
    centres = [np.asarray(p.vertices).mean(axis=0) for p in c.static]
    want = [
        [7.5 + 1.5 * math.cos(2 * math.pi * i / 5), 6.5 + 1.5 * math.sin(2 * math.pi * i / 5)]
        for i in range(5)
    ]
    np.testing.assert_allclose(centres, want, atol=1e-9)
    assert conv.notes[0] == "not converted: robot: 5 more robots after the first (a course drives one robot)"
