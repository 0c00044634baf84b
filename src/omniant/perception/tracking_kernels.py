"""Compiled kernels of the tracker (``omniant.perception.tracking.Tracker``): prediction, gating,
the Kalman updates (positions and RADAR radial velocities) and track management.

Imported on first use (``omniant.core.jit``). The numpy reference twin (the tracker before these
kernels) is ``tests/perception/reference_tracking.py``; ``tests/perception/test_tracking_kernels.py``
holds the two equal, bit for bit, on seeded random runs with LIDAR and RADAR measurements, so every
product is done the way numpy does it there (the primitives at the top of this module).

Which order numpy sums in is not one order for all:

- ``@`` of two matrices is BLAS ``dgemm``: OpenBLAS sums each element from +0 by fused
  multiply-adds in ``k`` order (``mm``). A vector times a matrix is ``dgemv``: two products as
  ``fma(a0, b0, a1 b1)``, four as ``(p0 + p2) + (p1 + p3)``, added to +0 (``gate``, ``front``);
  a row times a column is ``ddot`` (an fma chain from +0); a column times a row multiplies only.
- ``np.linalg.inv`` of a 2x2 is LAPACK ``dgesv`` (``inv2``): LU with partial pivoting, reciprocal
  pivots, fma in the back substitution; an exact zero pivot is numpy's ``LinAlgError``.
- ``np.einsum`` adds the terms from +0 in index order, except that when its iterator's inner loop
  is the summed axis it first sums that axis on its own (``quad``): for ``tmi,tij,tmj->tm`` that
  happens when ``M == 2`` or ``T == M == 1``, for ``ni,nij,nj->n`` when ``n == 1``.

These are the arithmetic of numpy 2.4 with its OpenBLAS 0.3 on x86-64 with FMA, found by
experiment and held to numpy by ``tests/perception/test_tracking_kernels.py``, which tells when an
upgrade (or another machine's BLAS) sums otherwise.

Compile time (a first run on a machine, numba's cache empty) grows with every statement, every
jitted function (compiled apart, then linked into and optimised again with each caller) and every
distinct literal argument (a specialisation each), and every array view (reference counted on
every path out); a call costs about 0.25 us per array argument. So the tracker is two kernels,
``front`` and ``back`` (before and after the assignment); they allocate nothing and take no views
(the caller passes the scratch: ``work`` ``(12, 4, 4)``, whose 4x4 matrices are indexed in place)
and call four helpers, each with one signature: the shapes, flags and slot numbers they get are
run-time values (``four = work.shape[1]``, not the literal 4).

The primitives and the kernels calling them share one file: numba's cache of a kernel notices
edits of the kernel's own file only, not of another module it calls.
"""

from __future__ import annotations

from collections.abc import Callable
from math import hypot, inf, isfinite, sqrt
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
def mm(
    a: np.ndarray, ia: int, b: np.ndarray, ib: int, out: np.ndarray, io: int, n: int, m: int, q: int,
    b_t: bool,
) -> None:  # fmt: skip
    """``out[io, :n, :m] = a[ia, :n, :q] @ b[ib, :q, :m]`` (``@ b[ib, :m, :q].T`` with ``b_t``) as
    dgemm sums it."""
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(q):
                acc = fma(a[ia, i, k], b[ib, j, k] if b_t else b[ib, k, j], acc)
            out[io, i, j] = acc


@njit
def inv2(a: float, b: float, c: float, d: float, out: np.ndarray, io: int) -> bool:
    """``out[io, :2, :2] = inv([[a, b], [c, d]])`` as LAPACK dgesv; False (nothing written) if an
    exact zero pivot makes the matrix singular."""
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
        out[io, 0, j] = fma(-b, x1, y0) * rp
        out[io, 1, j] = x1
    return True


