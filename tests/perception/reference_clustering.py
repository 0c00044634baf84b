"""The numpy twin of the ordered clustering path (``omniant.perception.clustering._cluster_ordered``):
its implementation before the compiled kernel (``clustering_kernels.ordered_clusters``), kept here
verbatim as the reference the kernel is held to bit for bit in ``test_clustering_kernels.py``."""

from __future__ import annotations

import numpy as np

from omniant.core.types import FloatArray, IntArray
from omniant.perception.clustering import ARC_HALF_WINDOW, ORDERED_FILL
from omniant.perception.params import ClusteringParams


def _arc_steps(xy: FloatArray, cut: IntArray, lo: IntArray, hi: IntArray) -> FloatArray:
    """Smoothed length ``l_k`` ``(N-1,)`` of every step ``k -> k+1`` of ordered chains ``xy`` ``(2, N)``.

    ``l_k = |p[e_k] - p[a_k]| / (e_k - a_k)`` with the window ``a_k = max(k - h + 1, lo_k)``,
    ``e_k = min(k + h, hi_k)``, ``h = ARC_HALF_WINDOW``, clamped to the chain of point ``k``
    (``lo``, ``hi`` ``(N,)``: first and last index of each point's chain): the mean step length
    over a chord of up to ``2 h - 1`` steps. On a straight, evenly sampled run that is the step length
    itself; on a noisy one the noise counts once per chord instead of once per step. The steps
    that break chains (indices ``cut``) get length 0, so ``s = cumsum(l)`` never decreases.
    """
    h = ARC_HALF_WINDOW
    k = np.arange(xy.shape[1] - 1)
    a = k - (h - 1)
    np.maximum(a, lo[:-1], out=a)
    e = k + h
    np.minimum(e, hi[:-1], out=e)
    t = xy.take(e, axis=1)
    t -= xy.take(a, axis=1)
    t *= t
    steps: FloatArray = t[0] + t[1]
    np.sqrt(steps, out=steps)
    e -= a
    e[cut] = 1  # a chain's last point: e_k = k, possibly == a_k
    steps /= e
    steps[cut] = 0.0
    return steps


def _run_stats(xy: FloatArray, starts: IntArray) -> tuple[IntArray, FloatArray, FloatArray]:
    """Counts ``(K,)``, centroids ``(2, K)`` and squared radii ``(K,)`` of the contiguous runs
    ``starts[j] .. starts[j+1] - 1`` of the points ``xy`` ``(2, N)`` (``starts[0] == 0``, increasing).
    """
    cnt = np.empty(starts.shape[0], dtype=np.int64)
    np.subtract(starts[1:], starts[:-1], out=cnt[:-1])
    cnt[-1] = xy.shape[1] - starts[-1]
    cen = np.add.reduceat(xy, starts, axis=1)
    cen /= cnt
    off = xy - cen.repeat(cnt, axis=1)
    off *= off
    r2: FloatArray = np.maximum.reduceat(off[0] + off[1], starts)
    return cnt, cen, r2


