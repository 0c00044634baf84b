"""Compiled kernels of the tracker (``omniant.perception.tracking.Tracker``): prediction, gating,
the Kalman updates (positions and RADAR radial velocities) and track management.

Imported on first use (``omniant.core.jit``). The numpy reference twin (the tracker before these
kernels) is ``tests/perception/reference_tracking.py``; ``tests/perception/test_tracking_kernels.py``
holds the two equal, bit for bit, on seeded random runs with LIDAR and RADAR measurements, so every
product is done the way numpy does it there (the primitives at the top of this module).

Which order numpy sums in is not one order for all:

- ``@`` of two matrices is BLAS ``dgemm``: OpenBLAS sums each element from +0 by fused
  multiply-adds in ``k`` order (``mm``). A vector times a matrix is ``dgemv``: two products as
  ``fma(a0, b0, a1 b1)``, four as ``(p0 + p2) + (p1 + p3)``, added to +0 (``gemv2``, ``gemv4``);
  a row times a column is ``ddot`` (an fma chain from +0); a column times a row multiplies only.
- ``np.linalg.inv`` of a 2x2 is LAPACK ``dgesv`` (``inv2``): LU with partial pivoting, reciprocal
  pivots, fma in the back substitution; an exact zero pivot is numpy's ``LinAlgError``.
- ``np.einsum`` adds the terms from +0 in index order, except that when its iterator's inner loop
  is the summed axis it first sums that axis on its own (``quad``): for ``tmi,tij,tmj->tm`` that
  happens when ``M == 2`` or ``T == M == 1``, for ``ni,nij,nj->n`` when ``n == 1``.

These are the arithmetic of numpy 2.4 with its OpenBLAS 0.3 on x86-64 with FMA, found by
experiment and held to numpy by ``tests/perception/test_tracking_kernels.py``, which tells when an
upgrade (or another machine's BLAS) sums otherwise.

Compile time: numba compiles every jitted function apart (and links it into each caller), each a
few tenths of a second on a cold cache, and every statement adds to it: the kernels allocate
nothing (the caller passes the scratch: ``work`` ``(12, 4, 4)``, whose matrices are slots), call
few helpers, each with one signature (``mm`` takes the shapes as arguments, so every matrix is a
C-contiguous 4x4 slot), and no numpy routine but scalar ``np.rint``.

Over 400 lines because the primitives and the kernels calling them share one file: numba's cache
of a kernel notices edits of the kernel's own file only, not of another module it calls.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numba.core import types
from numba.extending import intrinsic

from omniant.core.jit import njit


def _fma_intrinsic(typingctx: Any, a: Any, b: Any, c: Any) -> tuple[Any, Any]:
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        from llvmlite import ir  # type: ignore[import-untyped]  # numba's code generator, no stubs

        d = ir.DoubleType()
        fn = builder.module.globals.get("llvm.fma.f64")
        if fn is None:
            fn = ir.Function(builder.module, ir.FunctionType(d, [d, d, d]), name="llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


fma = cast(Callable[[float, float, float], float], intrinsic(_fma_intrinsic))
"""``fma(a, b, c)``: ``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``: the FMA instruction, or
libm's ``fma`` where there is none; the same number either way)."""


@njit
def mm(a: np.ndarray, b: np.ndarray, out: np.ndarray, n: int, m: int, q: int, b_t: bool) -> None:
    """``out[:n, :m] = a[:n, :q] @ b[:q, :m]`` (``a[:n, :q] @ b[:m, :q].T`` with ``b_t``) as dgemm
    sums it. The kernels pass the shapes and the flag as run-time values (``work.shape[1]``, 4, and
    comparisons of it), not literals: numba compiles a function once for every distinct literal
    argument, a few tenths of a second each on a cold cache."""
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(q):
                acc = fma(a[i, k], b[j, k] if b_t else b[k, j], acc)
            out[i, j] = acc


