"""The multi-target tracker (omniant.perception.tracking; docs/perception.md, "Tracking").

Seeded synthetic scenes with hand-known truth first (one mover, ego-motion, crossing targets,
clutter, RADAR radial velocities, track life), then the simulator's LIDAR on course 1's movers.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorFov, in_view
from omniant.core.types import Clusters
from omniant.perception.objects import lidar_objects
from omniant.perception.radar import RadarDetections
from omniant.perception.tracking import NO_VIEW, Tracker, TrackerParams, Tracks

DT = 0.1


def to_robot(world: np.ndarray, pose: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = np.atleast_2d(world) - pose[:2]
    return np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))


def observe(world: np.ndarray, pose: np.ndarray, rng: np.random.Generator, sigma: float = 0.03) -> Clusters:
    cen = to_robot(world, pose) + rng.normal(0.0, sigma, (len(world), 2))
    k = len(cen)
    return Clusters(cen, np.full(k, 0.1), np.zeros((k, 2)), np.zeros(k, dtype=bool))


def walk(seed: int, steps: int = 40):  # type: ignore[no-untyped-def]
    """A walker at 1 m/s seen by the LIDAR (3 cm noise) from a robot standing still."""
    rng = np.random.default_rng(seed)
    tr = Tracker()
    pose = np.zeros(3)
    v = np.array([0.6, -0.8])
    history = []
    for k in range(steps):
        history.append(tr.update(k * DT, pose, observe(np.array([[1.0, 1.0]]) + k * DT * v, pose, rng)))
    return history, v


def test_a_mover_gets_one_confirmed_track_with_its_velocity() -> None:
    history, v = walk(0)
    assert not history[1].confirmed.any()  # 2 hits: still tentative
    assert history[2].confirmed.all() and len(history[2]) == 1  # 3 of 4
    tracks = history[-1]
    assert len(tracks) == 1 and tracks.id.tolist() == [0] and tracks.moving[0]
    assert np.linalg.norm(tracks.position[0] - (np.array([1.0, 1.0]) + 39 * DT * v)) < 0.05
    # after convergence (2 s on), over seeds: the velocity error is a few cm/s
    errors = [np.linalg.norm(h.velocity[0] - v) for seed in range(10) for h in walk(seed)[0][20:]]
    assert float(np.mean(errors)) < 0.06 and float(np.max(errors)) < 0.15


def test_ego_motion_is_taken_out_a_static_object_seen_from_a_turning_robot_is_static() -> None:
    rng = np.random.default_rng(1)
    tr = Tracker()
    post = np.array([[2.0, 0.5]])
    for k in range(50):
        pose = np.array([0.03 * k, 0.01 * k, 0.05 * k])  # driving and turning
        tracks = tr.update(k * DT, pose, observe(post, pose, rng))
    assert len(tracks) == 1 and tracks.confirmed[0]
    assert np.linalg.norm(tracks.velocity[0]) < 0.08 and not tracks.moving[0]
    robot = tracks.clusters(pose)
    assert np.allclose(robot.centroid, to_robot(post, pose), atol=0.05)
    assert np.all(robot.velocity == 0.0) and robot.has_velocity.all()


def test_two_crossing_walkers_keep_their_ids() -> None:
    rng = np.random.default_rng(2)
    tr = Tracker()
    pose = np.zeros(3)
    a0, va = np.array([1.0, -1.5]), np.array([0.3, 1.0])
    b0, vb = np.array([2.0, -1.5]), np.array([-0.3, 1.0])  # paths cross at t = 1.67 s
    first = None
    for k in range(40):
        t = k * DT
        tracks = tr.update(t, pose, observe(np.array([a0 + t * va, b0 + t * vb]), pose, rng))
        if k == 5:
            first = {int(i): tracks.position[j].copy() for j, i in enumerate(tracks.id)}
    assert first is not None and len(tracks) == 2
    for j, i in enumerate(tracks.id):
        start = first[int(i)]
        went = tracks.velocity[j]
        # the track that started on the left still goes right, and the other left: no swap
        assert (start[0] < 1.5) == (went[0] > 0.0)
        want = va if start[0] < 1.5 else vb
        assert np.linalg.norm(went - want) < 0.15


def false_tracks_per_minute(points_per_scan: int, seed: int, **params: float) -> int:
    """Confirmed tracks in a minute at 10 Hz of clutter alone: random points over 4 x 4 m."""
    rng = np.random.default_rng(seed)
    tr = Tracker(TrackerParams(**params))  # type: ignore[arg-type]
    pose = np.zeros(3)
    confirmed: set[int] = set()
    for k in range(600):
        pts = rng.uniform((-2.0, -2.0), (2.0, 2.0), (points_per_scan, 2))
        tracks = tr.update(k * DT, pose, observe(pts, pose, rng, sigma=0.0))
        confirmed |= set(tracks.id[tracks.confirmed].tolist())
    assert len(tr.tracks()) <= 3 * points_per_scan  # nothing piles up
    return len(confirmed)


def test_clutter_that_does_not_persist_rarely_becomes_a_track() -> None:
    # three points in a row landing in each other's 0.28 m gates by chance: about once a minute
    one = [false_tracks_per_minute(1, seed) for seed in range(5)]
    assert np.mean(one) <= 2.0
    # the reason for init_speed_sigma_mps = 0.6: a wider prior widens the second hit's gate
    three = [false_tracks_per_minute(3, seed) for seed in range(3)]
    wide = [false_tracks_per_minute(3, seed, init_speed_sigma_mps=1.0) for seed in range(3)]
    assert np.mean(three) <= 10.0 and np.mean(wide) > 2.0 * np.mean(three)


def test_a_track_ends_after_its_misses_and_ids_are_never_reused() -> None:
    rng = np.random.default_rng(4)
    tr = Tracker(TrackerParams(max_misses=3))
    pose = np.zeros(3)
    post = np.array([[1.0, 0.0]])
    for k in range(5):
        tracks = tr.update(k * DT, pose, observe(post, pose, rng))
    assert tracks.confirmed.tolist() == [True]
    for k in range(5, 8):
        tracks = tr.update(k * DT, pose, Clusters())
    assert len(tracks) == 0  # three misses in a row
    tracks = tr.update(0.8, pose, observe(post, pose, rng))
    assert tracks.id.tolist() == [1] and not tracks.confirmed[0]


LIDAR_VIEW = SensorFov(0.08, 0.0, 0.0, math.radians(120.0), 3.5)  # the URG-04LX's 240 deg, ahead


def _walk_out_behind(params: TrackerParams, steps: int = 40) -> list[Tracks]:
    """A walker at 0.4 m/s passing the standing robot on its left and going on behind it, out of
    the LIDAR's 240 deg at step 17; seen (3 cm noise) only while in view."""
    rng = np.random.default_rng(7)
    tr, pose, out = Tracker(params), np.zeros(3), []
    for k in range(steps):
        w = np.array([[0.4 - 0.4 * k * DT, 0.6]])
        seen = in_view(w, pose, LIDAR_VIEW)[0]
        cl = observe(w, pose, rng) if seen else Clusters()
        out.append(tr.update(k * DT, pose, cl, view=LIDAR_VIEW))
    return out


