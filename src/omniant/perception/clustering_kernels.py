"""The compiled kernel of the ordered (beam-order) clustering path, ``clustering._cluster_ordered``.

Imported on first use (``omniant.core.jit``). Its numpy reference twin (the implementation before
this kernel) is ``tests/perception/reference_clustering.py``; ``tests/perception/test_perception_kernels.py``
holds the two equal, bit for bit, on seeded random point sets and parameters.

Every float is the same IEEE operation in the same order as in the reference. A run's centroid
there is ``np.add.reduceat``, which numpy computes as the run's first value plus the *pairwise* sum
of the rest (``pairwise_sum`` in numpy's ``loops_utils.h.src``: below 8 values a plain sum from
-0.0, up to 128 values 8 accumulators in blocks of 8, above that the two halves, the first a
multiple of 8, added): the kernel does that sum step for step, its recursion unrolled onto a stack.

One function that allocates nothing and calls no numpy routine: numba compiles every helper and
every array routine apart, each a few tenths of a second on a cold cache (a first run on a new
machine), and linked into each caller again; the caller passes the scratch buffers.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def ordered_clusters(
    p: np.ndarray, link: float, max_r: float, min_points: int, fill: float, half_window: int,
    fw: np.ndarray, iw: np.ndarray, labels: np.ndarray, cen: np.ndarray, rad: np.ndarray,
) -> int:  # fmt: skip
    """``_cluster_ordered`` (``omniant.perception.clustering``) on points ``p`` ``(N, 2)``, ``N >= 1``:
    writes the labels ``(N,)`` (-1 = dropped) and, in the first ``K`` rows of ``cen`` ``(N, 2)`` and
    ``rad`` ``(N,)``, the centroids and radii; returns ``K``. ``fill`` is ``ORDERED_FILL`` and
    ``half_window`` ``ARC_HALF_WINDOW``. Scratch: ``fw`` ``(6, N)`` floats (the kept points' x, y,
    their arc length ``s``, each chain's length and run count, the pairwise sums' stack), ``iw``
    ``(7, N + 1)`` ints (the chains' first points, before and after dropping the short ones, two
    rows of run starts, the pairwise sums' stack), each list of starts closed by its end."""
    n, two = p.shape[0], p.shape[1]
    link2 = link * link
    # the chains: iw[0, :nc + 1], first points and the end
    iw[0, 0] = 0
    nc = 1
    for i in range(n - 1):
        dx = p[i + 1, 0] - p[i, 0]
        dy = p[i + 1, 1] - p[i, 1]
        dx *= dx
        dy *= dy
        if dx + dy > link2:
            iw[0, nc] = i + 1
            nc += 1
    iw[0, nc] = n
    # the kept chains' points (fw[0], fw[1]) and first points (iw[1, :k + 1]) among the kept
    m = 0
    k = 0
    for c in range(nc):
        if iw[0, c + 1] - iw[0, c] >= min_points or min_points <= 1:
            iw[1, k] = m
            k += 1
            for i in range(iw[0, c], iw[0, c + 1]):
                fw[0, m] = p[i, 0]
                fw[1, m] = p[i, 1]
                m += 1
    iw[1, k] = m
    src = 1  # the row of the current run starts
    ns = 0  # their number
    if m > 0:
        # s, the smoothed arc length (fw[2], the reference's _arc_steps accumulated), and each
        # chain's length (fw[3]) and number of runs (fw[4])
        h = half_window
        lim = max_r * max_r
        inv_len = 1.0 / (2.0 * fill * max_r)
        fw[2, 0] = 0.0
        any_multi = False
        unproven = False
        for c in range(k):
            lo = iw[1, c]
            hi = iw[1, c + 1] - 1
            for i in range(lo, hi + 1 if hi + 1 < m else m - 1):
                step = 0.0  # a chain's last point: no step into the next chain
                if i != hi:
                    a = i - (h - 1)
                    if a < lo:
                        a = lo
                    e = i + h
                    if e > hi:
                        e = hi
                    tx = fw[0, e] - fw[0, a]
                    ty = fw[1, e] - fw[1, a]
                    tx *= tx
                    ty *= ty
                    step = math.sqrt(tx + ty) / (e - a)
                fw[2, i + 1] = step if i == 0 else fw[2, i] + step
            length = fw[2, hi] - fw[2, lo]
            nr = np.ceil(length * inv_len)
            nr = 1.0 if nr < 1.0 else nr  # np.maximum(n, 1.0), nan included
            fw[3, c] = length
            fw[4, c] = nr
            if nr > 1.0:
                any_multi = True
                ex = fw[0, hi] - fw[0, lo]
                ey = fw[1, hi] - fw[1, lo]
                ex *= ex
                ey *= ey
                if ex + ey <= (4.0 + 1e-6) * lim:
                    unproven = True
        ns = k
        chains = unproven  # first the chains' statistics: the exact test, a chain within the bound is one run
        runs = any_multi  # then the chains cut into runs of equal s-length
        while True:
            if runs and not chains:
                runs = False
                src = 2
                ns = 0
                for c in range(k):
                    # a hair over S / n, so that the chain's last point (at S) falls in run n - 1, not n
                    width = fw[3, c] * (1.0 + 1e-9) / fw[4, c]
                    if fw[3, c] <= 0.0:
                        width = 1.0
                    s0 = fw[2, iw[1, c]]
                    prev = 0.0
                    for i in range(iw[1, c], iw[1, c + 1]):
                        run = np.floor((fw[2, i] - s0) / width)
                        if i == iw[1, c] or run != prev:
                            iw[2, ns] = i
                            ns += 1
                        prev = run
                iw[2, ns] = m
            # the runs' centroids (cen) and squared radii (rad): np.add.reduceat, np.maximum.reduceat
            for j in range(ns):
                b = iw[src, j]
                cnt = iw[src, j + 1] - b
                for d in range(two):  # (a run-time bound: LLVM would copy the loop's body for a literal 2)
                    # numpy's pairwise sum of fw[d, b + 1 : b + cnt], its recursion on a stack of
                    # tasks (iw[4:7]: first, count, halves pushed) and of partial sums (fw[5])
                    iw[4, 0] = b + 1
                    iw[5, 0] = cnt - 1
                    iw[6, 0] = 0
                    ts = 1
                    vs = 0
                    while ts > 0:
                        lo = iw[4, ts - 1]
                        nn = iw[5, ts - 1]
                        if nn < 8:
                            ts -= 1
                            res: float = -0.0
                            for i in range(lo, lo + nn):
                                res += fw[d, i]
                            fw[5, vs] = res
                            vs += 1
                        elif nn <= 128:  # 8 accumulators over the whole blocks of 8, then the rest
                            ts -= 1
                            nb = lo + nn - (nn % 8)
                            for q in range(4 * two):
                                acc = fw[d, lo + q]
                                for i in range(lo + q + 8, nb, 8):
                                    acc += fw[d, i]
                                fw[5, vs + q] = acc
                            res = ((fw[5, vs] + fw[5, vs + 1]) + (fw[5, vs + 2] + fw[5, vs + 3])) + (
                                (fw[5, vs + 4] + fw[5, vs + 5]) + (fw[5, vs + 6] + fw[5, vs + 7])
                            )
                            for i in range(nb, lo + nn):
                                res += fw[d, i]
                            fw[5, vs] = res
                            vs += 1
                        elif iw[6, ts - 1] == 0:  # the halves: the second below, the first on top
                            iw[6, ts - 1] = 1
                            n2 = nn // 2
                            n2 -= n2 % 8
                            iw[4, ts], iw[5, ts], iw[6, ts] = lo + n2, nn - n2, 0
                            iw[4, ts + 1], iw[5, ts + 1], iw[6, ts + 1] = lo, n2, 0
                            ts += 2
                        else:  # both halves summed: the first plus the second
                            ts -= 1
                            vs -= 1
                            fw[5, vs - 1] = fw[5, vs - 1] + fw[5, vs]
                    v = (fw[d, b] + fw[5, 0]) if cnt > 1 else fw[d, b]
                    cen[j, d] = v / cnt
                far = 0.0
                for i in range(b, b + cnt):
                    dx = fw[0, i] - cen[j, 0]
                    dy = fw[1, i] - cen[j, 1]
                    v = dx * dx + dy * dy
                    if i == b or v > far or math.isnan(v):
                        far = v
                rad[j] = far
            if chains:
                chains = False
                for c in range(k):
                    if rad[c] <= lim:
                        fw[4, c] = 1.0
                continue
            # cut every run over the bound near its s-midpoint, between its quarters: the new
            # starts in the other row
            dst = 3 if src == 2 else 2
            n_new = 0
            for j in range(ns):
                b = iw[src, j]
                cnt = iw[src, j + 1] - b
                iw[dst, n_new] = b
                n_new += 1
                if rad[j] > lim:
                    q = cnt // 4
                    if q < 1:
                        q = 1
                    # np.searchsorted(s, key): the first s[i] not below the key, nan last
                    key = 0.5 * (fw[2, b] + fw[2, b + cnt - 1])
                    lo = 0
                    hi = m
                    while lo < hi:
                        mid = (lo + hi) >> 1
                        sm = fw[2, mid]
                        if sm < key or (key != key and sm == sm):
                            lo = mid + 1
                        else:
                            hi = mid
                    if lo < b + q:
                        lo = b + q
                    if lo > b + cnt - q:
                        lo = b + cnt - q
                    iw[dst, n_new] = lo
                    n_new += 1
            if n_new == ns:
                break
            iw[dst, n_new] = m
            src = dst
            ns = n_new
        for j in range(ns):
            rad[j] = math.sqrt(rad[j])
    # the labels: each kept point its run's, in beam order
    j = 0
    run = -1
    for c in range(nc):
        kept = iw[0, c + 1] - iw[0, c] >= min_points or min_points <= 1
        for i in range(iw[0, c], iw[0, c + 1]):
            if kept:
                if j == iw[src, run + 1]:
                    run += 1
                labels[i] = run
                j += 1
            else:
                labels[i] = -1
    return ns