@njit
def gemv4(a: np.ndarray, b: np.ndarray) -> float:
    r: float = 0.0 + ((a[0] * b[0] + a[2] * b[2]) + (a[1] * b[1] + a[3] * b[3]))
    return r


@njit
def inv2(m: np.ndarray, out: np.ndarray) -> bool:
    """``out[:2, :2] = inv(m[:2, :2])`` as LAPACK dgesv; False (nothing written) if an exact zero
    pivot makes ``m`` singular."""
    a, b, c, d = m[0, 0], m[0, 1], m[1, 0], m[1, 1]
    swap = abs(c) > abs(a)
    if swap:
        a, b, c, d = c, d, a, b
    if a == 0.0:
        return False
    rp = 1.0 / a
    lo = c * rp
    u22 = d - lo * b
    if u22 == 0.0:
        return False
    ru = 1.0 / u22
    for j in range(2):  # column j of P I, forward then back substitution
        y0 = 1.0 if (j == 1) == swap else 0.0
        y1 = (1.0 if (j == 0) == swap else 0.0) - lo * y0
        x1 = y1 * ru
        out[0, j] = fma(-b, x1, y0) * rp
        out[1, j] = x1
    return True


@njit
def quad(a0: float, a1: float, m: np.ndarray, b0: float, b1: float, inner: bool) -> float:
    """``einsum`` of ``a_i m_ij b_j`` (terms ``(a_i m_ij) b_j``), with ``inner``: summed over ``j``
    first."""
    p00: float = (a0 * m[0, 0]) * b0
    p01: float = (a0 * m[0, 1]) * b1
    p10: float = (a1 * m[1, 0]) * b0
    p11: float = (a1 * m[1, 1]) * b1
    if inner:
        return (0.0 + ((0.0 + p00) + p01)) + ((0.0 + p10) + p11)
    return (((0.0 + p00) + p01) + p10) + p11


@njit
def transform(pts: np.ndarray, c: float, s: float, ox: float, oy: float, out: np.ndarray) -> None:
    """``out = pts @ rot.T + [ox, oy]`` with ``rot = [[c, -s], [s, c]]``, as numpy's matmul sums it:
    a vector times a matrix (one point) as dgemv, ``fma(a0, b0, a1 b1)`` added to +0, else dgemm."""
    n = pts.shape[0]
    for i in range(n):
        a0, a1 = pts[i, 0], pts[i, 1]
        if n == 1:
            out[i, 0] = 0.0 + fma(a0, c, a1 * -s)
            out[i, 1] = 0.0 + fma(a0, s, a1 * c)
        else:
            out[i, 0] = fma(a1, -s, fma(a0, c, 0.0))
            out[i, 1] = fma(a1, c, fma(a0, s, 0.0))
        out[i, 0] += ox
        out[i, 1] += oy


@njit
def _gate(x: np.ndarray, p: np.ndarray, z: np.ndarray, var: float, d2: np.ndarray, work: np.ndarray) -> bool:
    """``d2`` ``(T, M)``: squared Mahalanobis distances of points ``z`` to the tracks' positions
    with measurement variance ``var``; False if an innovation covariance is singular."""
    nt, nz = x.shape[0], z.shape[0]
    s, inv = work[4], work[5]
    inner = nz == 2 or (nt == 1 and nz == 1)
    for t in range(nt):
        s[0, 0] = p[t, 0, 0] + var
        s[0, 1] = p[t, 0, 1] + 0.0
        s[1, 0] = p[t, 1, 0] + 0.0
        s[1, 1] = p[t, 1, 1] + var
        if not inv2(s, inv):
            return False
        for m in range(nz):
            n0, n1 = z[m, 0] - x[t, 0], z[m, 1] - x[t, 1]
            d2[t, m] = quad(n0, n1, inv, n0, n1, inner)
    return True


