"""The numpy twin of ``omniant.perception.tracking.Tracker``: the tracker before its compiled kernels
(``tracking_kernels``), kept here verbatim as the reference the kernels are held to bit for bit in
``test_tracking_kernels.py``, with the rules added since the same way in both: tracks out of the
view are coasted (``max_coast_misses``), and a track without a cluster keeps its ``moving``."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from omniant.core.sensors import SensorFov, in_view
from omniant.core.types import BoolArray, Clusters, FloatArray, IntArray
from omniant.perception.radar import RadarDetections
from omniant.perception.tracking import Source, TrackerParams, Tracks

_INFEASIBLE = 1e12


class ReferenceTracker:
    """The tracker as it was before its kernels (``omniant.perception.tracking``), verbatim."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self._next_id = 0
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
        self._hit = np.zeros(0, dtype=np.bool_)
        self._t: float | None = None

    # ------------------------------------------------------------------ the steps
    def _predict(self, dt: float) -> None:
        if dt <= 0.0 or self._x.shape[0] == 0:
            return
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q = self.params.accel_sigma_mps2**2
        a, b, c = dt**4 / 4.0 * q, dt**3 / 2.0 * q, dt**2 * q
        qm = np.array([[a, 0, b, 0], [0, a, 0, b], [b, 0, c, 0], [0, b, 0, c]])
        self._x = self._x @ f.T
        self._p = f @ self._p @ f.T + qm

    def _gate(self, z: FloatArray, sigma: float) -> FloatArray:
        """Squared Mahalanobis distances ``(T, M)`` of world points ``z`` to the tracks' positions."""
        s = self._p[:, :2, :2] + (sigma * sigma) * np.eye(2)
        inv = np.linalg.inv(s)
        nu = z[None, :, :] - self._x[:, None, :2]
        d2: FloatArray = np.einsum("tmi,tij,tmj->tm", nu, inv, nu)
        return d2

    def _kalman(self, rows: IntArray, h: FloatArray, nu: FloatArray, r: FloatArray) -> None:
        """The Kalman update of tracks ``rows`` (n,) with measurement matrices ``h`` (n, m, 4),
        innovations ``nu`` (n, m) and noise ``r`` (m, m), the covariance in Joseph form."""
        p = self._p[rows]
        ph = p @ np.transpose(h, (0, 2, 1))
        k = ph @ np.linalg.inv(h @ ph + r)
        self._x[rows] += np.einsum("nij,nj->ni", k, nu)
        i_kh = np.eye(4)[None] - k @ h
        self._p[rows] = i_kh @ p @ np.transpose(i_kh, (0, 2, 1)) + k @ r @ np.transpose(k, (0, 2, 1))

    def _update_position(self, rows: IntArray, z: FloatArray, sigma: float) -> None:
        h = np.broadcast_to(np.eye(2, 4), (len(rows), 2, 4))
        self._kalman(rows, h, z - self._x[rows, :2], (sigma * sigma) * np.eye(2))

    def _update_radial(self, rows: IntArray, u: FloatArray, vr: FloatArray) -> None:
        h = np.zeros((len(rows), 1, 4))
        h[:, 0, 2:] = u
        nu = vr - np.einsum("ni,ni->n", h[:, 0], self._x[rows])
        self._kalman(rows, h, nu[:, None], np.array([[self.params.radial_sigma_mps**2]]))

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
        the tracks whose gate they fall in. Returns every track after the update."""
        p = self.params
        if self._t is not None and t_s < self._t:
            raise ValueError(f"tracker time went back: {t_s} s after {self._t} s")
        self._predict(0.0 if self._t is None else t_s - self._t)
        self._t = t_s
        n_seen = self._x.shape[0]
        seen = np.ones(n_seen, dtype=np.bool_) if view is None else in_view(self._x[:, :2], pose, view)
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        c, s = math.cos(th), math.sin(th)
        rot = np.array([[c, -s], [s, c]])
        sigma = p.lidar_sigma_m if source == "lidar" else p.radar_sigma_m
        z = clusters.centroid @ rot.T + np.array([x, y])
        n_tracks, n_z = self._x.shape[0], z.shape[0]
        hit = np.zeros(n_tracks, dtype=np.bool_)
        used = np.zeros(n_z, dtype=np.bool_)
        if n_tracks and n_z:
            d2 = self._gate(z, sigma)
            cost = np.where(d2 <= p.gate_chi2, d2, _INFEASIBLE)
            ti, zi = linear_sum_assignment(cost)
            ok = cost[ti, zi] < _INFEASIBLE
            ti, zi = ti[ok], zi[ok]
            if ti.size:
                self._update_position(ti, z[zi], sigma)
                self._radius[ti] = clusters.radius[zi]
                hit[ti] = True
                used[zi] = True
        if detections is not None and len(detections) and n_tracks:
            self._radial(detections, rot, np.array([x, y]))
        self._age += 1
        self._hits += hit
        self._misses = np.where(hit, 0, self._misses + 1)
        self._confirmed |= self._hits >= p.confirm_hits
        hopeless = ~self._confirmed & (self._age - self._hits > p.confirm_window - p.confirm_hits)
        coasted = self._misses >= p.max_coast_misses
        lost = self._confirmed & (self._misses >= p.max_misses) & (seen | coasted)
        self._hit = hit
        self._keep(~(hopeless | lost))
        self._birth(z[~used], clusters.radius[~used], sigma)
        v = self._x[:, 2:]
        pv = self._p[:, 2:, 2:]
        speed = np.hypot(v[:, 0], v[:, 1])
        sig = np.einsum("ni,nij,nj->n", v, np.linalg.inv(pv), v) if v.shape[0] else np.zeros(0)
        stays = self._moving & (sig > self.params.moving_hold_chi2)  # hysteresis
        turns = sig > self.params.gate_chi2
        fresh = self._confirmed & (speed > self.params.moving_speed_mps) & (turns | stays)
        self._moving = np.where(self._hit, fresh, self._moving)
        return self.tracks()

    def _radial(self, det: RadarDetections, rot: FloatArray, origin: FloatArray) -> None:
        """Each detection in a track's position gate: its radial velocity unwrapped to the interval
        nearest the track's prediction (``radar_unambiguous_mps``), kept if its innovation passes the
        1-degree gate; a track's kept detections are averaged into one measurement."""
        p = self.params
        pts = det.points @ rot.T + origin
        d2 = self._gate(pts, p.radar_sigma_m)
        d2 = np.where(d2 <= p.gate_chi2, d2, np.inf)
        best = d2.argmin(axis=0)
        ok = np.isfinite(d2[best, np.arange(pts.shape[0])])
        if not ok.any():
            return
        tgt = best[ok]
        los = det.los[ok] @ rot.T
        vr = det.radial_velocity[ok]
        v = self._x[tgt, 2:]
        pred = np.einsum("ni,ni->n", los, v)
        var = np.einsum("ni,nij,nj->n", los, self._p[tgt, 2:, 2:], los)
        keep = np.ones(tgt.shape[0], dtype=np.bool_)
        if p.radar_unambiguous_mps > 0.0:  # Doppler aliasing: the measurement is known modulo 2 V
            span = 2.0 * p.radar_unambiguous_mps
            vr = vr + span * np.round((pred - vr) / span)
            keep = 3.0 * np.sqrt(var) < p.radar_unambiguous_mps  # the prediction must tell which
        s = var + p.radial_sigma_mps**2
        keep &= (vr - pred) ** 2 <= p.radial_gate_chi2 * s
        if not keep.any():
            return
        tgt, los, vr = tgt[keep], los[keep], vr[keep]
        n = self._x.shape[0]
        cnt = np.bincount(tgt, minlength=n).astype(np.float64)
        rows = np.flatnonzero(cnt)
        ux = np.bincount(tgt, weights=los[:, 0], minlength=n)[rows]
        uy = np.bincount(tgt, weights=los[:, 1], minlength=n)[rows]
        norm = np.hypot(ux, uy)
        good = norm > 1e-9
        rows, ux, uy, norm = rows[good], ux[good], uy[good], norm[good]
        mean_vr = np.bincount(tgt, weights=vr, minlength=n)[rows] / cnt[rows]
        self._update_radial(rows, np.column_stack((ux / norm, uy / norm)), mean_vr)

    def _keep(self, keep: BoolArray) -> None:
        self._x, self._p, self._id = self._x[keep], self._p[keep], self._id[keep]
        self._radius, self._confirmed = self._radius[keep], self._confirmed[keep]
        self._hits, self._misses, self._age = self._hits[keep], self._misses[keep], self._age[keep]
        self._moving, self._hit = self._moving[keep], self._hit[keep]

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
        self._moving = np.concatenate((self._moving, np.zeros(m, dtype=np.bool_)))
        self._hit = np.concatenate((self._hit, np.ones(m, dtype=np.bool_)))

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
