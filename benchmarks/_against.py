"""``--against REV``: one benchmark on the code of a git revision and on this tree, in turn.

``against(script, rev, rounds, args)`` extracts ``git archive REV src`` into a temporary folder and
runs ``script ARGS --json`` with it first on ``PYTHONPATH``, then with this tree's ``src``, each in
its own process, ``rounds`` times in turn (REV, this tree, REV, ...), and prints every row's median
for both and the median of the rounds' ratios (this tree / REV), with the load average before and
after: old and new code under the same load (``navigation_bench.py`` does the same for its scenes).
The revision's numba cache starts empty, so its first round compiles its kernels (outside the timed
parts: each benchmark warms up first). Figures, never a CI gate.
"""

from __future__ import annotations

import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

Row = tuple[str, float, str]


def against(script: str, rev: str, rounds: int, args: list[str]) -> list[Row]:
    """The rows of ``script`` for ``rev`` and this tree (module docstring): this tree's medians and,
    per row, ``"NAME: this tree / REV"`` the median ratio."""
    root = Path(__file__).resolve().parent.parent
    tar = subprocess.run(["git", "-C", str(root), "archive", rev, "src"], capture_output=True, check=True)
    out: list[Row] = []
    with tempfile.TemporaryDirectory(prefix="omniant-against-") as tmp:
        with tarfile.open(fileobj=io.BytesIO(tar.stdout)) as archive:
            archive.extractall(tmp, filter="data")
        trees = {rev: Path(tmp) / "src", "this tree": root / "src"}
        runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
        units: dict[str, str] = {}
        load0 = os.getloadavg()
        for k in range(rounds):
            for name, src in trees.items():
                env = dict(os.environ, PYTHONPATH=str(src))
                cmd = [sys.executable, str(Path(script).resolve()), *args, "--json"]
                done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
                rows = json.loads(done.stdout.strip().splitlines()[-1])
                runs[name].append({n: float(v) for n, v, _ in rows})
                units.update({n: u for n, _, u in rows})
                print(f"round {k + 1}, {name}: done (load {os.getloadavg()[0]:.2f})", flush=True)
        load1 = os.getloadavg()
    print(
        f"load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f},"
        f" after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}; {rounds} rounds of each, in turn"
    )
    base, new = runs[rev], runs["this tree"]
    for name in base[0]:
        if name not in new[0]:
            continue
        b = statistics.median(r[name] for r in base)
        n = statistics.median(r[name] for r in new)
        pairs = zip(base, new, strict=True)
        ratio = statistics.median(y[name] / x[name] if x[name] else float("nan") for x, y in pairs)
        print(f"  {name:<70} {rev}: {b:10.4f}  this tree: {n:10.4f}  ratio {ratio:.3f}  {units[name]}")
        out.append((name, n, units[name]))
        out.append((f"{name}: this tree / {rev}", ratio, "x"))
    return out
