"""A campaign: a spec crossed into trials, each keyed by its content, run by an executor, stored as it
finishes, resumed by running again (docs/campaigns.md).

:func:`plan_campaign` crosses a :class:`~omniant.trials.spec.CampaignSpec` in a fixed order (course,
obstacle set, plant, planner, grid point, fault, sensor set, seed), resolves each cell's configuration
(``trials.config.resolve_config``: the course, the plant preset, the planner's preset defaults, the
spec's ``set:`` and grid point, every relation between sections checked) and keys every trial with
:func:`trial_key`: the sha256 of a canonical JSON of the course's content (by its digest,
:func:`course_digest`), the resolved configuration (by its digest, :func:`config_digest`), the
obstacle set, sensor set, plant preset, seed and the project's version (and the fault, and a twin
left out, when there are). Two trials with the same key are the same simulation, bit for bit.

:func:`run_campaign` is the coordinator. It opens ``DIR/campaign.sqlite`` (``trials.store``), leaves
out every trial whose key is stored, hands the others to an executor (``trials.executors``) and
commits each result the moment it arrives; when all are in, it exports ``results.csv``,
``results.json`` (the spec's trials, in plan order), ``summary.md`` (their statistics,
``trials.stats``) and ``report.html`` (``trials.campaign_report``) under temporary names and renames
them into place. Only this process writes:
killed at any instant (``kill -9``), the database holds every row committed before, and the same
command runs each missing trial once. A lock on ``DIR/campaign.lock`` keeps a second coordinator out
of the folder while one runs.

Over 400 lines because the plan, the keys, the coordinator and the exports are one contract (a key
names exactly what a row holds and what the exports show); ``campaign_report`` and ``stats`` already
hold the report and the statistics.
"""

from __future__ import annotations

import csv
import dataclasses
import fcntl
import functools
import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from omniant import __version__
from omniant.core.config import to_dict
from omniant.core.errors import ConfigError
from omniant.core.files import check_output_dir, finite_or_none, staged_outputs, strict_json
from omniant.sim.course import Course
from omniant.sim.orca import ReactiveCrowd
from omniant.sim.params import PlantParams
from omniant.trials.config import merge_overrides, resolve_config, split_set_key
from omniant.trials.executors import Executor
from omniant.trials.faults import Fault
from omniant.trials.spec import CampaignSpec
from omniant.trials.store import DB_NAME, IDENTITY, METRICS, CampaignStore

if TYPE_CHECKING:
    from omniant.trials.config import TrialConfig
    from omniant.trials.trial import TrialResult

__all__ = [
    "KEY_FORMAT",
    "CampaignRun",
    "PlannedTrial",
    "canonical_json",
    "cell_name",
    "config_digest",
    "course_digest",
    "plan_campaign",
    "run_campaign",
    "run_planned_trial",
    "simulate_planned_trial",
    "trial_key",
    "trial_row",
]

KEY_FORMAT = 1
"""The recipe of :func:`trial_key`; part of every key, so a new recipe never matches an old row."""
LOCK_NAME = "campaign.lock"
_NOT_CONTENT = frozenset({"source", "lines", "description"})
"""``Course`` fields that do not change what is simulated (where it was read from, its YAML lines,
its prose): left out of :func:`course_digest`, so a course file moved or re-commented keeps its
trials."""


def _canonical(obj: Any) -> Any:
    """A JSON-ready, order-free view of ``obj``: dataclasses by their init fields (and type name),
    arrays as nested lists, mappings with sorted string keys, non-finite floats as strings."""
    if isinstance(obj, ReactiveCrowd):  # walkers that react to the robot: what they are drawn as
        return {"__type__": "ReactiveCrowd", **_canonical(obj.content())}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        fields = {f.name: _canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
        return {"__type__": type(obj).__name__, **fields}
    if isinstance(obj, np.ndarray):
        return _canonical(obj.tolist())
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, list | tuple):
        return [_canonical(v) for v in obj]
    if isinstance(obj, bool | str) or obj is None:
        return obj
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if math.isfinite(v) else repr(v)
    raise TypeError(f"no canonical form for {type(obj).__name__}")


