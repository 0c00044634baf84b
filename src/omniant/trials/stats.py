"""A campaign's statistics: per cell, and between sensor sets within a condition (docs/campaigns.md).

Per cell (one combination of course, obstacle set, plant, preset, grid point and sensor set, over
its seeds): the rates of success, collision and of trials that stayed ``SAFE_DISTANCE_M`` away, each
with its 95 % Wilson score interval (``scipy.stats.binomtest(...).proportion_ci``); for the
continuous metrics (``CONTINUOUS``) the mean and the median, each with a 95 % bootstrap interval
(``scipy.stats.bootstrap``, BCa up to ``BCA_MAX_N`` values and percentile above,
``BOOTSTRAP_RESAMPLES`` resamples, a ``numpy.random.Generator`` seeded from ``BOOTSTRAP_SEED`` and
the cell, metric and statistic, so an interval does not change when other cells are added), the
sample standard deviation (``ddof = 1``), the minimum and maximum.

Between the sensor sets of one **condition** (a cell without its sensor set), for every pair A, B:
Fisher's exact test on the collision and on the success counts (``scipy.stats.fisher_exact``, two
sided) with the risk difference A - B and its 95 % Newcombe interval (the hybrid score interval from
the two Wilson intervals), the sample odds ratio and the Haldane-Anscombe one (0.5 added to every
count: finite when a count is 0); the Mann-Whitney U test on the minimum distance
(``scipy.stats.mannwhitneyu``, two sided) with the rank-biserial correlation ``2 U_A / (n_A n_B) -
1`` (+1: every A trial kept more distance than every B trial). The number of comparisons (three per
pair) is stated, and each p value is given as it is and Holm-adjusted over all of them.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import warnings
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from omniant.trials.metrics import SAFE_DISTANCE_M

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "CONTINUOUS",
    "bootstrap_ci",
    "campaign_statistics",
    "compare_distributions",
    "compare_rates",
    "describe",
    "holm",
    "newcombe_difference",
    "summary_markdown",
    "wilson",
]

CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 4999
BOOTSTRAP_SEED = 0
BCA_MAX_N = 2000
"""Above this many values the interval is the percentile one: BCa's jackknife holds n x (n - 1) values."""
BOOTSTRAP_BATCH_VALUES = 2_000_000
"""Leads the seed of every bootstrap interval (with the cell, metric and statistic)."""
CONTINUOUS: tuple[tuple[str, str], ...] = (
    ("min_distance_m", "min distance m"),
    ("time_s", "time s"),
    ("path_length_m", "path length m"),
    ("smoothness", "smoothness rad/m"),
    ("safe_distance_violations", "violations (< 0.2 m)"),
    ("final_odometry_error_m", "final odometry error m"),
    ("nominal_gap_m", "gap to the nominal model m"),
    ("time_to_stop_s", "time to stop s"),
)
"""The metrics described per cell, and what to call them. ``nominal_gap_m`` is the mean distance
from the imperfect plant's true path to the nominal model's on the same course (two simulations)."""
RATES: tuple[tuple[str, str], ...] = (("success", "success"), ("collided", "collision"), ("safe", "safe"))
COMPARED: tuple[str, ...] = ("collided", "success", "min_distance_m")
"""What each pair of sensor sets is compared on: three tests per pair."""


