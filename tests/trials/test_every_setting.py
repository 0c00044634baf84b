"""Every setting is honoured: for each field of every section of a trial's configuration, changing it
changes what the trial does or what it outputs.

A probe runs a short seeded trial and fingerprints everything it produced: the true and estimated
paths, the commands and modes, the physics-rate distances, the end, and every scan, RADAR frame and
cluster set the controller saw. The default probe is course 1 with its movers, fusion, the prototype
plant, 6 s. A field whose effect cannot show there is probed where it must (each says why):

- ``radar_clustering.*`` and ``radar_detection.range_gate_m`` (which gates static RADAR points, and
  fusion only takes the moving ones): the RADAR's own clusters exist only with ``--sensors radar``;
- ``fusion.*``: moving RADAR detections to fuse come later on course 1: a 12 s probe;
  ``fusion.unmatched_range_m`` decides only for an unmatched moving detection that recedes (one that
  approaches is added whatever its range), which no shipped course produces: probed on ``fuse``
  itself with one receding detection 0.5 m away;
- ``avoidance.path_weight`` breaks near-ties between detours: the whole static course 1 with the
  ``reactive`` preset (the ``omniant`` preset's grid plan picks the detour);
- the RADAR detector's ego-velocity fit and angle-scaled threshold settings (``ego_prior_sigma_mps``,
  ``doppler_sigma_k``, ``virtual_antennas``): they act only with ``ego_fit`` on and a threshold
  scale, so the ``radar`` probe (moving and static points cluster apart there) with both on;
- the multi-frame RADAR evidence (``radar_evidence.*``): it runs only with ``window_frames > 0`` and the
  RADAR alone, so the ``radar`` probe with ``window_frames = 6`` (the ``omniant`` preset's);
- the RADAR's multipath ghosts (``ghost_reflectivity``, ``ghost_min_segment_m``): ghosts come off
  flat faces at least ``ghost_min_segment_m`` long, and course 1's boxes are shorter than 1 m, so a
  wall in front of the robot;
- the goal approach (``waypoint_tolerance_m``, ``slowdown_distance_m``, ``min_speed_mps``): a 1 m
  run to a goal in a free arena, to its end;
- ``loop.stuck_timeout_s``: a robot ringed in from its start by five bins it sees, so that no
  candidate is ever feasible;
- the reverse manoeuvre (``reverse_speed_mps``, ``reverse_min_steps``): it starts only when every
  candidate is blocked while the robot moves, which no shipped course does reliably in a short run,
  so it is probed on ``AvoidanceController`` itself: moving, then ringed, then free again;
- ``plant.encoder_phase_counts``: the starting phase, used when ``random_encoder_phase`` is off (the
  prototype preset draws the phase instead), so it is probed with the phase fixed;
- what the avoidance knows beyond its view (``coverage_distance_m``, ``flank_angle_deg``,
  ``memory_s``, ``unreachable_after_s``): a second waypoint behind the robot, past a box it drove by,
  and too close to that box to be reached (``memory_s`` perturbed to 0: the probe is shorter than the
  memory), with the ``reactive`` preset (the ``omniant`` grid plan goes round); ``seen_free_s`` on
  the grid's probe below (near a goal behind it the robot turns in place before it moves);
- the time-aware avoidance (``ttc_*``, ``mover_speed_mps``, ``max_speed_mps``, ``speed_levels``,
  ``crowd_*``): the
  ``omniant`` preset with walkers crossing the robot's way, a fast one and a slow one
  (``ttc_min_s`` with no clearance cost: in the open that cost keeps every choice far above the
  hard limit);
- the protective stops (``stops.*``) act only under a fault: LIDAR frames 0.25 s late (the frame-age
  limit and the stale limit), a wheel that stalls (the wheel watch: an encoder that stops counting
  is judged from the scans and driven on, no stop), an encoder that stops counting (the speed the
  robot drives on at, ``degraded_speed_scale``);
- the measured LIDAR model's settings (``measured_sigma_m``, ``bias_sigma_m``, ``bias_seed``) and the
  artefacts' chain length and edge jump (``mixed_pixel_max_beams``, ``edge_jump_m``) act only with
  ``noise_model = measured`` and artefacts on, and the isolated-beam rule (``detection.isolated_*``)
  only where there are isolated beams: the default probe with the ``omniant`` preset's LIDAR;
- the grid and its planner (``navigation.*`` but the preset itself): only the ``omniant`` preset
  builds them, so a course whose plan goes to a wall's 0.45 m gap that the avoidance will not take
  (with the package's 0.10 m clusters: the preset's 0.01 m ones pass it), with fusion (static RADAR
  points enter the grid); in 15 s the stuck monitor fires, so its settings show too. The probe also
  fingerprints the navigator's guidance (intermediate goal, clearance, replans) each cycle. The
  grid's own settings (``GRID_FIELDS``) are probed on ``LocalGrid`` itself.
- ``avoidance.radar_face_motion`` acts only with ``--sensors radar``, and ``avoidance.covered_only``
  shows there first (the RADAR's ±60° leaves the most uncovered): the ``radar`` probe;
- ``conditions.obscurant`` says what ``conditions.fog`` is, so it acts only in some fog: the default
  probe with ``fog = 0.5``; ``conditions.ambient_lux`` acts only beyond the URG's 10,000 lx, so it
  is perturbed to 60,000 lx.

A new field is probed by the default probe unless it is listed, so it is checked the day it is added.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from omniant.avoidance.params import AvoidanceParams
from omniant.sim.course import Course, load_course
from omniant.sim.worlds import cluttered_worlds
from omniant.trials.config import PRESET_DEFAULTS, TrialConfig, resolve_config
from omniant.trials.faults import parse_fault
from omniant.trials.runner import CycleRecord, simulate

FREE = """\
format: 1
name: free
arena: {x_min: -1.0, x_max: 3.0, y_min: -2.0, y_max: 2.0}
start: {x: 0.0, y: 0.0, theta_deg: 0.0}
waypoints: [[1.0, 0.0]]
goal_tolerance_m: 0.1
static_obstacles:
  - {type: circle, center: [0.6, 1.4], radius: 0.2}
