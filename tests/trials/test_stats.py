"""A campaign's statistics against known values (issue 12's LIDAR 0/80 vs RADAR 29/80, Newcombe 1998)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from omniant.trials.stats import (
    bootstrap_ci,
    campaign_statistics,
    compare_distributions,
    compare_rates,
    describe,
    holm,
    newcombe_difference,
    summary_markdown,
    wilson,
)


def test_wilson_intervals_of_the_issue() -> None:
    assert wilson(0, 80) == pytest.approx((0.0, 0.04582), abs=1e-5)  # 0-4.6 %
    assert wilson(29, 80) == pytest.approx((0.26571, 0.47189), abs=1e-5)  # 27-47 %
    low, high = wilson(80, 80)
    assert high == 1.0 and low == pytest.approx(1 - 0.04582, abs=1e-5)


def test_fisher_on_lidar_against_radar_and_fusion() -> None:
    lidar_radar = compare_rates(0, 80, 29, 80)
    assert lidar_radar["p"] == pytest.approx(1.658e-10, rel=1e-3)
    assert lidar_radar["risk_difference"] == pytest.approx(-29 / 80)
    assert lidar_radar["odds_ratio"] == 0.0
    assert lidar_radar["odds_ratio_haldane"] == pytest.approx((0.5 * 51.5) / (80.5 * 29.5))
    low, high = lidar_radar["risk_difference_ci95"]
    assert low < -29 / 80 < high < 0, "LIDAR collides less, the interval excludes 0"
    lidar_fusion = compare_rates(0, 80, 0, 80)
    assert lidar_fusion["p"] == 1.0 and lidar_fusion["risk_difference"] == 0.0
    assert math.isnan(lidar_fusion["odds_ratio"]) and lidar_fusion["odds_ratio_haldane"] == 1.0
    assert compare_rates(29, 80, 0, 80)["odds_ratio"] == math.inf


def test_newcombe_interval_of_his_example() -> None:
    """Newcombe (1998), Statistics in Medicine 17: 873-890, example (a): 56/70 - 48/80, method 10."""
    d, low, high = newcombe_difference(56, 70, 48, 80)
    assert d == pytest.approx(0.2)
    assert (low, high) == pytest.approx((0.0524, 0.3339), abs=1e-4)


def test_mann_whitney_and_rank_biserial() -> None:
    apart = compare_distributions([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    assert apart["u"] == 0.0 and apart["rank_biserial"] == -1.0
    assert apart["p"] == pytest.approx(0.1)  # exact: 2 of the 20 orderings are this extreme
    assert compare_distributions([4.0, 5.0, 6.0], [1.0, 2.0, 3.0])["rank_biserial"] == 1.0
    mixed = compare_distributions([1.0, 4.0], [2.0, 3.0])
    assert mixed["rank_biserial"] == 0.0 and mixed["p"] == 1.0
    same = compare_distributions([0.3, 0.3], [0.3, 0.3, 0.3])
    assert same["p"] == 1.0 and same["rank_biserial"] == 0.0


def test_holm_adjustment() -> None:
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.001]) == pytest.approx([0.5, 0.002])
    assert holm([0.9, 0.8]) == [1.0, 1.0] and holm([]) == []


def test_describe_with_seeded_bootstrap_intervals() -> None:
    values = [0.25, 0.31, 0.28, 0.22, 0.35, 0.30, 0.27, 0.29, 0.26, 0.33]
    d = describe(values, "cell|min_distance_m")
    assert d["n"] == 10 and d["mean"] == pytest.approx(0.286) and d["median"] == pytest.approx(0.285)
    assert d["std"] == pytest.approx(float(np.std(values, ddof=1))) and d["std"] > float(np.std(values))
    for stat in ("mean", "median"):
        low, high = d[f"{stat}_ci95"]
        assert min(values) <= low < d[stat] < high <= max(values)
    assert describe(values, "cell|min_distance_m") == d, "seeded: the same intervals every time"
    assert describe(values, "other|min_distance_m")["mean_ci95"] != d["mean_ci95"], "seeded per cell"
    with_inf = describe([*values, math.inf], "c")
    assert with_inf["n"] == 10 and with_inf["non_finite"] == 1 and with_inf["mean"] == pytest.approx(0.286)
    one = describe([0.3], "c")
    assert one["std"] is None and all(math.isnan(v) for v in one["mean_ci95"])
    assert describe([0.3, 0.3, 0.3], "c")["median_ci95"] == [0.3, 0.3]
    assert describe([math.inf], "c")["mean"] is None


def test_bootstrap_takes_its_generator_and_survives_a_degenerate_sample() -> None:
    x = [0.0] * 19 + [1.0]
    a = bootstrap_ci(x, "median", np.random.default_rng(3))
    b = bootstrap_ci(x, "median", np.random.default_rng(3))
    assert a == b and all(math.isfinite(v) for v in a)
    wide = bootstrap_ci(list(np.random.default_rng(0).normal(size=3000)), "mean", np.random.default_rng(1))
    assert -0.1 < wide[0] < wide[1] < 0.1, "above BCA_MAX_N values: percentile, in batches"


def _rows(sensors: str, collisions: int, n: int = 80, cell_extra: str = "") -> list[dict[str, Any]]:
    rng = np.random.default_rng(len(sensors) + collisions)
    rows = []
    for i in range(n):
        collided = i < collisions
        rows.append({
            "cell": f"course1 static {sensors} prototype thesis{cell_extra}", "course": "course1",
            "moving": False, "plant": "prototype", "planner": "thesis", "params": {}, "sensors": sensors,
            "seed": i,
            "success": not collided, "collided": collided, "end_reason": "collision" if collided else "goal",
            "min_distance_m": 0.14 if collided else 0.29 + 0.01 * rng.random(), "time_s": 20.0 + i % 3,
            "path_length_m": 4.4, "smoothness": 1.6, "safe_distance_violations": int(collided),
            "final_odometry_error_m": 0.05, "nominal_gap_m": 0.01,
        })  # fmt: skip
    return rows


def test_campaign_statistics_per_cell_and_between_sensor_sets() -> None:
    rows = _rows("lidar", 0) + _rows("radar", 29) + _rows("fusion", 0)
    stats = campaign_statistics(rows)
    lidar, radar, _ = stats["cells"]
    assert lidar["collided"] == {"count": 0, "n": 80, "rate": 0.0, "ci95": list(wilson(0, 80))}
    assert radar["collided"]["count"] == 29 and radar["success"]["count"] == 51
    assert radar["safe"]["count"] == 51 and radar["end_reasons"] == {"collision": 29, "goal": 51}
    assert radar["min_distance_m"]["min"] == 0.14 and radar["min_distance_m"]["std"] > 0
    comp = stats["comparisons"]
    assert comp["count"] == 9, "3 pairs x (collision, success, min distance)"
    by = {(t["a"], t["b"], t["metric"]): t for t in comp["tests"]}
    assert by["lidar", "radar", "collided"]["p"] == pytest.approx(1.658e-10, rel=1e-3)
    assert by["lidar", "radar", "collided"]["p_holm"] == pytest.approx(9 * 1.658e-10, rel=1e-3)
    assert by["lidar", "fusion", "collided"]["p"] == 1.0
    assert by["lidar", "radar", "min_distance_m"]["rank_biserial"] > 0.3, "LIDAR keeps more distance"
    assert all(t["p_holm"] >= t["p"] for t in comp["tests"])
    text = summary_markdown("issue 12", stats)
    assert "| 0/80 (0.0 %; 0.0–4.6 %) |" in text and "29/80 (36.2 %; 26.6–47.2 %)" in text
    assert "9 comparisons" in text and "| lidar vs radar | collisions (Fisher) | 0/80 | 29/80 |" in text
    assert "1.7e-10" in text


def test_conditions_are_compared_apart() -> None:
    rows = _rows("lidar", 0, 10) + _rows("radar", 5, 10)
    other = [
        dict(r, params={"avoidance.safety_margin_m": 0.08})
        for r in _rows("lidar", 1, 10, " m") + _rows("radar", 2, 10, " m")
    ]
    stats = campaign_statistics(rows + other)
    assert len(stats["cells"]) == 4 and stats["comparisons"]["count"] == 6
    conditions = {t["condition"] for t in stats["comparisons"]["tests"]}
    assert conditions == {
        "course1 static prototype thesis",
        "course1 static prototype thesis avoidance.safety_margin_m=0.08",
    }
    alone = campaign_statistics(_rows("lidar", 0, 5))
    assert alone["comparisons"]["count"] == 0 and "nothing to compare" in summary_markdown("x", alone)
