"""The RADAR model against the real capture (docs/sensors.md, "Calibration against the real capture").

The capture's statistics are constants (``radar_stats.CAPTURE_STATS``), so the model's check runs
everywhere; where ``../shared/data`` is present, a test re-measures the constants from the capture,
decoded by the project's own driver. The moving-sensor statistics come from the issue's held-out
dataset (``radar_stats.HELD_OUT_EGO``): the model is checked against them on course 1 and 2.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from omniant.core.types import RadarPointCloud
from omniant.sim import radar_stats as rs
from omniant.sim.radar import RadarModel, RadarParams

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "radar"
CAPTURE = DATA / "xwr16xx_processed_stream_2020_06_23T14_48_29_159.dat"
STATIC = DATA / "xwr16xx_processed_stream_2020_06_26T08_39_03_999.dat"

TOLERANCES: dict[str, tuple[float, float]] = {
    "points_min": (-4.0, 2.0),
    "points_median": (-4.0, 2.0),
    "points_max": (-4.0, 3.0),
    "snr_min_db": (-0.5, 1.0),
    "snr_p25_db": (-2.0, 4.5),
    "snr_median_db": (-2.0, 3.0),
    "snr_p75_db": (-2.0, 4.0),
    "snr_max_db": (-5.0, 5.0),
    "doppler_nonzero_fraction": (-0.001, 0.01),
    "clutter_fraction": (-0.0194, 0.04),
    "persistence_next_frame": (-0.05, 0.06),
    "range_spread_bins": (-0.05, 0.3),
    "u_spread_bins": (-0.2, 0.5),
    "snr_spread_db": (-0.3, 0.3),
    "cell_pair_fraction": (-0.1, 0.15),
}
"""Allowed ``model - real`` per statistic of the sensor at rest (docs/sensors.md gives the table and
why each is as wide as it is: the room is a choice, the capture's is unknown)."""

HELD_OUT_TOLERANCES: dict[str, tuple[float, float]] = {
    "residual_rms_mps": (-0.008, 0.008),
    "outlier_fraction": (-0.025, 0.025),
}
"""Allowed ``model - held-out`` of the ego-velocity fit of a moving sensor in a static world."""


def _capture_frames(path: Path) -> tuple[list[RadarPointCloud], list[np.ndarray]]:
    from omniant.drivers.mmwave import FrameParser

    frames = FrameParser().feed(path.read_bytes())
    return [f.to_point_cloud(0.1 * i) for i, f in enumerate(frames)], [f.noise_db for f in frames]


def _room_frames(params: RadarParams, n: int = 102) -> tuple[RadarModel, list[RadarPointCloud]]:
    return RadarModel(params), rs.room_frames(params, n)


capture_params = rs.capture_params


def _outside(stats: dict[str, float]) -> list[str]:
    bad = []
    for k, (lo, hi) in TOLERANCES.items():
        d = stats[k] - rs.CAPTURE_STATS[k]
        if not lo <= d <= hi:
            bad.append(f"{k}: model {stats[k]:.4g} vs real {rs.CAPTURE_STATS[k]:.4g}")
    return bad


@pytest.mark.skipif(not CAPTURE.exists(), reason=f"the real capture is not here ({CAPTURE})")
def test_the_constants_are_the_capture_s_statistics() -> None:
    frames, noise = _capture_frames(CAPTURE)
    got = rs.summarise(frames, rs.CAPTURE_RANGE_STEP_M, rs.CAPTURE_U_STEP)
    got["noise_median_db"] = float(np.median(np.concatenate(noise)))
    assert set(got) == set(rs.CAPTURE_STATS)
    for k, v in rs.CAPTURE_STATS.items():
        assert got[k] == pytest.approx(v, rel=1e-3, abs=1e-4), k
    # the grids the constants assume: ranges on the range step, sin(az) on the 1/32 grid, z = 0
    r = np.concatenate([rs.ranges(f) for f in frames])
    k = r / rs.CAPTURE_RANGE_STEP_M
    assert np.abs(k - np.rint(k)).max() < 1e-3
    u = np.concatenate([f.points[:, 1] for f in frames]) / r
    assert np.abs(u * 32 - np.rint(u * 32)).max() < 1e-4
    assert all((f.points[:, 2] == 0).all() for f in frames)
    # at rest, the ego-velocity fit finds no motion
    ego = rs.ego_stats(frames)
    assert ego["residual_rms_mps"] == 0.0 and ego["outlier_fraction"] < 0.002


@pytest.mark.skipif(not STATIC.exists(), reason=f"the real capture is not here ({STATIC})")
def test_the_second_capture_gives_the_same_range_step_and_a_leakage_noise_rising_near_the_sensor() -> None:
    frames, noise = _capture_frames(STATIC)
    r = np.concatenate([rs.ranges(f) for f in frames])
    k = r / rs.CAPTURE_RANGE_STEP_M
    assert np.abs(k - np.rint(k)).max() < 1e-3
    nz = np.concatenate(noise)
    near, far = nz[r < 0.4], nz[r > 1.0]
    assert np.median(near) > np.median(far) + 25.0  # the leakage the model's noise_rise_db carries
    m = RadarModel(capture_params())
    from omniant.sim.radar import Reflectors

    rise = m.noise_rise_db(Reflectors(np.zeros(2, np.int64), np.array([0.305, 1.091]), np.zeros(2),
                                      np.zeros(2), np.zeros(2), np.zeros(2, np.int64), np.zeros(2)))
    assert rise[0] - rise[1] == pytest.approx(np.median(near) - np.median(far), abs=6.0)


def test_model_in_the_capture_configuration_matches_the_capture() -> None:
    m, frames = _room_frames(capture_params())
    assert m.range_resolution_m == pytest.approx(rs.CAPTURE_RANGE_STEP_M, rel=2e-3)
    assert m.velocity_resolution_mps * 8 == pytest.approx(0.974, rel=2e-3)
    stats = rs.summarise(frames, m.range_resolution_m, rs.CAPTURE_U_STEP)
    assert not _outside(stats), _outside(stats)


def test_the_tolerances_reject_the_uncalibrated_model() -> None:
    # the model as it was before the calibration (one point per range x angle x Doppler cell, no CFAR
    # rise, 2 dB fluctuation, 0.25-bin range and 0.05 sin-az noise) falls outside them
    old = capture_params(
        cfar_window_bins=0, leakage_noise_db=-60.0, peak_grouping=False, multi_obj_beamforming=0.0,
        incidence_exponent=0.0, snr_spread_db=2.0, range_noise_fraction=0.25, angle_noise_fraction=0.2,
        angle_crb_factor=0.0, clutter_rate_per_frame=0.5, clutter_doppler_sigma_mps=0.05,
    )  # fmt: skip
    m, frames = _room_frames(old, n=40)
    bad = _outside(rs.summarise(frames, m.range_resolution_m, rs.CAPTURE_U_STEP))
    assert len(bad) >= 5, bad


def _moving_frames(params: RadarParams, course: str) -> list[RadarPointCloud]:
    return rs.moving_frames(params, course)


@pytest.mark.parametrize("course", ["course1", "course2"])
def test_moving_sensor_ego_fit_matches_the_held_out_dataset(course: str) -> None:
    got = rs.ego_stats(_moving_frames(RadarParams(), course))
    for k, (lo, hi) in HELD_OUT_TOLERANCES.items():
        assert lo <= got[k] - rs.HELD_OUT_EGO[k] <= hi, (k, got[k])
    # without the multipath term the outliers vanish: the check can fail
    clean = rs.ego_stats(_moving_frames(RadarParams(multipath_doppler_prob=0.0), course))
    assert clean["outlier_fraction"] < rs.HELD_OUT_EGO["outlier_fraction"] + HELD_OUT_TOLERANCES[
        "outlier_fraction"][0]


def test_ego_fit_recovers_a_known_velocity_and_rejects_outliers() -> None:
    az = np.linspace(-1.0, 1.0, 20)
    pts = np.stack((2 * np.cos(az), 2 * np.sin(az), np.zeros(20)), axis=1)
    v = np.array([0.3, -0.1])
    dop = -(v[0] * np.cos(az) + v[1] * np.sin(az))
    dop[[3, 11]] += 0.5
    fit = rs.fit_ego_velocity(RadarPointCloud(0.0, "radar", pts, dop, np.full(20, 20.0)))
    assert fit is not None
    np.testing.assert_allclose(fit.velocity, v, atol=1e-9)
    assert np.flatnonzero(~fit.inlier).tolist() == [3, 11]
    assert rs.fit_ego_velocity(RadarPointCloud(0.0, "radar", pts[:2], dop[:2], np.ones(2))) is None
