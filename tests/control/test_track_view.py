"""The controller's tracker knows where its sensor looks (``Tracker.update(view=...)``;
docs/perception.md, "Tracking"): a walker that passes the standing robot and goes on behind it,
out of the LIDAR's 240°, keeps its track, moving, for ``max_coast_misses`` (8) cycles; in view, a track
without clusters ends after ``max_misses``; a cycle without a scan is no evidence either."""

from __future__ import annotations

import math

import numpy as np

from omniant.control.factory import build_controller
from omniant.core.types import Scene
from omniant.sim.course import load_course
from omniant.sim.lidar import LidarModel
from omniant.trials.config import control_config, resolve_config

ROOM = [[-3.0, -3.0, 4.0, -3.0], [4.0, -3.0, 4.0, 3.0], [4.0, 3.0, -3.0, 3.0], [-3.0, 3.0, -3.0, -3.0]]
SPEED = 0.5


def _walker(t: float) -> np.ndarray:
    return np.array([1.5 - SPEED * t, 1.0])  # passes on the left at 1 m and goes on behind


def _run(cycles: int, scans: bool = True) -> list[tuple[float, np.ndarray, object]]:
    config = resolve_config(load_course("course1"), "ideal", {"navigation": {"planner": "omniant"}})
    ctl = build_controller(control_config(config), "lidar", np.array([[3.0, 0.0]]), np.zeros(3))
    lidar, rng, out = LidarModel(config.lidar), np.random.default_rng(0), []
    for k in range(cycles):
        t = k * ctl.period_s
        w = _walker(t)
        scene = Scene.from_primitives(ROOM, np.array([[w[0], w[1], 0.25]]))
        scan = lidar.scan(np.zeros(3), scene, t, rng) if scans or k < 20 else None
        ctl.observe(np.zeros(3), scan, None)
        out.append((t, w, ctl.tracks))
    return out


def _walker_track(tracks: object, w: np.ndarray) -> int | None:
    tr = tracks  # Tracks
    ok = [i for i in range(len(tr)) if tr.confirmed[i] and np.linalg.norm(tr.position[i] - w) < 0.5]  # type: ignore[attr-defined, arg-type]
    return ok[0] if ok else None


def test_a_walker_gone_behind_the_robot_keeps_its_moving_track_while_it_coasts() -> None:
    run = _run(80)
    # the cycle its last part left the LIDAR's 240 deg
    behind = [k for k, (_, w, _) in enumerate(run) if math.degrees(math.atan2(w[1], w[0] - 0.08)) > 120.0]
    first = next(k for k in behind if run[k][2].misses[_walker_track(run[k][2], run[k][1])] > 0)  # type: ignore[attr-defined, index]
    assert 3 <= first - behind[0] <= 9, (behind[0], first)  # seen in part for a few cycles more
    tid = int(run[first][2].id[_walker_track(run[first][2], run[first][1])])  # type: ignore[attr-defined, index]
    for k, (t, _, tracks) in enumerate(run[first : first + 7]):  # 7 cycles out of view
        (i,) = np.flatnonzero(tracks.id == tid)  # type: ignore[attr-defined]
        assert tracks.misses[i] == k + 1 and tracks.moving[i], (t, tracks.misses[i])  # type: ignore[attr-defined]
        assert tracks.velocity[i, 0] < -0.2, (t, tracks.velocity[i])  # type: ignore[attr-defined]
    assert not any(tid in tr.id for _, _, tr in run[first + 7 :])  # type: ignore[attr-defined]  # the 8th miss


def test_cycles_without_a_scan_coast_every_track() -> None:
    run = _run(40, scans=False)  # scans for 2 s, then none: nothing is in view (NO_VIEW)
    tid = None
    for t, w, tracks in run[20:27]:  # 7 misses, as out of view
        i = _walker_track(tracks, w)
        assert i is not None and tracks.misses[i] == round(t / 0.1) - 19, (t, tracks.misses)  # type: ignore[attr-defined]
        tid = int(tracks.id[i])  # type: ignore[attr-defined]
    assert not any(tid in tr.id for _, _, tr in run[27:])  # type: ignore[attr-defined]  # the 8th