"""

RING = """\
format: 1
name: ring
arena: {x_min: -2.0, x_max: 3.0, y_min: -2.0, y_max: 2.0}
start: {x: 0.0, y: 0.0, theta_deg: 0.0}
waypoints: [[2.0, 0.0]]
goal_tolerance_m: 0.1
static_obstacles:
  - {type: circle, center: [0.38, 0.0], radius: 0.12}
  - {type: circle, center: [0.1174, 0.3614], radius: 0.12}
  - {type: circle, center: [0.1174, -0.3614], radius: 0.12}
  - {type: circle, center: [-0.0984, 0.3671], radius: 0.12}
  - {type: circle, center: [-0.0984, -0.3671], radius: 0.12}
"""
"""Five bins 0.38 m from the start at 0, +-72 and +-105 deg: every widened cone together covers every
direction, and the LIDAR sees all five."""

WALL = """\
format: 1
name: wall
arena: {x_min: -1.0, x_max: 3.0, y_min: -2.0, y_max: 2.0}
start: {x: 0.0, y: 0.0, theta_deg: 0.0}
waypoints: [[2.5, 0.0]]
goal_tolerance_m: 0.1
static_obstacles:
  - {type: rectangle, center: [1.6, 0.4], size: [0.1, 2.4]}
  - {type: circle, center: [0.9, -0.7], radius: 0.15}
"""

REDIRECT = """\
format: 1
name: redirect
arena: {x_min: -1.0, x_max: 3.0, y_min: -1.5, y_max: 1.5}
start: {x: 0.0, y: 0.0, theta_deg: 0.0}
waypoints: [[1.5, -0.45], [1.0, 0.3]]
goal_tolerance_m: 0.1
static_obstacles:
  - {type: rectangle, center: [0.9, 0.05], size: [0.4, 0.4]}
"""


GRID_FIELDS = ("cell_m", "size_m", "map_range_m", "hit_log_odds", "miss_log_odds", "radar_log_odds",
               "min_log_odds", "max_log_odds", "occupied_log_odds", "free_merge_cells")  # fmt: skip
"""The grid's own settings, probed on ``LocalGrid`` itself: scans that hit, then cross, then hit a
row of cells again, and static RADAR points (a trial shows them only where they change a plan)."""

GAP = """\
format: 1
name: gap
arena: {x_min: -1.0, x_max: 4.5, y_min: -2.0, y_max: 2.0}
start: {x: 0.0, y: 0.0, theta_deg: 0.0}
waypoints: [[3.2, 0.0]]
goal_tolerance_m: 0.1
static_obstacles:
  - {type: rectangle, center: [1.5, 0.775], size: [0.1, 1.1]}
  - {type: rectangle, center: [1.5, -0.775], size: [0.1, 1.1]}
