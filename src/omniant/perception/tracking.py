"""Multi-target tracking: obstacles with an id, a position, a full 2D velocity and its covariance.

The thesis' perception is memoryless: each cycle's clusters are new obstacles, a LIDAR cluster has no
velocity and the RADAR measures only the line-of-sight part of one. This tracker follows clusters over
time (docs/perception.md, "Tracking"):

- **Objects, not chunks**: the tracker follows whole objects (``omniant.perception.objects``), not
  the radius-bounded chunks the avoidance gets: those would cut a walker into several tracks, and
  chunks of a wall slide along it as the robot moves.
- **State** per track, in the **odometry frame** (the controller's world frame, so the robot's own
  motion is taken out by the pose estimate): ``x = [px, py, vx, vy]`` with covariance ``P``; a
  constant-velocity model driven by white acceleration of spectral density ``q = accel_sigma_mps2²``
  (discrete ``Q`` of the piecewise-constant-acceleration form, Bar-Shalom et al., *Estimation with
  Applications to Tracking and Navigation*, 2001, §6.3.2).
- **Prediction** to the cycle's time ``t`` (``dt`` since the last update).
- **Association**: cluster centroids (robot frame, turned into the odometry frame with the pose) are
  gated by the squared Mahalanobis distance of the innovation, ``d² = ν' S⁻¹ ν <= gate_chi2`` (9.21:
  the 99 % point of χ² with 2 degrees of freedom), and assigned one-to-one by least total ``d²``
  (``scipy.optimize.linear_sum_assignment``, the Hungarian method).
- **Position update**: the Kalman update with ``H = [I 0]``, ``R = σ² I`` (``lidar_sigma_m`` or
  ``radar_sigma_m``, whichever sensor made the clusters), in Joseph form.
- **RADAR radial velocities** (where fusion is active, or RADAR-only): each detection's
  ego-compensated radial velocity ``v_r`` along its line of sight ``u`` (world axes) is the scalar
  measurement ``v_r = u · v`` (``H = [0 0 ux uy]``, ``R = radial_sigma_mps²``). A detection in a
  track's position gate is first unwrapped (the Doppler of a fast relative motion aliases into
  ``±radar_unambiguous_mps``) to the value nearest the track's prediction, used only once that
  prediction is sure enough to tell (3σ of its radial speed below ``radar_unambiguous_mps``), and
  kept if its innovation passes ``radial_gate_chi2``; the kept detections of a track are averaged into one
  measurement per cycle.
- **Track management**: an unassigned cluster starts a *tentative* track at its position with zero
  velocity and a velocity spread ``init_speed_sigma_mps``; it is *confirmed* after ``confirm_hits``
  hits within its first ``confirm_window`` updates, and dropped as soon as that can no longer happen
  (M of N: a ghost or a clutter point that does not persist never becomes a track). A confirmed
  track is dropped after ``max_misses`` updates in a row without a cluster while its predicted
  centre lies in the sensor's **view** (``update(view=...)``: the field of view, out to the range
  objects are made within), or after ``max_coast_misses`` in a row wherever it lies: a walker that
  steps out of the 240° of the LIDAR, behind the robot, is coasted at its velocity for up to 0.8 s,
  not forgotten after 0.5 s (no cluster where the sensor cannot look is no evidence of absence;
  the probability of detecting it there is zero).
- A confirmed track is **moving** when its speed is both above ``moving_speed_mps`` and significant,
  ``v' P_v⁻¹ v > gate_chi2``; else it is reported as static (velocity zero for the avoidance). This is
  decided on each update with a cluster; without one a track keeps the last decision (a coasting
  walker's velocity spread grows with every prediction, and judged on it, it turned static the cycle
  after it left the view; docs/avoidance.md, "Crowds").

Every random choice is the caller's (the tracker draws nothing); the same inputs give the same tracks.

Over 400 lines because the parameters carry their sources and measurements (a tracker's noise,
gates and track management are assumptions that must say what they rest on), and the update's
arithmetic, in ``tracking_kernels``, is held to a numpy twin through this one entry point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import ModuleType
from typing import Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from omniant.core.config import check_fields, check_order
from omniant.core.sensors import SensorFov, in_view
from omniant.core.types import BoolArray, Clusters, FloatArray, IntArray
from omniant.perception.radar import RadarDetections

__all__ = ["NO_VIEW", "Tracker", "TrackerParams", "Tracks"]

Source = Literal["lidar", "radar"]

_INFEASIBLE = 1e12
_NO_1D, _NO_2D = np.zeros(0), np.zeros((0, 2))  # the kernels' arrays a cycle does not need
_NO_INT = np.zeros(0, dtype=np.int64)


@dataclass(frozen=True, slots=True)
class TrackerParams:
    """Noise, gating and management of the tracker (module docstring).

    - ``accel_sigma_mps2 = 0.5``: **assumption**. A walker at a steady pace changes velocity by a few
      tenths of a m/s each second, and starts from rest to 1.4 m/s in 1-2 s (about 1 m/s²); the
      course's pushed bins far less. Larger follows manoeuvres sooner, smaller smooths more: with the
      LIDAR's noise, 0.5 gives a steady-state velocity error of about 0.04 m/s on a straight walker
      (1.0: 0.08 m/s; tests/perception/test_tracking.py).
    - ``lidar_sigma_m = 0.05``: the URG-04LX's ±30 mm (datasheet, 60-1000 mm) taken as 2σ, plus the
      wander of a cluster's centroid over the part of an object in view (a few cm). **Assumption.**
    - ``radar_sigma_m = 0.15``: one AWR1642 azimuth bin (±0.12 m at 1 m, docs/perception.md) and
      RADAR clusters' spread. **Assumption.**
    - ``radial_sigma_mps = 0.07``: a Doppler bin of the mmWave demo (0.13 m/s, docs/perception.md)
      quantises to ``0.13 / √12 = 0.04`` m/s, plus the ego-velocity error of the compensation.
      **Assumption.**
    - ``gate_chi2 = 9.21``: 99 % of χ²(2); ``radial_gate_chi2 = 6.63``: 99 % of χ²(1), for a
      radial velocity's innovation.
    - ``radar_unambiguous_mps = 0.970``: the AWR1642 profile's unambiguous radial speed, ``N_loops ·
      v_res / 2`` = 16 · 0.1213 / 2 (``omniant.sim.radar.RadarParams``). A faster relative speed
      wraps round (a walker closing at 1 m/s reads -0.94 m/s as +1.0); the tracker unwraps each
      measurement to the interval nearest its prediction. 0: no unwrapping. Keep it in step with
      the RADAR's chirp configuration.
    - ``init_speed_sigma_mps = 0.6``: a new track's velocity spread per axis. It sets the second
      hit's gate: ``sqrt(2 σ² + (0.1 s · 0.6)²) · 3.03 ≈ 0.28`` m at 10 Hz, so a 2 m/s runner (0.2 m a
      scan) still lands in it, while a wider prior (1.0) lets 2.5 times more chance coincidences of
      clutter confirm.
    - ``confirm_hits = 3`` of ``confirm_window = 4`` updates (0.3 of 0.4 s at 10 Hz); ``max_misses =
      5`` (0.5 s: a walker hidden for longer is a new track).
    - ``max_coast_misses = 8``: **assumption**, a track out of the sensor's view is kept 0.8 s at
      10 Hz. Walkers that overtook the robot from behind at 0.3-0.5 m/s while it drove at 0.2-0.3
      m/s left the LIDAR's 240° 1-2 s before they touched it (crowd scenes 8 and 22 at 0.3-0.5
      m/s), and at 5 they were forgotten. On the crowd scenes (36 × 6 at 0.3-0.5 m/s, 36 × 3 at
      1.2-1.4 m/s; docs/avoidance.md, "Crowds"), 5 (no coasting) reached the goal in 198/216 and
      88/108 runs; 8 in 200/216 and 88/108, with no collision ``towards`` a walker at 1.2-1.4 m/s;
      20 in 201/216 and 82/108 (25 collisions, 2 towards: a walker at 1.3 m/s coasted 2 s is a
      phantom 2.6 m on). At most ``max_misses``: no coasting.
    - ``moving_speed_mps = 0.05``: below this a track is static (the course's slowest mover is
      0.06 m/s).
    - ``moving_hold_chi2 = 9.21`` (``gate_chi2``: no hysteresis). Walkers jammed round the robot
      slow, their velocity's significance falls and their tracks turn static; a lower hold keeps
      them moving. Measured (docs/avoidance.md, "Crowds", ``--set tracker.moving_hold_chi2``): at
      1.0 the tuned crowd scenes gave 206/216 (replays) and 212/216 (reactive walkers) against
      205 and 209, the cluttered worlds 107/108 against 106, but the held-out crowd scenes 36-107
      185/216 with 11 collisions ``towards`` a walker against 192 and 6; at 4.61 (90 % of χ²(2))
      the cluttered worlds 108/108, the replays 202/216 (3 ``towards``), reactive 211/216. Not
      kept.
    - ``max_object_radius_m = 0.4``: **assumption**. A person seen by a LIDAR at leg or hip height is
      0.2-0.3 m across per leg and 0.5 m across the hips; the course's bins and boxes are 0.24-0.45 m
      across. A group more than 0.8 m across is structure.
    - ``object_range_m = 3.5``: objects from returns within this range of the LIDAR. The URG-04LX
      guarantees 4 m (datasheet); near that, dark surfaces drop out and a target flickers.
    - ``jump_m = 0.10`` (the clustering's link distance), ``jump_per_m = 0.05``: consecutive returns
      of one surface facing the sensor are ``r · 0.35°`` apart; the URG's noise is ±3 % of range
      beyond 1 m (datasheet, taken as 2σ), so two returns of one surface differ in range by up to
      about 3σ·√2 ≈ 3.2 % of ``r``; 5 % per metre keeps a walker at 3 m (threshold 0.25 m) in one
      segment.
    - ``max_tracks = 256``: beyond, the new clusters of a cycle are not tracked (a scan of the URG
      gives at most a few dozen clusters).
    - ``error_skip_beams = 3``: beside a segment, up to this many error beams (``nan``) are looked
      past to the first beam with a reading, which decides whether the segment stands in front. Real
      URG-04LX scans hold their error beams at depth edges, just beside an object (docs/sensors.md,
      "The measured model"), and the isolated-beam rule (``detection.clean_scan``) makes the mixed
      pixels there errors too (chains of 1-2 beams): counting the error as near lost every walker
      (no moving track on the walkers probe of tests/trials/test_every_setting.py). Longer runs of
      errors still count as near (they may hide a foreground); 0: every error counts as near.
    - ``split_prominence_m = 0.10``: **assumption**. Walkers side by side (ORCA keeps them in touch,
      a pair in step) make one segment wider than ``max_object_radius_m``, so neither became a
      track and the robot drove at them as at static structure: 11 of 21 collisions on the crowd
      scenes at 0.3-0.5 m/s (docs/avoidance.md, "Crowds"). Where two bodies of radius ``a`` touch
      across the line of sight the range peaks about ``a`` above their fronts (0.25 m for walkers,
      0.12 m for the courses' bins, at any distance); along a wall in the measured LIDAR model the
      ranges spread by 2-3 cm with single beams 5-6 cm short (mixed pixels), and 0.05 m cut such a
      wall at a noise peak (``tests/perception/test_objects_parting.py``).
    """

    accel_sigma_mps2: float = field(
        default=0.5, metadata={"min": 1e-6, "max": 100.0, "doc": "white-acceleration sigma (m/s^2)"}
    )
    lidar_sigma_m: float = field(
        default=0.05, metadata={"min": 1e-4, "max": 10.0, "doc": "LIDAR cluster centroid sigma (m)"}
    )
    radar_sigma_m: float = field(
        default=0.15, metadata={"min": 1e-4, "max": 10.0, "doc": "RADAR cluster centroid sigma (m)"}
    )
    radial_sigma_mps: float = field(
        default=0.07, metadata={"min": 1e-4, "max": 10.0, "doc": "RADAR radial velocity sigma (m/s)"}
    )
    gate_chi2: float = field(
        default=9.21, metadata={"min": 0.1, "max": 1e4, "doc": "gate on the squared Mahalanobis distance"}
    )
    radial_gate_chi2: float = field(
        default=6.63, metadata={"min": 0.1, "max": 1e4, "doc": "gate on a radial velocity's innovation"}
    )
    radar_unambiguous_mps: float = field(
        default=0.970,
        metadata={"min": 0.0, "max": 100.0, "doc": "unambiguous radial speed of the RADAR (m/s; 0: none)"},
    )
    init_speed_sigma_mps: float = field(
        default=0.6, metadata={"min": 1e-3, "max": 100.0, "doc": "a new track's velocity sigma per axis"}
    )
    confirm_hits: int = field(
        default=3, metadata={"min": 1, "max": 100, "doc": "hits that confirm a tentative track (M)"}
    )
    confirm_window: int = field(
        default=4, metadata={"min": 1, "max": 100, "doc": "updates in which the M hits must come (N)"}
    )
    max_misses: int = field(
        default=5,
        metadata={"min": 1, "max": 1000, "doc": "updates in a row without a hit, in view, that end a track"},
    )
    max_coast_misses: int = field(
        default=8,
        metadata={"min": 1, "max": 100_000, "doc": "updates in a row without a hit that end a track anyway"},
    )
    moving_speed_mps: float = field(
        default=0.05, metadata={"min": 0.0, "max": 10.0, "doc": "a track below this speed is static"}
    )
    max_object_radius_m: float = field(
        default=0.4, metadata={"min": 0.0, "max": 100.0, "doc": "larger point groups are not tracked (m)"}
    )
    object_range_m: float = field(
        default=3.5, metadata={"min": 0.0, "max": 100.0, "doc": "objects from LIDAR returns within (m)"}
    )
    jump_m: float = field(
        default=0.10, metadata={"min": 0.0, "max": 10.0, "doc": "segment break: fixed part (m)"}
    )
    jump_per_m: float = field(
        default=0.05, metadata={"min": 0.0, "max": 10.0, "doc": "segment break: part per metre of range"}
    )
    max_tracks: int = field(default=256, metadata={"min": 1, "max": 100_000, "doc": "tracks kept at most"})
    error_skip_beams: int = field(
        default=3, metadata={"min": 0, "max": 100, "doc": "error beams looked past beside a segment"}
    )
    split_prominence_m: float = field(
        default=0.10,
        metadata={
            "min": 0.0,
            "max": 10.0,
            "doc": "a segment too large for an object parts where its range peaks this far above both "
            "sides (walkers side by side; 0: never)",
        },
    )

    moving_hold_chi2: float = field(
        default=9.21,
        metadata={
            "min": 0.0,
            "max": 1e4,
            "doc": "a moving track stays moving while its velocity's significance is above this "
            "(hysteresis; at most gate_chi2, which turns a track moving; equal: none)",
        },
    )

    def __post_init__(self) -> None:
        check_fields(self)
        check_order(self, "confirm_hits", "confirm_window")
        check_order(self, "max_misses", "max_coast_misses")
        check_order(self, "moving_hold_chi2", "gate_chi2", strict=False)


@dataclass(frozen=True, slots=True)
class Tracks:
    """The tracks after an update, in the odometry frame; ``K`` rows each.

    ``id`` (K,) unique and never reused; ``position`` / ``velocity`` (K, 2); ``covariance`` (K, 4, 4)
    of ``[px, py, vx, vy]``; ``radius`` (K,) of the newest cluster; ``confirmed`` / ``moving`` (K,);
    ``hits`` (K,) updates with a cluster; ``misses`` (K,) updates in a row without one; ``age`` (K,)
    updates since birth (1 at birth). ``moving`` is decided on an update with a cluster and kept
    through updates without one.
    """

    id: IntArray
    position: FloatArray
    velocity: FloatArray
    covariance: FloatArray
    radius: FloatArray
    confirmed: BoolArray
    moving: BoolArray
    hits: IntArray
    misses: IntArray
    age: IntArray

    def __len__(self) -> int:
        return int(self.id.shape[0])

    def clusters(self, pose: FloatArray, *, confirmed_only: bool = True) -> Clusters:
        """The tracks as robot-frame ``Clusters`` at ``pose`` ``[x, y, theta]`` (odometry frame):
        centroid and radius; velocity in robot axes, zero for a static track; ``has_velocity`` True
        for every track (a static track's zero is an estimate, not an assumption)."""
        keep = self.confirmed if confirmed_only else np.ones(len(self), dtype=np.bool_)
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        c, s = math.cos(th), math.sin(th)
        d = self.position[keep] - np.array([x, y])
        cen = np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))
        v = np.where(self.moving[keep, None], self.velocity[keep], 0.0)
        vel = np.column_stack((c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]))
        n = cen.shape[0]
        return Clusters(cen, self.radius[keep].copy(), vel, np.ones(n, dtype=np.bool_))


