"""World geometry: signed distance against a slow pure-Python reference, shapes, motions, scenes."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from omniant.sim.world import (
    Circle,
    MotionBatch,
    MovingObstacle,
    PathMotion,
    Polygon,
    TrajectoryMotion,
    World,
    polygon_problem,
    rectangle,
)

# ------------------------------------------------------------------------------- slow reference


def ref_point_segment(px: float, py: float, x1: float, y1: float, x2: float, y2: float) -> float:
    """Distance from a point to a closed segment, one point at a time."""
    dx, dy = x2 - x1, y2 - y1
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((px - x1) * dx + (py - y1) * dy) / length2))
    return math.hypot(px - (x1 + t * dx), py - (y1 + t * dy))


def ref_winding(px: float, py: float, verts: list[tuple[float, float]]) -> int:
    """Winding number of the closed polygon around the point (Sunday's algorithm): not a crossing count."""
    wn = 0
    n = len(verts)
    for i in range(n):
        (x1, y1), (x2, y2) = verts[i], verts[(i + 1) % n]
        is_left = (x2 - x1) * (py - y1) - (px - x1) * (y2 - y1)
        if y1 <= py < y2 and is_left > 0:
            wn += 1
        elif y2 <= py < y1 and is_left < 0:
            wn -= 1
    return wn


def ref_distance(px: float, py: float, walls: list[list[float]], shapes: list[Circle | Polygon]) -> float:
    """Distance to the nearest surface, negative if inside any solid shape."""
    best = math.inf
    inside = False
    for x1, y1, x2, y2 in walls:
        best = min(best, ref_point_segment(px, py, x1, y1, x2, y2))
    for s in shapes:
        if isinstance(s, Circle):
            r = math.hypot(px - float(s.center[0]), py - float(s.center[1]))
            best = min(best, abs(r - s.radius))
            inside = inside or r < s.radius
        else:
            verts = [(float(x), float(y)) for x, y in s.vertices]
            for i in range(len(verts)):
                (x1, y1), (x2, y2) = verts[i], verts[(i + 1) % len(verts)]
                best = min(best, ref_point_segment(px, py, x1, y1, x2, y2))
            inside = inside or ref_winding(px, py, verts) != 0
    return -best if inside else best


def ref_path_position(points: list[list[float]], speed: float, mode: str, t0: float, t: float) -> np.ndarray:
    """Walk the legs of the path one by one."""
    pts = [np.array(p, dtype=float) for p in points]
    legs = list(itertools.pairwise(pts))
    if mode == "loop":
        legs.append((pts[-1], pts[0]))
    else:
        legs = legs + [(b, a) for a, b in reversed(legs)]
    total = sum(float(np.linalg.norm(b - a)) for a, b in legs)
    s = (speed * max(t - t0, 0.0)) % total
    for a, b in legs:
        length = float(np.linalg.norm(b - a))
        if s <= length:
            return np.asarray(a + (b - a) * (s / length))
        s -= length
    return pts[0]  # pragma: no cover


# -------------------------------------------------------------------------------- random scenes


def star_polygon(rng: np.random.Generator, centre: np.ndarray, r: float) -> Polygon:
    """A random simple (star-shaped, possibly concave) polygon, vertices in random orientation."""
    n = int(rng.integers(3, 8))
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    angles += np.linspace(0, 0.3, n)  # keep them distinct
    radii = rng.uniform(0.3, 1.0, n) * r
    v = centre + np.c_[radii * np.cos(angles), radii * np.sin(angles)]
    if polygon_problem(v) is not None:
        return rectangle(centre, [r, r], 0.3)
    return Polygon(v[::-1] if rng.random() < 0.5 else v)


def random_shape(rng: np.random.Generator, centre: np.ndarray) -> Circle | Polygon:
    kind = rng.integers(3)
    if kind == 0:
        return Circle(centre, rng.uniform(0.05, 0.4))
    if kind == 1:
        return rectangle(centre, rng.uniform(0.1, 0.6, 2), rng.uniform(-np.pi, np.pi))
    return star_polygon(rng, centre, rng.uniform(0.2, 0.6))


def random_world(rng: np.random.Generator) -> World:
    walls = rng.uniform(-3, 3, (int(rng.integers(0, 5)), 4))
    static = [random_shape(rng, rng.uniform(-2.5, 2.5, 2)) for _ in range(int(rng.integers(0, 8)))]
    moving = []
    for _ in range(int(rng.integers(0, 4))):
        shape = random_shape(rng, rng.uniform(-0.2, 0.2, 2))
        if rng.random() < 0.5:
            motion: PathMotion | TrajectoryMotion = PathMotion(
                rng.uniform(-2, 2, (int(rng.integers(2, 5)), 2)),
                rng.uniform(0.05, 0.5),
                "loop" if rng.random() < 0.5 else "bounce",
                rng.uniform(0, 3),
            )
        else:
            k = int(rng.integers(1, 5))
            motion = TrajectoryMotion(np.cumsum(rng.uniform(0.5, 3, k)), rng.uniform(-2, 2, (k, 2)))
        moving.append(MovingObstacle(shape, motion))
    return World(walls, static, moving)


def world_shapes_at(w: World, t: float) -> list[Circle | Polygon]:
    return [*w.static_shapes, *w.moving_shapes_at(t)]


@pytest.mark.parametrize("seed", range(12))
def test_distance_matches_reference_on_random_scenes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    w = random_world(rng)
    n = 60
    pts = rng.uniform(-3, 3, (n, 2))
    # make sure some points fall inside shapes
    centres = [s.center if isinstance(s, Circle) else s.vertices.mean(axis=0) for s in w.static_shapes]
    if centres:
        pts[:10] = np.array(centres)[rng.integers(len(centres), size=10)] + rng.normal(0, 0.05, (10, 2))
    times = rng.uniform(0, 20, n)
    got = w.distance(pts, times)
    got_static = w.distance_static(pts)
    walls = w.walls.tolist()
    for i in range(n):
        px, py = float(pts[i, 0]), float(pts[i, 1])
        want = ref_distance(px, py, walls, world_shapes_at(w, float(times[i])))
        want_static = ref_distance(px, py, walls, list(w.static_shapes))
        assert got[i] == pytest.approx(want, abs=1e-9), (i, px, py)
        assert got_static[i] == pytest.approx(want_static, abs=1e-9)


def test_distance_scalar_time_equals_per_point_times() -> None:
    rng = np.random.default_rng(5)
    w = random_world(rng)
    while not w.moving:
        w = random_world(rng)
    pts = rng.uniform(-3, 3, (30, 2))
    np.testing.assert_allclose(w.distance(pts, 4.2), w.distance(pts, np.full(30, 4.2)))


def test_empty_world_is_infinitely_far() -> None:
    w = World(np.zeros((0, 4)))
    assert np.all(np.isinf(w.distance([[0.0, 0.0]], [0.0])))
    assert w.arena_bounds == (0.0, 0.0, 0.0, 0.0)


# ---------------------------------------------------------------------------------------- shapes


def test_inside_concave_polygon_is_negative_and_notch_positive() -> None:
    # L-shape: the unit square [0,2]x[0,2] minus [1,2]x[1,2]
    ell = Polygon(np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float))
    w = World(np.zeros((0, 4)), [ell])
    d = w.distance_static([[0.5, 0.5], [0.5, 1.5], [1.5, 1.5], [1.5, 0.8], [3.0, 0.5]])
    np.testing.assert_allclose(d, [-0.5, -0.5, 0.5, -0.2, 1.0], atol=1e-12)


