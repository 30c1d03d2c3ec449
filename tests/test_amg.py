"""The 3D predictor's multicolour V-cycle (warp_opt/morph/amg.py): a symmetric positive definite
preconditioner, the same on any thread count, and what conjugate gradients converge with."""
import numba
import numpy as np
import scipy.sparse as sp

from warp_opt.morph import amg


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


def test_it_is_a_good_preconditioner():
    """CG with it reaches 1e-8 in far fewer iterations than the system's size suggests."""
    vc = amg.hierarchy(A)
    b = np.ones((A.shape[0], 1))
    x = vc.apply(b)
    r = b - A @ x
    z = vc.apply(r)
    p = z.copy()
    rz = float(np.vdot(r, z))
    for it in range(1, 60):
        q = A @ p
        alpha = rz / float(np.vdot(p, q))
        x += alpha * p
        r -= alpha * q
        if np.linalg.norm(r) <= 1e-8 * np.linalg.norm(b):
            break
        z = vc.apply(r)
        rz, rz_old = float(np.vdot(r, z)), rz
        p = z + (rz / rz_old) * p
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
