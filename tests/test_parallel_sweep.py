"""The multicolour (parallel) constrained sweep: a proper colouring, results independent of the threads."""
import numba
import numpy as np
import pytest

from conftest import structured_square
from warp_opt import BoundaryMotion, Morpher, Rotate
from warp_opt.linalg.colour import colour_units
from warp_opt.morph.kernels import count_inverted
from warp_opt.morph.smoothers import constrained
from warp_opt.morph.units import build_units, unit_map


def assert_proper(units, col_ptr, col_units):
    colour = np.full(units.n_units, -1)
    for c in range(len(col_ptr) - 1):
        members = col_units[col_ptr[c]:col_ptr[c + 1]]
        assert np.all(np.diff(members) > 0), "units ascending inside a colour"
        colour[members] = c
    assert np.all(colour >= 0) and len(col_units) == units.n_units
    owner = np.repeat(np.arange(units.n_units), np.diff(units.ue_ptr))
    other = units.node_unit[units.ue_to]
    pair = (other >= 0) & (other != owner)
    assert pair.any()
    assert np.all(colour[owner[pair]] != colour[other[pair]])


@pytest.mark.parametrize("largest_first", [False, True])
def test_colouring_is_proper_on_a_real_mesh(naca_mesh, largest_first):
    units = Morpher(naca_mesh)._setup(np.zeros(0, dtype=np.int64))["units"]
    umap = Morpher(naca_mesh)._setup(np.zeros(0, dtype=np.int64))["umap"]
    col_ptr, col_units = colour_units(naca_mesh.topology, umap.node_unit, *umap.copies, largest_first=largest_first)
    assert_proper(units, col_ptr, col_units)
    assert len(col_ptr) - 1 <= 8


def test_colouring_sees_every_copy_of_a_periodic_unit():
    # left and right columns of a square joined into periodic pairs: a neighbour of either
    # copy must get another colour than the pair
    n = 6
    mesh = structured_square(n)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    node_unit = np.full(mesh.n_nodes, -1)
    inner = idx[1:n, 1:n].ravel()
    node_unit[inner] = np.arange(len(inner))
    node_unit[idx[0, 1:n]] = node_unit[idx[n, 1:n]] = len(inner) + np.arange(n - 1)
    n_units = len(inner) + n - 1
    units = build_units(mesh.topology, node_unit, np.tile(np.eye(2), (n_units, 1, 1)))
    assert_proper(units, *colour_units(mesh.topology, node_unit, *unit_map(node_unit, units.basis, 2).copies))


def _jittered(m, seed, h):
    """The morpher's set-up and its base points with every unit moved at random by up to h (a
    unit's copies together)."""
    s = m._setup(np.zeros(0, dtype=np.int64))
    units, base = s["units"], m.mesh.points
    x = base.copy()
    x[units.u_nodes] += np.random.default_rng(seed).uniform(-h, h, (len(units.u_nodes), 2))
    for u in range(units.n_units):
        nodes = units.u_nodes[units.u_ptr[u]:units.u_ptr[u + 1]]
        x[nodes] = base[nodes] + (x[nodes[0]] - base[nodes[0]])
    return s, x


def _sweep_args(mesh):
    m = Morpher(mesh, predictor=False)
    s, x = _jittered(m, 1, 2e-3)
    o = m.options
    head = (*s["arrays"], s["w"], s["l0"], s["b"])
    n = s["units"].n_units

    def tail():
        """The options, with a fresh refusal and valid-star memory (they last for one smoothing)."""
        return (o.omega, o.beta, o.tol, o.check, int(o.guard), o.max_halvings, o.guard_halvings, o.fade,
                o.poor, o.probe, np.zeros(n, np.uint8), o.retry, np.zeros(n, np.uint8))
    return x, head, tail, s["colours"], s["units"].n_units