@njit
def front(
    x: np.ndarray, p: np.ndarray, cen: np.ndarray, z: np.ndarray, cost: np.ndarray, work: np.ndarray,
    dt: float, qa: float, qb: float, qc: float, c: float, s: float, px: float, py: float, var: float,
    gate_chi2: float, infeasible: float,
) -> bool:  # fmt: skip
    """The cycle up to the assignment: the constant-velocity prediction by ``dt`` (if positive) in
    place, ``x = x @ f.T``, ``p = f @ p @ f.T + Q`` with ``Q = [[qa, 0, qb, 0], [0, qa, 0, qb], [qb,
    0, qc, 0], [0, qb, 0, qc]]``; the robot-frame centroids ``cen`` in the world (``z``, pose ``c``,
    ``s``, ``px``, ``py``) and, if there are tracks and clusters, the assignment ``cost`` ``(T, M)``:
    the gated squared distance, ``infeasible`` outside the gate. False if a covariance is singular."""
    n = x.shape[0]
    if dt > 0.0 and n:
        f, q, fp, row = work[0], work[1], work[2], work[3]
        four, yes, no = work.shape[1], work.shape[1] > 0, work.shape[1] < 0  # 4, True, False: see mm
        for i in range(4):
            for j in range(4):
                f[i, j] = 1.0 if i == j else 0.0
                q[i, j] = 0.0
        f[0, 2] = f[1, 3] = dt
        q[0, 0] = q[1, 1] = qa
        q[0, 2] = q[1, 3] = q[2, 0] = q[3, 1] = qb
        q[2, 2] = q[3, 3] = qc
        for t in range(n):
            for i in range(4):
                if n == 1:  # a vector times a matrix: dgemv
                    row[0, i] = gemv4(x[0], f[i])
                else:
                    acc = 0.0
                    for k in range(4):
                        acc = fma(x[t, k], f[i, k], acc)
                    row[0, i] = acc
            for i in range(4):
                x[t, i] = row[0, i]
            mm(f, p[t], fp, four, four, four, no)
            mm(fp, f, p[t], four, four, four, yes)
            for i in range(4):
                for j in range(4):
                    p[t, i, j] += q[i, j]
    transform(cen, c, s, px, py, z)
    if n == 0 or z.shape[0] == 0:
        return True
    if not _gate(x, p, z, var, cost, work):
        return False
    for t in range(cost.shape[0]):
        for m in range(cost.shape[1]):
            if not cost[t, m] <= gate_chi2:
                cost[t, m] = infeasible
    return True


@njit
def update_positions(
    x: np.ndarray, p: np.ndarray, radius: np.ndarray, hit: np.ndarray, used: np.ndarray, rows: np.ndarray,
    cols: np.ndarray, cost: np.ndarray, infeasible: float, z: np.ndarray, z_radius: np.ndarray, var: float,
    work: np.ndarray,
) -> int:  # fmt: skip
    """The Kalman update of tracks ``rows`` by positions ``z[cols]`` (the assignment; pairs that
    cost ``infeasible`` are left out), ``H = [I 0]``, ``R = var I``, the covariance in Joseph form;
    each such track takes its cluster's radius and is ``hit``, the cluster ``used``. Returns how
    many clusters were used, -1 if an innovation covariance is singular."""
    ikh, a, b, c, ph, k, kr = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    s, inv, r, h = work[7], work[8], work[9], work[10]  # ph, k, kr 4x2; s, inv, r 2x2; h 2x4
    four, yes, no = work.shape[1], work.shape[1] > 0, work.shape[1] < 0  # 4, True, False: see mm
    two = four // 2
    for i in range(2):
        for j in range(4):
            h[i, j] = 1.0 if i == j else 0.0
            r[i, j] = var if i == j else 0.0
    n_used = 0
    for n in range(rows.shape[0]):
        t, m = rows[n], cols[n]
        if not cost[t, m] < infeasible:
            continue
        pt = p[t]
        mm(pt, h, ph, four, two, four, yes)
        mm(h, ph, s, two, two, four, no)
        for i in range(2):
            for j in range(2):
                s[i, j] += r[i, j]
        if not inv2(s, inv):
            return -1
        mm(ph, inv, k, four, two, two, no)
        nu0, nu1 = z[m, 0] - x[t, 0], z[m, 1] - x[t, 1]
        for i in range(4):
            x[t, i] += (0.0 + k[i, 0] * nu0) + k[i, 1] * nu1
        mm(k, h, ikh, four, four, two, no)
        for i in range(4):
            for j in range(4):
                ikh[i, j] = (1.0 if i == j else 0.0) - ikh[i, j]
        mm(ikh, pt, a, four, four, four, no)
        mm(a, ikh, b, four, four, four, yes)
        mm(k, r, kr, four, two, two, no)
        mm(kr, k, c, four, four, two, yes)
        for i in range(4):
            for j in range(4):
                pt[i, j] = b[i, j] + c[i, j]
        radius[t] = z_radius[m]
        hit[t] = used[m] = True
        n_used += 1
    return n_used


