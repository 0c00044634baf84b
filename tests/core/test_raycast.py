"""cast_rays against a slow, obviously right reference: one ray, one primitive at a time.

Over 400 lines because the caster's hard cases (grazing, parallel, collinear, on the range limit,
beam layouts, degenerate floats) each need their own scene; they share the one reference below.

The reference uses the textbook formulas in plain Python floats (Cramer's rule for segments, the
quadratic's near root for circles) in coordinates relative to the ray origin, as the caster does
(so hit/miss decisions on u = 0, u = 1 and disc = 0 agree bit for bit), the same unit directions as the caster
(``np.cos``/``np.sin`` of the angles: the ray definition, not the thing under test), and keeps the
first primitive with the strictly smallest distance, so ties go to the lower index.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniant.core.raycast import Method, RayFan, cast_rays
from omniant.core.types import Scene

METHODS: tuple[Method, ...] = ("interval", "dense")
INF = math.inf


make_scene = Scene.from_primitives


def ref_segment(ox: float, oy: float, dx: float, dy: float, seg: np.ndarray) -> float:
    x1, y1, x2, y2 = (float(v) for v in seg)
    wx, wy = x1 - ox, y1 - oy  # p - o
    qx, qy = x2 - ox, y2 - oy  # q - o
    sx, sy = qx - wx, qy - wy  # q - p
    den = dx * sy - dy * sx
    if den == 0.0:  # parallel: a hit only if the segment lies on the ray's line
        if wx * dy - wy * dx == 0.0 and qx * dy - qy * dx == 0.0:
            tp, tq = wx * dx + wy * dy, qx * dx + qy * dy
            if max(tp, tq) >= 0.0:
                return max(min(tp, tq), 0.0)
        return INF
    t = (wx * sy - wy * sx) / den
    u = (wx * dy - wy * dx) / den
    return t if t >= 0.0 and 0.0 <= u <= 1.0 else INF


def ref_circle(ox: float, oy: float, dx: float, dy: float, circ: np.ndarray) -> float:
    cx, cy, r = (float(v) for v in circ)
    fx, fy = ox - cx, oy - cy
    c = fx * fx + fy * fy - r * r
    if c <= 0.0:  # origin inside or on the disc
        return 0.0
    b = dx * fx + dy * fy
    disc = b * b - c
    if disc < 0.0:
        return INF
    t0 = -b - math.sqrt(disc)
    return t0 if t0 >= 0.0 else INF


def ref_distances(origin: np.ndarray, dx: float, dy: float, scene: Scene) -> list[float]:
    ox, oy = float(origin[0]), float(origin[1])
    out = [ref_segment(ox, oy, dx, dy, s) for s in scene.segments]
    out += [ref_circle(ox, oy, dx, dy, c) for c in scene.circles]
    return out


def ref_cast(
    origin: np.ndarray, angles: np.ndarray, scene: Scene, max_range: float
) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(angles, dtype=np.float64)
    dxs, dys = np.cos(a), np.sin(a)
    ranges, index = [], []
    for dx, dy in zip(dxs.tolist(), dys.tolist(), strict=True):
        best, best_j = INF, -1
        for j, t in enumerate(ref_distances(origin, dx, dy, scene)):
            if t < best:
                best, best_j = t, j
        if best > max_range:
            best, best_j = INF, -1
        ranges.append(best)
        index.append(best_j)
    return np.array(ranges), np.array(index, dtype=np.int64)


def check_against_reference(origin: np.ndarray, angles: np.ndarray, scene: Scene, max_range: float) -> None:
    r_ref, i_ref = ref_cast(origin, angles, scene, max_range)
    results = {meth: cast_rays(origin, angles, scene, max_range, method=meth) for meth in METHODS}
    results["auto"] = cast_rays(origin, angles, scene, max_range)
    for meth, (r, i) in results.items():
        assert r.shape == angles.shape and i.shape == angles.shape, meth
        assert r.dtype == np.float64 and i.dtype == np.int64, meth
        np.testing.assert_allclose(r, r_ref, rtol=1e-12, atol=1e-12, err_msg=meth)
        np.testing.assert_array_equal(i, i_ref, err_msg=meth)
    # the strategies evaluate the same formulas: bit-identical (the compiled "auto" too), up to the
    # sign of a zero range (a beam from a point on a segment: numpy's own minimum and maximum give
    # -0.0 or 0.0 depending on the array's layout, so the two numpy strategies differ there)
    for meth in ("dense", "auto"):
        np.testing.assert_array_equal(results[meth][0], results["interval"][0], err_msg=meth)
        np.testing.assert_array_equal(results[meth][1], results["interval"][1], err_msg=meth)


def random_scene(rng: np.random.Generator, n_boxes: int, n_segments: int, n_circles: int) -> Scene:
    """Boxes (4 edges sharing corners), loose segments (some zero-length), circles, in [-5, 5]^2."""
    segs = []
    for _ in range(n_boxes):
        cx, cy = rng.uniform(-4.0, 4.0, 2)
        w, h = rng.uniform(0.1, 1.5, 2)
        x0, y0, x1, y1 = cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2
        segs += [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]
    loose = rng.uniform(-5.0, 5.0, (n_segments, 4))
    if n_segments:
        loose[0, 2:] = loose[0, :2]  # a degenerate (point) segment
    segs += loose.tolist()
    circles = np.column_stack((rng.uniform(-4.0, 4.0, (n_circles, 2)), rng.uniform(0.05, 0.8, n_circles)))
    return make_scene(segs, circles)


@pytest.mark.parametrize("seed", range(12))
def test_random_scenes_match_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    scene = random_scene(
        rng,
        n_boxes=int(rng.integers(0, 6)),
        n_segments=int(rng.integers(0, 8)),
        n_circles=int(rng.integers(0, 5)),
    )
    origin = rng.uniform(-3.0, 3.0, 2)
    max_range = [1.0, 2.5, 4.0, INF][seed % 4]
    # sorted LIDAR-like beams at an arbitrary yaw (several turns away), then unsorted ones
    sorted_angles = rng.uniform(-50.0, 50.0) + np.linspace(-2.1, 2.1, 241)
    check_against_reference(origin, sorted_angles, scene, max_range)
    check_against_reference(origin, rng.uniform(-10.0, 10.0, 150), scene, max_range)


def test_beams_spanning_several_turns_and_duplicates() -> None:
    rng = np.random.default_rng(42)
    scene = random_scene(rng, 4, 4, 3)
    angles = np.concatenate((np.linspace(-3 * np.pi, 3 * np.pi, 301), [0.5, 0.5, 0.5]))
    check_against_reference(np.array([0.2, -0.1]), angles, scene, 6.0)


@pytest.mark.parametrize("seed", range(6))
def test_rays_grazing_endpoints_and_tangent_to_circles(seed: int) -> None:
    """Beams aimed exactly at every segment endpoint and along every circle tangent, and their
    floating-point neighbours: the hit/miss decision sits on u = 0, u = 1 or disc = 0."""
    rng = np.random.default_rng(100 + seed)
    scene = random_scene(rng, 4, 5, 4)
    origin = rng.uniform(-2.0, 2.0, 2)
    pts = np.concatenate((scene.segments[:, :2], scene.segments[:, 2:]))
    aims = [np.arctan2(pts[:, 1] - origin[1], pts[:, 0] - origin[0])]
    e = scene.circles[:, :2] - origin
    dist = np.hypot(e[:, 0], e[:, 1])
    outside = dist > scene.circles[:, 2]
    half = np.arcsin(scene.circles[outside, 2] / dist[outside])
    bearing = np.arctan2(e[outside, 1], e[outside, 0])
    aims += [bearing + half, bearing - half]
    base = np.concatenate(aims)
    angles = np.concatenate((base, np.nextafter(base, np.inf), np.nextafter(base, -np.inf)))
    angles = np.concatenate((angles, base + 1e-12, base - 1e-12))
    check_against_reference(origin, angles, scene, 8.0)
    check_against_reference(origin, np.sort(angles), scene, 8.0)


def test_grazing_a_box_corner_goes_to_the_lower_index() -> None:
    # box [1,2]x[-0.5,0.5]; the beam at 45 deg from (0.5,-1) passes exactly through (1,-0.5)
    box = [[1, -0.5, 2, -0.5], [2, -0.5, 2, 0.5], [2, 0.5, 1, 0.5], [1, 0.5, 1, -0.5]]
    scene = make_scene(box)
    origin = np.array([0.0, 0.0])
    angles = np.array([0.0, np.arctan2(-0.5, 1.0), np.arctan2(0.5, 1.0)])
    check_against_reference(origin, angles, scene, 5.0)
    r, i = cast_rays(origin, angles, scene, 5.0)
    assert r[0] == 1.0 and i[0] == 3


def test_axis_aligned_exact_distances() -> None:
    # wall x = 3 from y=-1..1, a circle ahead on the left, a tangent circle
    scene = make_scene([[3.0, -1.0, 3.0, 1.0]], [[0.0, 2.0, 0.5], [2.0, -1.0, 1.0]])
    origin = np.array([0.0, 0.0])
    for meth in METHODS:
        r, i = cast_rays(origin, np.array([0.0, np.pi / 2, np.pi, -np.pi / 2]), scene, 10.0, method=meth)
        # angle 0: the circle (2, -1, 1) is tangent to the x axis at (2, 0): hit at exactly 2
        assert r[0] == 2.0 and i[0] == 2
        assert r[1] == pytest.approx(1.5, abs=1e-15) and i[1] == 1
        assert r[2] == INF and i[2] == -1
        assert r[3] == INF and i[3] == -1  # the tangent circle lies below y = 0 only to y = -2


def test_parallel_and_collinear_segments() -> None:
    # all horizontal, the ray along +x (d = (1, 0) exactly): den == 0 for every pair
    segs = [
        [2.0, 0.0, 3.0, 0.0],  # collinear ahead: nearest end at 2
        [-3.0, 0.0, -2.0, 0.0],  # collinear behind: miss
        [1.0, 1e-9, 0.5, 1e-9],  # parallel, just off the line: miss
        [5.0, 0.0, 4.0, 0.0],  # collinear ahead, reversed: nearest end 4
    ]
    scene = make_scene(segs)
    origin = np.array([0.0, 0.0])
    for meth in METHODS:
        r, i = cast_rays(origin, np.array([0.0]), scene, 10.0, method=meth)
        assert r[0] == 2.0 and i[0] == 0
    # origin on a collinear segment: distance 0
    scene2 = make_scene([[-1.0, 0.0, 1.0, 0.0]])
    for meth in METHODS:
        r, i = cast_rays(origin, np.array([0.0, np.pi / 3]), scene2, 10.0, method=meth)
        assert r[0] == 0.0 and i[0] == 0
        assert r[1] == 0.0 and i[1] == 0  # crossing it at the origin, u in [0, 1], t = 0
    check_against_reference(origin, np.array([0.0, 0.1, -0.1]), scene, 10.0)


def test_origin_inside_or_on_a_circle_reads_zero() -> None:
    scene = make_scene([[5.0, -5.0, 5.0, 5.0]], [[0.1, 0.0, 0.5], [3.0, 0.0, 1.0]])
    angles = np.linspace(-np.pi, np.pi, 37)
    for meth in METHODS:
        r, i = cast_rays(np.zeros(2), angles, scene, 10.0, method=meth)
        assert np.all(r == 0.0) and np.all(i == 1)
        r2, i2 = cast_rays(np.array([2.0, 0.0]), angles, scene, 10.0, method=meth)  # on circle 2's rim
        assert np.all(r2 == 0.0) and np.all(i2 == 2)
    check_against_reference(np.array([2.0, 0.0]), angles, scene, 10.0)


def test_primitives_at_the_range_limit() -> None:
    # wall at exactly max_range ahead, circle whose near side is exactly max_range away
    scene = make_scene([[4.0, -1.0, 4.0, 1.0]], [[0.0, 5.0, 1.0]])
    origin = np.zeros(2)
    angles = np.array([0.0, np.pi / 2])
    for meth in METHODS:
        r, i = cast_rays(origin, angles, scene, 4.0, method=meth)
        assert r[0] == 4.0 and i[0] == 0  # the bound is inclusive
        assert r[1] == pytest.approx(4.0, abs=1e-15) and i[1] == 1
        r, i = cast_rays(origin, angles, scene, np.nextafter(4.0, 0.0), method=meth)
        assert r[0] == INF and i[0] == -1
        r, i = cast_rays(origin, angles, scene, 3.0, method=meth)
        assert np.all(r == INF) and np.all(i == -1)
    # origin placed so that many boxes straddle the range circle
    rng = np.random.default_rng(7)
    scene = random_scene(rng, 8, 6, 4)
    check_against_reference(np.array([0.3, 0.2]), np.linspace(-np.pi, np.pi, 181), scene, 3.0)


def test_empty_inputs() -> None:
    empty = make_scene()
    r, i = cast_rays(np.zeros(2), np.linspace(0, 1, 5), empty, 4.0)
    assert np.all(r == INF) and np.all(i == -1) and r.shape == (5,)
    r, i = cast_rays(np.zeros(2), np.zeros(0), make_scene([[1, 0, 1, 1]]), 4.0)
    assert r.shape == (0,) and i.shape == (0,)
    far = make_scene([[10, -1, 10, 1]], [[0, 20, 1]])
    for meth in METHODS:
        r, i = cast_rays(np.zeros(2), np.linspace(-3, 3, 50), far, 4.0, method=meth)
        assert np.all(r == INF) and np.all(i == -1)


def test_bad_arguments_raise() -> None:
    scene = make_scene([[1, 0, 1, 1]])
    with pytest.raises(ValueError, match="origin"):
        cast_rays(np.zeros(3), np.zeros(2), scene, 1.0)
    with pytest.raises(ValueError, match="max_range"):
        cast_rays(np.zeros(2), np.zeros(2), scene, -1.0)
    with pytest.raises(ValueError, match="method"):
        cast_rays(np.zeros(2), np.zeros(2), scene, 1.0, method="fast")  # type: ignore[arg-type]


def test_lidar_sized_scan_matches_reference() -> None:
    """The benchmark's shape: 682 beams over 240 deg, an arena of boxes and circles."""
    rng = np.random.default_rng(2020)
    walls = [[-5, -5, 5, -5], [5, -5, 5, 5], [5, 5, -5, 5], [-5, 5, -5, -5]]
    inner = random_scene(rng, 12, 0, 5)
    scene = make_scene(np.concatenate((walls, inner.segments)), inner.circles)
    angles = 0.4 + (np.arange(44, 726) - 384) * (2 * np.pi / 1024)
    check_against_reference(np.array([-0.5, 0.25]), angles, scene, 4.0)