def wilson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The Wilson score interval of ``k`` successes in ``n`` trials (``n >= 1``)."""
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def _rate(k: int, n: int) -> dict[str, Any]:
    low, high = wilson(k, n) if n else (math.nan, math.nan)
    return {"count": k, "n": n, "rate": k / n if n else math.nan, "ci95": [low, high]}


def _seed(*parts: str) -> int:
    return int.from_bytes(hashlib.sha256("|".join(parts).encode()).digest()[:8], "little")


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    statistic: Literal["mean", "median"],
    rng: np.random.Generator,
    resamples: int = BOOTSTRAP_RESAMPLES,
) -> tuple[float, float]:
    """The 95 % BCa bootstrap interval of the mean or median of ``values`` drawn with ``rng``; ``(v, v)``
    when every value is ``v``; ``nan`` bounds for fewer than two values. Falls back to the percentile
    interval where BCa is undefined (a sample with one value repeated almost everywhere)."""
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=np.float64)
    if x.size < 2:
        return math.nan, math.nan
    if np.all(x == x[0]):
        return float(x[0]), float(x[0])
    fn = np.mean if statistic == "mean" else np.median
    batch = max(1, BOOTSTRAP_BATCH_VALUES // x.size)  # resamples held at once: bounded memory
    method = "BCa" if x.size <= BCA_MAX_N else "percentile"
    state = rng.bit_generator.state
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy's DegenerateDataWarning: handled below
        ci = bootstrap(
            (x,), fn, n_resamples=resamples, batch=batch, confidence_level=CONFIDENCE, method=method, rng=rng
        ).confidence_interval
        if not (math.isfinite(ci.low) and math.isfinite(ci.high)):
            rng.bit_generator.state = state
            again = {"n_resamples": resamples, "batch": batch, "confidence_level": CONFIDENCE, "rng": rng}
            ci = bootstrap((x,), fn, method="percentile", **again).confidence_interval
    return float(ci.low), float(ci.high)


def describe(values: Sequence[float], label: str) -> dict[str, Any]:
    """``n``, mean and median with bootstrap intervals (seeded from ``label``), sample standard
    deviation (``ddof = 1``; None for one value), min and max of the finite ``values`` (an infinite
    minimum distance, a course with nothing in it, is counted in ``non_finite`` and left out)."""
    x = np.asarray(values, dtype=np.float64)
    finite = x[np.isfinite(x)]
    out: dict[str, Any] = {"n": int(finite.size), "non_finite": int(x.size - finite.size)}
    if finite.size == 0:
        return {**out, "mean": None, "mean_ci95": None, "median": None, "median_ci95": None, "std": None,
                "min": None, "max": None}  # fmt: skip
    for stat in ("mean", "median"):
        rng = np.random.default_rng([BOOTSTRAP_SEED, _seed(label, stat)])
        out[stat] = float(np.mean(finite) if stat == "mean" else np.median(finite))
        out[f"{stat}_ci95"] = list(bootstrap_ci(finite, stat, rng))
    out["std"] = float(np.std(finite, ddof=1)) if finite.size > 1 else None
    out["min"], out["max"] = float(finite.min()), float(finite.max())
    return out


def newcombe_difference(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float, float]:
    """``p1 - p2`` and its 95 % Newcombe hybrid score interval (Newcombe 1998, method 10)."""
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson(k1, n1)
    l2, u2 = wilson(k2, n2)
    d = p1 - p2
    return d, d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2)


def compare_rates(k1: int, n1: int, k2: int, n2: int) -> dict[str, Any]:
    """Fisher's exact test (two sided) of ``k1 / n1`` against ``k2 / n2``, with the effect sizes."""
    from scipy.stats import fisher_exact

    table = [[k1, n1 - k1], [k2, n2 - k2]]
    p = float(fisher_exact(table).pvalue)
    d, low, high = newcombe_difference(k1, n1, k2, n2)
    num, den = k1 * (n2 - k2), (n1 - k1) * k2
    odds = num / den if den else (math.inf if num else math.nan)
    haldane = ((k1 + 0.5) * (n2 - k2 + 0.5)) / ((n1 - k1 + 0.5) * (k2 + 0.5))
    return {"test": "fisher_exact", "p": p, "risk_difference": d, "risk_difference_ci95": [low, high],
            "odds_ratio": odds, "odds_ratio_haldane": haldane}  # fmt: skip