def test_a_track_out_of_view_is_coasted_moving_then_dropped_after_max_coast_misses() -> None:
    """No cluster where the sensor cannot look is no evidence: the walker that stepped behind the
    robot keeps its track, its velocity and its moving flag for ``max_coast_misses`` updates."""
    history = _walk_out_behind(TrackerParams(max_coast_misses=20))
    first_out = next(k for k, h in enumerate(history) if h.misses.size and h.misses[0] > 0)
    assert first_out == 17, first_out  # x < 0.08 - 0.6 tan 30 deg
    for h in history[first_out : first_out + 19]:  # 19 updates out of view: still there, still moving
        assert len(h) == 1 and h.moving[0] and h.velocity[0, 0] < -0.3, (h.misses, h.velocity)
    assert len(history[first_out + 19]) == 0  # the 20th miss ends it
    # the default, 8 coasted updates
    short = _walk_out_behind(TrackerParams())
    assert len(short[first_out + 6]) == 1 and short[first_out + 6].moving[0]
    assert len(short[first_out + 7]) == 0
    # no view given (None): every track counts as in view, dropped after max_misses = 5
    tr, rng, pose = Tracker(), np.random.default_rng(7), np.zeros(3)
    for k in range(12):
        tracks = tr.update(k * DT, pose, observe(np.array([[1.0, 0.6]]), pose, rng) if k < 6 else Clusters())
    assert len(tracks) == 0


