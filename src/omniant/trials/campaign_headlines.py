"""The report's headline sentences: one per condition and question, decided from the statistics.

For each condition (a cell without its sensor set) of ``trials.stats.campaign_statistics`` and each
question (``QUESTIONS``: collisions, reaching the goal, distance kept), :func:`headlines` gives each
sensor set's own numbers (count of trials with the 95 % Wilson interval, or the median minimum
distance with its bootstrap interval), then a clause per pair of sensor sets (:func:`verdict`): one
did better when the Holm-adjusted p value is below ``ALPHA``; no difference was detected when it is
not; too few trials when even the most lopsided data could not give a p value below ``ALPHA`` at
these sample sizes (:func:`smallest_p`: the same ``trials.stats`` test on that data). Every number is
the statistics' own; nothing is recomputed differently. :func:`tallies` counts the verdicts over the
conditions (a campaign of many conditions is read from there first).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from omniant.trials.stats import compare_distributions, compare_rates

__all__ = [
    "ALPHA",
    "QUESTIONS",
    "Headline",
    "Verdict",
    "headlines",
    "number",
    "p_value",
    "percent",
    "sensor_label",
    "smallest_p",
    "tallies",
    "verdict",
]

ALPHA = 0.05
"""A difference is stated when its Holm-adjusted p value is below this."""
QUESTIONS: tuple[tuple[str, str], ...] = (
    ("collided", "Collisions"),
    ("success", "Reaching the goal"),
    ("min_distance_m", "Distance kept"),
)
TESTS = {"collided": "Fisher's exact", "success": "Fisher's exact", "min_distance_m": "Mann–Whitney U"}
Verdict = Literal["a", "b", "none", "too_few"]
"""``a``: A did better (fewer collisions, more successes, more distance), ``b``: B did; ``none``: no
difference detected; ``too_few``: the test cannot reach ``ALPHA`` at these sample sizes."""


def sensor_label(sensors: str) -> str:
    """``LIDAR``, ``RADAR``, ``fusion``: how a sentence names a sensor set."""
    return {"lidar": "LIDAR", "radar": "RADAR"}.get(sensors, sensors)


def percent(x: float) -> str:
    """A fraction as a percentage with one decimal, without the sign: ``0.0876`` is ``8.8``."""
    return f"{100 * x:.1f}"


def p_value(p: float) -> str:
    """A p value: two significant digits below 0.1 (``1.7e-10``, ``0.029``), else two decimals."""
    return f"{p:.2g}" if p < 0.1 else f"{p:.2f}"


def number(v: float | None, digits: int = 3) -> str:
    """``v`` with ``digits`` decimals; ``–`` for none or nan, ``∞`` for an infinite one."""
    if v is None or math.isnan(v):
        return "–"
    return "∞" if math.isinf(v) else f"{v:.{digits}f}"


@functools.lru_cache(maxsize=1024)
def smallest_p(metric: str, n_a: int, n_b: int) -> float:
    """The smallest p value the test of ``metric`` can give samples of ``n_a`` and ``n_b`` trials: the
    test (``trials.stats``) on the most extreme data (every A trial collided and no B trial; every A
    distance below every B distance)."""
    if metric == "min_distance_m":
        return float(compare_distributions(list(range(n_a)), list(range(n_a, n_a + n_b)))["p"])
    return float(compare_rates(n_a, n_a, 0, n_b)["p"])


def verdict(test: Mapping[str, Any], alpha: float = ALPHA) -> Verdict:
    """What one comparison of ``campaign_statistics(...)["comparisons"]["tests"]`` says."""
    if smallest_p(test["metric"], test["n_a"], test["n_b"]) >= alpha:
        return "too_few"
    if test["p_holm"] >= alpha:
        return "none"
    if test["metric"] == "min_distance_m":
        better = float(test["rank_biserial"])  # > 0: A kept more distance
    else:
        better = test["k_a"] / test["n_a"] - test["k_b"] / test["n_b"]
        if test["metric"] == "collided":
            better = -better
    if better == 0:
        return "none"
    return "a" if better > 0 else "b"


@dataclass(frozen=True, slots=True)
class Headline:
    """One question answered for one condition: ``verdicts`` ``(A, B, verdict)`` for every pair."""

    condition: str
    metric: str
    question: str
    text: str
    verdicts: tuple[tuple[str, str, Verdict], ...]


def _join(parts: Sequence[str]) -> str:
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def _numbers(metric: str, cells: Sequence[Mapping[str, Any]]) -> str:
    """Each sensor set's own numbers: the first in full, the others after it."""
    parts = []
    for i, c in enumerate(cells):
        who = sensor_label(c["sensors"])
        if metric == "min_distance_m":
            d = c["min_distance_m"]
            if d["median"] is None:
                parts.append(f"{who} none finite")
                continue
            low, high = d["median_ci95"]
            ci = f" (95 % {number(low)}–{number(high)})" if low is not None and math.isfinite(low) else ""
            parts.append(f"{who} {number(d['median'])} m{ci}")
            continue
        r = c[metric]
        low, high = r["ci95"]
        verb = "collided in" if metric == "collided" else "reached the goal in"
        trials = " trials" if i == 0 else ""
        parts.append(f"{who}{' ' + verb if i == 0 else ' in'} {r['count']} of {r['n']}{trials} "
                     f"({percent(low)}–{percent(high)} %)")  # fmt: skip
    if metric == "min_distance_m":
        return "Median minimum distance (robot centre to obstacle surface): " + _join(parts) + "."
    return _join(parts) + "."


