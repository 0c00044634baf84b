"""Generated cluttered worlds (omniant.sim.worlds): the automaton, the path guarantee checked against the
course's own geometry, the layout (start, goal, walls), determinism, parameter checks, a simulator run."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from omniant.core.errors import ConfigError
from omniant.sim import worlds
from omniant.sim.course import Course
from omniant.sim.worlds import (
    BARN_SETS,
    cluttered_world,
    cluttered_worlds,
    draw_field,
    filled_neighbours,
    grid_rectangles,
    random_grid,
    smooth,
    traversable,
    world_seed,
)

BODY = 0.15  # RobotParams.body_radius_m default
CLEARANCE = BODY + 0.02  # body radius + the default clearance_margin_m
DOCS = Path(__file__).resolve().parents[2] / "docs" / "courses.md"
STEP = 0.025  # independent check's grid: STEP / sqrt(2) < the 0.02 m margin


@pytest.fixture(scope="module")
def three_hundred() -> list[Course]:
    return cluttered_worlds(300, seed=0)


def field_of(course: Course) -> np.ndarray:
    """The field grid painted back from the course's rectangles (rows across y, columns along x)."""
    grid = np.zeros((30, 30), dtype=bool)
    for shape in course.static:
        x0, y0, x1, y1 = shape.bounds()
        j0, j1 = round((x0 - 0.9) / 0.15), round((x1 - 0.9) / 0.15)
        i0, i1 = round((y0 + 2.25) / 0.15), round((y1 + 2.25) / 0.15)
        grid[i0:i1, j0:j1] = True
    return grid


