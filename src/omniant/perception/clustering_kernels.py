"""The compiled kernel of the ordered (beam-order) clustering path, ``clustering._cluster_ordered``.

Imported on first use (``omniant.core.jit``). Its numpy reference twin (the implementation before
this kernel) is ``tests/perception/reference_clustering.py``; ``tests/perception/test_clustering_kernels.py``
holds the two equal, bit for bit, on seeded random point sets and parameters.

Every float is the same IEEE operation in the same order as in the reference. A run's centroid
there is ``np.add.reduceat``, which numpy computes as the run's first value plus the *pairwise* sum
of the rest (``pairwise_sum`` in numpy's ``loops_utils.h.src``: 8 accumulators in blocks of up to
128 values, halves above); ``_pairwise`` is that sum, step for step.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def _pairwise(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise sum of ``a[lo:lo + n]``."""
    if n < 8:
        res: float = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
        r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
        i = 8
        while i < n - (n % 8):
            j = lo + i
            r0 += a[j]
            r1 += a[j + 1]
            r2 += a[j + 2]
            r3 += a[j + 3]
            r4 += a[j + 4]
            r5 += a[j + 5]
            r6 += a[j + 6]
            r7 += a[j + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[lo + i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise(a, lo, n2) + _pairwise(a, lo + n2, n - n2)


@njit
def _run_stats(
    x: np.ndarray, y: np.ndarray, starts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Counts, centroids ``cx``, ``cy`` and squared radii ``(K,)`` of the contiguous runs from
    ``starts`` (``starts[0] == 0``, increasing) to the end of ``x``, ``y``: ``np.add.reduceat``
    (the first value plus the pairwise sum of the rest) over the count, ``np.maximum.reduceat``."""
    k = starts.shape[0]
    m = x.shape[0]
    cnt = np.empty(k, dtype=np.int64)
    cx = np.empty(k)
    cy = np.empty(k)
    r2 = np.empty(k)
    for j in range(k):
        b = starts[j]
        e = starts[j + 1] if j + 1 < k else m
        c = e - b
        cnt[j] = c
        mx = (x[b] + _pairwise(x, b + 1, c - 1)) if c > 1 else x[b]
        my = (y[b] + _pairwise(y, b + 1, c - 1)) if c > 1 else y[b]
        mx /= c
        my /= c
        cx[j] = mx
        cy[j] = my
        far = 0.0
        for i in range(b, e):
            dx = x[i] - mx
            dy = y[i] - my
            v = dx * dx + dy * dy
            if i == b or v > far or math.isnan(v):
                far = v
        r2[j] = far
    return cnt, cx, cy, r2


@njit
def ordered_clusters(
    p: np.ndarray, link: float, max_r: float, min_points: int, fill: float, half_window: int,
    labels: np.ndarray, cen: np.ndarray, rad: np.ndarray,
) -> int:  # fmt: skip
    """``_cluster_ordered`` (``omniant.perception.clustering``) on points ``p`` ``(N, 2)``, ``N >= 1``:
    writes the labels ``(N,)`` (-1 = dropped) and, in the first ``K`` rows of ``cen`` ``(N, 2)`` and
    ``rad`` ``(N,)``, the centroids and radii; returns ``K``. ``fill`` is ``ORDERED_FILL`` and
    ``half_window`` ``ARC_HALF_WINDOW``."""
    n = p.shape[0]
    link2 = link * link
    brk = np.zeros(n, dtype=np.bool_)  # brk[i]: a chain ends at point i (not the last point)
    n_chains = 1
    for i in range(n - 1):
        dx = p[i + 1, 0] - p[i, 0]
        dy = p[i + 1, 1] - p[i, 1]
        dx *= dx
        dy *= dy
        if dx + dy > link2:
            brk[i] = True
            n_chains += 1
    chain_of = np.empty(n, dtype=np.int64)
    chain_len = np.zeros(n_chains, dtype=np.int64)
    c = 0
    for i in range(n):
        chain_of[i] = c
        chain_len[c] += 1
        if brk[i]:
            c += 1
    keep = np.empty(n, dtype=np.bool_)
    m = 0
    for i in range(n):
        keep[i] = chain_len[chain_of[i]] >= min_points or min_points <= 1
        if keep[i]:
            m += 1
    labels[:] = -1
    if m == 0:
        return 0
    x = np.empty(m)
    y = np.empty(m)
    lo = np.empty(m, dtype=np.int64)  # first and last point of each kept point's chain
    hi = np.empty(m, dtype=np.int64)
    chain_lo = np.empty(n_chains, dtype=np.int64)
    k = 0
    j = 0
    for i in range(n):
        if keep[i]:
            x[j] = p[i, 0]
            y[j] = p[i, 1]
            if j == 0 or chain_of[i] != chain_of[i - 1]:  # (a dropped point is another chain's)
                chain_lo[k] = j
                k += 1
            lo[j] = chain_lo[k - 1]
            j += 1
    chain_lo = chain_lo[:k]
    chain_hi = np.empty(k, dtype=np.int64)
    for c in range(k):
        chain_hi[c] = (chain_lo[c + 1] if c + 1 < k else m) - 1
    c = 0
    for i in range(m):
        if c + 1 < k and i == chain_lo[c + 1]:
            c += 1
        hi[i] = chain_hi[c]
    # s: the smoothed arc length (the reference's _arc_steps, accumulated)
    h = half_window
    s = np.empty(m)
    s[0] = 0.0
    for i in range(m - 1):
        if i == hi[i]:  # a chain's last point: no step into the next chain
            step = 0.0
        else:
            a = max(i - (h - 1), lo[i])
            e = min(i + h, hi[i])
            tx = x[e] - x[a]
            ty = y[e] - y[a]
            tx *= tx
            ty *= ty
            step = math.sqrt(tx + ty) / (e - a)
        s[i + 1] = step if i == 0 else s[i] + step
    lim = max_r * max_r
    inv_len = 1.0 / (2.0 * fill * max_r)
    length = np.empty(k)
    n_runs = np.empty(k)
    any_multi = False
    unproven = False
    for c in range(k):
        length[c] = s[chain_hi[c]] - s[chain_lo[c]]
        nr = np.ceil(length[c] * inv_len)
        n_runs[c] = 1.0 if nr < 1.0 else nr  # np.maximum(n, 1.0), nan included
        if n_runs[c] > 1.0:
            any_multi = True
            ex = x[chain_hi[c]] - x[chain_lo[c]]
            ey = y[chain_hi[c]] - y[chain_lo[c]]
            ex *= ex
            ey *= ey
            if ex + ey <= (4.0 + 1e-6) * lim:
                unproven = True
    if any_multi:
        if unproven:  # the exact test: a chain within the bound is one run
            r2c = _run_stats(x, y, chain_lo)[3]
            for c in range(k):
                if r2c[c] <= lim:
                    n_runs[c] = 1.0
        new = np.zeros(m, dtype=np.bool_)
        for c in range(k):
            # a hair over S / n, so that the chain's last point (at S) falls in run n - 1, not n
            width = length[c] * (1.0 + 1e-9) / n_runs[c]
            if length[c] <= 0.0:
                width = 1.0
            s0 = s[chain_lo[c]]
            prev = 0.0
            for i in range(chain_lo[c], chain_hi[c] + 1):
                run = np.floor((s[i] - s0) / width)
                new[i] = i == chain_lo[c] or run != prev
                prev = run
        starts = np.flatnonzero(new)
    else:
        starts = chain_lo
    cnt, cx, cy, r2 = _run_stats(x, y, starts)
    while True:  # cut every run over the bound near its s-midpoint, between its quarters
        cuts = np.zeros(m, dtype=np.bool_)
        n_over = 0
        for j in range(starts.shape[0]):
            if r2[j] > lim:
                n_over += 1
                b = starts[j]
                cj = cnt[j]
                q = max(cj // 4, 1)
                mid = np.searchsorted(s, 0.5 * (s[b] + s[b + cj - 1]))
                cuts[min(max(mid, b + q), b + cj - q)] = True
        if n_over == 0:
            break
        for j in range(starts.shape[0]):
            cuts[starts[j]] = True
        starts = np.flatnonzero(cuts)
        cnt, cx, cy, r2 = _run_stats(x, y, starts)
    kk = starts.shape[0]
    for j in range(kk):
        cen[j, 0] = cx[j]
        cen[j, 1] = cy[j]
        rad[j] = math.sqrt(r2[j])
    j = 0
    run = -1
    for i in range(n):
        if keep[i]:
            if run + 1 < kk and j == starts[run + 1]:
                run += 1
            labels[i] = run
            j += 1
    return kk
