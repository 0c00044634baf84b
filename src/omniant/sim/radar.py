"""Simulated TI AWR1642BOOST running the mmWave SDK out-of-box demo: a sparse point cloud per frame.

Defaults come from one typical demo configuration, ``ibaiGorordo_1642config_sdk2.1.cfg`` (TI mmWave
Demo Visualizer 2.1 output, ``/work/shared/data/radar``; "CFG" below, cited by line), and the
chirp-parameter relations of TI's app note SWRA553 ("Programming Chirp Parameters in TI Radar
Devices"). With ``c`` the speed of light, slope ``S``, ``N_s`` ADC samples at rate ``f_s``, chirp
cycle ``T_c = idle + ramp_end``, ``N_tx`` transmitters in TDM-MIMO and ``N_l`` loops per frame:

- bandwidth ``B = S N_s / f_s`` (3.2 GHz); range resolution ``c / (2 B)`` (0.0468 m; CFG line 8: 0.047);
- IF-limited range ``c f_s / (2 S)`` (3.00 m) times ``max_range_fraction`` 0.8 (2.40 m; CFG line 9:
  2.41, which is 0.8 x 64 bins x the rounded 0.047 m);
- wavelength ``lambda = c / f_c``, ``f_c`` the centre of the sampled sweep (79.3 GHz, **assumption**);
- ``v_max = lambda / (4 N_tx T_c)`` (0.970 m/s; CFG line 10: 1) and ``v_res = lambda / (2 N_l N_tx
  T_c) = 2 v_max / N_l`` (0.121 m/s; CFG line 11: 0.13; the Visualizer takes lambda at 77 GHz and
  rounds). The demo's Doppler FFT has ``N_l`` bins ``k in [-N_l/2, N_l/2)``; a speed is reported as
  ``k v_res`` after folding, ``k = ((round(v / v_res) + N_l/2) mod N_l) - N_l/2``. The real SDK 3.4
  capture in ``/work/shared/data/radar`` reports -0.974 m/s = bin -8 of such a profile.
- 2 TX x 4 RX (CFG line 22 ``channelCfg 15 3 0``) make 8 virtual antennas: angular resolution
  ``2 / 8`` in ``u = sin(azimuth)`` (14.3 deg at boresight; CFG line 7: 15 deg). The demo's 64-point
  angle FFT (``MMW_NUM_ANGLE_BINS 64`` in the TI demo source) puts ``u`` on a grid of 1/32; the real
  capture's points lie on that grid, with ``z = 0`` always (the array is azimuth-only).

Model of one frame (:meth:`RadarModel.frame`); the deterministic part is :meth:`RadarModel.reflectors`:

1. **Visible surface**: a fan of rays every ``ray_step_deg`` over the +-60 deg field of view
   (:class:`~omniant.core.raycast.RayFan`); each hit is a surface point with its primitive and owner.
2. **Resolution cells**: hits share a cell when they share the range bin, the ``u`` bin (width
   ``2 / N_virt``) and the Doppler bin; each cell is one candidate at its middle ray's hit point.
3. **Doppler**: ``(v_t - v_s) . u_los`` (TI's sign, positive receding), ``v_s = v + omega x r`` the
   sensor's world velocity, ``r`` the mount offset in world axes.
4. **SNR** (radar equation, ``RCS / R^4`` scaled to a reference, RCS ~ size): ``snr_ref_db + 10
   rcs_size_exponent log10(size / snr_ref_size_m) - 40 log10(R / snr_ref_range_m) - fov_edge_loss_db
   (az / half_fov)^2``; size is the primitive's (segment length or circle diameter) capped at
   ``max_reflector_size_m``; a cell loses ``10 incidence_exponent log10(cos i)`` at the incidence ``i``
   of its ray on the surface (segment normal, or a circle's radius through the hit): a surface sends
   little back away from its normal, so a circle's return sits at its front.
5. **Ghosts** (multipath): every obstacle cell mirrored about every segment at least
   ``ghost_min_segment_m`` long, when the specular path is plausible (:func:`specular_mirrors`),
   seen with probability ``ghost_reflectivity x P_d`` at the mirrored range, with the mirrored velocity.
6. **Penetration**: behind each ray's first obstacle (not a wall), the next surface, detected with
   probability ``penetration_prob_thin`` (chord through the occluder below ``penetration_thickness_m``)
   or ``penetration_prob_thick``, times ``P_d``.
7. **CFAR and detection** (:meth:`RadarModel.noise_rise_db`): the CFAR's noise estimate is the floor
   plus the near-range leakage (zero-Doppler cells only) plus the mean power of the training cells (CA,
   or CASO with ``cfar_smallest_of``) in range; the measured SNR is the mean SNR minus that rise plus a
   logistic draw of scale ``snr_spread_db``; a candidate is detected when it reaches the threshold, so
   ``P_d = logistic((snr - rise - thr) / spread)``. Clutter: Poisson(``clutter_rate_per_frame``) false
   alarms uniform in azimuth and range, with the static world's Doppler plus noise. With probability
   ``multipath_doppler_prob`` a candidate carries the range rate of a path in another direction
   (uniform over the circle; zero for a sensor at rest, as every static path's is).
8. **Measurement**: range noise ``range_noise_fraction x range_res``, then the range bin (the demo
   reports ``rangeIdx x range_res``); ``u`` noise of :meth:`RadarModel.angle_sigma` (the Cramer-Rao
   bound at the point's SNR, with a floor) then the angle-FFT grid; Doppler noise, quantisation and
   folding; points outside the field of view or range dropped.
9. **Range-Doppler cells** (:meth:`RadarModel._demo_cells`): the demo reports one point per detected
   range-Doppler cell (the strongest candidate), a second one at another angle (``multi_obj_beamforming``)
   with the cell's SNR, and with ``peak_grouping`` only cells no neighbour outshines; the
   ``max_points`` highest-SNR points kept, listed by range.

Random draws per frame, in order: 5 arrays of one value per candidate (logistic, uniform, normal,
uniform, uniform), one normal per candidate, a Poisson count and 5 per clutter point, one normal per
detected point, then z noise when enabled. The count depends on the scene, so
a trial should give the RADAR its own generator if other streams must not depend on what it saw.

Over 400 lines because it is one model: the parameters (each default cited by its CFG line or by the
calibration, docs/sensors.md), the Doppler and mirror helpers and :class:`RadarModel` carry out the
nine steps above, and this docstring, which derives them, is itself 60 lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from omniant.core.config import check_fields
from omniant.core.errors import ConfigError
from omniant.core.raycast import RayFan
from omniant.core.types import BoolArray, FloatArray, IntArray, RadarPointCloud, Scene

FRAME_ID = "radar"
C_MPS = 299_792_458.0
REAL, GHOST, PENETRATION, CLUTTER = 0, 1, 2, 3
"""Candidate kinds (``Reflectors.kind``)."""


def _f(default: float, lo: float | None, hi: float | None, doc: str) -> float:
    meta: dict[str, object] = {"doc": doc}
    if lo is not None:
        meta["min"] = lo
    if hi is not None:
        meta["max"] = hi
    return field(default=default, metadata=meta)


@dataclass(frozen=True, slots=True)
class RadarParams:
    """AWR1642BOOST out-of-box demo; "CFG n" = line n of ``ibaiGorordo_1642config_sdk2.1.cfg``;
    "calibrated" = set so the model's statistics match the real capture's or the issue's held-out
    dataset's (``sim.radar_stats``, docs/sensors.md "Calibration against the real capture")."""

    start_freq_ghz: float = _f(77.0, 76.0, 81.0, "profileCfg startFreq, CFG 25")
    idle_time_us: float = _f(447.0, 0.0, 5000.0, "profileCfg idleTime, CFG 25")
    adc_start_time_us: float = _f(7.0, 0.0, 1000.0, "profileCfg adcStartTime, CFG 25")
    ramp_end_time_us: float = _f(40.0, 1.0, 5000.0, "profileCfg rampEndTime, CFG 25")
    freq_slope_mhz_per_us: float = _f(100.0, 1.0, 250.0, "profileCfg freqSlopeConst, CFG 25")
    num_adc_samples: int = field(default=64, metadata={"min": 8, "max": 1024, "doc": "profileCfg, CFG 25"})
    sample_rate_ksps: float = _f(2000.0, 100.0, 20000.0, "profileCfg digOutSampleRate, CFG 25")
    num_tx: int = field(default=2, metadata={"min": 1, "max": 3, "doc": "channelCfg tx mask 3, CFG 22"})
    num_rx: int = field(default=4, metadata={"min": 1, "max": 4, "doc": "channelCfg rx mask 15, CFG 22"})
    num_loops: int = field(default=16, metadata={"min": 2, "max": 255, "doc": "frameCfg numLoops, CFG 28"})
    frame_period_ms: float = _f(100.0, 1.0, 1000.0, "10 Hz, the loop rate (CFG 28 has 50 ms): assumption")
    max_range_fraction: float = _f(0.8, 0.1, 1.0, "usable share of the IF band (CFG 9: 2.41 m)")
    usable_range_m: float = _f(4.0, 0.05, 100.0, "cap on the range (assumption: the LIDAR's 4 m)")
    range_min_m: float = _f(0.1, 0.0, 10.0, "near-field blind zone (assumption)")
    half_fov_deg: float = _f(60.0, 1.0, 90.0, "azimuth field of view +-60 deg (AWR1642BOOST user guide)")
    angle_fft_size: int = field(
        default=64, metadata={"min": 0, "max": 1024, "doc": "MMW_NUM_ANGLE_BINS (TI demo); 0: no grid"}
    )
    ray_step_deg: float = _f(0.5, 0.01, 5.0, "surface sampling step of the ray fan (model choice)")
    range_noise_fraction: float = _f(0.03, 0.0, 10.0, "range sigma / range resolution (capture at rest)")
    angle_noise_fraction: float = _f(
        0.0, 0.0, 10.0, "sin(az) sigma floor / (2 / N_virt), added to the CRB term (calibrated, see docs)"
    )
    angle_crb_factor: float = _f(
        1.0, 0.0, 10.0, "sin(az) sigma / Cramer-Rao bound of the N_virt array at the point's SNR; 0: off"
    )
    multipath_doppler_prob: float = _f(
        0.08, 0.0, 1.0, "chance a point carries the range rate of another path (multipath; calibrated)"
    )
    cfar_window_bins: int = field(
        default=8,
        metadata={"min": 0, "max": 64, "doc": "CFAR training cells each side in range, CFG 31; 0: off"},
    )
    cfar_guard_bins: int = field(default=4, metadata={"min": 0, "max": 64, "doc": "CFAR guard cells, CFG 31"})
    cfar_smallest_of: bool = field(
        default=False, metadata={"doc": "CASO: the smaller side's mean (SDK 3 averageMode 2); CFG 31: CA"}
    )
    leakage_noise_db: float = _f(
        3.9, -60.0, 60.0, "near-range leakage noise at 1 m over the floor (fitted on the static capture)"
    )
    leakage_exponent: float = _f(7.6, 0.0, 20.0, "leakage noise ~ range^-exponent (static capture fit)")
    peak_grouping: bool = field(
        default=False,
        metadata={"doc": "drop a range-Doppler cell with a stronger neighbour (SDK 3 cfarCfg; CFG 33: off)"},
    )
    multi_obj_beamforming: float = _f(
        0.5, 0.0, 1.0, "second angle of a cell at this power ratio of the first (CFG 34); 0: off"
    )
    doppler_noise_mps: float = _f(0.02, 0.0, 10.0, "Doppler sigma before binning (assumption)")
    z_noise_m: float = _f(0.0, 0.0, 1.0, "z sigma; the demo reports z = 0 (azimuth-only array)")
    snr_threshold_db: float = _f(15.0, 0.0, 60.0, "CFAR threshold: CFG 13, cfarCfg 5120 at CFG 31")
    snr_ref_db: float = _f(40.0, -20.0, 100.0, "SNR of the reference target before the leakage (calibrated)")
    snr_ref_range_m: float = _f(1.0, 0.01, 100.0, "range of the reference target")
    snr_ref_size_m: float = _f(0.3, 0.001, 100.0, "size of the reference target")
    rcs_size_exponent: float = _f(1.0, 0.0, 4.0, "RCS ~ size^exponent (assumption)")
    incidence_exponent: float = _f(
        2.0, 0.0, 20.0, "a cell's power ~ cos(incidence)^exponent (assumption, calibrated; see docs)"
    )
    max_reflector_size_m: float = _f(1.0, 0.001, 100.0, "cap on a cell's reflector size (assumption)")
    snr_spread_db: float = _f(0.37, 0.01, 20.0, "logistic scale of the SNR fluctuation (capture: 0.67 dB sd)")
    fov_edge_loss_db: float = _f(6.0, 0.0, 40.0, "two-way antenna loss at the FOV edge (assumption)")
    max_points: int = field(default=100, metadata={"min": 1, "max": 1024, "doc": "MMW_MAX_OBJ_OUT"})
    clutter_removal: bool = field(
        default=False, metadata={"doc": "drop Doppler bin 0 (CFG 35 enables it; ROS cfgs do not)"}
    )
    ghost_reflectivity: float = _f(0.1, 0.0, 1.0, "probability factor of a multipath ghost (assumption)")
    ghost_min_segment_m: float = _f(1.0, 0.0, 100.0, "segments this long act as mirrors (assumption)")
    clutter_rate_per_frame: float = _f(0.2, 0.0, 100.0, "mean false alarms per frame (capture: 0.19)")
    clutter_doppler_sigma_mps: float = _f(0.02, 0.0, 10.0, "clutter Doppler spread (assumption)")
    penetration_thickness_m: float = _f(0.05, 0.0, 10.0, "occluder chord counted as thin (assumption)")
    penetration_prob_thin: float = _f(0.5, 0.0, 1.0, "detection factor behind a thin occluder")
    penetration_prob_thick: float = _f(0.05, 0.0, 1.0, "detection factor behind any other obstacle")
    mount_x_m: float = _f(0.10, -1.0, 1.0, "mounted above the LIDAR (assumption)")
    mount_y_m: float = _f(0.0, -1.0, 1.0, "sensor origin in the robot frame")
    mount_yaw_rad: float = _f(0.0, -math.pi, math.pi, "sensor yaw in the robot frame")

    def __post_init__(self) -> None:
        _check(self)


