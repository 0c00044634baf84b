"""Statistics of mmWave point-cloud frames, the same functions for a real capture and for the model.

Every function takes a sequence of :class:`~omniant.core.types.RadarPointCloud` frames in the sensor
frame (x boresight, y left), decoded from the device by ``omniant.drivers.mmwave`` or drawn by
``omniant.sim.radar.RadarModel``, and returns plain numbers, so a test can hold the model's figures
within tolerances of the capture's (``tests/sim/test_radar_calibration.py``, docs/sensors.md,
"Calibration").

- :func:`points_per_frame`, :func:`snr_percentiles`, :func:`snr_by_range`: counts and the SNR
  distribution (dB), whole and per range band.
- :func:`returns`: the frames' points grouped into *returns* of one fixed object for a sensor at rest:
  cells of the demo's grids, ``rint(range / range_step)`` and ``rint(sin(az) / u_step)``, linked across
  frames when within ``link_bins`` of each other (connected components of the union of the frames'
  cells, ``scipy.sparse.csgraph``). :func:`return_stats` then gives each return's persistence (the
  share of frames it is seen in, and the chance it is seen in frame ``k + 1`` when seen in frame
  ``k``) and its range and azimuth spread, and the *clutter fraction*: the share of points in
  returns seen in fewer than ``clutter_max_share`` of the frames.
- :func:`fit_ego_velocity`: the robust fit of the sensor's velocity to the static points' Doppler,
  ``doppler_i = -(v . u_i)`` (TI sign, ``u_i`` the unit line of sight): ``scipy.optimize.least_squares``
  with a ``soft_l1`` loss of scale ``f_scale_mps`` from the plain least-squares start, then points
  within ``inlier_mps`` of the fit are the inliers and the fit is refined on them by least squares.
  :func:`ego_stats` pools it over frames: the inliers' residual RMS, the outlier fraction, the
  per-frame inlier fractions. This is the check the issue's held-out dataset was measured with (a
  moving sensor in a static world): there, 0.043 m/s RMS, 5 % outliers, per frame down to 77 %
  inliers (:data:`HELD_OUT_EGO`).

The capture's figures are kept as constants (:data:`CAPTURE_STATS`), measured by :func:`summarise`
from ``xwr16xx_processed_stream_2020_06_23T14_48_29_159.dat`` (``/work/shared/data/radar``, 102 frames,
frameNumber 104-205), so the model's test runs where the capture is absent; a test re-measures them
from the capture where it is present.

Over 400 lines because the measurements, the capture's constants with the configuration they were
measured in, and the model's side of the comparison (its room and its moving drive) are one
calibration and change together.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize, sparse
from scipy.sparse import csgraph

from omniant.core.types import BoolArray, FloatArray, IntArray, RadarPointCloud, Scene
from omniant.sim.radar import RadarModel, RadarParams

CAPTURE_RANGE_STEP_M = 0.0436287
"""Range step of the capture: every point's range is an integer multiple of it (16 distinct bins,
7-135, relative spread of ``range / bin`` below ``2e-5``). It is the SDK 3.x Visualizer profile's
``c f_s / (2 S N_bins)`` with 256 range bins (TLV 2 of the second capture holds 256) within 0.13 %
(``profileCfg 0 77 429 7 57.14 0 0 70 1 256 5209 ...``, /work/shared/PROTOCOLS.md §2.3 gives 0.04357 m;
the device's slope and sample-rate registers are quantised)."""
CAPTURE_U_STEP = 1.0 / 32.0
"""Angle grid of the capture: every point's ``sin(az)`` is an integer multiple of 1/32 to ``2e-6``
(the demo's 64-point angle FFT)."""

HELD_OUT_EGO = {"residual_rms_mps": 0.043, "outlier_fraction": 0.05, "min_frame_inlier_fraction": 0.77}
"""The issue's held-out public mmWave dataset (a moving sensor in a static world, points near the
horizontal plane; issue 11 item 1): the static points' Doppler after the best ego-velocity fit. Not
in this repository; quoted from the issue."""

CAPTURE_STATS: dict[str, float] = {
    "frames": 102.0,
    "points_min": 7.0,
    "points_median": 9.0,
    "points_max": 12.0,
    "snr_min_db": 15.0,
    "snr_p25_db": 16.7,
    "snr_median_db": 20.25,
    "snr_p75_db": 23.9,
    "snr_max_db": 31.8,
    "noise_median_db": 64.4,
    "doppler_nonzero_fraction": 1.0 / 928.0,
    "returns": 17.0,
    "persistent_returns": 11.0,
    "clutter_fraction": 0.0194,
    "persistence_next_frame": 0.9365,
    "range_spread_bins": 0.0572,
    "u_spread_bins": 0.2404,
    "snr_spread_db": 0.6727,
    "cell_pair_fraction": 0.2306,
}
"""Statistics of the real capture ``xwr16xx_processed_stream_2020_06_23T14_48_29_159.dat`` (IWR1642,
SDK 3.4.0.3 out-of-box demo, a sensor at rest in an unknown room), measured by :func:`summarise` with
:data:`CAPTURE_RANGE_STEP_M`, :data:`CAPTURE_U_STEP` and the defaults (re-measured by
``tests/sim/test_radar_calibration.py`` when ``/work/shared/data`` is present). ``noise_median_db`` is
the side-info TLV's noise (not part of a point cloud; measured by the test from the decoded frames).
``cell_pair_fraction``: the share of points that share their range bin and SNR with another point of
their frame, i.e. the second angle the demo's ``multiObjBeamForming`` reports for one range-Doppler cell."""


def points_per_frame(frames: Sequence[RadarPointCloud]) -> IntArray:
    """``(F,)`` number of points of each frame."""
    return np.array([len(f) for f in frames], dtype=np.int64)


def _concat(frames: Sequence[RadarPointCloud], name: str) -> FloatArray:
    parts = [np.asarray(getattr(f, name), dtype=np.float64) for f in frames]
    return np.concatenate(parts) if parts else np.zeros(0)


def snr_percentiles(
    frames: Sequence[RadarPointCloud], q: Sequence[float] = (0, 25, 50, 75, 100)
) -> FloatArray:
    """Percentiles ``q`` of the SNR (dB) of every point of every frame (NaN when there is none)."""
    s = _concat(frames, "snr")
    if s.shape[0] == 0:
        return np.full(len(q), np.nan)
    return np.asarray(np.percentile(s, q))


def ranges(cloud: RadarPointCloud) -> FloatArray:
    """``(N,)`` planar range of each point (z ignored: the xwr16xx array is azimuth-only)."""
    return np.asarray(np.hypot(cloud.points[:, 0], cloud.points[:, 1]))


def snr_by_range(frames: Sequence[RadarPointCloud], edges: Sequence[float]) -> FloatArray:
    """``(B,)`` median SNR (dB) of the points in each range band ``[edges[b], edges[b + 1])``, NaN for
    an empty band."""
    r = np.concatenate([ranges(f) for f in frames]) if frames else np.zeros(0)
    s = _concat(frames, "snr")
    e = np.asarray(edges, dtype=np.float64)
    out = np.full(e.shape[0] - 1, np.nan)
    band = np.searchsorted(e, r, side="right") - 1
    for b in range(out.shape[0]):
        sel = band == b
        if sel.any():
            out[b] = float(np.median(s[sel]))
    return out


@dataclass(frozen=True, slots=True)
class Returns:
    """Points of all frames (``(P,)`` each) and the return each belongs to.

    ``frame`` index of the point's frame, ``range_bin`` and ``u_bin`` its grid cell, ``label`` its
    return ``0..R-1``, ``snr`` its SNR (dB); ``n_frames`` the number of frames."""

    frame: IntArray
    range_bin: IntArray
    u_bin: IntArray
    label: IntArray
    n_frames: int
    snr: FloatArray

    @property
    def count(self) -> int:
        return int(self.label.max()) + 1 if self.label.shape[0] else 0


def returns(
    frames: Sequence[RadarPointCloud], range_step_m: float, u_step: float, link_bins: tuple[int, int] = (1, 2)
) -> Returns:
    """Group the points of frames of a sensor at rest into returns of fixed objects (module doc).

    Cells ``(rint(range / range_step_m), rint(sin(az) / u_step))`` of every point of every frame are
    pooled; two cells are linked when within ``link_bins`` = (range bins, u bins) of each other in
    both, and a return is a connected set of cells."""
    fr = [np.full(len(f), i, dtype=np.int64) for i, f in enumerate(frames)]
    frame = np.concatenate(fr) if fr else np.zeros(0, dtype=np.int64)
    rr = np.concatenate([ranges(f) for f in frames]) if frames else np.zeros(0)
    yy = _concat_y(frames)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(rr > 0.0, yy / rr, 0.0)
    rb = np.rint(rr / range_step_m).astype(np.int64)
    ub = np.rint(u / u_step).astype(np.int64)
    if rb.shape[0] == 0:
        z = np.zeros(0, dtype=np.int64)
        return Returns(z, z, z, z, len(frames), np.zeros(0))
    cells, inv = np.unique(np.stack((rb, ub), axis=1), axis=0, return_inverse=True)
    near = (np.abs(cells[:, None, 0] - cells[None, :, 0]) <= link_bins[0]) & (
        np.abs(cells[:, None, 1] - cells[None, :, 1]) <= link_bins[1]
    )
    _, cell_label = csgraph.connected_components(sparse.csr_matrix(near), directed=False)
    label = np.asarray(cell_label, dtype=np.int64)[inv.reshape(-1)]
    return Returns(frame, rb, ub, label, len(frames), _concat(frames, "snr"))


def _concat_y(frames: Sequence[RadarPointCloud]) -> FloatArray:
    parts = [np.asarray(f.points[:, 1], dtype=np.float64) for f in frames]
    return np.concatenate(parts) if parts else np.zeros(0)


def return_stats(ret: Returns, clutter_max_share: float = 0.1) -> dict[str, float]:
    """Persistence, spread and clutter of the returns (module doc).

    - ``returns``: their number; ``persistent_returns``: those seen in at least ``clutter_max_share``
      of the frames; ``clutter_fraction``: the share of all points in the others.
    - ``persistence_next_frame``: over persistent returns and consecutive frame pairs, P(seen in
      ``k + 1`` | seen in ``k``).
    - ``range_spread_bins`` / ``u_spread_bins``: the point-weighted mean, over persistent returns, of
      the standard deviation of the return's points' range bin / u bin; ``snr_spread_db``: the same
      mean of the standard deviation of their SNR (the frame-to-frame fluctuation of a fixed return).
    """
    k, f = ret.count, ret.n_frames
    nan = float("nan")
    if k == 0 or f == 0:
        return {"returns": 0.0, "persistent_returns": 0.0, "clutter_fraction": nan,
                "persistence_next_frame": nan, "range_spread_bins": nan, "u_spread_bins": nan,
                "snr_spread_db": nan}  # fmt: skip
    seen = np.zeros((k, f), dtype=bool)
    seen[ret.label, ret.frame] = True
    share = seen.mean(axis=1)
    persistent = share >= clutter_max_share
    clutter = float(np.mean(~persistent[ret.label]))
    both = (seen[:, :-1] & seen[:, 1:])[persistent].sum()
    first = seen[:, :-1][persistent].sum()
    pers = float(both / first) if first else nan
    sd_r, sd_u, sd_s, w = 0.0, 0.0, 0.0, 0
    for j in np.flatnonzero(persistent):
        sel = ret.label == j
        sd_r += float(np.std(ret.range_bin[sel])) * int(sel.sum())
        sd_u += float(np.std(ret.u_bin[sel])) * int(sel.sum())
        sd_s += float(np.std(ret.snr[sel])) * int(sel.sum())
        w += int(sel.sum())
    return {
        "returns": float(k),
        "persistent_returns": float(persistent.sum()),
        "clutter_fraction": clutter,
        "persistence_next_frame": pers,
        "range_spread_bins": sd_r / w if w else nan,
        "u_spread_bins": sd_u / w if w else nan,
        "snr_spread_db": sd_s / w if w else nan,
    }


def cell_pair_fraction(frames: Sequence[RadarPointCloud], range_step_m: float) -> float:
    """Share of points sharing their range bin and their SNR (to 1e-9 dB) with another point of the
    same frame: the demo's second angle of one range-Doppler cell (``multiObjBeamForming``)."""
    paired = total = 0
    for f in frames:
        n = len(f)
        total += n
        if n < 2:
            continue
        rbin = np.rint(ranges(f) / range_step_m)
        key = np.stack((rbin, np.round(f.snr, 6), np.round(f.doppler, 6)), axis=1)
        _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        paired += int((cnt[inv.reshape(-1)] > 1).sum())
    return paired / total if total else float("nan")


def doppler_nonzero_fraction(frames: Sequence[RadarPointCloud], tol_mps: float = 1e-9) -> float:
    """Share of points whose Doppler is not zero (the static Doppler spread of a sensor at rest)."""
    d = _concat(frames, "doppler")
    return float(np.mean(np.abs(d) > tol_mps)) if d.shape[0] else float("nan")


def summarise(
    frames: Sequence[RadarPointCloud], range_step_m: float, u_step: float, clutter_max_share: float = 0.1
) -> dict[str, float]:
    """The statistics of :data:`CAPTURE_STATS` (except the noise) for frames of a sensor at rest."""
    n = points_per_frame(frames)
    q = snr_percentiles(frames, (0, 25, 50, 75, 100))
    out = {
        "frames": float(len(frames)),
        "points_min": float(n.min()),
        "points_median": float(np.median(n)),
        "points_max": float(n.max()),
        "snr_min_db": float(q[0]),
        "snr_p25_db": float(q[1]),
        "snr_median_db": float(q[2]),
        "snr_p75_db": float(q[3]),
        "snr_max_db": float(q[4]),
        "doppler_nonzero_fraction": doppler_nonzero_fraction(frames),
    }
    out.update(return_stats(returns(frames, range_step_m, u_step), clutter_max_share))
    out["cell_pair_fraction"] = cell_pair_fraction(frames, range_step_m)
    return out


@dataclass(frozen=True, slots=True)
class EgoFit:
    """Result of :func:`fit_ego_velocity` on one frame: ``velocity`` ``(2,)`` the sensor's velocity in
    sensor axes (m/s), ``residual`` ``(N,)`` measured minus fitted Doppler, ``inlier`` ``(N,)``."""

    velocity: FloatArray
    residual: FloatArray
    inlier: BoolArray


def fit_ego_velocity(
    cloud: RadarPointCloud, inlier_mps: float = 0.15, f_scale_mps: float = 0.05
) -> EgoFit | None:
    """Robust fit of ``doppler_i = -(v . u_i)`` over the frame's points (all taken static; module doc);
    None for fewer than 3 points or a degenerate geometry (every line of sight parallel)."""
    r = ranges(cloud)
    ok = r > 0.0
    if ok.sum() < 3:
        return None
    u = cloud.points[:, :2] / np.where(ok, r, 1.0)[:, None]
    a, b = -u[ok], np.asarray(cloud.doppler, dtype=np.float64)[ok]
    if np.linalg.matrix_rank(a) < 2:
        return None
    v0 = np.linalg.lstsq(a, b, rcond=None)[0]
    sol = optimize.least_squares(lambda v: a @ v - b, v0, loss="soft_l1", f_scale=f_scale_mps)
    v = np.asarray(sol.x)
    inl = np.abs(a @ v - b) <= inlier_mps
    if inl.sum() >= 3 and np.linalg.matrix_rank(a[inl]) == 2:
        v = np.linalg.lstsq(a[inl], b[inl], rcond=None)[0]
        inl = np.abs(a @ v - b) <= inlier_mps
    res = np.full(r.shape[0], np.nan)
    res[ok] = b - a @ v
    inlier = np.zeros(r.shape[0], dtype=bool)
    inlier[ok] = inl
    return EgoFit(np.asarray(v), res, inlier)


def ego_stats(frames: Sequence[RadarPointCloud], inlier_mps: float = 0.15) -> dict[str, float]:
    """The ego-velocity fit pooled over frames (module doc): ``residual_rms_mps`` of the inliers,
    ``outlier_fraction`` of all fitted points, ``min_frame_inlier_fraction`` and
    ``p5_frame_inlier_fraction`` over the frames that could be fitted, ``fitted_frames``."""
    res: list[FloatArray] = []
    n_in = n_all = 0
    per: list[float] = []
    for f in frames:
        fit = fit_ego_velocity(f, inlier_mps)
        if fit is None:
            continue
        ok = np.isfinite(fit.residual)
        res.append(fit.residual[fit.inlier])
        n_in += int(fit.inlier.sum())
        n_all += int(ok.sum())
        per.append(float(fit.inlier.sum() / ok.sum()))
    if not per:
        nan = float("nan")
        return {"residual_rms_mps": nan, "outlier_fraction": nan, "min_frame_inlier_fraction": nan,
                "p5_frame_inlier_fraction": nan, "fitted_frames": 0.0}  # fmt: skip
    rr = np.concatenate(res)
    return {
        "residual_rms_mps": float(np.sqrt(np.mean(rr * rr))) if rr.shape[0] else float("nan"),
        "outlier_fraction": 1.0 - n_in / n_all,
        "min_frame_inlier_fraction": float(min(per)),
        "p5_frame_inlier_fraction": float(np.percentile(per, 5)),
        "fitted_frames": float(len(per)),
    }


CAPTURE_CONFIG: dict[str, object] = {
    "start_freq_ghz": 77.0,
    "idle_time_us": 429.0,
    "adc_start_time_us": 7.0,
    "ramp_end_time_us": 57.14,
    "freq_slope_mhz_per_us": 70.0,
    "num_adc_samples": 256,
    "sample_rate_ksps": 5209.0,
    "num_loops": 16,
    "frame_period_ms": 100.0,
    "max_range_fraction": 0.8,
    "usable_range_m": 10.0,
    "half_fov_deg": 90.0,
    "cfar_smallest_of": True,
    "peak_grouping": True,
}
"""``RadarParams`` overrides for the capture's configuration. The capture carries no CLI config; what
its bytes fix is matched by the SDK 3.x Visualizer profile (/work/shared/PROTOCOLS.md §2.3): the range
step (:data:`CAPTURE_RANGE_STEP_M`, 256 bins), the 1/32 angle grid, 100 ms frames (timeCpuCycles
advance 2.0e7 at 200 MHz), 16 Doppler bins (its one moving point reads -0.974 m/s, bin -8 of that
profile's 0.1217 m/s), CFAR 15 dB (its smallest SNR is 15.0 dB) with the SDK 3 example's CASO
averaging and peak grouping (``cfarCfg -1 0 2 8 4 3 0 15 1``), points up to 75.6 deg
(``aoaFovCfg -1 -90 90``) and 5.89 m (the profile's 0.8 x 11.15 m IF range is 8.9 m)."""


def calibration_room() -> tuple[FloatArray, FloatArray]:
    """Segments ``(M, 4)`` and circles ``(K, 3)`` of the room the model is compared in, for a sensor at
    the origin looking along +x: **a choice**, the capture's room being unknown. A 4.6 m x 4.0 m room
    (back wall 0.6 m behind the sensor, front wall at 4.0 m, side walls at y = +1.8 and -2.2 m), a
    desk edge, a cabinet and a crate (boxes) and six round objects (bins, chair columns, posts), sized and
    placed so that returns come from 0.3 to 4 m as the capture's do."""
    walls = [(-0.6, -2.2, 4.0, -2.2), (4.0, -2.2, 4.0, 1.8), (4.0, 1.8, -0.6, 1.8), (-0.6, 1.8, -0.6, -2.2)]

    def box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float, float, float]]:
        return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]

    segs = walls + box(0.45, -0.55, 0.75, -0.25) + box(2.3, 0.9, 2.9, 1.5) + box(3.0, -1.4, 3.3, -1.1)
    circles = [(0.3, -0.05, 0.04), (0.75, 1.25, 0.15), (2.6, -0.8, 0.12), (2.1, 0.3, 0.15), (3.3, 0.6, 0.2),
               (1.6, -1.5, 0.15)]
    return np.asarray(segs, dtype=np.float64), np.asarray(circles, dtype=np.float64)


