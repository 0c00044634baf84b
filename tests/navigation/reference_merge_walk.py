"""The grid's scan update as it was before the merged walk ran inline in ``grid_kernels.scan_update``:
``merge_walk`` a function of its own, called per beam, kept verbatim (compiled here, uncached) as the
reference the inline walk is held to, bit for bit (``test_grid_kernels.py``)."""

from __future__ import annotations

import math

import numba
import numpy as np

from omniant.navigation.grid_kernels import TOUCH_M, advance, axis_start, percent


@numba.njit
def merge_walk(
    lo: np.ndarray, seen: np.ndarray, mark: np.ndarray, hit: int, values: np.ndarray, ux: float,
    uy: float, length: float, rx: float, ry: float, cell: float, n: int, i0: int, j0: int,
    merge: int, miss_lo: float, min_lo: float,
) -> None:  # fmt: skip
    """One beam's free cells for ``scan_update`` with ``merge > 0``: the cells the segment from
    ``(rx, ry)`` along ``(ux, uy)`` for ``length`` crosses, walked back from its end (the same
    traversal, from the end's cell along ``(-ux, -uy)``) until the sensor's cell ``(i0, j0)``, or
    until ``merge`` cells in a row were already crossed by this scan's beams (``mark == hit + 1``).

    Beams come in angle order: a beam's neighbour ran down nearly the same line towards the
    sensor, where the beams of a scan lie closer than a cell (the URG-04LX's 0.352° steps are
    6 mm apart at 1 m, 25 mm at 4 m), so from there on its cells are, but for a few a beam only
    clips, those already crossed. Cells a beam crosses less than ``TOUCH_M`` of do not count."""
    done = hit + 1
    back = length - 2.0 * TOUCH_M  # the last cell the forward walk enters holds this point
    ex, ey = rx + ux * back, ry + uy * back
    i, j = math.floor(ey / cell), math.floor(ex / cell)
    sj, tx, dtx = axis_start(ex, j, -ux, cell)
    si, ty, dty = axis_start(ey, i, -uy, cell)
    run = 0
    while True:
        if 0 <= i < n and 0 <= j < n:
            m = i * n + j
            if mark[m] == done:
                run += 1
                if run >= merge:
                    return
            elif mark[m] < hit:
                run = 0
                mark[m] = done
                v = max(lo[m] - miss_lo, min_lo)
                if v != lo[m] or not seen[m]:
                    lo[m] = v
                    seen[m] = True
                    values[m] = percent(v)
            else:  # a return of this scan ends here: neither crossed nor lowered
                run = 0
        if (i == i0 and j == j0) or min(tx, ty) >= back - TOUCH_M:
            return
        i, j, tx, ty = advance(i, j, tx, ty, si, sj, dtx, dty)


@numba.njit
def reference_scan_update(
    lo: np.ndarray,
    seen: np.ndarray,
    mark: np.ndarray,
    stamp: int,
    values: np.ndarray,
    ux: np.ndarray,
    uy: np.ndarray,
    r: np.ndarray,
    range_min: float,
    range_max: float,
    rx: float,
    ry: float,
    cell: float,
    n: int,
    map_range: float,
    hit_lo: float,
    miss_lo: float,
    min_lo: float,
    max_lo: float,
    merge: int,
) -> None:
    """Update the flat log odds ``lo`` and ``seen`` ``(n * n,)`` for beams ``(ux, uy, r)`` (unit
    directions and ranges; only ranges in ``[range_min, range_max]`` count: not ``inf``, not
    ``nan``) from the sensor at ``(rx, ry)`` relative to the
    window's origin: each cell once, a hit (a beam ending in it within ``map_range``) winning over
    crossings; ``values`` ``(n * n,)`` int8, the occupancy percentages, follow (``percent``).
    ``mark`` ``(n * n,)`` int32 holds, per cell, how the last scan marked it: ``2 stamp`` a beam
    of scan ``stamp`` (a new number from 1 each scan) ends in it, ``2 stamp + 1`` it was updated.

    ``merge == 0``: every beam's crossed cells, walked from the sensor (exact). ``merge > 0``: each
    beam is walked back from its end towards the sensor (``merge_walk``) and stops after ``merge``
    cells in a row that beams of this scan already crossed."""
    hit, done = 2 * stamp, 2 * stamp + 1
    for b in range(r.shape[0]):  # the cells beams end in
        if range_min <= r[b] <= range_max and r[b] <= map_range:
            j = math.floor((rx + ux[b] * r[b]) / cell)
            i = math.floor((ry + uy[b] * r[b]) / cell)
            if 0 <= i < n and 0 <= j < n:
                mark[i * n + j] = hit
    i0, j0 = math.floor(ry / cell), math.floor(rx / cell)
    for b in range(r.shape[0]):  # the cells beams cross
        if not range_min <= r[b] <= range_max:  # False for nan
            continue
        length = min(r[b], map_range) - cell / 2.0
        if length <= TOUCH_M:
            continue
        if merge > 0:
            merge_walk(lo, seen, mark, hit, values, ux[b], uy[b], length, rx, ry, cell, n, i0, j0,
                       merge, miss_lo, min_lo)  # fmt: skip
            continue
        i, j = i0, j0
        sj, tx, dtx = axis_start(rx, j0, ux[b], cell)
        si, ty, dty = axis_start(ry, i0, uy[b], cell)
        while True:
            if 0 <= i < n and 0 <= j < n:  # inline: a call per cell would cost more than the cell
                m = i * n + j
                if mark[m] < hit:
                    mark[m] = done
                    v = max(lo[m] - miss_lo, min_lo)
                    if v != lo[m] or not seen[m]:  # a clamped cell keeps its percentage
                        lo[m] = v
                        seen[m] = True
                        values[m] = percent(v)
            if min(tx, ty) >= length - TOUCH_M:
                break
            i, j, tx, ty = advance(i, j, tx, ty, si, sj, dtx, dty)
    for b in range(r.shape[0]):  # raise the hit cells, once each
        if range_min <= r[b] <= range_max and r[b] <= map_range:
            j = math.floor((rx + ux[b] * r[b]) / cell)
            i = math.floor((ry + uy[b] * r[b]) / cell)
            if 0 <= i < n and 0 <= j < n:
                m = i * n + j
                if mark[m] == hit:
                    mark[m] = done
                    v = min(lo[m] + hit_lo, max_lo)
                    if v != lo[m] or not seen[m]:
                        lo[m] = v
                        seen[m] = True
                        values[m] = percent(v)
