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

from math import isnan, sqrt

import numpy as np
from numpy import ceil, floor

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
    xs, ys, sa, ln, nrun, vals = fw[0], fw[1], fw[2], fw[3], fw[4], fw[5]
    cs, ks, t_lo, t_n, t_split = iw[0], iw[1], iw[4], iw[5], iw[6]
    link2 = link * link
    # the chains: cs[:nc + 1], first points and the end
    cs[0] = 0
    nc = 1
    for i in range(n - 1):
        dx = p[i + 1, 0] - p[i, 0]
        dy = p[i + 1, 1] - p[i, 1]
        dx *= dx
        dy *= dy
        if dx + dy > link2:
            cs[nc] = i + 1
            nc += 1
    cs[nc] = n
    # the kept chains' points (xs, ys) and first points among the kept (ks[:k + 1])
    m = 0
    k = 0
    for c in range(nc):
        if (cs[c + 1] - cs[c] >= min_points) | (min_points <= 1):
            ks[k] = m
            k += 1
            for i in range(cs[c], cs[c + 1]):
                xs[m] = p[i, 0]
                ys[m] = p[i, 1]
                m += 1
    ks[k] = m
    st = ks  # the current run starts, closed by m
    ns = 0  # their number
    if m > 0:
        # sa, the smoothed arc length s (the reference's _arc_steps accumulated), each chain's
        # length (ln) and number of runs (nrun)
        h = half_window
        lim = max_r * max_r
        inv_len = 1.0 / (2.0 * fill * max_r)
        sa[0] = 0.0
        any_multi = False
        unproven = False
        for c in range(k):
            lo = ks[c]
            hi = ks[c + 1] - 1
            for i in range(lo, hi + 1 if hi + 1 < m else m - 1):
                step = 0.0  # a chain's last point: no step into the next chain
                if i != hi:
                    a = i - (h - 1)
                    a = lo if a < lo else a
                    e = i + h
                    e = hi if e > hi else e
                    tx = xs[e] - xs[a]
                    ty = ys[e] - ys[a]
                    tx *= tx
                    ty *= ty
                    step = sqrt(tx + ty) / (e - a)
                sa[i + 1] = step if i == 0 else sa[i] + step
            length = sa[hi] - sa[lo]
            nr = ceil(length * inv_len)
            nr = 1.0 if nr < 1.0 else nr  # np.maximum(n, 1.0), nan included
            ln[c] = length
            nrun[c] = nr
            if nr > 1.0:
                any_multi = True
                ex = xs[hi] - xs[lo]
                ey = ys[hi] - ys[lo]
                ex *= ex
                ey *= ey
                unproven |= ex + ey <= (4.0 + 1e-6) * lim
        ns = k
        chains = unproven  # first the chains' statistics: the exact test, a chain within the bound is one run
        runs = any_multi  # then the chains cut into runs of equal s-length
        row = 1  # the row of iw that st is
        while True:
            if runs & (not chains):
                runs = False
                row = 2
                st = iw[row]
                ns = 0
                for c in range(k):
                    # a hair over S / n, so that the chain's last point (at S) falls in run n - 1, not n
                    width = ln[c] * (1.0 + 1e-9) / nrun[c]
                    width = 1.0 if ln[c] <= 0.0 else width
                    s0 = sa[ks[c]]
                    prev = 0.0
                    for i in range(ks[c], ks[c + 1]):
                        rk = floor((sa[i] - s0) / width)
                        if (i == ks[c]) | (rk != prev):
                            st[ns] = i
                            ns += 1
                        prev = rk
                st[ns] = m
            # the runs' centroids (cen) and squared radii (rad): np.add.reduceat, np.maximum.reduceat
            for j in range(ns):
                b = st[j]
                cnt = st[j + 1] - b
                for d in range(two):  # (a run-time bound: LLVM would copy the loop's body for a literal 2)
                    a = fw[d]
                    # numpy's pairwise sum of a[b + 1 : b + cnt], its recursion on a stack of tasks
                    # (first t_lo, count t_n, halves pushed t_split) and of partial sums (vals)
                    t_lo[0] = b + 1
                    t_n[0] = cnt - 1
                    t_split[0] = 0
                    ts = 1
                    vs = 0
                    while ts > 0:
                        lo = t_lo[ts - 1]
                        nn = t_n[ts - 1]
                        if nn < 8:
                            ts -= 1
                            res: float = -0.0
                            for i in range(lo, lo + nn):
                                res += a[i]
                            vals[vs] = res
                            vs += 1
                        elif nn <= 128:  # 8 accumulators over the whole blocks of 8, then the rest
                            ts -= 1
                            nb = lo + nn - (nn % 8)
                            for q in range(4 * two):
                                acc = a[lo + q]
                                for i in range(lo + q + 8, nb, 8):
                                    acc += a[i]
                                vals[vs + q] = acc
                            res = ((vals[vs] + vals[vs + 1]) + (vals[vs + 2] + vals[vs + 3])) + (
                                (vals[vs + 4] + vals[vs + 5]) + (vals[vs + 6] + vals[vs + 7])
                            )
                            for i in range(nb, lo + nn):
                                res += a[i]
                            vals[vs] = res
                            vs += 1
                        elif t_split[ts - 1] == 0:  # the halves: the second below, the first on top
                            t_split[ts - 1] = 1
                            n2 = nn // 2
                            n2 -= n2 % 8
                            t_lo[ts], t_n[ts], t_split[ts] = lo + n2, nn - n2, 0
                            t_lo[ts + 1], t_n[ts + 1], t_split[ts + 1] = lo, n2, 0
                            ts += 2
                        else:  # both halves summed: the first plus the second
                            ts -= 1
                            vs -= 1
                            vals[vs - 1] = vals[vs - 1] + vals[vs]
                    v = (a[b] + vals[0]) if cnt > 1 else a[b]
                    cen[j, d] = v / cnt
                far = 0.0
                cx, cy = cen[j, 0], cen[j, 1]
                for i in range(b, b + cnt):
                    dx = xs[i] - cx
                    dy = ys[i] - cy
                    v = dx * dx + dy * dy
                    if (i == b) | (v > far) | isnan(v):
                        far = v
                rad[j] = far
            if chains:
                chains = False
                for c in range(k):
                    if rad[c] <= lim:
                        nrun[c] = 1.0
                continue
            # cut every run over the bound near its s-midpoint, between its quarters: the new
            # starts in the other row
            nw = iw[3 if row == 2 else 2]
            n_new = 0
            for j in range(ns):
                b = st[j]
                cnt = st[j + 1] - b
                nw[n_new] = b
                n_new += 1
                if rad[j] > lim:
                    q = cnt // 4
                    q = 1 if q < 1 else q
                    # np.searchsorted(s, key): the first s[i] not below the key, nan last
                    key = 0.5 * (sa[b] + sa[b + cnt - 1])
                    lo = 0
                    hi = m
                    while lo < hi:
                        mid = (lo + hi) >> 1
                        sm = sa[mid]
                        if (sm < key) | ((key != key) & (sm == sm)):
                            lo = mid + 1
                        else:
                            hi = mid
                    lo = b + q if lo < b + q else lo
                    lo = b + cnt - q if lo > b + cnt - q else lo
                    nw[n_new] = lo
                    n_new += 1
            if n_new == ns:
                break
            nw[n_new] = m
            row = 3 if row == 2 else 2
            st = nw
            ns = n_new
        for j in range(ns):
            rad[j] = sqrt(rad[j])
    # the labels: each kept point its run's, in beam order
    j = 0
    run = -1
    for c in range(nc):
        kept = (cs[c + 1] - cs[c] >= min_points) | (min_points <= 1)
        for i in range(cs[c], cs[c + 1]):
            if kept:
                if j == st[run + 1]:
                    run += 1
                labels[i] = run
                j += 1
            else:
                labels[i] = -1
    return ns