def clearance_map(course: Course, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Distance (len(ys), len(xs)) from grid points to the course's walls and obstacles, computed from
    the shapes' own vertices (all axis-aligned rectangles) and checked against World.distance_static."""
    px, py = np.meshgrid(xs, ys)
    x0, y0, x1, y1 = course.arena  # type: ignore[misc]
    d = np.minimum.reduce([px - x0, x1 - px, py - y0, y1 - py]).ravel()  # the arena walls, from inside
    for shape in course.static:
        v = shape.vertices  # type: ignore[union-attr]
        assert v.shape == (4, 2) and len(set(v[:, 0].round(9))) == 2 and len(set(v[:, 1].round(9))) == 2
    boxes = np.array([s.bounds() for s in course.static]).reshape(-1, 4)[:, :, None]  # (R, 4, 1)
    flat_x, flat_y = px.ravel(), py.ravel()
    for k in range(0, d.size, 8192):
        x, y = flat_x[None, k : k + 8192], flat_y[None, k : k + 8192]
        dx = np.maximum(np.maximum(boxes[:, 0] - x, x - boxes[:, 2]), 0.0)
        dy = np.maximum(np.maximum(boxes[:, 1] - y, y - boxes[:, 3]), 0.0)
        d[k : k + 8192] = np.minimum(d[k : k + 8192], np.hypot(dx, dy).min(axis=0, initial=np.inf))
    rng = np.random.default_rng(1)
    sample = rng.choice(px.size, 400, replace=False)
    pts = np.column_stack([px.ravel()[sample], py.ravel()[sample]])
    exact = course.world().distance_static(pts)
    outside = exact > 0
    np.testing.assert_allclose(d[sample][outside], exact[outside], atol=1e-9)
    out: np.ndarray = d.reshape(px.shape)
    return out


def connected(free: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    labels, _ = ndimage.label(free)  # 4-connected
    return bool(labels[a] != 0 and labels[a] == labels[b])


def route_exists(course: Course, clearance: float = BODY) -> bool:
    """Start to goal through grid points that all keep ``clearance`` from every surface: STEP apart
    from 0.4 m before the field to 0.4 m after it, 0.1 m apart in the open pen and run-out."""
    x0, y0, x1, y1 = course.arena  # type: ignore[misc]
    xs = np.concatenate([np.arange(x0 + 0.05, 0.5, 0.1), np.arange(0.5, 5.8, STEP), np.arange(5.8, x1, 0.1)])
    ys = np.arange(y0 + STEP / 2, y1, STEP)
    free = clearance_map(course, xs, ys) >= clearance

    def nearest(p: np.ndarray) -> tuple[int, int]:
        return int(np.argmin(abs(ys - p[1]))), int(np.argmin(abs(xs - p[0])))

    return connected(free, nearest(course.start_pose[:2]), nearest(course.waypoints[0]))


# ------------------------------------------------------------------------------------ the automaton


def test_one_smoothing_step_of_a_hand_built_grid() -> None:
    grid = np.array(
        [
            [0, 0, 0, 0, 0, 0],
            [0, 1, 1, 1, 0, 0],
            [0, 1, 1, 0, 0, 1],
            [0, 0, 0, 0, 0, 0],
            [0, 0, 0, 0, 0, 0],
        ],
        dtype=bool,
    )
    n = filled_neighbours(grid)
    # row 0: the three cells beyond the first row count as filled, those beyond the columns do not
    assert n[0].tolist() == [4, 5, 6, 5, 4, 3]
    assert n[4].tolist() == [3, 3, 3, 3, 3, 3]
    assert n[2, 5] == 0 and n[1, 1] == 3 and n[1, 2] == 4
    expected = np.array(
        [
            [0, 1, 1, 1, 0, 0],  # >= 5 filled neighbours: (0, 1), (0, 2), (0, 3) fill
            [0, 1, 1, 1, 0, 0],  # 2 to 4: unchanged
            [0, 1, 1, 0, 0, 0],  # the lone cell (2, 5) has 0 (<= 1): it empties
            [0, 0, 0, 0, 0, 0],
            [0, 0, 0, 0, 0, 0],  # 3 (beyond the last row): unchanged
        ],
        dtype=bool,
    )
    np.testing.assert_array_equal(smooth(grid), expected)
    np.testing.assert_array_equal(smooth(grid, 0), grid)
    np.testing.assert_array_equal(smooth(expected), smooth(grid, 2))


def test_random_fill_keeps_the_sides_filled_and_smoothing_thins_sparse_noise() -> None:
    for seed in range(20):
        raw = random_grid(np.random.default_rng(seed), 0.20)
        assert raw[0].all() and raw[-1].all()
        smoothed = smooth(raw, 4)
        assert smoothed[0].all() and smoothed[-1].all()  # a side row cell always has >= 4 filled
        assert smoothed[1:-1].mean() < raw[1:-1].mean()  # lone cells go, few are added at 0.20


def test_rectangles_cover_exactly_the_filled_cells() -> None:
    grid = np.array([[1, 1, 0, 1], [1, 1, 0, 1], [0, 1, 1, 1], [0, 0, 0, 0]], dtype=bool)
    assert grid_rectangles(grid) == [(0, 2, 0, 2), (0, 2, 3, 4), (2, 3, 1, 4)]
    for seed in range(5):
        field = draw_field(np.random.default_rng(seed), 0.25, 3, CLEARANCE, 100).grid
        painted = np.zeros_like(field, dtype=np.int64)
        rects = grid_rectangles(field)
        for i0, i1, j0, j1 in rects:
            painted[i0:i1, j0:j1] += 1
        np.testing.assert_array_equal(painted, field.astype(np.int64))  # no gaps, no overlaps
        assert len(rects) < field.sum() / 2


# --------------------------------------------------------------------------------- the path check


def test_hand_built_fields_pass_or_fail_the_path_check() -> None:
    field = np.zeros((30, 30), dtype=bool)
    field[0] = field[-1] = True
    assert traversable(field, CLEARANCE)
    field[:, 12] = True  # a wall across the field
    assert not traversable(field, CLEARANCE)
    field[14:16, 12] = False  # a 0.30 m gap: the robot's diameter, no margin
    assert not traversable(field, CLEARANCE)
    field[13:16, 12] = False  # 0.45 m
    assert traversable(field, CLEARANCE)
    assert not traversable(field, 0.23)  # needs 0.46 m


def test_a_field_without_a_path_is_redrawn() -> None:
    fill, smoothing = 0.30, 2
    seed = next(
        s
        for s in range(100)
        if not traversable(smooth(random_grid(np.random.default_rng(s), fill), smoothing), CLEARANCE)
    )
    rng = np.random.default_rng(seed)
    first = smooth(random_grid(rng, fill), smoothing)
    draws = [smooth(random_grid(rng, fill), smoothing) for _ in range(20)]
    kept = draw_field(np.random.default_rng(seed), fill, smoothing, CLEARANCE, 100)
    assert kept.attempts >= 2
    np.testing.assert_array_equal(kept.grid, draws[kept.attempts - 2])  # the same stream, drawn on
    assert not np.array_equal(kept.grid, first)
    course = cluttered_world(seed, fill=fill, smoothing=smoothing)
    np.testing.assert_array_equal(field_of(course), kept.grid)
    assert str(kept.attempts) in course.description
    assert route_exists(course)


def test_giving_up_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match=r"cluttered_world: fill: no world with a path .* in 3 draws"):
        cluttered_world(0, fill=0.5, smoothing=0, max_attempts=3)


def test_the_guaranteed_path_exists_in_the_course_geometry(three_hundred: list[Course]) -> None:
    # one world of each of BARN's 12 parameter sets, checked on a finer grid from the shapes themselves
    for course in three_hundred[:12]:
        assert route_exists(course), course.name


def test_the_check_is_not_vacuous() -> None:
    # a field the check rejects has no route keeping the body radius plus margin in the geometry either
    course = cluttered_world(5)
    closed = field_of(course)
    closed[:, 15] = True
    blocked = dataclasses.replace(course, static=worlds.field_shapes(closed))
    assert route_exists(course) and not route_exists(blocked)


# ------------------------------------------------------------------------------------------ layout


def test_start_goal_and_arena(three_hundred: list[Course]) -> None:
    for k, course in enumerate(three_hundred):
        assert course.start_pose.tolist() == [0.0, 0.0, 0.0]
        assert course.waypoints.shape == (1, 2)
        assert math.hypot(*(course.waypoints[0] - course.start_pose[:2])) == 10.0
        assert course.arena == pytest.approx((-0.9, -2.25, 10.8, 2.25))
        assert course.walls.shape == (4, 4) and not course.moving
        assert all(s.bounds()[0] >= 0.9 - 1e-9 and s.bounds()[2] <= 5.4 + 1e-9 for s in course.static)
        if k % 10:
            continue
        d = course.world().distance_static(np.vstack([course.start_pose[:2], course.waypoints]))
        assert d[0] >= 0.9 - 1e-9 and d[1] >= 0.8 - 1e-9


def test_the_walls_leave_no_way_round_the_field() -> None:
    course = cluttered_world(11)
    world = course.world()
    # beside the field, just outside it, on both sides: every such line is behind a wall
    for y in (-2.4, 2.4, -3.0, 3.0):
        path = np.array([[0.0, 0.0], [0.5, y], [5.8, y], [10.0, 0.0]])
        pts = np.vstack([np.linspace(a, b, 200) for a, b in itertools.pairwise(path)])
        assert world.distance_static(pts).min() < BODY
    # with the field filled in, nothing joins start and goal, even with the plane around the arena open
    xs, ys = np.arange(-3.0, 13.0, 0.05), np.arange(-4.5, 4.5, 0.05)
    px, py = np.meshgrid(xs, ys)
    d = world.distance_static(np.column_stack([px.ravel(), py.ravel()])).reshape(px.shape)
    in_field = (px >= 0.9) & (px <= 5.4) & (abs(py) <= 2.25)
    free = (d >= BODY) & ~in_field
    start = (int(np.argmin(abs(ys))), int(np.argmin(abs(xs))))
    goal = (int(np.argmin(abs(ys))), int(np.argmin(abs(xs - 10.0))))
    assert not connected(free, start, goal)
    assert connected(d >= BODY, start, goal)


# ------------------------------------------------------------------------------------- determinism


def test_same_seed_same_world_different_seed_different_world() -> None:
    a, b, c = cluttered_world(42), cluttered_world(42), cluttered_world(43)
    assert a.name == "cluttered-0042" and c.name == "cluttered-0043"
    assert len(a.static) == len(b.static)
    for sa, sb in zip(a.static, b.static, strict=True):
        np.testing.assert_array_equal(sa.vertices, sb.vertices)  # type: ignore[union-attr]
    assert not np.array_equal(field_of(a), field_of(c))
    assert not np.array_equal(field_of(a), field_of(cluttered_world(42, fill=0.25)))


def test_three_hundred_distinct_worlds(three_hundred: list[Course]) -> None:
    assert [c.name for c in three_hundred] == [f"cluttered-{i:04d}" for i in range(300)]
    fields = {field_of(c).tobytes() for c in three_hundred}
    assert len(fields) == 300
    again = cluttered_worlds(13, seed=0)
    assert [field_of(c).tobytes() for c in again] == [field_of(c).tobytes() for c in three_hundred[:13]]
    for i in (0, 7, 12):
        fill, smoothing = BARN_SETS[i % 12]
        one = cluttered_world(world_seed(0, i), fill=fill, smoothing=smoothing, name=f"cluttered-{i:04d}")
        assert field_of(one).tobytes() == field_of(three_hundred[i]).tobytes()
    other = cluttered_worlds(3, seed=1)
    assert all(field_of(o).tobytes() not in fields for o in other)


# -------------------------------------------------------------------------------------- parameters


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"fill": 0.6}, "fill"),
        ({"fill": -0.01}, "fill"),
        ({"fill": math.nan}, "fill"),
        ({"fill": "0.2"}, "fill"),
        ({"smoothing": -1}, "smoothing"),
        ({"smoothing": 2.0}, "smoothing"),
        ({"smoothing": True}, "smoothing"),
        ({"smoothing": 21}, "smoothing"),
        ({"clearance_margin_m": -0.01}, "clearance_margin_m"),
        ({"clearance_margin_m": 0.3}, "clearance_margin_m"),
        ({"body_radius_m": 0.0}, "body_radius_m"),
        ({"body_radius_m": 0.45}, "body_radius_m"),
        ({"body_radius_m": math.nan}, "body_radius_m"),
        ({"body_radius_m": 0.3, "clearance_margin_m": 0.2}, "clearance_margin_m"),
        ({"max_attempts": 0}, "max_attempts"),
    ],
)
def test_bad_parameters_are_named(kwargs: dict[str, object], name: str) -> None:
    with pytest.raises(ConfigError) as e:
        cluttered_world(1, **kwargs)  # type: ignore[arg-type]
    assert e.value.where == f"cluttered_world: {name}"