@njit
def quad(
    a0: float, a1: float, m00: float, m01: float, m10: float, m11: float, b0: float, b1: float, inner: bool
) -> float:
    """``einsum`` of ``a_i m_ij b_j`` (terms ``(a_i m_ij) b_j``), with ``inner``: summed over ``j``
    first."""
    p00: float = (a0 * m00) * b0
    p01: float = (a0 * m01) * b1
    p10: float = (a1 * m10) * b0
    p11: float = (a1 * m11) * b1
    if inner:
        return (0.0 + ((0.0 + p00) + p01)) + ((0.0 + p10) + p11)
    return (((0.0 + p00) + p01) + p10) + p11


@njit
def gate(
    x: np.ndarray, p: np.ndarray, src: np.ndarray, dst: np.ndarray, dd: np.ndarray, work: np.ndarray,
    c: float, s: float, ox: float, oy: float, var: float, slot: int,
) -> bool:  # fmt: skip
    """``dst = src @ rot.T + [ox, oy]``, ``rot = [[c, -s], [s, c]]`` (a vector times a matrix, one
    point, as dgemv) and, if there are points, ``dd`` ``(T, M)``: their squared Mahalanobis
    distances to the tracks' positions, measurement variance ``var`` (the innovation covariances'
    inverses in ``work[slot]``); False if one of those is singular."""
    nt, nz = x.shape[0], src.shape[0]
    for i in range(nz):
        a0, a1 = src[i, 0], src[i, 1]
        if nz == 1:
            dst[i, 0] = (0.0 + fma(a0, c, a1 * -s)) + ox
            dst[i, 1] = (0.0 + fma(a0, s, a1 * c)) + oy
        else:
            dst[i, 0] = fma(a1, -s, fma(a0, c, 0.0)) + ox
            dst[i, 1] = fma(a1, c, fma(a0, s, 0.0)) + oy
    inner = (nz == 2) | ((nt == 1) & (nz == 1))
    for t in range(nt if nz else 0):
        if not inv2(p[t, 0, 0] + var, p[t, 0, 1] + 0.0, p[t, 1, 0] + 0.0, p[t, 1, 1] + var, work, slot):
            return False
        g00, g01, g10, g11 = work[slot, 0, 0], work[slot, 0, 1], work[slot, 1, 0], work[slot, 1, 1]
        for m in range(nz):
            n0, n1 = dst[m, 0] - x[t, 0], dst[m, 1] - x[t, 1]
            dd[t, m] = quad(n0, n1, g00, g01, g10, g11, n0, n1, inner)
    return True


@njit
def front(
    x: np.ndarray, p: np.ndarray, cen: np.ndarray, z: np.ndarray, cost: np.ndarray, work: np.ndarray,
    dt: float, qa: float, qb: float, qc: float, c: float, s: float, ox: float, oy: float, var: float,
    gate_chi2: float, infeasible: float,
) -> bool:  # fmt: skip
    """``Tracker.update`` up to the assignment, on the tracks ``x`` ``(T, 4)``, ``p`` ``(T, 4, 4)``:
    the constant-velocity prediction by ``dt`` (if positive) in place, ``x = x @ f.T``, ``p = f @
    p @ f.T + Q`` with ``Q = [[qa, 0, qb, 0], [0, qa, 0, qb], [qb, 0, qc, 0], [0, qb, 0, qc]]``; the
    robot-frame centroids ``cen`` in the world (``z``, pose ``c``, ``s``, ``ox``, ``oy``) and the
    assignment ``cost`` ``(T, M)``: the gated squared distance (``gate``), ``infeasible`` outside
    ``gate_chi2``. False if a covariance is singular."""
    nt = x.shape[0]
    four = work.shape[1]  # 4: see the module docstring
    o = four - four
    f, q, fp, xr = o, o + 1, o + 2, o + 3  # the slots of f, Q, f @ p and the new x (row 0)
    if (dt > 0.0) & (nt > 0):
        for i in range(4):
            for j in range(4):
                work[f, i, j] = 1.0 if i == j else 0.0
                work[q, i, j] = 0.0
        work[f, 0, 2] = work[f, 1, 3] = dt
        work[q, 0, 0] = work[q, 1, 1] = qa
        work[q, 0, 2] = work[q, 1, 3] = work[q, 2, 0] = work[q, 3, 1] = qb
        work[q, 2, 2] = work[q, 3, 3] = qc
        for t in range(nt):
            for i in range(4):
                if nt == 1:  # a vector times a matrix: dgemv
                    v = x[0, 0] * work[f, i, 0] + x[0, 2] * work[f, i, 2]
                    v = 0.0 + (v + (x[0, 1] * work[f, i, 1] + x[0, 3] * work[f, i, 3]))
                else:
                    v = 0.0
                    for j in range(4):
                        v = fma(x[t, j], work[f, i, j], v)
                work[xr, 0, i] = v
            for i in range(4):
                x[t, i] = work[xr, 0, i]
            mm(work, f, p, t, work, fp, four, four, four, four < o)
            mm(work, fp, work, f, p, t, four, four, four, four > o)
            for i in range(4):
                for j in range(4):
                    p[t, i, j] += work[q, i, j]
    if not gate(x, p, cen, z, cost, work, c, s, ox, oy, var, o + 4):
        return False
    for t in range(nt):
        for m in range(cost.shape[1]):
            if not cost[t, m] <= gate_chi2:
                cost[t, m] = infeasible
    return True


