"""The multicolour (parallel) constrained sweep: a proper colouring, results independent of the threads."""
import numba
import numpy as np
import pytest

from conftest import structured_square
from warp_opt import BoundaryMotion, Morpher, Rotate
from warp_opt.morph import constrained
from warp_opt.morph.colour import colour_units
from warp_opt.morph.units import build_units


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
    col_ptr, col_units = colour_units(units.ue_ptr, units.ue_to, units.node_unit, largest_first)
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
    assert_proper(units, *colour_units(units.ue_ptr, units.ue_to, units.node_unit))


def _sweep_args(mesh):
    m = Morpher(mesh, predictor=False)
    s = m._setup(np.zeros(0, dtype=np.int64))
    o = m.options
    rng = np.random.default_rng(1)
    x = mesh.points.copy()
    free = s["units"].u_nodes
    h = 2e-3
    x[free] += rng.uniform(-h, h, (len(free), 2))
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