def test_circle_signed_distance() -> None:
    w = World(np.zeros((0, 4)), [Circle([1.0, 1.0], 0.5)])
    np.testing.assert_allclose(w.distance_static([[1.0, 1.0], [1.0, 2.0], [1.3, 1.0]]), [-0.5, 0.5, -0.2])


def test_walls_have_no_inside() -> None:
    w = World([[0, 0, 1, 0], [1, 0, 1, 1], [1, 1, 0, 1], [0, 1, 0, 0]])  # a closed square of walls
    np.testing.assert_allclose(w.distance_static([[0.5, 0.5], [0.5, 2.0]]), [0.5, 1.0])


def test_polygon_normalised_counter_clockwise() -> None:
    cw = Polygon(np.array([[0, 0], [0, 1], [1, 1], [1, 0]], dtype=float))
    assert cw.area == pytest.approx(1.0)
    e = cw.edges()
    # counter-clockwise: the inside (centre) is to the left of every edge
    left = (e[:, 2] - e[:, 0]) * (0.5 - e[:, 1]) - (e[:, 3] - e[:, 1]) * (0.5 - e[:, 0])
    assert np.all(left > 0)


@pytest.mark.parametrize(
    ("vertices", "words"),
    [
        ([[0, 0], [1, 0]], "at least 3"),
        ([[0, 0], [1, 0], [2, 0]], "zero area"),
        ([[0, 0], [1, 1], [1, 0], [0, 1]], "intersects itself"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], "coincide"),
    ],
)
def test_degenerate_polygons_rejected(vertices: list[list[float]], words: str) -> None:
    problem = polygon_problem(vertices)
    assert problem is not None and words in problem
    with pytest.raises(ValueError, match=words):
        Polygon(np.array(vertices, dtype=float))