coord = st.integers(-4, 4).map(float)


@settings(max_examples=60, deadline=None)
@given(
    segs=st.lists(st.tuples(coord, coord, coord, coord), max_size=6),
    circs=st.lists(st.tuples(coord, coord, st.sampled_from([0.5, 1.0, 2.0])), max_size=3),
    origin=st.tuples(coord, coord),
    targets=st.lists(st.tuples(coord, coord), min_size=1, max_size=8),
    max_range=st.sampled_from([2.0, 3.0, 5.0, INF]),
)
def test_integer_grid_degeneracies(
    segs: list[tuple[float, ...]],
    circs: list[tuple[float, ...]],
    origin: tuple[float, float],
    targets: list[tuple[float, float]],
    max_range: float,
) -> None:
    """Integer coordinates make collinear segments, shared endpoints, an origin on a segment or a
    rim, and exactly tangent rays common; beams aim at grid points and along the axes."""
    scene = make_scene(segs, circs)
    o = np.array(origin)
    tx, ty = np.array(targets).T
    angles = np.concatenate((np.arctan2(ty - o[1], tx - o[0]), [0.0, np.pi / 2, np.pi, -np.pi / 2]))
    check_against_reference(o, angles, scene, max_range)


def test_given_directions_define_the_rays() -> None:
    rng = np.random.default_rng(11)
    scene = random_scene(rng, 5, 3, 3)
    origin = np.array([0.1, -0.3])
    angles = 0.7 + (np.arange(44, 726) - 384) * (2 * np.pi / 1024)
    own = np.stack((np.cos(angles), np.sin(angles)))
    for meth in METHODS:
        r0, i0 = cast_rays(origin, angles, scene, 4.0, method=meth)
        r1, i1 = cast_rays(origin, angles, scene, 4.0, method=meth, directions=own)
        np.testing.assert_array_equal(r0, r1)
        np.testing.assert_array_equal(i0, i1)
        # beams rotated from a fixed set (what a sensor does) agree to rounding
        base = angles - 0.7
        c, s = np.cos(0.7), np.sin(0.7)
        rot = np.stack((np.cos(base) * c - np.sin(base) * s, np.sin(base) * c + np.cos(base) * s))
        r2, i2 = cast_rays(origin, angles, scene, 4.0, method=meth, directions=rot)
        np.testing.assert_allclose(r2, r0, rtol=1e-12, atol=1e-12)
        assert np.mean(i2 == i0) > 0.99
    with pytest.raises(ValueError, match="directions"):
        cast_rays(origin, angles, scene, 4.0, directions=own[:, :5])


