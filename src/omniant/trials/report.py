"""Matrix outputs: ``results.csv``, ``results.json``, ``summary.md`` and ``index.html``.

``results.*`` hold one row per trial and seed (the ``result.json`` keys; the CSV leaves out the
nested configuration, which ``results.json`` keeps). Both are strict: a non-finite number (the
``inf`` minimum distance of a course with nothing to be near) is ``null`` in the JSON and an empty
cell in the CSV. ``summary.md`` holds one row per cell: rates
over the seeds, and mean ± standard deviation (population) of the continuous metrics.

``omniant trials`` no longer writes these (it runs the matrix as a campaign: ``trials.campaign``,
with intervals and tests); ``trials.matrix.run_matrix`` and these tables remain for the matrix
benchmark (``benchmarks/control_bench.py``). ``nominal_gap_m`` is the gap to the nominal model: the
mean distance from the simulated plant's path to the nominal model's on the same course and seed, two
simulations (not a real robot against a simulation).
"""

from __future__ import annotations

import csv
import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from omniant.core.files import finite_or_none, strict_json
from omniant.trials.metrics import SAFE_DISTANCE_M

SUMMARY_COLUMNS: tuple[tuple[str, str], ...] = (
    ("min_distance_m", "min distance m"),
    ("safe_distance_violations", "violations (< 0.2 m)"),
    ("smoothness", "smoothness rad/m"),
    ("final_odometry_error_m", "final odometry error m"),
    ("nominal_gap_m", "gap to the nominal model m"),
    ("time_s", "time s"),
)


def _scalar_keys(rows: Sequence[dict[str, Any]]) -> list[str]:
    keys: list[str] = []
    for row in rows:
        for k, v in row.items():
            if k not in keys and not isinstance(v, dict | list):
                keys.append(k)
    return keys


def write_rows(rows: Sequence[dict[str, Any]], out_dir: Path) -> tuple[Path, Path]:
    """``results.csv`` and ``results.json`` (non-finite numbers: empty cells, ``null``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "results.json"
    json_path.write_text(strict_json(list(rows), indent=1))
    csv_path = out_dir / "results.csv"
    keys = _scalar_keys(rows)
    with csv_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: finite_or_none(row.get(k, "")) for k in keys})  # None: an empty cell
    return csv_path, json_path


def summarise(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary per cell, in the order the cells first appear."""
    by_cell: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        by_cell.setdefault(str(row["cell"]), []).append(row)
    out = []
    for cell, rs in by_cell.items():
        s: dict[str, Any] = {
            "cell": cell,
            "course": rs[0]["course"],
            "moving": rs[0]["moving"],
            "sensors": rs[0]["sensors"],
            "seeds": len(rs),
            "success_rate": float(np.mean([r["success"] for r in rs])),
            "collision_rate": float(np.mean([r["collided"] for r in rs])),
            "safe_rate": float(np.mean([r["min_distance_m"] >= SAFE_DISTANCE_M for r in rs])),
            "min_distance_min_m": float(np.min([r["min_distance_m"] for r in rs])),
        }
        for key, _ in SUMMARY_COLUMNS:
            values = np.array([float(r[key]) for r in rs])
            s[f"{key}_mean"] = float(values.mean())
            s[f"{key}_std"] = float(values.std())
        out.append(s)
    return out


def _pm(s: dict[str, Any], key: str, digits: int) -> str:
    return f"{s[f'{key}_mean']:.{digits}f} ± {s[f'{key}_std']:.{digits}f}"


