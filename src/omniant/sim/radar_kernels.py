"""The compiled kernels of ``omniant.sim.radar``: the CFAR's noise estimate (``noise_rise``), the
demo's range-Doppler cells (``demo_cells``), the candidates' resolution cells (``cells``) and the
incidence loss (``add_incidence``).

Imported on first use (``omniant.core.jit``). Their numpy twins (the implementations before these
kernels) are ``reference_noise_rise_db``, ``reference_demo_cells``, ``reference_cells`` and
``reference_incidence`` in ``tests/sim/test_radar.py``, which holds the integer results equal and
the SNRs equal to 1e-9 dB on seeded random inputs (the sums run in the same order; ``pow`` and
``log10`` may differ in the last bit between numpy and LLVM).
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def noise_rise(
    range_m: np.ndarray,
    dop_row: np.ndarray,
    snr_db: np.ndarray,
    factor: np.ndarray,
    res: float,
    nr: int,
    nl: int,
    guard: int,
    window: int,
    smallest_of: bool,
    leak: float,
    leak_exp: float,
    out: np.ndarray,
) -> None:
    """``out[i] = 10 log10(1 + leak max(R_i, 1 mm)^-leak_exp + T_i)`` for the candidates ``(N,)``, the
    leakage only in the zero-Doppler row ``nl / 2`` (the TX-RX coupling does not move):
    ``T_i`` the mean of the expected power ``factor 10^(snr / 10)`` over the training cells of the
    candidate's range-Doppler row ``dop_row`` (``0..nl-1``), range bins ``rint(R / res)`` clipped to
    ``0..nr-1``: ``guard + 1 .. guard + window`` either side, CA (both sides' cells) or CASO (the
    smaller side's mean; a side with no cells does not count); ``window == 0``: no ``T``."""
    n = range_m.shape[0]
    cs = np.zeros((nl, nr + 1))
    rb = np.empty(n, dtype=np.int64)
    for i in range(n):
        b = int(np.rint(range_m[i] / res))
        b = min(max(b, 0), nr - 1)
        rb[i] = b
        if window > 0:
            cs[dop_row[i], b + 1] += factor[i] * 10.0 ** (snr_db[i] / 10.0)
    if window > 0:
        for r in range(nl):
            for j in range(1, nr + 1):
                cs[r, j] += cs[r, j - 1]
    for i in range(n):
        t = 0.0
        if window > 0:
            b, row = rb[i], dop_row[i]
            lo_a, lo_b = min(max(b - guard - window, 0), nr), min(max(b - guard, 0), nr)
            hi_a, hi_b = min(max(b + guard + 1, 0), nr), min(max(b + guard + window + 1, 0), nr)
            n_lo, n_hi = lo_b - lo_a, hi_b - hi_a
            s_lo = cs[row, lo_b] - cs[row, lo_a]
            s_hi = cs[row, hi_b] - cs[row, hi_a]
            if smallest_of:
                if n_lo > 0 and n_hi > 0:
                    t = min(s_lo / n_lo, s_hi / n_hi)
                elif n_lo > 0:
                    t = s_lo / n_lo
                elif n_hi > 0:
                    t = s_hi / n_hi
            else:
                t = (s_lo + s_hi) / max(n_lo + n_hi, 1)
        lk = leak * max(range_m[i], 1e-3) ** -leak_exp if dop_row[i] == nl // 2 else 0.0
        out[i] = 10.0 * math.log10(1.0 + lk + t)


@njit
def demo_cells(
    idx: np.ndarray,
    rb: np.ndarray,
    dbin: np.ndarray,
    u: np.ndarray,
    snr: np.ndarray,
    num_loops: int,
    peak_grouping: bool,
    second_db: float,
    second_on: bool,
    u_bin: float,
    out: np.ndarray,
) -> int:
    """The reported points among the detected candidates ``idx`` (``RadarModel._demo_cells``): the
    first ``K`` entries of ``out`` (returned ``K``), the cells' strongest candidates in the order of
    their key ``(dbin + num_loops) span + rb`` and then their second angles in the same order; a second
    angle's ``snr`` is overwritten with its cell's (in place). Ties keep the input order (the order of
    numpy's ``lexsort((-snr, key))``)."""
    m = idx.shape[0]
    if m == 0:
        return 0
    span = 0
    for j in range(m):
        span = max(span, rb[idx[j]])
    span += 2
    key = np.empty(m, dtype=np.int64)
    neg = np.empty(m)
    for j in range(m):
        key[j] = (dbin[idx[j]] + num_loops) * span + rb[idx[j]]
        neg[j] = -snr[idx[j]]
    o1 = np.argsort(neg, kind="mergesort")
    o2 = np.argsort(key[o1], kind="mergesort")
    order = o1[o2]
    ks = key[order]
    heads = np.empty(m, dtype=np.int64)
    nh = 0
    for j in range(m):
        if j == 0 or ks[j] != ks[j - 1]:
            heads[nh] = j
            nh += 1
    heads = heads[:nh]
    pk = ks[heads]
    psnr = np.empty(nh)
    for h in range(nh):
        psnr[h] = snr[idx[order[heads[h]]]]
    keep = np.ones(nh, dtype=np.bool_)
    if peak_grouping and nh > 1:
        steps = (1, -1, span, -span)
        for h in range(nh):
            for st in steps:
                j = min(np.searchsorted(pk, pk[h] + st), nh - 1)
                if pk[j] == pk[h] + st and psnr[j] > psnr[h]:
                    keep[h] = False
    k = 0
    for h in range(nh):
        if keep[h]:
            out[k] = idx[order[heads[h]]]
            k += 1
    if second_on:
        for h in range(nh):
            if not keep[h]:
                continue
            nxt = heads[h] + 1
            if nxt >= m or ks[nxt] != ks[heads[h]]:
                continue
            sec, first = idx[order[nxt]], idx[order[heads[h]]]
            if snr[sec] >= psnr[h] + second_db and abs(u[sec] - u[first]) >= u_bin - 1e-12:
                snr[sec] = psnr[h]
                out[k] = sec
                k += 1
    return k


@njit
def cells(
    rng_bin: np.ndarray, ang_bin: np.ndarray, dop_bin: np.ndarray, n_dop: int
) -> tuple[np.ndarray, np.ndarray]:
    """``omniant.sim.radar._cells``: the key ``(ang_bin 2^24 + rng_bin) n_dop + dop_bin + n_dop / 2`` of
    each hit and, per distinct key in increasing order, the index of its middle hit (hits of one key
    in input order: a stable sort)."""
    n = rng_bin.shape[0]
    key = np.empty(n, dtype=np.int64)
    half = n_dop // 2
    for i in range(n):
        key[i] = (ang_bin[i] * (1 << 24) + rng_bin[i]) * n_dop + (dop_bin[i] + half)
    order = np.argsort(key, kind="mergesort")
    mid = np.empty(n, dtype=np.int64)
    k = 0
    j = 0
    while j < n:
        e = j + 1
        while e < n and key[order[e]] == key[order[j]]:
            e += 1
        mid[k] = order[j + (e - j) // 2]
        k += 1
        j = e
    return key, mid[:k]


@njit
def add_incidence(
    prim: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    hx: np.ndarray,
    hy: np.ndarray,
    segments: np.ndarray,
    seg_len: np.ndarray,
    circles: np.ndarray,
    exponent: float,
    snr: np.ndarray,
) -> None:
    """``snr[i] += 10 exponent log10(clip(cos i, 1e-3, 1))`` for hits on primitive ``prim[i]`` (segments
    first, then circles) along unit rays ``(dx, dy)`` at ``(hx, hy)``: ``cos i = |d x t| / |t|`` for a
    segment of direction ``t``, ``|d . (h - c)| / r`` for a circle of centre ``c`` and radius ``r``."""
    m = segments.shape[0]
    for i in range(prim.shape[0]):
        j = prim[i]
        if j < m:
            tx = segments[j, 2] - segments[j, 0]
            ty = segments[j, 3] - segments[j, 1]
            c = abs(dx[i] * ty - dy[i] * tx) / max(seg_len[j], 1e-12)
        else:
            k = j - m
            dot = dx[i] * (hx[i] - circles[k, 0]) + dy[i] * (hy[i] - circles[k, 1])
            c = abs(dot) / max(circles[k, 2], 1e-12)
        snr[i] += 10.0 * exponent * math.log10(min(max(c, 1e-3), 1.0))