@pytest.mark.parametrize("seed", range(6))
def test_ray_fan_matches_cast_rays_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(300 + seed)
    scene = random_scene(rng, 5, 4, 4)
    origin = rng.uniform(-2.0, 2.0, 2)
    sorted_beams = (np.arange(44, 726) - 384) * (2 * np.pi / 1024)
    for base in (sorted_beams, rng.uniform(-7.0, 7.0, 97)):  # a LIDAR fan, then any order and span
        fan = RayFan(base)
        for yaw in (0.0, rng.uniform(-np.pi, np.pi), rng.uniform(-60.0, 60.0)):
            d = fan.directions(yaw)
            np.testing.assert_allclose(d, [np.cos(yaw + base), np.sin(yaw + base)], rtol=0, atol=1e-14)
            for meth in ("auto", *METHODS):
                r0, i0 = cast_rays(origin, yaw + base, scene, 4.0, method=meth, directions=d)
                r1, i1 = fan.cast(origin, yaw, scene, 4.0, method=meth)
                np.testing.assert_array_equal(r1, r0)
                np.testing.assert_array_equal(i1, i0)
    # and the fan is right, not only consistent: against the reference
    fan = RayFan(sorted_beams)
    r, i = fan.cast(origin, 0.3, scene, 4.0)
    r_ref, i_ref = ref_cast(origin, 0.3 + sorted_beams, scene, 4.0)
    np.testing.assert_allclose(r, r_ref, rtol=1e-12, atol=1e-12)
    assert np.mean(i == i_ref) > 0.99  # rotated unit vectors agree with cos/sin to rounding only


