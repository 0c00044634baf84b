"""``DIR/report.html``: the headline sentences (every branch, on constructed rows), the worst and median
trials, the page's structure and files, determinism and atomicity on a real tiny campaign, ``--open``,
and the page rendered in headless Chromium where one is installed."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest

from omniant.cli import main
from omniant.trials import campaign_report
from omniant.trials.campaign import cell_name, run_campaign
from omniant.trials.campaign_headlines import Headline, headlines, smallest_p, verdict
from omniant.trials.campaign_report import ASSETS, REPORT_NAME, pick_trials, render_report
from omniant.trials.executors import LocalExecutor
from omniant.trials.spec import load_spec
from omniant.trials.stats import campaign_statistics
from omniant.trials.store import DB_NAME, METRICS, CampaignStore

# ------------------------------------------------------------------------------------ constructed rows


def _rows(
    sensors: str, outcomes: list[tuple[bool, bool, float]], course: str = "course1"
) -> list[dict[str, Any]]:
    """One row per ``(collided, success, min_distance_m)``, seeds 0.. in order."""
    cell = cell_name(course, True, sensors, "prototype", "thesis", {})
    rows = []
    for seed, (collided, success, distance) in enumerate(outcomes):
        row: dict[str, Any] = {k: 0.0 for k in METRICS}
        row.update(
            key=hashlib.sha256(f"{cell}|{seed}".encode()).hexdigest(), cell=cell, course=course,
            course_source=course, moving=True, sensors=sensors, plant="prototype", planner="thesis",
            seed=seed, omniant_version="0", params={}, success=success, collided=collided,
            end_reason="collision" if collided else ("goal" if success else "timeout"),
            min_distance_m=distance, safe_distance_violations=int(distance < 0.2), time_s=10.0 + seed,
            path_length_m=3.0, nominal_success=True, nominal_gap_m=0.01 * seed, config_sha256="c",
        )  # fmt: skip
        rows.append(row)
    return rows


def _clean(n: int, distance: float = 0.3) -> list[tuple[bool, bool, float]]:
    return [(False, True, distance + 0.001 * i) for i in range(n)]


def _crashing(n: int, k: int) -> list[tuple[bool, bool, float]]:
    return [(True, False, 0.1 + 0.001 * i) for i in range(k)] + _clean(n - k)


def _headline(rows: list[dict[str, Any]], metric: str) -> Headline:
    (h,) = [h for h in headlines(campaign_statistics(rows)) if h.metric == metric]
    return h


def test_smallest_p_is_the_tests_own_at_the_most_extreme_data() -> None:
    assert smallest_p("collided", 3, 3) == pytest.approx(0.1)  # 2 / C(6, 3)
    assert smallest_p("collided", 4, 4) == pytest.approx(2 / 70)
    assert smallest_p("min_distance_m", 3, 3) == pytest.approx(0.1)
    assert smallest_p("success", 1, 10) == pytest.approx(1 / 11)  # one trial against ten: "too few"
    assert smallest_p("success", 1, 40) == pytest.approx(1 / 41)


def test_collisions_lidar_safer_states_the_numbers_and_the_verdict() -> None:
    rows = _rows("lidar", _clean(40)) + _rows("radar", _crashing(40, 20))
    h = _headline(rows, "collided")
    assert h.verdicts == (("lidar", "radar", "a"),)
    assert h.text.startswith(
        "LIDAR collided in 0 of 40 trials (0.0–8.8 %) and RADAR in 20 of 40 (35.2–64.8 %). "
        "LIDAR is safer than RADAR: it collided less often (collision risk difference LIDAR − RADAR -50.0 %"
    )
    assert "Fisher's exact, Holm-adjusted over 3 comparisons" in h.text


def test_collisions_the_second_set_safer_names_it_first() -> None:
    rows = _rows("lidar", _crashing(40, 20)) + _rows("radar", _clean(40))
    h = _headline(rows, "collided")
    assert h.verdicts == (("lidar", "radar", "b"),)
    assert (
        "RADAR is safer than LIDAR: it collided less often (collision risk difference RADAR − LIDAR -50.0 %"
        in h.text
    )


def test_no_difference_detected_is_said_with_the_interval() -> None:
    rows = _rows("lidar", _clean(40)) + _rows("fusion", _clean(40))
    h = _headline(rows, "collided")
    assert h.verdicts == (("lidar", "fusion", "none"),)
    said = "No difference in collisions between LIDAR and fusion was detected (collision risk difference"
    assert f"{said} LIDAR − fusion +0.0 % (95 % -8.8 to +8.8); p = 1.00" in h.text


def test_too_few_trials_is_said_with_the_smallest_reachable_p() -> None:
    rows = _rows("lidar", _clean(3)) + _rows("radar", _crashing(3, 3))
    for metric in ("collided", "success", "min_distance_m"):
        h = _headline(rows, metric)
        assert h.verdicts == (("lidar", "radar", "too_few"),), metric
        assert "Too few trials to tell LIDAR and RADAR apart on this (3 and 3: the smallest p" in h.text
        assert "can give is 0.10, not below 0.05)" in h.text


def test_success_and_distance_verdicts_follow_the_data() -> None:
    rows = _rows("lidar", _clean(30, distance=0.5)) + _rows("radar", _crashing(30, 15))
    assert _headline(rows, "success").verdicts == (("lidar", "radar", "a"),)
    assert "LIDAR reached the goal more often than RADAR" in _headline(rows, "success").text
    d = _headline(rows, "min_distance_m")
    assert d.verdicts == (("lidar", "radar", "a"),)
    assert "LIDAR kept more distance than RADAR (rank-biserial LIDAR vs RADAR +1.00;" in d.text
    flipped = _rows("lidar", _clean(30, distance=0.25)) + _rows("radar", _clean(30, distance=0.6))
    d = _headline(flipped, "min_distance_m")
    assert d.verdicts == (("lidar", "radar", "b"),)
    assert "RADAR kept more distance than LIDAR (rank-biserial RADAR vs LIDAR +1.00;" in d.text
    assert d.text.startswith("Median minimum distance (robot centre to obstacle surface): LIDAR 0.265 m")


def test_a_p_below_alpha_that_holm_lifts_above_it_is_no_difference() -> None:
    rows = _rows("lidar", _clean(4, distance=0.2)) + _rows("radar", _clean(4, distance=0.4))
    d = _headline(rows, "min_distance_m")
    assert d.verdicts == (("lidar", "radar", "none"),)
    assert "p = 0.086, Mann–Whitney U, Holm-adjusted over 3 comparisons; 0.029 unadjusted" in d.text


def test_three_sensor_sets_give_a_clause_per_pair_and_one_set_says_nothing_to_compare() -> None:
    rows = (_rows("lidar", _clean(20)) + _rows("radar", _crashing(20, 12)) + _rows("fusion", _clean(20))
            + _rows("lidar", _clean(5), course="course2"))  # fmt: skip
    by = {(h.condition.split()[0], h.metric): h for h in headlines(campaign_statistics(rows))}
    assert len(by) == 6
    h = by["course1", "collided"]
    assert [v for _, _, v in h.verdicts] == ["a", "none", "b"]  # lidar-radar, lidar-fusion, radar-fusion
    assert "Holm-adjusted over 9 comparisons" in h.text
    assert "fusion is safer than RADAR" in h.text
    assert "LIDAR collided in 0 of 20 trials" in h.text and "RADAR in 12 of 20" in h.text
    assert "fusion in 0 of 20" in h.text
    assert by["course2", "collided"].text.endswith(
        "Only one sensor set ran in this condition: nothing to compare."
    )
    assert verdict({"metric": "collided", "n_a": 20, "n_b": 20, "k_a": 0, "k_b": 12, "p_holm": 0.049}) == "a"
    assert (
        verdict({"metric": "collided", "n_a": 20, "n_b": 20, "k_a": 0, "k_b": 12, "p_holm": 0.05}) == "none"
    )


def test_worst_is_a_collision_first_then_the_closest_and_median_the_lower_median() -> None:
    outcomes = [(False, True, 0.30), (False, True, 0.12), (True, False, 0.15), (False, True, 0.40),
                (False, True, 0.35)]  # fmt: skip
    ((role_w, worst), (role_m, median)) = pick_trials(_rows("lidar", outcomes))[
        "course1 moving lidar prototype thesis"
    ]
    assert (role_w, worst["seed"], role_m, median["seed"]) == ("worst", 2, "median", 0)  # sorted: .12 .15 .30
    ((_, worst), (_, median)) = pick_trials(_rows("radar", [(False, True, d) for d in (0.3, 0.2, 0.5, 0.1)]))[
        "course1 moving radar prototype thesis"
    ]
    assert (worst["seed"], median["seed"]) == (3, 1)  # sorted .1 .2 .3 .5: lower median .2
    assert [
        r for r, _ in pick_trials(_rows("lidar", _clean(1)))["course1 moving lidar prototype thesis"]
    ] == ["worst"]


class _Page(HTMLParser):
    """The tags, attributes and text of a page; fails on mismatched tags of the report's own."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.cell_rows: list[str] = []
        self.headlines: list[str] = []
        self.articles: list[str] = []
        self.text: list[str] = []
        self._open: list[str] = []
        self._in: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag not in ("meta", "link", "img", "br"):
            self._open.append(tag)
        if tag == "img":
            self.images.append(str(a["src"]))
        if a.get("class") == "headline":
            self._in = "headline"
            self.headlines.append("")
        if a.get("class") == "cell-row":
            self._in = "cell"
        if tag == "article":
            self.articles.append(str(a["id"]))

    def handle_endtag(self, tag: str) -> None:
        assert self._open.pop() == tag, tag
        if tag == "p" and self._in == "headline":
            self._in = None

    def handle_data(self, data: str) -> None:
        self.text.append(data)
        if self._in == "headline":
            self.headlines[-1] += data
        elif self._in == "cell" and data.strip():
            self.cell_rows.append(data.strip())
            self._in = None