def test_a_track_in_view_without_clusters_is_dropped_after_max_misses_and_no_view_coasts() -> None:
    rng = np.random.default_rng(4)
    tr, pose, post = Tracker(TrackerParams(max_misses=3)), np.zeros(3), np.array([[1.0, 0.0]])
    for k in range(5):
        tr.update(k * DT, pose, observe(post, pose, rng), view=LIDAR_VIEW)
    for k in range(5, 8):
        tracks = tr.update(k * DT, pose, Clusters(), view=LIDAR_VIEW)
    assert len(tracks) == 0  # in view, three misses
    tr = Tracker(TrackerParams(max_misses=3))
    for k in range(5):
        tr.update(k * DT, pose, observe(post, pose, rng), view=LIDAR_VIEW)
    for k in range(5, 12):  # the LIDAR gave nothing: nothing was in view
        tracks = tr.update(k * DT, pose, Clusters(), view=NO_VIEW)
    assert len(tracks) == 1 and tracks.misses[0] == 7


def test_radar_radial_velocities_speed_up_the_velocity_estimate() -> None:
    """A target approaching along the line of sight at 0.9 m/s, seen by the RADAR only (positions
    0.15 m noisy): its radial velocity pins the approach speed within a few cycles."""
    v = np.array([-0.9, 0.0])  # inside the AWR1642 profile's unambiguous ±0.97 m/s

    def run(with_doppler: bool) -> float:
        rng = np.random.default_rng(5)
        tr = Tracker()
        pose = np.zeros(3)
        for k in range(8):
            p = np.array([[3.0, 0.2]]) + k * DT * v
            cl = observe(p, pose, rng, sigma=0.12)
            det = None
            if with_doppler:
                los = p / np.linalg.norm(p)
                det = RadarDetections(
                    points=p.copy(), doppler=np.zeros(1), radial_velocity=np.array([los[0] @ v]),
                    los=los, moving=np.ones(1, dtype=bool), snr=np.full(1, 20.0),
                )
            tracks = tr.update(k * DT, pose, cl, det, source="radar")
        return float(abs(tracks.velocity[0, 0] - v[0]))

    assert run(True) < 0.1
    assert run(False) > 2.0 * run(True)


def test_bounds_are_checked_when_the_parameters_are_built() -> None:
    with pytest.raises(ConfigError, match="confirm_hits"):
        TrackerParams(confirm_hits=5, confirm_window=4)
    with pytest.raises(ConfigError, match="lidar_sigma_m"):
        TrackerParams(lidar_sigma_m=0.0)
    with pytest.raises(ValueError, match="time went back"):
        tr = Tracker()
        tr.update(1.0, np.zeros(3), Clusters())
        tr.update(0.5, np.zeros(3), Clusters())


# --- the simulator's LIDAR: walkers among walls -----------------------------------------------------


