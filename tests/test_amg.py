"""The 3D predictor's multicolour V-cycle (warp_opt/morph/amg.py): a symmetric positive definite
preconditioner, the same on any thread count, and what conjugate gradients converge with."""
import numba
import numpy as np
import scipy.sparse as sp

from warp_opt.linalg import amg


def _laplacian_3d(n: int, seed: int = 0) -> sp.csr_matrix:
    """A 3D grid Laplacian with random positive edge weights and a Dirichlet shift, large
    enough (n^3 >= 20 000 rows) that the fine level takes the parallel kernels."""
    rng = np.random.default_rng(seed)
    idx = np.arange(n ** 3).reshape(n, n, n)
    rows, cols = [], []
    for axis in range(3):
        a = np.take(idx, np.arange(n - 1), axis=axis).ravel()
        b = np.take(idx, np.arange(1, n), axis=axis).ravel()
        rows.append(a)
        cols.append(b)
    i, j = np.concatenate(rows), np.concatenate(cols)
    w = rng.uniform(0.5, 2.0, len(i))
    off = sp.coo_matrix((-w, (i, j)), shape=(n ** 3, n ** 3))
    off = off + off.T
    diag = -np.asarray(off.sum(axis=1)).ravel() + 1e-3
    return (off + sp.diags(diag)).tocsr()


A = _laplacian_3d(30)


def test_the_fine_level_runs_the_parallel_kernels():
    vc = amg.hierarchy(A)
    assert vc.levels[0]["parallel"] and len(vc.levels) >= 2


def test_product_equals_scipy_for_one_two_and_three_columns():
    rng = np.random.default_rng(1)
    for k in (1, 2, 3, 4):
        x = rng.standard_normal((A.shape[0], k))
        np.testing.assert_allclose(amg.product(A, x), A @ x, rtol=1e-13, atol=1e-12)


def test_the_v_cycle_is_symmetric_and_positive_definite():
    vc = amg.hierarchy(A)
    rng = np.random.default_rng(2)
    u = rng.standard_normal((A.shape[0], 1))
    v = rng.standard_normal((A.shape[0], 1))
    uv = float(np.vdot(u, vc.apply(v)))
    vu = float(np.vdot(v, vc.apply(u)))
    assert abs(uv - vu) <= 1e-10 * max(abs(uv), 1.0)
    assert float(np.vdot(u, vc.apply(u))) > 0.0


def test_columns_are_independent_and_the_result_does_not_depend_on_the_thread_count():
    vc = amg.hierarchy(A)
    rng = np.random.default_rng(3)
    b = rng.standard_normal((A.shape[0], 3))
    keep = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = vc.apply(b)
        numba.set_num_threads(max(2, keep))
        many = vc.apply(b)
    finally:
        numba.set_num_threads(keep)
    assert np.array_equal(one, many)
    for j in range(3):
        np.testing.assert_allclose(vc.apply(b[:, [j]])[:, 0], one[:, j], rtol=1e-12, atol=1e-14)


def _pcg(vc, m, b, rtol=1e-8, maxiter=60):
    """Conjugate gradients on m x = b preconditioned by the V-cycle: (x, iterations)."""
    x = vc.apply(b)
    r = b - m @ x
    z = vc.apply(r)
    p = z.copy()
    rz = float(np.vdot(r, z))
    for it in range(1, maxiter):
        q = m @ p
        alpha = rz / float(np.vdot(p, q))
        x += alpha * p
        r -= alpha * q
        if np.linalg.norm(r) <= rtol * np.linalg.norm(b):
            return x, it
        z = vc.apply(r)
        rz, rz_old = float(np.vdot(r, z)), rz
        p = z + (rz / rz_old) * p
    return x, maxiter


def test_it_is_a_good_preconditioner():
    """CG with it reaches 1e-8 in far fewer iterations than the system's size suggests."""
    b = np.ones((A.shape[0], 1))
    x, it = _pcg(amg.hierarchy(A), A, b)
    assert np.linalg.norm(A @ x - b) <= 1e-8 * np.linalg.norm(b)
    assert it <= 30


def test_permuted_equals_scipy_fancy_indexing():
    rng = np.random.default_rng(4)
    m = sp.random(300, 200, density=0.05, random_state=5, format="csr")
    rows = rng.permutation(300)
    cols = rng.permutation(200)
    got = amg._permuted(m, rows, cols)
    want = m[rows][:, cols].tocsr()
    want.sort_indices()
    assert np.array_equal(got.indptr, want.indptr)
    assert np.array_equal(got.indices, want.indices)
    assert np.array_equal(got.data, want.data)


def test_dot_equals_numpy_and_does_not_depend_on_the_thread_count():
    rng = np.random.default_rng(6)
    for n in (10, 100_000):                     # the sequential and the chunked parallel sum
        a = rng.standard_normal((n, 2))
        b = rng.standard_normal((n, 2))
        assert abs(amg.dot(a, b) - float(np.vdot(a, b))) <= 1e-12 * np.abs(a * b).sum()
        assert abs(amg.norm(a) - np.linalg.norm(a)) <= 1e-12 * np.linalg.norm(a)
        keep = numba.get_num_threads()
        try:
            numba.set_num_threads(1)
            one = amg.dot(a, b)
            numba.set_num_threads(max(2, keep))
            many = amg.dot(a, b)
        finally:
            numba.set_num_threads(keep)
        assert one == many


