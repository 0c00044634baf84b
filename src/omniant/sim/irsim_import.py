"""A course from an IR-SIM world file (``omniant courses --import-irsim``, docs/courses.md).

IR-SIM (hanruihua/ir-sim, a YAML 2D robot simulator) describes a world in one YAML file with the
blocks ``world``, ``robot``, ``obstacle`` (and ``gui``, ``custom``; all optionally under a top-level
``irsim:`` key). This module reads that file as plain YAML (``core.files``); it never imports ir-sim.
The meaning of each key is IR-SIM 2.12's (``irsim.world.object_factory``,
``irsim.lib.handler.geometry_handler``, ``irsim.world.object_base``, ``irsim.world.world``):

- an object's ``shape`` is given in its own frame and placed by its ``state`` ``[x, y, theta]``:
  rotated by ``theta`` about the origin, then translated (``irsim.util.util.geometry_transform``).
  ``circle``: ``radius`` (default 0.2; an object with no ``shape`` is a circle of radius 1),
  ``center`` in the object's frame (default [0, 0]), shifted by ``wheelbase / 2`` along x when given;
  ``rectangle``: ``length`` along the object's x, ``width`` along its y (defaults 1, 1), centred on
  the origin (shifted by ``wheelbase / 2`` when given); ``polygon``: ``vertices`` (default the square
  of side 2); ``linestring``: ``vertices``, an open polyline (here: wall segments); ``compound``:
  ``parts``, each a circle, rectangle or polygon placed by its own ``pose`` in the object's frame;
- ``number`` objects of a group share one entry; ``state`` and ``shape`` are either one value for all
  or a list with one per object, the last repeated (``irsim.util.util.convert_list_length``);
  ``distribution: {name: circle}`` places them evenly on a circle, each robot's goal the opposite
  point (converted); ``random`` draws their places when IR-SIM loads the world (not converted);
- the robot's ``goal`` is ``[x, y, theta]``, default ``[1, 9, 0]``; like ``state``, a list of them
  holds one per robot of the group, so a robot's several goals (waypoints in order) are written
  ``goal: [[[x, y, theta], [x, y, theta]]]`` (as IR-SIM 2.12 reads them); its ``state`` defaults to
  ``[1, 1, 0]``; ``goal_threshold`` (default 0.1 m) becomes the course's ``goal_tolerance_m``;
- ``world``: ``width`` along x and ``height`` along y (defaults 10, 10) from ``offset`` (default
  [0, 0]): the course's arena.

Converted: static obstacles (circles, rectangles, polygons, compound parts), lines as walls, the first
robot's start pose and goals, the world's size. What a course cannot express is left out and listed
(:attr:`Conversion.notes`): obstacles that move (a ``behavior``, a group behaviour, or kinematics
with a velocity), pass-through (``unobstructed``) obstacles, random shapes and placements, the
robot's kinematics, shape, behaviour and sensors (the course is driven by the Omni-ANT with its own
URG-04LX and AWR1642 models), further robots, grid and fog maps. The result is parsed back with
``sim.course.parse_course``, so a world whose start or goals do not fit the Omni-ANT (a start
overlapping an obstacle for its body) is refused with the course loader's reason.

Over 400 lines because it is the reader of one foreign file format: each IR-SIM key's meaning and
default, its check naming the field and line, and the note of what is left out stay together.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from omniant.core.config import quote, suggest
from omniant.core.errors import ConfigError
from omniant.core.files import MAX_FILE_BYTES, PlainYamlLoader, YamlLines, read_text_capped, yaml_problem
from omniant.sim.course import Course, parse_course
from omniant.sim.shapes import polygon_problem

__all__ = ["Conversion", "convert_irsim_file", "convert_irsim_text"]

TOP_KEYS = ("world", "gui", "robot", "obstacle", "custom")
"""The blocks IR-SIM 2.12 reads (``irsim.env.env_config.EnvConfig``); it refuses any other."""
DEFAULT_STATE = (1.0, 1.0, 0.0)
DEFAULT_GOAL = (1.0, 9.0, 0.0)
"""IR-SIM's defaults of an object's state and goal (``ObjectFactory.create_object`` and
``generate_state_list``)."""
DISTRIBUTIONS = ("manual", "circle", "random")
"""The placements ``ObjectFactory.generate_state_list`` knows (its ``uniform`` raises)."""
DIGITS = 9
"""Decimals written (1 nm): a rotated vertex's last bits of rounding are not worth a reader's eye."""


@dataclass(frozen=True)
class Conversion:
    """A converted world: ``text`` the course YAML, ``course`` it parsed back, ``notes`` one line per
    thing of the world left out (``not converted: `` what, where, why) or read differently or from a
    default (``note: ``)."""

    text: str
    course: Course
    notes: tuple[str, ...]


class _World:
    """The parsed world with the YAML line of each field path, for errors that name where."""

    def __init__(self, text: str, label: str) -> None:
        self.label = label
        if len(text) > MAX_FILE_BYTES:
            raise ConfigError(label, f"the world file is longer than {MAX_FILE_BYTES} characters; refused")
        loader = PlainYamlLoader(text)
        try:
            node = loader.get_single_node()
            self.notes: list[str] = []
            try:
                self.lines: YamlLines = YamlLines(node, label)
            except ConfigError as e:  # IR-SIM reads with PyYAML, where the last of a repeated key wins
                if "duplicate key" not in e.message:
                    raise
                where = e.where.removeprefix(label + ": ")
                self.notes.append(f"note: {where}: {e.message}: the last is used, as IR-SIM (PyYAML) reads "
                                  "it; errors below name no lines")  # fmt: skip
                self.lines = YamlLines(None, label)
            self.data: Any = loader.construct_document(node) if node is not None else None
        except yaml.YAMLError as e:
            raise ConfigError(label, f"malformed YAML: {yaml_problem(e)}") from None
        finally:
            loader.dispose()

    def error(self, path: str, message: str) -> ConfigError:
        line = self.lines.line(path)
        return ConfigError(
            f"{self.label}: {path}" if path else self.label, message + (f" (line {line})" if line else "")
        )

    def number(self, value: Any, path: str, *, positive: bool = False) -> float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not math.isfinite(value):
            raise self.error(path, f"expected a finite number, got {quote(value)}")
        if positive and value <= 0:
            raise self.error(path, f"must be > 0, got {quote(value)}")
        return float(value)

    def vector(self, value: Any, path: str, size: int) -> list[float]:
        """``size`` numbers from a list of at least 2: longer ones truncated, shorter ones filled with
        zeros (as IR-SIM does with a state)."""
        if not isinstance(value, list) or len(value) < 2:
            raise self.error(path, f"expected a list of {size} numbers, got {quote(value)}")
        nums = [self.number(v, f"{path}[{i}]") for i, v in enumerate(value[:size])]
        return nums + [0.0] * (size - len(nums))

    def points(self, value: Any, path: str) -> np.ndarray:
        if not isinstance(value, list) or not value:
            raise self.error(path, f"expected a list of [x, y] vertices, got {quote(value)}")
        return np.array([self.vector(v, f"{path}[{i}]", 2) for i, v in enumerate(value)], dtype=np.float64)


def _transform(points: np.ndarray, pose: Sequence[float]) -> np.ndarray:
    """``points`` (N, 2) rotated by ``pose[2]``, then moved by ``pose[:2]`` (as IR-SIM's
    ``geometry_transform``)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    x, y = points[:, 0], points[:, 1]
    return np.column_stack([x * c - y * s + pose[0], x * s + y * c + pose[1]])


