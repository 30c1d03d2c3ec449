"""Quality repair: raise the last cells below ``min_quality`` after smoothing has converged.

Smoothing stops when no unit moves by more than its tolerance; on extreme designs
(a blade almost touching its neighbour) a few cells can end valid but just below
the quality threshold (e.g. 0.009 against 0.01: 2 of 1 500 sweep samples of the
default optimisation case).  For the units of those cells only, this runs a local
ascent of the star's worst quality: the gradient of the worst cell's mean ratio with
respect to the unit's position (central differences), a step along it of 20 % of the
mean edge length halved until the star's minimum quality rises, never inverting a
cell, restricted to the unit's allowed directions.  Cells already above the
threshold are never lowered below it, so the repair only ever helps validity.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from warp_opt.morph.kernels import apply_move, cell_quality, edge_stats, frame_check, max_star_size, project, star_frame


@njit(cache=True)
def _worst_cell(x, us_verts, u, us_ptr, dx):
    best, k_best = np.inf, -1
    for k in range(us_ptr[u], us_ptr[u + 1]):
        q = cell_quality(x, us_verts, k, 0, dx)
        if q < best:
            best, k_best = q, k
    return best, k_best


@njit(cache=True)
def repair_pass(x, u_ptr, u_nodes, node_unit, ue_ptr, ue_from, ue_to, us_ptr, us_verts,
                basis, ndof, targets, threshold):
    """One pass over the target units; returns how many moved."""
    d = x.shape[1]
    ms = max_star_size(us_ptr)
    vol0 = np.empty(ms)
    grad = np.empty((ms, d))                  # the star's frame (kernels.star_frame)
    l2f = np.empty(ms)
    esum = np.empty((ms, d))
    zero = np.zeros(d)
    dx = np.zeros(d)
    g = np.zeros(d)
    moved = 0
    for t in range(targets.shape[0]):
        u = targets[t]
        q0, k = _worst_cell(x, us_verts, u, us_ptr, zero)
        if q0 >= 2.0 * threshold or k < 0:
            continue
        rmin, rmean = edge_stats(x, u, ue_ptr, ue_from, ue_to)
        h = 1e-4 * rmean
        for m in range(d):            # gradient of the worst cell's quality
            dx[:] = 0.0
            dx[m] = h
            qp = cell_quality(x, us_verts, k, 0, dx)
            dx[m] = -h
            qm = cell_quality(x, us_verts, k, 0, dx)
            g[m] = (qp - qm) / (2.0 * h)
        project(u, g, basis, ndof)
        norm = np.sqrt(np.sum(g * g))
        if norm == 0.0:
            continue
        inv0 = star_frame(x, us_verts, u, us_ptr, vol0, grad, l2f, esum)
        ns = us_ptr[u + 1] - us_ptr[u]
        step = 0.2 * rmean
        for n in range(12):
            for m in range(d):
                dx[m] = step * g[m] / norm
            ok, inv1, _ = frame_check(ns, d, dx, vol0, grad, l2f, esum, inv0, -np.inf, -np.inf)
            if ok:
                q1, _ = _worst_cell(x, us_verts, u, us_ptr, dx)
                if q1 > q0:
                    apply_move(x, u, u_ptr, u_nodes, dx)
                    moved += 1
                    break
            step *= 0.5
    return moved


def repair(x: np.ndarray, cells: np.ndarray, units, quality: np.ndarray, threshold: float,
           max_passes: int = 50, margin: float = 1.1, failing=None) -> int:
    """Move the units of cells below ``threshold`` until none is (or no pass helps); returns passes.

    The target is ``margin * threshold``, so that a repaired mesh does not sit exactly on
    the threshold (a re-read file or another solver's quality formula differs in the last
    digits).  failing(x, margin) -> (S,) bool: the simplices of ``cells`` that fail their rule,
    when the rule is not "mean ratio below threshold" (stretched cells judged against their base
    shape, cells judged through their corners: the morph driver's); their units are the targets,
    and a unit without an allowed direction (a stretched cell's node) is left where it is."""
    from warp_opt.mesh.quality import mean_ratio
    q = quality
    threshold = margin * threshold
    for n in range(max_passes):
        bad = np.flatnonzero(failing(x, margin) if failing is not None else q < threshold)
        if len(bad) == 0:
            return n
        nodes = np.unique(cells[bad])
        targets = np.unique(units.node_unit[nodes])
        targets = targets[targets >= 0].astype(np.int64)
        if len(targets) == 0 or repair_pass(x, *units.arrays(), targets, threshold) == 0:
            return n + 1
        if failing is None:
            q = mean_ratio(x, cells)
    return max_passes
