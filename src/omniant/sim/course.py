"""Obstacle courses: the YAML course format (see docs/courses.md), its validation, the shipped courses.

A course file is read once into a frozen :class:`Course`. Every error a course file can hold raises
``ConfigError`` naming the file, the field path (``course1.yaml: static_obstacles[3].radius``), what
is wrong, and the YAML line where it is known. Files are read as plain YAML (``core.files``): at
most 1 MiB, no anchors or aliases, nesting at most 32 deep. Obstacle numbering
(``Scene.*_obstacle``) follows the file: ``static_obstacles[i]`` is obstacle ``i``,
``moving_obstacles[j]`` is ``len(static) + j``.

Over 400 lines because it is the reader of one file format: every field's check reports through
``_Doc``'s map from field path to YAML line, so the format's keys, its checks and the errors naming
file, field and line stay together.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from omniant.core.config import apply_overrides, quote, suggest
from omniant.core.errors import ConfigError
from omniant.core.files import MAX_FILE_BYTES, PlainYamlLoader, YamlLines, read_text_capped, yaml_problem
from omniant.core.types import FloatArray
from omniant.robot.params import RobotParams
from omniant.sim.conditions import ConditionParams
from omniant.sim.materials import DEFAULT, Material, MaterialMap, parse_material
from omniant.sim.motion import fresh_movers
from omniant.sim.params import LidarParams, PlantParams
from omniant.sim.radar import RadarParams
from omniant.sim.world import (
    Circle,
    Lifetime,
    MovingObstacle,
    PathMotion,
    Polygon,
    Shape,
    TrajectoryMotion,
    World,
    polygon_problem,
    rectangle,
)

FORMAT_VERSION = 1
"""The course format this module reads (the file's ``format:`` key)."""

_TOP_KEYS = (
    "format",
    "name",
    "description",
    "arena",
    "walls",
    "start",
    "waypoints",
    "goal_tolerance_m",
    "static_obstacles",
    "moving_obstacles",
    "robot",
    "plant",
    "sensors",
    "navigation",
    "conditions",
)
_SHAPE_KEYS = {
    "circle": ("center", "radius"),
    "rectangle": ("center", "size", "angle_deg"),
    "polygon": ("vertices",),
}
_SENSORS = ("lidar", "radar")


@dataclass(frozen=True, eq=False)
class Course:
    """A validated course. Arrays: ``walls`` (M, 4) (arena walls first, then ``walls:``),
    ``start_pose`` (3,) ``[x, y, theta]`` (rad), ``waypoints`` (W, 2). ``arena`` is ``(x_min, y_min,
    x_max, y_max)`` or None. ``plant_overrides`` (validated against ``PlantParams``) and
    ``radar_overrides`` (validated against ``RadarParams``) are raw mappings for the layers that own
    those parameters. ``navigation_overrides`` (the ``navigation:`` section) is checked only as a
    mapping here: ``sim`` does not know the navigation layer, so ``trials.config.resolve_config``
    checks its names and values against ``NavigationParams`` and reports them with :meth:`relocate`.
    ``materials``: the ``material:`` of every wall row and obstacle (``sim.materials``; what has
    none is today's surface); ``conditions``: the ``conditions:`` section (``sim.conditions``), the
    trial's ``conditions`` under ``--set``.
    ``lines``: the YAML line of each field path (``navigation.planner``) of the file."""

    name: str
    description: str
    source: str
    walls: FloatArray
    static: tuple[Shape, ...]
    moving: tuple[MovingObstacle, ...]
    start_pose: FloatArray
    waypoints: FloatArray
    goal_tolerance_m: float
    robot: RobotParams
    plant_overrides: dict[str, Any]
    lidar: LidarParams
    radar_overrides: dict[str, Any]
    arena: tuple[float, float, float, float] | None = None
    navigation_overrides: dict[str, Any] = field(default_factory=dict)
    lines: dict[str, int] = field(default_factory=dict, repr=False)
    materials: MaterialMap = field(default_factory=MaterialMap)
    conditions: ConditionParams = field(default_factory=ConditionParams)

    def relocate(self, e: ConfigError) -> ConfigError:
        """``e``, raised for a field of this course's file (``where`` = ``"<source>: <path>"``), with
        the field's YAML line added to its message where it is known."""
        prefix = f"{self.source}: "
        path = e.where[len(prefix) :] if e.where.startswith(prefix) else ""
        while path and path not in self.lines:
            path = path.rpartition(".")[0]
        return ConfigError(e.where, f"{e.message} (line {self.lines[path]})") if path else e

    def world(self, moving: bool = False) -> World:
        """The course's world: walls and static obstacles, plus the moving obstacles if ``moving``
        (walkers that react to the robot, a ``LiveGroup``, as a fresh copy at their start: the
        world then belongs to one run, which advances it)."""
        return World(self.walls, self.static, fresh_movers(self.moving) if moving else ())


# -------------------------------------------------------------------------------------- YAML + lines


class _Doc:
    """A parsed YAML document with a map from field path (``a.b[2].c``) to its 1-based line."""

    def __init__(self, text: str, label: str) -> None:
        self.label = label
        if len(text) > MAX_FILE_BYTES:
            raise ConfigError(label, f"the course is longer than {MAX_FILE_BYTES} characters; refused")
        loader = PlainYamlLoader(text)  # no aliases: the node tree is as large as the text
        try:
            node = loader.get_single_node()
            if node is None:
                raise ConfigError(
                    label, "the file is empty; a course needs at least format, start, waypoints"
                )
            self._lines = YamlLines(node, label)
            self.lines: dict[str, int] = self._lines.lines
            self.data: Any = loader.construct_document(node)
        except yaml.YAMLError as e:
            raise ConfigError(label, f"malformed YAML: {yaml_problem(e)}") from None
        finally:
            loader.dispose()

    def where(self, path: str) -> str:
        return f"{self.label}: {path}" if path else self.label

    def line(self, path: str) -> int | None:
        return self._lines.line(path)

    def error(self, path: str, message: str) -> ConfigError:
        line = self.line(path)
        return ConfigError(self.where(path), message + (f" (line {line})" if line else ""))

    def relocate(self, e: ConfigError) -> ConfigError:
        """Add the line number to an error raised by ``apply_overrides`` with ``where=self.where(..)``."""
        prefix = f"{self.label}: "
        path = e.where[len(prefix) :] if e.where.startswith(prefix) else ""
        return self.error(path, e.message) if path else e


def _mapping(
    doc: _Doc, value: Any, path: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()
) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise doc.error(path, f"expected a mapping with keys {', '.join(allowed)}, got {quote(value)}")
    for key in value:
        if key not in allowed:
            sub = f"{path}.{key}" if path else str(key)
            raise doc.error(
                sub, f"unknown key {quote(key)}{suggest(str(key), allowed)}; allowed: {', '.join(allowed)}"
            )
    for key in required:
        if key not in value:
            raise doc.error(path, f"missing required key {key!r}")
    return dict(value)


def _number(
    doc: _Doc, value: Any, path: str, *, positive: bool = False, minimum: float | None = None
) -> float:
    finite = isinstance(value, int | float) and not isinstance(value, bool)
    if finite:
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an integer beyond the float range
            finite = False
    if not finite:
        hint = ""
        if isinstance(value, str) and re.fullmatch(r"[-+]?\d+(\.\d*)?[eE][-+]?\d+", value.strip()):
            hint = " (YAML reads exponents without a decimal point as text: write 1.0e-3, not 1e-3)"
        raise doc.error(path, f"expected a finite number, got {quote(value)}{hint}")
    if positive and value <= 0:
        raise doc.error(path, f"must be > 0, got {quote(value)}")
    if minimum is not None and value < minimum:
        raise doc.error(path, f"must be >= {minimum}, got {quote(value)}")
    return float(value)


def _points(doc: _Doc, value: Any, path: str, size: int = 2, min_count: int = 1) -> FloatArray:
    what = "a list of [x, y]" if size == 2 else "a list of [x1, y1, x2, y2]"
    if not isinstance(value, list) or len(value) < min_count:
        raise doc.error(path, f"expected {what} with at least {min_count} entries, got {quote(value)}")
    rows = []
    for i, item in enumerate(value):
        if not isinstance(item, list) or len(item) != size:
            raise doc.error(f"{path}[{i}]", f"expected a list of {size} numbers, got {quote(item)}")
        rows.append([_number(doc, v, f"{path}[{i}][{k}]") for k, v in enumerate(item)])
    return np.array(rows, dtype=np.float64).reshape(-1, size)


def _point(doc: _Doc, value: Any, path: str) -> FloatArray:
    if not isinstance(value, list) or len(value) != 2:
        raise doc.error(path, f"expected [x, y], got {quote(value)}")
    return np.array([_number(doc, v, f"{path}[{k}]") for k, v in enumerate(value)])


# ------------------------------------------------------------------------------------------ sections


def _material(doc: _Doc, value: Any, path: str) -> Material:
    """A ``material:`` value (``sim.materials.parse_material``), its errors with the YAML line."""
    try:
        return parse_material(value, doc.where(path))
    except ConfigError as e:
        raise doc.relocate(e) from None


def _shape(doc: _Doc, value: Any, path: str, *, relative: bool, extra: tuple[str, ...] = ()) -> Shape:
    """A ``{type: circle|rectangle|polygon, ...}`` mapping; ``center`` defaults to [0, 0] if ``relative``;
    ``extra``: more keys allowed beside the shape's (read by the caller)."""
    if not isinstance(value, Mapping) or "type" not in value:
        raise doc.error(
            path, f"expected a shape mapping with 'type' ({', '.join(_SHAPE_KEYS)}), got {quote(value)}"
        )
    kind = value["type"]
    if kind not in _SHAPE_KEYS:
        raise doc.error(
            f"{path}.type",
            f"unknown shape type {quote(kind)}{suggest(str(kind), _SHAPE_KEYS)}; "
            f"known: {', '.join(_SHAPE_KEYS)}",
        )
    keys = _SHAPE_KEYS[kind]
    required = tuple(k for k in keys if k != "angle_deg" and not (relative and k == "center"))
    m = _mapping(doc, value, path, ("type", *keys, *extra), required)
    if kind == "polygon":
        v = _points(doc, m["vertices"], f"{path}.vertices")
        problem = polygon_problem(v)
        if problem is not None:
            raise doc.error(f"{path}.vertices", problem)
        return Polygon(v)
    center = _point(doc, m["center"], f"{path}.center") if "center" in m else np.zeros(2)
    if kind == "circle":
        return Circle(center, _number(doc, m["radius"], f"{path}.radius", positive=True))
    size = _point(doc, m["size"], f"{path}.size")
    if np.any(size <= 0):
        raise doc.error(f"{path}.size", f"width and height must be > 0, got {quote(m['size'])}")
    angle = _number(doc, m.get("angle_deg", 0.0), f"{path}.angle_deg")
    return rectangle(center, size, math.radians(angle))


def _moving(doc: _Doc, value: Any, path: str, base: Path | None) -> MovingObstacle:
    keys = ("shape", "path", "speed_mps", "mode", "start_time_s", "trajectory", "trajectory_file")
    m = _mapping(doc, value, path, (*keys, "appear_s", "leave_s", "material"), ("shape",))
    shape = _shape(doc, m["shape"], f"{path}.shape", relative=True)
    motion = _motion(doc, m, path, base)
    appear = _number(doc, m.get("appear_s", 0.0), f"{path}.appear_s", minimum=0.0)
    leave = _number(doc, m["leave_s"], f"{path}.leave_s") if "leave_s" in m else math.inf
    if not leave > appear:
        raise doc.error(f"{path}.leave_s", f"must be later than appear_s ({appear}), got {leave}")
    if "appear_s" in m or "leave_s" in m:
        return MovingObstacle(shape, Lifetime(motion, appear, leave))
    return MovingObstacle(shape, motion)


def _motion(doc: _Doc, m: Mapping[str, Any], path: str, base: Path | None) -> PathMotion | TrajectoryMotion:
    given = [k for k in ("path", "trajectory", "trajectory_file") if k in m]
    if len(given) != 1:
        raise doc.error(
            path, "give one of 'path' (with speed_mps), 'trajectory' or 'trajectory_file', "
            f"not {' and '.join(map(repr, given)) if given else 'none'}",
        )  # fmt: skip
    if given[0] != "path":
        extra = [k for k in ("speed_mps", "mode", "start_time_s") if k in m]
        if extra:
            raise doc.error(f"{path}.{extra[0]}", f"{extra[0]!r} applies to 'path' motions, not {given[0]!r}")
    if "trajectory_file" in m:
        arr = _trajectory_file(doc, m["trajectory_file"], f"{path}.trajectory_file", base)
        return TrajectoryMotion(arr[:, 0], arr[:, 1:])
    if "trajectory" in m:
        samples = m["trajectory"]
        if not isinstance(samples, list) or not samples:
            raise doc.error(f"{path}.trajectory", f"expected a list of {{t, x, y}}, got {quote(samples)}")
        rows = []
        for i, s in enumerate(samples):
            sp = f"{path}.trajectory[{i}]"
            sm = _mapping(doc, s, sp, ("t", "x", "y"), ("t", "x", "y"))
            rows.append([_number(doc, sm[k], f"{sp}.{k}") for k in ("t", "x", "y")])
            if i and rows[-1][0] <= rows[-2][0]:
                raise doc.error(
                    f"{sp}.t", f"times must increase strictly, got {rows[-2][0]} then {rows[-1][0]}"
                )
        arr = np.array(rows)
        return TrajectoryMotion(arr[:, 0], arr[:, 1:])
    if "speed_mps" not in m:
        raise doc.error(path, "missing required key 'speed_mps' for a 'path' motion")
    pts = _points(doc, m["path"], f"{path}.path", min_count=2)
    if np.any(np.hypot(*np.diff(pts, axis=0).T) < 1e-9) or (
        m.get("mode") == "loop" and np.allclose(pts[0], pts[-1])
    ):
        raise doc.error(f"{path}.path", "consecutive path points coincide (a zero-length leg)")
    mode = m.get("mode", "loop")
    if mode not in ("loop", "bounce"):
        raise doc.error(
            f"{path}.mode", f"{quote(mode)} is not 'loop' or 'bounce'{suggest(str(mode), ('loop', 'bounce'))}"
        )
    speed = _number(doc, m["speed_mps"], f"{path}.speed_mps", positive=True)
    start = _number(doc, m.get("start_time_s", 0.0), f"{path}.start_time_s", minimum=0.0)
    return PathMotion(pts, speed, mode, start)


def _trajectory_file(doc: _Doc, value: Any, path: str, base: Path | None) -> FloatArray:
    """``(T, 3)`` samples ``t, x, y`` of a CSV trajectory file (docs/courses.md), its path relative
    to the course file's folder; errors name the file and its line."""
    if not isinstance(value, str) or not value.strip():
        raise doc.error(path, f"expected the path of a CSV file of t,x,y rows, got {quote(value)}")
    file = Path(value)
    if not file.is_absolute():
        if base is None:
            raise doc.error(path, f"{value!r} is relative, and a course given as text has no folder")
        file = base / file
    text = read_text_capped(file, "trajectory file")
    rows: list[list[float]] = []
    for n, line in enumerate(text.splitlines(), start=1):
        cells = [c.strip() for c in line.split("#", 1)[0].split(",")]
        if cells == [""]:
            continue
        if not rows and [c.lower() for c in cells] == ["t", "x", "y"]:
            continue  # the header
        try:
            row = [float(c) for c in cells]
        except ValueError:
            row = []
        if len(row) != 3 or not all(map(math.isfinite, row)):
            raise ConfigError(f"{file}:{n}", f"expected three finite numbers t,x,y, got {line.strip()!r}")
        if rows and row[0] <= rows[-1][0]:
            raise ConfigError(f"{file}:{n}", f"times must increase strictly, got {rows[-1][0]} then {row[0]}")
        rows.append(row)
    if not rows:
        raise ConfigError(str(file), "the trajectory file holds no t,x,y rows")
    return np.array(rows, dtype=np.float64)


def _walls(doc: _Doc, value: Any) -> tuple[FloatArray, list[Material]]:
    """The ``walls:`` list: each ``[x1, y1, x2, y2]`` or ``{segment: [x1, y1, x2, y2], material: M}``."""
    if not isinstance(value, list) or not value:
        what = "a list of [x1, y1, x2, y2] with at least 1 entries"
        raise doc.error("walls", f"expected {what}, got {quote(value)}")
    rows, materials = [], []
    for i, item in enumerate(value):
        path, material = f"walls[{i}]", DEFAULT
        if isinstance(item, Mapping):
            w = _mapping(doc, item, path, ("segment", "material"), ("segment",))
            if "material" in w:
                material = _material(doc, w["material"], f"{path}.material")
            item, path = w["segment"], f"{path}.segment"
        if not isinstance(item, list) or len(item) != 4:
            raise doc.error(path, f"expected a list of 4 numbers (or segment, material), got {quote(item)}")
        seg = [_number(doc, v, f"{path}[{k}]") for k, v in enumerate(item)]
        if math.hypot(seg[2] - seg[0], seg[3] - seg[1]) < 1e-9:
            raise doc.error(f"walls[{i}]", "a wall segment has zero length")
        rows.append(seg)
        materials.append(material)
    return np.array(rows, dtype=np.float64).reshape(-1, 4), materials


def _arena(doc: _Doc, value: Any) -> tuple[float, float, float, float]:
    keys = ("x_min", "x_max", "y_min", "y_max")
    m = _mapping(doc, value, "arena", (*keys, "material"), keys)
    x0, x1, y0, y1 = (_number(doc, m[k], f"arena.{k}") for k in keys)
    if x1 <= x0 or y1 <= y0:
        raise doc.error("arena", f"x_min < x_max and y_min < y_max are required, got {dict(m)}")
    return (x0, y0, x1, y1)


def _overrides(doc: _Doc, base: Any, value: Any, path: str) -> Any:
    try:
        return apply_overrides(base, value, doc.where(path))
    except ConfigError as e:
        raise doc.relocate(e) from None


def _obstacle_clearances(
    course_static: tuple[Shape, ...], walls: FloatArray, p: FloatArray
) -> list[tuple[str, float]]:
    """Signed distance from the point ``p`` (2,) to each static obstacle and to the walls, with names."""
    out = [
        (f"static_obstacles[{i}]", float(s.signed_distance(p[None])[0])) for i, s in enumerate(course_static)
    ]
    if len(walls):
        out.append(("the walls", float(World(walls).distance_static(p[None])[0])))
    return out


def _check_geometry(doc: _Doc, c: Course) -> None:
    r = c.robot.body_radius_m
    start = c.start_pose[:2]
    if c.arena is not None:
        x0, y0, x1, y1 = c.arena
        for path, p in [("start", start)] + [(f"waypoints[{i}]", w) for i, w in enumerate(c.waypoints)]:
            if not (x0 < p[0] < x1 and y0 < p[1] < y1):
                raise doc.error(path, f"({p[0]:g}, {p[1]:g}) lies outside the arena")
    for name, d in _obstacle_clearances(c.static, c.walls, start):
        if d < r:
            raise doc.error(
                "start",
                f"the robot (body radius {r:g} m) at ({start[0]:g}, {start[1]:g}) overlaps "
                f"{name} (centre clearance {d:.3f} m < {r:g} m)",
            )
    for j, m in enumerate(c.moving):
        d = float(m.shape_at(0.0).signed_distance(start[None])[0])
        if d < r:
            raise doc.error(
                "start", f"the robot overlaps moving_obstacles[{j}] at t = 0 (clearance {d:.3f} m)"
            )
    reach = r - c.goal_tolerance_m
    for i, w in enumerate(c.waypoints):
        for name, d in _obstacle_clearances(c.static, c.walls, w):
            if d <= 0.0 and name != "the walls":
                raise doc.error(f"waypoints[{i}]", f"({w[0]:g}, {w[1]:g}) lies inside {name}")
            if d < reach:
                raise doc.error(
                    f"waypoints[{i}]",
                    f"({w[0]:g}, {w[1]:g}) is {d:.3f} m from {name}: the robot "
                    f"(body radius {r:g} m) cannot get within goal_tolerance_m of it",
                )


def parse_course(text: str, source: str = "<string>", label: str | None = None) -> Course:
    """Validate course YAML ``text``; ``source`` is recorded in the course, ``label`` names it in errors."""
    doc = _Doc(text, label if label is not None else source)
    top = _mapping(doc, doc.data, "", _TOP_KEYS, ("format", "start", "waypoints"))
    fmt = top["format"]
    if fmt != FORMAT_VERSION or isinstance(fmt, bool):
        raise doc.error(
            "format", f"unsupported course format {quote(fmt)}; this version reads format {FORMAT_VERSION}"
        )
    stem = Path(source).stem
    base = None if source == "<string>" else Path(source).parent  # relative trajectory files
    name, description = top.get("name", stem), top.get("description", "")
    for key, v in (("name", name), ("description", description)):
        if not isinstance(v, str) or (key == "name" and not v.strip()):
            raise doc.error(key, f"expected a {'non-empty ' if key == 'name' else ''}string, got {quote(v)}")
    arena = _arena(doc, top["arena"]) if "arena" in top else None
    walls = [np.zeros((0, 4))]
    wall_materials: list[Material] = []
    if arena is not None:
        x0, y0, x1, y1 = arena
        walls.append(np.array([[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]))
        am = top["arena"].get("material")
        wall_materials += [DEFAULT if am is None else _material(doc, am, "arena.material")] * 4
    if "walls" in top:
        extra, extra_materials = _walls(doc, top["walls"])
        walls.append(extra)
        wall_materials += extra_materials
    sm = _mapping(doc, top["start"], "start", ("x", "y", "theta_deg"), ("x", "y"))
    start = np.array(
        [
            _number(doc, sm["x"], "start.x"),
            _number(doc, sm["y"], "start.y"),
            math.radians(_number(doc, sm.get("theta_deg", 0.0), "start.theta_deg")),
        ]
    )
    static_list = top.get("static_obstacles", []) or []
    moving_list = top.get("moving_obstacles", []) or []
    for key, v in (("static_obstacles", static_list), ("moving_obstacles", moving_list)):
        if not isinstance(v, list):
            raise doc.error(key, f"expected a list, got {quote(v)}")
    _overrides(doc, PlantParams(), top.get("plant"), "plant")  # validated here, applied by the plant
    sensors = _mapping(doc, top.get("sensors", {}) or {}, "sensors", _SENSORS)
    radar = sensors.get("radar", {}) or {}
    if not isinstance(radar, Mapping):
        raise doc.error("sensors.radar", f"expected a mapping of radar parameters, got {quote(radar)}")
    _overrides(doc, RadarParams(), radar, "sensors.radar")  # validated here, applied per trial
    navigation = top.get("navigation", {}) or {}
    if not isinstance(navigation, Mapping):  # its fields are checked by trials.config.resolve_config
        raise doc.error(
            "navigation",
            f"expected a mapping of navigation parameters (planner, ...), got {quote(navigation)}",
        )
    obstacle_materials = [
        _material(doc, o["material"], f"{key}[{i}].material")
        if isinstance(o, Mapping) and "material" in o else DEFAULT
        for key, items in (("static_obstacles", static_list), ("moving_obstacles", moving_list))
        for i, o in enumerate(items)
    ]  # fmt: skip
    course = Course(
        name=name,
        description=description.strip(),
        source=source,
        walls=np.vstack(walls),
        static=tuple(
            _shape(doc, s, f"static_obstacles[{i}]", relative=False, extra=("material",))
            for i, s in enumerate(static_list)
        ),
        moving=tuple(_moving(doc, m, f"moving_obstacles[{i}]", base) for i, m in enumerate(moving_list)),
        start_pose=start,
        waypoints=_points(doc, top["waypoints"], "waypoints"),
        goal_tolerance_m=_number(doc, top.get("goal_tolerance_m", 0.1), "goal_tolerance_m", positive=True),
        robot=_overrides(doc, RobotParams(), top.get("robot"), "robot"),
        plant_overrides=dict(top.get("plant") or {}),
        lidar=_overrides(doc, LidarParams(), sensors.get("lidar"), "sensors.lidar"),
        radar_overrides=dict(radar),
        arena=arena,
        navigation_overrides=dict(navigation),
        lines=dict(doc.lines),
        materials=MaterialMap(tuple(wall_materials), tuple(obstacle_materials)),
        conditions=_overrides(doc, ConditionParams(), top.get("conditions"), "conditions"),
    )
    _check_geometry(doc, course)
    return course


# ------------------------------------------------------------------------------------ shipped courses


def _shipped_dir() -> Any:
    return resources.files("omniant").joinpath("courses")


def _shipped_names() -> list[str]:
    return sorted(p.name[: -len(".yaml")] for p in _shipped_dir().iterdir() if p.name.endswith(".yaml"))


def load_course(name_or_path: str | Path) -> Course:
    """Load a shipped course by bare name (``"course1"``) or a course file by path."""
    text = str(name_or_path)
    is_path = (
        isinstance(name_or_path, Path) or "/" in text or "\\" in text or text.endswith((".yaml", ".yml"))
    )
    if not is_path:
        names = _shipped_names()
        if text not in names:
            raise ConfigError(
                "",
                f"unknown course {text!r}{suggest(text, names)}; shipped courses: "
                f"{', '.join(names)} (or give the path of a course .yaml file)",
            )
        res = _shipped_dir().joinpath(f"{text}.yaml")
        return parse_course(res.read_text(encoding="utf-8"), source=str(res), label=f"{text}.yaml")
    return parse_course(read_text_capped(text, "course file"), source=text, label=text)


def shipped_course_file(name: str) -> Any:
    """The file (a ``Traversable``, on disk for an installed package) of shipped course ``name``."""
    names = _shipped_names()
    if name not in names:
        raise ConfigError(
            "", f"unknown course {name!r}{suggest(name, names)}; shipped courses: {', '.join(names)}"
        )
    return _shipped_dir().joinpath(f"{name}.yaml")


def shipped_courses() -> list[tuple[str, str]]:
    """``(name, one-line description)`` of every shipped course, sorted by name."""
    out = []
    for name in _shipped_names():
        course = load_course(name)
        out.append((name, course.description.splitlines()[0] if course.description else ""))
    return out
