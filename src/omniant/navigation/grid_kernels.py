"""The compiled kernel of a LIDAR scan's grid update (``LocalGrid.update_scan``).

Each beam's free cells are found by exact grid traversal (J. Amanatides and A. Woo, "A fast voxel
traversal algorithm for ray tracing", Eurographics 1987): from the sensor's cell the beam steps to
whichever neighbour (along x or y) its line enters first, so every cell it crosses is visited
once, with no sampling, up to half a cell short of its return. A cell the beam only touches, for
less than ``TOUCH_M`` of its length (at a corner), does not count.

Imported on first use (``omniant.core.jit``). Its numpy reference twin, which finds the same cells
another way (all the line's crossings of cell boundaries, sorted), is in
``tests/navigation/reference_grid.py``; ``tests/navigation/test_grid_kernels.py`` holds the two
equal, bit for bit, on seeded random scans.
"""

from __future__ import annotations

import math

import numpy as np

from omniant.core.jit import njit

TOUCH_M = 1e-9
"""A beam must run this far in a cell to cross it; crossings of two boundaries this near each
other are one crossing of a corner."""


@njit
def percent(log_odds: float) -> np.int8:
    """The occupancy percentage ``round(100 p)`` (half to even) of a cell's log odds."""
    return np.int8(np.rint(100.0 / (1.0 + math.exp(-log_odds))))


@njit
def axis_start(p: float, k0: int, d: float, cell: float) -> tuple[int, float, float]:
    """One axis of a beam's traversal set-up: from coordinate ``p`` in cell ``k0`` along direction
    component ``d``, the step (``1``, ``-1`` or ``0``), the beam length at which it first crosses a
    cell boundary on this axis, and the length between two such crossings (``inf`` for ``d == 0``)."""
    if d > 0.0:
        return 1, ((k0 + 1) * cell - p) / d, cell / d
    if d < 0.0:
        return -1, (k0 * cell - p) / d, -cell / d
    return 0, math.inf, math.inf


@njit
def advance(
    i: int, j: int, tx: float, ty: float, si: int, sj: int, dtx: float, dty: float
) -> tuple[int, int, float, float]:
    """One step of a traversal in cell ``(i, j)``: to the neighbour along x or y whose boundary the
    line crosses first (at lengths ``tx``, ``ty``; steps ``sj``, ``si``; ``dtx``, ``dty`` between
    crossings), or diagonally through a corner (crossings within ``TOUCH_M``)."""
    if abs(tx - ty) <= TOUCH_M:  # through a corner
        return i + si, j + sj, tx + dtx, ty + dty
    if tx < ty:
        return i, j + sj, tx + dtx, ty
    return i + si, j, tx, ty + dty


@njit
def scan_update(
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
    beam is walked back from its end towards the sensor and stops after ``merge`` cells in a row
    that beams of this scan already crossed (below).

    The walk back, cell by cell from the cell holding the point ``2 TOUCH_M`` short of the beam's
    end, along ``(-ux, -uy)``: a cell already crossed by this scan's beams (``mark == hit + 1``)
    counts towards the run of ``merge``; one not yet touched is lowered and marked crossed; one a
    return of this scan ends in is neither. It stops at the sensor's cell, at the beam's start, or
    after the run. Beams come in angle order: a beam's neighbour ran down nearly the same line
    towards the sensor, where the beams of a scan lie closer than a cell (the URG-04LX's 0.352°
    steps are 6 mm apart at 1 m, 25 mm at 4 m), so from there on its cells are, but for a few a
    beam only clips, those already crossed. It runs inline (a function called per beam with the
    five arrays cost more than its walk: their reference counts); its twin, the function it was, is
    ``tests/navigation/reference_merge_walk.py``."""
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
        if merge > 0:  # the walk back (the docstring), inline
            back = length - 2.0 * TOUCH_M  # the last cell the forward walk enters holds this point
            ex, ey = rx + ux[b] * back, ry + uy[b] * back
            i, j = math.floor(ey / cell), math.floor(ex / cell)
            sj, tx, dtx = axis_start(ex, j, -ux[b], cell)
            si, ty, dty = axis_start(ey, i, -uy[b], cell)
            run = 0
            while True:
                if 0 <= i < n and 0 <= j < n:
                    m = i * n + j
                    if mark[m] == done:
                        run += 1
                        if run >= merge:
                            break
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
                    break
                i, j, tx, ty = advance(i, j, tx, ty, si, sj, dtx, dty)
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


@njit
def squared_distances(occupied: np.ndarray) -> np.ndarray:
    """Per cell of the 2D ``occupied`` mask, the squared Euclidean distance (in cells, between
    centres) to the nearest occupied cell; ``inf`` everywhere when none is. Exact: the lower
    envelope of parabolas of P. Felzenszwalb and D. Huttenlocher, "Distance transforms of sampled
    functions", Theory of Computing 8 (2012), a column pass then a row pass; every value is a
    whole number held exactly in a double. Its reference twin is
    ``scipy.ndimage.distance_transform_edt`` (``tests/navigation/test_grid_kernels.py``)."""
    rows, cols = occupied.shape
    inf = math.inf
    col = np.empty((rows, cols), dtype=np.float64)  # squared distance along the column
    for j in range(cols):
        last = -1
        for i in range(rows):  # downwards: the nearest occupied cell at or above
            if occupied[i, j]:
                last = i
            col[i, j] = inf if last < 0 else float((i - last) * (i - last))
        last = -1
        for i in range(rows - 1, -1, -1):  # upwards: at or below
            if occupied[i, j]:
                last = i
            if last >= 0:
                col[i, j] = min(col[i, j], float((last - i) * (last - i)))
    out = np.empty((rows, cols), dtype=np.float64)
    v = np.empty(cols, dtype=np.int64)  # the envelope's parabolas (their columns)
    z = np.empty(cols + 1, dtype=np.float64)  # where each starts to be the lowest
    for i in range(rows):
        f = col[i]
        k = -1
        for q in range(cols):
            if f[q] == inf:  # no parabola: nothing occupied in this column
                continue
            s = -inf
            while k >= 0:
                p = v[k]
                s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
                if s > z[k]:
                    break
                k -= 1
                s = -inf
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = inf
        if k < 0:
            out[i, :] = inf
            continue
        m = 0
        for q in range(cols):
            while z[m + 1] < q:
                m += 1
            p = v[m]
            out[i, q] = float((q - p) * (q - p)) + f[p]
    return out