def test_coloured_sweep_is_a_sequential_sweep_in_colour_order(naca_mesh):
    x, head, tail, (col_ptr, col_units), n_units = _sweep_args(naca_mesh)
    act = np.ones(n_units, dtype=np.uint8)
    xp, nxt_p, stats_p = x.copy(), np.zeros(n_units, np.uint8), np.zeros(4)
    constrained.sweep_coloured(xp, *head, act, nxt_p, *tail(), col_ptr, col_units, stats_p)
    # the sequential kernel, one colour at a time
    xs, nxt_s, total = x.copy(), np.zeros(n_units, np.uint8), np.zeros(4)
    options = tail()
    for c in range(len(col_ptr) - 1):
        only = np.zeros(n_units, np.uint8)
        only[col_units[col_ptr[c]:col_ptr[c + 1]]] = 1
        stats = np.zeros(4)
        constrained.sweep(xs, *head, only, nxt_s, *options, stats)
        total[[0, 1, 3]] += stats[[0, 1, 3]]
        total[2] = max(total[2], stats[2])
    assert stats_p[1] > 0
    assert np.array_equal(xp, xs) and np.array_equal(nxt_p, nxt_s) and np.array_equal(stats_p, total)


def test_coloured_sweep_is_bit_identical_for_one_and_two_threads(naca_mesh):
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one thread only")
    x, head, tail, colours, n_units = _sweep_args(naca_mesh)
    out = []
    keep = numba.get_num_threads()
    try:
        for threads in (1, 2, 1, 2):
            numba.set_num_threads(threads)
            xt, act, stats = x.copy(), np.ones(n_units, dtype=np.uint8), np.zeros(4)
            options = tail()
            for _ in range(5):
                nxt = np.zeros(n_units, np.uint8)
                constrained.sweep_coloured(xt, *head, act, nxt, *options, *colours, stats)
                act = nxt
            out.append((xt, act, stats))
    finally:
        numba.set_num_threads(keep)
    for xt, act, stats in out[1:]:
        assert np.array_equal(xt, out[0][0]) and np.array_equal(act, out[0][1])
        assert np.array_equal(stats, out[0][2])


def test_parallel_morph_is_valid_and_as_good_as_the_sequential_one(naca_mesh):
    air = naca_mesh.group("airfoil").nodes
    motion = BoundaryMotion([Rotate(air, -15.0, np.array([0.25, 0.0]))])
    par = Morpher(naca_mesh, parallel=True).morph(motion)
    seq = Morpher(naca_mesh, parallel=False).morph(motion)
    assert par.report.valid and par.report.inverted == 0
    assert abs(par.report.quality["mean"] - seq.report.quality["mean"]) <= 0.01
    assert par.report.quality["min"] >= 0.01
    if numba.config.NUMBA_NUM_THREADS >= 2:
        keep = numba.get_num_threads()
        try:
            numba.set_num_threads(1)
            one = Morpher(naca_mesh, parallel=True).morph(motion)
        finally:
            numba.set_num_threads(keep)
        assert np.array_equal(one.mesh.points, par.mesh.points)


