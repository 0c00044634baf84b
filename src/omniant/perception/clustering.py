"""Proximity clustering of obstacle points into disks of bounded radius.

Two stages (docs/perception.md):

1. **Linking** (single linkage): two points closer than ``link_distance_m`` belong to the same
   group, and groups are the connected components of that relation. For a LIDAR scan in beam
   order (``ordered=True``) it is enough to cut the sequence wherever two consecutive points are
   farther apart than the link distance (one pass over ``N - 1`` gaps). For points in no particular
   order (RADAR, fused sets) the general method finds every close pair with a k-d tree
   (``scipy.spatial.cKDTree.query_pairs``) and labels the components of the resulting graph
   (``scipy.sparse.csgraph.connected_components``). Groups with fewer than ``min_points`` points
   are dropped.
2. **Splitting** to bounded radius. Two methods, with the same guarantee:

   - *Ordered chains* (``ordered=True``, the LIDAR path, ``_cluster_ordered``): one compiled
     pass (``clustering_kernels``). A chain within the bound stays whole; every other chain gets a
     smoothed arc-length coordinate ``s`` (step lengths are moving-window chords, see
     ``_cluster_ordered``) and is cut into
     ``n = ceil(S / (2 * ORDERED_FILL * max_radius))`` runs of equal ``s``-length, ``S`` being the
     chain's length, so a wall never ends in a sliver. Clusters are contiguous runs of the scan,
     in beam order. Any run still over the bound (a corner, a zig-zag, density skew) is cut in two
     near its ``s``-midpoint, all such runs at once, until none is; a cut leaves at least a
     quarter of the points on each side, so this takes ``O(log N)`` rounds.
   - *General* (``ordered=False``, ``_cluster``): every group whose radius exceeds
     ``max_cluster_radius_m`` is cut into ``n = ceil(extent / (2 * FILL * max_radius))`` equal
     slabs across its principal direction (the major axis of its scatter matrix); any slab still
     too big is bisected at the middle of its own principal extent, recursively. A bisection
     always leaves two non-empty parts, so this ends.

   On return every cluster's radius is at most ``max_cluster_radius_m``. A wall thus becomes a
   chain of small overlapping disks hugging it instead of one circle that closes every passage
   beside it.

A cluster is reported as its centroid (mean of its member points) and radius (distance from the
centroid to its farthest member), so the union of the cluster disks covers every point kept.

The general slab splitter (:func:`slab_cluster_labels`) is also a reference the tests hold the
ordered fast path to: both give the same radius guarantee.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from omniant.core.types import BoolArray, Clusters, FloatArray, IntArray
from omniant.perception.params import ClusteringParams

FILL = 0.85
"""Fraction of the largest allowed diameter a first-pass slab spans along the principal axis.

Slightly below 1 so that moderate density skew and the thickness of a noisy wall rarely push a slab
over the limit (which would cost a recursive bisection)."""

ORDERED_FILL = 0.8
"""``ORDERED_FILL * 2 * max_radius`` bounds the ``s``-length of a first-pass run of an ordered chain.

Lower than ``FILL``: a run's centroid leans towards its denser end (beam spacing on a wall grows
with range and incidence) and noise thickens the run, so a run of length ``2 max_radius`` would
often be over the bound. 0.8 is a measured trade-off (**assumption**): on the 4330 scans of the
shipped courses' trials (both courses, both plant presets, static and moving, two seeds), 1.0 % of
the runs (in 11 % of the scans) need a cutting round, and there are 5.9 % more clusters than the
general method makes."""

ARC_HALF_WINDOW = 4
"""Half width (in beams) of the moving chord behind the arc-length coordinate of ``_cluster_ordered``.

