"""Linear (P1) finite-element kernels of the predictor: shape-function gradients, volumes and
element Laplace matrices of triangles and tetrahedra, compiled.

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
def _inverse(jac, det, inv):
    """inv = jac^-1 by the adjugate (d = 2 or 3)."""
    d = jac.shape[0]
    if d == 2:
        inv[0, 0] = jac[1, 1] / det
        inv[0, 1] = -jac[0, 1] / det
        inv[1, 0] = -jac[1, 0] / det
        inv[1, 1] = jac[0, 0] / det
        return
    for i in range(3):
        for j in range(3):
            a, b = (j + 1) % 3, (j + 2) % 3
            c, e = (i + 1) % 3, (i + 2) % 3
            inv[i, j] = (jac[a, c] * jac[b, e] - jac[a, e] * jac[b, c]) / det


@njit(cache=True)
def gradients(points, cells, fallback, use_fallback):
    """P1 gradients (M, d+1, d) (row k: grad of the shape function of vertex k), unsigned
    volumes (M,) and signed determinants (M,).  With use_fallback, cells degenerate on points
    (|det| <= 1e-12 |det on fallback|) take their gradients and volume from fallback."""
    m_cells, k = cells.shape
    d = k - 1
    fact = 2.0 if d == 2 else 6.0
    grads = np.empty((m_cells, k, d))
    vol = np.empty(m_cells)
    dets = np.empty(m_cells)
    jac = np.empty((d, d))
    jac0 = np.empty((d, d))
    inv = np.empty((d, d))
    for c in range(m_cells):
        det = _jacobian(points, cells, c, jac)
        dets[c] = det
        if use_fallback:
            det0 = _jacobian(fallback, cells, c, jac0)
            if abs(det) <= 1e-12 * abs(det0):
                det = det0
                jac[:, :] = jac0
        _inverse(jac, det, inv)
        vol[c] = abs(det) / fact
        # grad of shape function k (k >= 1) is row k-1 of jac^-1; vertex 0 gets minus their sum
        for m in range(d):
            s = 0.0
            for j in range(d):
                grads[c, j + 1, m] = inv[j, m]
                s += inv[j, m]
            grads[c, 0, m] = -s
    return grads, vol, dets


@njit(cache=True)
def element_matrices(grads, vol, kcell):
    """Flattened element Laplace matrices k_e V_e grad(N_a) . grad(N_b), (M * (d+1)^2,)."""
    m_cells, k, d = grads.shape
    out = np.empty(m_cells * k * k)
    i = 0
    for c in range(m_cells):
        w = kcell[c] * vol[c]
        for a in range(k):
            for b in range(k):
                s = 0.0
                for m in range(d):
                    s += grads[c, a, m] * grads[c, b, m]
                out[i] = w * s
                i += 1
    return out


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
def assemble_csr(cells, values, cell_ptr, cell_idx, cell_loc, indptr, indices):
    """The data of the CSR matrix (pattern indptr, indices) summed from flattened element matrices.

    Row by row through the node -> cell incidence, in parallel and without the sort and
    duplicate summation of a COO conversion (0.58 s of the 1.2 M-tet duct's set-up); every row
    adds its entries in incidence order, so the result does not depend on the threads."""
    n = indptr.shape[0] - 1
    k = cells.shape[1]
    data = np.zeros(indptr[n])
    for i in prange(n):
        lo, hi = indptr[i], indptr[i + 1]
        for t in range(cell_ptr[i], cell_ptr[i + 1]):
            c = cell_idx[t]
            a = cell_loc[t]
            base = (c * k + a) * k
            for b in range(k):
                j = cells[c, b]
                # binary search of column j in the sorted row
                l, r = lo, hi - 1
                while l < r:
                    mid = (l + r) // 2
                    if indices[mid] < j:
                        l = mid + 1
                    else:
                        r = mid
                data[l] += values[base + b]
    return data
