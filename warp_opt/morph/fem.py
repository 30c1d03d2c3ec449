"""Linear (P1) finite-element kernels of the predictor: volumes, the assembled Laplace matrix and
the re-stiffened element matrices of triangles and tetrahedra, compiled (from the cofactors).

numpy's batched ``det`` and ``inv`` took 0.25 s per pass over a 320 000-triangle mesh
(a quarter of a morph); the closed forms here take a few milliseconds.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True)
def _jacobian(points, cells, c, jac):
    """Columns x_k - x_0 (k = 1..d) of cell c into jac (d, d); returns its determinant."""
    d = points.shape[1]
    for k in range(d):
        for m in range(d):
            jac[m, k] = points[cells[c, k + 1], m] - points[cells[c, 0], m]
    if d == 2:
        return jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0]
    return (jac[0, 0] * (jac[1, 1] * jac[2, 2] - jac[1, 2] * jac[2, 1])
            - jac[0, 1] * (jac[1, 0] * jac[2, 2] - jac[1, 2] * jac[2, 0])
            + jac[0, 2] * (jac[1, 0] * jac[2, 1] - jac[1, 1] * jac[2, 0]))


@njit(cache=True)
def laplace_pattern(node_ptr, node_adj):
    """CSR pattern of a P1 matrix: each row is its node and the node's neighbours, sorted
    (node_adj rows are sorted: Topology builds them so)."""
    n = node_ptr.shape[0] - 1
    indptr = np.empty(n + 1, dtype=np.int64)
    indptr[0] = 0
    for i in range(n):
        indptr[i + 1] = indptr[i] + node_ptr[i + 1] - node_ptr[i] + 1
    indices = np.empty(indptr[n], dtype=np.int32)
    for i in range(n):
        p = indptr[i]
        placed = False
        for k in range(node_ptr[i], node_ptr[i + 1]):
            j = node_adj[k]
            if not placed and j > i:
                indices[p] = i
                p += 1
                placed = True
            indices[p] = j
            p += 1
        if not placed:
            indices[p] = i
    return indptr, indices


@njit(cache=True, parallel=True)
def determinants(points, cells):
    """Signed determinants (2A, 6V) of every cell, in parallel (volumes only: no gradients)."""
    m_cells = cells.shape[0]
    d = points.shape[1]
    dets = np.empty(m_cells)
    chunks = 16                      # scratch per chunk, not per cell
    for ch in prange(chunks):
        jac = np.empty((d, d))
        for c in range(ch * m_cells // chunks, (ch + 1) * m_cells // chunks):
            dets[c] = _jacobian(points, cells, c, jac)
    return dets


@njit(cache=True)
def _normals(points, cells, c, nrm):
    """|det| grad(N_b) for every vertex b of cell c into nrm (d+1, d) (the facet normals scaled by
    the facet's measure); returns det (2A, 6V)."""
    d = points.shape[1]
    v0, v1, v2 = cells[c, 0], cells[c, 1], cells[c, 2]
    if d == 2:
        ax, ay = points[v1, 0] - points[v0, 0], points[v1, 1] - points[v0, 1]
        bx, by = points[v2, 0] - points[v0, 0], points[v2, 1] - points[v0, 1]
        det = ax * by - ay * bx
        nrm[1, 0], nrm[1, 1] = by, -bx
        nrm[2, 0], nrm[2, 1] = -ay, ax
    else:
        v3 = cells[c, 3]
        ax, ay, az = points[v1, 0] - points[v0, 0], points[v1, 1] - points[v0, 1], points[v1, 2] - points[v0, 2]
        bx, by, bz = points[v2, 0] - points[v0, 0], points[v2, 1] - points[v0, 1], points[v2, 2] - points[v0, 2]
        cx, cy, cz = points[v3, 0] - points[v0, 0], points[v3, 1] - points[v0, 1], points[v3, 2] - points[v0, 2]
        nrm[1, 0], nrm[1, 1], nrm[1, 2] = by * cz - bz * cy, bz * cx - bx * cz, bx * cy - by * cx   # b x c
        nrm[2, 0], nrm[2, 1], nrm[2, 2] = cy * az - cz * ay, cz * ax - cx * az, cx * ay - cy * ax   # c x a
        nrm[3, 0], nrm[3, 1], nrm[3, 2] = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx   # a x b
        det = ax * nrm[1, 0] + ay * nrm[1, 1] + az * nrm[1, 2]
    for m in range(d):
        s = 0.0
        for b in range(1, d + 1):
            s += nrm[b, m]
        nrm[0, m] = -s
    return det


@njit(cache=True, parallel=True)
def assemble_laplace(points, cells, kcell, cell_ptr, cell_idx, cell_loc, indptr, indices, rows):
    """The data of the P1 matrix sum_e k_e V_e grad(N_a) . grad(N_b) on the CSR pattern (indptr,
    indices), row by row through the node -> cell incidence, in parallel.

    grad(N_b) = n_b / det with n_b the cofactor (scaled facet normal) of vertex b, so an entry is
    k_e n_a . n_b / (d! |det|).  Each row computes its cells' cofactors itself (every cell d+1
    times) rather than reading stored element matrices: on the 1.2 M-tetrahedron duct those were
    150 MB read in random order.  A column's place in the row is looked up in a map filled per
    row, not searched for.  Set-up there: 0.29 s for the assembly plus 0.20 s for the gradients
    and element matrices before, 0.16 s now.  Every row sums in incidence order: the result does
    not depend on the threads, nor on the order rows (a permutation of the rows) takes them in; in
    the topology's locality order (Topology.node_order) consecutive rows share cells and points:
    0.16 -> 0.13 s."""
    n = indptr.shape[0] - 1
    k = cells.shape[1]
    d = k - 1
    fact = 2.0 if d == 2 else 6.0
    data = np.zeros(indptr[n])
    chunks = 16          # fixed (not the thread count): each row's sum is the same either way
    for ch in prange(chunks):
        nrm = np.empty((k, d))
        # where each column of the current row sits in it: every vertex of a cell at node i is a
        # column of row i, so stale entries of earlier rows are never read
        place = np.empty(points.shape[0], dtype=np.int64)
        for r in range(ch * n // chunks, (ch + 1) * n // chunks):
            i = rows[r]
            for p in range(indptr[i], indptr[i + 1]):
                place[indices[p]] = p
            for t in range(cell_ptr[i], cell_ptr[i + 1]):
                c = cell_idx[t]
                a = cell_loc[t]
                det = _normals(points, cells, c, nrm)
                w = kcell[c] / (fact * abs(det))
                for b in range(k):
                    s = 0.0
                    for m in range(d):
                        s += nrm[a, m] * nrm[b, m]
                    data[place[cells[c, b]]] += w * s
    return data


@njit(cache=True, parallel=True)
def restiffened_values(points, cells, fallback, base_k, vol0, sign0, gamma):
    """Flattened element matrices k_e V_e grad(N_a) . grad(N_b) (M * (d+1)^2,) of the cells on
    points, with the re-stiffened k_e = base_k (max(V / V0, 1e-2))^-gamma (V / V0 = 0 for a cell
    inverted relative to the base).

    From the cofactors, as :func:`assemble_laplace`: an entry is k_e n_a . n_b / (d! |det|).  A cell
    degenerate on points (|det| <= 1e-12 |det on fallback|) takes its cofactors and volume from
    fallback; fallback is the base mesh, whose volumes are vol0.  One pass, in parallel: inverse
    Jacobians, stored gradients and a second pass for the element matrices took 0.14 s of each
    design of the 536 000-tetrahedron wedge, sequentially."""
    m_cells, k = cells.shape
    d = k - 1
    fact = 2.0 if d == 2 else 6.0
    out = np.empty(m_cells * k * k)
    chunks = 16          # fixed: every cell's entries are computed alone, the same on any thread count
    for ch in prange(chunks):
        nrm = np.empty((k, d))
        for c in range(ch * m_cells // chunks, (ch + 1) * m_cells // chunks):
            det = _normals(points, cells, c, nrm)
            signed = det
            if abs(det) <= 1e-12 * fact * vol0[c]:
                det = _normals(fallback, cells, c, nrm)
            vol = abs(det) / fact
            ratio = vol / vol0[c] if signed * sign0[c] > 0.0 else 0.0
            kc = base_k[c] * max(ratio, 1e-2) ** (-gamma)
            w = kc / (fact * abs(det))
            i = c * k * k
            for a in range(k):
                for b in range(k):
                    t = 0.0
                    for m in range(d):
                        t += nrm[a, m] * nrm[b, m]
                    out[i] = w * t
                    i += 1
    return out


@njit(cache=True)
def pattern_slots(unk, n):
    """The CSR pattern of the element matrices of cells whose vertices are the unknowns unk
    (n_cells, d+1) (-1: not an unknown), and where each entry goes in it.

    Returns (slot, indptr, indices): slot (n_cells * (d+1)^2,) is the CSR position of entry
    (cell, a, b) of the flattened element matrices (-1 where unk[cell, a] or unk[cell, b] is -1);
    the columns of a row are sorted (np.unique of the row-major keys gives the same pattern).
    Linear time: the (cell, a) rows are bucketed by unknown, and each row's columns found with a
    marker array (np.unique took 0.35 s for the 659 000-node cascade's region)."""
    m, k = unk.shape
    count = np.zeros(n + 1, dtype=np.int64)
    for c in range(m):
        for a in range(k):
            if unk[c, a] >= 0:
                count[unk[c, a] + 1] += 1
    for i in range(n):
        count[i + 1] += count[i]
    blocks = np.empty(count[n], dtype=np.int64)          # (cell, a) rows grouped by unknown
    fill = count[:n].copy()
    for c in range(m):
        for a in range(k):
            r = unk[c, a]
            if r >= 0:
                blocks[fill[r]] = c * k + a
                fill[r] += 1
    slot = np.full(m * k * k, -1, dtype=np.int64)
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(count[n] * k, dtype=np.int32)
    marker = np.full(n, -1, dtype=np.int64)
    cols = np.empty(count[n] * k, dtype=np.int64)
    nnz = 0
    for r in range(n):
        nc = 0
        for t in range(count[r], count[r + 1]):
            c = blocks[t] // k
            for b in range(k):
                j = unk[c, b]
                if j >= 0 and marker[j] < 0:
                    marker[j] = 0
                    cols[nc] = j
                    nc += 1
        for a in range(1, nc):                   # insertion sort of the row's few columns
            j = cols[a]
            b = a - 1
            while b >= 0 and cols[b] > j:
                cols[b + 1] = cols[b]
                b -= 1
            cols[b + 1] = j
        for a in range(nc):
            marker[cols[a]] = nnz + a
            indices[nnz + a] = cols[a]
        for t in range(count[r], count[r + 1]):
            e = blocks[t]
            c = e // k
            for b in range(k):
                j = unk[c, b]
                if j >= 0:
                    slot[e * k + b] = marker[j]
        for a in range(nc):
            marker[cols[a]] = -1
        nnz += nc
        indptr[r + 1] = nnz
    return slot, indptr, indices[:nnz].copy()