"""

WALKERS = """\
format: 1
name: walkers
arena: {x_min: -1.0, x_max: 4.0, y_min: -2.5, y_max: 2.5}
start: {x: 0.0, y: 0.0, theta_deg: 0.0}
waypoints: [[3.5, 0.0]]
goal_tolerance_m: 0.1
moving_obstacles:
  - shape: {type: circle, radius: 0.25}
    path: [[1.2, 2.2], [1.2, -2.2]]
    speed_mps: 1.0
    mode: bounce
    leave_s: 4.4
  - shape: {type: circle, radius: 0.25}
    path: [[2.2, -1.5], [2.2, 1.5]]
    speed_mps: 0.25
    mode: bounce
"""
"""A walker crossing the robot's way at 1 m/s, then a slow one (0.25 m/s: a mover by
``mover_speed_mps`` before the tracker calls its speed significant)."""


BEHIND = """\
format: 1
name: behind
arena: {x_min: -3.0, x_max: 4.0, y_min: -2.5, y_max: 2.5}
start: {x: 0.0, y: 0.0, theta_deg: 0.0}
waypoints: [[3.5, 0.0]]
goal_tolerance_m: 0.1
moving_obstacles:
  - shape: {type: circle, radius: 0.25}
    path: [[0.8, -1.8], [-2.0, 0.6]]
    speed_mps: 0.5
    mode: bounce
    leave_s: 7.4
"""
"""A walker from the right front that passes behind the robot: the gaze turns to keep it in view."""


def _course(tmp: Path, text: str) -> Course:
    name = text.split("name: ", 1)[1].split("\n", 1)[0]
    path = tmp / f"{name}.yaml"
    if not path.exists():
        path.write_text(text)
    return load_course(path)


TIMED_FIELDS = (
    "ttc_warning_s", "ttc_weight_m", "mover_speed_mps", "max_speed_mps", "speed_levels",
    "crowd_speed_mps", "crowd_range_m",
)
"""The time-aware avoidance's settings but ``ttc_min_s``, probed on the walkers course."""

# (section, field) -> (probe, why), for the fields the default probe cannot show
SPECIAL: dict[tuple[str, str], str] = {
    **{("radar_clustering", f.name): "radar" for f in dataclasses.fields(TrialConfig().radar_clustering)},
    ("avoidance", "waypoint_tolerance_m"): "goal",
    ("avoidance", "slowdown_distance_m"): "goal",
    ("avoidance", "min_speed_mps"): "goal",
    ("loop", "stuck_timeout_s"): "ring",
    ("avoidance", "reverse_speed_mps"): "reverse_unit",
    ("avoidance", "reverse_min_steps"): "reverse_unit",
    ("plant", "encoder_phase_counts"): "fixed_phase",
    ("radar_detection", "range_gate_m"): "radar",
    **{("fusion", f.name): "movers" for f in dataclasses.fields(TrialConfig().fusion)},
    ("avoidance", "path_weight"): "full_static",
    ("fusion", "unmatched_range_m"): "fuse_receding",
    **{
        ("fusion", f.name): "glass"  # what the LIDAR sees through
        for f in dataclasses.fields(TrialConfig().fusion)
        if f.name.startswith("see_")
    },
    **{
        ("radar_evidence", f.name): "radar_evidence"
        for f in dataclasses.fields(TrialConfig().radar_evidence)
    },
    **{("lidar", f): "datasheet_lidar" for f in ("accuracy_near_m", "accuracy_far_fraction",
                                                  "noise_sigma_fraction_of_accuracy")},
    ("clustering", "link_distance_m"): "reactive",
    ("radar", "ghost_reflectivity"): "wall",
    ("radar", "ghost_min_segment_m"): "wall",
    **{
        ("radar_detection", f): "radar_fit"
        for f in ("ego_prior_sigma_mps", "doppler_sigma_k", "virtual_antennas")
    },
    **{
        ("avoidance", f): "redirect"
        for f in ("coverage_distance_m", "flank_angle_deg", "seen_free_s", "memory_s")
    },
    ("avoidance", "unreachable_after_s"): "redirect",
    ("avoidance", "seen_free_s"): "nav",  # near its goal the redirect probe's robot turns in place first
    **{
        ("navigation", f.name): "nav"
        for f in dataclasses.fields(TrialConfig().navigation)
        if f.name != "planner"
    },
    **{("navigation", f): "stuck" for f in ("stuck_s", "stuck_progress_m", "stuck_penalty")},
    ("radar_evidence", "shadow_db"): "radar_evidence_static",
    **{("navigation", f): "grid_unit" for f in GRID_FIELDS},
    **{("avoidance", f): "walkers" for f in TIMED_FIELDS},
    ("avoidance", "ttc_min_s"): "walkers_hard",
    **{("avoidance", f): "behind" for f in ("gaze_range_m", "gaze_margin_deg")},
    **{
        ("lidar", f): "lidar_real"
        for f in ("measured_sigma_m", "bias_sigma_m", "bias_seed", "mixed_pixel_max_beams", "edge_jump_m")
    },
    **{("detection", f): "lidar_real" for f in ("isolated_jump_m", "isolated_jump_per_m")},
    ("stops", "stale_after_s"): "late_frames",
    ("stops", "max_frame_age_s"): "late_frames",
    **{("stops", f): "stalled_wheel" for f in ("wheel_stall_s", "wheel_min_speed_rad_s", "wheel_hold_s")},
    ("stops", "degraded_speed_scale"): "frozen_encoder",
    ("conditions", "obscurant"): "fog",
    ("avoidance", "covered_only"): "radar",
    **{("tracker", f): "radar" for f in ("radar_sigma_m", "radar_unambiguous_mps")},  # RADAR-only tracks
    **{("tracker", f): "fog" for f in ("confirm_window", "jump_m")},  # fog's early returns: clutter
    ("tracker", "jump_per_m"): "walkers",
    ("avoidance", "radar_face_motion"): "radar",
}

