"""LIDAR obstacle detection: valid returns, range gate, sensor-to-robot transform.

Every function keeps the beam order of the scan, so consecutive output points come from
consecutive valid beams; ``clustering.cluster_points(..., ordered=True)`` relies on that.

Frames: the sensor frame has x along the sensor's 0 rad beam and y to its left (REP 103); the
robot frame has x forward and y left. The sensor's pose in the robot frame is ``mount_pose =
[x, y, yaw]``.

``detect_lidar`` runs as a compiled kernel (``detection_kernels``, loaded on first use) on the
beams' cosines and sines, which ``beam_trig`` computes once per scan geometry.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.types import BoolArray, FloatArray, LaserScan
from omniant.perception.params import DetectionParams

_TRIG: dict[tuple[float, ...], tuple[FloatArray, FloatArray]] = {}
_TRIG_SIZE = 16


def beam_trig(scan: LaserScan, yaw: float | None = None) -> tuple[FloatArray, FloatArray]:
    """``cos a``, ``sin a`` ``(N,)`` of every beam, ``a = angle_min + angle_increment * i`` (``+ yaw``
    if given), computed by numpy once per scan geometry and kept (read-only) for the next scans
    (the same numbers: ``np.cos`` of the same angles)."""
    n = int(scan.ranges.shape[0])
    a0, inc = float(scan.angle_min), float(scan.angle_increment)
    # the signs keep -0.0 apart from 0.0 (equal as keys), whose sums may differ in sign
    sign = math.copysign(1.0, a0) + 2.0 * math.copysign(1.0, inc)
    key = (
        (a0, inc, float(n), sign) if yaw is None else (a0, inc, float(n), sign, yaw, math.copysign(1.0, yaw))
    )
    hit = _TRIG.get(key)
    if hit is None:
        a = scan.angle_min + scan.angle_increment * np.arange(n)
        if yaw is not None:
            a = a + yaw
        c, s = np.cos(a), np.sin(a)
        c.flags.writeable = s.flags.writeable = False
        if len(_TRIG) >= _TRIG_SIZE:
            _TRIG.clear()
        hit = _TRIG[key] = (c, s)
    return hit


def _valid_mask(scan: LaserScan, gate: float) -> BoolArray:
    r = scan.ranges
    upper = min(scan.range_max, gate)
    with np.errstate(invalid="ignore"):  # some NumPy builds flag nan comparisons as invalid
        # nan fails every comparison and +inf fails a finite upper bound: REP 117 non-returns drop out.
        mask: BoolArray = r >= scan.range_min
        mask &= r <= upper
    if not math.isfinite(upper):
        mask &= np.isfinite(r)
    return mask


def _points(scan: LaserScan, mask: BoolArray, x0: float = 0.0, y0: float = 0.0) -> FloatArray:
    """``(N, 2)`` points ``r_i [cos a_i, sin a_i] + [x0, y0]`` of the beams in ``mask``."""
    idx = mask.nonzero()[0]
    a = scan.angle_min + scan.angle_increment * idx
    r = scan.ranges.take(idx)
    out = np.empty((idx.shape[0], 2), dtype=np.float64)
    col = np.cos(a)
    col *= r
    if x0 != 0.0:
        col += x0
    out[:, 0] = col
    np.sin(a, out=col)
    col *= r
    if y0 != 0.0:
        col += y0
    out[:, 1] = col
    return out


def scan_points(scan: LaserScan) -> FloatArray:
    """Sensor-frame points of the valid beams, in beam order.

    A beam ``i`` is valid if its range is finite and inside ``[range_min, range_max]``
    (``LaserScan.valid``); its point is ``r_i [cos a_i, sin a_i]`` with ``a_i = angle_min + i *
    angle_increment``. Returns ``(N, 2)``, ``N`` = number of valid beams.
    """
    return _points(scan, _valid_mask(scan, math.inf))


def to_robot_frame(points: FloatArray, mount_pose: FloatArray) -> FloatArray:
    """Map sensor-frame points ``(N, 2)`` to the robot frame: ``p_robot = R(yaw) p + [x, y]``.

    ``mount_pose`` is the sensor's pose ``(3,)`` ``[x, y, yaw]`` in the robot frame and ``R`` the
    counter-clockwise rotation. Returns a new ``(N, 2)`` array.
    """
    x, y, yaw = float(mount_pose[0]), float(mount_pose[1]), float(mount_pose[2])
    p = np.asarray(points, dtype=np.float64)
    if yaw == 0.0:
        shifted: FloatArray = p + np.array([x, y])
        return shifted
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.empty_like(p)
    out[:, 0] = c * p[:, 0] - s * p[:, 1] + x
    out[:, 1] = s * p[:, 0] + c * p[:, 1] + y
    return out


def median_ranges(ranges: FloatArray, window: int) -> FloatArray:
    """The running median of ``ranges`` over ``window`` (odd) neighbouring beams, the scan's ends
    repeating their end beams, as ``scipy.ndimage.median_filter`` with mode ``nearest`` gives it (the
    test's twin; here a compiled kernel, ``detection_kernels.median_ranges``: scipy's call costs
    about 0.2 ms a scan, the kernel a few microseconds). ``nan`` (a beam in error) counts as ``inf``
    (no return), so it is filled in where its neighbours hit a surface."""
    from omniant.perception import detection_kernels

    r = np.ascontiguousarray(ranges, dtype=np.float64)
    out: FloatArray = np.empty_like(r)
    detection_kernels.median_ranges(r, int(window), out)
    return out


def _masked(scan: LaserScan, sectors_deg: tuple[float, ...]) -> BoolArray:
    """``(N,)`` the beams whose sensor-frame bearings (wrapped to [-180, 180) deg) lie in a sector
    ``[from, to]`` of ``sectors_deg`` (flat pairs), kept per scan geometry (read-only)."""
    n = int(scan.ranges.shape[0])
    key = (float(scan.angle_min), float(scan.angle_increment), n, sectors_deg)
    hit = _MASKS.get(key)
    if hit is None:
        deg = np.degrees(scan.angle_min + scan.angle_increment * np.arange(n))
        deg = (deg + 180.0) % 360.0 - 180.0
        hit = np.zeros(n, dtype=np.bool_)
        for lo, hi in zip(sectors_deg[::2], sectors_deg[1::2], strict=True):
            hit |= (deg >= lo) & (deg <= hi)
        hit.flags.writeable = False
        if len(_MASKS) >= _TRIG_SIZE:
            _MASKS.clear()
        _MASKS[key] = hit
    return hit


_MASKS: dict[tuple[float, float, int, tuple[float, ...]], BoolArray] = {}


def clean_scan(scan: LaserScan, params: DetectionParams) -> LaserScan:
    """``scan`` with the beams no obstacle reading should use made errors (``nan``): those in
    ``params.mask_sectors_deg`` (the robot's own body), then, with ``isolated_jump_m`` or
    ``isolated_jump_per_m`` above 0, the isolated ones (``detection_kernels.drop_isolated``: a single
    spurious return, a mixed pixel between two surfaces). ``scan`` itself when neither is set (the
    same object: nothing changes, bit for bit). The controller reads the cleaned scan everywhere
    (detection, grid, tracker)."""
    if not params.cleans:
        return scan
    r = np.array(scan.ranges, dtype=np.float64)
    if params.mask_sectors_deg:
        r[_masked(scan, params.mask_sectors_deg)] = np.nan
    if params.isolated_jump_m > 0.0 or params.isolated_jump_per_m > 0.0:
        from omniant.perception import detection_kernels

        out = np.empty_like(r)
        detection_kernels.drop_isolated(r, params.isolated_jump_m, params.isolated_jump_per_m, out)
        r = out
    return scan.with_ranges(r)


def detect_lidar(scan: LaserScan, mount_pose: FloatArray, params: DetectionParams) -> FloatArray:
    """Robot-frame obstacle points: valid beams with ``range <= params.range_gate_m``, in beam order
    (after :func:`median_ranges` when ``params.median_beams > 1``).

    The gate applies to the raw beam range, i.e. the distance from the **sensor** origin (1 m by
    default, the thesis' detection range), not from the robot centre. Returns ``(N, 2)``. The body
    mask and the isolated-beam rule are :func:`clean_scan`'s, applied once before (the controller
    does, for every reader of the scan).
    """
    from omniant.perception import detection_kernels  # first use: compiles or loads numba's cache

    r = np.ascontiguousarray(scan.ranges, dtype=np.float64)
    if params.median_beams > 1:  # median_ranges, its kernel called here directly
        med: FloatArray = np.empty_like(r)
        detection_kernels.median_ranges(r, int(params.median_beams), med)
        r = med
    cos_a, sin_a = beam_trig(scan)
    x, y, yaw = float(mount_pose[0]), float(mount_pose[1]), float(mount_pose[2])
    turn = yaw != 0.0  # the usual mounting (yaw 0) only shifts
    c, s = (math.cos(yaw), math.sin(yaw)) if turn else (1.0, 0.0)
    upper = min(scan.range_max, params.range_gate_m)
    out: FloatArray = np.empty((r.shape[0], 2))
    k = detection_kernels.detect_points(
        r, cos_a, sin_a, float(scan.range_min), float(upper), x, y, turn, c, s, out
    )
    return out[:k]