def _periodic_square(n=8):
    """A jittered square whose left and right columns are periodic pairs (units of two copies)."""
    mesh = structured_square(n, jitter=0.2, seed=3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    node_unit = np.full(mesh.n_nodes, -1)
    inner = idx[1:n, 1:n].ravel()
    node_unit[inner] = np.arange(len(inner))
    node_unit[idx[0, 1:n]] = node_unit[idx[n, 1:n]] = len(inner) + np.arange(n - 1)
    return mesh, node_unit, np.tile(np.eye(2), (len(inner) + n - 1, 1, 1))


@pytest.mark.parametrize("kind", ["periodic", "naca", "cube"])
def test_units_built_in_the_sweep_order_are_the_same_units_relabelled(kind, naca_mesh):
    """build_units with an order: unit i is unit uorder[i], node j is node order[j], and every
    copy, edge and star cell is the original's relabelled, in the same order."""
    from conftest import structured_cube
    from warp_opt.morph.units import sweep_order
    if kind == "periodic":
        mesh, node_unit, basis = _periodic_square()
    else:
        mesh = naca_mesh if kind == "naca" else structured_cube(5)
        s = Morpher(mesh, predictor=False)._setup(np.zeros(0, dtype=np.int64))
        node_unit, basis = s["umap"].node_unit, s["umap"].basis
    top = mesh.topology
    units = build_units(top, node_unit, basis)
    umap = unit_map(node_unit, basis, mesh.dim)
    colours = colour_units(top, umap.node_unit, *umap.copies)
    assert_proper(units, *colours)
    uorder, order = sweep_order(top, umap, *colours)
    assert np.array_equal(np.sort(uorder), np.arange(units.n_units))
    assert np.array_equal(np.sort(order), np.arange(mesh.n_nodes))
    lay = build_units(top, node_unit, basis, (uorder, order))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    for ptr, name in [("u_ptr", "u_nodes"), ("ue_ptr", "ue_from"), ("ue_ptr", "ue_to"), ("us_ptr", "us_verts")]:
        p_old, p_new = getattr(units, ptr), getattr(lay, ptr)
        a_old, a_new = getattr(units, name), getattr(lay, name)
        for i in range(0, lay.n_units, 7):
            u = uorder[i]
            block = a_old[p_old[u]:p_old[u + 1]]
            assert np.array_equal(a_new[p_new[i]:p_new[i + 1]], rank[block])
    assert np.array_equal(lay.node_unit[rank], np.where(node_unit >= 0, np.argsort(uorder)[node_unit], -1))
    assert np.array_equal(lay.basis, units.basis[uorder]) and np.array_equal(lay.ndof, units.ndof[uorder])
    # every star row: a cell of the mesh, evenly permuted (the same volume), the unit's copy first
    vol = mesh.volumes()
    cell_of = {tuple(sorted(c)): k for k, c in enumerate(mesh.cells.tolist())}
    rows = units.us_verts
    owner = np.repeat(np.arange(units.n_units), np.diff(units.us_ptr))
    assert np.all(units.node_unit[rows[:, 0]] == owner)
    from warp_opt.mesh.model import signed_volumes
    k = np.array([cell_of[tuple(sorted(r))] for r in rows.tolist()])
    np.testing.assert_allclose(signed_volumes(mesh.points, rows.astype(np.int64)), vol[k], rtol=1e-12, atol=0)
    # each colour's units contiguous in the new numbering
    colour = np.empty(units.n_units, dtype=np.int64)
    colour[colours[1]] = np.repeat(np.arange(len(colours[0]) - 1), np.diff(colours[0]))
    assert np.all(np.diff(colour[uorder]) >= 0)


@pytest.mark.parametrize("periodic", [False, True])
def test_the_sweep_layout_changes_no_bit(periodic, naca_mesh):
    """The morpher's smoothing (on its own numbering of the units and nodes) is the coloured sweep
    on the mesh's numbering, bit for bit, sweep after sweep."""
    if periodic:
        mesh, node_unit, basis = _periodic_square(10)
        from warp_opt.mesh.boundary import Treatment

        class Fixed(Treatment):
            def build(self, mesh_, driven):
                return node_unit, basis, []
        m = Morpher(mesh, Fixed(), predictor=False)
    else:
        mesh = naca_mesh
        m = Morpher(mesh, predictor=False)
    s, x = _jittered(m, 4, 0.05 * np.median(mesh.edge_lengths) if periodic else 2e-3)
    o = m.options
    smoothed, history = m.smooth(x, sweeps=6)
    n = s["units"].n_units
    xr, act = x.copy(), np.ones(n, np.uint8)
    # as the morpher starts: every star known valid when no cell is inverted (the NACA start is tangled)
    star_ok = np.full(n, 1 if count_inverted(x, mesh.cells) == 0 else 0, np.uint8)
    refused, stats = np.zeros(n, np.uint8), np.zeros(4)
    for _ in range(len(history)):
        nxt = np.zeros(n, np.uint8)
        constrained.sweep_coloured(xr, *s["arrays"], s["w"], s["l0"], s["b"], act, nxt, o.omega, o.beta, o.tol,
                                   o.check, int(o.guard), o.max_halvings, o.guard_halvings, o.fade, o.poor,
                                   o.probe, refused, o.retry, star_ok, *s["colours"], stats)
        act = nxt
    assert stats[0] > 0 and len(history) >= 2
    assert np.array_equal(smoothed, xr)