PROBES: dict[str, dict[str, Any]] = {
    "default": {"course": "course1", "moving": True, "sensors": "fusion", "timeout": 6.0},
    "fixed_phase": {
        "course": "course1", "moving": True, "sensors": "fusion", "timeout": 6.0,
        "set": {"plant": {"random_encoder_phase": False}},
    },
    "radar": {"course": "course1", "moving": True, "sensors": "radar", "timeout": 6.0},
    "datasheet_lidar": {  # the datasheet noise model's fields: the omniant preset's LIDAR is measured
        "course": "course1", "moving": True, "sensors": "fusion", "timeout": 6.0,
        "set": {"lidar": {"noise_model": "datasheet"}},
    },
    "reactive": {  # the omniant preset's 0.01 m clusters split any chain long before 0.10 m links end it
        "course": "course1", "moving": True, "sensors": "fusion", "timeout": 6.0,
        "set": {"navigation": {"planner": "reactive"}},
    },
    "lidar_real": {
        "course": "course1", "moving": True, "sensors": "fusion", "timeout": 6.0,
        "set": {"lidar": dict(PRESET_DEFAULTS["omniant"]["lidar"])},
    },
    "fog": {
        "course": "course1", "moving": True, "sensors": "fusion", "timeout": 6.0,
        "set": {"conditions": {"fog": 0.5}},
    },
    "movers": {"course": "course1", "moving": True, "sensors": "fusion", "timeout": 12.0},
    "glass": {"course": load_course("glass_panel"), "moving": True, "sensors": "fusion", "timeout": 12.0},
    "radar_fit": {
        "course": "course1", "moving": True, "sensors": "radar", "timeout": 6.0,
        "set": {"radar_detection": {"ego_fit": True, "doppler_sigma_k": 2.0}},
    },
    "radar_evidence": {
        "course": "course1", "moving": True, "sensors": "radar", "timeout": 6.0,
        "set": {"radar_evidence": {"window_frames": 6}},
    },
    "radar_evidence_static": {  # the RADAR alone on the static course: ghosts behind the bins' faces
        # (facing its motion, the preset's, it keeps the shadowed returns out of every course's first
        # 10-20 s, with or without movers: so here the heading is held)
        "course": "course1", "moving": False, "sensors": "radar", "timeout": 10.0,
        "set": {"radar_evidence": {"window_frames": 6}, "avoidance": {"radar_face_motion": False}},
    },
    "stuck": {  # a cluttered world with a pocket that holds the robot (bench-nav world 3): the monitor fires
        "course": cluttered_worlds(4, 0)[3], "moving": False, "sensors": "lidar", "timeout": 25.0,
        "set": {"navigation": {"planner": "omniant"}},
    },
    "full_static": {
        "course": "course1", "moving": False, "sensors": "fusion", "timeout": 60.0,
        "set": {"navigation": {"planner": "reactive"}},  # the omniant preset's grid plan breaks the ties
    },
    "fuse_receding": {},
    "wall": {"course": WALL, "moving": False, "sensors": "fusion", "timeout": 6.0},
    "goal": {"course": FREE, "moving": False, "sensors": "lidar", "timeout": 30.0},
    "ring": {"course": RING, "moving": False, "sensors": "lidar", "timeout": 15.0},
    "reverse_unit": {},
    "grid_unit": {},
    "redirect": {  # the reactive preset: the omniant preset's grid plan keeps it off the box's blind side
        "course": REDIRECT, "moving": False, "sensors": "lidar", "timeout": 40.0,
        "set": {"navigation": {"planner": "reactive"}},
    },
    "walkers": {
        "course": WALKERS, "moving": True, "sensors": "lidar", "timeout": 8.0,
        "set": {"navigation": {"planner": "omniant"}},
    },
    "behind": {
        "course": BEHIND, "moving": True, "sensors": "lidar", "timeout": 8.0,
        "set": {"navigation": {"planner": "omniant"}},
    },
    "walkers_hard": {
        "course": WALKERS, "moving": True, "sensors": "lidar", "timeout": 8.0,
        "set": {"navigation": {"planner": "omniant"}, "avoidance": {"ttc_weight_m": 0.0}},
    },
    "late_frames": {  # the protective stops act only under a fault: frames 0.25 s late for 2 s
        "course": "course1", "moving": True, "sensors": "lidar", "timeout": 8.0,
        "fault": {"kind": "late", "sensor": "lidar", "at_s": 3, "for_s": 2.0, "delay_s": 0.25},
    },
    "frozen_encoder": {
        "course": "course1", "moving": True, "sensors": "lidar", "timeout": 8.0,
        "fault": {"kind": "encoder_stop", "wheel": 1, "at_s": 2},
    },
    "stalled_wheel": {
        "course": "course1", "moving": True, "sensors": "lidar", "timeout": 8.0,
        "fault": {"kind": "stall", "wheel": 1, "at_s": 2},
    },
    "nav": {
        "course": GAP, "moving": False, "sensors": "fusion", "timeout": 15.0,
        "set": {"navigation": {"planner": "omniant"}, "clustering": {"max_cluster_radius_m": 0.1}},
    },
}