def _check(p: RadarParams) -> None:
    """Type and bounds of every field (``check_fields``) and the relations between fields; errors
    name the field."""
    check_fields(p)
    if p.ramp_end_time_us < p.adc_start_time_us + p.num_adc_samples / (p.sample_rate_ksps * 1e-3):
        raise ConfigError(
            "RadarParams.ramp_end_time_us",
            f"{p.ramp_end_time_us} us ends before the ADC sampling (adc_start_time_us + samples / rate)",
        )
    if p.num_loops % 2:
        raise ConfigError("RadarParams.num_loops", f"must be even (Doppler bins), got {p.num_loops}")


def sensor_velocity(
    robot_pose: FloatArray, robot_twist_world: FloatArray, mount_xy: FloatArray
) -> FloatArray:
    """World velocity ``(2,)`` of a point fixed at ``mount_xy`` in the robot frame: ``v + omega x r``,
    ``r = R(theta) mount_xy``, i.e. ``[vx - omega r_y, vy + omega r_x]``."""
    th = float(robot_pose[2])
    c, s = math.cos(th), math.sin(th)
    rx = c * mount_xy[0] - s * mount_xy[1]
    ry = s * mount_xy[0] + c * mount_xy[1]
    vx, vy, w = (float(a) for a in robot_twist_world)
    return np.array([vx - w * ry, vy + w * rx])


