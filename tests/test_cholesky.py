"""The supernodal Cholesky and its nested-dissection ordering: exact solves of mesh Laplacians,
a valid permutation whatever the points, a factor independent of the thread count, and a fill
well below a banded ordering's."""
import numba
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import reverse_cuthill_mckee

from conftest import structured_square
from warp_opt.linalg import cholesky
from warp_opt.linalg.cholesky import Cholesky, NotPositiveDefinite
from warp_opt.linalg.ordering import nested_dissection


def _laplacian(mesh, seed=0):
    """A P1 stiffness-like SPD matrix on the mesh's edges: random positive edge weights plus a
    small random diagonal shift (so no boundary condition is needed)."""
    cells = mesh.cells
    k = cells.shape[1]
    i = np.repeat(cells, k, axis=1).ravel()
    j = np.tile(cells, (1, k)).ravel()
    keep = i < j
    rng = np.random.default_rng(seed)
    w = sp.coo_matrix((rng.uniform(0.5, 2.0, keep.sum()), (i[keep], j[keep])), shape=(mesh.n_nodes,) * 2).tocsr()
    w = w + w.T
    deg = np.asarray(w.sum(axis=1)).ravel()
    return (sp.diags(deg + rng.uniform(1e-3, 1e-2, mesh.n_nodes)) - w).tocsr()


def _fill(a, order):
    iperm = np.empty_like(order)
    iperm[order] = np.arange(len(order))
    parent = cholesky._etree(a.indptr, a.indices, order, iperm)
    return int(cholesky._column_counts(a.indptr, a.indices, order, iperm, parent).sum())


@pytest.fixture(scope="module")
def naca_system(naca_mesh):
    return _laplacian(naca_mesh).tocsc(), naca_mesh.points


def test_solves_a_real_mesh_laplacian(naca_system):
    a, xy = naca_system
    b = np.random.default_rng(2).random((a.shape[0], 3))
    x = Cholesky(a, xy).solve(b)
    np.testing.assert_allclose(x, spla.spsolve(a, b), rtol=1e-9, atol=1e-12)
    assert Cholesky(a, xy).solve(b[:, 0]).shape == (a.shape[0],)


@pytest.mark.slow
def test_ordering_is_a_permutation_with_little_fill(naca_system):
    a, xy = naca_system
    order = nested_dissection(a.indptr, a.indices, xy)
    np.testing.assert_array_equal(np.sort(order), np.arange(a.shape[0]))
    rcm = reverse_cuthill_mckee(a, symmetric_mode=True).astype(np.int64)
    # nested dissection against a banded ordering: measured 0.26 of it on this mesh
    assert _fill(a, order) < 0.5 * _fill(a, rcm)


def test_ordering_and_factor_survive_scaling(naca_system):
    a, xy = naca_system
    np.testing.assert_array_equal(nested_dissection(a.indptr, a.indices, xy),
                                  nested_dissection(a.indptr, a.indices, 4.0 * xy))
    # a rotated mesh is cut along other lines, with a fill of the same size
    t = np.deg2rad(27.0)
    rot = xy @ np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    f0 = _fill(a, nested_dissection(a.indptr, a.indices, xy))
    assert _fill(a, nested_dissection(a.indptr, a.indices, rot)) < 1.3 * f0


def test_factor_is_the_same_for_any_thread_count(naca_system):
    a, xy = naca_system
    b = np.random.default_rng(3).random((a.shape[0], 2))
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = Cholesky(a, xy)
        x1 = one.solve(b)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = Cholesky(a, xy)
        xm = many.solve(b)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one.perm, many.perm)
    np.testing.assert_array_equal(one.lx, many.lx)
    np.testing.assert_array_equal(x1, xm)
    # and for any split of the tree into parallel subtrees (none, or many)
    for groups, pieces in ((1, 1), (3, 40)):
        (many._roots, many._group_ptr, many._sub_first, many._is_root, many._roff, many._top,
         many._chead, many._cnext) = cholesky._schedule(many.sfirst, many.sptr, many.sparent, groups, pieces)
        many.refactor(a)
        np.testing.assert_array_equal(one.lx, many.lx)


