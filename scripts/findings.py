"""The tables of docs/findings.md from campaign databases: ``python scripts/findings.py DIR[:COMMIT]...``.

Each ``DIR`` is a campaign's folder (``omniant trials --out DIR`` or ``omniant campaign SPEC --out
DIR``: its ``campaign.sqlite``); ``COMMIT`` names the commit that ran it, printed beside the date of
its newest row (the database file's modification time, UTC). Prints Markdown on standard output:
per campaign, a line of what was measured, then

- a table per cell: rates with 95 % Wilson intervals, medians and means with 95 % bootstrap
  intervals (``omniant.trials.stats``, the campaign's own statistics, so the numbers are the ones its
  ``summary.md`` gives);
- the between-sensor tests (Fisher's exact test on collisions and successes, the Mann-Whitney U test
  on the minimum distance; effect sizes; Holm-adjusted over the number of comparisons stated);
- when the campaign has faults, a table per fault (collisions, protective stops, time to stop,
  recovered);
- when it is the thesis' matrix (courses 1 and 2, LIDAR, RADAR and fusion), the thesis'
  observations (a)-(f), each with the statistic that supports or contradicts it and the verdict the
  data gives (``holds`` / ``does not hold`` at the 5 % level, two sided).

With ``--pool`` the generated worlds of one family (``cluttered-0000``, ``cluttered-0001``, ...; the
crowd scenes ``crowd-NNNN``) count as one course, ``cluttered-*``: each of their cells and the
comparisons between sensor sets pool the family's worlds (a campaign of 36 scenes and 3 seeds has
then one cell of 108 trials per sensor set, not 36 of 3).

With ``--page docs/findings.md`` the Markdown replaces what lies between the page's two marker lines
(``BEGIN`` and ``END``) instead, the rest of the page kept. Bad input (a folder without a database,
an unreadable one, a page without its markers) is one line on standard error, exit 2, nothing
written.
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from omniant.trials.metrics import SAFE_DISTANCE_M
from omniant.trials.stats import campaign_statistics, compare_distributions, describe, wilson
from omniant.trials.store import DB_NAME, CampaignStore

SENSOR_ORDER = {"lidar": 0, "radar": 1, "fusion": 2}
ALPHA = 0.05
NAMES = {"lidar": "LIDAR", "radar": "RADAR", "fusion": "fusion"}


def _pct(r: Mapping[str, Any]) -> str:
    if not r["n"]:
        return "–"
    low, high = r["ci95"]
    return f"{r['count']}/{r['n']} ({100 * low:.1f}–{100 * high:.1f} %)"


def _num(v: float | None, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{v:.{digits}f}"


def _stat(d: Mapping[str, Any], stat: str = "median", digits: int = 3) -> str:
    if d[stat] is None:
        return "–"
    low, high = d[f"{stat}_ci95"]
    return f"{_num(d[stat], digits)} [{_num(low, digits)}, {_num(high, digits)}]"


def _p(p: float) -> str:
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"


def load(folder: Path) -> list[dict[str, Any]]:
    """The rows of the campaign in ``folder``, sorted by course, obstacles, fault, sensor set, seed."""
    db = folder / DB_NAME
    if not db.is_file():
        raise SystemExit(f"findings: {folder}: no {DB_NAME} (not a campaign's folder)")
    with CampaignStore(db) as store:
        rows = store.rows()
    if not rows:
        raise SystemExit(f"findings: {db}: no trials stored")
    rows.sort(
        key=lambda r: (
            r["course"],
            r["moving"],
            r["planner"],
            r.get("fault") or "",
            SENSOR_ORDER.get(r["sensors"], 9),
            r["seed"],
        )
    )
    return rows


def measured_line(folder: Path, commit: str | None, rows: Sequence[Mapping[str, Any]]) -> str:
    when = dt.datetime.fromtimestamp((folder / DB_NAME).stat().st_mtime, dt.UTC).strftime("%Y-%m-%d %H:%M")
    seeds = sorted({r["seed"] for r in rows})
    per_cell: dict[str, int] = {}
    for r in rows:
        per_cell[r["cell"]] = per_cell.get(r["cell"], 0) + 1
    versions = ", ".join(sorted({str(r["omniant_version"]) for r in rows}))
    pools = sorted({str(r["course"]) for r in rows if str(r["course"]).endswith("-*")})
    what = "trials a cell (pooled: " + ", ".join(pools) + "; " if pools else "seeds a cell ("
    return (
        f"{len(rows)} trials in {len(per_cell)} cells, {min(per_cell.values())}–{max(per_cell.values())} "
        f"{what}seeds {seeds[0]}–{seeds[-1]}); newest row stored {when} UTC, "
        f"commit {commit or 'not given'}, omniant {versions}."
    )


def cell_table(stats: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> list[str]:
    first = {r["cell"]: r for r in reversed(rows)}
    out = [
        "| course | obstacles | planner | sensors | trials | success | collisions | ≥ 0.2 m "
        "| min distance m: median [95 %] (worst) | smoothness rad/m: median [95 %] "
        "| final odometry error m: mean [95 %] | gap to the nominal model m: median [95 %] |",
        "|---|---|---|---|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    for c in stats["cells"]:
        r = first[c["cell"]]
        d = c["min_distance_m"]
        out.append(
            f"| {r['course']} | {'static+moving' if r['moving'] else 'static'} | {r['planner']} "
            f"| {r['sensors']} | {c['trials']} | {_pct(c['success'])} | {_pct(c['collided'])} "
            f"| {_pct(c['safe'])} | {_stat(d)} ({_num(d['min'])}) | {_stat(c['smoothness'], digits=2)} "
            f"| {_stat(c['final_odometry_error_m'], 'mean')} | {_stat(c['nominal_gap_m'])} |"
        )
    return out


def tests_table(stats: Mapping[str, Any]) -> list[str]:
    comp = stats["comparisons"]
    if not comp["count"]:
        return ["No condition has more than one sensor set: nothing to compare."]
    out = [
        f"{comp['count']} comparisons (three per pair of sensor sets within a condition); p (Holm): "
        "Holm–Bonferroni adjusted over all of them. RD: risk difference A − B with its 95 % Newcombe "
        "interval; OR: Haldane–Anscombe odds ratio (+0.5 to every count); rank-biserial +1: every A "
        "trial kept more distance than every B trial.",
        "",
        "| condition | A vs B | collisions A; B (Fisher) | RD [95 %] | p (Holm) | successes A; B | RD [95 %] "
        "| p (Holm) | min distance: rank-biserial | p (Holm) |",
        "|---|---|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    by_pair: dict[tuple[str, str, str], dict[str, Mapping[str, Any]]] = {}
    for t in comp["tests"]:
        by_pair.setdefault((t["condition"], t["a"], t["b"]), {})[t["metric"]] = t
    for (cond, a, b), ts in by_pair.items():
        cells = []
        for metric in ("collided", "success"):
            t = ts[metric]
            low, high = t["risk_difference_ci95"]
            cells += [
                f"{t['k_a']}/{t['n_a']}; {t['k_b']}/{t['n_b']}",
                f"{100 * t['risk_difference']:+.1f} % [{100 * low:+.1f}, {100 * high:+.1f}]",
                f"{_p(t['p'])} ({_p(t['p_holm'])})",
            ]
        m = ts["min_distance_m"]
        cells += [f"{m['rank_biserial']:+.2f}", f"{_p(m['p'])} ({_p(m['p_holm'])})"]
        out.append(f"| {cond} | {a} vs {b} | " + " | ".join(cells) + " |")
    return out


def faults_table(stats: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> list[str]:
    cells = [c for c in stats["cells"] if c.get("fault")]
    if not cells:
        return []
    under: dict[str, int] = {}
    for r in rows:
        under[r["cell"]] = under.get(r["cell"], 0) + (float(r["min_distance_m"]) < SAFE_DISTANCE_M)
    out = [
        "| fault | sensors | trials | collisions | protective stop | time to stop s: median [95 %] (max) "
        "| recovered | min distance m: worst | trials under 0.2 m | end reasons |",
        "|---|---|--:|--:|--:|--:|--:|--:|--:|---|",
    ]
    for c in cells:
        t = c["time_to_stop_s"]
        ends = ", ".join(f"{k} {v}" for k, v in c["end_reasons"].items())
        out.append(
            f"| {c['fault']} | {c['sensors']} | {c['trials']} | {_pct(c['collided'])} | {_pct(c['stopped'])} "
            f"| {_stat(t)} ({_num(t['max'])}) | {_pct(c['recovered'])} | {_num(c['min_distance_m']['min'])} "
            f"| {under[c['cell']]} | {ends} |"
        )
    return out


def _values(rows: Sequence[Mapping[str, Any]], metric: str, **match: Any) -> np.ndarray:
    out = [r[metric] for r in rows if all(r[k] == v for k, v in match.items())]
    return np.asarray([math.nan if v is None else float(v) for v in out], dtype=np.float64)


def _rate(rows: Sequence[Mapping[str, Any]], metric: str, sensors: str) -> tuple[int, int, str]:
    got = [r for r in rows if r["sensors"] == sensors]
    if metric == "safe":
        k = sum(float(r["min_distance_m"]) >= SAFE_DISTANCE_M for r in got)
    else:
        k = sum(bool(r[metric]) for r in got)
    low, high = wilson(k, len(got)) if got else (math.nan, math.nan)
    return k, len(got), f"{k}/{len(got)} ({100 * low:.1f}–{100 * high:.1f} %)"


def _compare(x: np.ndarray, y: np.ndarray) -> tuple[str, float, float]:
    """Medians, rank-biserial (x over y) and the Mann-Whitney p of two samples (finite values)."""
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if x.size == 0 or y.size == 0:
        return "–", math.nan, math.nan
    t = compare_distributions(x, y)
    return f"median {np.median(x):.3f} against {np.median(y):.3f}", float(t["rank_biserial"]), float(t["p"])


def _verdict(holds: bool) -> str:
    return "**holds**" if holds else "**does not hold**"


def observations(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The thesis' observations (a)-(f) (docs/findings.md quotes them) against the rows, each with its
    statistic and the verdict at ``ALPHA`` (two sided)."""
    sets = [s for s in ("lidar", "radar", "fusion") if any(r["sensors"] == s for r in rows)]
    conds = sorted({(r["course"], bool(r["moving"])) for r in rows})
    out = ["**(a) Every trial reaches the waypoint without collision and keeps ≥ 0.2 m.**", ""]
    for s in sets:
        ks, n, succ = _rate(rows, "success", s)
        kc, _, coll = _rate(rows, "collided", s)
        kf, _, safe = _rate(rows, "safe", s)
        out.append(
            f"- {NAMES[s]}: success {succ}, collisions {coll}, kept 0.2 m {safe}: "
            f"{_verdict(ks == n and kc == 0 and kf == n)}."
        )
    out += [
        "",
        "**(b) Course 2's minimum distances are lower than course 1's.** Mann–Whitney U on the "
        "minimum distance, course 2 against course 1 (rank-biserial < 0: course 2 lower):",
        "",
    ]
    courses = sorted({r["course"] for r in rows})
    if len(courses) < 2:
        out.append("- not measured here (one course).")
    else:
        c1, c2 = courses[0], courses[1]
        for s in sets:
            for moving in sorted({m for _, m in conds}):
                text, rb, p = _compare(
                    _values(rows, "min_distance_m", course=c2, moving=moving, sensors=s),
                    _values(rows, "min_distance_m", course=c1, moving=moving, sensors=s),
                )
                where = f"{NAMES[s]}, {'with movers' if moving else 'static'}"
                if text == "–":
                    out.append(f"- {where}: no trials on one of the two courses.")
                    continue
                out.append(
                    f"- {where}: {text} m, rank-biserial {rb:+.2f}, p = {_p(p)}: "
                    f"{_verdict(p < ALPHA and rb < 0)}."
                )
    for letter, a, b, metric, claim in (
        ("c", "radar", "lidar", "smoothness", "RADAR-only trajectories are less smooth than LIDAR-only ones"),
        ("d", "fusion", "lidar", "smoothness", "Fusion brings that back near LIDAR-only"),
        ("e", "", "", "final_odometry_error_m", "Odometry error grows with distance on the prototype plant"),
        (
            "f",
            "radar",
            "lidar",
            "nominal_gap_m",
            "The nominal simulation tracks the prototype run less closely with RADAR only",
        ),
    ):
        out += ["", f"**({letter}) {claim}.**"]
        if letter == "e":
            out += ["", *_odometry(rows)]
            continue
        if a not in sets or b not in sets:
            out += ["", f"- not measured here (no {NAMES[a] if a not in sets else NAMES[b]} trials)."]
            continue
        unit = "rad/m" if metric == "smoothness" else "m (mean distance between the two true paths)"
        how_test = (
            "medians; near: the fusion's median recovers over half the RADAR's excess over the LIDAR's"
            if letter == "d"
            else (f"Mann–Whitney U (rank-biserial > 0: {NAMES[a]} higher)")
        )
        out[-1] += f" {metric} of {NAMES[a]} against {NAMES[b]}, {unit}; {how_test}:"
        out.append("")
        for course, moving in conds:
            where = f"{course} {'with movers' if moving else 'static'}"
            text, rb, p = _compare(
                _values(rows, metric, course=course, moving=moving, sensors=a),
                _values(rows, metric, course=course, moving=moving, sensors=b),
            )
            if text == "–":
                why = " (a campaign without the nominal twin has no gap)" if letter == "f" else ""
                out.append(f"- {where}: no trials of one of the two{why}.")
                continue
            if letter == "d":  # near: more than half of the RADAR's excess over the LIDAR's recovered
                fa, fb, fr = (
                    np.nanmedian(_values(rows, metric, course=course, moving=moving, sensors=x))
                    for x in (a, b, "radar")
                )
                share = (fr - fa) / (fr - fb) if fr != fb else math.nan
                ok = bool(share > 0.5)
                how = (
                    f"{100 * share:.0f} % of the RADAR's excess ({fr:.3f}) recovered; against the LIDAR "
                    f"{100 * (fa / fb - 1):+.0f} %, rank-biserial {rb:+.2f}, Mann–Whitney p = {_p(p)}"
                )
            else:
                ok, how = p < ALPHA and rb > 0, f"rank-biserial {rb:+.2f}, p = {_p(p)}"
            out.append(f"- {where}: {text}, {how}: {_verdict(ok)}.")
    return out