@njit
def radial(
    x: np.ndarray, p: np.ndarray, points: np.ndarray, los: np.ndarray, rv: np.ndarray, work: np.ndarray,
    d2: np.ndarray, pts: np.ndarray, acc: np.ndarray, tgt: np.ndarray, c: float, s: float, ox: float,
    oy: float, radar_var: float, gate_chi2: float, unambiguous: float, radial_var: float,
    radial_gate: float,
) -> bool:  # fmt: skip
    """``Tracker._radial``: each detection (robot frame; ``c``, ``s``, ``ox``, ``oy`` the pose) in a
    track's position gate, its radial velocity unwrapped to the interval nearest the prediction,
    kept if its innovation passes ``radial_gate``; a track's kept detections averaged into one
    measurement: the Kalman update by the radial velocity ``v`` along the unit ``u`` (world axes),
    ``H = [0 0 ux uy]``, ``R = radial_var``, Joseph form. False if a covariance on the way is
    singular. Scratch: ``d2`` ``(T, D)``, ``pts`` ``(D, 2)``, ``acc`` ``(T, 4)``, ``tgt`` ``(D,)``."""
    nt, nd = x.shape[0], points.shape[0]
    transform(points, c, s, ox, oy, pts)
    if not _gate(x, p, pts, radar_var, d2, work):
        return False
    n = 0
    for m in range(nd):  # argmin over the tracks of the gated distance (inf outside the gate)
        best, bv = 0, (d2[0, m] if d2[0, m] <= gate_chi2 else math.inf)
        for t in range(1, nt):
            v = d2[t, m] if d2[t, m] <= gate_chi2 else math.inf
            if v < bv:
                best, bv = t, v
        tgt[m] = best if math.isfinite(bv) else -1
        n += tgt[m] >= 0
    if n == 0:
        return True
    for t in range(nt):
        for i in range(4):
            acc[t, i] = 0.0
    pv = work[6]
    for m in range(nd):
        t = tgt[m]
        if t < 0:
            continue
        a0, a1 = los[m, 0], los[m, 1]  # the line of sight in world axes (transform, n points)
        if n == 1:
            l0, l1 = 0.0 + fma(a0, c, a1 * -s), 0.0 + fma(a0, s, a1 * c)
        else:
            l0, l1 = fma(a1, -s, fma(a0, c, 0.0)), fma(a1, c, fma(a0, s, 0.0))
        pred = (0.0 + l0 * x[t, 2]) + l1 * x[t, 3]
        pv[0, 0], pv[0, 1], pv[1, 0], pv[1, 1] = p[t, 2, 2], p[t, 2, 3], p[t, 3, 2], p[t, 3, 3]
        var = quad(l0, l1, pv, l0, l1, n == 1)
        v = rv[m]
        keep = True
        if unambiguous > 0.0:  # Doppler aliasing: the measurement is known modulo 2 V
            span = 2.0 * unambiguous
            v = v + span * np.rint((pred - v) / span)
            keep = 3.0 * math.sqrt(var) < unambiguous  # the prediction must tell which
        e = v - pred
        if keep and e * e <= radial_gate * (var + radial_var):
            acc[t, 0] += 1.0
            acc[t, 1] += l0
            acc[t, 2] += l1
            acc[t, 3] += v
    ikh, a, b, hv = work[8], work[9], work[10], work[7]
    four, yes, no = work.shape[1], work.shape[1] > 0, work.shape[1] < 0  # 4, True, False: see mm
    h, ph, k, kr = hv[0], hv[1], hv[2], hv[3]
    h[0] = h[1] = 0.0
    for t in range(nt):
        norm = math.hypot(acc[t, 1], acc[t, 2])
        if acc[t, 0] == 0.0 or not norm > 1e-9:
            continue
        pt = p[t]
        h[2], h[3] = acc[t, 1] / norm, acc[t, 2] / norm
        vr = acc[t, 3] / acc[t, 0]
        nu = vr - ((((0.0 + h[0] * x[t, 0]) + h[1] * x[t, 1]) + h[2] * x[t, 2]) + h[3] * x[t, 3])
        for i in range(4):
            ph[i] = gemv4(pt[i], h)
        sh = 0.0
        for i in range(4):
            sh = fma(h[i], ph[i], sh)
        sh = (0.0 + sh) + radial_var
        if sh == 0.0:
            return False
        inv = 1.0 / sh
        for i in range(4):
            k[i] = 0.0 + ph[i] * inv
        for i in range(4):
            x[t, i] += 0.0 + k[i] * nu
        for i in range(4):
            for j in range(4):
                ikh[i, j] = (1.0 if i == j else 0.0) - (0.0 + k[i] * h[j])
        mm(ikh, pt, a, four, four, four, no)
        mm(a, ikh, b, four, four, four, yes)
        for i in range(4):
            kr[i] = 0.0 + k[i] * radial_var
        for i in range(4):
            for j in range(4):
                pt[i, j] = b[i, j] + (0.0 + kr[i] * k[j])
    return True


