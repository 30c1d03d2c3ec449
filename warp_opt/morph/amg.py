"""The 3D predictor's preconditioner: an algebraic-multigrid V-cycle on all columns at once, in parallel.

pyamg builds the hierarchy (plain aggregation: its set-up skips the spectral-radius estimate,
0.03 s against 1.8 s on a 30 000-unknown system); the cycle itself runs here.  pyamg's own
cycle treats one column at a time with a sequential Gauss-Seidel sweep and scipy's
single-threaded products, so the duct's two driven components (x and y) each read the whole
hierarchy once per iteration on one core: 0.78 s for 15 CG iterations at 1.2 M tetrahedra.

Here each level's matrix is read once for every column together, and the Gauss-Seidel sweeps
are multicoloured (:mod:`.colour`): the rows of one colour are not coupled, so they are
updated at once on every core, and the result is the same for any thread count.  The
pre-smoother sweeps the colours in ascending order and the post-smoother in descending
order, its adjoint, so the cycle stays symmetric, as conjugate gradients need.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from numba import njit, prange

from .colour import colour_units

# a level with fewer rows runs its kernels on one thread: waking the others costs more than it saves
_PARALLEL_FROM = 20_000


# The kernels accumulate each row's sums in scalars (at most three columns: a block solves for
# at most d displacement components): summed in the output array, every term waited for the
# previous one's store, and a sweep took twice as long.  The helpers are inlined by numba
# (inline="always"): called from a parallel loop they were not, and the product took 1.7x as long.

@njit(cache=True, inline="always")
def _row(indptr, indices, data, x, i, k, skip):
    """(s0, s1, s2) = sum over row i of a_ij x_j, per column (k <= 3 of them; skip is unused).

    One loop per column count: with the test for k inside a single loop, the sweep took 3.5x
    as long."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    lo, hi = indptr[i], indptr[i + 1]
    if k == 1:
        for p in range(lo, hi):
            s0 += data[p] * x[indices[p], 0]
    elif k == 2:
        for p in range(lo, hi):
            a = data[p]
            j = indices[p]
            s0 += a * x[j, 0]
            s1 += a * x[j, 1]
    else:
        for p in range(lo, hi):
            a = data[p]
            j = indices[p]
            s0 += a * x[j, 0]
            s1 += a * x[j, 1]
            s2 += a * x[j, 2]
    return s0, s1, s2


@njit(cache=True, inline="always")
def _put(out, i, k, s0, s1, s2):
    out[i, 0] = s0
    if k > 1:
        out[i, 1] = s1
        if k > 2:
            out[i, 2] = s2


@njit(cache=True, inline="always")
def _gs_row(indptr, indices, data, dinv, x, b, i, k):
    """x_i <- x_i + (b_i - (A x)_i) / a_ii: the Gauss-Seidel update, with the whole row summed (a
    test for the diagonal inside the loop made the sweep three times slower)."""
    s0, s1, s2 = _row(indptr, indices, data, x, i, k, False)
    g = dinv[i]
    x[i, 0] += (b[i, 0] - s0) * g
    if k > 1:
        x[i, 1] += (b[i, 1] - s1) * g
        if k > 2:
            x[i, 2] += (b[i, 2] - s2) * g


@njit(cache=True)
def _gs_seq(indptr, indices, data, dinv, x, b, col_ptr, reverse):
    """One multicolour Gauss-Seidel sweep of A x = b on every column of x (in place); the rows
    are numbered colour by colour, colour c being rows col_ptr[c]:col_ptr[c + 1]."""
    nc = col_ptr.shape[0] - 1
    k = x.shape[1]
    for cc in range(nc):
        c = nc - 1 - cc if reverse else cc
        for i in range(col_ptr[c], col_ptr[c + 1]):
            _gs_row(indptr, indices, data, dinv, x, b, i, k)


@njit(parallel=True, cache=True)
def _gs_par(indptr, indices, data, dinv, x, b, col_ptr, reverse):
    """_gs_seq with the rows of a colour updated in parallel (they are not coupled: the same result)."""
    nc = col_ptr.shape[0] - 1
    k = x.shape[1]
    for cc in range(nc):
        c = nc - 1 - cc if reverse else cc
        lo = col_ptr[c]
        for t in prange(col_ptr[c + 1] - lo):
            _gs_row(indptr, indices, data, dinv, x, b, lo + t, k)