def test_ray_fan_rejects_what_cast_rays_rejects() -> None:
    fan = RayFan(np.linspace(-1.0, 1.0, 11))
    scene = make_scene([[1.0, -1.0, 1.0, 1.0]])
    with pytest.raises(ValueError, match="max_range"):
        fan.cast(np.zeros(2), 0.0, scene, -1.0)
    with pytest.raises(ValueError, match="origin"):
        fan.cast(np.zeros(3), 0.0, scene, 1.0)
    with pytest.raises(ValueError, match="angles"):
        RayFan(np.array([0.0, np.nan]))
    r, i = fan.cast(np.zeros(2), 0.0, make_scene(), 1.0)
    assert np.all(r == INF) and np.all(i == -1)


# --- degenerate geometry the random scenes rarely produce -----------------------------------------


def test_a_segment_lying_exactly_along_an_oblique_beam() -> None:
    # p = 2 d and q = 4 d with d = (cos a, sin a): scaling by powers of two is exact, so the beam is
    # exactly parallel (den == 0.0) and both ends are exactly on its line: the hit is the nearer
    # end ahead (2 d.d), 0 when the segment spans the origin, a miss when it lies behind
    for a in (0.3, -2.2, 1.0):
        d = np.array([np.cos(a), np.sin(a)])
        for p, q in ((2 * d, 4 * d), (4 * d, 2 * d), (-2 * d, 2 * d), (-4 * d, -2 * d)):
            scene = make_scene([[*p, *q]])
            tp, tq = p[0] * d[0] + p[1] * d[1], q[0] * d[0] + q[1] * d[1]  # = 2 (d.d), etc.
            expect = max(min(tp, tq), 0.0) if max(tp, tq) >= 0 else INF
            for meth in METHODS:
                r, i = cast_rays(np.zeros(2), np.array([a]), scene, 10.0, method=meth)
                assert r[0] == expect and i[0] == (0 if expect < INF else -1), (a, p, q, meth)
            check_against_reference(np.zeros(2), np.array([a, a + 0.1]), scene, 10.0)