def _clause(t: Mapping[str, Any], v: Verdict, count: int) -> str:
    a, b = sensor_label(t["a"]), sensor_label(t["b"])
    metric, test = t["metric"], TESTS[t["metric"]]
    if v == "too_few":
        return (
            f"too few trials to tell {a} and {b} apart on this ({t['n_a']} and {t['n_b']}: the smallest "
            f"p {test} can give is {p_value(smallest_p(metric, t['n_a'], t['n_b']))}, not below {ALPHA})"
        )
    held = f"{test}, Holm-adjusted over {count} comparisons"
    p = f"p = {p_value(t['p_holm'])}, {held}; {p_value(t['p'])} unadjusted"
    win, lose, sign = (a, b, 1.0) if v != "b" else (b, a, -1.0)
    if metric == "min_distance_m":
        effect = f"rank-biserial {win} vs {lose} {sign * t['rank_biserial']:+.2f}"
        if v == "none":
            return f"no difference in distance kept between {a} and {b} was detected ({effect}; {p})"
        return f"{win} kept more distance than {lose} ({effect}; {p})"
    low, high = t["risk_difference_ci95"]
    d, low, high = (t["risk_difference"], low, high) if sign > 0 else (-t["risk_difference"], -high, -low)
    what = "collision" if metric == "collided" else "success"
    effect = (
        f"{what} risk difference {win} − {lose} {100 * d:+.1f} % (95 % {100 * low:+.1f} to {100 * high:+.1f})"
    )
    if v == "none":
        noun = "collisions" if metric == "collided" else "reaching the goal"
        return f"no difference in {noun} between {a} and {b} was detected ({effect}; {p})"
    if metric == "collided":
        return f"{win} is safer than {lose}: it collided less often ({effect}; {p})"
    return f"{win} reached the goal more often than {lose} ({effect}; {p})"


def headlines(statistics: Mapping[str, Any]) -> list[Headline]:
    """One :class:`Headline` per condition and question (``QUESTIONS``), in the cells' order, from
    ``trials.stats.campaign_statistics``: each sensor set's numbers, then a clause per pair of sensor
    sets saying which did better when the Holm-adjusted p value is below ``ALPHA``, that no difference
    was detected when it is not, or that the trials are too few for the test to ever reach ``ALPHA``."""
    comparisons = statistics["comparisons"]
    by_condition: dict[str, list[Mapping[str, Any]]] = {}
    for c in statistics["cells"]:
        by_condition.setdefault(c["condition"], []).append(c)
    out = []
    for condition, cells in by_condition.items():
        for metric, question in QUESTIONS:
            tests = [t for t in comparisons["tests"] if t["condition"] == condition and t["metric"] == metric]
            verdicts = tuple((t["a"], t["b"], verdict(t)) for t in tests)
            text = _numbers(metric, cells)
            if tests:
                pairs = zip(tests, verdicts, strict=True)
                sentence = "; ".join(_clause(t, v, comparisons["count"]) for t, (_, _, v) in pairs)
                text += " " + sentence[0].upper() + sentence[1:] + "."
            else:
                text += " Only one sensor set ran in this condition: nothing to compare."
            out.append(Headline(condition, metric, question, text, verdicts))
    return out


BETTER = {
    "collided": "safer",
    "success": "reached the goal more often",
    "min_distance_m": "kept more distance",
}


def tallies(items: Sequence[Headline]) -> list[str]:
    """Over every condition, per question and pair of sensor sets, how many verdicts of each kind
    :func:`headlines` gave (a count of its verdicts, nothing else): ``Collisions, LIDAR against RADAR
    over 6 conditions: LIDAR safer in 4, RADAR safer in 0, no difference detected in 2, too few trials
    in 0.``"""
    counts: dict[tuple[str, str, str], dict[Verdict, int]] = {}
    for h in items:
        for a, b, v in h.verdicts:
            tally = counts.setdefault((h.metric, a, b), {"a": 0, "b": 0, "none": 0, "too_few": 0})
            tally[v] += 1
    out = []
    for metric, question in QUESTIONS:
        for (m, a, b), n in counts.items():
            if m != metric:
                continue
            better, la, lb = BETTER[metric], sensor_label(a), sensor_label(b)
            total = sum(n.values())
            out.append(
                f"{question}, {la} against {lb} over {total} condition{'s' if total != 1 else ''}: "
                f"{la} {better} in {n['a']}, {lb} {better} in {n['b']}, no difference detected in "
                f"{n['none']}, too few trials in {n['too_few']}."
            )
    return out