@njit(cache=True)
def _residual_seq(indptr, indices, data, x, b, out):
    """out = b - A x, row by row."""
    k = x.shape[1]
    for i in range(indptr.shape[0] - 1):
        s0, s1, s2 = _row(indptr, indices, data, x, i, k, False)
        _put(out, i, k, b[i, 0] - s0, b[i, 1] - s1 if k > 1 else 0.0, b[i, 2] - s2 if k > 2 else 0.0)


@njit(parallel=True, cache=True)
def _residual_par(indptr, indices, data, x, b, out):
    k = x.shape[1]
    for i in prange(indptr.shape[0] - 1):
        s0, s1, s2 = _row(indptr, indices, data, x, i, k, False)
        _put(out, i, k, b[i, 0] - s0, b[i, 1] - s1 if k > 1 else 0.0, b[i, 2] - s2 if k > 2 else 0.0)


@njit(parallel=True, cache=True)
def _product_par(indptr, indices, data, x, out):
    """out = A x (every column), rows in parallel: each row's sum in the same order on any thread."""
    k = x.shape[1]
    for i in prange(indptr.shape[0] - 1):
        s0, s1, s2 = _row(indptr, indices, data, x, i, k, False)
        _put(out, i, k, s0, s1, s2)


@njit(cache=True)
def _product_seq(indptr, indices, data, x, out):
    k = x.shape[1]
    for i in range(indptr.shape[0] - 1):
        s0, s1, s2 = _row(indptr, indices, data, x, i, k, False)
        _put(out, i, k, s0, s1, s2)


def product(a: sp.csr_matrix, x: np.ndarray) -> np.ndarray:
    """A @ x for a CSR matrix and an (n, k) block, on every core for a large matrix."""
    x = np.ascontiguousarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] > 3:
        return np.asarray(a @ x)
    out = np.empty((a.shape[0], x.shape[1]))
    kernel = _product_par if a.shape[0] >= _PARALLEL_FROM else _product_seq
    kernel(a.indptr, a.indices, a.data, x, out)
    return out


@njit(cache=True, parallel=True)
def _permute_rows(indptr, indices, data, rows, col_new, n_cols):
    """CSR of m[rows][:, cols] with col_new[j] the new index of old column j (-1: not kept, never
    the case here), each row's columns sorted."""
    n = rows.shape[0]
    ptr = np.zeros(n + 1, dtype=np.int64)
    for r in range(n):
        ptr[r + 1] = ptr[r] + indptr[rows[r] + 1] - indptr[rows[r]]
    idx = np.empty(ptr[n], dtype=np.int32)
    val = np.empty(ptr[n])
    for r in prange(n):
        lo, hi = indptr[rows[r]], indptr[rows[r] + 1]
        base = ptr[r]
        for p in range(lo, hi):
            # insertion sort as the row is copied: rows are short (about 15 entries in 3D), and
            # an argsort per row spent its time allocating
            c = col_new[indices[p]]
            v = data[p]
            t = base + p - lo
            while t > base and idx[t - 1] > c:
                idx[t] = idx[t - 1]
                val[t] = val[t - 1]
                t -= 1
            idx[t] = c
            val[t] = v
    return ptr, idx, val


def _permuted(m: sp.spmatrix, rows: np.ndarray | None, cols: np.ndarray | None) -> sp.csr_matrix:
    """m[rows][:, cols] as a CSR with sorted rows (scipy's two fancy-indexing passes took 0.05 s
    for the 1.2 M-tetrahedron duct's matrix)."""
    m = m.tocsr()
    n_rows, n_cols = m.shape
    rows = np.arange(n_rows, dtype=np.int64) if rows is None else rows.astype(np.int64)
    col_new = np.arange(n_cols, dtype=np.int64)
    if cols is not None:
        col_new[cols] = np.arange(len(cols))
    ptr, idx, val = _permute_rows(m.indptr, m.indices, m.data.astype(float), rows, col_new, n_cols)
    return sp.csr_matrix((val, idx, ptr), shape=(len(rows), n_cols))