def reference_cluster_ordered(
    points: FloatArray, params: ClusteringParams, want_labels: bool = True
) -> tuple[IntArray | None, FloatArray, FloatArray]:
    """The ordered (beam-order) path: labels ``(N,)`` (-1 = dropped), centroids ``(K, 2)``, radii.

    Chains break where ``|p[i+1] - p[i]| > link_distance_m``; a chain whose radius is within
    ``max_radius`` is one cluster, as in the general method. Along every other chain ``s =
    cumsum(l)`` (``_arc_steps``); a chain of length ``S = s_last - s_first`` is cut into ``n =
    ceil(S / L)`` runs of ``s``-length ``S / n <= L = 2 * ORDERED_FILL * max_radius``. A run of
    true arc length ``Lc`` has all members within ``Lc`` of each other and its centroid in their
    convex hull, so its radius is at most ``Lc``; the smoothed ``s`` tracks the arc length well
    enough that the radius is almost always below ``max_radius``, and every run that is not is
    split at the point nearest its ``s``-midpoint, kept between its first and last quarter, in
    rounds until none is. Labels are ``0..K-1`` in beam order.
    """
    p = np.asarray(points, dtype=np.float64)
    n = p.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros(0)
    xy = p.T.copy()  # (2, N)
    d = xy[:, 1:] - xy[:, :-1]
    d *= d
    link = params.link_distance_m
    brk = d[0] + d[1] > link * link
    cut = brk.nonzero()[0]
    chain_lo = np.empty(cut.shape[0] + 1, dtype=np.int64)  # first point of every chain
    chain_lo[0] = 0
    np.add(cut, 1, out=chain_lo[1:])
    keep_idx = None
    if params.min_points > 1:
        chain_n = np.diff(chain_lo, append=n)
        ok = chain_n >= params.min_points
        if not ok.all():
            keep_idx = np.flatnonzero(ok.repeat(chain_n))
            if keep_idx.shape[0] == 0:
                return np.full(n, -1, dtype=np.int64), np.zeros((0, 2)), np.zeros(0)
            xy = xy[:, keep_idx]
            kept_n = chain_n[ok]
            chain_lo = np.cumsum(kept_n) - kept_n
            cut = chain_lo[1:] - 1
    max_r = params.max_cluster_radius_m
    lim = max_r * max_r
    m = xy.shape[1]
    chain_n = np.empty(chain_lo.shape[0], dtype=np.int64)
    np.subtract(chain_lo[1:], chain_lo[:-1], out=chain_n[:-1])
    chain_n[-1] = m - chain_lo[-1]
    chain_hi = chain_lo + (chain_n - 1)
    # Chains longer than one run (in s) are split unless their radius is within the bound. Their
    # radius is at least half the distance between any two members (both are within r of the
    # centroid), so two members over 2 max_r apart (with a relative margin far above rounding)
    # prove a chain too big without its statistics, which are computed only otherwise.
    s = np.empty(m)
    s[0] = 0.0
    np.add.accumulate(_arc_steps(xy, cut, chain_lo.repeat(chain_n), chain_hi.repeat(chain_n)), out=s[1:])
    s0 = s.take(chain_lo)
    length = s.take(chain_hi) - s0
    n_runs = np.ceil(length * (1.0 / (2.0 * ORDERED_FILL * max_r)))
    np.maximum(n_runs, 1.0, out=n_runs)
    multi = n_runs > 1.0
    if np.count_nonzero(multi):
        ends = xy.take(chain_hi, axis=1)
        ends -= xy.take(chain_lo, axis=1)
        ends *= ends
        unproven = multi & (ends[0] + ends[1] <= (4.0 + 1e-6) * lim)
        if np.count_nonzero(unproven):  # the exact test, as the reference does it
            n_runs[_run_stats(xy, chain_lo)[2] <= lim] = 1.0
        # a hair over S / n, so that the chain's last point (at S) falls in run n - 1, not n
        width = length * (1.0 + 1e-9) / n_runs
        width[length <= 0.0] = 1.0  # coincident points
        run = s - s0.repeat(chain_n)
        run /= width.repeat(chain_n)
        np.floor(run, out=run)
        new = np.empty(m, dtype=np.bool_)
        new[0] = True
        np.not_equal(run[1:], run[:-1], out=new[1:])
        new[chain_lo] = True
        starts = new.nonzero()[0]
    else:
        starts = chain_lo
    cnt, cen, r2 = _run_stats(xy, starts)
    over = (r2 > lim).nonzero()[0]
    while over.shape[0]:
        b = starts.take(over)
        c = cnt.take(over)  # >= 2: a single point has radius 0
        q = np.maximum(c // 4, 1)
        mid = s.searchsorted(0.5 * (s.take(b) + s.take(b + c - 1)))
        starts = np.sort(np.concatenate((starts, np.clip(mid, b + q, b + c - q))))
        cnt, cen, r2 = _run_stats(xy, starts)
        over = (r2 > lim).nonzero()[0]
    if not want_labels:
        return None, cen.T.copy(), np.sqrt(r2)
    g = np.arange(starts.shape[0]).repeat(cnt)
    if keep_idx is not None:
        labels = np.full(n, -1, dtype=np.int64)
        labels[keep_idx] = g
        g = labels
    return g, cen.T.copy(), np.sqrt(r2)
