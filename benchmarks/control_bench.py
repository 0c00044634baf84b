"""Control-cycle stages on a 682-beam scan, and whole trials in simulated seconds per wall second.

Run: ``python benchmarks/control_bench.py`` (or everything: ``python benchmarks/run.py``);
``--against REV [--rounds N]``: the control cycles of git revision ``REV`` and of this tree, each in
its own process, in turn (``benchmarks/_against.py``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _timing import median_time
from omniant.avoidance.controller import AvoidanceController
from omniant.core.sensors import SENSOR_SETS, SensorFov
from omniant.perception.clustering import cluster_points
from omniant.perception.detection import detect_lidar
from omniant.perception.fusion import fuse
from omniant.perception.radar import detect_radar
from omniant.sim.course import load_course
from omniant.sim.lidar import LidarModel
from omniant.sim.radar import RadarModel
from omniant.trials.config import resolve_config, sensor_layout
from omniant.trials.matrix import cells, default_jobs, run_matrix
from omniant.trials.report import write_reports
from omniant.trials.runner import simulate

Row = tuple[str, float, str]


def control_stages() -> list[Row]:
    """Median time of detection, clustering and avoidance for a 682-beam scan in course 2."""
    course = load_course("course2")
    config = resolve_config(course, "ideal")
    lidar = LidarModel(config.lidar)
    world = course.world(True)
    # A pose in the thick of course 2, where the 1 m gate holds several obstacles.
    pose = np.array([1.6, 0.0, 0.0])
    scan = lidar.scan(pose, world.scene_at(5.0), 5.0, np.random.default_rng(0))
    mount = lidar.mount_pose
    fov = SensorFov(float(mount[0]), float(mount[1]), float(mount[2]), np.deg2rad(120.0), 4.0)
    controller = AvoidanceController(config.avoidance, config.robot.body_radius_m, [fov])
    preferred = np.array([0.2, 0.0])
    points = detect_lidar(scan, mount, config.detection)
    clusters = cluster_points(points, config.clustering, ordered=True)

    def cycle() -> object:
        p = detect_lidar(scan, mount, config.detection)
        c = cluster_points(p, config.clustering, ordered=True)
        return controller.step(preferred, c)

    rows: list[Row] = [
        (
            "detection (682 beams)",
            median_time(lambda: detect_lidar(scan, mount, config.detection)) * 1e3,
            "ms",
        ),
        (
            f"clustering ({points.shape[0]} points -> {len(clusters)} clusters)",
            median_time(lambda: cluster_points(points, config.clustering, ordered=True)) * 1e3,
            "ms",
        ),
        ("avoidance (MDVO)", median_time(lambda: controller.step(preferred, clusters)) * 1e3, "ms"),
        ("control cycle (detection + clustering + avoidance)", median_time(cycle) * 1e3, "ms"),
    ]
    return rows


def fused_cycle() -> list[Row]:
    """The fused control cycle: LIDAR detection + clustering, RADAR detection, fusion, avoidance."""
    course = load_course("course2")
    config = resolve_config(course, "ideal")
    lidar, radar = LidarModel(config.lidar), RadarModel(config.radar)
    world = course.world(True)
    pose, twist = np.array([1.0, -0.3, 0.0]), np.array([0.2, 0.0, 0.0])
    scene = world.scene_at(6.0)
    scan = lidar.scan(pose, scene, 6.0, np.random.default_rng(0))
    cloud = radar.frame(pose, twist, scene, 6.0, np.random.default_rng(0))
    controller = AvoidanceController(
        config.avoidance, config.robot.body_radius_m, sensor_layout(config).fovs("fusion")
    )
    preferred = np.array([0.2, 0.0])
    mount, rmount = lidar.mount_pose, radar.mount_pose

    def cycle() -> object:
        c = cluster_points(detect_lidar(scan, mount, config.detection), config.clustering, ordered=True)
        det = detect_radar(cloud, rmount, twist, config.radar_detection)
        return controller.step(preferred, fuse(c, det, config.fusion).clusters)

    det = detect_radar(cloud, rmount, twist, config.radar_detection)
    return [(f"fused control cycle ({len(cloud)} RADAR points, {int(det.moving.sum())} moving)",
             median_time(cycle) * 1e3, "ms")]  # fmt: skip


def trial_matrix() -> list[Row]:
    """The whole 12-trial matrix with one seed, figures and reports included, as `omniant trials` runs it."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        rows = run_matrix(cells(SENSOR_SETS), 1, figures_dir=out / "figures", jobs=default_jobs())
        write_reports(rows, out, "prototype")
        wall = time.perf_counter() - t0
    return [
        (f"trial matrix, {len(rows)} trials x 1 seed, figures included ({default_jobs()} workers)", wall, "s")
    ]


def whole_trials() -> list[Row]:
    """Simulated seconds per wall second of whole trials (one run each, after a warm-up)."""
    rows: list[Row] = []
    for name, moving in (("course1", False), ("course2", True)):
        course = load_course(name)
        config = resolve_config(course, "prototype")
        simulate(course, config, moving=moving, seed=0)  # warm caches
        ratios = []
        for seed in range(3):
            t0 = time.perf_counter()
            trace = simulate(course, config, moving=moving, seed=seed)
            wall = time.perf_counter() - t0
            ratios.append(trace.end_time_s / wall)
        label = f"whole trial {name}{' +moving' if moving else ''} (prototype, lidar)"
        rows.append((label, float(np.median(ratios)), "x real time"))
    return rows


def main(argv: list[str] | None = None) -> list[Row]:
    import argparse
    import json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--against", metavar="REV", help="git revision REV and this tree, in turn")
    parser.add_argument("--rounds", type=int, default=3, help="with --against: rounds of each (3)")
    parser.add_argument("--json", action="store_true", help="the cycles only, as JSON on the last line")
    args = parser.parse_args(argv)
    if args.against:
        from _against import against

        return against(__file__, args.against, args.rounds, [])
    if args.json:
        rows = control_stages() + fused_cycle()
        print(json.dumps(rows))
        return rows
    rows = control_stages() + fused_cycle() + whole_trials() + trial_matrix()
    for name, value, unit in rows:
        print(f"{name:60s} {value:10.4f} {unit}")
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