def test_parallel_with_one_end_on_the_line_and_the_other_off_it_by_rounding_is_a_miss() -> None:
    # the rule is "both ends exactly on the line": search (seeded) for beams where den == 0.0 but
    # the far end's cross product is not exactly 0.0 (it was rounded off the line)
    rng = np.random.default_rng(5)
    a = rng.uniform(-np.pi, np.pi, 200_000)
    dx, dy = np.cos(a), np.sin(a)
    k = rng.uniform(0.5, 3.0, a.shape[0])
    qx, qy = (1.0 + k) * dx, (1.0 + k) * dy
    sx, sy = qx - dx, qy - dy
    odd = np.flatnonzero((dx * sy - dy * sx == 0.0) & (qx * dy - qy * dx != 0.0))[:5]
    assert odd.shape[0] == 5
    for j in odd:
        scene = make_scene([[dx[j], dy[j], qx[j], qy[j]]])
        for meth in METHODS:
            r, i = cast_rays(np.zeros(2), a[j : j + 1], scene, 10.0, method=meth)
            assert r[0] == INF and i[0] == -1
        check_against_reference(np.zeros(2), a[j : j + 1], scene, 10.0)


def test_a_wall_a_few_micrometres_away_at_that_range_is_kept_by_the_cull() -> None:
    # the cull's margin has an absolute part (1e-12 m) that matters at tiny ranges: a wall exactly
    # at max_range = 10 um is still a hit, for both strategies and through a RayFan
    scene = make_scene([[1e-5, -1.0, 1e-5, 1.0]])
    angles = np.array([-0.5, 0.0, 0.5])
    for meth in METHODS:
        r, i = cast_rays(np.zeros(2), angles, scene, 1e-5, method=meth)
        assert r[1] == 1e-5 and i.tolist() == [-1, 0, -1]
        r, i = RayFan(angles).cast(np.zeros(2), 0.0, scene, 1e-5, method=meth)
        assert r[1] == 1e-5 and i.tolist() == [-1, 0, -1]


