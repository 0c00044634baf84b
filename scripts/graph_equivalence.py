"""Drive 12 simulated trials through the node graph and directly; report whether the true paths match.

    python scripts/graph_equivalence.py

Course 1 and 2 x lidar, radar, fusion x seeds 0 and 3, moving obstacles, prototype plant. The graph
run moves the plant by the wheel speeds its base node applied from ``/cmd_vel``
(``omniant.graph.nodes.graph_drive``). Exit 0 when every pair is bit-identical, 1 otherwise.
"""

from __future__ import annotations

import sys

import numpy as np

from omniant.graph.nodes import graph_drive
from omniant.sim.course import load_course
from omniant.trials import runner
from omniant.trials.config import resolve_config


def main() -> int:
    same = total = 0
    for name in ("course1", "course2"):
        course = load_course(name)
        config = resolve_config(course, "prototype")
        for sensors in ("lidar", "radar", "fusion"):
            for seed in (0, 3):
                kw = {"moving": True, "seed": seed, "sensors": sensors}
                a = runner.simulate(course, config, **kw)
                b = runner.simulate(course, config, **kw, drive=graph_drive)
                pa, pb = a.pose_true, b.pose_true
                equal = pa.shape == pb.shape and bool(np.array_equal(pa, pb))
                same, total = same + equal, total + 1
                print(f"{name} {sensors} seed {seed}: {a.end_reason} / {b.end_reason}, identical {equal}")
    print(f"{same} of {total} true paths bit-identical")
    return 0 if same == total else 1


if __name__ == "__main__":
    sys.exit(main())