def test_aggregation_is_pyamgs_standard_aggregation_in_any_visiting_order():
    """Our aggregation of the rows in their own order is pyamg's; of a relabelled matrix, with the
    rows met in the original order, it is the same partition relabelled."""
    import pyamg
    from pyamg.aggregation.aggregate import standard_aggregation
    from pyamg.strength import symmetric_strength_of_connection
    agg_ref, _ = standard_aggregation(symmetric_strength_of_connection(A, 0.0))
    agg_ref = agg_ref.tocsr()
    ref = np.full(A.shape[0], -1)
    rows, cols = agg_ref.nonzero()
    ref[rows] = cols
    A.sort_indices()
    own, n = amg.aggregate_in_order(A.indptr, A.indices, np.arange(A.shape[0]))
    assert n == agg_ref.shape[1] and np.array_equal(own, ref)
    perm = np.random.default_rng(6).permutation(A.shape[0])      # new row k is old row perm[k]
    rank = np.argsort(perm)
    B = A[perm][:, perm].tocsr()
    B.sort_indices()
    relabelled, n2 = amg.aggregate_in_order(B.indptr, B.indices, rank)
    assert n2 == n and np.array_equal(relabelled, own[perm])
    assert pyamg is not None


def test_a_fine_level_given_in_colour_order_is_used_as_it_is():
    """hierarchy(a, colours, visit) on the rows numbered colour by colour: the fine level keeps
    that numbering (no copy of the vector), the cycle is symmetric, and conjugate gradients
    converge as fast as with the hierarchy's own ordering."""
    vc0 = amg.hierarchy(A)
    col_ptr, order = vc0.levels[0]["col_ptr"], vc0.order     # a colour order of A's rows
    colours = np.repeat(np.arange(len(col_ptr) - 1), np.diff(col_ptr))
    B = A[order][:, order].tocsr()
    vc = amg.hierarchy(B, colours, np.argsort(order))
    assert vc.order is None and len(vc.levels) == len(vc0.levels)
    assert np.array_equal(vc.levels[0]["col_ptr"], col_ptr)
    rng = np.random.default_rng(7)
    u, v = rng.standard_normal((2, B.shape[0], 1))
    uv, vu = float(np.vdot(u, vc.apply(v))), float(np.vdot(v, vc.apply(u)))
    assert abs(uv - vu) <= 1e-10 * max(abs(uv), 1.0)
    b = rng.standard_normal((B.shape[0], 2))
    x, it = _pcg(vc, B, b)
    assert np.linalg.norm(B @ x - b) <= 1e-8 * np.linalg.norm(b)
    assert it <= _pcg(vc0, A, b[np.argsort(order)])[1] + 1
    # colours that are not non-decreasing are refused
    import pytest
    with pytest.raises(ValueError):
        amg.hierarchy(B, colours[::-1].copy(), np.argsort(order))


def test_a_pre_smoothing_sweep_from_zero_skips_only_zero_terms():
    # zero=True stops each row's sum at its colour's first column: the same floats as the full sum
    vc = amg.hierarchy(A)
    rng = np.random.default_rng(6)
    for lv in vc.levels:
        ip, ix, dv = lv["csr"]
        for k in (1, 2, 3):
            b = rng.standard_normal((len(ip) - 1, k)) * 10.0 ** rng.integers(-6, 6, (len(ip) - 1, 1))
            for gs in (amg._gs_seq, amg._gs_par):
                full, short = np.zeros_like(b), np.zeros_like(b)
                gs(ip, ix, dv, lv["dinv"], full, b, lv["col_ptr"], False, False)
                gs(ip, ix, dv, lv["dinv"], short, b, lv["col_ptr"], False, True)
                assert np.array_equal(full, short)


def test_galerkin_rebuilds_the_cycle_of_a_restiffened_matrix_on_the_old_aggregates():
    # the same pattern, every weight re-stiffened by up to 10x: the coarse matrices formed again
    # on the first matrix's prolongators give a symmetric positive definite cycle that converges
    # as fast as the new matrix's own hierarchy (the re-stiffened increments of a design)
    rng = np.random.default_rng(7)
    off = sp.triu(A, 1).tocsr()
    off.data *= 10.0 ** rng.uniform(0, 1, off.nnz)
    off = off + off.T
    a2 = (off - sp.diags(np.asarray(off.sum(axis=1)).ravel() - 1e-3)).tocsr()
    vc = amg.galerkin(amg.hierarchy(A), a2)
    assert len(vc.levels) == len(amg.hierarchy(A).levels)
    u, v = rng.standard_normal((A.shape[0], 1)), rng.standard_normal((A.shape[0], 1))
    uv, vu = float(np.vdot(u, vc.apply(v))), float(np.vdot(v, vc.apply(u)))
    assert abs(uv - vu) <= 1e-10 * max(abs(uv), 1.0) and float(np.vdot(u, vc.apply(u))) > 0.0
    b = np.ones((A.shape[0], 1))
    x, it = _pcg(vc, a2, b)
    assert np.linalg.norm(a2 @ x - b) <= 1e-8 * np.linalg.norm(b)
    assert it <= _pcg(amg.hierarchy(a2), a2, b)[1] + 2
    # the same matrix: the coarse matrices are the hierarchy's own (R A P), the cycle the same
    same = amg.galerkin(amg.hierarchy(A), A)
    np.testing.assert_allclose(same.apply(b), amg.hierarchy(A).apply(b), rtol=1e-12, atol=1e-14)