def _compose(outer: Sequence[float], inner: Sequence[float]) -> tuple[float, float, float]:
    """The pose ``outer ∘ inner``: ``inner`` given in ``outer``'s frame."""
    ((x, y),) = _transform(np.array([inner[:2]], dtype=np.float64), outer)
    return (float(x), float(y), outer[2] + inner[2])


def _r(v: float) -> float:
    out = round(float(v), DIGITS)
    return 0.0 if out == 0.0 else out  # no "-0.0" in the file


def _flow(value: Any) -> str:
    """``value`` as one line of YAML flow style (the shipped courses' style for shapes)."""
    text = yaml.safe_dump(value, default_flow_style=True, sort_keys=False, width=1_000_000).strip()
    return text.removesuffix("\n...").strip()


def _per_object(value: Any, number: int) -> list[Any]:
    """IR-SIM's ``convert_list_length``: a list of dicts or of lists holds one entry per object (the
    last repeated); anything else is shared by all ``number`` objects."""
    if isinstance(value, list) and value and all(isinstance(v, list | Mapping) for v in value):
        return [value[min(i, len(value) - 1)] for i in range(number)]
    return [value] * number


class _Converter:
    def __init__(self, world: _World, box: tuple[float, float, float, float]) -> None:
        self.w = world
        self.box = box  # the world's (offset x, offset y, width, height)
        self.static: list[dict[str, Any]] = []
        self.walls: list[list[float]] = []
        self.notes: list[str] = list(world.notes)

    def left_out(self, text: str) -> None:
        """Something of the world the course does not hold."""
        self.notes.append(f"not converted: {text}")

    def note(self, text: str) -> None:
        """Something the course holds differently or from a default."""
        self.notes.append(f"note: {text}")

    # -- shapes ---------------------------------------------------------------------------------
    def shape(self, shape: Any, pose: Sequence[float], path: str, *, in_compound: bool = False) -> None:
        """Add the world-frame obstacle(s) of IR-SIM ``shape`` placed at ``pose``."""
        w = self.w
        if shape is None:
            shape = {"name": "circle", "radius": 1.0}  # ObjectBase's default shape
        if not isinstance(shape, Mapping):
            raise w.error(path, f"expected a shape mapping with 'name', got {quote(shape)}")
        name = str(shape.get("name", "circle")).lower()
        if shape.get("random_shape"):
            self.left_out(f"{path}: a random {name} (IR-SIM draws its shape when the world loads)")
            return
        wheel = shape.get("wheelbase")
        shift = 0.0 if wheel is None else w.number(wheel, f"{path}.wheelbase") / 2.0
        if name == "circle":
            radius = w.number(shape.get("radius", 0.2), f"{path}.radius", positive=True)
            local = w.vector(shape.get("center", [0.0, 0.0]), f"{path}.center", 2)
            ((cx, cy),) = _transform(np.array([[local[0] + shift, local[1]]]), pose)
            self.static.append({"type": "circle", "center": [_r(cx), _r(cy)], "radius": _r(radius)})
        elif name == "rectangle":
            length = w.number(shape.get("length", 1.0), f"{path}.length", positive=True)
            width = w.number(shape.get("width", 1.0), f"{path}.width", positive=True)
            ((cx, cy),) = _transform(np.array([[shift, 0.0]]), pose)
            self.static.append(
                {
                    "type": "rectangle",
                    "center": [_r(cx), _r(cy)],
                    "size": [_r(length), _r(width)],
                    "angle_deg": _r(math.degrees(pose[2])),
                }
            )
        elif name == "polygon":
            if "vertices" in shape:
                local_v = w.points(shape["vertices"], f"{path}.vertices")
            else:  # PolygonGeometry's default square
                local_v = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
            problem = polygon_problem(local_v)
            if problem is not None:
                self.left_out(
                    f"{path}: a polygon that is not simple ({problem}; IR-SIM would use its envelope)"
                )
                return
            v = _transform(local_v, pose)
            self.static.append({"type": "polygon", "vertices": [[_r(x), _r(y)] for x, y in v]})
        elif name == "linestring" and not in_compound:
            v = _transform(w.points(shape.get("vertices"), f"{path}.vertices"), pose)
            for (x1, y1), (x2, y2) in itertools.pairwise(v):
                if math.hypot(x2 - x1, y2 - y1) > 1e-9:
                    self.walls.append([_r(x1), _r(y1), _r(x2), _r(y2)])
        elif name == "compound" and not in_compound:
            parts = shape.get("parts")
            if not isinstance(parts, list) or not parts:
                raise w.error(f"{path}.parts", f"a compound shape needs a list of parts, got {quote(parts)}")
            for k, part in enumerate(parts):
                ppath = f"{path}.parts[{k}]"
                if not isinstance(part, Mapping):
                    raise w.error(ppath, f"expected a shape mapping, got {quote(part)}")
                local_pose = w.vector(part.get("pose", [0.0, 0.0, 0.0]), f"{ppath}.pose", 3)
                self.shape(
                    {k2: v2 for k2, v2 in part.items() if k2 != "pose"},
                    _compose(pose, local_pose),
                    ppath,
                    in_compound=True,
                )
        else:
            known = (
                ("circle", "rectangle", "polygon")
                if in_compound
                else ("circle", "rectangle", "polygon", "linestring", "compound")
            )
            raise w.error(
                f"{path}.name",
                f"unknown shape {quote(name)}{suggest(name, known)}; known: {', '.join(known)}",
            )

    # -- groups ---------------------------------------------------------------------------------
    def states(
        self, group: Mapping[str, Any], path: str, key: str, default: Sequence[float]
    ) -> list[list[float]]:
        number = self.number_of(group, path)
        raw = group.get(key, list(default))
        values = _per_object(raw, number)
        shared = not values or values[0] is raw
        return [
            self.w.vector(v, f"{path}.{key}" if shared else f"{path}.{key}[{min(i, len(raw) - 1)}]", 3)
            for i, v in enumerate(values)
        ]

    def distribution(self, group: Mapping[str, Any], path: str) -> str:
        """The group's distribution: ``manual``, ``circle`` or ``random`` (IR-SIM 2.12's three)."""
        dist = group.get("distribution", {"name": "manual"})
        name = dist.get("name", "manual") if isinstance(dist, Mapping) else dist
        if name not in DISTRIBUTIONS:
            raise self.w.error(
                f"{path}.distribution",
                f"unknown distribution {quote(name)}{suggest(str(name), DISTRIBUTIONS)}; IR-SIM places "
                f"objects by {', '.join(DISTRIBUTIONS)}",
            )
        return str(name)

    def circle(self, group: Mapping[str, Any], path: str) -> tuple[list[list[float]], list[list[float]]]:
        """States and goals of a group placed by ``distribution: {name: circle, center, radius}``, as
        ``ObjectFactory.generate_state_list`` computes them: object ``i`` of ``n`` at angle
        ``2 pi i / n`` on the circle (default: the world's centre, radius ``min(width, height) / 2 -
        0.5``), heading ``angle - pi``, its goal the opposite point."""
        ox, oy, width, height = self.box
        dist = group["distribution"]
        where = f"{path}.distribution"
        radius = self.w.number(dist.get("radius", min(width, height) / 2 - 0.5), f"{where}.radius")
        cx, cy = self.w.vector(dist.get("center", [ox + width / 2, oy + height / 2]), f"{where}.center", 2)
        n = self.number_of(group, path)
        states, goals = [], []
        for i in range(n):
            th = 2 * math.pi * i / n
            c, s = math.cos(th), math.sin(th)
            states.append([cx + radius * c, cy + radius * s, th - math.pi])
            goals.append([cx - radius * c, cy - radius * s, th - math.pi])
        return states, goals

    def number_of(self, group: Mapping[str, Any], path: str) -> int:
        n = group.get("number", 1)
        if not isinstance(n, int) or isinstance(n, bool) or n < 0:
            raise self.w.error(f"{path}.number", f"expected a count >= 0, got {quote(n)}")
        return n

    def obstacles(self, block: Any) -> None:
        groups = block if isinstance(block, list) else [block]
        for g, group in enumerate(groups):
            path = f"obstacle[{g}]" if isinstance(block, list) else "obstacle"
            if not isinstance(group, Mapping):
                raise self.w.error(path, f"expected an obstacle mapping, got {quote(group)}")
            number = self.number_of(group, path)
            if number == 0:
                continue
            why = self._not_static(group)
            if why is not None:
                self.left_out(f"{path}: {number} obstacle{'s' if number > 1 else ''} {why}")
                continue
            dist = self.distribution(group, path)
            if dist == "random":
                self.left_out(
                    f"{path}: {number} obstacles placed by distribution 'random' "
                    "(IR-SIM draws their places when the world loads)"
                )
                continue
            if group.get("mass") is not None and not group.get("kinematics"):
                self.note(f"{path}: pushable (mass {quote(group['mass'])}): converted as fixed obstacles")
            shapes = _per_object(group.get("shape"), number)
            placed = self.circle(group, path)[0] if dist == "circle" else None
            for i, state in enumerate(placed or self.states(group, path, "state", DEFAULT_STATE)):
                one = f"{path}[{i}]" if number > 1 else path
                self.shape(shapes[i], state, f"{one}.shape")

    @staticmethod
    def _not_static(group: Mapping[str, Any]) -> str | None:
        if group.get("unobstructed"):
            return "with unobstructed: true (nothing collides with them; a course's obstacles are solid)"
        if group.get("static"):
            return None
        kin = group.get("kinematics")
        if group.get("behavior") or group.get("group_behavior"):
            beh = group.get("behavior") or group.get("group_behavior")
            name = beh.get("name") if isinstance(beh, Mapping) else beh
            return (
                f"moving by behaviour {quote(name)} (decided by IR-SIM at run time; a course's movers "
                "follow given paths or trajectories)"
            )
        vel = group.get("velocity")
        if kin and isinstance(vel, list) and any(isinstance(v, int | float) and v != 0 for v in vel):
            kin_name = kin.get("name") if isinstance(kin, Mapping) else kin
            return f"moving at velocity {quote(vel)} by kinematics {quote(kin_name)}"
        return None

    def goals(self, robot: Mapping[str, Any], path: str) -> list[list[float]]:
        """The first robot's goals ``[x, y]`` (waypoints, in order) of a manually placed group."""
        w = self.w
        goal = robot.get("goal", list(DEFAULT_GOAL))
        if "goal" not in robot:
            self.note(f"{path}: no goal given: IR-SIM's default goal {list(DEFAULT_GOAL)} used")
        # a list of lists holds one goal per robot of the group (the first robot's is the first); a
        # robot's several goals are a list of goals in that place: goal: [[[x, y, th], [x, y, th]]]
        mine = _per_object(goal, 1)[0]
        where = f"{path}.goal" if mine is goal else f"{path}.goal[0]"
        if isinstance(mine, list) and mine and all(isinstance(g, list) for g in mine):
            goals = [w.vector(g, f"{where}[{i}]", 2) for i, g in enumerate(mine)]
        else:
            goals = [w.vector(mine, where, 2)]
        return goals

    def robot(self, block: Any) -> tuple[list[float], list[list[float]], float]:
        w = self.w
        if block is None:
            raise w.error("robot", "the world has no robot: a course needs the robot's start and goal")
        groups = block if isinstance(block, list) else [block]
        path = "robot[0]" if isinstance(block, list) else "robot"
        if not groups or not isinstance(groups[0], Mapping):
            raise w.error(path, f"expected a robot mapping, got {quote(groups[0] if groups else block)}")
        robot = groups[0]
        dist = self.distribution(robot, path)
        if dist == "random":
            raise w.error(
                f"{path}.distribution",
                "the robot is placed by distribution 'random' at random; a course needs a fixed start",
            )
        if dist == "circle":  # IR-SIM gives each robot the opposite point of the circle as its goal
            states, circle_goals = self.circle(robot, path)
            start, goals = states[0], [circle_goals[0][:2]]
        else:
            start = self.states(robot, path, "state", DEFAULT_STATE)[0]
            goals = self.goals(robot, path)
        tol = w.number(robot.get("goal_threshold", 0.1), f"{path}.goal_threshold", positive=True)
        extra = sum(self.number_of(g, f"robot[{i}]") for i, g in enumerate(groups) if isinstance(g, Mapping))
        if extra > 1:
            self.left_out(
                f"robot: {extra - 1} more robot{'s' if extra > 2 else ''} after the first "
                "(a course drives one robot)"
            )
        kin = robot.get("kinematics")
        kin_name = kin.get("name") if isinstance(kin, Mapping) else kin
        if kin_name is not None:
            kind = "the same kind" if kin_name == "omni" else "not the Omni-ANT's"
            self.left_out(
                f"{path}.kinematics: {quote(kin_name)} ({kind}): a course is driven by the "
                "Omni-ANT's omnidirectional model"
            )
        if "shape" in robot:
            self.left_out(
                f"{path}.shape: {quote(robot['shape'])}: the robot's body is the Omni-ANT's "
                "(robot.body_radius_m)"
            )
        if robot.get("behavior"):
            self.left_out(
                f"{path}.behavior: {quote(robot['behavior'])}: omniant's controller drives the robot"
            )
        if robot.get("sensors"):
            kinds = (
                [s.get("name", s.get("type")) if isinstance(s, Mapping) else s for s in robot["sensors"]]
                if isinstance(robot["sensors"], list)
                else [robot["sensors"]]
            )
            self.left_out(
                f"{path}.sensors: {', '.join(map(str, kinds))}: omniant's robot senses with its "
                "URG-04LX and AWR1642 models (sensors: section, docs/courses.md)"
            )
        return start, goals, tol


