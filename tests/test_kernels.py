"""The smoothers' star frame (morph/kernels.py) against the cell-by-cell formulas it replaces."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from warp_opt.morph.kernels import (
    cell_quality,
    cell_quality3,
    cell_volume,
    frame_check,
    frame_quality,
    mean_ratio_of,
    star_frame,
)
from warp_opt.morph.units import EVEN


def _star(rng, d, n_cells, scale):
    """A random star: cells (n_cells, d + 1) over random points, all sharing vertex 0 at a random
    slot; positively oriented but for a random few in a third of the stars.  Returns the points,
    the cells and the star's rows (units.build_units: each cell evenly permuted, vertex 0 first)."""
    pts = rng.normal(size=(1 + d * n_cells, d)) * scale
    cells = np.empty((n_cells, d + 1), dtype=np.int32)
    loc = rng.integers(0, d + 1, n_cells).astype(np.int64)
    for t in range(n_cells):
        others = 1 + d * t + np.arange(d)
        row = list(others)
        row.insert(int(loc[t]), 0)
        cells[t] = row
    tangled = rng.random() < 1 / 3
    zero = np.zeros(d)
    for t in range(n_cells):
        if (cell_volume(pts, cells, t, loc[t], zero) < 0) != (tangled and rng.random() < 0.2):
            a, b = [k for k in range(d + 1) if k != loc[t]][:2]
            cells[t, a], cells[t, b] = cells[t, b], cells[t, a]
    rows = np.take_along_axis(cells, EVEN[d][loc], axis=1)
    return pts, cells, loc, rows


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), d=st.sampled_from([2, 3]), n=st.integers(1, 30),
       log_scale=st.floats(-6, 3))
@pytest.mark.slow
def test_frame_matches_direct_volumes_and_qualities(seed, d, n, log_scale):
    """Volumes, the sum of squared edge lengths and the qualities of every trial move, read from
    the frame (affine volume, expanded edge sums), equal the cell-by-cell evaluation."""
    rng = np.random.default_rng(seed)
    scale = 10.0 ** log_scale
    x, cells, loc, rows = _star(rng, d, n, scale)
    ptr = np.array([0, n], dtype=np.int64)
    vol0, grad, l2, esum = np.empty(n), np.empty((n, d)), np.empty(n), np.empty((n, d))
    inv = star_frame(x, rows, 0, ptr, vol0, grad, l2, esum)
    zero = np.zeros(d)
    direct = np.array([cell_volume(x, cells, t, loc[t], zero) for t in range(n)])
    assert inv == int((direct <= 0).sum())
    np.testing.assert_allclose(vol0, direct, rtol=1e-12, atol=1e-13 * scale ** d)
    for _ in range(5):
        dx = rng.normal(size=d) * scale * rng.uniform(0.01, 1.0)
        v = vol0 + grad @ dx
        vd = np.array([cell_volume(x, cells, t, loc[t], dx) for t in range(n)])
        np.testing.assert_allclose(v, vd, rtol=1e-10, atol=1e-12 * scale ** d)
        ll = l2 - 2.0 * esum @ dx + d * (dx @ dx)
        qd = np.array([cell_quality(x, cells, t, loc[t], dx) for t in range(n)])
        q = np.array([mean_ratio_of(d, v[t], ll[t]) for t in range(n)])
        np.testing.assert_allclose(q, qd, rtol=1e-9, atol=1e-10)
        # the check's verdict: the one the direct qualities give (away from ties)
        if inv == 0:
            q0 = min(cell_quality(x, cells, t, loc[t], zero) for t in range(n))
            s0 = sum(cell_quality(x, cells, t, loc[t], zero) for t in range(n))
            fq0, fs0 = frame_quality(n, d, vol0, l2)
            assert fq0 == pytest.approx(q0, rel=1e-12)
            assert fs0 == pytest.approx(s0, rel=1e-12)
            ok, inv1, quality_only = frame_check(n, d, dx, vol0, grad, l2, esum, 0, q0, s0)
            inverts = (vd <= 0).any()
            margin = min(abs(qd.min() - q0), abs(qd.sum() - s0))
            if inverts:
                assert not ok        # for an inversion, or a quality refusal at a cell before it
            elif margin > 1e-9:
                assert ok == (qd.min() >= q0 and qd.sum() >= s0)
                assert quality_only == (not ok)


def test_cube_root_quality_matches_pow():
    """The guard's 3D mean ratio without pow: within 5e-14 of the closed form for volumes over 200
    decades, and exactly the closed form (pow) outside the range it handles."""
    rng = np.random.default_rng(0)
    v = 10.0 ** rng.uniform(-100, 100, 200_000)
    l2 = v ** (2.0 / 3.0) * rng.uniform(1.0, 50.0, v.size)
    fast = np.array([cell_quality3(a, b) for a, b in zip(v, l2)])
    ref = np.array([mean_ratio_of(3, a, b) for a, b in zip(v, l2)])
    assert np.max(np.abs(fast / ref - 1.0)) < 5e-14
    for a in (1e-120, 1e-105, 1e105, 1e120):
        assert cell_quality3(a, 12.0 * (a / 2) ** (2 / 3)) == mean_ratio_of(3, a, 12.0 * (a / 2) ** (2 / 3))


def test_regular_tetrahedron_frame_quality_is_one():
    x = np.array([[1.0, 1, 1], [1, -1, -1], [-1, -1, 1], [-1, 1, -1]])
    cells = np.array([[0, 1, 2, 3]], dtype=np.int32)
    for loc in range(4):
        vol0, grad, l2, esum = np.empty(1), np.empty((1, 3)), np.empty(1), np.empty((1, 3))
        star_frame(x, np.take_along_axis(cells, EVEN[3][[loc]], axis=1), 0, np.array([0, 1]), vol0, grad, l2,
                   esum)
        q, s = frame_quality(1, 3, vol0, l2)
        assert q == pytest.approx(1.0, abs=1e-14) and s == pytest.approx(1.0, abs=1e-14)
