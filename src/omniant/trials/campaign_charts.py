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


def png_bytes(fig: Figure, dpi: int) -> bytes:
    """``fig`` as PNG bytes, without the software tag (nothing in them but the picture)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def _color(sensors: str) -> str:
    return SENSOR_COLORS.get(sensors, "tab:gray")


def _height(n_cells: int) -> float:
    return 1.6 + 0.34 * n_cells


def rates_chart(cells: Sequence[Mapping[str, Any]]) -> bytes:
    """Success, collision and safe rate of each cell (``campaign_statistics(...)["cells"]``), a point
    at the rate and a bar over its 95 % Wilson interval; one panel per rate, one row per cell."""
    from matplotlib.figure import Figure

    n = len(cells)
    fig = Figure(figsize=(12, _height(n)), layout="constrained")
    axes = fig.subplots(1, len(RATES), sharey=True)
    y = np.arange(n)
    for ax, (key, label) in zip(axes, RATES, strict=True):
        for i, c in enumerate(cells):
            r = c[key]
            low, high = r["ci95"]
            ax.errorbar(
                [r["rate"]], [i], xerr=[[r["rate"] - low], [high - r["rate"]]], fmt="o", capsize=3,
                color=_color(c["sensors"]), ms=5,
            )  # fmt: skip
            ax.annotate(f"{r['count']}/{r['n']}", (r["rate"], i), xytext=(0, 5), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7)  # fmt: skip
        ax.set_xlim(-0.03, 1.03)
        ax.set_title(f"{label} rate (95 % Wilson)", fontsize=10)
        ax.set_xlabel("fraction of the cell's trials")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, labels=[c["cell"] for c in cells], fontsize=8)
    axes[0].set_ylim(n - 0.5, -0.5)
    return png_bytes(fig, CHART_DPI)


def distance_chart(cells: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> bytes:
    """The minimum distance (robot centre to the nearest obstacle surface) of every trial of each
    of ``cells`` (the cells' order), a box over the quartiles and a point per trial (a red cross for
    a collision), against the 0.2 m line; infinite distances (nothing to be near) are left out and
    counted in the cell's label."""
    from matplotlib.figure import Figure

    by_cell: dict[str, list[Mapping[str, Any]]] = {c: [] for c in cells}
    for r in rows:
        by_cell[str(r["cell"])].append(r)
    n = len(cells)
    fig = Figure(figsize=(12, _height(n)), layout="constrained")
    ax = fig.add_subplot()
    rng = np.random.default_rng(JITTER_SEED)
    labels = []
    for i, cell in enumerate(cells):
        rs = by_cell[cell]
        d = np.array([float(r["min_distance_m"]) for r in rs])
        hit = np.array([bool(r["collided"]) for r in rs])
        ok = np.isfinite(d)
        left_out = int((~ok).sum())
        labels.append(cell + (f" ({left_out} with nothing near, left out)" if left_out else ""))
        jitter = rng.uniform(-0.18, 0.18, size=d.size)
        if ok.any():
            ax.boxplot([d[ok]], positions=[i], orientation="horizontal", widths=0.6, showfliers=False,
                       medianprops={"color": "k"}, boxprops={"color": "0.4"})  # fmt: skip
        keep = ok & ~hit
        ax.scatter(d[keep], i + jitter[keep], s=9, color=_color(str(rs[0]["sensors"])), alpha=0.6, zorder=3)
        crash = ok & hit
        if crash.any():
            ax.scatter(d[crash], i + jitter[crash], s=30, marker="x", color="tab:red", zorder=4)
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
