"""Mean-ratio quality: the paper's eqs. (5)-(7) and (9)-(11) and their invariances."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from warp_opt.mesh.quality import histogram, mean_ratio, mean_ratio_literal, quality_stats

EQUILATERAL = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3) / 2]])
REGULAR = np.array([[1.0, 1, 1], [1, -1, -1], [-1, -1, 1], [-1, 1, -1]])  # right-handed


def _rotation3(a, b, c):
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    return rz @ ry @ rx


def test_equilateral_and_regular_have_quality_one():
    assert mean_ratio(EQUILATERAL, np.array([[0, 1, 2]]))[0] == pytest.approx(1.0, abs=1e-14)
    assert mean_ratio_literal(EQUILATERAL, np.array([[0, 1, 2]]))[0] == pytest.approx(1.0, abs=1e-14)
    assert mean_ratio(REGULAR, np.array([[0, 1, 2, 3]]))[0] == pytest.approx(1.0, abs=1e-14)
    assert mean_ratio_literal(REGULAR, np.array([[0, 1, 2, 3]]))[0] == pytest.approx(1.0, abs=1e-14)


def test_inverted_is_negative():
    assert mean_ratio(EQUILATERAL, np.array([[0, 2, 1]]))[0] == pytest.approx(-1.0)
    assert mean_ratio(REGULAR, np.array([[0, 1, 3, 2]]))[0] == pytest.approx(-1.0)
    assert mean_ratio_literal(REGULAR, np.array([[0, 1, 3, 2]]))[0] == pytest.approx(-1.0)


def test_degenerate_is_zero():
    flat = np.array([[0.0, 0], [1, 0], [2, 0]])
    assert mean_ratio(flat, np.array([[0, 1, 2]]))[0] == 0.0


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), scale=st.floats(1e-6, 1e6), angle=st.floats(0, 2 * np.pi),
       reflect=st.booleans())
def test_invariant_under_similarity_2d(seed, scale, angle, reflect):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(3, 2))
    cells = np.array([[0, 1, 2]])
    r = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    if reflect:
        r = r @ np.diag([1.0, -1.0])
    q = mean_ratio(p, cells)[0]
    p2 = (p @ r.T + rng.normal(size=2) * 10) * scale
    q2 = mean_ratio(p2, cells)[0]
    # a reflection reverses orientation: the magnitude is invariant, the sign flips
    assert q2 == pytest.approx(-q if reflect else q, rel=1e-9, abs=1e-12)
    assert mean_ratio_literal(p2, cells)[0] == pytest.approx(q2, rel=1e-9, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), scale=st.floats(1e-4, 1e4), reflect=st.booleans())
def test_invariant_under_similarity_3d(seed, scale, reflect):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(4, 3))
    cells = np.array([[0, 1, 2, 3]])
    r = _rotation3(*rng.uniform(0, 2 * np.pi, 3))
    if reflect:
        r = r @ np.diag([1.0, 1.0, -1.0])
    q = mean_ratio(p, cells)[0]
    q2 = mean_ratio((p @ r.T + rng.normal(size=3)) * scale, cells)[0]
    assert q2 == pytest.approx(-q if reflect else q, rel=1e-9, abs=1e-12)
    assert abs(q) <= 1.0 + 1e-12


def test_closed_form_matches_equations_on_random_cells():
    rng = np.random.default_rng(1)
    for d in (2, 3):
        p = rng.normal(size=(50, d))
        cells = np.array([rng.choice(50, d + 1, replace=False) for _ in range(200)])
        np.testing.assert_allclose(mean_ratio(p, cells), mean_ratio_literal(p, cells), atol=1e-12)


def test_stats_and_validity_threshold():
    q = np.array([0.9, 0.5, 0.005, 0.8])
    s = quality_stats(q, min_quality=0.01)
    assert s.inverted == 0 and s.below == 1 and not s.valid
    assert quality_stats(q, min_quality=0.001).valid
    assert not quality_stats(np.array([0.9, -0.1])).valid
    counts, edges = histogram(np.array([-0.5, 0.05, 0.99, 1.0]), bins=10)
    assert counts.sum() == 4 and counts[0] == 2 and counts[-1] == 2