def _parse(html: str) -> _Page:
    page = _Page()
    page.feed(html)
    page.close()
    assert page._open == []
    return page


def test_the_page_has_every_cell_every_headline_and_labels_what_each_number_is() -> None:
    rows = (_rows("lidar", _clean(20)) + _rows("radar", _crashing(20, 12)) + _rows("fusion", _clean(20))
            + _rows("lidar", _clean(3), course="course2") + _rows("radar", _crashing(3, 3), course="course2")
            + _rows("lidar", _clean(3), course="course3"))  # fmt: skip
    stats = campaign_statistics(rows)
    html = render_report(name="t<&>", spec="s.yaml", rows=rows, statistics=stats, picked=pick_trials(rows),
                         figures={})  # fmt: skip
    page = _parse(html)
    cells = [c["cell"] for c in stats["cells"]]
    assert len(cells) == 6 and page.cell_rows == cells
    assert len(page.articles) == len(cells)
    questions = ["Collisions", "Reaching the goal", "Distance kept"]
    assert [h.split(".")[0] for h in page.headlines] == questions * 3
    assert [h.text for h in headlines(stats)] == [h.split(". ", 1)[1].strip() for h in page.headlines]
    collisions = " ".join(page.headlines[::3])
    for branch in ("LIDAR is safer than RADAR", "fusion is safer than RADAR",  # A better, B better
                   "no difference in collisions between LIDAR and fusion was detected",
                   "Too few trials to tell LIDAR and RADAR apart", "Only one sensor set ran"):  # fmt: skip
        assert collisions.count(branch) == 1, branch
    text = " ".join(page.text)
    for label in ("A better", "B better", "no difference detected", "too few trials"):  # the verdict column
        assert f"<td>{label}</td>" in html, label
    assert page.images == [f"{ASSETS}/rates.png", f"{ASSETS}/min_distance.png"]  # no trial drawn: none shown
    assert ("Collisions, LIDAR against RADAR over 2 conditions: LIDAR safer in 1, RADAR safer in 0, no "
            "difference detected in 0, too few trials in 1.") in text  # fmt: skip
    assert "Collisions, RADAR against fusion over 1 condition: RADAR safer in 0, fusion safer in 1," in text
    assert "Campaign t<&>" in text and "<&>" not in html  # escaped
    assert "nominal-model gap" in text and "not a real robot against a simulation" in text
    assert "protective stops" in text and "end: timeout" in text and "end: collision" in text
    assert text.count("Not drawn: the trial is not in this run's plan.") == 6 * 2