def canonical_json(obj: Any) -> str:
    """``obj`` as canonical JSON: sorted keys, no spaces, shortest round-trip floats (``repr``)."""
    return json.dumps(_canonical(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def course_digest(course: Course) -> str:
    """sha256 of the course's content: name, walls, obstacles (static and moving, with their motions),
    start, waypoints, goal tolerance, arena and its robot, plant, sensor and navigation sections."""
    content = {
        f.name: getattr(course, f.name) for f in dataclasses.fields(course) if f.name not in _NOT_CONTENT
    }
    return hashlib.sha256(canonical_json(content).encode()).hexdigest()


def config_digest(config: Mapping[str, Any]) -> str:
    """sha256 of the canonical JSON of a resolved configuration (``core.config.to_dict`` of it)."""
    return hashlib.sha256(canonical_json(config).encode()).hexdigest()


def trial_key(
    course_sha256: str, config_sha256: str, *, moving: bool, sensors: str, plant: str, seed: int,
    version: str = __version__, fault: Fault | None = None, twin: bool = True,
) -> str:  # fmt: skip
    """The trial's content hash: sha256 of the canonical JSON of what decides its result, the course
    and the configuration by their own digests (:func:`course_digest`, :func:`config_digest`: made
    once per course and cell, not per trial). ``fault`` (its every field) and ``twin`` (False: the
    nominal model not run, on a plant other than the ideal one, where it would be) enter only when
    they change something, so the keys of trials without them are those of before they existed."""
    doc = {
        "key_format": KEY_FORMAT,
        "course_sha256": course_sha256,
        "config_sha256": config_sha256,
        "moving": moving,
        "sensors": sensors,
        "plant": plant,
        "seed": seed,
        "omniant_version": version,
    }
    if fault is not None:
        doc["fault"] = _canonical(fault)
    if not twin:
        doc["twin"] = False
    return hashlib.sha256(canonical_json(doc).encode()).hexdigest()


@dataclass(frozen=True, slots=True)
class PlannedTrial:
    """One trial of a campaign. ``params``: its grid point (``{"avoidance.safety_margin_m": 0.08}``);
    ``overrides``: every layer it runs with (planner, ``set:``, grid point); ``planner``: the
    resolved ``navigation.planner``; ``fault``: what fails mid-trial (``trials.faults``); ``twin``:
    run the nominal model beside it."""

    key: str
    cell: str
    course: Course
    moving: bool
    sensors: str
    plant: str
    planner: str
    params: dict[str, Any]
    seed: int
    overrides: dict[str, dict[str, Any]]
    config_sha256: str
    fault: Fault | None = None
    twin: bool = True


def cell_name(
    course: str, moving: bool, sensors: str | None, plant: str, planner: str, params: Mapping[str, Any],
    fault: str | None = None,
) -> str:  # fmt: skip
    """``course1 moving radar prototype thesis avoidance.safety_margin_m=0.08``: a cell's name; without
    the sensor set (``sensors`` None), its condition's (what ``trials.stats`` compares sensor sets in);
    a fault's label last: ``... fault: lidar silent 1 s at 2-8 s``."""
    point = "".join(f" {k}={json.dumps(v)}" for k, v in params.items())
    what = f" {sensors}" if sensors is not None else ""
    failing = f" fault: {fault}" if fault else ""
    return f"{course} {'moving' if moving else 'static'}{what} {plant} {planner}{point}{failing}"


def plan_campaign(spec: CampaignSpec) -> list[PlannedTrial]:
    """Every trial of ``spec``, in plan order; each cell's configuration resolved and checked (a bad
    relation between sections is a ``ConfigError`` naming the spec, the cell and the field)."""
    grid_keys = [k for k, _ in spec.grid]
    points = [
        dict(zip(grid_keys, values, strict=True)) for values in itertools.product(*(v for _, v in spec.grid))
    ]
    out: list[PlannedTrial] = []
    for i, course in enumerate(spec.courses):
        digest = course_digest(course)
        label = (spec.pools[i] if i < len(spec.pools) else None) or course.name  # pool: the family's
        for moving, plant, planner, point in itertools.product(
            spec.moving, spec.plants, spec.planners, points
        ):
            layers = merge_overrides(
                {"navigation": {"planner": planner}} if planner is not None else {},
                spec.fixed,
                _nested(point),
            )
            try:
                config = resolve_config(course, plant, layers)
            except ConfigError as e:
                at = f"{course.name}, plant {plant}" + (f", planner {planner}" if planner else "")
                at += "".join(f", {k}={v!r}" for k, v in point.items())
                field = e.where.removeprefix("--set: ")  # the spec's set: and grid: are the --set layer
                raise ConfigError(f"{spec.source}: {at}: {field}", e.message) from None
            resolved = config_digest(to_dict(config))
            chosen = config.navigation.planner
            twin = spec.twin or config.plant == PlantParams()  # the ideal plant's twin is the trial itself
            for fault, sensors in itertools.product(spec.faults, spec.sensors):
                used = sensors.uses_lidar if fault is None or fault.sensor != "radar" else sensors.uses_radar
                if fault is not None and fault.sensor is not None and not used:
                    continue  # a fault of a sensor this set does not use: crossed with the sets that do
                failing = fault.label if fault is not None else None
                cell = cell_name(label, moving, sensors.value, plant, chosen, point, failing)
                for seed in spec.seeds:
                    key = trial_key(
                        digest, resolved, moving=moving, sensors=sensors.value, plant=plant, seed=seed,
                        fault=fault, twin=twin,
                    )  # fmt: skip
                    what = (course, moving, sensors.value, plant, chosen, point, seed, layers, resolved)
                    out.append(PlannedTrial(key, cell, *what, fault, twin))
    _check_distinct(spec, out)
    return out


def _check_distinct(spec: CampaignSpec, plan: Sequence[PlannedTrial]) -> None:
    """Two cells that resolve to the same trials (``loop.timeout_s: [2, 2.0]``, a preset listed that
    is also a course's own) would run each twice: refused, naming both."""
    first: dict[str, str] = {}
    for t in plan:
        other = first.setdefault(t.key, t.cell)
        if other != t.cell:
            raise ConfigError(
                spec.source,
                f"the cells {other!r} and {t.cell!r} are the same trials (the same course, resolved "
                "configuration, sensor set, plant and seeds); give each once",
            )


def _nested(point: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for key, value in point.items():
        section, name = split_set_key(key, key)
        out.setdefault(section, {})[name] = value
    return out


@functools.lru_cache(maxsize=64)
def config_document(config: TrialConfig) -> tuple[dict[str, Any], str]:
    """``(to_dict(config), config_digest of it)``, made once per resolved configuration a process
    (the configuration is frozen and hashable; a worker runs many trials of a cell, whose
    configurations are equal). Read-only by convention: the mapping is shared by every row of that
    configuration (``trial_row``) and must not be changed."""
    doc = to_dict(config)
    return doc, config_digest(doc)


def simulate_planned_trial(trial: PlannedTrial) -> TrialResult:
    """Run one trial (in whichever process the executor chose) and check that the configuration it
    ran is the one planned (by its digest); the whole result, traces included."""
    from omniant.trials.trial import run_trial

    result = run_trial(
        trial.course, sensors=trial.sensors, moving=trial.moving, seed=trial.seed, plant_preset=trial.plant,
        overrides=trial.overrides, fault=trial.fault, twin=trial.twin,
    )  # fmt: skip
    if config_document(result.config)[1] != trial.config_sha256:  # resolution is deterministic
        raise RuntimeError(f"trial {trial.key}: the configuration run is not the one planned")
    return result


def trial_row(trial: PlannedTrial, result: TrialResult) -> dict[str, Any]:
    """The store's row of ``trial`` run as ``result``: what was run, every metric, ``params`` and the
    resolved ``config``."""
    config, _ = config_document(result.config)
    doc = result.to_json(config=config)
    row = {k: doc[k] for k in doc if k not in ("config",)}
    row.update(cell=trial.cell, planner=trial.planner, params=trial.params)
    row.update(config_sha256=trial.config_sha256, config=doc["config"])
    return row


def run_planned_trial(trial: PlannedTrial) -> dict[str, Any]:
    """Run one trial (in whichever process the executor chose); its row for the store
    (:func:`trial_row`)."""
    return trial_row(trial, simulate_planned_trial(trial))


@dataclass(frozen=True, slots=True)
class CampaignRun:
    """What :func:`run_campaign` did: ``planned`` trials in the spec, ``skipped`` already stored,
    ``ran`` now; ``rows``: the spec's rows in plan order; ``paths``: the files written."""

    planned: int
    skipped: int
    ran: int
    seconds: float
    rows: list[dict[str, Any]]
    paths: dict[str, Path]


Progress = Callable[[dict[str, Any]], None]


@contextmanager
def _locked(out_dir: Path) -> Iterator[None]:
    """Hold ``DIR/campaign.lock`` (an advisory ``flock``, dropped by the OS if the process dies)."""
    fd = os.open(out_dir / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(str(out_dir), "another campaign is running in this folder") from None
        yield
    finally:
        os.close(fd)


def run_campaign(
    spec: CampaignSpec,
    out_dir: Path,
    executor: Executor,
    *,
    plan: Sequence[PlannedTrial] | None = None,
    on_start: Callable[[int, int], None] | None = None,
    progress: Progress | None = None,
) -> CampaignRun:
    """Run every trial of ``spec`` not yet in ``out_dir/campaign.sqlite``, then export the spec's rows.

    ``plan``: :func:`plan_campaign` of ``spec`` when already made; ``on_start(planned, skipped)`` is
    called once the store is read, ``progress(row)`` as each trial is stored. An executor's error (a
    worker died) propagates with every row stored so far kept, and nothing exported.
    """
    trials = list(plan) if plan is not None else plan_campaign(spec)
    check_output_dir(out_dir, "--out")
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with _locked(out_dir), CampaignStore(out_dir / DB_NAME) as store:
        stored = store.keys()
        pending = [t for t in trials if t.key not in stored]
        skipped = len(trials) - len(pending)
        if on_start is not None:
            on_start(len(trials), skipped)
        for i, row in executor.map_unordered(run_planned_trial, pending):
            store.insert(pending[i].key, row)
            if progress is not None:
                progress(row)
        cell_of = {t.key: t.cell for t in trials}  # the spec's cells now (a pool: changed relabels)
        rows = [{**r, "cell": cell_of[r["key"]]} for r in store.rows([t.key for t in trials])]
        configs = store.configs(r["config_sha256"] for r in rows)
        paths = export_rows(rows, configs, out_dir, spec, plan=trials, executor=executor)
    return CampaignRun(len(trials), skipped, len(pending), time.perf_counter() - t0, rows, paths)


CSV_FIXED = ("key", *IDENTITY)


def export_rows(
    rows: Sequence[Mapping[str, Any]], configs: Mapping[str, Any], out_dir: Path, spec: CampaignSpec,
    *, plan: Sequence[PlannedTrial] = (), executor: Executor | None = None,
) -> dict[str, Path]:  # fmt: skip
    """``results.csv`` (one row per trial: what was run, one column per grid key, every metric, the
    configuration's digest; non-finite numbers as empty cells), ``results.json`` (strict JSON: the
    spec's name and source, the statistics, ``configs``: each cell's resolved configuration by its
    digest, and every row with its ``params`` and ``config_sha256``) and ``summary.md`` (the
    statistics: ``trials.stats``) and ``report.html`` with its ``report/`` folder
    (``trials.campaign_report``: the worst and median trial of each cell run again from ``plan`` on
    ``executor`` for their figures), put in place together. ``rows``: without their configurations
    (``CampaignStore.rows``); ``configs``: ``{config_sha256: config}`` of them."""
    grid_keys = [k for k, _ in spec.grid]
    from omniant.trials.campaign_report import prune_figures, write_report
    from omniant.trials.stats import campaign_statistics, summary_markdown

    statistics = campaign_statistics(rows)
    document = {
        "campaign": spec.name,
        "spec": spec.source,
        "omniant_version": __version__,
        "trials": len(rows),
        "statistics": statistics,
        "configs": dict(configs),
        "rows": list(rows),
    }
    with staged_outputs(out_dir) as stage:
        (stage / "results.json").write_text(strict_json(document, indent=1), encoding="utf-8")
        (stage / "summary.md").write_text(summary_markdown(spec.name, statistics), encoding="utf-8")
        with (stage / "results.csv").open("w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow([*CSV_FIXED, *grid_keys, *METRICS, "config_sha256"])
            for row in rows:
                params = row["params"]
                values = [*(row[k] for k in CSV_FIXED), *(_cell(params.get(k)) for k in grid_keys),
                          *(row[k] for k in METRICS), row["config_sha256"]]  # fmt: skip
                writer.writerow(["" if v is None else v for v in finite_or_none(values)])
        by_key = {t.key: t for t in plan} if spec.figures else {}  # figures: false draws none
        report = write_report(
            stage, out_dir, name=spec.name, spec=spec.source, rows=rows, statistics=statistics, plan=by_key,
            executor=executor,
        )  # fmt: skip
    prune_figures(out_dir)
    return {
        "csv": out_dir / "results.csv",
        "json": out_dir / "results.json",
        "summary": out_dir / "summary.md",
        "report": report,
    }


def _cell(value: Any) -> Any:
    return json.dumps(value) if isinstance(value, list | dict) else value