# values a perturbation would pick that break a relation with another field, or need a larger step
PERTURB: dict[tuple[str, str], Any] = {
    ("tracker", "moving_speed_mps"): 0.3,  # the course's movers (0.06-0.10 m/s) turn static
    ("tracker", "max_object_radius_m"): 0.1,  # the bins and boxes are no objects
    ("tracker", "object_range_m"): 1.0,
    ("tracker", "max_tracks"): 1,
    ("tracker", "split_prominence_m"): 0.02,  # parts at noise peaks
    ("tracker", "moving_hold_chi2"): 1.0,  # a moving track stays so while its speed is 1 sigma
    ("fusion", "see_through_margin_m"): 0.6,  # a 50 % step moves no LIDAR-seen surface across it
    ("fusion", "see_through_range_m"): 0.8,  # farther points do not steer the avoidance
    ("fusion", "see_through_keep_s"): 0.2,  # longer ones keep what 5 s keeps in the probe's 12 s
    ("conditions", "ambient_lux"): 60_000.0,  # within the URG's 10,000 lx nothing changes
    ("conditions", "obscurant"): "smoke",
    ("avoidance", "flank_angle_deg"): 45.0,  # the omniant preset's; 0.05° changes no candidate
    ("lidar", "first_step"): 128,
    ("lidar", "last_step"): 640,
    ("lidar", "front_step"): 380,
    ("lidar", "steps_per_rev"): 1030,
    ("lidar", "range_min_m"): 0.5,
    ("lidar", "range_max_m"): 5.0,
    ("lidar", "usable_range_m"): 1.5,
    ("lidar", "resolution_m"): 0.01,
    ("lidar", "mount_y_m"): 0.03,
    ("lidar", "mount_yaw_rad"): 0.05,
    ("radar", "max_points"): 8,
    ("radar", "num_adc_samples"): 48,
    ("radar", "adc_start_time_us"): 4.0,
    ("radar", "usable_range_m"): 1.0,
    ("radar", "z_noise_m"): 0.05,
    ("radar", "mount_y_m"): 0.03,
    ("radar", "mount_yaw_rad"): 0.05,
    ("radar", "angle_fft_size"): 16,
    ("radar", "num_tx"): 1,
    ("radar", "num_rx"): 2,
    ("plant", "wheel_angle_offsets_deg"): (1.0, 0.0, 0.0),
    ("plant", "wheel_radius_scale"): (1.02, 1.0, 1.0),
    ("plant", "encoder_miss_prob"): 0.05,
    ("plant", "slip_std"): 0.05,
    ("robot", "wheel_drive_angles_deg"): (0.0, 238.0, 120.0),
    ("avoidance", "time_horizon_s"): 2.0,
    ("detection", "median_beams"): 3,  # the omniant preset (the default) sets 5
    ("detection", "mask_sectors_deg"): (-30.0, 30.0),  # ahead, where the first bins come within the gate
    ("lidar", "noise_model"): "datasheet",  # the omniant preset (the default) sets measured
    ("detection", "isolated_jump_per_m"): 0.03,  # 0.015 changed only beams the trial never turned on
    ("avoidance", "gaze_range_m"): 0.0,  # off: the walker comes within 3 m, so a wider range is the same
    ("avoidance", "crowd_range_m"): 0.5,  # the walkers come within 3 m (and 4.5 m) from the start
    ("avoidance", "path_weight"): 0.0,
    ("fusion", "unmatched_range_m"): 0.3,
    ("fusion", "match_distance_m"): 0.005,  # the preset's 0.01 m chunks: every detection is near one
    ("avoidance", "slowdown_distance_m"): 0.8,
    ("avoidance", "min_speed_mps"): 0.12,
    ("avoidance", "waypoint_tolerance_m"): 0.4,
    ("avoidance", "reverse_speed_mps"): 0.05,
    ("avoidance", "reverse_min_steps"): 15,
    ("loop", "stuck_timeout_s"): 3.0,
    ("loop", "timeout_s"): 5.0,
    ("loop", "max_turn_rate_rad_s"): 0.002,
    ("radar", "ghost_min_segment_m"): 3.0,
    ("radar", "ghost_reflectivity"): 0.5,
    ("radar", "multi_obj_beamforming"): 0.0,  # 0.75 keeps the 6 s probe's second angles as they are
    ("radar", "clutter_doppler_sigma_mps"): 0.2,  # 0.03 leaves its few clutter points in their bins
    ("radar_detection", "doppler_sigma_k"): 6.0,
    ("radar_detection", "ego_prior_sigma_mps"): 0.01,
    ("radar_detection", "virtual_antennas"): 2,
    ("radar_clustering", "link_distance_m"): 0.1,
    ("radar_clustering", "max_cluster_radius_m"): 0.1,  # the calibrated RADAR's clusters are under 0.375 m
    ("radar_evidence", "window_frames"): 3,  # 1 would be fewer than confirm_frames = 2
    ("radar_evidence", "hold_frames"): 10,  # 6 s: no return is 200 frames old
    ("radar_evidence", "shadow_db"): 0.0,
    ("radar_evidence", "max_target_speed_mps"): 0.0,
    ("motor", "dead_zone_v"): 1.5,
    ("motor", "speed_command_bits"): 6,
    ("avoidance", "memory_s"): 0.0,
    ("avoidance", "seen_free_s"): 2.0,  # 0.75 s leaves the nav probe's turns as they are
    ("navigation", "planner"): "reactive",
    ("avoidance", "ttc_warning_s"): 1.5,  # the walkers probe's preset sets 3 s; 1.5 stays above ttc_min_s
    ("avoidance", "ttc_weight_m"): 0.0,
    ("navigation", "min_log_odds"): -1.0,
    ("navigation", "stuck_penalty"): 0.0,  # the plan after the stuck monitor fires stays as it was
    ("navigation", "comfort_cost"): 0.0,  # 6 keeps the probe's plans (with the merged walk's map) as 4 does
    ("navigation", "plan_expansions"): 50,  # the probe's plans expand fewer than 8000 cells
    ("navigation", "free_merge_cells"): 0,  # the exact walk: 3 crosses the probe's few beams' cells as 2 does
    ("stops", "wheel_min_speed_rad_s"): 50.0,  # above every command: the watch off
}