def test_bad_seed_and_count() -> None:
    with pytest.raises(ConfigError, match="cluttered_world: seed"):
        cluttered_world(-1)
    with pytest.raises(ConfigError, match="cluttered_world: n"):
        cluttered_worlds(-1)
    assert cluttered_worlds(0) == []
    assert len(cluttered_world(1, fill=0.0, smoothing=0).static) == 2  # only the two side rows


# ------------------------------------------------------------------------------------- simulation


def test_generated_worlds_run_in_the_simulator(three_hundred: list[Course]) -> None:
    from omniant.trials.config import resolve_config
    from omniant.trials.runner import simulate

    for course in (three_hundred[0], three_hundred[11], cluttered_world(3, fill=0.3, smoothing=2)):
        config = resolve_config(course)
        config = dataclasses.replace(config, loop=dataclasses.replace(config.loop, timeout_s=3.0))
        simulate(course, config, moving=False, seed=0)


def test_the_docs_example_runs() -> None:
    text = DOCS.read_text(encoding="utf-8")
    section = text[text.index("## Generated cluttered worlds") :]
    block = re.search(r"```python\n(.*?)```", section, flags=re.S)
    assert block is not None
    scope: dict[str, object] = {}
    exec(compile(block.group(1), "courses.md: Generated cluttered worlds", "exec"), scope)
    assert scope["course"].name == "cluttered-0042"  # type: ignore[attr-defined]
    assert len(scope["suite"]) == 24  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ a wider robot's worlds


def _vertices(course: Course) -> list[np.ndarray]:
    return [shape.vertices for shape in course.static]  # type: ignore[union-attr]


def test_worlds_for_a_wider_robot_keep_a_path_for_it_and_the_native_ones_are_unchanged() -> None:
    """``body_radius_m`` is the robot the path check keeps a way for (BARN keeps a world only if its
    robot's footprint passes): worlds for a 0.25 m body have a route keeping 0.27 m in the shapes
    themselves, some native worlds have none, and naming the native radius changes nothing."""
    native = worlds.cluttered_worlds(12)
    wide = worlds.cluttered_worlds(12, body_radius_m=0.25)
    assert all(c.robot.body_radius_m == 0.25 and "0.25 m body" in c.description for c in wide)
    assert all(route_exists(c, clearance=0.27) for c in wide)
    assert not all(route_exists(c, clearance=0.27) for c in native)
    same = worlds.cluttered_worlds(12, body_radius_m=native[0].robot.body_radius_m)
    for a, b in zip(native, same, strict=True):
        assert len(a.static) == len(b.static)
        assert all(np.array_equal(u, v) for u, v in zip(_vertices(a), _vertices(b), strict=True))