def test_rectangle_corners_and_rotation() -> None:
    r = rectangle([1.0, 2.0], [0.4, 0.2], np.pi / 2)
    assert r.area == pytest.approx(0.08)
    xmin, ymin, xmax, ymax = r.bounds()
    assert (xmin, xmax) == pytest.approx((0.9, 1.1))
    assert (ymin, ymax) == pytest.approx((1.8, 2.2))


def test_circle_rejects_nonpositive_radius() -> None:
    with pytest.raises(ValueError):
        Circle([0.0, 0.0], 0.0)


# --------------------------------------------------------------------------------------- motions


def test_loop_timing_around_a_square() -> None:
    sq = [[0, 0], [1, 0], [1, 1], [0, 1]]
    m = PathMotion(np.array(sq, dtype=float), 0.5, "loop", start_time_s=1.0)
    np.testing.assert_allclose(m.position(0.0), [0, 0])  # holds before the start
    np.testing.assert_allclose(m.position(3.0), [1, 0])  # 1 m after 2 s
    np.testing.assert_allclose(m.position(6.0), [0.5, 1])
    np.testing.assert_allclose(m.position(8.0), [0, 0.5])  # closing leg back to the first point
    np.testing.assert_allclose(m.position(9.0), [0, 0], atol=1e-12)  # one lap = 4 m = 8 s
    np.testing.assert_allclose(m.velocity(8.0), [0, -0.5])
    np.testing.assert_allclose(m.velocity(0.5), [0, 0])
    assert m.length_m == pytest.approx(4.0)


def test_bounce_goes_back_and_forth() -> None:
    m = PathMotion(np.array([[0, 0], [2, 0]], dtype=float), 1.0, "bounce")
    np.testing.assert_allclose(
        m.positions([1.0, 2.0, 3.0, 4.0, 5.0]), [[1, 0], [2, 0], [1, 0], [0, 0], [1, 0]]
    )
    np.testing.assert_allclose(m.velocity(1.0), [1, 0])
    np.testing.assert_allclose(m.velocity(3.0), [-1, 0])
    assert m.length_m == pytest.approx(2.0)


