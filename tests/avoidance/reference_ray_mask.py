"""The ray tests of ``mdvo.Obstacles`` as ``mdvo_kernels.ray_mask`` computed them before it pruned
(main at 8ed892d): every candidate against every considered disk, kept verbatim (compiled here,
uncached, over the module's own ``static_one`` and ``ray_one``) as the reference the pruned kernel is
held to, bit for bit: the same status, and where it is ``TRUE`` the same mask
(``test_ray_mask.py``)."""

from __future__ import annotations

import math

import numba
import numpy as np

from omniant.avoidance.mdvo_kernels import FALSE, TRUE, UNSURE, ray_one, static_one


@numba.njit
def ray_mask(
    cand: np.ndarray, cen: np.ndarray, lim: np.ndarray, vel: np.ndarray, k: int, gate: np.ndarray,
    hidden: np.ndarray, horizon: float, near: float, out: np.ndarray,
) -> int:  # fmt: skip
    """The ray tests of ``mdvo.Obstacles`` (``blocks``, ``blocks_outside_view``,
    ``blocks_hidden_within``) for candidates ``cand`` ``(N, 2)`` against disks ``cen`` ``(T, 2)``, ``lim
    = |c|^2 - R^2`` ``(T,)``, written to ``out`` ``(N,)``; returns ``TRUE`` when every test was certain,
    else ``UNSURE`` (``out`` is then incomplete: the caller runs the numpy method).

    The first ``k`` disks count for every candidate, within ``horizon`` (if ``> 0``), moving at ``vel``
    ``(T, 2)`` (empty: all static; a zero row is static, as ``mdvo._ray_test``'s ``v_o`` terms are exact
    zeros there); the others (remembered, static) within ``horizon`` for the candidates flagged in
    ``gate`` ``(N,)`` (empty: for none), and, those flagged in ``hidden`` ``(T - k,)`` (empty: none),
    within ``near`` for every candidate. A disk with ``lim = +inf`` (not considered) never blocks: the
    numpy test's ``s^2 > |v|^2 inf`` is false, and ``0 inf`` is nan. Non-finite candidates are
    ``UNSURE``."""
    n = cand.shape[0]
    total = cen.shape[0]
    moving = vel.shape[0] > 0
    split = gate.shape[0] > 0
    use_hidden = hidden.shape[0] > 0
    for i in range(n):
        vx, vy = cand[i, 0], cand[i, 1]
        if not (math.isfinite(vx) and math.isfinite(vy)):
            return UNSURE
        vv = vx * vx + vy * vy
        t = FALSE
        for j in range(k):
            if lim[j] == math.inf:
                continue
            if moving and (vel[j, 0] != 0.0 or vel[j, 1] != 0.0):
                u = ray_one(vx, vy, vv, cen[j, 0], cen[j, 1], lim[j], vel[j, 0], vel[j, 1], horizon)
            else:
                u = static_one(vx, vy, vv, cen[j, 0], cen[j, 1], lim[j], horizon)
            if u == TRUE:
                t = TRUE
                break
            if u == UNSURE:
                t = UNSURE
        if t != TRUE and split and gate[i]:
            for j in range(k, total):
                if lim[j] == math.inf:
                    continue
                u = static_one(vx, vy, vv, cen[j, 0], cen[j, 1], lim[j], horizon)
                if u == TRUE:
                    t = TRUE
                    break
                if u == UNSURE:
                    t = UNSURE
        if t != TRUE and use_hidden:
            for j in range(k, total):
                if not hidden[j - k] or lim[j] == math.inf:
                    continue
                u = static_one(vx, vy, vv, cen[j, 0], cen[j, 1], lim[j], near)
                if u == TRUE:
                    t = TRUE
                    break
                if u == UNSURE:
                    t = UNSURE
        if t == UNSURE:
            return UNSURE
        out[i] = t == TRUE
    return TRUE