The URG-04LX's range noise (sigma 15 mm, datasheet accuracy +-30 mm read as 2 sigma) is several
times its beam spacing on a near wall (6 mm at 1 m), so the plain polyline length of a noisy
wall is several times its true length. A chord over ``2 * 4 - 1 = 7`` steps averages that out while
staying short next to the corners of the course's boxes (an **assumption**, tuned with
``ORDERED_FILL``)."""


def link_groups(points: FloatArray, link_distance_m: float, ordered: bool = False) -> tuple[IntArray, int]:
    """Single-linkage group labels ``(N,)`` in ``0..G-1`` (in order of first appearance) and ``G``.

    ``ordered=True``: points are consecutive beams of one scan; a new group starts after every
    gap ``|p[i+1] - p[i]| > link_distance_m``. ``ordered=False``: points ``i, j`` are linked when
    ``|p_i - p_j| <= link_distance_m`` and groups are connected components.
    """
    p = np.asarray(points, dtype=np.float64)
    n = p.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64), 0
    if ordered:
        g = np.empty(n, dtype=np.int64)
        g[0] = 0
        d = np.diff(p, axis=0)
        np.cumsum((d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) > link_distance_m * link_distance_m, out=g[1:])
        return g, int(g[-1]) + 1
    pairs = cKDTree(p).query_pairs(link_distance_m, output_type="ndarray")
    graph = coo_matrix((np.ones(pairs.shape[0], dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    return np.asarray(labels, dtype=np.int64), int(count)


def _stats(x: FloatArray, y: FloatArray, g: IntArray, k: int) -> tuple[FloatArray, ...]:
    """Per-label centroid ``cx, cy`` and radius ``r`` ``(k,)``, and member offsets ``dx, dy`` ``(N,)``."""
    cnt = np.bincount(g, minlength=k)
    cx = np.bincount(g, weights=x, minlength=k) / cnt
    cy = np.bincount(g, weights=y, minlength=k) / cnt
    dx = x - cx[g]
    dy = y - cy[g]
    r2 = np.zeros(k, dtype=np.float64)
    np.maximum.at(r2, g, dx * dx + dy * dy)
    return cx, cy, np.sqrt(r2), dx, dy


def _slabs(
    dx: FloatArray, dy: FloatArray, g: IntArray, k: int, big: BoolArray, max_r: float
) -> tuple[IntArray, int]:
    """Cut every ``big`` group into slabs across its principal axis; returns new labels and count."""
    sxx = np.bincount(g, weights=dx * dx, minlength=k)
    sxy = np.bincount(g, weights=dx * dy, minlength=k)
    syy = np.bincount(g, weights=dy * dy, minlength=k)
    ang = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # major axis of the 2x2 scatter matrix
    t = dx * np.cos(ang)[g] + dy * np.sin(ang)[g]
    tmin = np.full(k, np.inf)
    tmax = np.full(k, -np.inf)
    np.minimum.at(tmin, g, t)
    np.maximum.at(tmax, g, t)
    extent = tmax - tmin
    n = np.where(big, np.maximum(np.ceil(extent / (2.0 * FILL * max_r)), 1.0), 1.0).astype(np.int64)
    width = np.where(extent > 0.0, extent / n, 1.0)
    chunk = np.minimum(((t - tmin[g]) / width[g]).astype(np.int64), n[g] - 1)
    offset = np.cumsum(n) - n
    lab = offset[g] + chunk
    total = int(n.sum())
    used = np.bincount(lab, minlength=total) > 0  # slabs may be empty (gaps, corners)
    if used.all():
        return lab, total
    remap = np.cumsum(used) - 1
    return remap[lab], int(used.sum())


def _bisect(points: FloatArray, members: IntArray, max_r: float) -> list[IntArray]:
    """Recursively bisect one cluster (indices ``members``) until every part has radius <= ``max_r``."""
    out: list[IntArray] = []
    stack = [members]
    while stack:
        idx = stack.pop()
        p = points[idx]
        d = p - p.mean(axis=0)
        if idx.shape[0] < 2 or float(np.sqrt((d * d).sum(axis=1)).max()) <= max_r:
            out.append(idx)
            continue
        sxx, sxy, syy = float(d[:, 0] @ d[:, 0]), float(d[:, 0] @ d[:, 1]), float(d[:, 1] @ d[:, 1])
        ang = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
        t = d[:, 0] * math.cos(ang) + d[:, 1] * math.sin(ang)
        mid = 0.5 * (float(t.min()) + float(t.max()))
        low = t < mid  # t.min() < mid <= t.max() whenever the radius is > 0: both parts non-empty
        if low.all() or not low.any():  # pragma: no cover - guard against a degenerate projection
            low = np.arange(idx.shape[0]) < idx.shape[0] // 2
        stack.append(idx[~low])
        stack.append(idx[low])
    return out


def _cluster(
    points: FloatArray, params: ClusteringParams, ordered: bool
) -> tuple[IntArray, FloatArray, FloatArray]:
    """General method (slabs, then bisection): labels ``(N,)`` (-1 = dropped), centroids ``(K, 2)``
    and radii ``(K,)``. ``ordered`` only selects the linker."""
    p = np.asarray(points, dtype=np.float64)
    n = p.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros(0)
    g, k = link_groups(p, params.link_distance_m, ordered)
    keep_idx = None
    if params.min_points > 1:
        ok = np.bincount(g, minlength=k) >= params.min_points
        if not ok.all():
            remap = np.cumsum(ok) - 1
            keep_idx = np.flatnonzero(ok[g])
            g = remap[g[keep_idx]]
            k = int(ok.sum())
            p = p[keep_idx]
            if k == 0:
                return np.full(n, -1, dtype=np.int64), np.zeros((0, 2)), np.zeros(0)
    x, y = p[:, 0], p[:, 1]
    max_r = params.max_cluster_radius_m
    cx, cy, rad, dx, dy = _stats(x, y, g, k)
    big = rad > max_r
    if big.any():
        g, k = _slabs(dx, dy, g, k, big, max_r)
        cx, cy, rad, dx, dy = _stats(x, y, g, k)
        over = np.flatnonzero(rad > max_r)
        if over.shape[0]:
            g = g.copy()
            for lab in over:
                parts = _bisect(p, np.flatnonzero(g == lab), max_r)
                for part in parts[1:]:
                    g[part] = k
                    k += 1
            cx, cy, rad, _, _ = _stats(x, y, g, k)
    cen = np.stack([cx, cy], axis=1)
    if keep_idx is None:
        labels = g
    else:
        labels = np.full(n, -1, dtype=np.int64)
        labels[keep_idx] = g
    return labels, cen, rad


def _cluster_ordered(points: FloatArray, params: ClusteringParams) -> tuple[IntArray, FloatArray, FloatArray]:
    """The ordered (beam-order) path: labels ``(N,)`` (-1 = dropped), centroids ``(K, 2)``, radii.

    Chains break where ``|p[i+1] - p[i]| > link_distance_m``; a chain whose radius is within
    ``max_radius`` is one cluster, as in the general method. Along every other chain ``s`` is a
    smoothed arc length: step ``k`` counts as ``|p[e] - p[a]| / (e - a)``, the mean step over the
    chord from ``a = max(k - h + 1, first)`` to ``e = min(k + h, last)`` (``h = ARC_HALF_WINDOW``,
    clamped to the chain; 0 across a chain break). A chain of length ``S = s_last - s_first`` is cut
    into ``n = ceil(S / L)`` runs of ``s``-length ``S / n <= L = 2 * ORDERED_FILL * max_radius``. A
    run of true arc length ``Lc`` has all members within ``Lc`` of each other and its centroid in
    their convex hull, so its radius is at most ``Lc``; the smoothed ``s`` tracks the arc length
    well enough that the radius is almost always below ``max_radius``, and every run that is not is
    split at the point nearest its ``s``-midpoint, kept between its first and last quarter, in
    rounds until none is. Labels are ``0..K-1`` in beam order.

    Two members over ``2 max_r`` apart (with a relative margin far above rounding) prove a chain too
    big without its statistics (its radius is at least half their distance), which are computed only
    otherwise. The compiled kernel ``clustering_kernels.ordered_clusters`` (loaded on first use)
    does it all in one pass; its numpy twin is ``tests/perception/reference_clustering.py``.
    """
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros(0)
    from omniant.perception import clustering_kernels  # first use: compiles or loads numba's cache

    n = p.shape[0]
    labels, cen, rad = np.empty(n, dtype=np.int64), np.empty((n, 2)), np.empty(n)
    fw, iw = np.empty((6, n)), np.empty((7, n + 1), dtype=np.int64)  # the kernel's scratch
    link, max_r = float(params.link_distance_m), float(params.max_cluster_radius_m)
    k = clustering_kernels.ordered_clusters(
        p, link, max_r, int(params.min_points), ORDERED_FILL, ARC_HALF_WINDOW, fw, iw, labels, cen, rad
    )
    return labels, cen[:k], rad[:k]


def _dispatch(
    points: FloatArray, params: ClusteringParams, ordered: bool
) -> tuple[IntArray, FloatArray, FloatArray]:
    if not ordered:
        return _cluster(points, params, False)
    return _cluster_ordered(points, params)


def cluster_labels(points: FloatArray, params: ClusteringParams, ordered: bool = False) -> IntArray:
    """Cluster label ``(N,)`` of every point, ``-1`` for points dropped by ``min_points``.

    Labels index the clusters ``cluster_points`` returns for the same input (for plotting). With
    ``ordered=True`` every cluster is a run of consecutive points and labels grow in beam order.
    """
    return _dispatch(points, params, ordered)[0]


def slab_cluster_labels(points: FloatArray, params: ClusteringParams, ordered: bool = False) -> IntArray:
    """Labels ``(N,)`` of the general splitting method (principal-axis slabs, then bisection).

    The method ``ordered=False`` clustering uses; with ``ordered=True`` it links like the ordered
    path (consecutive gaps) but splits the general way. A reference for the ordered fast path:
    both give the same partition wherever no group needs splitting.
    """
    return _cluster(points, params, ordered)[0]


def cluster_points(points: FloatArray, params: ClusteringParams, ordered: bool = False) -> Clusters:
    """Cluster ``(N, 2)`` points into disks of radius at most ``params.max_cluster_radius_m``.

    ``ordered=True`` asserts that consecutive points come from consecutive beams of one scan (the
    output of ``detection.detect_lidar``) and uses the one-pass chain splitter
    (``_cluster_ordered``); ``ordered=False`` works for any point set (k-d tree linking, slab
    splitting). Returns ``Clusters`` in the points' frame with ``centroid`` ``(K, 2)``,
    ``radius`` ``(K,)`` (farthest member from the centroid), zero ``velocity`` and
    ``has_velocity`` False (proximity alone measures no motion).
    """
    if ordered:
        _, cen, rad = _cluster_ordered(points, params)
    else:
        _, cen, rad = _cluster(points, params, False)
    k = rad.shape[0]
    return Clusters(cen, rad, np.zeros((k, 2)), np.zeros(k, dtype=np.bool_))


def clusters_from_labels(points: FloatArray, labels: IntArray) -> Clusters:
    """Clusters of ``(N, 2)`` points grouped by ``labels`` ``(N,)`` (``-1`` ignored, labels ``0..K-1``).

    The slow-but-plain definition: centroid = mean of members, radius = farthest member.
    """
    p = np.asarray(points, dtype=np.float64)
    lab = np.asarray(labels, dtype=np.int64)
    k = int(lab.max()) + 1 if lab.shape[0] else 0
    cen = np.zeros((k, 2))
    rad = np.zeros(k)
    for i in range(k):
        m = p[lab == i]
        if m.shape[0]:
            cen[i] = m.mean(axis=0)
            rad[i] = float(np.sqrt(((m - cen[i]) ** 2).sum(axis=1)).max())
    return Clusters(cen, rad, np.zeros((k, 2)), np.zeros(k, dtype=np.bool_))