@pytest.mark.parametrize("seed", range(6))
def test_path_motion_matches_reference(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    pts = rng.uniform(-2, 2, (int(rng.integers(2, 6)), 2))
    mode = "loop" if seed % 2 else "bounce"
    m = PathMotion(pts, float(rng.uniform(0.05, 1.0)), mode, float(rng.uniform(0, 2)))
    times = rng.uniform(0, 60, 50)
    got = m.positions(times)
    for t, g in zip(times, got, strict=True):
        np.testing.assert_allclose(g, ref_path_position(pts.tolist(), m.speed_mps, mode, m.start_time_s, t))


def test_trajectory_interpolates_and_holds() -> None:
    m = TrajectoryMotion(np.array([1.0, 3.0, 4.0]), np.array([[0, 0], [2, 0], [2, 3]], dtype=float))
    np.testing.assert_allclose(
        m.positions([0.0, 1.0, 2.0, 3.5, 10.0]), [[0, 0], [0, 0], [1, 0], [2, 1.5], [2, 3]]
    )
    np.testing.assert_allclose(m.velocity(2.0), [1, 0])
    np.testing.assert_allclose(m.velocity(3.5), [0, 3])
    np.testing.assert_allclose(m.velocity(0.0), [0, 0])
    np.testing.assert_allclose(m.velocity(10.0), [0, 0])


def test_trajectory_rejects_unsorted_times() -> None:
    with pytest.raises(ValueError, match="increasing"):
        TrajectoryMotion(np.array([0.0, 2.0, 1.0]), np.zeros((3, 2)))


@pytest.mark.parametrize("seed", range(6))
def test_velocity_is_the_derivative_of_position(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    if seed < 4:
        motion: PathMotion | TrajectoryMotion = PathMotion(
            rng.uniform(-2, 2, (4, 2)), float(rng.uniform(0.1, 1.0)), "loop" if seed % 2 else "bounce", 0.5
        )
    else:
        motion = TrajectoryMotion(np.cumsum(rng.uniform(0.5, 2, 6)), rng.uniform(-2, 2, (6, 2)))
    h = 1e-6
    checked = 0
    for t in rng.uniform(0, 30, 200):
        fwd = (motion.position(t + h) - motion.position(t)) / h
        back = (motion.position(t) - motion.position(t - h)) / h
        if np.allclose(fwd, back, atol=1e-5):  # skip the rare sample straddling a corner
            np.testing.assert_allclose(motion.velocity(t), fwd, atol=1e-5)
            checked += 1
    assert checked > 150
    np.testing.assert_allclose(
        motion.velocities(np.array([1.0, 2.0])), [motion.velocity(1.0), motion.velocity(2.0)]
    )


def test_path_motion_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        PathMotion(np.array([[0.0, 0.0]]), 1.0)
    with pytest.raises(ValueError):
        PathMotion(np.array([[0.0, 0.0], [0.0, 0.0]]), 1.0)
    with pytest.raises(ValueError):
        PathMotion(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.0)


# ---------------------------------------------------------------------------------------- scenes


def test_scene_owners_velocities_and_geometry() -> None:
    walls = np.array([[-1, -1, 3, -1], [-1, 1, 3, 1]], dtype=float)
    static = [
        rectangle([0.5, 0.0], [0.2, 0.2]),
        Circle([1.5, 0.5], 0.1),
        rectangle([2.0, 0.0], [0.2, 0.4], 0.5),
    ]
    moving = [
        MovingObstacle(
            Circle([0.0, 0.0], 0.1), PathMotion(np.array([[1.0, -0.8], [1.0, 0.8]]), 0.1, "bounce")
        ),
        MovingObstacle(
            rectangle([0, 0], [0.1, 0.1]),
            TrajectoryMotion(np.array([0.0, 10.0]), np.array([[2.5, 0.5], [2.5, -0.5]])),
        ),
    ]
    w = World(walls, static, moving)
    t = 3.0
    sc = w.scene_at(t)
    assert sc.segments.shape == (2 + 4 + 4 + 4, 4)
    np.testing.assert_array_equal(sc.segment_obstacle, [-1, -1, 0, 0, 0, 0, 2, 2, 2, 2, 4, 4, 4, 4])
    np.testing.assert_array_equal(sc.circle_obstacle, [1, 3])
    np.testing.assert_allclose(sc.circles[1], [1.0, -0.8 + 0.3, 0.1])
    np.testing.assert_allclose(sc.circle_velocity, [[0, 0], [0, 0.1]])
    np.testing.assert_allclose(sc.segment_velocity[:10], 0.0)
    np.testing.assert_allclose(sc.segment_velocity[10:], [[0, -0.1]] * 4)
    # the scene's surfaces give the same unsigned distance as the world (outside every shape)
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 3, (40, 2))
    d = w.distance(pts, t)
    for p, dist in zip(pts, d, strict=True):
        seg = min(ref_point_segment(p[0], p[1], *s) for s in sc.segments)
        circ = min(abs(math.hypot(p[0] - c[0], p[1] - c[1]) - c[2]) for c in sc.circles)
        assert abs(dist) == pytest.approx(min(seg, circ), abs=1e-12)


def test_scene_of_static_world_is_constant() -> None:
    w = World([[0, 0, 1, 0]], [Circle([0.5, 0.5], 0.1)])
    a, b = w.scene_at(0.0), w.scene_at(7.0)
    np.testing.assert_array_equal(a.segments, b.segments)
    np.testing.assert_array_equal(a.circles, b.circles)
    assert a.segment_obstacle.tolist() == [-1]


def test_bounds_and_moving_shapes() -> None:
    moving = [
        MovingObstacle(
            Circle([0.0, 0.0], 0.2), PathMotion(np.array([[1.0, -2.0], [1.0, 2.0]]), 0.5, "bounce")
        )
    ]
    w = World([[-1, -1, 4, -1]], [rectangle([3.0, 0.0], [1.0, 1.0])], moving)
    assert w.arena_bounds == pytest.approx((-1.0, -2.2, 4.0, 2.2))
    shape = w.moving_shapes_at(2.0)[0]
    assert isinstance(shape, Circle)
    np.testing.assert_allclose(shape.center, [1.0, -1.0])


# ------------------------------------------------------------------------- culling and fast paths


def random_cluster(rng: np.random.Generator, w: World) -> tuple[np.ndarray, np.ndarray]:
    """A trial-like query: up to 50 points close together (sometimes inside or on a shape, sometimes
    spread), with times over about one control period (sometimes one scalar time)."""
    n = int(rng.choice([1, 2, 7, 50]))
    spread = float(rng.choice([0.0, 1e-3, 0.01, 0.03, 0.2, 2.0]))
    shapes = world_shapes_at(w, 5.0)
    where = rng.random()
    if shapes and where < 0.4:  # near a shape's centre, often inside it
        s = shapes[int(rng.integers(len(shapes)))]
        centre = s.center if isinstance(s, Circle) else s.vertices.mean(axis=0)
    elif shapes and where < 0.6:  # near a polygon vertex or a circle's rim: boundaries
        s = shapes[int(rng.integers(len(shapes)))]
        centre = s.center + np.array([s.radius, 0.0]) if isinstance(s, Circle) else s.vertices[0]
    else:
        centre = rng.uniform(-3, 3, 2)
    pts = centre + rng.uniform(-spread, spread, (n, 2))
    times = 5.0 + np.cumsum(rng.uniform(0.0, 0.004, n))
    if rng.random() < 0.3:
        rng.shuffle(times)  # the kernel must not assume sorted times
    return pts, times


@pytest.mark.parametrize("seed", range(40))
def test_culled_distance_equals_unculled(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    w = random_world(rng)
    for _ in range(25):
        pts, times = random_cluster(rng, w)
        np.testing.assert_array_equal(w.distance(pts, times), w.distance(pts, times, cull=False))
        np.testing.assert_array_equal(w.distance(pts, 5.0), w.distance(pts, 5.0, cull=False))
        np.testing.assert_array_equal(w.distance_static(pts), w.distance_static(pts, cull=False))


@pytest.mark.parametrize("seed", range(12))
def test_culled_distance_matches_reference_on_clusters(seed: int) -> None:
    rng = np.random.default_rng(2000 + seed)
    w = random_world(rng)
    walls = w.walls.tolist()
    negative = 0
    for _ in range(8):
        pts, times = random_cluster(rng, w)
        got = w.distance(pts, times)
        for i in range(pts.shape[0]):
            px, py = float(pts[i, 0]), float(pts[i, 1])
            want = ref_distance(px, py, walls, world_shapes_at(w, float(times[i])))
            assert got[i] == pytest.approx(want, abs=1e-9), (i, px, py)
            negative += want < 0
    assert negative or not world_shapes_at(w, 5.0)  # the clusters do reach inside shapes


def test_culled_distance_keeps_inside_of_a_big_polygon_and_circle() -> None:
    # c deep inside: far from every boundary, so insideness comes from c alone
    big = rectangle([0.0, 0.0], [4.0, 2.0], 0.3)
    w = World([[-5, -5, 5, -5]], [big, Circle([3.0, 3.0], 1.5)])
    for centre in ([0.2, 0.1], [3.1, 2.9], [0.0, 3.0]):
        pts = np.asarray(centre) + np.c_[np.linspace(0, 0.02, 50), np.linspace(0, 0.01, 50)]
        got = w.distance_static(pts)
        want = [ref_distance(x, y, w.walls.tolist(), list(w.static_shapes)) for x, y in pts]
        np.testing.assert_allclose(got, want, atol=1e-12)
        np.testing.assert_array_equal(got, w.distance_static(pts, cull=False))
    assert np.all(w.distance_static([[0.2, 0.1]]) < 0) and np.all(w.distance_static([[0.0, 3.0]]) > 0)


def test_moving_obstacle_passing_through_a_cluster() -> None:
    # a bin (r 0.05) sweeping across the points (x 0 .. 0.01) within the period: the culled query
    # must keep it, and its inside; its centre runs from x = -0.1 (t = 0.45) to x = 0.096 (t = 0.548)
    bin_ = MovingObstacle(
        Circle([0.0, 0.0], 0.05), PathMotion(np.array([[-1.0, 0.0], [1.0, 0.0]]), 2.0, "bounce")
    )
    w = World([[-2, -1, 2, -1]], [Circle([0.0, 0.6], 0.1)], [bin_])
    pts = np.c_[np.linspace(0, 0.01, 50), np.zeros(50)]
    times = 0.45 + np.arange(50) * 0.002
    got = w.distance(pts, times)
    np.testing.assert_array_equal(got, w.distance(pts, times, cull=False))
    want = [
        ref_distance(x, y, w.walls.tolist(), world_shapes_at(w, t))
        for (x, y), t in zip(pts, times, strict=True)
    ]
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.any(got < 0) and np.any(got > 0)


# --------------------------------------------------------------------------- scalar / batch motions


def corner_times(m: PathMotion | TrajectoryMotion) -> np.ndarray:
    """Times at which the motion passes a vertex (or a sample), where right derivatives matter."""
    if isinstance(m, TrajectoryMotion):
        return m.times.copy()
    legs = np.diff(np.vstack([m.points, m.points[:1]]) if m.mode == "loop" else m.points, axis=0)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(legs[:, 0], legs[:, 1]))])
    if m.mode == "bounce":
        cum = np.concatenate([cum, 2 * cum[-1] - cum[-2::-1]])
    return m.start_time_s + np.concatenate([cum, cum + cum[-1]]) / m.speed_mps


