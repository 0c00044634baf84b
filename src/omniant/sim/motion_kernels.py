"""The compiled kernel of :meth:`omniant.sim.motion.MotionBatch.positions_xy`: where every moving
obstacle's origin is at each of ``n`` times, in one call.

Imported on first use (``omniant.core.jit``). Its numpy twins are the motions' own
``positions_xy`` (:class:`~omniant.sim.motion.PathMotion`, ``TrajectoryMotion``, ``Lifetime``);
``tests/sim/test_motion_kernels.py`` holds the batch equal to them, bit for bit, on seeded random
motions and times (before the start, on knots, past the end, across lifetimes), and breaks the
kernel to see the difference. Bit for bit because each step is the numpy code's IEEE operation in
its order: ``np.maximum`` / ``np.minimum`` / ``np.fmod`` as scalars, and :func:`interp` is
``np.interp``'s algorithm (numpy's ``arr_interp``: the interval by binary search, ``fp[j]`` on a
knot and at the last one, ``slope * (x - xp[j]) + fp[j]`` with the slope formed as numpy forms it,
and numpy's fallbacks when that is not a number).

A motion is one row of ``params`` ``(K, 10)``: ``kind`` (0 path, 1 trajectory), ``t0``, ``speed``,
``bounce`` (0 loop, 1 bounce), ``L`` (a path's length), ``one_leg`` (a one-leg bounce, computed as
``p0 + s u``), ``ux, uy`` (its direction), ``appear``, ``leave`` (a lifetime; ``-inf``, ``inf``
without one); its knots (a path's cumulative arc lengths or a trajectory's times) and their
``x``, ``y`` are ``knots[a:b]``, ``xs[a:b]``, ``ys[a:b]`` with ``a, b = offsets[k], offsets[k + 1]``.
"""

from __future__ import annotations

import numpy as np

from omniant.core.jit import njit


@njit
def interp(x: float, xp: np.ndarray, fp: np.ndarray, a: int, b: int) -> float:
    """``np.interp(x, xp[a:b], fp[a:b])`` for one finite ``x`` (``b - a >= 1`` increasing knots)."""
    last = b - 1
    if x > xp[last]:
        return float(fp[last])
    if x < xp[a]:
        return float(fp[a])
    lo, hi = a, b  # the last j with xp[j] <= x
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    j = lo
    if j == last or xp[j] == x:
        return float(fp[j])
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    res = slope * (x - xp[j]) + fp[j]
    if res != res:
        res = slope * (x - xp[j + 1]) + fp[j + 1]
        if res != res and fp[j] == fp[j + 1]:
            res = fp[j]
    return float(res)


@njit
def positions(
    times: np.ndarray,
    params: np.ndarray,
    offsets: np.ndarray,
    knots: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    parked_x: float,
    parked_y: float,
    out_x: np.ndarray,
    out_y: np.ndarray,
) -> None:
    """``out_x[k, i]``, ``out_y[k, i]``: motion ``k``'s origin at ``times[i]`` (see the module doc)."""
    n = times.shape[0]
    for k in range(params.shape[0]):
        kind, t0, speed, bounce = params[k, 0], params[k, 1], params[k, 2], params[k, 3]
        length, one_leg, ux, uy = params[k, 4], params[k, 5], params[k, 6], params[k, 7]
        appear, leave = params[k, 8], params[k, 9]
        a, b = offsets[k], offsets[k + 1]
        for i in range(n):
            t = times[i]
            if t < appear or t >= leave:
                out_x[k, i] = parked_x
                out_y[k, i] = parked_y
                continue
            if kind == 1.0:
                out_x[k, i] = interp(t, knots, xs, a, b)
                out_y[k, i] = interp(t, knots, ys, a, b)
                continue
            s = t - t0
            s = s if (s >= 0.0 or s != s) else 0.0  # np.maximum(s, 0)
            s *= speed
            s = np.fmod(s, 2.0 * length if bounce == 1.0 else length)
            if bounce == 1.0:
                back = 2.0 * length - s
                s = s if (s <= back or s != s) else back  # np.minimum(s, 2L - s)
                if one_leg == 1.0:
                    x = s * ux
                    x += xs[a]
                    y = s * uy
                    y += ys[a]
                    out_x[k, i] = x
                    out_y[k, i] = y
                    continue
            out_x[k, i] = interp(s, knots, xs, a, b)
            out_y[k, i] = interp(s, knots, ys, a, b)