def summary_markdown(summary: Sequence[dict[str, Any]], plant: str) -> str:
    """The per-cell table as Markdown."""
    head = (
        "| course | obstacles | sensors | seeds | success | collisions | ≥ 0.2 m | min distance m "
        "(worst) | violations | smoothness rad/m | final odometry error m | gap to the nominal model m |"
    )
    lines = [
        f"# Trial matrix ({plant} plant)",
        "",
        "Means ± standard deviation over seeds; rates are fractions of the seeds.",
        "",
        head,
        "|" + "---|" * 12,
    ]
    for s in summary:
        lines.append(
            f"| {s['course']} | {'static+moving' if s['moving'] else 'static'} | {s['sensors']} "
            f"| {s['seeds']} | {s['success_rate']:.0%} | {s['collision_rate']:.0%} | {s['safe_rate']:.0%} "
            f"| {_pm(s, 'min_distance_m', 3)} ({s['min_distance_min_m']:.3f}) "
            f"| {_pm(s, 'safe_distance_violations', 2)} | {_pm(s, 'smoothness', 2)} "
            f"| {_pm(s, 'final_odometry_error_m', 3)} | {_pm(s, 'nominal_gap_m', 3)} |"
        )
    return "\n".join(lines) + "\n"


def index_html(summary: Sequence[dict[str, Any]], plant: str, figures: dict[str, str]) -> str:
    """A page with the table and every cell's figure."""
    cols = [
        "course",
        "obstacles",
        "sensors",
        "seeds",
        "success",
        "collisions",
        "≥ 0.2 m",
        "min distance m (worst)",
        "smoothness rad/m",
        "final odometry error m",
        "gap to the nominal model m",
    ]
    rows = []
    for s in summary:
        cells = [
            s["course"],
            "static+moving" if s["moving"] else "static",
            s["sensors"],
            str(s["seeds"]),
            f"{s['success_rate']:.0%}",
            f"{s['collision_rate']:.0%}",
            f"{s['safe_rate']:.0%}",
            f"{_pm(s, 'min_distance_m', 3)} ({s['min_distance_min_m']:.3f})",
            _pm(s, "smoothness", 2),
            _pm(s, "final_odometry_error_m", 3),
            _pm(s, "nominal_gap_m", 3),
        ]
        link = f'<a href="#{html.escape(s["cell"])}">{html.escape(cells[0])}</a>'
        rows.append(
            "<tr><td>" + link + "</td>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells[1:]) + "</tr>"
        )
    figs = []
    for s in summary:
        src = figures.get(s["cell"])
        if src is None:
            continue
        figs.append(
            f'<section id="{html.escape(s["cell"])}"><h2>{html.escape(s["cell"])} (seed 0)</h2>'
            f'<img src="{html.escape(src)}" alt="{html.escape(s["cell"])}" width="1100"></section>'
        )
    return (
        "<!doctype html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>omniant trial matrix ({html.escape(plant)})</title>"
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
        "td,th{border:1px solid #bbb;padding:4px 8px;text-align:right}td:first-child{text-align:left}"
        "th{background:#eee}</style></head><body>"
        f"<h1>omniant trial matrix: {html.escape(plant)} plant</h1>"
        "<p>Means ± standard deviation over seeds. Data: <a href='results.csv'>results.csv</a>, "
        "<a href='results.json'>results.json</a>, <a href='summary.md'>summary.md</a>.</p>"
        "<table><tr>"
        + "".join(f"<th>{html.escape(c)}</th>" for c in cols)
        + "</tr>"
        + "".join(rows)
        + "</table>"
        + "".join(figs)
        + "</body></html>\n"
    )


def write_reports(rows: Sequence[dict[str, Any]], out_dir: Path, plant: str) -> dict[str, Path]:
    """Every matrix output, written straight into ``out_dir``; returns their paths by name. (The
    ``trials`` command points it at a staging folder, ``core.files.staged_outputs``.)"""
    csv_path, json_path = write_rows(rows, out_dir)
    summary = summarise(rows)
    md_path = out_dir / "summary.md"
    md_path.write_text(summary_markdown(summary, plant))
    figures = {
        s["cell"]: f"figures/{s['cell']}.png"
        for s in summary
        if (out_dir / "figures" / f"{s['cell']}.png").exists()
    }
    html_path = out_dir / "index.html"
    html_path.write_text(index_html(summary, plant, figures))
    return {"csv": csv_path, "json": json_path, "summary": md_path, "html": html_path}