def test_casting_raises_no_floating_point_errors_whatever_the_caller_set() -> None:
    # parallel beams divide by zero and miss circles take sqrt of negatives: the caster keeps those
    # to itself even when the caller turns every floating-point error into an exception
    # (the segment at y = 1 is parallel to the beam at 0 rad and off its line: a non-zero over zero)
    scene = make_scene([[1.0, 0.0, 3.0, 0.0], [2.0, -1.0, 2.0, 1.0], [1.0, 1.0, 3.0, 1.0]], [[0.0, 3.0, 0.5]])
    angles = np.array([0.0, np.pi / 2, np.pi, -np.pi / 2, 0.3])
    fan = RayFan(angles)
    with np.errstate(all="raise"):
        for meth in ("auto", *METHODS):
            r0, _ = cast_rays(np.zeros(2), angles, scene, 10.0, method=meth)
            r1, _ = fan.cast(np.zeros(2), 0.0, scene, 10.0, method=meth)
            np.testing.assert_array_equal(r0, r1)
            assert r0[0] == 1.0


def test_ray_fan_input_contract() -> None:
    fan = RayFan([0, 1, 2])  # integers are bearings too
    assert fan.angles.dtype == np.float64 and fan.angles.tolist() == [0.0, 1.0, 2.0]
    with pytest.raises(ValueError, match="read-only"):
        fan.angles[0] = 5.0
    one = RayFan([0.25])  # a single beam is a fan
    r, i = one.cast(np.zeros(2), 0.0, make_scene([[1.0, -1.0, 1.0, 1.0]]), 5.0)
    assert r[0] == pytest.approx(1.0 / math.cos(0.25)) and i[0] == 0
    for bad in (np.zeros((2, 3)), np.float64(0.5), np.zeros(0), [0.0, np.inf]):
        with pytest.raises(ValueError, match=r"^RayFan: angles must be a non-empty finite \(N,\) array"):
            RayFan(bad)