@njit
def back(
    x: np.ndarray, p: np.ndarray, radius: np.ndarray, confirmed: np.ndarray, hits: np.ndarray,
    misses: np.ndarray, age: np.ndarray, work: np.ndarray, counts: np.ndarray, rows: np.ndarray,
    cols: np.ndarray, cost: np.ndarray, z: np.ndarray, z_radius: np.ndarray, hit: np.ndarray,
    used: np.ndarray, keep: np.ndarray, moving: np.ndarray, seen: np.ndarray, points: np.ndarray,
    los: np.ndarray,
    rv: np.ndarray, pts: np.ndarray, d2: np.ndarray, acc: np.ndarray, tgt: np.ndarray, c: float,
    s: float, ox: float, oy: float, var: float, radar_var: float, gate_chi2: float, infeasible: float,
    unambiguous: float, radial_var: float, radial_gate: float, min_speed: float, hold_chi2: float,
    confirm_hits: int, confirm_window: int, max_misses: int, max_coast_misses: int, max_tracks: int,
) -> bool:  # fmt: skip
    """``Tracker.update`` after the assignment, on the tracks ``x``, ``p`` (in place); False if a
    covariance on the way is singular (numpy's ``LinAlgError``).

    1. The Kalman update of tracks ``rows`` by positions ``z[cols]`` (pairs that cost ``infeasible``
       left out), ``H = [I 0]``, ``R = var I``, Joseph form; each such track takes its cluster's
       radius and is ``hit``, the cluster ``used`` (``counts[0]`` of them).
    2. ``Tracker._radial`` if there are tracks and RADAR detections ``points`` (robot frame, pose
       ``c``, ``s``, ``ox``, ``oy``; lines of sight ``los``, radial velocities ``rv``): each
       detection in a track's position gate (variance ``radar_var``), its radial velocity unwrapped
       to the interval nearest the prediction, kept if its innovation passes ``radial_gate``; a
       track's kept ones averaged into one measurement ``v`` along the unit ``u`` (world axes), ``H
       = [0 0 ux uy]``, ``R = radial_var``, Joseph form. Scratch: ``pts`` ``(D, 2)``, ``d2`` ``(T,
       D)``, ``acc`` ``(T, 4)``, ``tgt`` ``(D,)``.
    3. Every track's counts (``hit``: it had a cluster); ``keep``: neither hopeless (too few updates
       left to confirm) nor lost (once confirmed, ``max_misses`` in a row and ``seen``: predicted in
       the view, or ``max_coast_misses`` in a row), ``counts[1]`` of them.
    4. ``moving`` of the kept tracks that were hit, ``Tracks.moving``: confirmed, faster than
       ``min_speed`` and ``v' P_v⁻¹ v > gate_chi2`` (or, for a track that was moving, ``>
       hold_chi2``), as numpy sums it over the tracks there will be after the births (up to
       ``max_tracks``; a new track is at rest); the others keep the value ``moving`` came in with.
    """
    nt = x.shape[0]
    four = work.shape[1]  # 4: see the module docstring
    o = four - four
    two, yes, no = four // 2, four > o, four < o
    ikh, ma, mb, mc, ph, kg, kr = o, o + 1, o + 2, o + 3, o + 4, o + 5, o + 6  # ph, kg, kr 4x2
    sm, sinv, r, h, hv = o + 7, o + 8, o + 9, o + 10, o + 11  # sm, sinv, r 2x2; h 2x4; hv rows
    for i in range(2):
        for j in range(4):
            work[h, i, j] = 1.0 if i == j else 0.0
            work[r, i, j] = var if i == j else 0.0
    ok = True  # (one way out: numba releases every array argument on each)
    n_used = 0
    for n in range(rows.shape[0]):
        t, m = rows[n], cols[n]
        if not cost[t, m] < infeasible:
            continue
        mm(p, t, work, h, work, ph, four, two, four, yes)
        mm(work, h, work, ph, work, sm, two, two, four, no)
        for i in range(2):
            for j in range(2):
                work[sm, i, j] += work[r, i, j]
        if not inv2(work[sm, 0, 0], work[sm, 0, 1], work[sm, 1, 0], work[sm, 1, 1], work, sinv):
            ok = False
            break
        mm(work, ph, work, sinv, work, kg, four, two, two, no)
        nu0, nu1 = z[m, 0] - x[t, 0], z[m, 1] - x[t, 1]
        for i in range(4):
            x[t, i] += (0.0 + work[kg, i, 0] * nu0) + work[kg, i, 1] * nu1
        mm(work, kg, work, h, work, ikh, four, four, two, no)
        for i in range(4):
            for j in range(4):
                work[ikh, i, j] = (1.0 if i == j else 0.0) - work[ikh, i, j]
        mm(work, ikh, p, t, work, ma, four, four, four, no)
        mm(work, ma, work, ikh, work, mb, four, four, four, yes)
        mm(work, kg, work, r, work, kr, four, two, two, no)
        mm(work, kr, work, kg, work, mc, four, four, two, yes)
        for i in range(4):
            for j in range(4):
                p[t, i, j] = work[mb, i, j] + work[mc, i, j]
        radius[t] = z_radius[m]
        hit[t] = used[m] = True
        n_used += 1
    nd = points.shape[0] if ok & (nt > 0) else 0
    if nd and not gate(x, p, points, pts, d2, work, c, s, ox, oy, radar_var, sinv):
        ok = False
        nd = 0
    n = 0
    for m in range(nd):  # the radial velocities: argmin over the tracks of the gated distance
        best, bv = 0, (d2[0, m] if d2[0, m] <= gate_chi2 else inf)
        for t in range(1, nt):
            v = d2[t, m] if d2[t, m] <= gate_chi2 else inf
            if v < bv:
                best, bv = t, v
        tgt[m] = best if isfinite(bv) else -1
        n += tgt[m] >= 0
    for t in range(nt if nd else 0):
        for i in range(4):
            acc[t, i] = 0.0
    for m in range(nd):
        t = tgt[m]
        if t < 0:
            continue
        a0, a1 = los[m, 0], los[m, 1]  # the line of sight in world axes (one of n: see gate)
        if n == 1:
            l0, l1 = 0.0 + fma(a0, c, a1 * -s), 0.0 + fma(a0, s, a1 * c)
        else:
            l0, l1 = fma(a1, -s, fma(a0, c, 0.0)), fma(a1, c, fma(a0, s, 0.0))
        pred = (0.0 + l0 * x[t, 2]) + l1 * x[t, 3]
        lv = quad(l0, l1, p[t, 2, 2], p[t, 2, 3], p[t, 3, 2], p[t, 3, 3], l0, l1, n == 1)
        v = rv[m]
        sure = True
        if unambiguous > 0.0:  # Doppler aliasing: the measurement is known modulo 2 V
            span = 2.0 * unambiguous
            v = v + span * np.rint((pred - v) / span)
            sure = 3.0 * sqrt(lv) < unambiguous  # the prediction must tell which
        e = v - pred
        if sure & (e * e <= radial_gate * (lv + radial_var)):
            acc[t, 0] += 1.0
            acc[t, 1] += l0
            acc[t, 2] += l1
            acc[t, 3] += v
    work[hv, 3, 0] = work[hv, 3, 1] = 0.0  # the rows of hv: P H', K, K R and H
    for t in range(nt if nd else 0):
        norm = hypot(acc[t, 1], acc[t, 2])
        if (acc[t, 0] == 0.0) | (not norm > 1e-9):
            continue
        u0, u1 = acc[t, 1] / norm, acc[t, 2] / norm
        work[hv, 3, 2], work[hv, 3, 3] = u0, u1
        vr = acc[t, 3] / acc[t, 0]
        nu = vr - ((((0.0 + 0.0 * x[t, 0]) + 0.0 * x[t, 1]) + u0 * x[t, 2]) + u1 * x[t, 3])
        sh = 0.0
        for i in range(4):  # P H' (dgemv) and H P H' (ddot)
            v = 0.0 + ((p[t, i, 0] * 0.0 + p[t, i, 2] * u0) + (p[t, i, 1] * 0.0 + p[t, i, 3] * u1))
            work[hv, 0, i] = v
            sh = fma(work[hv, 3, i], v, sh)
        sh = (0.0 + sh) + radial_var
        if sh == 0.0:
            ok = False
            break
        inv_sh = 1.0 / sh
        for i in range(4):
            kv = 0.0 + work[hv, 0, i] * inv_sh
            work[hv, 1, i] = kv
            x[t, i] += 0.0 + kv * nu
            work[hv, 2, i] = 0.0 + kv * radial_var
        for i in range(4):
            for j in range(4):
                work[ikh, i, j] = (1.0 if i == j else 0.0) - (0.0 + work[hv, 1, i] * work[hv, 3, j])
        mm(work, ikh, p, t, work, ma, four, four, four, no)
        mm(work, ma, work, ikh, work, mb, four, four, four, yes)
        for i in range(4):
            for j in range(4):
                p[t, i, j] = work[mb, i, j] + (0.0 + work[hv, 2, i] * work[hv, 1, j])
    kept = 0
    for t in range(nt if ok else 0):  # the counts
        age[t] += 1
        if hit[t]:
            hits[t] += 1
            misses[t] = 0
        else:
            misses[t] += 1
        confirmed[t] = confirmed[t] | (hits[t] >= confirm_hits)
        hopeless = (not confirmed[t]) & (age[t] - hits[t] > confirm_window - confirm_hits)
        lost = confirmed[t] & (misses[t] >= max_misses) & (seen[t] | (misses[t] >= max_coast_misses))
        keep[t] = not (hopeless | lost)
        kept += keep[t]
    born = used.shape[0] - n_used  # the unused clusters, tracks if there is room
    room = max_tracks - kept
    n_after = kept + (born if born < room else (room if room > 0 else 0))
    for t in range(nt if ok else 0):  # Tracks.moving
        if not keep[t]:
            continue
        if not inv2(p[t, 2, 2], p[t, 2, 3], p[t, 3, 2], p[t, 3, 3], work, sinv):
            ok = False
            break
        v0, v1 = x[t, 2], x[t, 3]
        i00, i01, i10, i11 = work[sinv, 0, 0], work[sinv, 0, 1], work[sinv, 1, 0], work[sinv, 1, 1]
        sig = quad(v0, v1, i00, i01, i10, i11, v0, v1, n_after == 1)
        if hit[t]:  # significant to turn moving; to stay moving, above hold_chi2 (hysteresis)
            moving[t] = confirmed[t] & (hypot(v0, v1) > min_speed) & (
                (sig > gate_chi2) | (moving[t] & (sig > hold_chi2))
            )
    counts[0], counts[1] = n_used, kept
    return ok
