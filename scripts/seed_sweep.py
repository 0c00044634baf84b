"""Run the shipped courses over many seeds and print one summary line per cell.

Usage: ``python scripts/seed_sweep.py [--seeds 20] [--sensors lidar]``. Every cell is
course x {static, static+moving} x {ideal, prototype}; a trial counts as passed when it reaches the
waypoint without collision and its centre never comes within 0.2 m of an obstacle. Exit status 1 if
any trial fails. Used for the figures in docs/trials.md, which are the thesis' controller: the
sweep runs the ``thesis`` navigation preset whatever the package default is (``--planner`` chooses
another).
"""

from __future__ import annotations

import argparse
import itertools
import sys

import numpy as np

from omniant.navigation.params import PLANNERS
from omniant.sim.course import load_course
from omniant.trials.metrics import SAFE_DISTANCE_M
from omniant.trials.trial import run_trial


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 per cell (default 20)")
    parser.add_argument("--sensors", default="lidar")
    parser.add_argument(
        "--planner", choices=PLANNERS, default="thesis", help="navigation preset (default: thesis)"
    )
    args = parser.parse_args(argv)
    overrides = {"navigation": {"planner": args.planner}}
    failures = 0
    print(
        "| course | obstacles | plant | passed | min distance (min / median) m | time median s "
        "| smoothness median rad/m | final odometry error median / max mm | reverses |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, moving, plant in itertools.product(
        ("course1", "course2"), (False, True), ("ideal", "prototype")
    ):
        course = load_course(name)
        ms = [
            run_trial(
                course, sensors=args.sensors, moving=moving, seed=s, plant_preset=plant, overrides=overrides
            ).metrics
            for s in range(args.seeds)
        ]
        ok = [
            m["success"] and m["min_distance_m"] >= SAFE_DISTANCE_M and m["safe_distance_violations"] == 0
            for m in ms
        ]
        failures += ok.count(False)
        md = np.array([m["min_distance_m"] for m in ms])
        odo = np.array([m["final_odometry_error_m"] for m in ms]) * 1e3
        print(
            f"| {name} | {'static+moving' if moving else 'static'} | {plant} | {sum(ok)}/{len(ok)} "
            f"| {md.min():.3f} / {np.median(md):.3f} | {np.median([m['time_s'] for m in ms]):.1f} "
            f"| {np.median([m['smoothness'] for m in ms]):.2f} | {np.median(odo):.1f} / {odo.max():.1f} "
            f"| {sum(m['reverse_manoeuvres'] for m in ms)} |",
            flush=True,
        )
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