@pytest.mark.parametrize("seed", range(8))
def test_scalar_state_matches_vectorised_motion(seed: int) -> None:
    rng = np.random.default_rng(300 + seed)
    motion: PathMotion | TrajectoryMotion
    if seed < 6:
        mode = "loop" if seed % 2 else "bounce"
        motion = PathMotion(
            rng.uniform(-2, 2, (int(rng.integers(2, 6)), 2)), float(rng.uniform(0.05, 1)), mode, 1.0
        )
    else:
        motion = TrajectoryMotion(np.cumsum(rng.uniform(0.5, 2, 5)), rng.uniform(-2, 2, (5, 2)))
    times = np.concatenate([rng.uniform(-1, 40, 200), corner_times(motion), [0.0, 1.0]])
    pos, vel = motion.positions(times), motion.velocities(times)
    for t, p, v in zip(times, pos, vel, strict=True):
        x, y, vx, vy = motion.state(float(t))
        np.testing.assert_allclose([x, y], p, atol=1e-12)
        np.testing.assert_allclose([vx, vy], v, atol=1e-12, err_msg=f"t = {t}")


def test_motion_batch_equals_single_motions_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    one_leg = [
        PathMotion(rng.uniform(-2, 2, (2, 2)), float(rng.uniform(0.05, 1)), "bounce", float(s))
        for s in (0, 2)
    ]
    mixed = [
        *one_leg,
        PathMotion(rng.uniform(-2, 2, (3, 2)), 0.3, "loop"),
        TrajectoryMotion([0.0, 4.0], [[0, 0], [1, 2]]),
    ]
    times = rng.uniform(0, 30, 50)
    for motions in (one_leg, mixed):
        x, y = MotionBatch(tuple(motions)).positions_xy(times)
        for k, m in enumerate(motions):
            mx, my = m.positions_xy(times)
            np.testing.assert_array_equal(x[k], mx)
            np.testing.assert_array_equal(y[k], my)


