"""The resolved configuration of one trial: every parameter object, in one frozen tree.

The course's ``goal_tolerance_m`` is the default of ``avoidance.waypoint_tolerance_m`` (the one
setting the controller reaches waypoints by), so ``--set avoidance.waypoint_tolerance_m=...``
overrides it. :func:`control_config` gives the controller's part of a resolved configuration.

Resolution order, each step validated (unknown names get a suggestion, bad values name where they came
from): package defaults -> the course file's ``robot:``, ``plant:``, ``sensors:`` and ``conditions:``
sections -> the plant preset (``ideal`` / ``prototype``) under the course's plant overrides -> the
defaults of the navigation preset (``PRESET_DEFAULTS``; the preset is ``navigation.planner`` from the
layers above it, else the course's, else the package default) -> the course file's ``navigation:``
section -> a parameter file (``--config``) -> command-line ``--set section.field=value`` overrides (and
``--planner NAME``, which is ``--set navigation.planner=NAME`` and wins over it). The resolved tree is
saved in every ``result.json``. Parameter files are plain YAML (``core.files``: at most 1 MiB, no
anchors or aliases); every section is checked when built (``core.config.check_fields``), and the tree as
a whole checks the relations between sections (``TrialConfig.__post_init__``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omniant.avoidance.params import AvoidanceParams
from omniant.control.factory import ControlConfig
from omniant.control.pipeline import ControlParams
from omniant.control.stops import StopParams
from omniant.core.config import apply_overrides, check_fields, field_error, suggest
from omniant.core.errors import ConfigError
from omniant.core.files import load_yaml, read_text_capped
from omniant.core.sensors import SensorFov
from omniant.navigation.params import PLANNERS, NavigationParams, Planner
from omniant.perception.fusion import FusionParams
from omniant.perception.params import ClusteringParams, DetectionParams, RadarEvidenceParams
from omniant.perception.radar import RadarClusteringParams, RadarDetectionParams
from omniant.perception.tracking import TrackerParams
from omniant.robot.params import SINGULAR_DRIVES, RobotParams, drive_determinant
from omniant.robot.sensors import SensorLayout
from omniant.sim.conditions import ConditionParams
from omniant.sim.course import Course
from omniant.sim.environment import Environment
from omniant.sim.lidar import LidarModel
from omniant.sim.params import LidarParams, LoopParams, MotorParams, PlantParams
from omniant.sim.plant import plant_params
from omniant.sim.radar import RadarModel, RadarParams


@dataclass(frozen=True, slots=True)
class TrialConfig:
    """Every parameter of a trial. Sections match the ``--set`` prefixes."""

    robot: RobotParams = field(default_factory=RobotParams)
    motor: MotorParams = field(default_factory=MotorParams)
    plant: PlantParams = field(default_factory=PlantParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    detection: DetectionParams = field(default_factory=DetectionParams)
    clustering: ClusteringParams = field(default_factory=ClusteringParams)
    radar: RadarParams = field(default_factory=RadarParams)
    radar_detection: RadarDetectionParams = field(default_factory=RadarDetectionParams)
    radar_clustering: RadarClusteringParams = field(default_factory=RadarClusteringParams)
    radar_evidence: RadarEvidenceParams = field(default_factory=RadarEvidenceParams)
    fusion: FusionParams = field(default_factory=FusionParams)
    tracker: TrackerParams = field(default_factory=TrackerParams)
    avoidance: AvoidanceParams = field(default_factory=AvoidanceParams)
    navigation: NavigationParams = field(default_factory=NavigationParams)
    loop: LoopParams = field(default_factory=LoopParams)
    stops: StopParams = field(default_factory=StopParams)
    conditions: ConditionParams = field(default_factory=ConditionParams)

    def __post_init__(self) -> None:
        check_fields(self)
        period = 1.0 / self.lidar.rate_hz
        if self.loop.physics_dt_s > period:
            raise field_error(
                self,
                "loop.physics_dt_s",
                f"{self.loop.physics_dt_s!r} s is longer than the control period 1 / lidar.rate_hz = "
                f"{period:g} s",
            )
        nominal, offsets = self.robot.wheel_drive_angles_deg, self.plant.wheel_angle_offsets_deg
        true_angles = [a + o for a, o in zip(nominal, offsets, strict=True)]
        if abs(drive_determinant(true_angles)) < SINGULAR_DRIVES:
            raise field_error(
                self,
                "plant.wheel_angle_offsets_deg",
                f"{self.plant.wheel_angle_offsets_deg!r} added to robot.wheel_drive_angles_deg give the "
                "simulated robot a singular wheel matrix (two wheels drive along one line)",
            )


PRESET_DEFAULTS: dict[Planner, dict[str, dict[str, Any]]] = {
    "thesis": {"avoidance": {"coverage_distance_m": 0.0, "memory_s": 0.0, "unreachable_after_s": 0.0}},
    "reactive": {},
    "omniant": {
        "lidar": {
            "noise_model": "measured", "mixed_pixel_prob": 0.3, "edge_error_prob": 0.4, "error_prob": 0.007,
            "spurious_prob": 0.003,
        },
        "detection": {"median_beams": 5, "isolated_jump_m": 0.05, "isolated_jump_per_m": 0.01},
        "clustering": {"max_cluster_radius_m": 0.01},
        "radar_evidence": {"window_frames": 6},
        "fusion": {"see_through": True},
        "avoidance": {
            "ttc_warning_s": 3.0, "time_horizon_s": 1.0, "cruise_speed_mps": 0.3, "flank_angle_deg": 30.0,
            "covered_only": True, "radar_face_motion": True,
        },
    },
}
"""What each ``navigation.planner`` preset changes in the package defaults (a layer under the parameter file
and ``--set``, which still win field by field). ``thesis`` switches off what the avoidance knows beyond
its view; ``reactive`` keeps the defaults; ``omniant`` adds the grid and its planner
(``NavigationParams.uses_map``) and, so that the gaps the plan finds can be driven through
(docs/navigation.md, "Narrow passages"): a running median of 5 beams over the LIDAR's ranges, the
isolated-beam rule against single spurious returns and mixed pixels (docs/perception.md, "Artefacts and
the robot's own body"), clusters
split at 0.01 m instead of 0.10 m (a disk bulges at most 1 cm beyond a surface), cones truncated at 1 s (a
wall beside the way does not block it), a cruise of 0.3 m/s instead of 0.2 (the benchmark's 100 s leave
room for detours); it turns on the time-aware
avoidance of the tracked movers, ``avoidance.ttc_warning_s = 3``, and the coverage rule's 30° flanks,
``avoidance.flank_angle_deg = 30`` (a direction counts as seen only with the body's boundary 30° either
side of it: the robot slides at most 62° off its heading over ground it has not just seen;
docs/avoidance.md, "Flanks"), and keeps every candidate to what a sensor covers, the goal ahead or not,
``avoidance.covered_only`` (docs/avoidance.md, "Blind avoidance"), and with the RADAR alone turns the
heading to face its motion, ``avoidance.radar_face_motion`` (its ±60° then looks where it goes; with
covered directions only, 100 seeds a cell, it took course 1 with movers from 40 to 55 goals and course
2 static from 74 to 82: docs/avoidance.md, "The RADAR alone"), and lets fusion take the static RADAR
returns the LIDAR sees through as obstacles, ``fusion.see_through`` (glass: docs/perception.md,
"Surfaces the LIDAR sees through"). Its simulated LIDAR is the URG-04LX
as real scans show it: the measured noise model and the artefacts at depth edges (docs/sensors.md,
"The measured model")."""
assert set(PRESET_DEFAULTS) == set(PLANNERS)


def parse_set_options(items: Iterable[str]) -> dict[str, dict[str, Any]]:
    """Turn ``["avoidance.safety_factor=1.3", ...]`` into nested override mappings.

    Values are parsed as YAML scalars or flow lists (``1.3``, ``true``, ``[0, 1.5, -1]``).
    """
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        where = f"--set {item!r}"
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ConfigError(where, "expected SECTION.FIELD=VALUE, e.g. avoidance.safety_factor=1.3")
        key, raw = item.split("=", 1)
        section, name = split_set_key(key, where)
        value = load_yaml(raw, where)
        out.setdefault(section, {})[name] = value
    return out


def split_set_key(key: str, where: str) -> tuple[str, str]:
    """``"avoidance.safety_factor"`` -> ``("avoidance", "safety_factor")``: the ``SECTION.FIELD`` of a
    ``--set`` (and of a campaign spec's ``grid:`` and ``set:`` keys); ``ConfigError`` at ``where``
    when it has no dot or an empty part. Names are checked when the override is applied."""
    section, dot, name = key.partition(".")
    if not dot or not section.strip() or not name.strip():
        raise ConfigError(where, f"expected SECTION.FIELD, e.g. avoidance.safety_factor, got {key!r}")
    return section.strip(), name.strip()


def load_config_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a YAML parameter file: a mapping of sections to field overrides.

    Example (every section optional)::

        robot: {body_radius_m: 0.16}
        avoidance: {safety_margin_m: 0.08, n_candidates: 120}
        loop: {timeout_s: 90}
    """
    p = Path(path)
    data = load_yaml(read_text_capped(p, "parameter file"), str(p))
    if data is None:
        return {}
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ConfigError(
            str(p), "expected a mapping of sections (robot, avoidance, ...) to mappings of fields"
        )
    _check_sections(data, str(p))
    apply_overrides(TrialConfig(), data, f"{p}:")  # names, types and bounds, reported against the file
    return {str(k): dict(v) for k, v in data.items()}


def merge_overrides(*layers: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Later layers win, field by field."""
    out: dict[str, dict[str, Any]] = {}
    for layer in layers:
        for section, fields in layer.items():
            out.setdefault(section, {}).update(fields)
    return out


def _check_sections(overrides: Mapping[str, Any], where: str) -> None:
    sections = set(TrialConfig.__dataclass_fields__)
    for section in overrides:
        if section not in sections:
            raise ConfigError(
                f"{where}: {section}",
                f"unknown section {section!r}{suggest(str(section), sections)}; "
                f"known: {', '.join(sorted(sections))}",
            )


def resolve_config(
    course: Course,
    plant_preset: str = "ideal",
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> TrialConfig:
    """Resolve the configuration of a trial on ``course`` with the given plant preset."""
    try:
        avoidance = AvoidanceParams(waypoint_tolerance_m=course.goal_tolerance_m)
    except ConfigError as e:  # named as the course file's key, not as the field it becomes
        where = f"{course.source}: goal_tolerance_m"
        raise ConfigError(where, f"{e.message} (it sets avoidance.waypoint_tolerance_m)") from None
    base = TrialConfig(
        robot=course.robot,
        avoidance=avoidance,
        lidar=course.lidar,
        radar=apply_overrides(RadarParams(), course.radar_overrides, f"{course.source}: sensors.radar"),
        plant=plant_params(plant_preset, course.plant_overrides, f"{course.source}: plant"),
        conditions=course.conditions,
    )
    navigation: dict[str, Any] = dict(course.navigation_overrides)
    if navigation:
        try:  # the course's navigation: section, named (with its line) as the course file's key
            apply_overrides(base.navigation, navigation, f"{course.source}: navigation")
        except ConfigError as e:
            raise course.relocate(e) from None
    return with_preset(base, overrides, navigation)


def with_preset(
    base: TrialConfig,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    navigation: Mapping[str, Any] | None = None,
) -> TrialConfig:
    """``base`` (the package defaults and what a course or a command's options set) under the
    layers above it: the defaults of the navigation preset (``navigation.planner`` of
    ``overrides``, else of ``navigation``, else of ``base``), then ``navigation`` (a course's
    ``navigation:`` fields, already checked), then ``overrides`` (a parameter file and ``--set``)."""
    if overrides:
        _check_sections(overrides, "--set")
    planner = (navigation or {}).get("planner", base.navigation.planner)
    planner = (overrides or {}).get("navigation", {}).get("planner", planner)
    chosen = apply_overrides(base.navigation, {"planner": planner}, "--set: navigation")
    preset = PRESET_DEFAULTS[chosen.planner]
    if preset:
        base = apply_overrides(base, preset, f"navigation.planner={chosen.planner}:")
    if navigation:
        base = apply_overrides(base, {"navigation": navigation}, "course:")
    if not overrides:
        return base
    return apply_overrides(base, overrides, "--set:")


def override_recorded(config: TrialConfig, overrides: Mapping[str, Mapping[str, Any]] | None) -> TrialConfig:
    """A recorded (resolved) configuration with ``overrides`` on top, for ``replay``. When they
    change ``navigation.planner``, the fields the recorded preset set that still hold its values
    take the new preset's (or the package default): a recording of ``reactive`` replayed with
    ``navigation.planner=thesis`` loses the obstacle memory, as a ``thesis`` run would; a field the
    recording had at another value (set by its course, file or ``--set``) keeps it."""
    if not overrides:
        return config
    _check_sections(overrides, "--set")
    old = config.navigation.planner
    asked = overrides.get("navigation", {}).get("planner", old)
    new = apply_overrides(config.navigation, {"planner": asked}, "--set: navigation").planner
    if new != old:
        defaults, switch = TrialConfig(), dict[str, dict[str, Any]]()
        for section in {*PRESET_DEFAULTS[old], *PRESET_DEFAULTS[new]}:
            before, after = PRESET_DEFAULTS[old].get(section, {}), PRESET_DEFAULTS[new].get(section, {})
            for name in {*before, *after}:
                default = getattr(getattr(defaults, section), name)
                if getattr(getattr(config, section), name) == before.get(name, default):
                    switch.setdefault(section, {})[name] = after.get(name, default)
        config = apply_overrides(config, switch, f"navigation.planner={new}:")
    return apply_overrides(config, overrides, "--set:")


def sensor_layout(config: TrialConfig) -> SensorLayout:
    """The robot's sensor layout from the sensor sections of ``config``: mounts, fields of view
    (the LIDAR's span of steps ``first_step..last_step`` to ``usable_range_m``; the RADAR's ±
    ``half_fov_deg`` to the range its chirp profile allows) and periods (the LIDAR's ``rate_hz``,
    the RADAR's frame period)."""
    lidar, radar = LidarModel(config.lidar), RadarModel(config.radar)
    lp = config.lidar
    lm, rm = lidar.mount_pose, radar.mount_pose
    half = (lp.last_step - lp.first_step) * math.pi / lp.steps_per_rev
    return SensorLayout(
        lidar=SensorFov(float(lm[0]), float(lm[1]), float(lm[2]), half, lp.usable_range_m),
        radar=SensorFov(float(rm[0]), float(rm[1]), float(rm[2]), radar.half_fov_rad, radar.max_range_m),
        lidar_period_s=1.0 / lp.rate_hz,
        radar_period_s=radar.frame_period_s,
    )


def sensor_environment(course: Course, config: TrialConfig) -> Environment:
    """What the simulated sensors of a trial on ``course`` see beyond the geometry: the course's
    materials and the configuration's ``conditions`` (``sim.environment``)."""
    return Environment(course.materials, config.conditions)


def control_config(config: TrialConfig) -> ControlConfig:
    """The controller's configuration in a trial's: its parameter sections and the sensor layout."""
    return ControlConfig(
        ControlParams(
            robot=config.robot,
            detection=config.detection,
            clustering=config.clustering,
            radar_detection=config.radar_detection,
            radar_clustering=config.radar_clustering,
            radar_evidence=config.radar_evidence,
            fusion=config.fusion,
            tracker=config.tracker,
            avoidance=config.avoidance,
            heading_gain_per_s=config.loop.heading_gain_per_s,
            max_turn_rate_rad_s=config.loop.max_turn_rate_rad_s,
            navigation=config.navigation,
        ),
        sensor_layout(config),
    )