@njit
def moving(
    x: np.ndarray, p: np.ndarray, confirmed: np.ndarray, out: np.ndarray, work: np.ndarray, min_speed: float,
    gate_chi2: float,
) -> bool:  # fmt: skip
    """``out``: ``Tracks.moving``, confirmed, faster than ``min_speed`` and ``v' P_v⁻¹ v >
    gate_chi2``; False if a velocity covariance is singular."""
    n = x.shape[0]
    pv, inv = work[0], work[1]
    for t in range(n):
        pv[0, 0], pv[0, 1], pv[1, 0], pv[1, 1] = p[t, 2, 2], p[t, 2, 3], p[t, 3, 2], p[t, 3, 3]
        if not inv2(pv, inv):
            return False
        v0, v1 = x[t, 2], x[t, 3]
        sig = quad(v0, v1, inv, v0, v1, n == 1)
        out[t] = confirmed[t] and math.hypot(v0, v1) > min_speed and sig > gate_chi2
    return True


@njit
def manage(
    hit: np.ndarray, confirmed: np.ndarray, hits: np.ndarray, misses: np.ndarray, age: np.ndarray,
    keep: np.ndarray, confirm_hits: int, confirm_window: int, max_misses: int,
) -> int:  # fmt: skip
    """One update of every track's counts in place (``hit``: it had a cluster); ``keep``: the tracks
    neither hopeless (too few updates left to confirm) nor lost (``max_misses`` in a row once
    confirmed). Returns how many are kept."""
    kept = 0
    for t in range(hit.shape[0]):
        age[t] += 1
        if hit[t]:
            hits[t] += 1
            misses[t] = 0
        else:
            misses[t] += 1
        confirmed[t] = confirmed[t] or hits[t] >= confirm_hits
        hopeless = not confirmed[t] and age[t] - hits[t] > confirm_window - confirm_hits
        keep[t] = not (hopeless or (confirmed[t] and misses[t] >= max_misses))
        kept += keep[t]
    return kept