def test_ray_fan_at_short_ranges_and_equal_numbers_of_segments_and_circles() -> None:
    # one segment and one circle (M == K), ranges under 1 m, a yaw: still cast_rays' answer
    scene = make_scene([[0.6, -1.0, 0.6, 1.0]], [[0.0, 0.4, 0.1]])
    base = np.linspace(-2.0, 2.0, 41)
    fan = RayFan(base)
    hits = dict.fromkeys((0.5, 0.65, 2.0), 0)
    for yaw in (0.0, 0.7, -1.3):
        for max_range in (0.5, 0.65, 2.0):
            r0, i0 = cast_rays(np.zeros(2), yaw + base, scene, max_range, directions=fan.directions(yaw))
            r1, i1 = fan.cast(np.zeros(2), yaw, scene, max_range)
            np.testing.assert_array_equal(r1, r0)
            np.testing.assert_array_equal(i1, i0)
            hits[max_range] += int(np.count_nonzero(i1 >= 0))
    assert all(h > 0 for h in hits.values())  # the circle at 0.3 m is in range of every max_range


def test_ray_fan_errors_quote_the_bad_value() -> None:
    fan = RayFan(np.linspace(-1.0, 1.0, 11))
    scene = make_scene([[1.0, -1.0, 1.0, 1.0]])
    with pytest.raises(
        ValueError, match=r"^cast_rays: method must be 'auto', 'interval' or 'dense', got 'fast'$"
    ):
        fan.cast(np.zeros(2), 0.0, scene, 1.0, method="fast")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^cast_rays: max_range must be >= 0, got nan$"):
        fan.cast(np.zeros(2), 0.0, scene, math.nan)
    with pytest.raises(
        ValueError, match=r"^cast_rays: origin must be \(2,\) and angles \(N,\), got \(3,\) and \(11,\)$"
    ):
        fan.cast(np.zeros(3), 0.0, scene, 1.0)