# ----------------------------------------------------------------------------------- scenes, again


@pytest.mark.parametrize("seed", range(10))
def test_scene_matches_shapes_at_time_on_random_worlds(seed: int) -> None:
    rng = np.random.default_rng(400 + seed)
    w = random_world(rng)
    t = float(rng.uniform(0, 20))
    sc = w.scene_at(t)
    n_static = len(w.static_shapes)
    segs, seg_owner, seg_vel = [*w.walls.tolist()], [-1] * len(w.walls), [[0.0, 0.0]] * len(w.walls)
    circs: list[list[float]] = []
    circ_owner: list[int] = []
    circ_vel: list[list[float]] = []
    shapes = [(s, i, np.zeros(2)) for i, s in enumerate(w.static_shapes)]
    shapes += [(m.shape_at(t), n_static + j, m.motion.velocity(t)) for j, m in enumerate(w.moving)]
    for shape, owner, vel in [x for x in shapes if isinstance(x[0], Polygon)]:
        assert isinstance(shape, Polygon)
        segs += shape.edges().tolist()
        seg_owner += [owner] * len(shape.vertices)
        seg_vel += [list(vel)] * len(shape.vertices)
    for shape, owner, vel in [x for x in shapes if isinstance(x[0], Circle)]:
        assert isinstance(shape, Circle)
        circs.append([*shape.center, shape.radius])
        circ_owner.append(owner)
        circ_vel.append(list(vel))
    np.testing.assert_allclose(sc.segments, np.array(segs).reshape(-1, 4), atol=1e-12)
    np.testing.assert_allclose(sc.circles, np.array(circs).reshape(-1, 3), atol=1e-12)
    np.testing.assert_allclose(sc.segment_velocity, np.array(seg_vel).reshape(-1, 2), atol=1e-12)
    np.testing.assert_allclose(sc.circle_velocity, np.array(circ_vel).reshape(-1, 2), atol=1e-12)
    assert sc.segment_obstacle.tolist() == seg_owner
    assert sc.circle_obstacle.tolist() == circ_owner


