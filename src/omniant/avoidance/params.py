"""Parameters of the avoidance stack: minimal-deviation velocity obstacles, reverse manoeuvre,
waypoint following.

The robot's body radius is **not** a parameter here: it comes from ``RobotParams.body_radius_m``
and is passed to ``AvoidanceController`` and the kernels, so there is one source for it.

Widened radius of an obstacle cluster of radius ``r`` (docs/avoidance.md, "Widening"):

    R = (r + body_radius) * safety_factor + safety_margin_m

Keeping the robot centre outside the disk of radius ``R`` around the centroid keeps it at least
``R - r`` from every member point. With the defaults (factor 1.0, margin 0.10 m, body 0.15 m) that
is 0.25 m, comfortably above the trials' 0.2 m clearance criterion plus LIDAR noise (±30 mm,
datasheet) and one control period of travel (0.02 m at 0.2 m/s and 10 Hz).

Sources: every default is an **assumption** of this project, explained on its field;
``cruise_speed_mps = 0.2`` is a slow indoor speed, under a third of the 0.67 m/s rim speed the EMG30
reaches at 12 V (eq. 9: 1.9158 rad/s/V x 12 V x 0.029 m).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from omniant.core.config import check_fields, field_error


@dataclass(frozen=True, slots=True)
class AvoidanceParams:
    """Tunables of the MDVO controller and the waypoint follower (SI units, robot frame)."""

    cruise_speed_mps: float = field(
        default=0.2,
        metadata={"min": 0.0, "max": 5.0, "doc": "speed of every candidate velocity (assumed)"},
    )
    n_candidates: int = field(
        default=72,
        metadata={"min": 4, "max": 3600, "doc": "candidate directions over 360° (72 = every 5°)"},
    )
    warning_zone_m: float = field(
        default=0.7,
        metadata={
            "min": 0.0,
            "max": 100.0,
            "doc": "ignore obstacles whose surface (|centroid| - radius) is farther from the centre",
        },
    )
    safety_factor: float = field(
        default=1.0,
        metadata={"min": 1.0, "max": 10.0, "doc": "R = (cluster radius + body radius) * this + margin"},
    )
    safety_margin_m: float = field(
        default=0.10,
        metadata={"min": 0.0, "max": 10.0, "doc": "added to the widened radius R (m)"},
    )
    time_horizon_s: float = field(
        default=0.0,
        metadata={
            "min": 0.0,
            "max": 1000.0,
            "doc": "truncate the cones: a candidate is blocked only if it enters a widened disk within "
            "this many seconds (0: untruncated cones, as the thesis' method)",
        },
    )
    ttc_warning_s: float = field(
        default=0.0,
        metadata={
            "min": 0.0,
            "max": 60.0,
            "doc": "time-aware avoidance: tracked movers count when some candidate would reach one's "
            "widened disk within this many seconds, however far (0: off, the thesis' distance warning "
            "only; docs/avoidance.md, Time-aware avoidance)",
        },
    )
    ttc_min_s: float = field(
        default=1.0,
        metadata={
            "min": 0.0,
            "max": 60.0,
            "doc": "time-aware avoidance: a candidate reaching a mover's widened disk sooner is blocked",
        },
    )
    ttc_weight_m: float = field(
        default=3.0,
        metadata={
            "min": 0.0,
            "max": 100.0,
            "doc": "time-aware avoidance: cost of clearance in time, this * (1 / ttc - 1 / ttc_warning_s) "
            "in m/s, added to |v - v_pref|",
        },
    )
    closing_speed_mps: float = field(
        default=0.03,
        metadata={
            "min": 0.0,
            "max": 5.0,
            "doc": "time-aware avoidance: a confirmed track whose surface is within warning_zone_m and whose "
            "estimated velocity closes on the robot this fast is a mover (a bin pushed at 0.06-0.1 m/s, "
            "never significant; at 0.05 m/s one 45 degrees off the line closed at 0.04 and touched the "
            "robot; docs/avoidance.md)",
        },
    )
    mover_speed_mps: float = field(
        default=0.2,
        metadata={
            "min": 0.0,
            "max": 5.0,
            "doc": "time-aware avoidance: a confirmed track this fast is a mover even while the tracker "
            "cannot call its speed significant (a walker slowed down); at 0.05 m/s the shifting faces "
            "of static cylinders counted too and cost 2 of 36 cluttered worlds (docs/avoidance.md)",
        },
    )
    max_speed_mps: float = field(
        default=0.5,
        metadata={
            "min": 0.01,
            "max": 5.0,
            "doc": "time-aware avoidance: the fastest candidate speed (the EMG30 rim speed at 12 V is "
            "0.67 m/s, eq. 9; 0.5 leaves room for the heading hold's turn)",
        },
    )
    crowd_speed_mps: float = field(
        default=0.2,
        metadata={
            "min": 0.01,
            "max": 5.0,
            "doc": "time-aware avoidance: the preferred speed is at most this while a tracked mover's "
            "surface is within crowd_range_m (a cruise above it is for static scenes)",
        },
    )
    crowd_range_m: float = field(
        default=3.0,
        metadata={
            "min": 0.0,
            "max": 100.0,
            "doc": "time-aware avoidance: how near a tracked mover's surface slows the robot to "
            "crowd_speed_mps (3 m: 2 s of a 1.2 m/s walker closing at the robot's 0.3 m/s)",
        },
    )
    gaze_range_m: float = field(
        default=3.0,
        metadata={
            "min": 0.0,
            "max": 100.0,
            "doc": "time-aware avoidance: the heading turns to keep in view each tracked mover whose surface "
            "is this near and that closes on the robot, as well as the way it goes (a holonomic robot "
            "looks where its threats are; a walker behind is known only while its track coasts; 0: off)",
        },
    )
    gaze_margin_deg: float = field(
        default=20.0,
        metadata={
            "min": 0.0,
            "max": 90.0,
            "doc": "time-aware avoidance: what the heading keeps in view lies at least this far inside the "
            "widest field of view's edge",
        },
    )
    speed_levels: int = field(
        default=5,
        metadata={
            "min": 1,
            "max": 100,
            "doc": "time-aware avoidance: candidate speeds max_speed_mps * k / this, k = 1..this, besides "
            "the preferred speed and standing still",
        },
    )
    path_weight: float = field(
        default=0.25,
        metadata={
            "min": 0.0,
            "max": 0.999,
            "doc": "cost = |deviation from preferred| + this * |deviation from current motion|; < 1",
        },
    )
    reverse_speed_mps: float = field(
        default=0.1, metadata={"min": 0.0, "max": 5.0, "doc": "speed of the reverse manoeuvre"}
    )
    reverse_min_steps: int = field(
        default=5,
        metadata={"min": 1, "max": 10000, "doc": "a reverse manoeuvre lasts at least this many steps"},
    )
    waypoint_tolerance_m: float = field(
        default=0.10, metadata={"min": 1e-3, "max": 10.0, "doc": "a waypoint is reached within this distance"}
    )
    slowdown_distance_m: float = field(
        default=0.30,
        metadata={"min": 0.0, "max": 100.0, "doc": "speed ramps down linearly this close to the goal"},
    )
    min_speed_mps: float = field(
        default=0.05,
        metadata={"min": 0.0, "max": 5.0, "doc": "floor of the ramped speed, above the EMG30 dead zone"},
    )
    coverage_distance_m: float = field(
        default=0.5,
        metadata={
            "min": 0.0,
            "max": 10.0,
            "doc": "a direction is a candidate only if the points this far and half as far along it are in "
            "an active sensor's field of view; the robot turns to look at a goal in no sensor's view "
            "(0: no such rule, the thesis' behaviour)",
        },
    )
    flank_angle_deg: float = field(
        default=0.0,
        metadata={
            "min": 0.0,
            "max": 90.0,
            "doc": "with the coverage rule, a direction is a candidate only if the body's boundary this far "
            "either side of it is in view too (or was, within seen_free_s): a sliding robot does not push "
            "its unseen side into what no sensor showed (0: the points ahead only)",
        },
    )
    seen_free_s: float = field(
        default=0.5,
        metadata={
            "min": 0.0,
            "max": 60.0,
            "doc": "a direction out of view still counts as covered if its two points were in view from a "
            "pose of the last this many seconds (0: in view now only)",
        },
    )
    covered_only: bool = field(
        default=False,
        metadata={
            "doc": "with the coverage rule, every candidate must be covered, the goal ahead or not (on in "
            "the omniant preset; off: with the goal ahead and in view MDVO chooses over every direction, "
            "as the thesis')",
        },
    )
    radar_face_motion: bool = field(
        default=False,
        metadata={
            "doc": "the RADAR alone: the heading hold turns the robot to face the velocity it commands, so "
            "its +-60 deg view lies along the way it goes (off: the heading is held, turned only to look)",
        },
    )
    memory_s: float = field(
        default=20.0,
        metadata={
            "min": 0.0,
            "max": 3600.0,
            "doc": "clusters that left every field of view stay obstacles (odometry frame) this long "
            "(0: forget them at once, the thesis' behaviour)",
        },
    )
    unreachable_after_s: float = field(
        default=3.0,
        metadata={
            "min": 0.0,
            "max": 3600.0,
            "doc": "a goal inside an obstacle's widened disk is given up (goal_unreachable, the robot stops "
            "as near as is safe) after this long moving without 2 cm of progress (0: never)",
        },
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if self.ttc_warning_s > 0.0 and self.ttc_min_s > self.ttc_warning_s:
            raise field_error(
                self,
                "ttc_min_s",
                f"{self.ttc_min_s!r} s is longer than ttc_warning_s = {self.ttc_warning_s!r} s",
            )