def convert_irsim_text(text: str, label: str, name: str) -> Conversion:
    """Convert the IR-SIM world ``text`` (``label`` names it in errors) into a course named ``name``.
    Raises ``ConfigError`` (file, field, line) for a world this cannot read or whose course the
    course loader refuses."""
    w = _World(text, label)
    top = w.data
    if isinstance(top, Mapping) and isinstance(top.get("irsim"), Mapping):
        top = top["irsim"]  # IR-SIM reads its blocks under an optional 'irsim' key
    if not isinstance(top, Mapping):
        raise w.error("", f"expected a mapping of {', '.join(TOP_KEYS)}, got {quote(top)}")
    for key in top:
        if key not in TOP_KEYS:
            raise w.error(
                str(key),
                f"unknown key {quote(key)}{suggest(str(key), TOP_KEYS)}; IR-SIM reads {', '.join(TOP_KEYS)}",
            )
    world = top.get("world") or {}
    if not isinstance(world, Mapping):
        raise w.error("world", f"expected a mapping, got {quote(world)}")
    width = w.number(world.get("width", 10), "world.width", positive=True)
    height = w.number(world.get("height", 10), "world.height", positive=True)
    ox, oy = w.vector(world.get("offset", [0, 0]), "world.offset", 2)
    conv = _Converter(w, (ox, oy, width, height))
    for key in ("obstacle_map", "fog_map"):
        if world.get(key) is not None:
            conv.left_out(f"world.{key}: {quote(world[key])} (a course has no grid map)")
    start, goals, tol = conv.robot(top.get("robot"))
    if top.get("obstacle") is not None:
        conv.obstacles(top["obstacle"])
    doc: dict[str, Any] = {
        "format": 1,
        "name": name,
        "description": f"Converted from the IR-SIM world {Path(label).name} (courses --import-irsim).",
        "arena": {"x_min": _r(ox), "x_max": _r(ox + width), "y_min": _r(oy), "y_max": _r(oy + height)},
        "start": {"x": _r(start[0]), "y": _r(start[1]), "theta_deg": _r(math.degrees(start[2]))},
        "waypoints": [[_r(g[0]), _r(g[1])] for g in goals],
        "goal_tolerance_m": _r(tol),
    }
    out = [
        f"# Converted by omniant courses --import-irsim from the IR-SIM world {label}.",
        "# World frame and units as IR-SIM's: x right, y up, metres; see docs/courses.md.",
    ]
    out += [f"# {n}" for n in conv.notes]
    out += [f"{k}: {_flow(v)}" for k, v in doc.items()]
    for key, items in (("walls", conv.walls), ("static_obstacles", conv.static)):
        if items:
            out.append(f"{key}:")
            out += [f"  - {_flow(item)}" for item in items]
    course_text = "\n".join(out) + "\n"
    course = parse_course(course_text, source="<string>", label=f"the course converted from {label}")
    return Conversion(course_text, course, tuple(conv.notes))


def convert_irsim_file(path: str | Path) -> Conversion:
    """:func:`convert_irsim_text` of the file at ``path``, the course named after the file."""
    text = read_text_capped(path, "IR-SIM world file")
    return convert_irsim_text(text, str(path), Path(path).stem)