def test_scenes_own_their_arrays() -> None:
    moving = [
        MovingObstacle(Circle([0.0, 0.0], 0.1), PathMotion(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.5, "bounce"))
    ]
    w = World([[0, -1, 1, -1]], [rectangle([0.5, 0.5], [0.2, 0.2])], moving)
    a = w.scene_at(1.0)
    for arr in (
        a.segments,
        a.circles,
        a.segment_velocity,
        a.circle_velocity,
        a.segment_obstacle,
        a.circle_obstacle,
    ):
        arr[...] = 99
    b = w.scene_at(1.0)
    np.testing.assert_allclose(b.circles, [[0.5, 0.0, 0.1]])
    np.testing.assert_allclose(b.circle_velocity, [[0.5, 0.0]])
    assert b.segment_obstacle.tolist() == [-1, 0, 0, 0, 0]


def test_the_distance_kernel_breaking_is_seen(monkeypatch: pytest.MonkeyPatch) -> None:
    """The default query is the compiled kernel (``sim.world_kernels``), ``cull=False`` its numpy
    twin: a kernel off by a hair (the points moved by 1e-12 m) no longer gives the twin's bytes."""
    from omniant.sim import world_kernels

    rng = np.random.default_rng(1000)
    w = random_world(rng)
    clusters = [random_cluster(rng, w) for _ in range(40)]
    for pts, times in clusters:  # the real kernel: the twin's bytes
        assert w.distance(pts, times).tobytes() == w.distance(pts, times, cull=False).tobytes()
    real = world_kernels.distance

    def shifted(px: np.ndarray, *args: object) -> None:
        real(px + 1e-12, *args)

    monkeypatch.setattr(world_kernels, "distance", shifted)
    assert any(
        w.distance(pts, times).tobytes() != w.distance(pts, times, cull=False).tobytes()
        for pts, times in clusters
    )


