"""Telling an encoder that stopped counting from a wheel that stalled, and odometry without that encoder.

The wheel watch (``control.stops``) sees one thing in both cases: a driven wheel whose count does not
change while the other two count. The encoders and the commands cannot tell them apart: a stalled
wheel's shaft stands (the robot moves as the kinematics moves it with that wheel at rest), a stopped
encoder's wheel turns on (the robot moves as commanded). The LIDAR can: the world it sees moves
with the robot's true motion. Over the watch's window (from the last cycle the wheel counted, or the
last verdict, to now) the two counting wheels' increments ``dphi_j, dphi_k`` are measured and the
silent wheel's is one of two values,

- a **stall**: ``dphi_i = 0``;
- a **stopped encoder**: ``dphi_i`` = what its motor turned for the commands sent, by the nominal
  motor model (:class:`MotorPredictor`: thesis eq. 8, exact zero-order hold, the MD25's register
  and dead zone as ``robot.drive`` states them for the simulator too),

so each hypothesis is one robot motion (the odometry's own arc step, nominal kinematics), and the
scan taken now, moved back by that motion, must fall on the scan taken at the window's start
(:func:`scan_misfit`). This is projective scan matching, each point compared with the reference
scan's beam at its bearing, range against range, as in Diosi and Kleeman's polar scan matching
(IJRR 26(10), 2007), but with no search: two candidate motions, fixed by what the encoders measured,
are scored, and the better must win clearly (:func:`judge`: ``JUDGE_RATIO``, ``JUDGE_MARGIN_M``)
or the verdict is a stall, the old rule (the motors stand). Residuals are truncated at
``TRUNCATE_M`` so the movers, which moved between the scans, weigh no more than a wrong point.

Why a hypothesis test and not a full scan matcher for the odometry: one wheel turn of the EMG30
(0.029 m rim) moves the heading by ``r / (3 L)`` = 0.097 rad, so the two hypotheses differ by
about 0.1 rad and 2 cm over the 0.5 s window at the watch's 2 rad/s, far above the URG-04LX's
10 mm range noise; a 3-DOF matcher would need more points and a search and brings its own drift.

The degraded odometry (``control.stops``, ``stops.degraded_speed_scale``) then counts the silent
wheel by the same motor model: its count is the measured one plus the turn the model predicts
(rounded to whole counts from a cumulative angle, so rounding does not accumulate). Pure: arrays in,
numbers out; :class:`MotorPredictor` holds three motor states.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.linalg

from omniant.core.types import FloatArray, LaserScan
from omniant.robot.drive import quantise, quantiser
from omniant.robot.params import MotorParams

__all__ = [
    "JUDGE_MARGIN_M",
    "JUDGE_RATIO",
    "MIN_POINTS",
    "TRUNCATE_M",
    "MotorPredictor",
    "hold_matrix",
    "judge",
    "scan_misfit",
]

TRUNCATE_M = 0.1
"""A point's range residual counts at most this (m): ten times the URG-04LX's 10 mm accuracy (its
datasheet, to 1 m), so a point on a mover that walked on, or seen past an edge, weighs as a miss."""
JUDGE_RATIO = 0.5
"""A stopped encoder is judged only when its hypothesis' misfit is below this fraction of the stall's."""
JUDGE_MARGIN_M = 0.005
"""... and at least this much below it (m, mean residual): a window with too little motion to tell the
two apart (both misfits at the noise floor) is judged a stall."""
MIN_POINTS = 50
"""Fewer scan points that fall inside the reference scan than this: no verdict but a stall."""
NEIGHBOURS = 2
"""A point is compared with the reference beams within this many of its bearing's and the nearest
range counts: the association's error at edges and on surfaces seen at a grazing angle."""


@functools.lru_cache(maxsize=256)
def hold_matrix(motor: MotorParams, dt: float) -> FloatArray:
    """``expm(M dt)`` ``(4, 4)`` of :class:`MotorPredictor`'s augmented model, read-only, cached per
    ``(motor, dt)``.

    The loop's ``dt`` is a difference of its clock's times, so it takes a handful of values a few ulp
    around the period (ten distinct ones over a course-1 and a course-2 trial); each is computed once
    a process, not once a cycle (``scipy.linalg.expm`` costs 15 us alone and 10 ms when OpenBLAS's
    threads wait for a busy core). The same ``dt`` gives the same matrix as an uncached call, so the
    cache changes no bit."""
    m = np.zeros((4, 4))
    m[0, :] = (motor.a11, motor.a12, 0.0, motor.b1)
    m[1, :] = (motor.a21, motor.a22, 0.0, 0.0)
    m[2, 1] = 1.0
    e: FloatArray = np.asarray(scipy.linalg.expm(m * dt), dtype=np.float64)
    e.setflags(write=False)
    return e