def test_the_parallel_schedule_covers_every_supernode_once(naca_system):
    a, xy = naca_system
    c = Cholesky(a, xy)
    ns = len(c.sfirst) - 1
    seen = np.zeros(ns, int)
    for r in c._roots:
        seen[c._sub_first[r]:r + 1] += 1
    seen[c._top] += 1
    np.testing.assert_array_equal(seen, 1)
    assert len(c._roots) >= 2          # something runs in parallel
    # a subtree's supernodes are its root's descendants
    for r in c._roots:
        for s in range(c._sub_first[r], r):
            p = s
            while p != r and p != -1 and p <= r:
                p = c.sparent[p]
            assert p == r


@pytest.mark.parametrize("n", [1, 2, 5, 17, 300])
def test_small_and_odd_systems(n):
    rng = np.random.default_rng(n)
    m = sp.random(n, n, density=min(1.0, 4.0 / n), random_state=n)
    a = (m @ m.T + sp.eye(n) * n).tocsc()
    b = rng.random((n, 2))
    for xy in (rng.random((n, 2)), np.zeros((n, 2))):      # coincident points too
        x = Cholesky(a, xy).solve(b)
        np.testing.assert_allclose(a @ x, b, rtol=1e-10, atol=1e-10)


@pytest.mark.slow
def test_the_row_store_grows(naca_system):
    """The analysis reserves 16 rows per unknown for the supernodes' row structures and doubles
    the store when they need more: from a store of one entry, the same structure."""
    a, xy = naca_system
    c = Cholesky(a, xy)
    parent = cholesky._etree(a.indptr, a.indices, c.perm, c.iperm)
    full = cholesky._structure(a.indptr, a.indices, c.perm, c.iperm, c.sfirst, parent, 16 * c.n + 16)
    grown = cholesky._structure(a.indptr, a.indices, c.perm, c.iperm, c.sfirst, parent, 1)
    for x, y in zip(full, grown):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(full[0], c.srows)


def test_disconnected_graph():
    mesh = structured_square(6)
    a1 = _laplacian(mesh)
    a = sp.block_diag([a1, 2.0 * a1]).tocsc()
    xy = np.vstack([mesh.points, mesh.points + 3.0])
    b = np.ones(a.shape[0])
    np.testing.assert_allclose(a @ Cholesky(a, xy).solve(b), b, rtol=1e-10)


def test_refactor_reuses_the_analysis(naca_system):
    a, xy = naca_system
    c = Cholesky(a, xy)
    perm = c.perm
    a2 = (a + sp.diags(np.linspace(0.0, 1.0, a.shape[0]))).tocsc()
    a2 = sp.csc_matrix((a2.data, a2.indices, a2.indptr), shape=a.shape)
    assert np.array_equal(a2.indptr, a.indptr)
    c.refactor(a2)
    assert c.perm is perm
    b = np.ones(a.shape[0])
    np.testing.assert_allclose(a2 @ c.solve(b), b, rtol=1e-9)


def test_not_positive_definite_is_refused():
    mesh = structured_square(5)
    a = _laplacian(mesh) - 10.0 * sp.eye(mesh.n_nodes)
    with pytest.raises(NotPositiveDefinite):
        Cholesky(a.tocsc(), mesh.points)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(3, 400), seed=st.integers(0, 2**31 - 1), aspect=st.sampled_from([1e-6, 1e-2, 1.0, 1e3]),
       clustered=st.booleans())
def test_random_delaunay_meshes(n, seed, aspect, clustered):
    """Random point clouds (clustered ones with near-duplicate points, stretched ones), their
    Delaunay triangulations' Laplacians: a valid ordering and an exact solve."""
    from scipy.spatial import Delaunay

    from warp_opt.mesh.model import Mesh
    rng = np.random.default_rng(seed)
    xy = rng.random((n, 2))
    if clustered:
        xy = np.vstack([xy[: n // 2], xy[: n - n // 2] + 1e-9 * rng.random((n - n // 2, 2))])
    try:
        cells = Delaunay(xy).simplices
    except Exception:            # a degenerate cloud: nothing to triangulate
        return
    used = np.unique(cells)
    remap = np.full(n, -1)
    remap[used] = np.arange(len(used))
    pts = xy[used] * np.array([1.0, aspect])
    a = _laplacian(Mesh(pts, remap[cells]), seed % 1000).tocsc()
    order = nested_dissection(a.indptr, a.indices, pts)
    np.testing.assert_array_equal(np.sort(order), np.arange(len(used)))
    b = rng.random((len(used), 2))
    x = Cholesky(a, pts).solve(b)
    np.testing.assert_allclose(a @ x, b, rtol=1e-8, atol=1e-8 * np.abs(b).max())