def test_a_point_a_hair_below_a_vertex_line_is_not_inside_the_boxes_beside_it() -> None:
    # cluttered world 0: boxes [a, a + 0.15] x [-0.15, 0] on the +x ray of a robot at the origin that
    # drifted 6e-22 m below y = 0. Heights relative to each edge's start (``y - ay``) round that to
    # 0.15 against the edge from -0.15 but keep it below the edge from 0: one crossing per box, and
    # the robot read as inside a box 4.8 m away (a collision at 0.1 s). Compared with y itself the
    # two edges agree; the static box and a moving one (its own frame) alike, kernel and twin alike.
    corners = ([0.0, -0.15], [0.15, -0.15], [0.15, 0.0], [0.0, 0.0])
    boxes = [Polygon(np.array(corners) + np.array([a, 0.0])) for a in (1.05, 4.8)]
    mover = MovingObstacle(
        Polygon(np.array([[0.0, -0.15], [0.15, -0.15], [0.15, 0.0], [0.0, 0.0]])),
        PathMotion(np.array([[2.4, 0.0], [2.4, 1.0]]), 0.1, start_time_s=10.0),  # at (2.4, 0) until 10 s
    )
    world = World(np.zeros((0, 4)), boxes, [mover])
    pts = np.array([[1.666e-6, -6.32e-22], [8.265e-6, -3.14e-21], [0.5, -1e-300], [0.5, 1e-300]])
    for got in (world.distance(pts, 0.0), world.distance(pts, 0.0, cull=False)):
        assert np.all(got > 0.0), got
    np.testing.assert_array_equal(world.distance(pts, 0.0), world.distance(pts, 0.0, cull=False))
    inside = np.array([[1.1, -0.05], [4.9, -1e-20], [2.5, -0.1]])
    assert np.all(world.distance(inside, 0.0) < 0.0) and np.all(world.distance(inside, 0.0, cull=False) < 0.0)