def radial_velocity(
    sensor_xy: FloatArray, sensor_v: FloatArray, points: FloatArray, point_v: FloatArray
) -> FloatArray:
    """Range rate ``(N,)`` of points ``(N, 2)`` moving at ``point_v`` ``(N, 2)`` seen from a sensor at
    ``sensor_xy`` ``(2,)`` moving at ``sensor_v`` ``(2,)``: ``(v_p - v_s) . (p - s) / |p - s|`` (TI sign:
    positive = receding)."""
    d = points - sensor_xy
    rel = point_v - sensor_v
    return np.asarray((d[:, 0] * rel[:, 0] + d[:, 1] * rel[:, 1]) / np.hypot(d[:, 0], d[:, 1]))


def doppler_bin(v: FloatArray, v_res: float, n_bins: int) -> IntArray:
    """Folded Doppler bin ``(N,)`` of speeds ``v`` (m/s): ``((round(v / v_res) + n/2) mod n) - n/2``,
    in ``[-n/2, n/2)``; the reported speed is ``bin * v_res``."""
    k = np.rint(np.asarray(v) / v_res).astype(np.int64)
    half = n_bins // 2
    return np.asarray((k + half) % n_bins - half)


def specular_mirrors(
    sensor_xy: FloatArray, points: FloatArray, segments: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Mirror images of points ``(N, 2)`` about the lines of segments ``(L, 4)``, and which are plausible.

    With unit direction ``t`` and normal ``n`` of a segment from ``a`` of length ``len``, and signed
    distances ``h_p = (p - a) . n``, ``h_s = (s - a) . n``: the image is ``p' = p - 2 h_p n``. The path is
    plausible when ``s`` and ``p`` are strictly on the same side (``h_s h_p > 0``) and the point where
    ``s -> p'`` crosses the line, ``m = s + h_s / (h_s + h_p) (p' - s)``, lies on the segment
    (``0 <= (m - a) . t <= len``). Returns ``(images (N, L, 2), plausible (N, L) as 0/1 float,
    normals (L, 2))``.
    """
    a = segments[:, 0:2]
    seg = segments[:, 2:4] - a
    length = np.hypot(seg[:, 0], seg[:, 1])
    t = seg / length[:, None]
    n = np.stack((-t[:, 1], t[:, 0]), axis=1)
    hp = (points[:, None, 0] - a[:, 0]) * n[:, 0] + (points[:, None, 1] - a[:, 1]) * n[:, 1]  # (N, L)
    hs = (sensor_xy[0] - a[:, 0]) * n[:, 0] + (sensor_xy[1] - a[:, 1]) * n[:, 1]  # (L,)
    img = points[:, None, :] - 2.0 * hp[:, :, None] * n[None, :, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        f = hs / (hs + hp)
    mx = sensor_xy[0] + f * (img[:, :, 0] - sensor_xy[0])
    my = sensor_xy[1] + f * (img[:, :, 1] - sensor_xy[1])
    along = (mx - a[:, 0]) * t[:, 0] + (my - a[:, 1]) * t[:, 1]
    ok = (hs * hp > 0.0) & (along >= 0.0) & (along <= length)
    return img, ok.astype(np.float64), n


@dataclass(frozen=True, slots=True)
class Reflectors:
    """Noise-free candidates of one frame (all ``(N,)``): ``kind`` (REAL, GHOST, PENETRATION), true
    ``range_m`` and sensor-frame ``azimuth_rad``, true ``doppler_mps`` (unfolded), mean ``snr_db``,
    ``owner`` obstacle (-1 walls), and ``factor``: the probability multiplying ``P_d``."""

    kind: IntArray
    range_m: FloatArray
    azimuth_rad: FloatArray
    doppler_mps: FloatArray
    snr_db: FloatArray
    owner: IntArray
    factor: FloatArray


def _cells(rng_bin: IntArray, ang_bin: IntArray, dop_bin: IntArray, n_dop: int) -> tuple[IntArray, IntArray]:
    """Cell key per hit and, per distinct cell, the index of its middle hit (hits in input order);
    compiled (``sim.radar_kernels.cells``; its numpy twin is ``tests/sim/test_radar.py``'s)."""
    from omniant.sim import radar_kernels  # first use: compiles or loads numba's cache

    key, mid = radar_kernels.cells(
        rng_bin.astype(np.int64), ang_bin.astype(np.int64), dop_bin.astype(np.int64), int(n_dop)
    )
    return np.asarray(key), np.asarray(mid)


REACH_MARGIN = 1e-6
"""Relative widening of the range when culling primitives before the penetration solve; the rounding
of a computed ``t`` is far below it (about ``1e-15`` relative for a well-conditioned segment, at
most ``~3e-8`` for a circle's root near tangency)."""


def _far(max_range: float, scale: FloatArray) -> FloatArray:
    """Culling bound ``(P,)``: a primitive whose closest distance exceeds it has no ``t <= max_range``;
    ``scale`` is the primitive's size of coordinates (farthest point from the origin)."""
    return np.asarray(max_range + REACH_MARGIN * (max_range + scale) + 1e-12)


def _reach(s0: FloatArray, s1: FloatArray, sx: FloatArray, sy: FloatArray, max_range: float) -> BoolArray:
    """Segments ``(M,)`` (ends ``s0``, ``s1`` ``(M, 2)`` relative to the origin, ``s = s1 - s0``) that
    may have a ray ``t <= max_range``: those whose closest point is within :func:`_far`, and every
    segment whose line passes within ``1e-7 x`` its far end's distance of the origin, where Cramer's
    ``t = (s0 x s) / (d x s)`` of a ray nearly along the line loses the relative accuracy the margin
    assumes (its relative error is about ``4 eps |far end| / distance of the line``)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ss = sx * sx + sy * sy
        h = np.fmin(np.fmax(-(s0[:, 0] * sx + s0[:, 1] * sy) / ss, 0.0), 1.0)  # 0 for a point
        dist = np.hypot(s0[:, 0] + h * sx, s0[:, 1] + h * sy)
        end = np.fmax(np.hypot(s0[:, 0], s0[:, 1]), np.hypot(s1[:, 0], s1[:, 1]))
        line = np.abs(s0[:, 0] * sy - s0[:, 1] * sx) / np.sqrt(ss)
        return np.asarray((dist <= _far(max_range, end)) | ~(line > 1e-7 * end))


class RadarModel:
    """AWR1642BOOST point-cloud model; stateless, parameters validated on construction."""

    def __init__(self, params: RadarParams | None = None) -> None:
        self.params = p = RadarParams() if params is None else params
        _check(p)
        t_sample = p.num_adc_samples / (p.sample_rate_ksps * 1e3)
        slope = p.freq_slope_mhz_per_us * 1e12
        self.bandwidth_hz = slope * t_sample
        self.range_resolution_m = C_MPS / (2.0 * self.bandwidth_hz)
        self.max_range_m = min(p.max_range_fraction * C_MPS * p.sample_rate_ksps * 1e3 / (2.0 * slope),
                               p.usable_range_m)
        self.carrier_hz = p.start_freq_ghz * 1e9 + slope * (p.adc_start_time_us * 1e-6 + t_sample / 2.0)
        self.wavelength_m = C_MPS / self.carrier_hz
        t_c = (p.idle_time_us + p.ramp_end_time_us) * 1e-6
        self.max_velocity_mps = self.wavelength_m / (4.0 * p.num_tx * t_c)
        self.velocity_resolution_mps = self.wavelength_m / (2.0 * p.num_loops * p.num_tx * t_c)
        self.virtual_antennas = p.num_tx * p.num_rx
        self.u_bin = 2.0 / self.virtual_antennas
        self.angular_resolution_rad = self.u_bin  # at boresight
        self.half_fov_rad = math.radians(p.half_fov_deg)
        self.frame_period_s = p.frame_period_ms * 1e-3
        n = max(2, math.ceil(2.0 * p.half_fov_deg / p.ray_step_deg) + 1)
        angles = np.linspace(-self.half_fov_rad, self.half_fov_rad, n)
        self._fan = RayFan(angles)
        self._ang_bin = np.floor((np.sin(angles) + 1.0) / self.u_bin).astype(np.int64)
        self._edge = p.fov_edge_loss_db * (angles / self.half_fov_rad) ** 2
        self._mount = np.array([p.mount_x_m, p.mount_y_m, p.mount_yaw_rad])
        self._mount.flags.writeable = False

    @property
    def mount_pose(self) -> FloatArray:
        """``(3,)`` pose ``[x, y, yaw]`` of the sensor frame in the robot frame (m, rad)."""
        return self._mount

    @property
    def ray_angles(self) -> FloatArray:
        """``(R,)`` sensor-frame bearings of the surface-sampling fan (rad)."""
        return self._fan.angles

    def sensor_pose(self, robot_pose: FloatArray) -> FloatArray:
        """World pose ``(3,)`` of the sensor: ``[x, y] + R(theta) [mount_x, mount_y]``, ``theta + yaw``."""
        x, y, th = (float(v) for v in np.asarray(robot_pose, dtype=np.float64).reshape(3))
        mx, my, myaw = self._mount
        c, s = math.cos(th), math.sin(th)
        return np.array([x + c * mx - s * my, y + s * mx + c * my, th + myaw])

    def snr_db(self, size_m: FloatArray, range_m: FloatArray, azimuth_rad: FloatArray) -> FloatArray:
        """Mean SNR (dB) of reflectors of ``size_m`` at ``range_m``, ``azimuth_rad`` (all ``(N,)``)."""
        p = self.params
        size = np.minimum(size_m, p.max_reflector_size_m)
        return np.asarray(
            p.snr_ref_db
            + 10.0 * p.rcs_size_exponent * np.log10(size / p.snr_ref_size_m)
            - 40.0 * np.log10(range_m / p.snr_ref_range_m)
            - p.fov_edge_loss_db * (azimuth_rad / self.half_fov_rad) ** 2
        )

    def reflectors(self, robot_pose: FloatArray, robot_twist_world: FloatArray, scene: Scene) -> Reflectors:
        """The frame's noise-free candidates (steps 1-6 of the module doc), deterministic."""
        p = self.params
        sp = self.sensor_pose(robot_pose)
        o, yaw = sp[:2], float(sp[2])
        vs = sensor_velocity(np.asarray(robot_pose, dtype=np.float64), robot_twist_world, self._mount[:2])
        m = scene.segments.shape[0]
        sg = scene.segments
        seg_len = np.hypot(sg[:, 2] - sg[:, 0], sg[:, 3] - sg[:, 1])
        size = np.concatenate((seg_len, 2.0 * scene.circles[:, 2]))
        owner = np.concatenate((scene.segment_obstacle, scene.circle_obstacle))
        vel = np.concatenate((scene.segment_velocity, scene.circle_velocity))
        r, prim = self._fan.cast(o, yaw, scene, self.max_range_m)
        hit = np.flatnonzero((r >= p.range_min_m) & (r < np.inf))
        d = self._fan.directions(yaw)[:, hit]
        rh, ph = r[hit], prim[hit]
        pts = o + (d * rh).T
        dop = radial_velocity(o, vs, pts, vel[ph])
        n_dop, vres = p.num_loops, self.velocity_resolution_mps
        rb = (rh / self.range_resolution_m).astype(np.int64)
        key, mid = _cells(rb, self._ang_bin[hit], doppler_bin(dop, vres, n_dop), n_dop)
        az = self._fan.angles[hit]
        snr0 = self.snr_db(size[ph[mid]], rh[mid], az[mid])
        if p.incidence_exponent > 0.0 and mid.shape[0]:
            from omniant.sim import radar_kernels  # first use: compiles or loads numba's cache

            dm, hp = d[:, mid], pts[mid]
            radar_kernels.add_incidence(
                ph[mid].astype(np.int64), dm[0], dm[1], hp[:, 0].copy(), hp[:, 1].copy(), sg, seg_len,
                scene.circles, p.incidence_exponent, snr0,
            )  # fmt: skip
        out: list[tuple[np.ndarray, ...]] = [
            (np.full(mid.shape[0], REAL), rh[mid], az[mid], dop[mid], snr0, owner[ph[mid]],
             np.ones(mid.shape[0]))
        ]
        # ghosts: obstacle cells mirrored about long segments of other owners
        longs = np.flatnonzero(seg_len >= max(p.ghost_min_segment_m, 1e-9))
        src = mid[owner[ph[mid]] >= 0]
        if p.ghost_reflectivity > 0.0 and longs.shape[0] and src.shape[0]:
            img, ok, nrm = specular_mirrors(o, pts[src], scene.segments[longs])
            ok *= owner[ph[src]][:, None] != scene.segment_obstacle[longs][None, :]
            i, j = np.nonzero(ok)
            gp = img[i, j]
            v = vel[ph[src[i]]]
            vn = v[:, 0] * nrm[j, 0] + v[:, 1] * nrm[j, 1]
            gv = v - 2.0 * vn[:, None] * nrm[j]
            rel = gp - o
            gr = np.hypot(rel[:, 0], rel[:, 1])
            gaz = (np.arctan2(rel[:, 1], rel[:, 0]) - yaw + np.pi) % (2.0 * np.pi) - np.pi
            keep = (np.abs(gaz) <= self.half_fov_rad) & (gr >= p.range_min_m) & (gr <= self.max_range_m)
            i, gr, gaz = i[keep], gr[keep], gaz[keep]
            out.append((np.full(i.shape[0], GHOST), gr, gaz, radial_velocity(o, vs, gp[keep], gv[keep]),
                        self.snr_db(size[ph[src[i]]], gr, gaz), owner[ph[src[i]]],
                        np.full(i.shape[0], p.ghost_reflectivity)))
        if p.penetration_prob_thin > 0.0 or p.penetration_prob_thick > 0.0:
            out.append(self._penetration(o, vs, d, rh, ph, hit, owner, vel, size, m, scene, key))
        cols = [np.concatenate(c) for c in zip(*out, strict=True)]
        return Reflectors(cols[0].astype(np.int64), cols[1], cols[2], cols[3], cols[4],
                          cols[5].astype(np.int64), cols[6])

    def _penetration(
        self, o: FloatArray, vs: FloatArray, d: FloatArray, rh: FloatArray, ph: IntArray, hit: IntArray,
        owner: IntArray, vel: FloatArray, size: FloatArray, m: int, scene: Scene, real_keys: IntArray,
    ) -> tuple[FloatArray, ...]:
        """Candidates behind each ray's first obstacle: an ``(R, P)`` solve of the rays that hit an
        obstacle against the primitives that can matter. ``t`` per pair as in :mod:`omniant.core.raycast`
        (segments; circles near and far root); the occluder's chord is its farthest ``t`` minus the
        entry; the next surface is the nearest ``t`` beyond the entry on another owner.

        Only primitives of an occluding owner, or possibly within the range (:func:`_reach`), are
        solved: any other one has every ``t`` beyond ``max_range``, where a next surface is dropped,
        and is never the occluder's own, so the result is the one of the full ``(R, M + K)`` solve."""
        p = self.params
        occ_owner = owner[ph]
        sel = np.flatnonzero(occ_owner >= 0)
        if sel.shape[0] == 0:
            return tuple(np.zeros(0) for _ in range(7))
        occ_owner = occ_owner[sel]
        sg, cr = scene.segments, scene.circles
        s0 = sg[:, 0:2] - o
        s1 = sg[:, 2:4] - o
        sx, sy = s1[:, 0] - s0[:, 0], s1[:, 1] - s0[:, 1]
        e = cr[:, 0:2] - o
        mark = np.zeros(int(owner.max()) + 2, dtype=bool)  # owner -1 reads the last, unset entry
        mark[occ_owner] = True
        mine = mark[owner]
        ks = np.flatnonzero(mine[:m] | _reach(s0, s1, sx, sy, self.max_range_m))
        ce = np.hypot(e[:, 0], e[:, 1])
        kc = np.flatnonzero(mine[m:] | (ce - cr[:, 2] <= _far(self.max_range_m, cr[:, 2] + ce)))
        cols = np.concatenate((ks, kc + m))
        # (P, R) layout: one row per primitive, one column per occluded ray
        px, py, sx, sy = s0[ks, 0:1], s0[ks, 1:2], sx[ks, None], sy[ks, None]
        ex, ey, rad = e[kc, 0:1], e[kc, 1:2], cr[kc, 2:3]
        dx, dy = d[0, sel], d[1, sel]
        with np.errstate(divide="ignore", invalid="ignore"):
            den = dx * sy - dy * sx
            t = (px * sy - py * sx) / den
            u = (px * dy - py * dx) / den
            ts = np.where((t >= 0.0) & (u >= 0.0) & (u <= 1.0), t, np.nan)
            g = dx * ex + dy * ey
            root = np.sqrt(g * g - (ex**2 + ey**2 - rad**2))
            near, far = g - root, g + root  # nan on a miss
        entry = rh[sel]
        own = owner[cols][:, None] == occ_owner
        exit_t = np.fmax.reduce(np.where(own, np.concatenate((ts, far)), np.nan), axis=0)
        chord = exit_t - entry
        chord[np.isnan(chord)] = 0.0  # no exit: an inf chord is never thin either
        behind = np.concatenate((ts, near))
        behind = np.where(~own & (behind > entry + 1e-9), behind, np.inf)
        jk = np.argmin(behind, axis=0)
        t2 = behind[jk, np.arange(sel.shape[0])]
        ok = t2 <= self.max_range_m
        sel, j, t2, chord = sel[ok], cols[jk[ok]], t2[ok], chord[ok]
        pts = o + (d[:, sel] * t2).T
        dop = radial_velocity(o, vs, pts, vel[j])
        rb = (t2 / self.range_resolution_m).astype(np.int64)
        ab = self._ang_bin[hit[sel]]
        key, mid = _cells(rb, ab, doppler_bin(dop, self.velocity_resolution_mps, p.num_loops), p.num_loops)
        rk = np.sort(real_keys)  # not empty: the occluders are hits
        km = key[mid]
        mid = mid[rk[np.minimum(rk.searchsorted(km), rk.shape[0] - 1)] != km]
        az = self._fan.angles[hit[sel[mid]]]
        thin = chord[mid] < p.penetration_thickness_m
        fac = np.where(thin, p.penetration_prob_thin, p.penetration_prob_thick)
        return (np.full(mid.shape[0], PENETRATION), t2[mid], az, dop[mid],
                self.snr_db(size[j[mid]], t2[mid], az), owner[j[mid]], fac)

    def noise_rise_db(self, c: Reflectors) -> FloatArray:
        """What the CFAR's noise estimate adds to the thermal floor for each candidate ``(N,)``, dB
        (compiled: ``sim.radar_kernels.noise_rise``).

        ``10 log10(1 + L (R / 1 m)^-k + T)``: ``L = 10^(leakage_noise_db / 10)``, ``k =
        leakage_exponent`` (TX-RX leakage near the sensor, fitted on the static capture's side-info
        noise; it is static, so only candidates in the zero-Doppler bin see it), and
        ``T`` the mean linear SNR of the training cells, ``cfar_guard_bins + 1`` to ``cfar_guard_bins +
        cfar_window_bins`` range bins either side in the candidate's Doppler bin (no wrap in range, as
        the demo's ``cyclicMode 0``), over the expected power ``factor x 10^(snr / 10)`` of every
        candidate in each cell: CA averages both sides, CASO (``cfar_smallest_of``) takes the smaller
        side's mean (a side with no cells in range does not count). An extended target (a wall along
        the range) raises its own noise estimate, as on the device."""
        from omniant.sim import radar_kernels  # first use: compiles or loads numba's cache

        p = self.params
        n = c.range_m.shape[0]
        out = np.empty(n)
        if n:
            nl = p.num_loops
            rows = doppler_bin(c.doppler_mps, self.velocity_resolution_mps, nl) + nl // 2
            radar_kernels.noise_rise(
                np.ascontiguousarray(c.range_m), rows, np.ascontiguousarray(c.snr_db),
                np.ascontiguousarray(c.factor), self.range_resolution_m,
                int(self.max_range_m / self.range_resolution_m) + 2, nl, p.cfar_guard_bins,
                p.cfar_window_bins, p.cfar_smallest_of, 10.0 ** (p.leakage_noise_db / 10.0),
                p.leakage_exponent, out,
            )  # fmt: skip
        return out

    def angle_sigma(self, snr_db: FloatArray) -> FloatArray:
        """Standard deviation ``(N,)`` of the measured ``sin(az)`` of points of SNR ``snr_db`` (dB).

        ``hypot(angle_noise_fraction x 2 / N, angle_crb_factor x sqrt(6 / (rho (N^2 - 1))) / pi)`` with
        ``N`` virtual antennas and ``rho = 10^(snr / 10)``: the Cramer-Rao bound of the spatial frequency
        ``omega = pi sin(az)`` of one tone over a half-wavelength array of ``N`` elements (Rife and
        Boorstyn 1974, ``var >= 6 / (SNR N (N^2 - 1))`` per element; here ``rho`` is taken as the
        SNR after the sum over the ``N`` antennas, ``N`` times the per-element one) plus a floor for what
        the bound leaves out (antenna calibration, near-field, the grid's interpolation)."""
        p = self.params
        n = self.virtual_antennas
        # sqrt(6 / (rho (N^2 - 1))) / pi = sqrt(6 / (N^2 - 1)) / pi x 10^(-snr / 20)
        crb = (p.angle_crb_factor * math.sqrt(6.0 / max(n * n - 1, 1)) / math.pi) * np.power(
            10.0, np.asarray(snr_db, dtype=np.float64) / -20.0
        )
        floor = p.angle_noise_fraction * self.u_bin
        return np.asarray(np.hypot(floor, crb) if floor > 0.0 else crb)

    def _demo_cells(
        self, idx: IntArray, rb: IntArray, dbin: IntArray, u: FloatArray, snr: FloatArray
    ) -> tuple[IntArray, FloatArray]:
        """The points the demo reports from the detected candidates ``idx`` (step 9 of the module doc).

        Candidates sharing a range bin ``rb`` and a Doppler bin ``dbin`` are one range-Doppler cell; its
        point is the strongest (highest ``snr``); with ``multi_obj_beamforming = a > 0`` the second
        strongest is reported too when its power is at least ``a`` times the first's (``snr_2 >= snr_1 +
        10 log10 a``; the demo compares the squared magnitudes of the angle spectrum, an assumption)
        and it lies at least one resolution bin ``2 / N`` away in ``u`` (nearer, the two are one peak),
        with the cell's SNR, as the capture's point pairs show. With
        ``peak_grouping``, a cell is dropped when the cell one range bin or one Doppler bin away is
        stronger. Returns the reported indices and ``snr`` with the second points' SNR replaced (one
        compiled pass, ``sim.radar_kernels.demo_cells``)."""
        from omniant.sim import radar_kernels  # first use: compiles or loads numba's cache

        p = self.params
        snr = snr.copy()
        out = np.empty(2 * idx.shape[0], dtype=np.int64)
        a = p.multi_obj_beamforming
        k = radar_kernels.demo_cells(
            idx.astype(np.int64), rb, dbin.astype(np.int64), u, snr, p.num_loops, p.peak_grouping,
            10.0 * math.log10(a) if a > 0.0 else 0.0, a > 0.0, self.u_bin, out,
        )  # fmt: skip
        return out[:k], snr

    def frame(
        self,
        robot_pose: FloatArray,
        robot_twist_world: FloatArray,
        scene: Scene,
        stamp: float,
        rng: np.random.Generator,
        frame_number: int = 0,
    ) -> RadarPointCloud:
        """One frame of detected points in the sensor frame ``"radar"`` (module doc, steps 1-9)."""
        p = self.params
        c = self.reflectors(robot_pose, robot_twist_world, scene)
        n = c.range_m.shape[0]
        snr = c.snr_db - self.noise_rise_db(c) + rng.logistic(0.0, p.snr_spread_db, n)
        det = (snr >= p.snr_threshold_db) & (rng.random(n) < c.factor)
        r = c.range_m + rng.normal(0.0, p.range_noise_fraction * self.range_resolution_m, n)
        sp = self.sensor_pose(robot_pose)
        vs = sensor_velocity(np.asarray(robot_pose, dtype=np.float64), robot_twist_world, self._mount[:2])
        mix = rng.random(n) < p.multipath_doppler_prob
        path = rng.uniform(-math.pi, math.pi, n)
        dop = np.where(mix, -(vs[0] * np.cos(path) + vs[1] * np.sin(path)), c.doppler_mps)
        dop = dop + rng.normal(0.0, p.doppler_noise_mps, n)
        # clutter: uniform in azimuth and range, Doppler of the static world
        k = int(rng.poisson(p.clutter_rate_per_frame))
        r, dop, snr, u = r[det], dop[det], snr[det], np.sin(c.azimuth_rad[det])
        if k:  # (drawing no value leaves the generator as it is)
            caz = rng.uniform(-self.half_fov_rad, self.half_fov_rad, k)
            cr = rng.uniform(p.range_min_m, self.max_range_m, k)
            cv = -(vs[0] * np.cos(caz + sp[2]) + vs[1] * np.sin(caz + sp[2]))
            cdop = cv + rng.normal(0.0, p.clutter_doppler_sigma_mps, k)
            csnr = p.snr_threshold_db + rng.exponential(p.snr_spread_db, k)
            r, dop = np.concatenate((r, cr)), np.concatenate((dop, cdop))
            snr, u = np.concatenate((snr, csnr)), np.concatenate((u, np.sin(caz)))
        u = u + rng.normal(0.0, 1.0, u.shape[0]) * self.angle_sigma(snr)
        if p.angle_fft_size:
            half = p.angle_fft_size // 2
            u = np.clip(np.rint(u * half), -half, half - 1) / half
        rb = np.rint(r / self.range_resolution_m).astype(np.int64)
        r = rb.astype(np.float64) * self.range_resolution_m
        dbin = doppler_bin(dop, self.velocity_resolution_mps, p.num_loops)
        keep = np.abs(u) <= math.sin(self.half_fov_rad) + 1e-12
        keep &= (r >= p.range_min_m) & (r <= self.max_range_m)
        if p.clutter_removal:
            keep &= dbin != 0
        idx, snr = self._demo_cells(np.flatnonzero(keep), rb, dbin, u, snr)
        if idx.shape[0] > p.max_points:
            idx = idx[np.argsort(-snr[idx], kind="stable")[: p.max_points]]
        idx = idx[np.argsort(r[idx], kind="stable")]
        rr, uu = r[idx], u[idx]
        z = rng.normal(0.0, p.z_noise_m, idx.shape[0]) if p.z_noise_m > 0.0 else np.zeros(idx.shape[0])
        pts = np.stack((rr * np.sqrt(1.0 - uu * uu), rr * uu, z), axis=1)
        return RadarPointCloud(
            stamp=float(stamp),
            frame_id=FRAME_ID,
            points=pts,
            doppler=(dbin[idx] * self.velocity_resolution_mps).astype(np.float64),
            snr=snr[idx],
            frame_number=int(frame_number),
        )