class VCycle:
    """One symmetric V-cycle per call, on every column of an (n, k) right-hand side, k <= 3.

    Built from a pyamg hierarchy (its matrices and aggregation operators).  Every level but
    the coarsest is renumbered colour by colour: a colour's rows are then contiguous and a
    sweep reads the matrix in order (in the original numbering the colour-order sweep jumped
    through it, and took twice as long as a sweep in natural order).  The coarsest level is
    solved exactly (dense Cholesky)."""

    def __init__(self, ml):
        levels = ml.levels
        perms = []
        for lv in levels[:-1]:
            a = lv.A.tocsr()
            col_ptr, order = colour_units(a.indptr, a.indices, np.arange(a.shape[0], dtype=np.int64))
            perms.append((col_ptr, order))
        perms.append((None, None))
        self.levels = []
        for i, lv in enumerate(levels[:-1]):
            col_ptr, order = perms[i]
            nxt = perms[i + 1][1]
            a = _permuted(lv.A, order, order)
            self.levels.append({
                "csr": (a.indptr, a.indices, a.data), "dinv": 1.0 / a.diagonal(), "col_ptr": col_ptr,
                "p": _permuted(lv.P, order, nxt), "r": _permuted(lv.R, nxt, order),
                "parallel": a.shape[0] >= _PARALLEL_FROM})
        self.order = perms[0][1]          # the fine level's colour numbering (None: one level)
        self.n = levels[0].A.shape[0]
        self._coarse = sla.cho_factor(levels[-1].A.toarray())
        if self.order is not None:
            ip, ix, dv = self.levels[0]["csr"]
            self.fine = sp.csr_matrix((dv, ix, ip), shape=(self.n, self.n))

    def to_cycle(self, v: np.ndarray) -> np.ndarray:
        """v (original numbering) in the fine level's colour numbering."""
        return np.ascontiguousarray(np.asarray(v, dtype=float)[self.order])

    def from_cycle(self, v: np.ndarray) -> np.ndarray:
        out = np.empty_like(v)
        out[self.order] = v
        return out

    def apply(self, b: np.ndarray) -> np.ndarray:
        """M^-1 b for an (n, k) block (a new array)."""
        if self.order is None:
            return sla.cho_solve(self._coarse, np.asarray(b, dtype=float))
        return self.from_cycle(self._cycle(0, self.to_cycle(b)))

    def apply_ordered(self, b: np.ndarray) -> np.ndarray:
        """apply() for a block already in the colour numbering (:attr:`fine`'s), result in it too."""
        return self._cycle(0, np.ascontiguousarray(b, dtype=float))

    def _cycle(self, i: int, b: np.ndarray) -> np.ndarray:
        if i == len(self.levels):
            return sla.cho_solve(self._coarse, b)
        lv = self.levels[i]
        ip, ix, dv = lv["csr"]
        gs = _gs_par if lv["parallel"] else _gs_seq
        x = np.zeros_like(b)
        gs(ip, ix, dv, lv["dinv"], x, b, lv["col_ptr"], False)
        res = np.empty_like(b)
        (_residual_par if lv["parallel"] else _residual_seq)(ip, ix, dv, x, b, res)
        x += product(lv["p"], self._cycle(i + 1, product(lv["r"], res)))
        gs(ip, ix, dv, lv["dinv"], x, b, lv["col_ptr"], True)
        return x


def hierarchy(a: sp.csr_matrix) -> VCycle:
    """The plain-aggregation hierarchy of a symmetric positive definite matrix, as a VCycle."""
    import pyamg
    ml = pyamg.smoothed_aggregation_solver(a.tocsr(), symmetry="hermitian", smooth=None, max_coarse=300,
                                           coarse_solver="splu")
    return VCycle(ml)


def compile_kernels() -> None:
    """Compile (or load from numba's cache) every kernel for the index types they meet: scipy's
    CSR (int32 pointers) and this module's permuted ones (int64 pointers).  The warm-up morph's
    system is too small to have a level above the coarsest, so without this they would compile
    inside the first real morph."""
    a = sp.csr_matrix(np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]]))
    a.sort_indices()
    order = np.array([0, 2, 1], dtype=np.int64)
    permuted = _permuted(a, order, order)
    cp = np.array([0, 2, 3], dtype=np.int64)
    for m in (a, permuted):
        ip, ix, dv = m.indptr, m.indices, m.data
        x = np.zeros((3, 2))
        b = np.ones((3, 2))
        out = np.empty((3, 2))
        for gs in (_gs_seq, _gs_par):
            gs(ip, ix, dv, 1.0 / m.diagonal(), x, b, cp, False)
        for kernel in (_residual_seq, _residual_par):
            kernel(ip, ix, dv, x, b, out)
        for kernel in (_product_seq, _product_par):
            kernel(ip, ix, dv, x, out)
