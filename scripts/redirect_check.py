"""Redirect a running emulated robot from another process and report its closest approach.

    python scripts/redirect_check.py --runs 5             # every scenario, 5 runs each (~15 min)
    python scripts/redirect_check.py --scenario robot --runs 1

Scenarios (issue 9's reproductions, in real time, each a fresh process tree on loopback):

- ``robot``: the README's example, ``omniant robot --emulate --publish zenoh`` on course 1, then
  ``omniant send-waypoint 1.0 0.5`` from another process about 5 s after the robot started;
- ``launch-zenoh`` / ``launch-dds``: ``omniant launch --emulate`` on course 1, redirected with
  ``omniant send-waypoint 0.3 0.8`` about 12 s in.

Each run prints its ground-truth minimum distance (centre to nearest surface; the body radius is
0.15 m, so below it is a collision) and the end. Exit 0 when no run collided, 1 otherwise.
"""

from __future__ import annotations

import argparse
import re
import socket
import subprocess
import sys
import time

CLI = [sys.executable, "-m", "omniant.cli"]
SCENARIOS = {
    "robot": {"goal": ("1.0", "0.5"), "after_s": 5.0},
    "launch-zenoh": {"goal": ("0.3", "0.8"), "after_s": 12.0},
    "launch-dds": {"goal": ("0.3", "0.8"), "after_s": 12.0},
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run_once(name: str, seed: int) -> tuple[float | None, str]:
    """One run: (ground-truth min distance or None if unparsed, the run's summary line)."""
    spec = SCENARIOS[name]
    if name == "launch-dds":
        domain = str(100 + _free_port() % 100)
        opts, peer = ["--transport", "dds", "--domain", domain], ["--transport", "dds", "--domain", domain]
    else:
        endpoint = f"tcp/127.0.0.1:{_free_port()}"
        opts, peer = ["--listen", endpoint], ["--connect", endpoint]
        if name == "launch-zenoh":
            opts = ["--transport", "zenoh", *opts]
    if name == "robot":
        argv = [*CLI, "robot", "--emulate", "--course", "course1", "--publish", "zenoh", *opts]
    else:
        argv = [*CLI, "launch", "--emulate", "--course", "course1", *opts]
    argv += ["--seed", str(seed), "--timeout", "60"]
    started = time.monotonic()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(max(0.0, spec["after_s"] - (time.monotonic() - started)))
        sent = subprocess.run(
            [*CLI, "send-waypoint", *spec["goal"], *peer], capture_output=True, text=True, timeout=60
        )
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    text = out + err
    m = re.search(r"min distance ([0-9.]+) m", text)
    line = next((ln for ln in out.splitlines() if "min distance" in ln), text.strip().splitlines()[-1:])
    status = f"exit {proc.returncode}, send-waypoint exit {sent.returncode}"
    return (float(m.group(1)) if m else None), f"{status}: {line}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", choices=[*SCENARIOS, "all"], default="all")
    p.add_argument("--runs", type=int, default=5)
    args = p.parse_args()
    names = list(SCENARIOS) if args.scenario == "all" else [args.scenario]
    collided = False
    for name in names:
        dists = []
        for k in range(args.runs):
            d, line = run_once(name, seed=k)
            print(f"{name} run {k}: min distance {d} m; {line}", flush=True)
            if d is not None:
                dists.append(d)
                collided |= d < 0.15
        if dists:
            lo, hi = min(dists), max(dists)
            print(f"{name}: min distance over {len(dists)} runs {lo:.3f}..{hi:.3f} m", flush=True)
    return 1 if collided else 0


if __name__ == "__main__":
    sys.exit(main())