# ------------------------------------------------------------------------------------ a real campaign

TINY = """\
format: 1
name: tiny
courses: [course1]
obstacles: [moving]
sensors: [lidar, radar]
plants: [prototype]
planners: [thesis]
set: {loop.timeout_s: 1.5}
seeds: 3
"""


def _tree(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
        and p.name not in ("campaign.sqlite", "campaign.sqlite-wal", "campaign.sqlite-shm")
        and p.name != "campaign.lock"
    }


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished campaign of 6 trials (2 cells of 3 seeds) and its report."""
    base = tmp_path_factory.mktemp("report")
    (base / "tiny.yaml").write_text(TINY)
    run_campaign(load_spec(base / "tiny.yaml"), base / "out", LocalExecutor(1))
    return base


def test_the_report_and_its_files_are_written_with_the_exports(campaign: Path) -> None:
    out = campaign / "out"
    page = _parse((out / REPORT_NAME).read_text())
    assert len(page.images) == 2 + 4  # two charts, the worst and median trial of both cells
    for src in page.images:
        assert (out / src).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", src
    assert page.cell_rows == [
        "course1 moving lidar prototype thesis",
        "course1 moving radar prototype thesis",
    ]
    assert (out / REPORT_NAME).read_text().count("Run again: the same metrics as stored.") == 4
    assert not list(out.glob(".omniant-partial-*"))


def test_same_database_same_report_bytes_and_no_trial_run_again(
    campaign: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "out"
    shutil.copytree(campaign / "out", out)
    before = _tree(out)

    def no_rerun(trial: Any) -> Any:
        raise AssertionError("a figure drawn before was drawn again")

    monkeypatch.setattr(campaign_report, "draw_trial", no_rerun)
    (out / ASSETS / "trial-0123456789abcdef.png").write_bytes(b"a figure no longer in the report")
    again = run_campaign(load_spec(campaign / "tiny.yaml"), out, LocalExecutor(1))
    assert again.ran == 0
    assert _tree(out) == before  # the stray figure removed, the rest byte for byte
    monkeypatch.undo()
    shutil.rmtree(out / ASSETS)  # every figure drawn again from the stored configurations and seeds
    run_campaign(load_spec(campaign / "tiny.yaml"), out, LocalExecutor(1))
    assert _tree(out) == before


def test_a_trial_that_does_not_reproduce_its_stored_row_is_said_under_its_figure(
    campaign: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "out"
    shutil.copytree(campaign / "out", out)
    png = next((out / ASSETS).glob("trial-*.png")).read_bytes()
    shutil.rmtree(out / ASSETS)

    def drifted(trial: Any) -> dict[str, Any]:  # stands in for a re-run that came out otherwise
        with CampaignStore(out / DB_NAME) as store:
            (row,) = store.rows([trial.key])
        return {"png": png, "metrics": {**{k: row[k] for k in METRICS}, "min_distance_m": -1.0}}

    monkeypatch.setattr(campaign_report, "draw_trial", drifted)
    run_campaign(load_spec(campaign / "tiny.yaml"), out, LocalExecutor(1))
    html = (out / REPORT_NAME).read_text()
    assert html.count("Run again, it differed from the stored row in: min_distance_m.") == 4
    assert "the same metrics as stored" not in html
    index = json.loads((out / ASSETS / "trials.json").read_text())
    assert len(index) == 4
    assert all(e["reproduced"] is False and e["differs"] == ["min_distance_m"] for e in index.values())


def test_a_report_that_fails_leaves_every_export_as_it_was(
    campaign: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "out"
    shutil.copytree(campaign / "out", out)
    before = _tree(out)

    def broken(*args: Any) -> bytes:
        raise RuntimeError("chart failed")

    monkeypatch.setattr(campaign_report, "rates_chart", broken)
    with pytest.raises(RuntimeError, match="chart failed"):
        run_campaign(load_spec(campaign / "tiny.yaml"), out, LocalExecutor(1))
    assert _tree(out) == before
    assert not list(out.glob(".omniant-partial-*"))


def test_open_prints_the_reports_file_url_last(
    campaign: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    shutil.copytree(campaign / "out", out)
    assert main(["campaign", str(campaign / "tiny.yaml"), "--out", str(out), "--quiet", "--open"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == (out / REPORT_NAME).resolve().as_uri()
    assert lines[-1].startswith("file:///") and lines[-2].endswith(f"{out / REPORT_NAME}")


# ------------------------------------------------------------------------------------ headless Chromium

BROWSERS = ("chromium", "chromium-browser", "google-chrome")


def _render(browser: str, page: Path, profile: Path) -> tuple[str, list[str]]:
    """``--dump-dom`` of ``page`` after it loaded, and the browser's console lines."""
    done = subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={profile}",
         "--virtual-time-budget=10000", "--enable-logging=stderr", "--v=0", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    console = [line for line in done.stderr.splitlines() if ":CONSOLE" in line or "Uncaught" in line]
    return done.stdout, console