def _sim_scene(  # type: ignore[no-untyped-def]
    seed: int, radar: bool = False, approach: float = 0.8, **params: float
):
    """A 6 x 4 m room, the robot driving along x at 0.2 m/s, a walker crossing its path at 1.2 m/s
    and one coming towards it at 0.8 m/s (0.2 m radius each); 8 s at 10 Hz. ``radar``: the AWR1642
    model's detections (ego-compensated by the true twist) add their radial velocities."""
    from omniant.core.types import Scene
    from omniant.perception.radar import RadarDetectionParams, detect_radar
    from omniant.robot.sensors import SensorLayout
    from omniant.sim.lidar import LidarModel
    from omniant.sim.radar import RadarModel

    rng = np.random.default_rng(seed)
    walls = [[-1.0, -2.0, 5.0, -2.0], [5.0, -2.0, 5.0, 2.0], [5.0, 2.0, -1.0, 2.0], [-1.0, 2.0, -1.0, -2.0]]
    starts = np.array([[2.5, -1.8], [4.5, 0.4]])
    vels = np.array([[0.0, 1.2], [-approach, 0.0]])
    lidar, model = LidarModel(), RadarModel()
    layout = SensorLayout()
    tr = Tracker(TrackerParams(**params))  # type: ignore[arg-type]
    frames = []
    for k in range(80):
        t = k * DT
        pose = np.array([0.2 * t, 0.0, 0.0])
        walkers = starts + t * vels
        still = Scene.from_primitives(walls, np.column_stack((walkers, np.full(2, 0.2))))
        scene = dataclasses.replace(still, circle_velocity=vels.copy())  # the RADAR sees them move
        clusters = lidar_objects(lidar.scan(pose, scene, t, rng), layout.lidar_mount, tr.params)
        det = None
        if radar:
            cloud = model.frame(pose, np.array([0.2, 0.0, 0.0]), scene, t, rng, frame_number=k)
            det = detect_radar(cloud, layout.radar_mount, np.array([0.2, 0.0, 0.0]), RadarDetectionParams())
        frames.append((t, pose, walkers, tr.update(t, pose, clusters, det)))
    return frames, vels


def _figures(frames, vels):  # type: ignore[no-untyped-def]
    """Purity (share of a track's walker-matched cycles on its most frequent walker), the velocity
    errors of converged walker tracks, confirmed tracks per walker, and the confirmed tracks off
    every walker that were ever flagged moving (a wall or clutter the avoidance would see move)."""
    owner: dict[int, list[int]] = {}
    errors: list[float] = []
    false_movers: set[int] = set()
    for _, _, walkers, tracks in frames:
        for j in np.flatnonzero(tracks.confirmed):
            d = np.linalg.norm(walkers - tracks.position[j], axis=1)
            w = int(d.argmin())
            if d[w] < 0.3:  # on a walker (the centroid of its visible arc: within its radius)
                owner.setdefault(int(tracks.id[j]), []).append(w)
                if tracks.age[j] >= 10:  # converged: 1 s after birth
                    errors.append(float(np.linalg.norm(tracks.velocity[j] - vels[w])))
            elif d[w] > 0.5 and tracks.moving[j]:  # clear of every walker, yet moving
                false_movers.add(int(tracks.id[j]))
    purity = sum(max(np.bincount(ws)) for ws in owner.values()) / sum(len(ws) for ws in owner.values())
    per_walker = np.bincount([int(np.bincount(ws).argmax()) for ws in owner.values()], minlength=len(vels))
    return purity, np.asarray(errors), per_walker, len(false_movers)


def _approach_error(frames, vels) -> float:  # type: ignore[no-untyped-def]
    """Median |vx error| of the approaching walker's confirmed tracks from 2 s on."""
    errors = [
        abs(tracks.velocity[j, 0] - vels[1, 0])
        for t, _, walkers, tracks in frames if t > 2.0
        for j in np.flatnonzero(tracks.confirmed)
        if np.linalg.norm(walkers[1] - tracks.position[j]) < 0.3
    ]
    return float(np.median(errors))