def compare_distributions(x: Sequence[float], y: Sequence[float]) -> dict[str, Any]:
    """The Mann-Whitney U test (two sided) of ``x`` against ``y`` and the rank-biserial correlation
    ``2 U_x / (n_x n_y) - 1``. ``p`` is 1 when every value of both is the same."""
    from scipy.stats import mannwhitneyu

    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if np.all(np.concatenate([a, b]) == a[0]):
        u, p = a.size * b.size / 2.0, 1.0
    else:
        res = mannwhitneyu(a, b, alternative="two-sided")
        u, p = float(res.statistic), float(res.pvalue)
    return {"test": "mann_whitney_u", "p": p, "u": u, "rank_biserial": 2.0 * u / (a.size * b.size) - 1.0}


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p values, in the order given."""
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    out = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        out[i] = running
    return out


def _float(v: Any) -> float:
    return math.nan if v is None else float(v)


def _condition(row: Mapping[str, Any]) -> str:
    """The row's cell without its sensor set. The cell's course part is the course's name, or the
    label of a pooled family of generated worlds (``crowd-*``, ``trials.spec``: ``pool: true``)."""
    from omniant.trials.campaign import cell_name

    course, cell = str(row["course"]), str(row.get("cell", ""))
    if cell and not cell.startswith(f"{course} "):
        course = cell.split(" ", 1)[0]
    return cell_name(
        course, row["moving"], None, row["plant"], row["planner"], row["params"], row.get("fault")
    )


def campaign_statistics(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``cells`` (one summary per cell, in the rows' order) and ``comparisons`` (every pair of sensor
    sets within each condition; ``count``: how many tests, over which the Holm p values run)."""
    by_cell: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        by_cell.setdefault(str(row["cell"]), []).append(row)
    cells = []
    for cell, rs in by_cell.items():
        n = len(rs)
        summary: dict[str, Any] = {"cell": cell, "condition": _condition(rs[0]), "sensors": rs[0]["sensors"],
                                   "trials": n}  # fmt: skip
        safe = sum(float(r["min_distance_m"]) >= SAFE_DISTANCE_M for r in rs)
        counts = {
            "success": sum(bool(r["success"]) for r in rs),
            "collided": sum(bool(r["collided"]) for r in rs),
            "safe": safe,
        }
        for key, _ in RATES:
            summary[key] = _rate(counts[key], n)
        stopped = sum(bool(r.get("protective_stops")) for r in rs)  # None (a schema 1 row): no stop
        began = [r for r in rs if r.get("recovered") is not None]
        summary["fault"] = rs[0].get("fault")
        summary["stopped"] = _rate(stopped, n)
        summary["recovered"] = _rate(sum(bool(r["recovered"]) for r in began), len(began))
        summary["end_reasons"] = {
            e: sum(r["end_reason"] == e for r in rs) for e in sorted({r["end_reason"] for r in rs})
        }
        for key, _ in CONTINUOUS:
            summary[key] = describe([_float(r.get(key)) for r in rs], f"{cell}|{key}")
        cells.append(summary)

    by_condition: dict[str, dict[str, list[Mapping[str, Any]]]] = {}
    for row in rows:
        by_condition.setdefault(_condition(row), {}).setdefault(str(row["sensors"]), []).append(row)
    tests: list[dict[str, Any]] = []
    for condition, sets in by_condition.items():
        for a, b in itertools.combinations(sets, 2):
            ra, rb = sets[a], sets[b]
            for metric in COMPARED:
                entry: dict[str, Any] = {"condition": condition, "a": a, "b": b, "metric": metric,
                                         "n_a": len(ra), "n_b": len(rb)}  # fmt: skip
                if metric == "min_distance_m":
                    entry.update(
                        compare_distributions([float(r[metric]) for r in ra], [float(r[metric]) for r in rb])
                    )
                else:
                    ka, kb = sum(bool(r[metric]) for r in ra), sum(bool(r[metric]) for r in rb)
                    entry.update(k_a=ka, k_b=kb, **compare_rates(ka, len(ra), kb, len(rb)))
                tests.append(entry)
    for entry, adjusted in zip(tests, holm([t["p"] for t in tests]), strict=True):
        entry["p_holm"] = adjusted
    return {"cells": cells, "comparisons": {"count": len(tests), "adjustment": "holm", "tests": tests}}


def _pct(r: Mapping[str, Any]) -> str:
    if not r["n"]:
        return "0/0"
    low, high = r["ci95"]
    return f"{r['count']}/{r['n']} ({100 * r['rate']:.1f} %; {100 * low:.1f}–{100 * high:.1f} %)"


def _num(v: float | None, digits: int = 3) -> str:
    if v is None or not math.isfinite(v):
        return "–" if v is None or math.isnan(v) else "∞"
    return f"{v:.{digits}g}" if abs(v) < 1e-3 and v != 0 else f"{v:.{digits}f}"


def _stat(d: Mapping[str, Any], stat: str) -> str:
    if d[stat] is None:
        return "–"
    low, high = d[f"{stat}_ci95"]
    return f"{_num(d[stat])} [{_num(low)}, {_num(high)}]"