BROWSER = next((b for b in BROWSERS if shutil.which(b)), None)


@pytest.mark.skipif(
    BROWSER is None,
    reason=f"no headless browser ({', '.join(BROWSERS)}) on PATH: the report was not rendered",
)
def test_the_report_renders_in_headless_chromium_without_console_errors(
    campaign: Path, tmp_path: Path
) -> None:
    assert BROWSER is not None
    browser = BROWSER
    out = campaign / "out"
    dom, console = _render(browser, out / REPORT_NAME, tmp_path / "profile")
    assert console == []
    assert 'data-images="6/6"' in dom  # every image loaded (naturalWidth > 0), set by the page on load
    assert "LIDAR collided in" in dom and "Reaching the goal." in dom
    # The check can fail: the same page with one image missing logs it and counts 5 of 6.
    broken = out / "broken.html"
    broken.write_text((out / REPORT_NAME).read_text().replace(f"{ASSETS}/rates.png", f"{ASSETS}/gone.png"))
    try:
        dom, console = _render(browser, broken, tmp_path / "profile")
    finally:
        broken.unlink()
    assert 'data-images="5/6"' in dom
    assert len(console) == 1 and "image did not load" in console[0] and "gone.png" in console[0]
    assert re.search(r"<p class=\"headline\"", dom)