def test_with_the_radar_an_aliased_doppler_is_unwrapped_or_gated_never_believed() -> None:
    """The approaching walker at 1.2 m/s closes at 1.4 m/s on the robot; the AWR1642 profile's radial
    speeds wrap at ±0.97 m/s, so its detections read about +0.5 m/s (moving away). Unwrapped to the
    track's prediction, or rejected by the innovation gate, they leave the estimate as good as the
    LIDAR's (0.04-0.08 m/s); believed as they come, they pull it off by about 0.9 m/s."""
    def err(**params: float) -> float:
        return _approach_error(*_sim_scene(0, radar=True, approach=1.2, **params))

    assert err() < 0.12
    assert err(radar_unambiguous_mps=0.0) < 0.12  # the gate alone
    assert err(radial_gate_chi2=1e4) < 0.12  # the unwrapping alone
    assert err(radar_unambiguous_mps=0.0, radial_gate_chi2=1e4) > 0.5


@pytest.mark.parametrize("seed", range(3))
def test_walkers_among_walls_in_the_simulators_lidar(seed: int) -> None:
    purity, errors, per_walker, false_movers = _figures(*_sim_scene(seed))
    assert purity > 0.97
    assert per_walker.min() >= 1 and per_walker.max() <= 2  # both tracked, at most once re-born
    assert float(np.median(errors)) < 0.15 and float(np.percentile(errors, 90)) < 0.4
    assert false_movers == 0  # the room's walls never look like movers


# --- objects from a scan ------------------------------------------------------------------------------


def _scan(circles: list[list[float]], segments: list[list[float]], noise: float = 0.0, seed: int = 0):  # type: ignore[no-untyped-def]
    from omniant.core.types import Scene
    from omniant.sim.lidar import LidarModel
    from omniant.sim.params import LidarParams

    scene = Scene.from_primitives(segments, circles)
    model = LidarModel(LidarParams(noise_sigma_fraction_of_accuracy=noise))
    return model.scan(np.zeros(3), scene, 0.0, np.random.default_rng(seed))


MOUNT = np.array([0.08, 0.0, 0.0])  # the URG-04LX on the robot (robot.sensors.SensorLayout)


def test_a_post_in_front_of_a_wall_is_an_object_and_the_wall_is_not() -> None:
    scan = _scan([[1.5, 0.3, 0.1]], [[3.0, -3.0, 3.0, 3.0]])
    objects = lidar_objects(scan, MOUNT, TrackerParams())
    assert len(objects) == 1
    # the centroid of the visible arc: on the near side of the post's centre, within its radius
    assert np.linalg.norm(objects.centroid[0] - [1.5, 0.3]) < 0.1 and objects.centroid[0, 0] < 1.5
    assert 0.08 < objects.radius[0] < 0.12  # centroid 0.064 m in from the centre: the arc ends at 0.119 m


@pytest.mark.parametrize("seed", range(5))
def test_a_wall_at_a_slant_breaks_into_fragments_none_of_which_is_an_object(seed: int) -> None:
    """The URG's noise (±3 % beyond 1 m) breaks a wall seen at a grazing angle into fragments; each
    has a neighbour as near as itself, so none stands in front of its sides."""
    from omniant.perception.objects import object_clusters

    scan = _scan([], [[0.5, 0.6, 3.4, 1.3], [0.5, -0.6, 3.4, -1.3]], noise=0.5, seed=seed)
    assert len(lidar_objects(scan, MOUNT, TrackerParams())) == 0
    # the difference: linked points with no foreground test give small fragments of it
    ok = np.isfinite(scan.ranges)
    r, a = scan.ranges[ok], scan.angles[ok]
    assert len(object_clusters(np.column_stack((r * np.cos(a), r * np.sin(a))), 0.10, 0.4)) > 0


def test_objects_stop_at_their_range_and_size() -> None:
    p = TrackerParams()
    assert len(lidar_objects(_scan([[3.7, 0.0, 0.1]], []), MOUNT, p)) == 0  # beyond 3.5 m
    assert len(lidar_objects(_scan([[3.2, 0.0, 0.1]], []), MOUNT, p)) == 1
    assert len(lidar_objects(_scan([[2.0, 0.0, 0.6]], []), MOUNT, p)) == 0  # 1.2 m across: structure
    wide = TrackerParams(max_object_radius_m=1.0)
    assert len(lidar_objects(_scan([[2.0, 0.0, 0.6]], []), MOUNT, wide)) == 1
