"""Every benchmark in one command: ``python benchmarks/run.py``.

Prints medians (and, with the ``bench`` extra installed, ratios against IR-SIM measured in the same
run) next to this project's targets. Targets are goals on a 2-core machine, never CI gates.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import control_bench
import drivers_bench
import lidar_bench
import mmwave_bench
import navigation_bench
import radar_bench
import transport_bench

TARGETS = {
    "scan": "LIDAR scan <= 0.15 ms",
    "cycle": "control cycle <= 0.25 ms",
    "trial": "whole trial >= 300x real time",
    "irsim": "LIDAR >= 15x faster than IR-SIM's lidar2d",
    "radar": "RADAR frame <= 0.1 ms",
    "fused": "fused cycle <= 0.3 ms",
    "matrix": "12-trial matrix, 1 seed, <= 10 s with figures",
    "scip": "682-step SCIP scan decode <= 0.2 ms",
    "tlv": "typical TLV frame parse <= 0.05 ms",
    "transport": "LaserScan round trip <= 0.5 ms median and >= 5,000 scans/s per transport",
    "navigation": "omniant preset's whole cycle <= 1 ms median, no cycle past the 100 ms period",
}


def main() -> None:
    print("== LIDAR ==")
    lidar_bench.main()
    print("\n== RADAR ==")
    radar_bench.main()
    print("\n== control cycle, whole trials, trial matrix ==")
    control_bench.main()
    print("\n== navigation: the omniant preset's cycle, next to the thesis preset's ==")
    navigation_bench.main()
    print("\n== drivers: SCIP 2.0 scan decoding ==")
    drivers_bench.main()
    print("\n== drivers: mmWave TLV frame parsing ==")
    mmwave_bench.main()
    print("\n== nodes: transports on loopback ==")
    transport_bench.main()
    print("\ntargets (2-core machine, not CI gates): " + "; ".join(TARGETS.values()))


if __name__ == "__main__":
    main()