def test_beam_layouts_the_interval_search_must_sort_or_reduce() -> None:
    rng = np.random.default_rng(23)
    scene = random_scene(rng, 4, 4, 3)
    origin = np.array([0.1, -0.2])
    # two beams out of order; sorted beams spanning one and a half turns; a single beam
    for angles in (np.array([1.0, 0.0]), np.linspace(-1.0, 3.0 * np.pi, 300), np.array([0.4])):
        r_ref, i_ref = ref_cast(origin, angles, scene, 6.0)
        r, i = cast_rays(origin, angles, scene, 6.0, method="interval")
        np.testing.assert_allclose(r, r_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(i, i_ref)
        r2, i2 = RayFan(angles).cast(origin, 0.0, scene, 6.0, method="interval")
        np.testing.assert_array_equal(r2, r)
        np.testing.assert_array_equal(i2, i)


def test_a_zero_range_reads_only_what_touches_the_origin() -> None:
    scene = make_scene([[-1.0, 0.0, 1.0, 0.0], [0.5, 0.5, 0.5, 1.0]])
    for meth in METHODS:
        r, i = cast_rays(np.zeros(2), np.array([0.3, 2.0, -1.0]), scene, 0.0, method=meth)
        assert r.tolist() == [0.0, 0.0, 0.0] and i.tolist() == [0, 0, 0]
        r, i = cast_rays(np.array([0.0, 0.2]), np.array([0.3]), scene, 0.0, method=meth)
        assert r.tolist() == [INF] and i.tolist() == [-1]


# --- the compiled kernel (core.raycast_kernels) against its numpy twins ------------------------------


def _fan_cases(seed: int) -> tuple[Scene, np.ndarray, RayFan, list[float]]:
    rng = np.random.default_rng(900 + seed)
    scene = random_scene(rng, int(rng.integers(1, 8)), int(rng.integers(0, 6)), int(rng.integers(0, 5)))
    origin = rng.uniform(-3.0, 3.0, 2)
    base = (np.arange(44, 726) - 384) * (2 * np.pi / 1024) if seed % 2 == 0 else rng.uniform(-4.0, 4.0, 200)
    return scene, origin, RayFan(base), [0.0, float(rng.uniform(-np.pi, np.pi)), float(rng.uniform(-80, 80))]


@pytest.mark.parametrize("seed", range(10))
def test_the_compiled_fan_cast_equals_the_numpy_strategies_bit_for_bit(seed: int) -> None:
    """What the LIDAR and the RADAR call (``RayFan.cast``, method "auto") is the kernel; the numpy
    strategies are its twins: the same bytes, on LIDAR fans and on beams in any order."""
    scene, origin, fan, yaws = _fan_cases(seed)
    hits = 0
    for yaw in yaws:
        for max_range in (0.5, 4.0, INF):
            r0, i0 = fan.cast(origin, yaw, scene, max_range, method="interval")
            r1, i1 = fan.cast(origin, yaw, scene, max_range)
            assert r1.tobytes() == r0.tobytes() and i1.tobytes() == i0.tobytes(), (yaw, max_range)
            hits += int(np.count_nonzero(i1 >= 0))
    assert hits > 0


def test_a_broken_compiled_kernel_is_seen(monkeypatch: pytest.MonkeyPatch) -> None:
    from omniant.core import raycast_kernels

    scene, origin, fan, yaws = _fan_cases(0)
    r0, _ = fan.cast(origin, yaws[1], scene, INF, method="interval")
    assert np.isfinite(r0).sum() > 100
    real = raycast_kernels.cast

    def off(*args: object) -> None:  # the origin moved by 1e-12 m: a hair, as a bug would
        real(float(args[0]) + 1e-12, *args[1:])  # type: ignore[arg-type]

    monkeypatch.setattr(raycast_kernels, "cast", off)
    r1, _ = fan.cast(origin, yaws[1], scene, INF)
    assert r1.tobytes() != r0.tobytes()
    np.testing.assert_allclose(r1, r0, rtol=0, atol=1e-9)
