"""``DIR/report.html``: a campaign's answer, from its stored rows and their statistics (docs/campaigns.md).

The page (jinja2, ``templates/campaign_report.html.j2``) holds, in order: a headline sentence per
question and condition (``trials.campaign_headlines``: collisions, reaching the goal, distance kept,
each sensor set's numbers and a verdict for every pair), the charts of ``trials.campaign_charts`` (rates with
their Wilson intervals, minimum distances), a table of every cell (rates, descriptions, end reasons
and violations), every comparison, the worst and the median trial of each cell with its figure, and
what each number is. Every number is one of ``trials.stats.campaign_statistics``; nothing is
recomputed here.

The store holds no traces, so a trial's figure comes from running it again from its planned course,
configuration and seed (``trials.campaign.simulate_planned_trial``, on the campaign's executor):
the same key is the same simulation, and the page says whether the run reproduced the stored
metrics. The figures are kept in ``DIR/report/`` by trial key (indexed in ``trials.json``) and
reused at the next export, so a no-op rerun runs nothing again.

Everything is written into the campaign's staging folder (``core.files.staged_outputs``) with the
other exports and moved into place with them; nothing on the page depends on the time, so the same
database gives the same bytes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, get_args

from omniant import __version__
from omniant.trials.campaign_charts import distance_chart, rates_chart, trial_png
from omniant.trials.campaign_headlines import (
    ALPHA,
    Headline,
    headlines,
    number,
    p_value,
    percent,
    sensor_label,
    tallies,
    verdict,
)
from omniant.trials.metrics import SAFE_DISTANCE_M, TIMING_KEYS
from omniant.trials.runner import EndReason
from omniant.trials.store import METRICS

if TYPE_CHECKING:
    from omniant.trials.campaign import PlannedTrial
    from omniant.trials.executors import Executor

__all__ = [
    "ASSETS",
    "REPORT_NAME",
    "draw_trial",
    "pick_trials",
    "prune_figures",
    "render_report",
    "write_report",
]

REPORT_NAME = "report.html"
ASSETS = "report"
"""The folder beside ``report.html`` that holds its PNG files."""
FIGURE_INDEX = "trials.json"
END_REASONS: tuple[str, ...] = get_args(EndReason)
METRIC_NOTES: tuple[tuple[str, str], ...] = (
    ("success", "the robot reached the last waypoint (by its own odometry) without colliding"),
    ("collision", "the robot's body touched an obstacle or a wall (the trial ends there)"),
    ("safe", f"the robot centre never came within {SAFE_DISTANCE_M} m of an obstacle surface (the "
             "thesis' criterion); a trial can be unsafe without colliding"),
    ("min distance", "the smallest distance from the true robot centre to the nearest obstacle surface "
                     "over the trial (not the body's clearance: that is this minus the body radius)"),
    ("violations", f"how many times the robot centre entered the {SAFE_DISTANCE_M} m band (each entry "
                   "counts once)"),
    ("time", "simulated time to the end of the trial (goal, collision, timeout or stall)"),
    ("path length", "the length of the true path"),
    ("smoothness", "the mean absolute change of the heading of the motion per metre travelled; lower is "
                   "smoother, 0 for a straight line"),
    ("final odometry error", "the distance between the robot's own position estimate and its true "
                             "position at the end"),
    ("nominal-model gap", "the mean distance from the true path of the simulated plant (with the "
                          "imperfections of its plant preset) to the path of the nominal model (the "
                          "ideal plant the controller assumes) on the same course and seed; two "
                          "simulations, not a real robot against a simulation (0 with the ideal plant)"),
    ("end reasons", "goal: reached; goal_unreachable: the goal lay too close to an obstacle and was given "
                    "up; collision; timeout: loop.timeout_s of simulated time ran out; stalled: no "
                    "feasible motion for loop.stuck_timeout_s"),
    ("protective stops", "the robot's protective stops (omniant.control.stops, the rule the real-time loop "
                         "uses) run in every trial: a used sensor silent for more than three of its periods "
                         "(0.3 s at 10 Hz) holds the motors at zero until fresh data comes; without a fault "
                         "none ever comes"),
    ("faults", "what fails mid-trial on a schedule drawn from the seed (omniant.trials.faults): a sensor "
               "silent, gone, dropping or delaying frames; an encoder that stops counting; a wheel that "
               "slips or stalls. Time to stop: from the fault's onset to the first cycle a protective stop "
               "held the motors; recovered: the trial reached the goal after the fault began"),
)  # fmt: skip


def _distance(row: Mapping[str, Any]) -> float:
    d = float(row["min_distance_m"])
    return math.inf if math.isnan(d) else d


def pick_trials(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[tuple[str, Mapping[str, Any]]]]:
    """Per cell (the rows' order), ``[("worst", row), ("median", row)]``: the worst trial is a collision
    if there is one (the one that came closest, among them), else the one that came closest; the
    median, the trial of the lower median minimum distance. Ties go to the first in plan order. One
    entry when both are the same trial."""
    by_cell: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        by_cell.setdefault(str(r["cell"]), []).append(r)
    out: dict[str, list[tuple[str, Mapping[str, Any]]]] = {}
    for cell, rs in by_cell.items():
        worst = min(range(len(rs)), key=lambda i: (not rs[i]["collided"], _distance(rs[i]), i))
        order = sorted(range(len(rs)), key=lambda i: (_distance(rs[i]), i))
        median = order[(len(rs) - 1) // 2]
        out[cell] = [("worst", rs[worst])] + ([("median", rs[median])] if median != worst else [])
    return out


def draw_trial(trial: PlannedTrial) -> dict[str, Any]:
    """Run ``trial`` again (in an executor's process) and draw it: ``png`` (``plot_trial``) and
    ``metrics`` (its row's metrics, to check against the stored ones)."""
    from omniant.trials.campaign import simulate_planned_trial, trial_row

    result = simulate_planned_trial(trial)
    row = trial_row(trial, result)
    return {"png": trial_png(result), "metrics": {k: row[k] for k in METRICS}}


def _same(a: Any, b: Any) -> bool:
    """Equal, a stored empty float (nan) being the None a run gives."""
    if all(v is None or (isinstance(v, float) and math.isnan(v)) for v in (a, b)):
        return True
    return bool(a == b)


def _figure_name(key: str) -> str:
    return f"trial-{key[:16]}.png"


def _figures(
    picked: Sequence[Mapping[str, Any]], plan: Mapping[str, PlannedTrial], executor: Executor | None,
    out_dir: Path, stage: Path,
) -> dict[str, dict[str, Any]]:  # fmt: skip
    """``{key: {"file", "reproduced", "differs"}}`` of the picked rows with a planned trial, their PNGs
    written into ``stage/report``: reused from ``out_dir/report`` when drawn before, else drawn by
    running the trial again on ``executor`` (in this process when None)."""
    try:
        index = json.loads((out_dir / ASSETS / FIGURE_INDEX).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        index = {}
    out: dict[str, dict[str, Any]] = {}
    todo: list[Mapping[str, Any]] = []
    for row in picked:
        key = row["key"]
        old = index.get(key) if isinstance(index, dict) else None
        before = out_dir / ASSETS / _figure_name(key)
        if isinstance(old, dict) and old.get("file") == before.name and before.is_file():
            (stage / ASSETS / before.name).write_bytes(before.read_bytes())
            out[key] = old
        elif key in plan:
            todo.append(row)
    trials = [plan[r["key"]] for r in todo]
    if executor is None:
        results: Iterable[tuple[int, dict[str, Any]]] = enumerate(map(draw_trial, trials))
    else:
        results = executor.map_unordered(draw_trial, trials)
    for i, drawn in results:
        row = todo[i]
        name = _figure_name(row["key"])
        (stage / ASSETS / name).write_bytes(drawn["png"])
        differs = [k for k in METRICS if k not in TIMING_KEYS and not _same(row[k], drawn["metrics"][k])]
        out[row["key"]] = {"file": name, "reproduced": not differs, "differs": differs}
    return out


def write_report(
    stage: Path, out_dir: Path, *, name: str, spec: str, rows: Sequence[Mapping[str, Any]],
    statistics: Mapping[str, Any], plan: Mapping[str, PlannedTrial], executor: Executor | None = None,
) -> Path:  # fmt: skip
    """Write ``report.html`` and its ``report/`` folder into ``stage`` (the campaign's staging
    folder; ``out_dir``: where the previous exports are, for figures drawn before). ``plan``: the
    planned trials by key, to run the picked ones again for their figures."""
    (stage / ASSETS).mkdir(parents=True, exist_ok=True)
    cells = [c["cell"] for c in statistics["cells"]]
    (stage / ASSETS / "rates.png").write_bytes(rates_chart(statistics["cells"]))
    (stage / ASSETS / "min_distance.png").write_bytes(distance_chart(cells, rows))
    picked = pick_trials(rows)
    figures = _figures([r for rs in picked.values() for _, r in rs], plan, executor, out_dir, stage)
    (stage / ASSETS / FIGURE_INDEX).write_text(json.dumps(figures, sort_keys=True, indent=1) + "\n")
    html = render_report(name=name, spec=spec, rows=rows, statistics=statistics, picked=picked,
                         figures=figures)  # fmt: skip
    (stage / REPORT_NAME).write_text(html, encoding="utf-8")
    return out_dir / REPORT_NAME


def prune_figures(out_dir: Path) -> None:
    """Remove the trial figures of ``out_dir/report`` that its index no longer names (trials that were
    the worst or median of an earlier export); run after the new report is in place."""
    try:
        index = json.loads((out_dir / ASSETS / FIGURE_INDEX).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    keep = {str(entry.get("file")) for entry in index.values()} if isinstance(index, dict) else set()
    for png in (out_dir / ASSETS).glob("trial-*.png"):
        if png.name not in keep:
            png.unlink(missing_ok=True)


def _rate(r: Mapping[str, Any]) -> str:
    if not r["n"]:
        return "0/0"
    low, high = r["ci95"]
    return f"{r['count']}/{r['n']} ({percent(r['rate'])} %; {percent(low)}–{percent(high)} %)"


def _stat(d: Mapping[str, Any], stat: str) -> str:
    if d[stat] is None:
        return "–"
    low, high = d[f"{stat}_ci95"]
    return f"{number(d[stat])} [{number(low)}, {number(high)}]"


def _cell_row(c: Mapping[str, Any], reasons: Sequence[str]) -> dict[str, Any]:
    d = c["min_distance_m"]
    return {
        "cell": c["cell"],
        "trials": c["trials"],
        "success": _rate(c["success"]),
        "collided": _rate(c["collided"]),
        "collisions": c["collided"]["count"],
        "safe": _rate(c["safe"]),
        "distance_median": _stat(d, "median"),
        "distance_mean": _stat(d, "mean"),
        "distance_min": number(d["min"]),
        "violations": _stat(c["safe_distance_violations"], "mean"),
        "time": _stat(c["time_s"], "median"),
        "path": _stat(c["path_length_m"], "median"),
        "smoothness": _stat(c["smoothness"], "median"),
        "odometry": _stat(c["final_odometry_error_m"], "median"),
        "gap": _stat(c["nominal_gap_m"], "mean"),
        "reasons": [(e, c["end_reasons"].get(e, 0)) for e in reasons],
    }


def _fault_row(i: int, c: Mapping[str, Any]) -> dict[str, Any]:
    return {"index": i, "cell": c["cell"], "fault": c["fault"], "sensors": sensor_label(c["sensors"]),
            "trials": c["trials"], "collided": _rate(c["collided"]), "collisions": c["collided"]["count"],
            "stopped": _rate(c["stopped"]), "time_to_stop": _stat(c["time_to_stop_s"], "median"),
            "recovered": _rate(c["recovered"])}  # fmt: skip


def _comparison_row(t: Mapping[str, Any]) -> dict[str, Any]:
    if t["metric"] == "min_distance_m":
        what, a, b = "min distance (Mann–Whitney U)", f"n = {t['n_a']}", f"n = {t['n_b']}"
        effect = f"rank-biserial {t['rank_biserial']:+.2f}"
    else:
        what = f"{'collisions' if t['metric'] == 'collided' else 'successes'} (Fisher's exact)"
        a, b = f"{t['k_a']}/{t['n_a']}", f"{t['k_b']}/{t['n_b']}"
        low, high = t["risk_difference_ci95"]
        effect = (f"RD {100 * t['risk_difference']:+.1f} % [{100 * low:+.1f}, {100 * high:+.1f}]; OR "
                  f"{number(t['odds_ratio'], 2)} (Haldane {number(t['odds_ratio_haldane'], 2)})")  # fmt: skip
    pair = f"{sensor_label(t['a'])} vs {sensor_label(t['b'])}"
    return {"condition": t["condition"], "pair": pair, "what": what, "a": a, "b": b, "effect": effect,
            "p": p_value(t["p"]), "p_holm": p_value(t["p_holm"]), "verdict": verdict(t)}  # fmt: skip


def _caption(role: str, row: Mapping[str, Any], alone: bool) -> str:
    end = "collided" if row["collided"] else f"ended: {row['end_reason']}"
    why = ("collided" if row["collided"] else "came closest") if role == "worst" else "median min distance"
    also = " (also the median)" if alone else ""
    return (
        f"{role}{also}: seed {row['seed']}, {why}; {end}; min distance {number(_distance(row))} m, "
        f"{row['safe_distance_violations']} violations, time {number(float(row['time_s']), 1)} s"
    )


def render_report(
    *, name: str, spec: str, rows: Sequence[Mapping[str, Any]], statistics: Mapping[str, Any],
    picked: Mapping[str, Sequence[tuple[str, Mapping[str, Any]]]], figures: Mapping[str, Mapping[str, Any]],
) -> str:  # fmt: skip
    """The page's HTML (``templates/campaign_report.html.j2``)."""
    from jinja2 import Environment, PackageLoader, StrictUndefined

    env = Environment(
        loader=PackageLoader("omniant.trials", "templates"), autoescape=True, undefined=StrictUndefined,
        keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True,
    )  # fmt: skip
    seen = {e for c in statistics["cells"] for e in c["end_reasons"]}
    reasons = [e for e in END_REASONS if e in seen or e != "goal_unreachable"]
    reasons += sorted(seen - set(reasons))
    conditions: dict[str, list[Headline]] = {}
    answers = headlines(statistics)
    for h in answers:
        conditions.setdefault(h.condition, []).append(h)
    sections = []
    for i, c in enumerate(statistics["cells"]):
        entries = picked.get(c["cell"], [])
        shown = []
        for role, row in entries:
            fig = figures.get(row["key"])
            shown.append({"role": role, "key": row["key"], "caption": _caption(role, row, len(entries) == 1),
                          "file": f"{ASSETS}/{fig['file']}" if fig else None,
                          "reproduced": fig["reproduced"] if fig else None,
                          "differs": fig["differs"] if fig else []})  # fmt: skip
        sections.append({"id": f"cell-{i}", "cell": c["cell"], "trials": shown})
    return env.get_template("campaign_report.html.j2").render(
        name=name, spec=spec, version=__version__, n_trials=len(rows), alpha=ALPHA,
        n_cells=len(statistics["cells"]), comparisons=statistics["comparisons"]["count"],
        conditions=conditions, tallies=tallies(answers) if len(conditions) > 1 else [],
        cells=[_cell_row(c, reasons) for c in statistics["cells"]], reasons=reasons,
        faults=[_fault_row(i, c) for i, c in enumerate(statistics["cells"]) if c.get("fault")],
        tests=[_comparison_row(t) for t in statistics["comparisons"]["tests"]], sections=sections,
        notes=METRIC_NOTES, assets=ASSETS, safe_m=SAFE_DISTANCE_M,
    )  # fmt: skip
