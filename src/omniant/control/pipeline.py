"""One control cycle of the Omni-ANT, from sensor data and encoder counts to wheel speed commands.

``Controller.step`` is what the simulator's trial loop and the robot runtime both call, once per
control period: odometry from the encoder counts, then ``Controller.decide`` (also used alone by a
replay of a recording, which has the pose already): the waypoint direction, detection and clustering
of the active sensors (LIDAR, RADAR or their fusion), the minimal-deviation velocity obstacles, a
heading hold, and the nominal inverse kinematics. It knows nothing of where its data came from.

Over 400 lines because one cycle's parts meet here and nowhere else: perception of each sensor set
(fusion's surfaces the LIDAR sees through, the tracker's view), the map and plan, the movers, the
avoidance and the heading (the gaze, the look, facing the motion); each part's arithmetic lives in
its own module.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from omniant.avoidance.controller import AvoidanceController, Decision
from omniant.avoidance.params import AvoidanceParams
from omniant.avoidance.waypoints import WaypointFollower
from omniant.control.movers import (
    LONG_TURN_RAD,
    crowd_limited,
    gaze_bearings,
    gaze_offset,
    split_movers,
    turn_way,
)
from omniant.core.sensors import SENSOR_SETS, SensorFov, SensorSet
from omniant.core.types import Clusters, FloatArray, IntArray, LaserScan, RadarPointCloud
from omniant.navigation.params import NavigationParams
from omniant.navigation.planner import Guidance, Navigator
from omniant.perception.clustering import cluster_points
from omniant.perception.detection import clean_scan, detect_lidar
from omniant.perception.fusion import FusionParams, SeeThrough, fuse, lidar_sees_through
from omniant.perception.objects import lidar_objects
from omniant.perception.params import ClusteringParams, DetectionParams, RadarEvidenceParams
from omniant.perception.radar import (
    RadarClusteringParams,
    RadarDetectionParams,
    cluster_radar,
    detect_radar,
)
from omniant.perception.radar_evidence import RadarEvidence
from omniant.perception.tracking import NO_VIEW, Tracker, TrackerParams, Tracks
from omniant.robot.kinematics import inverse_kinematics
from omniant.robot.odometry import Odometry
from omniant.robot.params import RobotParams

__all__ = ["SENSOR_SETS", "ControlOutput", "ControlParams", "Controller", "SensorSet"]


@dataclass(frozen=True, slots=True)
class ControlParams:
    """Every parameter the controller uses (sections of a trial's resolved configuration)."""

    robot: RobotParams
    detection: DetectionParams
    clustering: ClusteringParams
    radar_detection: RadarDetectionParams
    radar_clustering: RadarClusteringParams
    fusion: FusionParams
    avoidance: AvoidanceParams
    heading_gain_per_s: float
    max_turn_rate_rad_s: float
    navigation: NavigationParams = field(default_factory=NavigationParams)
    radar_evidence: RadarEvidenceParams = field(default_factory=RadarEvidenceParams)
    tracker: TrackerParams = field(default_factory=TrackerParams)


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """What one cycle decided: wheel speed commands (3,) rad/s and why."""

    wheel_speeds: FloatArray
    twist: FloatArray
    decision: Decision
    pose_estimate: FloatArray
    preferred: FloatArray
    clusters: Clusters
    done: bool
    goal_unreachable: bool = False
    """The goal lies closer to an obstacle than the robot may stand and was given up: the robot
    stops as near as was safe (``Decision.goal_unreachable``; ``done`` stays False)."""
    guidance: Guidance | None = None
    """The navigator's intermediate goal and clearance (``navigation.planner: omniant``), else None."""
    tracks: Tracks | None = None
    """The tracker's tracks after this cycle's perception (odometry frame; ``navigation.planner:
    omniant``, which runs the tracker), else None. Published and recorded as ``/tracks``; the
    time-aware avoidance's movers (``avoidance.ttc_warning_s > 0``)."""
    grid: tuple[np.ndarray, FloatArray, float] | None = None
    """The navigator's local grid this cycle planned on, ``(values (n, n) int8, origin (2,), cell_m)``
    (``LocalGrid.values``; recorded and published as ``/map``), else None."""


class Controller:
    """The per-cycle controller for a sensor set, with its state (odometry, waypoints, avoidance).

    Build it with :func:`omniant.control.factory.build_controller`. ``lidar_mount`` /
    ``radar_mount``: robot-frame sensor poses ``(3,)``; ``fovs``: the active sensors' fields of view
    for the avoidance; ``period_s``: the control period (used to estimate the robot's own velocity
    from successive odometry poses for the RADAR's ego-motion removal). The waypoint follower is
    built from ``params.avoidance`` (tolerance, cruise and minimum speeds, slowdown distance).
    """

    def __init__(
        self,
        params: ControlParams,
        sensors: SensorSet | str,
        waypoints: FloatArray,
        start_pose: FloatArray,
        *,
        lidar_mount: FloatArray,
        radar_mount: FloatArray,
        fovs: Sequence[SensorFov],
        period_s: float,
        radar_half_fov_rad: float = math.radians(60.0),
    ) -> None:
        self.params = params
        self.sensors = SensorSet.parse(sensors)
        self.use_lidar = self.sensors.uses_lidar
        self.use_radar = self.sensors.uses_radar
        start = np.asarray(start_pose, dtype=np.float64)
        self.odometry = Odometry(params.robot, start)
        self.follower = WaypointFollower.from_params(
            np.asarray(waypoints, dtype=np.float64).reshape(-1, 2), params.avoidance
        )
        radar_alone = self.use_radar and not self.use_lidar
        self.avoidance = AvoidanceController(
            params.avoidance, params.robot.body_radius_m, fovs, period_s=period_s,
            covered_only=params.avoidance.covered_only,
        )  # fmt: skip
        self._face_motion = radar_alone and params.avoidance.radar_face_motion
        widest = max(fovs, key=lambda f: f.half_angle_rad, default=None)
        self._gaze = None if widest is None else (float(widest.yaw), float(widest.half_angle_rad))
        self.lidar_mount = np.asarray(lidar_mount, dtype=np.float64)
        self.radar_mount = np.asarray(radar_mount, dtype=np.float64)
        self.period_s = period_s
        self._theta_ref = float(start[2])
        self._new_goal = False
        self._prev = start.copy()
        nav = params.navigation
        self.navigator = (
            Navigator(nav, params.robot.body_radius_m, start, period_s) if nav.uses_map else None
        )
        self.tracker = Tracker(params.tracker) if nav.uses_map else None
        fp = params.fusion
        self.see_through = (
            SeeThrough(
                self.radar_mount, radar_half_fov_rad, fp.see_through_range_m,
                round(fp.see_through_keep_s / period_s), fp.match_distance_m, fp.see_through_misses,
                fp.see_through_confirm,
            )
            if fp.see_through and self.use_lidar and self.use_radar
            else None
        )  # fmt: skip
        """Fusion's surfaces the LIDAR sees through (``fusion.see_through``), kept while the RADAR
        does not look at them again; None without."""
        self._track_view = NO_VIEW
        """Where the tracker's clusters come from: the widest active sensor's field of view (the
        LIDAR's when it is active), out to the range the LIDAR's objects are made within."""
        if widest is not None and self.tracker is not None:
            reach = widest.range_m
            if self.use_lidar:
                reach = min(reach, self.tracker.params.object_range_m)
            self._track_view = replace(widest, range_m=reach)
        self.tracks: Tracks | None = None
        """The tracks after the newest :meth:`perceive` (None without a tracker)."""
        ev = params.radar_evidence
        self.evidence = (
            RadarEvidence(
                ev, self.radar_mount, radar_half_fov_rad, params.radar_detection.range_gate_m, period_s,
                params.radar_detection.virtual_antennas,
            )
            if ev.window_frames > 0 and self.use_radar and not self.use_lidar
            else None
        )  # fmt: skip
        """The multi-frame RADAR evidence (``radar_evidence.window_frames > 0``, the RADAR alone), else
        None. Fusion keeps the single-frame detections: the evidence is measured for the RADAR alone
        (docs/perception.md, "Multi-frame RADAR evidence")."""
        self._last_stamp: float | None = None
        self._cycles = 0
        self.speed_fraction = 1.0
        """The preferred speed is this fraction of the follower's (not below ``avoidance.min_speed_mps``),
        so the avoidance plans at it: the protective stops' ``degraded_speed_scale`` while a wheel's
        encoder is judged stopped (``control.stops``), set by the loop each cycle; 1: untouched."""

    @property
    def done(self) -> bool:
        """The last waypoint has been reached (by the odometry's estimate)."""
        return self.follower.done

    def set_waypoints(self, waypoints: FloatArray) -> None:
        """Replace the waypoints (world frame, ``(W, 2)``); the robot heads for the first (a goal
        given up as unreachable before is tried afresh). A turn to look at the old goal stops: from
        the next :meth:`plan` the heading hold holds the heading estimated there, until the avoidance
        asks to look again."""
        wps = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
        self.follower = WaypointFollower.from_params(wps, self.params.avoidance)
        self.avoidance.forget_goal()
        if self.navigator is not None:
            self.navigator.forget_goal()
        self._new_goal = True

    def ego_twist(self, est: FloatArray) -> FloatArray:
        """Robot-frame twist ``[vx, vy, omega]`` over the last period, from two odometry poses."""
        prev = self._prev
        dx, dy = float(est[0] - prev[0]), float(est[1] - prev[1])
        dtheta = (float(est[2] - prev[2]) + math.pi) % (2.0 * math.pi) - math.pi
        c, s = math.cos(float(est[2])), math.sin(float(est[2]))
        p = self.period_s
        return np.array([(c * dx + s * dy) / p, (-s * dx + c * dy) / p, dtheta / p])

    def perceive(self, scan: LaserScan | None, cloud: RadarPointCloud | None, est: FloatArray) -> Clusters:
        """Obstacle clusters in the robot frame from the active sensors' newest data."""
        if self.use_lidar and scan is not None:
            scan = clean_scan(scan, self.params.detection)  # body mask, isolated beams: for every reader
            points = detect_lidar(scan, self.lidar_mount, self.params.detection)
            clusters = cluster_points(points, self.params.clustering, ordered=True)
        else:
            clusters = Clusters()
        static = det = None
        if self.use_radar and cloud is not None:
            det = detect_radar(cloud, self.radar_mount, self.ego_twist(est), self.params.radar_detection)
            extent, evidence = None, det
            if self.evidence is not None:  # persistent returns over frames (radar_evidence)
                new = cloud.stamp != self._last_stamp
                self._last_stamp = cloud.stamp
                frame = self.evidence.update(est, det) if new else self.evidence.view(est)
                det, evidence, extent = frame.current, frame.detections, frame.extent
            if self.navigator is not None:
                static = det.points[~det.moving]
            if self.use_lidar:
                clusters = fuse(clusters, det, self.params.fusion).clusters
            else:
                clusters = cluster_radar(evidence, self.params.radar_clustering, extent)
        if self.see_through is not None:  # surfaces the LIDAR sees through: static disks of the RADAR's
            fp, fresh = self.params.fusion, None
            if det is not None and scan is not None:
                still = det.points[~det.moving]
                fresh = still[lidar_sees_through(still, scan, self.lidar_mount, fp)]
            glass = self.see_through.update(est, fresh)
            if len(glass):
                k = glass.shape[0]
                clusters = Clusters(
                    np.concatenate((clusters.centroid, glass)),
                    np.concatenate((clusters.radius, np.full(k, fp.unmatched_radius_m))),
                    np.concatenate((clusters.velocity, np.zeros((k, 2)))),
                    np.concatenate((clusters.has_velocity, np.zeros(k, dtype=np.bool_))),
                )
        if self.navigator is not None:
            self.navigator.observe(est, scan if self.use_lidar else None, self.lidar_mount, static)
        if self.tracker is not None:  # whole objects, a cycle's period apart (objects.py)
            t = self._cycles * self.period_s
            self._cycles += 1
            if self.use_lidar:
                tp = self.tracker.params
                objects = Clusters() if scan is None else lidar_objects(scan, self.lidar_mount, tp)
                view = NO_VIEW if scan is None else self._track_view
                self.tracks = self.tracker.update(t, est, objects, det, view=view)
            else:
                view = NO_VIEW if cloud is None else self._track_view
                self.tracks = self.tracker.update(t, est, clusters, det, source="radar", view=view)
        return clusters

    def step(
        self, counts: IntArray, scan: LaserScan | None = None, cloud: RadarPointCloud | None = None
    ) -> ControlOutput:
        """One cycle: cumulative encoder counts ``(3,)`` and the newest scan / RADAR frame in.

        The odometry update, then :meth:`decide` on its pose estimate."""
        est = np.asarray(self.odometry.update(counts), dtype=np.float64).copy()
        return self.decide(est, scan, cloud)

    def decide(
        self, est: FloatArray, scan: LaserScan | None = None, cloud: RadarPointCloud | None = None
    ) -> ControlOutput:
        """Everything a cycle does after the odometry, from a pose estimate ``(3,)`` ``[x, y, theta]``.

        :meth:`observe` (perception) then :meth:`plan` (waypoint direction, avoidance, heading hold,
        inverse kinematics). A replay of a recording calls it with the recorded odometry pose; the
        node graph runs the two halves in different nodes (``omniant.graph.nodes``)."""
        est = np.asarray(est, dtype=np.float64).copy()
        return self.plan(est, self.observe(est, scan, cloud))

    def observe(self, est: FloatArray, scan: LaserScan | None, cloud: RadarPointCloud | None) -> Clusters:
        """Perception for the cycle at pose estimate ``est``: :meth:`perceive`, then remember ``est``
        for the next cycle's ego-motion estimate. Call it once per cycle, with or without data. The
        data are taken at the precision their ROS messages carry (``LaserScan.as_carried``)."""
        est = np.asarray(est, dtype=np.float64).copy()
        scan = None if scan is None else scan.as_carried()
        cloud = None if cloud is None else cloud.as_carried()
        clusters = self.perceive(scan, cloud, est)
        self._prev = est
        return clusters

    def plan(self, est: FloatArray, clusters: Clusters, tracks: Tracks | None = None) -> ControlOutput:
        """The decision for the cycle at pose estimate ``est`` among robot-frame ``clusters``:
        waypoint direction (advances the follower), avoidance, heading hold, inverse kinematics.

        The avoidance gets the pose (its obstacle memory) and the active waypoint (``goal_unsafe`` /
        ``goal_unreachable``). When it answers ``"look"`` (the goal, or the only way that may be free,
        lies where no active sensor looks), the heading hold's reference turns to face that way
        (``Decision.look_rad``); the robot then holds that heading.

        With ``avoidance.ttc_warning_s > 0`` the confirmed moving ``tracks`` (default: this
        controller's own, from :meth:`perceive`; the node graph's planner passes those it received)
        are the avoidance's movers, and the clusters they cover leave its static obstacles
        (:func:`split_movers`)."""
        est = np.asarray(est, dtype=np.float64).copy()
        if self._new_goal:
            self._new_goal, self._theta_ref = False, float(est[2])
        preferred = self.follower.update(est)
        if self.speed_fraction != 1.0:
            preferred = self._slowed(preferred)
        follower = self.follower
        goal = None if follower.done else follower.waypoints[follower.active_index]
        guidance, margin, grid = None, None, None
        if self.navigator is not None:
            if goal is not None:
                guidance = self.navigator.guide(est, goal)
                preferred, margin = self._guided(est, preferred, guidance, clusters)
            g = self.navigator.grid
            grid = (g.values().copy(), g.origin.copy(), g.cell_m)
        can_turn = self.params.heading_gain_per_s > 0.0 and self.params.max_turn_rate_rad_s > 0.0
        movers, static = None, clusters
        tracks = self.tracks if tracks is None else tracks
        av = self.params.avoidance
        if tracks is not None and av.ttc_warning_s > 0.0:
            movers, static = split_movers(
                tracks, est, clusters, av.mover_speed_mps, av.closing_speed_mps, av.warning_zone_m
            )
            preferred = crowd_limited(preferred, movers, av.crowd_speed_mps, av.crowd_range_m)
        decision = self.avoidance.step(
            preferred, static, est, goal, may_look=can_turn, margin_m=margin, movers=movers
        )
        if decision.mode == "look":
            self._theta_ref = float(est[2]) + decision.look_rad
        else:
            if self._face_motion and decision.mode in ("clear", "avoid", "evade"):
                self._face(est, decision.velocity)  # the RADAR alone: its view along the way it goes
            if movers is not None and can_turn:
                self._gaze_at(est, preferred, decision.velocity, movers)
        heading_error = (float(est[2]) - self._theta_ref + math.pi) % (2.0 * math.pi) - math.pi
        long_turn = abs(heading_error) >= LONG_TURN_RAD  # the rest of the cycles: nothing to weigh
        if long_turn and movers is not None and can_turn and self._gaze is not None and av.gaze_range_m > 0.0:
            # a long turn: the way round that keeps in view the closing movers the tracker is sure of
            # (not the unsure ones: in static worlds those are mostly the shifting faces of boxes)
            sure = movers.has_velocity
            threats = gaze_bearings(
                Clusters(movers.centroid[sure], movers.radius[sure], movers.velocity[sure], sure[sure]),
                av.gaze_range_m,
            )
            way = turn_way(-heading_error, [b - self._gaze[0] for b in threats], self._gaze[1])
            if way != -heading_error:
                heading_error = -way
        limit = self.params.max_turn_rate_rad_s
        omega = min(max(-self.params.heading_gain_per_s * heading_error, -limit), limit)
        done = self.follower.done
        twist = np.zeros(3) if done else np.array([decision.velocity[0], decision.velocity[1], omega])
        return ControlOutput(
            wheel_speeds=inverse_kinematics(twist, self.params.robot),
            twist=twist,
            decision=decision,
            pose_estimate=est,
            preferred=np.asarray(preferred, dtype=np.float64),
            clusters=clusters,
            done=done,
            goal_unreachable=decision.goal_unreachable,
            guidance=guidance,
            tracks=self.tracks,
            grid=grid,
        )

    def _gaze_at(
        self, est: FloatArray, preferred: FloatArray, velocity: FloatArray, movers: Clusters
    ) -> None:
        """Turn the heading reference, as little as will do, so that the widest field of view keeps
        the way the robot goes (the preferred and the chosen velocity) and, nearest first, the movers
        closing on it within ``avoidance.gaze_range_m``, ``gaze_margin_deg`` inside its edge
        (:func:`omniant.control.movers.gaze_offset`)."""
        av = self.params.avoidance
        threats = gaze_bearings(movers, av.gaze_range_m)
        half = 0.0 if self._gaze is None else self._gaze[1] - math.radians(av.gaze_margin_deg)
        if not threats or half <= 0.0 or self._gaze is None:
            return
        ways = [math.atan2(float(v[1]), float(v[0])) for v in (preferred, velocity) if math.hypot(*v) > 1e-3]
        rel = float(est[2]) - self._theta_ref - self._gaze[0]
        self._theta_ref += gaze_offset([b + rel for b in ways + threats], len(ways), half)

    def _face(self, est: FloatArray, velocity: FloatArray) -> None:
        """The heading reference turned to face the commanded ``velocity`` (robot frame), when it is
        not zero (``avoidance.radar_face_motion``, the RADAR alone: its view along the way it goes)."""
        vx, vy = float(velocity[0]), float(velocity[1])
        if math.hypot(vx, vy) > 1e-3:
            self._theta_ref = float(est[2]) + math.atan2(vy, vx)

    def _slowed(self, preferred: FloatArray) -> FloatArray:
        """``preferred`` at ``speed_fraction`` of its speed, not below ``avoidance.min_speed_mps``."""
        norm = math.hypot(float(preferred[0]), float(preferred[1]))
        if norm == 0.0:
            return preferred
        speed = max(norm * self.speed_fraction, min(norm, self.params.avoidance.min_speed_mps))
        return np.asarray(preferred, dtype=np.float64) * (speed / norm)

    def _guided(
        self, est: FloatArray, preferred: FloatArray, guidance: Guidance, clusters: Clusters
    ) -> tuple[FloatArray, float | None]:
        """The preferred velocity turned towards the navigator's intermediate goal (at the speed the
        follower gave), and the safety margin for this cycle.

        The margin is the path's clearance ahead beyond the body, between ``navigation.min_margin_m``
        and ``avoidance.safety_margin_m`` (None: the full margin); below the full margin the speed is
        limited, linearly from ``navigation.narrow_speed_mps`` at the least margin to cruise at the
        full one. While a cluster with a measured velocity is near, movers keep the full margin."""
        nav, full = self.params.navigation, self.params.avoidance.safety_margin_m
        speed = math.hypot(float(preferred[0]), float(preferred[1]))
        margin = None
        if math.isfinite(guidance.clearance_m) and np.count_nonzero(clusters.has_velocity) == 0:
            spare = guidance.clearance_m - self.params.robot.body_radius_m
            m = round(min(full, max(nav.min_margin_m, spare)), 2)
            if m < full:
                margin = m
                lo = min(nav.min_margin_m, full)
                f = (m - lo) / (full - lo) if full > lo else 1.0
                cruise = self.params.avoidance.cruise_speed_mps
                limit = nav.narrow_speed_mps + f * (cruise - nav.narrow_speed_mps)
                speed = min(speed, max(limit, 0.0))
        target = guidance.target
        if target is not None and speed > 0.0:
            dx, dy = float(target[0] - est[0]), float(target[1] - est[1])
            c, s = math.cos(float(est[2])), math.sin(float(est[2]))
            rx, ry = c * dx + s * dy, -s * dx + c * dy
            d = math.hypot(rx, ry)
            if d > 0.0:
                return np.array((rx / d * speed, ry / d * speed)), margin
        norm = math.hypot(float(preferred[0]), float(preferred[1]))
        if norm > 0.0 and speed < norm:
            preferred = np.asarray(preferred, dtype=np.float64) * (speed / norm)
        return preferred, margin
