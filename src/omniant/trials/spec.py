"""A campaign spec: the YAML file ``omniant campaign SPEC.yaml`` crosses into trials (docs/campaigns.md).

::

    format: 1
    name: lidar-vs-radar            # optional; default: the file's stem
    courses:                        # shipped names, course files (relative to this file), generated worlds
      - course1
      - my_course.yaml
      - cluttered: {count: 4, seed: 0}    # omniant.sim.worlds.cluttered_worlds(4, seed=0)
      - crowds: {count: 4, seed: 0, max_speed_mps: 0.5, reactive: true, pool: true}   # crowd_scenes
    obstacles: [static, moving]     # optional; default [static]
    sensors: [lidar, radar, fusion]
    plants: [prototype]
    planners: [thesis, omniant]     # optional; default: each course's own (else the package default)
    grid:                           # optional: --set keys, each with the values to cross
      avoidance.safety_margin_m: [0.08, 0.10]
    set:                            # optional: --set overrides of every trial
      loop.timeout_s: 60
    faults:                         # optional; default [none]: trials.faults, crossed with the sensor sets
      - none
      - {kind: silent, sensor: lidar, at_s: [2, 8], for_s: 1.0}
    figures: true                   # optional: the report's trial figures (re-runs of two trials a cell)
    twin: true                      # optional: each trial's nominal model (never run on the ideal plant)
    seeds: 20                       # 0..19; or a list: [0, 5, 9]

:func:`load_spec` reads and checks it all before anything runs or is written: every bad field is one
``ConfigError`` naming the file, the field (``grid.avoidance.safety_margin_m[1]``) and its line. The
``grid:`` and ``set:`` keys and values go through the same checks as ``--set``
(``trials.config.split_set_key``, ``core.config.apply_overrides``); the relations between sections
are checked when the campaign resolves each cell's configuration (``trials.campaign.plan_campaign``).

Over 400 lines because a spec is one document checked in one pass: every key's checks, the
generators' included (worlds, crowds, their pooling), report the file, the field and its line
through one reader, which the parts would otherwise pass among themselves.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from omniant.core.config import apply_overrides, check_seed, quote, suggest
from omniant.core.errors import ConfigError
from omniant.core.files import PlainYamlLoader, YamlLines, read_text_capped, yaml_problem
from omniant.core.sensors import SensorSet
from omniant.navigation.params import PLANNERS
from omniant.sim.course import Course, load_course
from omniant.sim.plant import PLANT_PRESETS
from omniant.trials.config import TrialConfig, split_set_key
from omniant.trials.faults import Fault, parse_fault

__all__ = [
    "MAX_SEEDS",
    "MAX_TRIALS",
    "OBSTACLE_SETS",
    "SPEC_FORMAT",
    "CampaignSpec",
    "load_spec",
    "parse_spec",
]

SPEC_FORMAT = 1
"""The spec format this module reads (the file's ``format:`` key)."""
TOP_KEYS = (
    "format", "name", "courses", "obstacles", "sensors", "plants", "planners", "grid", "set", "faults",
    "figures", "twin", "seeds",
)  # fmt: skip
REQUIRED = ("format", "courses", "sensors", "plants", "seeds")
OBSTACLE_SETS: dict[str, bool] = {"static": False, "moving": True}
"""``obstacles:`` names: the course's static obstacles, or those and its moving ones."""
MAX_SEEDS = 100_000
MAX_WORLDS = 10_000
MAX_TRIALS = 10_000_000
"""More trials than a campaign accepts: months of computing on a workstation, a typo."""
GENERATORS = ("cluttered", "crowds")


@dataclass(frozen=True, slots=True)
class CampaignSpec:
    """A checked spec. ``grid``: ``(SECTION.FIELD, values)`` in the file's order; ``fixed``: the
    ``set:`` overrides as ``{section: {field: value}}``; ``planners``: ``(None,)`` when the spec
    names none (each course's own preset); ``moving``: the ``obstacles:`` as flags; ``faults``:
    ``(None,)`` (no fault) when the spec names none; ``figures``: draw the report's trial figures;
    ``twin``: run each trial's nominal model (``trials.trial.run_trial``); ``pools``: see below."""

    source: str
    name: str
    courses: tuple[Course, ...]
    moving: tuple[bool, ...]
    sensors: tuple[SensorSet, ...]
    plants: tuple[str, ...]
    planners: tuple[str | None, ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    fixed: dict[str, dict[str, Any]]
    seeds: tuple[int, ...]
    faults: tuple[Fault | None, ...] = (None,)
    figures: bool = True
    twin: bool = True
    pools: tuple[str | None, ...] = ()
    """Per course (``courses``' order), the label its cells carry instead of its name when its
    generator entry says ``pool: true`` (``crowd-*``: the family's worlds pooled into one cell per
    condition); None (or no entry): its own name."""


class _Reader:
    def __init__(self, label: str, lines: YamlLines) -> None:
        self.label, self.lines = label, lines

    def error(self, path: str, message: str) -> ConfigError:
        line = self.lines.line(path)
        return ConfigError(f"{self.label}: {path}" if path else self.label,
                           message + (f" (line {line})" if line else ""))  # fmt: skip

    def items(self, data: Mapping[str, Any], key: str, *, default: list[Any] | None = None) -> list[Any]:
        """The non-empty list at ``key`` (or ``default`` when the key is absent)."""
        if key not in data and default is not None:
            return default
        value = data[key]
        if not isinstance(value, list) or not value:
            raise self.error(key, f"expected a non-empty list, got {quote(value)}")
        return value

    def distinct(self, key: str, values: list[Any], names: list[str]) -> None:
        seen: dict[str, int] = {}
        for i, name in enumerate(names):
            if name in seen:
                raise self.error(
                    f"{key}[{i}]", f"{quote(values[i])} is already in the list ({key}[{seen[name]}])"
                )
            seen[name] = i


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and check the campaign spec at ``path`` (course files named in it are relative to it)."""
    p = Path(path)
    return parse_spec(read_text_capped(p, "campaign spec"), source=str(p), base=p.parent)


def parse_spec(text: str, source: str = "<string>", base: Path | None = None) -> CampaignSpec:
    """Check the spec ``text``; ``source`` names it in errors, ``base`` is the folder of relative
    course files (default: the current folder)."""
    loader = PlainYamlLoader(text)
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as e:
        raise ConfigError(source, f"not valid YAML: {yaml_problem(e)}") from None
    finally:
        loader.dispose()
    r = _Reader(source, YamlLines(node, source))
    if not isinstance(data, dict):
        raise r.error("", f"expected a mapping with keys {', '.join(TOP_KEYS)}, got {quote(data)}")
    for key in data:
        if key not in TOP_KEYS:
            why = (
                " (conditions are parameters: set: {conditions.fog: 0.5} or grid: {conditions.fog: [0, 0.5]})"
                if key == "conditions"
                else ""
            )
            raise r.error(
                str(key),
                f"unknown key {quote(key)}{suggest(str(key), TOP_KEYS)}{why}; allowed: {', '.join(TOP_KEYS)}",
            )
    for key in REQUIRED:
        if key not in data:
            raise r.error("", f"missing required key {key!r}")
    fmt = data["format"]
    if fmt != SPEC_FORMAT or isinstance(fmt, bool):
        raise r.error(
            "format", f"unsupported campaign format {quote(fmt)}; this version reads format {SPEC_FORMAT}"
        )
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name.strip():
        raise r.error("name", f"expected a non-empty string, got {quote(name)}")
    courses, pools = _courses(r, r.items(data, "courses"), base if base is not None else Path("."))
    obstacles = r.items(data, "obstacles", default=["static"])
    for i, o in enumerate(obstacles):
        if o not in OBSTACLE_SETS:
            raise r.error(
                f"obstacles[{i}]", f"unknown obstacle set {quote(o)}{suggest(str(o), OBSTACLE_SETS)}; "
                f"known: {', '.join(OBSTACLE_SETS)}"
            )  # fmt: skip
    r.distinct("obstacles", obstacles, [str(o) for o in obstacles])
    raw_sensors = r.items(data, "sensors")
    sensors = []
    for i, s in enumerate(raw_sensors):
        try:
            sensors.append(SensorSet.parse(s, "sensors"))
        except ConfigError as e:
            raise r.error(
                f"sensors[{i}]", e.message + suggest(str(s), [x.value for x in SensorSet])
            ) from None
    r.distinct("sensors", raw_sensors, [str(s) for s in sensors])
    plants = r.items(data, "plants")
    for i, plant in enumerate(plants):
        if not isinstance(plant, str) or plant not in PLANT_PRESETS:
            raise r.error(
                f"plants[{i}]", f"unknown plant preset {quote(plant)}{suggest(str(plant), PLANT_PRESETS)}; "
                f"known: {', '.join(PLANT_PRESETS)}"
            )  # fmt: skip
    r.distinct("plants", plants, plants)
    planners: list[Any] = r.items(data, "planners", default=[None])
    for i, planner in enumerate(planners):
        if planner is not None and (not isinstance(planner, str) or planner not in PLANNERS):
            hint = suggest(str(planner), PLANNERS)
            raise r.error(
                f"planners[{i}]",
                f"unknown navigation preset {quote(planner)}{hint}; known: {', '.join(PLANNERS)}",
            )
    r.distinct("planners", planners, [str(p) for p in planners])
    grid = tuple(
        (key, tuple(values))
        for key, values in _overrides(r, data.get("grid", {}), "grid", lists=True).items()
    )
    fixed: dict[str, dict[str, Any]] = {}
    for key, value in _overrides(r, data.get("set", {}), "set", lists=False).items():
        section, fname = split_set_key(key, "")
        fixed.setdefault(section, {})[fname] = value
    both = sorted({k for k, _ in grid} & {f"{s}.{f}" for s, fs in fixed.items() for f in fs})
    if both:
        raise r.error(f"set.{both[0]}", "is also a grid: key; give each parameter in one of them")
    seeds = _seeds(r, data["seeds"])
    faults: list[Fault | None] = []
    entries = r.items(data, "faults", default=["none"])
    for i, entry in enumerate(entries):
        try:
            faults.append(parse_fault(entry, f"faults[{i}]"))
        except ConfigError as e:
            raise r.error(e.where, e.message) from None
    r.distinct("faults", entries, [repr(f) for f in faults])
    flags = {}
    for key in ("figures", "twin"):
        flags[key] = data.get(key, True)
        if not isinstance(flags[key], bool):
            raise r.error(key, f"expected true or false, got {quote(flags[key])}")
    n = len(courses) * len(obstacles) * len(sensors) * len(plants) * len(planners) * len(seeds) * len(faults)
    for _, values in grid:
        n *= len(values)
    if n > MAX_TRIALS:
        raise r.error("", f"{n} trials; a campaign runs at most {MAX_TRIALS}")
    return CampaignSpec(
        source=source,
        name=name.strip(),
        courses=courses,
        pools=pools,
        moving=tuple(OBSTACLE_SETS[o] for o in obstacles),
        sensors=tuple(sensors),
        plants=tuple(plants),
        planners=tuple(planners),
        grid=grid,
        fixed=fixed,
        seeds=seeds,
        faults=tuple(faults),
        figures=flags["figures"],
        twin=flags["twin"],
    )


def _courses(
    r: _Reader, entries: list[Any], base: Path
) -> tuple[tuple[Course, ...], tuple[str | None, ...]]:
    out: list[Course] = []
    where: list[str] = []
    pools: list[str | None] = []
    for i, entry in enumerate(entries):
        path = f"courses[{i}]"
        if isinstance(entry, str) and entry.strip():
            text = entry.strip()
            is_file = "/" in text or "\\" in text or text.endswith((".yaml", ".yml"))
            target: str | Path = (
                (base / text if not Path(text).is_absolute() else Path(text)) if is_file else text
            )
            try:
                out.append(load_course(target))
            except ConfigError as e:
                raise r.error(path, str(e)) from None
            where.append(path)
            pools.append(None)
            continue
        if not isinstance(entry, dict) or len(entry) != 1 or next(iter(entry)) not in GENERATORS:
            raise r.error(
                path,
                f"expected a shipped course name, a course file or a generator "
                f"({', '.join(GENERATORS)}: {{count: N, seed: S}}), got {quote(entry)}",
            )
        name = next(iter(entry))
        make = _cluttered if name == "cluttered" else _crowds
        value = entry[name]
        pool = value.get("pool", False) if isinstance(value, dict) else False
        if not isinstance(pool, bool):
            raise r.error(f"{path}.{name}.pool", f"expected true or false, got {quote(pool)}")
        if isinstance(value, dict):
            value = {k: v for k, v in value.items() if k != "pool"}  # the generator's own keys
        made = make(r, value, f"{path}.{name}")
        out.extend(made)
        where.extend([path] * len(made))
        pools.extend([_family(made[0].name) if pool else None] * len(made))
    seen: dict[str, int] = {}
    for j, course in enumerate(out):
        if course.name in seen:
            raise r.error(
                where[j], f"course {course.name!r} is already in the list ({where[seen[course.name]]})"
            )
        seen[course.name] = j
    return tuple(out), tuple(pools)


def _family(name: str) -> str:
    """``crowd-0003`` -> ``crowd-*``: the label of a generated family's pooled cells."""
    return name.rpartition("-")[0] + "-*"


def _cluttered(r: _Reader, value: Any, path: str) -> list[Course]:
    from omniant.sim.worlds import cluttered_worlds

    count, seed = _count_seed(r, value, path, ("count", "seed"))
    return cluttered_worlds(count, seed)


def _count_seed(r: _Reader, value: Any, path: str, keys: tuple[str, ...]) -> tuple[int, int]:
    """A generator's mapping: only ``keys``, a ``count`` from 1 to ``MAX_WORLDS``, a ``seed``."""
    if not isinstance(value, dict):
        raise r.error(path, f"expected a mapping {{count: N, seed: S}}, got {quote(value)}")
    for key in value:
        if key not in keys:
            raise r.error(f"{path}.{key}", f"unknown key {quote(key)}{suggest(str(key), keys)}; "
                          f"allowed: {', '.join(keys)}")  # fmt: skip
    if "count" not in value:
        raise r.error(path, "missing required key 'count'")
    count = value["count"]
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_WORLDS:
        raise r.error(f"{path}.count", f"expected an integer from 1 to {MAX_WORLDS}, got {quote(count)}")
    try:
        seed = check_seed(value.get("seed", 0), "")
    except ConfigError as e:
        raise r.error(f"{path}.seed", e.message) from None
    return count, seed


def _crowds(r: _Reader, value: Any, path: str) -> list[Course]:
    """``crowds: {count, seed, ...}``: ``sim.crowds.crowd_scenes(count, seed, CrowdParams(...))``, any
    ``CrowdParams`` field besides (``reactive: true`` for walkers that avoid the robot)."""
    import dataclasses

    from omniant.sim.crowds import CrowdParams, crowd_scenes

    fields = tuple(f.name for f in dataclasses.fields(CrowdParams))
    count, seed = _count_seed(r, value, path, ("count", "seed", *fields))
    given = {k: v for k, v in value.items() if k in fields}
    defaults = CrowdParams()
    for k, v in given.items():
        default = getattr(defaults, k)
        if isinstance(default, bool) and not isinstance(v, bool):
            raise r.error(f"{path}.{k}", f"expected true or false, got {quote(v)}")
        if not isinstance(default, bool) and (isinstance(v, bool) or not isinstance(v, int | float)):
            raise r.error(f"{path}.{k}", f"expected a number, got {quote(v)}")
    try:
        params = CrowdParams(**given)
    except ConfigError as e:
        field = e.where.rpartition(".")[2]
        raise r.error(f"{path}.{field}" if field in given else path, e.message) from None
    try:
        return crowd_scenes(count, seed, params)
    except ConfigError as e:  # the crowds extra is not installed
        raise r.error(path, e.message) from None


def _overrides(r: _Reader, value: Any, key: str, *, lists: bool) -> dict[str, Any]:
    """``grid:`` (``lists``: each key a non-empty list of values) or ``set:``: ``SECTION.FIELD`` keys,
    every value checked as ``--set`` checks it."""
    if not isinstance(value, dict):
        raise r.error(key, f"expected a mapping of SECTION.FIELD keys, got {quote(value)}")
    out: dict[str, Any] = {}
    defaults = TrialConfig()
    for name, values in value.items():
        path = f"{key}.{name}"
        try:
            section, fname = split_set_key(str(name), "")
        except ConfigError as e:
            raise r.error(path, e.message) from None
        if (section, fname) == ("navigation", "planner"):
            raise r.error(path, "the navigation preset is the planners: key; list the presets there")
        if lists and (not isinstance(values, list) or not values):
            raise r.error(path, f"expected a non-empty list of values, got {quote(values)}")
        items = values if lists else [values]
        for i, v in enumerate(items):
            at = f"{path}[{i}]" if lists else path
            try:  # the same names, types and bounds as --set (relations: when each cell resolves)
                apply_overrides(defaults, {section: {fname: v}}, "")
            except ConfigError as e:
                inner = e.where.removeprefix(f"{section}.{fname}")  # an element: [1]
                raise r.error(at + inner if e.where != inner else at, e.message) from None
        if lists:
            r.distinct(path, items, [repr(v) for v in items])
        out[f"{section}.{fname}"] = list(values) if lists else values
    return out


def _seeds(r: _Reader, value: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= MAX_SEEDS:
            raise r.error(
                "seeds", f"expected a count from 1 to {MAX_SEEDS} (seeds 0..N-1) or a list, got {value}"
            )
        return tuple(range(value))
    if not isinstance(value, list) or not value:
        raise r.error(
            "seeds", f"expected a count (seeds 0..N-1) or a non-empty list of seeds, got {quote(value)}"
        )
    seeds = []
    for i, s in enumerate(value):
        try:
            seeds.append(check_seed(s, ""))
        except ConfigError as e:
            raise r.error(f"seeds[{i}]", e.message) from None
    r.distinct("seeds", value, [str(s) for s in seeds])
    return tuple(seeds)