def capture_params(**overrides: object) -> RadarParams:
    """``RadarParams`` in the capture's configuration (:data:`CAPTURE_CONFIG`), then ``overrides``."""
    return dataclasses.replace(RadarParams(), **{**CAPTURE_CONFIG, **overrides})  # type: ignore[arg-type]


def room_frames(params: RadarParams | None = None, n: int = 102, seed: int = 1) -> list[RadarPointCloud]:
    """``n`` frames of the model (``params``, default :func:`capture_params`) at rest at the origin of
    :func:`calibration_room`, looking along +x, from ``default_rng(seed)``: the model's side of the
    comparison with :data:`CAPTURE_STATS` (the capture has 102 frames)."""
    p = capture_params() if params is None else params
    m = RadarModel(p)
    seg, cir = calibration_room()
    scene = Scene.from_primitives(seg, cir)
    pose = np.array([-p.mount_x_m, -p.mount_y_m, 0.0])
    rng = np.random.default_rng(seed)
    return [m.frame(pose, np.zeros(3), scene, 0.1 * i, rng, i) for i in range(n)]


def model_stats(params: RadarParams | None = None, n: int = 102, seed: int = 1) -> dict[str, float]:
    """:func:`summarise` of :func:`room_frames` on the model's own range step and the 1/32 grid."""
    p = capture_params() if params is None else params
    return summarise(room_frames(p, n, seed), RadarModel(p).range_resolution_m, CAPTURE_U_STEP)


def moving_frames(
    params: RadarParams | None, course: str, n: int = 100, seed: int = 3, speed_mps: float = 0.3
) -> list[RadarPointCloud]:
    """``n`` frames of the model (``params``, default ``RadarParams()``) driving through the static
    shipped ``course`` from its start: 1 cm a frame along x, the heading its start's plus N(0, 0.2 rad),
    moving ``speed_mps`` along the heading; the moving-sensor, static-world case of
    :data:`HELD_OUT_EGO`."""
    from omniant.sim.course import load_course

    m = RadarModel(RadarParams() if params is None else params)
    c = load_course(course)
    scene = c.world(moving=False).scene_at(0.0)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        pose = c.start_pose.copy()
        pose[0] += 0.01 * i
        pose[2] += rng.normal(0.0, 0.2)
        twist = np.array([speed_mps * np.cos(pose[2]), speed_mps * np.sin(pose[2]), 0.0])
        out.append(m.frame(pose, twist, scene, 0.1 * i, rng, i))
    return out
