"""The campaign report's figures, as PNG bytes (``trials.campaign_report``).

:func:`rates_chart`: per cell, the success, collision and safe rates with their 95 % Wilson intervals
as error bars (the numbers of ``trials.stats``, not recomputed). :func:`distance_chart`: per cell, the
minimum distance of every trial (box and points; collisions marked), against the 0.2 m line.
:func:`trial_png`: a trial's figure (``trials.plot.plot_trial``) as PNG bytes.

Every figure is a ``matplotlib.figure.Figure`` made directly and drawn on the Agg canvas by
``savefig``: the process's backend is never switched and nothing is left open. The PNGs carry no
time and no software version (``metadata``), so the same numbers give the same bytes.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from omniant.trials.metrics import SAFE_DISTANCE_M
from omniant.trials.stats import RATES

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from omniant.trials.trial import TrialResult

__all__ = ["SENSOR_COLORS", "distance_chart", "png_bytes", "rates_chart", "trial_png"]

SENSOR_COLORS: dict[str, str] = {"lidar": "tab:blue", "radar": "tab:orange", "fusion": "tab:green"}
CHART_DPI = 90
TRIAL_DPI = 80
JITTER_SEED = 0
"""Seeds the vertical spread of the points of :func:`distance_chart` (the same chart every time)."""
COUNTS_UP_TO = 40
"""Cells up to which :func:`rates_chart` writes each count beside its point."""


def png_bytes(fig: Figure, dpi: int) -> bytes:
    """``fig`` as PNG bytes, without the software tag (nothing in them but the picture)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def _color(sensors: str) -> str:
    return SENSOR_COLORS.get(sensors, "tab:gray")


def _height(n_cells: int) -> float:
    return 1.6 + 0.34 * n_cells


def _by_sensors(sensors: Sequence[str]) -> dict[str, np.ndarray]:
    """The positions of each sensor set's cells: one drawing call per colour, not per cell."""
    out: dict[str, list[int]] = {}
    for i, s in enumerate(sensors):
        out.setdefault(s, []).append(i)
    return {s: np.asarray(idx) for s, idx in out.items()}


def rates_chart(cells: Sequence[Mapping[str, Any]]) -> bytes:
    """Success, collision and safe rate of each cell (``campaign_statistics(...)["cells"]``), a point
    at the rate and a bar over its 95 % Wilson interval; one panel per rate, one row per cell; the
    counts beside the points up to ``COUNTS_UP_TO`` cells (the table has them all)."""
    from matplotlib.figure import Figure

    n = len(cells)
    fig = Figure(figsize=(12, _height(n)), layout="constrained")
    axes = fig.subplots(1, len(RATES), sharey=True)
    groups = _by_sensors([str(c["sensors"]) for c in cells])
    for ax, (key, label) in zip(axes, RATES, strict=True):
        rate = np.array([c[key]["rate"] for c in cells], dtype=np.float64)
        low = np.array([c[key]["ci95"][0] for c in cells], dtype=np.float64)
        high = np.array([c[key]["ci95"][1] for c in cells], dtype=np.float64)
        for sensors, idx in groups.items():
            ax.errorbar(rate[idx], idx, xerr=[rate[idx] - low[idx], high[idx] - rate[idx]], fmt="o",
                        capsize=3, color=_color(sensors), ms=5, label=sensors)  # fmt: skip
        if n <= COUNTS_UP_TO:
            for i, c in enumerate(cells):
                ax.annotate(f"{c[key]['count']}/{c[key]['n']}", (rate[i], i), xytext=(0, 5), ha="center",
                            textcoords="offset points", va="bottom", fontsize=7)  # fmt: skip
        ax.set_xlim(-0.03, 1.03)
        ax.set_title(f"{label} rate (95 % Wilson)", fontsize=10)
        ax.set_xlabel("fraction of the cell's trials")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(np.arange(n), labels=[c["cell"] for c in cells], fontsize=8)
    axes[0].set_ylim(n - 0.5, -0.5)
    return png_bytes(fig, CHART_DPI)


def distance_chart(cells: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> bytes:
    """The minimum distance (robot centre to the nearest obstacle surface) of every trial of each
    of ``cells`` (the cells' order), a box over the quartiles and a point per trial (a red cross for
    a collision), against the 0.2 m line; infinite distances (nothing to be near) are left out and
    counted in the cell's label."""
    from matplotlib.figure import Figure

    where = {c: i for i, c in enumerate(cells)}
    n = len(cells)
    pos = np.array([where[str(r["cell"])] for r in rows], dtype=np.int64)
    d = np.array([float(r["min_distance_m"]) for r in rows], dtype=np.float64)
    hit = np.array([bool(r["collided"]) for r in rows])
    sensors = [str(r["sensors"]) for r in rows]
    ok = np.isfinite(d)
    jitter = np.random.default_rng(JITTER_SEED).uniform(-0.18, 0.18, size=d.size)
    fig = Figure(figsize=(12, _height(n)), layout="constrained")
    ax = fig.add_subplot()
    boxes = [(i, d[ok & (pos == i)]) for i in range(n)]
    boxes = [(i, x) for i, x in boxes if x.size]
    if boxes:
        ax.boxplot([x for _, x in boxes], positions=[i for i, _ in boxes], orientation="horizontal",
                   widths=0.6, showfliers=False, medianprops={"color": "k"},
                   boxprops={"color": "0.4"})  # fmt: skip
    for s, idx in _by_sensors(sensors).items():
        keep = idx[ok[idx] & ~hit[idx]]
        ax.scatter(d[keep], pos[keep] + jitter[keep], s=9, color=_color(s), alpha=0.6, zorder=3)
    crash = ok & hit
    if crash.any():
        ax.scatter(d[crash], pos[crash] + jitter[crash], s=30, marker="x", color="tab:red", zorder=4)
    left_out = np.bincount(pos[~ok], minlength=n)
    labels = [
        c + (f" ({k} with nothing near, left out)" if k else "") for c, k in zip(cells, left_out, strict=True)
    ]
    ax.axvline(SAFE_DISTANCE_M, color="tab:red", ls="--", lw=1.0)
    ax.annotate(f"{SAFE_DISTANCE_M} m", (SAFE_DISTANCE_M, n - 0.5), xytext=(3, 3), textcoords="offset points",
                color="tab:red", fontsize=8, va="bottom")  # fmt: skip
    ax.set_yticks(np.arange(n), labels=labels, fontsize=8)
    ax.set_ylim(n - 0.5, -0.5)
    ax.set_xlim(left=0.0)
    ax.set_xlabel("minimum distance, robot centre to the nearest obstacle surface [m] (red x: collided)")
    ax.set_title("minimum distance per trial", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    return png_bytes(fig, CHART_DPI)


def trial_png(result: TrialResult) -> bytes:
    """``trials.plot.plot_trial`` of ``result`` as PNG bytes."""
    from omniant.trials.plot import plot_trial

    return png_bytes(plot_trial(result), TRIAL_DPI)
