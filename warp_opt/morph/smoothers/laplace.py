"""Plain Laplacian smoothing (paper eqs. 1-2): move each unit towards its neighbours' centroid.

    r_i <- (1 - omega) r_i + omega * m_i,   m_i = (1/n_i) sum_j r_j

No check of any kind: this is the baseline that inverts elements when the centroid
lies outside the surrounding polygon (the paper's Fig. 1, right).  With an anchor b_i
(the base mesh's own r_mi - r_i, scaled by the mean edge length) the base mesh is a
fixed point; b = 0 gives the textbook scheme.  Gauss-Seidel order, as for every smoother.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from warp_opt.morph.kernels import apply_move, edge_stats, max_star_size, project, record_move, star_volumes


@njit(cache=True)
def centroid_direction(x, u, ue_ptr, ue_from, ue_to, out):
    """(m_i - r_i) / r_mean (dimensionless), eq. (1), into out; returns r_mean."""
    d = x.shape[1]
    for m in range(d):
        out[m] = 0.0
    n = ue_ptr[u + 1] - ue_ptr[u]
    for k in range(ue_ptr[u], ue_ptr[u + 1]):
        for m in range(d):
            out[m] += (x[ue_to[k], m] - x[ue_from[k], m]) / n
    rmean = edge_stats(x, u, ue_ptr, ue_from, ue_to)[1]
    if rmean > 0.0:
        for m in range(d):
            out[m] /= rmean
    return rmean


@njit(cache=True)
def anchor(x, ue_ptr, ue_from, ue_to):
    """b_i = (m_i - r_i)/r_mean on the base mesh: subtracting it makes the base a fixed point."""
    b = np.zeros((ue_ptr.shape[0] - 1, x.shape[1]))
    v = np.empty(x.shape[1])
    for u in range(ue_ptr.shape[0] - 1):
        centroid_direction(x, u, ue_ptr, ue_from, ue_to, v)
        b[u, :] = v
    return b


@njit(cache=True)
def sweep(x, u_ptr, u_nodes, node_unit, ue_ptr, ue_from, ue_to, us_ptr, us_verts,
          basis, ndof, b, act, nxt, omega, tol, stats):
    """One Gauss-Seidel sweep of eq. (2).  stats <- [visited, moved, max rel move, d_inverted]."""
    d = x.shape[1]
    vol0 = np.empty(max_star_size(us_ptr))
    zero = np.zeros(d)
    dx = np.empty(d)
    v = np.empty(d)
    visited = moved = dinv = 0
    maxrel = 0.0
    for u in range(u_ptr.shape[0] - 1):
        if act[u] == 0:
            continue
        visited += 1
        rmean = centroid_direction(x, u, ue_ptr, ue_from, ue_to, v)
        for m in range(d):
            dx[m] = omega * rmean * (v[m] - b[u, m])        # eq. (2)
        project(u, dx, basis, ndof)
        inv0 = star_volumes(x, us_verts, u, us_ptr, zero, vol0)
        inv1 = star_volumes(x, us_verts, u, us_ptr, dx, vol0)
        apply_move(x, u, u_ptr, u_nodes, dx)
        dinv += inv1 - inv0
        rel, active = record_move(u, dx, rmean, tol, inv1, ue_ptr, ue_to, node_unit, nxt)
        maxrel = max(maxrel, rel)
        moved += active
    stats[0] = visited
    stats[1] = moved
    stats[2] = maxrel
    stats[3] = dinv