class MotorPredictor:
    """The nominal EMG30 model of three wheels (thesis eq. 8, state ``[i, omega]`` each), driven by the
    commands sent: :meth:`advance` holds a command ``(3,)`` rad/s for ``dt`` and returns the angle
    each shaft turned (rad). Exact zero-order hold of ``z = [i, omega, phi, V]``,
    ``z' = [[a11, a12, 0, b1], [a21, a22, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0]] z``, by ``expm``
    (:func:`hold_matrix`, cached per ``dt``)."""

    def __init__(self, motor: MotorParams) -> None:
        self.motor = motor
        self._q = quantiser(motor)  # the MD25's command path (robot.drive), the simulator's too
        self._i = [0.0, 0.0, 0.0]  # per wheel: armature current (A)
        self._w = [0.0, 0.0, 0.0]  # per wheel: shaft speed (rad/s)

    @property
    def state(self) -> FloatArray:
        """``(3, 2)``: per wheel ``[i (A), omega (rad/s)]``."""
        return np.array([self._i, self._w], dtype=np.float64).T.copy()

    def advance(self, omega_cmd: FloatArray, dt: float) -> FloatArray:
        """Hold ``omega_cmd`` ``(3,)`` for ``dt`` s; the angles turned ``(3,)`` rad. Scalar arithmetic
        per wheel, in the order of the matrix rows (``e[2, 0] i + e[2, 1] omega + e[2, 3] V``): the
        same IEEE operations as the row-times-array code before, so the same bits, at a tenth of its
        calls (``tests/control/test_wheel_judge.py`` holds it to that code)."""
        if dt <= 0.0:
            return np.zeros(3)
        e00, e01, e03, e10, e11, e13, e20, e21, e23 = _hold_entries(self.motor, dt)
        q = self._q
        turned = [0.0, 0.0, 0.0]
        cur, spd = self._i, self._w
        for j, w_cmd in enumerate(np.asarray(omega_cmd, dtype=np.float64).reshape(3).tolist()):
            v = quantise(w_cmd, q)
            i, w = cur[j], spd[j]
            turned[j] = e20 * i + e21 * w + e23 * v
            cur[j] = e00 * i + e01 * w + e03 * v
            spd[j] = e10 * i + e11 * w + e13 * v
        return np.array(turned)


@functools.lru_cache(maxsize=256)
def _hold_entries(motor: MotorParams, dt: float) -> tuple[float, ...]:
    """The nine entries of :func:`hold_matrix` the predictor reads (rows 0-2, columns 0, 1, 3), as
    Python floats: the same values, read without a numpy scalar each."""
    e = hold_matrix(motor, dt)
    return tuple(float(e[r, c]) for r in (0, 1, 2) for c in (0, 1, 3))


def _points(scan: LaserScan) -> FloatArray:
    """The scan's returns ``(N, 2)`` in its sensor frame (finite ranges within its limits)."""
    r = np.asarray(scan.ranges, dtype=np.float64)
    a = scan.angles
    ok = np.isfinite(r) & (r >= scan.range_min) & (r <= scan.range_max)
    return np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])], axis=1)


def scan_misfit(ref: LaserScan, cur: LaserScan, mount: FloatArray, motions: FloatArray) -> FloatArray:
    """How badly ``cur`` falls on ``ref`` for each candidate robot motion: ``(K,)`` mean truncated
    range residuals (m), NaN where fewer than ``MIN_POINTS`` points compare.

    ``motions (K, 3)``: the robot's pose at ``cur`` in its frame at ``ref``, ``[dx, dy, dtheta]``;
    ``mount (3,)``: the LIDAR's pose ``[x, y, yaw]`` in the robot frame. Each point of ``cur`` goes
    sensor -> robot (now) -> robot (then) -> sensor (then); its bearing picks ``ref``'s nearest beam,
    and ``min(|its range - that beam's range|, TRUNCATE_M)`` is its residual; points outside
    ``ref``'s field of view or on a beam without a return do not compare."""
    mx, my, myaw = (float(v) for v in np.asarray(mount, dtype=np.float64).reshape(3))
    p = _points(cur)
    cm, sm = math.cos(myaw), math.sin(myaw)
    rx, ry = cm * p[:, 0] - sm * p[:, 1] + mx, sm * p[:, 0] + cm * p[:, 1] + my  # robot frame, now
    ref_r = np.asarray(ref.ranges, dtype=np.float64)
    ref_ok = np.isfinite(ref_r) & (ref_r >= ref.range_min) & (ref_r <= ref.range_max)
    n = ref_r.shape[0]
    out = np.full(len(motions), np.nan)
    for k, (dx, dy, dth) in enumerate(np.asarray(motions, dtype=np.float64).reshape(-1, 3).tolist()):
        c, s = math.cos(dth), math.sin(dth)
        qx, qy = c * rx - s * ry + dx - mx, s * rx + c * ry + dy - my  # robot frame then, less the mount
        sx, sy = cm * qx + sm * qy, -sm * qx + cm * qy  # sensor frame then
        j = np.rint((np.arctan2(sy, sx) - ref.angle_min) / ref.angle_increment).astype(np.int64)
        inside = (j >= 0) & (j < n)
        j = np.where(inside, j, 0)
        use = inside & ref_ok[j]
        if int(use.sum()) < MIN_POINTS:
            continue
        rho, ju = np.hypot(sx[use], sy[use]), j[use]
        res = np.full(rho.shape, np.inf)
        for d in range(-NEIGHBOURS, NEIGHBOURS + 1):  # the nearest of the beams around the bearing
            jd = np.clip(ju + d, 0, n - 1)
            res = np.minimum(res, np.where(ref_ok[jd], np.abs(rho - ref_r[jd]), np.inf))
        out[k] = float(np.minimum(res, TRUNCATE_M).mean())
    return out


def judge(stall_misfit: float, encoder_misfit: float) -> bool:
    """True when the scans say the encoder stopped (its hypothesis fits clearly better, module
    docstring); False (a stall: stop) otherwise, and whenever either misfit is unknown (NaN)."""
    if not (math.isfinite(stall_misfit) and math.isfinite(encoder_misfit)):
        return False
    return encoder_misfit < JUDGE_RATIO * stall_misfit and stall_misfit - encoder_misfit >= JUDGE_MARGIN_M
