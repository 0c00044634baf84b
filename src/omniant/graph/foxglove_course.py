"""``/course``: a course drawn as a ``visualization_msgs/msg/MarkerArray`` for a live view
(:mod:`omniant.graph.foxglove_feeds`).

Frame ``world`` (the course's frame, ``/ground_truth``'s). Each wall is a CUBE along it (namespace
``walls``, one id per wall). Each static obstacle is a CYLINDER (a circle) or a TRIANGLE_LIST prism
(a polygon: its side walls and its top, triangulated by ear clipping, so a non-convex one is drawn
right), in namespace ``obstacles``. Each moving obstacle is the same in ``movers``, posed where its
motion puts it at a given time, or a DELETE of its id outside its lifetime. Everything is
:data:`OBSTACLE_HEIGHT_M` tall (a display choice). The markers are built by the one ``Marker``
constructor of :mod:`omniant.rosio.messages`.
"""

from __future__ import annotations

import math
from typing import Any, Final, cast

import numpy as np

from omniant.core.types import FloatArray
from omniant.rosio.messages import (
    ColorRGBA,
    Marker,
    MarkerArray,
    Point,
    Pose,
    Quaternion,
    Vector3,
    _marker,
    header,
    quaternion_from_yaw,
)
from omniant.sim.shapes import Circle, Polygon, Shape
from omniant.sim.world import World

__all__ = ["COURSE_TOPIC", "OBSTACLE_HEIGHT_M", "WORLD_FRAME", "course_markers"]

COURSE_TOPIC: Final = "/course"
WORLD_FRAME: Final = "world"
"""The course's frame (``/ground_truth``'s ``frame_id``), the parent of ``odom``."""
OBSTACLE_HEIGHT_M: Final = 0.3
_WALL_THICKNESS_M: Final = 0.03
_WALL_COLOR: Final = (0.6, 0.6, 0.65, 1.0)
_STATIC_COLOR: Final = (0.6, 0.45, 0.25, 0.9)
_MOVING_COLOR: Final = (0.9, 0.2, 0.6, 0.9)


def _color(rgba: tuple[float, float, float, float]) -> ColorRGBA:
    return ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Pose:
    q = quaternion_from_yaw(yaw) if yaw else Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    return Pose(position=Point(x=float(x), y=float(y), z=float(z)), orientation=q)


def _triangles(v: FloatArray) -> list[tuple[int, int, int]]:
    """Ear-clipping triangulation of a simple counter-clockwise polygon (vertex indices)."""
    idx = list(range(len(v)))
    out: list[tuple[int, int, int]] = []

    def cross(o: FloatArray, a: FloatArray, b: FloatArray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    while len(idx) > 3:
        for k in range(len(idx)):
            i, j, m = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            if cross(v[i], v[j], v[m]) <= 0.0:  # a reflex (or flat) corner is no ear
                continue
            inside = any(
                cross(v[i], v[j], v[p]) >= 0.0
                and cross(v[j], v[m], v[p]) >= 0.0
                and cross(v[m], v[i], v[p]) >= 0.0
                for p in idx
                if p not in (i, j, m)
            )
            if not inside:
                out.append((i, j, m))
                idx.pop(k)
                break
        else:  # numerically degenerate: close with a fan
            break
    out.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
    return out


def _prism_points(vertices: FloatArray, height: float) -> list[Point]:
    """TRIANGLE_LIST points of the polygon ``vertices`` ``(N, 2)`` extruded from 0 to ``height``:
    its side walls and its top."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
    pts: list[Point] = []

    def p(k: int, z: float) -> Point:
        return Point(x=float(v[k, 0]), y=float(v[k, 1]), z=z)

    for a in range(len(v)):
        b = (a + 1) % len(v)
        pts += [p(a, 0.0), p(b, 0.0), p(b, height), p(a, 0.0), p(b, height), p(a, height)]
    for i, j, m in _triangles(v):
        pts += [p(i, height), p(j, height), p(m, height)]
    return pts


def _shape_marker(stamp: Any, ns: str, ident: int, shape: Shape, origin: FloatArray, rgba: Any) -> Marker:
    """The marker of ``shape`` (given relative to ``origin`` (2,), world coordinates)."""
    h = OBSTACLE_HEIGHT_M
    if isinstance(shape, Circle):
        c = origin + shape.center
        d = 2.0 * shape.radius
        return _marker(stamp, ns, ident, Marker.CYLINDER, Marker.ADD, _pose(c[0], c[1], 0.5 * h),
                       Vector3(x=d, y=d, z=h), _color(rgba))  # fmt: skip
    assert isinstance(shape, Polygon)
    m = _marker(stamp, ns, ident, Marker.TRIANGLE_LIST, Marker.ADD, _pose(origin[0], origin[1]),
                Vector3(x=1.0, y=1.0, z=1.0), _color(rgba))  # fmt: skip
    m.points = _prism_points(shape.vertices, h)
    return m


def course_markers(world: World, stamp_s: float, t: float | None = None) -> MarkerArray:
    """``/course`` of ``world`` in frame ``world`` stamped ``stamp_s``: with ``t`` None the walls and
    the static obstacles, else the moving obstacles where they are at time ``t`` (a DELETE for one
    outside its lifetime). Module docstring for the layout."""
    stamp = header(stamp_s, WORLD_FRAME)
    zero = np.zeros(2)
    markers: list[Marker] = []
    if t is None:
        for k, (x1, y1, x2, y2) in enumerate(np.asarray(world.walls, dtype=np.float64)):
            length = math.hypot(x2 - x1, y2 - y1)
            pose = _pose(
                0.5 * (x1 + x2), 0.5 * (y1 + y2), 0.5 * OBSTACLE_HEIGHT_M, math.atan2(y2 - y1, x2 - x1)
            )
            size = Vector3(x=max(length, _WALL_THICKNESS_M), y=_WALL_THICKNESS_M, z=OBSTACLE_HEIGHT_M)
            markers.append(
                _marker(stamp, "walls", k, Marker.CUBE, Marker.ADD, pose, size, _color(_WALL_COLOR))
            )
        for k, shape in enumerate(world.static_shapes):
            markers.append(_shape_marker(stamp, "obstacles", k, shape, zero, _STATIC_COLOR))
    else:
        for k, mover in enumerate(world.moving):
            if not mover.alive(t):
                gone = _marker(stamp, "movers", k, Marker.CYLINDER, Marker.DELETE, _pose(0.0, 0.0),
                               Vector3(x=0.0, y=0.0, z=0.0), _color(_MOVING_COLOR))  # fmt: skip
                markers.append(gone)
                continue
            origin = np.asarray(mover.motion.position(t), dtype=np.float64).reshape(2)
            markers.append(_shape_marker(stamp, "movers", k, mover.shape, origin, _MOVING_COLOR))
    return MarkerArray(markers=cast("list[Any]", markers))
