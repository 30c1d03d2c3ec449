"""Smart Laplacian smoothing: the plain Laplacian move, kept only if the star does not get worse.

A move towards the centroid (eqs. 1-2) is accepted only when the minimum mean-ratio
quality of the unit's star does not decrease and no cell becomes inverted;
otherwise the unit stays where it is (accept or reject, no halving: that is the
paper's eq. (8) refinement, used by the constrained smoother).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from warp_opt.morph.kernels import (
    apply_move,
    flag_neighbours,
    max_star_size,
    project,
    record_move,
    star_min_quality,
    star_volumes,
)
from warp_opt.morph.smoothers.laplace import centroid_direction


@njit(cache=True)
def sweep(x, u_ptr, u_nodes, node_unit, ue_ptr, ue_from, ue_to, us_ptr, us_verts,
          basis, ndof, b, act, nxt, omega, tol, stats):
    """One Gauss-Seidel sweep.  stats <- [visited, moved, max rel move, d_inverted]."""
    d = x.shape[1]
    vol = np.empty(max_star_size(us_ptr))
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
            dx[m] = omega * rmean * (v[m] - b[u, m])
        project(u, dx, basis, ndof)
        inv0 = star_volumes(x, us_verts, u, us_ptr, zero, vol)
        inv1 = star_volumes(x, us_verts, u, us_ptr, dx, vol)
        if inv1 > inv0:
            continue
        q0 = star_min_quality(x, us_verts, u, us_ptr, zero)
        q1 = star_min_quality(x, us_verts, u, us_ptr, dx)
        if q1 < q0:
            if inv0 > 0:
                flag_neighbours(u, ue_ptr, ue_to, node_unit, nxt)
            continue
        apply_move(x, u, u_ptr, u_nodes, dx)
        dinv += inv1 - inv0
        rel, active = record_move(u, dx, rmean, tol, inv1, ue_ptr, ue_to, node_unit, nxt)
        maxrel = max(maxrel, rel)
        moved += active
    stats[0] = visited
    stats[1] = moved
    stats[2] = maxrel
    stats[3] = dinv