class Tracker:
    """The tracker of the module docstring. ``update`` once per cycle, with or without clusters.

    The arithmetic runs in compiled kernels (``tracking_kernels``, loaded on first use), each float
    the one the tracker's earlier numpy code gave (``tests/perception/reference_tracking.py``)."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self._next_id = 0
        self._work = np.empty((12, 4, 4))  # the kernels' scratch matrices
        self._counts = np.zeros(2, dtype=np.int64)  # back's counts: clusters used, tracks kept
        self.reset()

    def reset(self) -> None:
        """Forget every track (ids keep counting up)."""
        self._x = np.zeros((0, 4))
        self._p = np.zeros((0, 4, 4))
        self._id = np.zeros(0, dtype=np.int64)
        self._radius = np.zeros(0)
        self._confirmed = np.zeros(0, dtype=np.bool_)
        self._hits = np.zeros(0, dtype=np.int64)
        self._misses = np.zeros(0, dtype=np.int64)
        self._age = np.zeros(0, dtype=np.int64)
        self._moving = np.zeros(0, dtype=np.bool_)
        self._t: float | None = None

    def update(
        self,
        t_s: float,
        pose: FloatArray,
        clusters: Clusters,
        detections: RadarDetections | None = None,
        *,
        source: Source = "lidar",
        view: SensorFov | None = None,
    ) -> Tracks:
        """One cycle at time ``t_s`` (seconds, increasing) and odometry pose ``[x, y, theta]``.

        ``clusters`` (robot frame) are position measurements from ``source``; ``detections`` (robot
        frame, ``omniant.perception.radar.detect_radar``), if given, add their radial velocities to
        the tracks whose gate they fall in. ``view``: where the clusters came from (``core.sensors.in_view``;
        ``NO_VIEW`` when the sensor gave nothing this cycle); a track predicted outside it is
        coasted up to ``max_coast_misses``; None: every track is in view. Returns every track after
        the update. A singular innovation covariance raises ``numpy.linalg.LinAlgError``."""
        p = self.params
        if self._t is not None and t_s < self._t:
            raise ValueError(f"tracker time went back: {t_s} s after {self._t} s")
        step = 0.0 if self._t is None else t_s - self._t
        qa = qb = qc = 0.0
        if step > 0.0:
            q = p.accel_sigma_mps2**2
            qa, qb, qc = step**4 / 4.0 * q, step**3 / 2.0 * q, step**2 * q
        self._t = t_s
        th = float(pose[2])
        c, sn, ox, oy = math.cos(th), math.sin(th), float(pose[0]), float(pose[1])
        sigma = p.lidar_sigma_m if source == "lidar" else p.radar_sigma_m
        var = float(sigma * sigma)  # (floats throughout: one compiled specialization)
        cen = np.ascontiguousarray(clusters.centroid, dtype=np.float64)
        radius = np.ascontiguousarray(clusters.radius, dtype=np.float64)
        n_tracks, n_z = self._x.shape[0], cen.shape[0]
        z, cost = np.empty((n_z, 2)), np.empty((n_tracks, n_z))
        kern = _kernels()
        ok = kern.front(
            self._x, self._p, cen, z, cost, self._work, float(step), float(qa), float(qb), float(qc), c, sn,
            ox, oy, var, float(p.gate_chi2), _INFEASIBLE,
        )  # fmt: skip
        _check(ok)
        seen = np.ones(n_tracks, dtype=np.bool_) if view is None else in_view(self._x[:, :2], pose, view)
        ti, zi = linear_sum_assignment(cost) if n_tracks and n_z else (_NO_INT, _NO_INT)
        points, los, rv, pts, d2, acc, tgt = _NO_2D, _NO_2D, _NO_1D, _NO_2D, _NO_2D, _NO_2D, _NO_INT
        if detections is not None and len(detections) and n_tracks:
            d, n_d, f64 = detections, len(detections), np.float64
            points, los = np.ascontiguousarray(d.points, dtype=f64), np.ascontiguousarray(d.los, dtype=f64)
            rv, pts = np.ascontiguousarray(d.radial_velocity, dtype=f64), np.empty((n_d, 2))
            d2, acc, tgt = np.empty((n_tracks, n_d)), np.empty((n_tracks, 4)), np.empty(n_d, dtype=np.int64)
        hit, used = np.zeros(n_tracks, dtype=np.bool_), np.zeros(n_z, dtype=np.bool_)
        keep, moving = np.empty(n_tracks, dtype=np.bool_), self._moving.copy()
        ok = kern.back(
            self._x, self._p, self._radius, self._confirmed, self._hits, self._misses, self._age, self._work,
            self._counts, ti, zi, cost, z, radius, hit, used, keep, moving, seen, points, los, rv, pts, d2,
            acc, tgt, c, sn, ox, oy, var, float(p.radar_sigma_m**2), float(p.gate_chi2), _INFEASIBLE,
            float(p.radar_unambiguous_mps), float(p.radial_sigma_mps**2), float(p.radial_gate_chi2),
            float(p.moving_speed_mps), float(p.moving_hold_chi2), p.confirm_hits, p.confirm_window,
            p.max_misses, p.max_coast_misses, p.max_tracks,
        )  # fmt: skip
        _check(ok)
        n_used, kept = int(self._counts[0]), int(self._counts[1])
        self._moving = moving
        if kept < n_tracks:
            self._x, self._p, self._id = self._x[keep], self._p[keep], self._id[keep]
            self._radius, self._confirmed = self._radius[keep], self._confirmed[keep]
            self._hits, self._misses, self._age = self._hits[keep], self._misses[keep], self._age[keep]
            self._moving = moving[keep]
        if n_used < n_z:
            self._birth(z[~used], radius[~used], sigma)
        return self.tracks()

    def _birth(self, z: FloatArray, radius: FloatArray, sigma: float) -> None:
        room = self.params.max_tracks - self._x.shape[0]
        z, radius = z[: max(room, 0)], radius[: max(room, 0)]
        m = z.shape[0]
        if m == 0:
            return
        x = np.zeros((m, 4))
        x[:, :2] = z
        pv = self.params.init_speed_sigma_mps**2
        p = np.zeros((m, 4, 4))
        p[:, 0, 0] = p[:, 1, 1] = sigma * sigma
        p[:, 2, 2] = p[:, 3, 3] = pv
        self._x = np.concatenate((self._x, x))
        self._p = np.concatenate((self._p, p))
        self._id = np.concatenate((self._id, np.arange(self._next_id, self._next_id + m, dtype=np.int64)))
        self._next_id += m
        self._radius = np.concatenate((self._radius, radius))
        self._confirmed = np.concatenate((self._confirmed, np.full(m, self.params.confirm_hits <= 1)))
        one = np.ones(m, dtype=np.int64)
        self._hits = np.concatenate((self._hits, one))
        self._misses = np.concatenate((self._misses, np.zeros(m, dtype=np.int64)))
        self._age = np.concatenate((self._age, one))
        self._moving = np.concatenate((self._moving, np.zeros(m, dtype=np.bool_)))  # at rest

    def tracks(self) -> Tracks:
        """The current tracks (copies)."""
        return Tracks(
            id=self._id.copy(),
            position=self._x[:, :2].copy(),
            velocity=self._x[:, 2:].copy(),
            covariance=self._p.copy(),
            radius=self._radius.copy(),
            confirmed=self._confirmed.copy(),
            moving=self._moving.copy(),
            hits=self._hits.copy(),
            misses=self._misses.copy(),
            age=self._age.copy(),
        )


NO_VIEW = SensorFov(0.0, 0.0, 0.0, 0.0, 0.0)
"""The view of a cycle in which the sensor gave nothing: no track is in it."""


_KERNELS: list[ModuleType] = []


def _kernels() -> ModuleType:
    """``tracking_kernels``, imported on first use (numba compiles or loads its cache then)."""
    if not _KERNELS:
        from omniant.perception import tracking_kernels

        _KERNELS.append(tracking_kernels)
    return _KERNELS[0]



def _check(ok: bool) -> None:
    if not ok:
        raise np.linalg.LinAlgError("Singular matrix")