def _perturbed(section: str, name: str, value: Any, meta: Any) -> Any:
    if (section, name) in PERTURB:
        return PERTURB[(section, name)]
    if isinstance(value, bool):
        return not value
    lo, hi = meta.get("min"), meta.get("max")
    if isinstance(value, int):
        new = value + max(1, abs(value) // 4)
        return new if hi is None or new <= hi else value - max(1, abs(value) // 4)
    if isinstance(value, float):
        new = value * 1.5 if value != 0.0 else 0.05
        if hi is not None and new > hi:
            new = value * 0.6 if value != 0.0 else (lo if lo is not None else -0.05)
        if lo is not None and new < lo:
            new = lo
        return new
    raise AssertionError(f"{section}.{name}: no perturbation for {value!r}; add one to PERTURB")


def _fuse_receding(overrides: dict[str, dict[str, Any]]) -> str:
    from omniant.core.config import apply_overrides
    from omniant.core.types import Clusters
    from omniant.perception.fusion import FusionParams, fuse
    from omniant.perception.radar import RadarDetections

    params = apply_overrides(FusionParams(), overrides.get("fusion", {}), "fusion")
    p, vr = np.array([[0.5, 0.0]]), np.array([0.3])  # 0.5 m ahead, receding at 0.3 m/s
    det = RadarDetections(p, vr, vr.copy(), np.array([[1.0, 0.0]]), np.array([True]), np.zeros(1))
    out = fuse(Clusters(), det, params).clusters
    return hashlib.sha256(repr((out.centroid.tolist(), out.radius.tolist())).encode()).hexdigest()


def _reverse_unit(overrides: dict[str, dict[str, Any]]) -> str:
    from omniant.avoidance.controller import AvoidanceController
    from omniant.core.config import apply_overrides
    from omniant.core.sensors import SensorFov
    from omniant.core.types import Clusters

    # the thesis' reverse (coverage rule off): with the rule, a reverse in view into the ring's
    # widened disks is not taken (tests/avoidance/test_goal_change.py)
    base = AvoidanceParams(coverage_distance_m=0.0)
    params = apply_overrides(base, overrides.get("avoidance", {}), "avoidance")
    ctl = AvoidanceController(params, 0.15, [SensorFov(0.0, 0.0, 0.0, math.pi, 4.0)])
    angles = np.radians(np.arange(0.0, 360.0, 45.0))
    ring = Clusters(
        0.35 * np.column_stack([np.cos(angles), np.sin(angles)]), np.full(8, 0.1), np.zeros((8, 2)),
        np.zeros(8, dtype=bool),
    )
    pref = np.array([0.2, 0.0])
    steps = [ctl.step(pref, Clusters()) for _ in range(3)]  # moving: a motion to reverse
    steps += [ctl.step(pref, ring) for _ in range(3)]  # ringed: every candidate blocked
    steps += [ctl.step(pref, Clusters()) for _ in range(20)]  # free again
    return hashlib.sha256(repr([(d.mode, d.velocity.tolist()) for d in steps]).encode()).hexdigest()


def _grid_unit(overrides: dict[str, dict[str, Any]]) -> str:
    from omniant.core.config import apply_overrides
    from omniant.core.types import LaserScan
    from omniant.navigation.grid import LocalGrid
    from omniant.navigation.params import NavigationParams

    params = apply_overrides(NavigationParams(), overrides.get("navigation", {}), "navigation")
    grid = LocalGrid(params, np.zeros(2))
    h = hashlib.sha256()
    pose, mount = np.zeros(3), np.zeros(3)
    for ranges in [1.0] * 6 + [4.5] * 6 + [1.0] * 2:  # hits at 1 m, crossed by returns at 4.5 m, hit again
        r = np.full(31, ranges)
        grid.update_scan(pose, LaserScan(0.0, "laser", -0.3, 0.3, 0.02, 0.0, 0.1, 0.02, 5.6, r), mount)
        h.update(grid.values().tobytes() + grid.occupied().tobytes())
    for _ in range(3):
        grid.update_points(np.array([[0.5, 0.5], [-1.0, 0.2]]), params.radar_log_odds)
        h.update(grid.values().tobytes() + grid.occupied().tobytes())
    return h.hexdigest()


def _fingerprint(tmp: Path, probe: str, overrides: dict[str, dict[str, Any]]) -> str:
    if probe == "grid_unit":
        return _grid_unit(overrides)
    if probe == "fuse_receding":
        return _fuse_receding(overrides)
    if probe == "reverse_unit":
        return _reverse_unit(overrides)
    spec = PROBES[probe]
    if isinstance(spec["course"], Course):  # a generated world
        course = spec["course"]
    else:
        course = load_course(spec["course"]) if spec["course"] == "course1" else _course(tmp, spec["course"])
    layers: dict[str, dict[str, Any]] = {"loop": {"timeout_s": spec["timeout"]}}
    for section, fields in spec.get("set", {}).items():
        layers.setdefault(section, {}).update(fields)
    for section, fields in overrides.items():
        layers.setdefault(section, {}).update(fields)
    config = resolve_config(course, "prototype", layers)
    h = hashlib.sha256()

    def observe(rec: CycleRecord) -> None:
        if rec.scan is not None:
            h.update(repr((rec.scan.range_min, rec.scan.range_max)).encode())
        for arr in (
            None if rec.scan is None else rec.scan.ranges,
            None if rec.cloud is None else rec.cloud.points,
            None if rec.cloud is None else rec.cloud.doppler,
            None if rec.cloud is None else rec.cloud.snr,
            rec.output.clusters.centroid,
            rec.output.clusters.radius,
            rec.output.clusters.velocity,
        ):
            if arr is not None:
                h.update(np.ascontiguousarray(arr).tobytes())
        g = rec.output.guidance
        if g is not None:
            target = None if g.target is None else g.target.tolist()
            h.update(repr((target, g.clearance_m, g.replanned, g.stuck, g.reaches_goal)).encode())

    fault = parse_fault(spec["fault"], probe) if "fault" in spec else None
    trace = simulate(
        course, config, moving=spec["moving"], seed=0, sensors=spec["sensors"], observer=observe, fault=fault
    )
    for arr in (trace.pose_true, trace.pose_est, trace.cmd_velocity, trace.phys_distance, trace.n_clusters):
        h.update(np.ascontiguousarray(arr).tobytes())
    h.update(repr((trace.mode, trace.end_reason, trace.end_time_s, trace.reverse_manoeuvres)).encode())
    return h.hexdigest()


def _all_fields() -> list[tuple[str, str]]:
    config = TrialConfig()
    return [
        (s.name, f.name)
        for s in dataclasses.fields(config)
        for f in dataclasses.fields(getattr(config, s.name))
    ]


_BASELINES: dict[str, str] = {}


@pytest.mark.parametrize(("section", "name"), _all_fields(), ids=lambda v: str(v))
def test_changing_the_setting_changes_the_trial(tmp_path_factory: Any, section: str, name: str) -> None:
    tmp = tmp_path_factory.getbasetemp()
    probe = SPECIAL.get((section, name), "default")
    if section == "loop" and name == "timeout_s":  # the probe's own length: 5 s instead of 6 s
        probe = "default"
    if probe not in _BASELINES:
        _BASELINES[probe] = _fingerprint(tmp, probe, {})
    sec = getattr(TrialConfig(), section)
    meta = {f.name: f.metadata for f in dataclasses.fields(sec)}[name]
    default = getattr(resolve_config(load_course("course1"), "prototype"), section)
    value = _perturbed(section, name, getattr(default, name), meta)
    assert value != getattr(default, name)
    changed = _fingerprint(tmp, probe, {section: {name: value}})
    assert changed != _BASELINES[probe], f"{section}.{name}={value!r} changed nothing in probe {probe!r}"


def test_the_probe_sees_a_change_and_only_a_change(tmp_path: Path) -> None:
    """The fingerprint is deterministic (same settings, same fingerprint) and sees a one-ulp change."""
    a = _fingerprint(tmp_path, "goal", {})
    assert a == _fingerprint(tmp_path, "goal", {})
    assert a != _fingerprint(tmp_path, "goal", {"avoidance": {"cruise_speed_mps": 0.2 + 2**-52 * 0.2}})
