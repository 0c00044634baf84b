"""The compiled kernel of ``omniant.perception.fusion.fuse``: match, average and append in one pass.

Imported on first use (``omniant.core.jit``). Its numpy reference twin (the implementation before
this kernel) is ``tests/perception/reference_fusion.py``;
``tests/perception/test_radar_fusion_kernels.py`` holds the two equal, bit for bit, on seeded random
scenes and recorded runs: the same IEEE operations in the same order (a cluster's velocity sums its
detections in detection order, as ``np.bincount`` does, from ``0.0``), the nearest disk chosen as
``np.argmin`` chooses it (the first least gap; the first nan if there is one).
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit


@njit
def fuse(
    p: np.ndarray,
    vr: np.ndarray,
    los: np.ndarray,
    moving: np.ndarray,
    cen: np.ndarray,
    rad: np.ndarray,
    vel: np.ndarray,
    has: np.ndarray,
    match_m: float,
    add_unmatched: bool,
    range_m: float,
    radius_m: float,
    cv: np.ndarray,
    crad: np.ndarray,
    chas: np.ndarray,
    matched: np.ndarray,
    un: np.ndarray,
    added: np.ndarray,
    sums: np.ndarray,
) -> tuple[int, int, bool]:
    """Fuse the moving detections of ``p``, ``los`` ``(N, 2)``, ``vr``, ``moving`` ``(N,)`` into the
    ``K`` LIDAR disks ``cen`` ``(K, 2)``, ``rad`` ``(K,)`` moving at ``vel`` ``(K, 2)`` (flags
    ``has``). Writes the output clusters into ``cv`` ``(2, K + N, 2)`` (centroids, velocities),
    ``crad``, ``chas`` ``(K + N,)``: the ``K`` LIDAR clusters, then the appended detections;
    ``matched`` ``(K,)``; the unmatched moving points into ``un`` ``(N, 2)`` and whether each was
    appended into ``added`` ``(N,)``. ``sums`` ``(3, K)`` is scratch (the matched detections' velocity
    sums and counts: an array allocated here would cost a third more compile time). Returns
    (unmatched count, appended count, any matched)."""
    k_n = cen.shape[0]
    for k in range(k_n):
        cv[0, k, 0], cv[0, k, 1] = cen[k, 0], cen[k, 1]
        cv[1, k, 0], cv[1, k, 1] = vel[k, 0], vel[k, 1]
        crad[k] = rad[k]
        chas[k] = has[k]
        matched[k] = False
        sums[0, k] = sums[1, k] = sums[2, k] = 0.0
    n_un = 0
    n_add = 0
    for j in range(p.shape[0]):
        if not moving[j]:
            continue
        px, py = p[j, 0], p[j, 1]
        wx, wy = los[j, 0] * vr[j], los[j, 1] * vr[j]
        best = -1
        gap = math.nan
        for k in range(k_n):  # np.argmin: the first least value, or the first nan
            dx, dy = px - cen[k, 0], py - cen[k, 1]
            g = math.sqrt(dx * dx + dy * dy) - rad[k]
            if k == 0 or g < gap or math.isnan(g):
                best, gap = k, g
            if math.isnan(gap):
                break
        if best >= 0 and gap <= match_m:
            sums[0, best] += wx
            sums[1, best] += wy
            sums[2, best] += 1.0
            continue
        un[n_un, 0], un[n_un, 1] = px, py
        add = False
        if add_unmatched:
            add = math.hypot(px, py) - radius_m <= range_m or vr[j] < 0.0
        added[n_un] = add
        n_un += 1
        if add:
            r = k_n + n_add
            cv[0, r, 0], cv[0, r, 1] = px, py
            cv[1, r, 0], cv[1, r, 1] = wx, wy
            crad[r] = radius_m
            chas[r] = True
            n_add += 1
    any_matched = False
    for k in range(k_n):
        c = sums[2, k]
        if c > 0.0:
            cv[1, k, 0], cv[1, k, 1] = sums[0, k] / c, sums[1, k] / c
            chas[k] = True
            matched[k] = True
            any_matched = True
    return n_un, n_add, any_matched