def _odometry(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    from scipy.stats import spearmanr

    proto = [r for r in rows if r["plant"] == "prototype" and r["final_odometry_error_m"] is not None]
    if len(proto) < 3:
        return ["- no prototype-plant trials."]
    err = np.asarray([float(r["final_odometry_error_m"]) for r in proto])
    path = np.asarray([float(r["path_length_m"]) for r in proto])
    rho, p = spearmanr(path, err)
    long = path > 0.5
    per_m = describe(1000.0 * err[long] / path[long], "odometry|per_m")
    return [
        f"- over {len(proto)} trials: Spearman ρ = {float(rho):+.2f} between path length and final "
        f"odometry error (p = {_p(float(p))}); {_stat(per_m)} mm per metre travelled (median [95 %], "
        f"trials over 0.5 m): {_verdict(float(p) < ALPHA and float(rho) > 0)}."
    ]


GENERATED = re.compile(r"^(?P<family>.+)-(?P<index>\d{4})$")
"""A generated world's or scene's name (``cluttered-0012``, ``crowd-0007``): its family and index."""


def pooled(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """``rows`` with every generated world of a family counted as one course (``crowd-*``): the cells
    and conditions of the statistics then pool its worlds (``--pool``); other courses as they are."""
    out = []
    for r in rows:
        m = GENERATED.match(str(r["course"]))
        if m is None:
            out.append(dict(r))
            continue
        family = f"{m['family']}-*"
        cell = str(r["cell"])
        assert cell.startswith(f"{r['course']} "), cell  # trials.campaign.cell_name: the course first
        out.append({**r, "course": family, "cell": family + cell[len(str(r["course"])) :]})
    return out


def fragment(folder: Path, commit: str | None, pool: bool = False) -> str:
    rows = pooled(load(folder)) if pool else load(folder)
    stats = campaign_statistics(rows)
    lines = [f"### `{folder.name}`", "", measured_line(folder, commit, rows), ""]
    faults = faults_table(stats, rows)
    if faults:
        lines += ["Per fault and sensor set:", "", *faults, ""]
    else:
        lines += [*cell_table(stats, rows), ""]
    lines += ["Between the sensor sets:", "", *tests_table(stats), ""]
    thesis_courses = {"course1", "course2"} <= {r["course"] for r in rows}  # the thesis' matrix
    if {"lidar", "radar"} <= {r["sensors"] for r in rows} and not faults and thesis_courses:
        lines += ["The thesis' observations against these trials:", "", *observations(rows), ""]
    return "\n".join(lines)


BEGIN, END = "<!-- scripts/findings.py: begin -->", "<!-- scripts/findings.py: end -->"


def splice(page: Path, text: str) -> None:
    """Put ``text`` between the page's ``BEGIN`` and ``END`` markers (what lies outside is kept)."""
    try:
        old = page.read_text(encoding="utf-8")
    except OSError as e:
        raise SystemExit(f"findings: --page {page}: cannot read it: {e.strerror or e}") from None
    if old.count(BEGIN) != 1 or old.count(END) != 1 or old.index(BEGIN) > old.index(END):
        raise SystemExit(f"findings: --page {page}: needs one {BEGIN} line and one {END} line after it")
    head, rest = old.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    page.write_text(f"{head}{BEGIN}\n\n{text.rstrip()}\n\n{END}{tail}", encoding="utf-8")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaigns", nargs="+", metavar="DIR[:COMMIT]", help="campaign folders")
    ap.add_argument("--page", type=Path, help="write into this page between its markers, not to stdout")
    ap.add_argument(
        "--pool", action="store_true",
        help="count the generated worlds of a family (cluttered-NNNN, crowd-NNNN) as one course",
    )  # fmt: skip
    args = ap.parse_args(argv)
    try:
        parts = []
        for item in args.campaigns:
            folder, _, commit = item.partition(":")
            parts.append(fragment(Path(folder), commit or None, pool=args.pool))
        if args.page is not None:
            splice(args.page, "\n".join(parts))
            return 0
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    except Exception as e:  # an unreadable database: one line, not a traceback
        print(f"findings: {e}", file=sys.stderr)
        return 2
    sys.stdout.write("\n".join(parts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