def _p(p: float) -> str:
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"


def summary_markdown(name: str, stats: Mapping[str, Any]) -> str:
    """``summary.md``: the cells' rates and descriptions, then the sensor-set comparisons."""
    lines = [f"# Campaign {name}: statistics", ""]
    lines += [
        "Rates with 95 % Wilson intervals; means and medians with 95 % bootstrap intervals (BCa up to "
        f"{BCA_MAX_N} values, percentile above; {BOOTSTRAP_RESAMPLES} resamples, seeded); sd: sample "
        "standard deviation (ddof = 1). "
        f"Safe: the centre never came within {SAFE_DISTANCE_M} m of an obstacle.",
        "",
        "| cell | trials | success | collision | safe | min distance m: mean [95 %] | median [95 %] | sd "
        "| time s: median [95 %] | gap to the nominal model m: mean [95 %] |",
        "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    for c in stats["cells"]:
        d = c["min_distance_m"]
        lines.append(
            f"| {c['cell']} | {c['trials']} | {_pct(c['success'])} | {_pct(c['collided'])} "
            f"| {_pct(c['safe'])} | {_stat(d, 'mean')} | {_stat(d, 'median')} | {_num(d['std'])} "
            f"| {_stat(c['time_s'], 'median')} | {_stat(c['nominal_gap_m'], 'mean')} |"
        )
    faulted = [c for c in stats["cells"] if c.get("fault")]
    if faulted:
        lines += ["", "## Faults", "",
                  "Protective stop: trials in which a protective stop held the motors (control.stops); time "
                  "to stop: from the fault's onset to the first such cycle; recovered: trials that reached "
                  "the goal after the fault began, of those it began in.", "",
                  "| cell | fault | trials | collision | protective stop | time to stop s: median [95 %] "
                  "| recovered |", "|---|---|--:|--:|--:|--:|--:|"]  # fmt: skip
        for c in faulted:
            lines.append(
                f"| {c['cell']} | {c['fault']} | {c['trials']} | {_pct(c['collided'])} "
                f"| {_pct(c['stopped'])} | {_stat(c['time_to_stop_s'], 'median')} | {_pct(c['recovered'])} |"
            )
    comp = stats["comparisons"]
    lines += ["", "## Sensor sets compared", ""]
    if not comp["count"]:
        lines.append("No condition has more than one sensor set: nothing to compare.")
        return "\n".join(lines) + "\n"
    lines += [
        f"{comp['count']} comparisons: for each pair of sensor sets within a condition, Fisher's exact "
        "test on collisions and on successes and the Mann–Whitney U test on the minimum distance (all "
        "two sided). p (Holm): Holm–Bonferroni adjusted over all of them. Risk difference: A − B, 95 % "
        "Newcombe interval; odds ratio: sample (Haldane–Anscombe, +0.5). Rank-biserial: +1 when every "
        "A trial kept more distance than every B trial.",
        "",
        "| condition | A vs B | what | A | B | effect | p | p (Holm) |",
        "|---|---|---|--:|--:|--:|--:|--:|",
    ]
    for t in comp["tests"]:
        if t["metric"] == "min_distance_m":
            what, a, b = "min distance (Mann–Whitney U)", f"n = {t['n_a']}", f"n = {t['n_b']}"
            effect = f"rank-biserial {t['rank_biserial']:+.2f}"
        else:
            what = f"{'collisions' if t['metric'] == 'collided' else 'successes'} (Fisher)"
            a, b = f"{t['k_a']}/{t['n_a']}", f"{t['k_b']}/{t['n_b']}"
            low, high = t["risk_difference_ci95"]
            effect = (
                f"RD {100 * t['risk_difference']:+.1f} % [{100 * low:+.1f}, {100 * high:+.1f}]; "
                f"OR {_num(t['odds_ratio'], 2)} ({_num(t['odds_ratio_haldane'], 2)})"
            )
        lines.append(
            f"| {t['condition']} | {t['a']} vs {t['b']} | {what} | {a} | {b} | {effect} | {_p(t['p'])} "
            f"| {_p(t['p_holm'])} |"
        )
    return "\n".join(lines) + "\n"
