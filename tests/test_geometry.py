"""Tests of warp_opt.geometry: blade contour invariants, design checks, polyline utilities.

Every blade property is measured on the output contour (or its camber line),
not read back from the construction.
"""
import dataclasses
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from warp_opt.errors import GeometryError, InputError
from warp_opt.geometry import (
    DCA_PARAMETERS,
    PARAMETERS,
    BladeParams,
    DCAParams,
    GapProfile,
    arc_length,
    assemble_geometry,
    blade_contour,
    check_bounds,
    check_cascade,
    check_contour,
    crossings,
    dca_contour,
    gap_profile,
    gap_to_curve,
    is_simple,
    neighbour_gap,
    parameter_bounds,
    point_to_polyline,
    polygon_area,
    self_intersections,
)
from warp_opt.geometry.contour import segment_distance

DESIGNS = {
    "default": BladeParams(),
    "front_loaded": BladeParams(loading=0.25, te_thickness=0.0),
    "aft_thick_round_te": BladeParams(max_thickness=0.12, max_thickness_position=0.6, le_radius=0.02,
                                      te_thickness=0.03, loading=0.7),
    "high_turning": BladeParams(inlet_metal_angle=60.0, outlet_metal_angle=-20.0, stagger=20.0,
                                max_thickness=0.15, le_radius=0.02, chord=2.0),
    "negative_angles": BladeParams(inlet_metal_angle=-40.0, outlet_metal_angle=-10.0, stagger=-25.0),
    "unrealistically_thick": BladeParams(max_thickness=0.9, max_thickness_position=0.5, le_radius=0.3,
                                         te_thickness=0.05),
}


def _cross(u, v):
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _angle(v):
    return np.degrees(np.arctan2(v[..., 1], v[..., 0]))


def _circle_fit(p):
    """Least-squares (Kasa) circle through (k, 2) points: (radius, max radial residual)."""
    a = np.c_[2.0 * p, np.ones(len(p))]
    x = np.linalg.lstsq(a, (p ** 2).sum(axis=1), rcond=None)[0]
    r = float(np.sqrt(x[2] + x[0] ** 2 + x[1] ** 2))
    return r, float(np.abs(np.linalg.norm(p - x[:2], axis=1) - r).max())


def _circle_radius(p):
    return _circle_fit(p)[0]


def _chordwise(g):
    """Chordwise coordinate / chord of every contour point."""
    u = (g.te - g.le) / g.chord
    return (g.contour - g.le) @ u / g.chord


def _check_invariants(g, p, n, symmetric=True):
    c = g.contour
    assert c.shape == (n, 2) and np.all(np.isfinite(c))
    m = n // 2 + 1
    assert g.camber.shape == (m, 2) and g.thickness.shape == (m,) and g.xi.shape == (m,)
    # closed (first point not repeated), simple, counter-clockwise
    assert np.linalg.norm(c[0] - c[-1]) > 0.0
    assert is_simple(c)
    assert polygon_area(c) > 0.0 and g.area == pytest.approx(polygon_area(c))
    # LE / TE contract
    assert g.i_le == 0 and g.i_te == n // 2
    np.testing.assert_allclose(c[g.i_le], g.le, atol=1e-12 * p.chord)
    np.testing.assert_allclose(c[g.i_te], g.te, atol=1e-12 * p.chord)
    # both sides of a station lie on the camber normal; for a symmetric thickness
    # their mid-point is the camber point; the thickness is their distance
    normal = np.stack([-np.sin(np.radians(g.camber_angle)), np.cos(np.radians(g.camber_angle))], axis=1)
    np.testing.assert_allclose(_cross(normal, g.upper - g.lower), 0.0, atol=1e-12 * p.chord)
    if symmetric:
        np.testing.assert_allclose(0.5 * (g.lower + g.upper), g.camber, atol=1e-12 * p.chord)
    np.testing.assert_allclose(np.linalg.norm(g.upper - g.lower, axis=1), g.thickness, atol=1e-12 * p.chord)
    assert np.all(g.thickness >= 0.0) and np.all(g.thickness[1:-1] > 0.0)
    # chord and stagger
    assert np.linalg.norm(g.te - g.le) == pytest.approx(p.chord, rel=1e-12)
    assert _angle(g.te - g.le) == pytest.approx(p.stagger, abs=1e-9)
    # metal angles from the output camber line's end segments
    assert _angle(g.camber[1] - g.camber[0]) == pytest.approx(p.inlet_metal_angle, abs=0.5)
    assert _angle(g.camber[-1] - g.camber[-2]) == pytest.approx(p.outlet_metal_angle, abs=0.5)
    # the lower side is the right-hand side walking LE -> TE
    t = g.camber[2] - g.camber[0]
    assert _cross(t, g.lower[1] - g.camber[1]) < 0.0 < _cross(t, g.upper[1] - g.camber[1])


# ---------------------------------------------------------------------------
# parameter table


def test_parameter_table_matches_dataclass():
    fields = {f.name: f.default for f in dataclasses.fields(BladeParams)}
    assert set(PARAMETERS) == set(fields)
    for name, (lo, hi, default, description) in PARAMETERS.items():
        assert lo <= default <= hi and fields[name] == default and description
    check_bounds(BladeParams())
    lo, hi = parameter_bounds(["loading", "chord"])
    np.testing.assert_array_equal(lo, [0.2, 0.001])
    np.testing.assert_array_equal(hi, [0.8, 1000.0])


def test_from_mapping():
    p = BladeParams.from_mapping({"max_thickness": "0.1", "stagger": 25})
    assert p.max_thickness == 0.1 and p.stagger == 25.0 and p.loading == PARAMETERS["loading"][2]
    with pytest.raises(InputError, match="unknown blade parameter"):
        BladeParams.from_mapping({"camber": 1.0})
    assert p.as_dict()["stagger"] == 25.0


# ---------------------------------------------------------------------------
# contour invariants


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_contour_invariants(name):
    p = DESIGNS[name]
    _check_invariants(blade_contour(p, 300), p, 300)


def test_fixed_point_count_across_designs():
    for n in (8, 120, 300):
        shapes = {blade_contour(p, n).contour.shape for p in DESIGNS.values()}
        assert shapes == {(n, 2)}
    # round and sharp trailing edges have the same count
    assert blade_contour(BladeParams(te_thickness=0.0)).n_points == blade_contour(BladeParams()).n_points


def test_bad_n_points():
    for n in (7, 301, 4, 10.5, True):
        with pytest.raises(InputError, match="n_points"):
            blade_contour(BladeParams(), n)


def test_cosine_clustering():
    g = blade_contour(BladeParams(), 300)
    dx = np.diff(g.xi)
    assert dx[0] < 0.02 * dx.max() and dx[-1] < 0.02 * dx.max()
    # along the surface too (less so at the LE, where sqrt(x) spreads the points evenly round the circle)
    s = np.diff(arc_length(g.lower))
    assert s[0] < 0.2 * s.max() and s[-1] < 0.2 * s.max()


def test_le_position_moves_blade_rigidly():
    p = BladeParams()
    g0 = blade_contour(p)
    g1 = blade_contour(p, le=(0.3, -1.2))
    np.testing.assert_allclose(g1.contour - g0.contour, np.broadcast_to([0.3, -1.2], g0.contour.shape),
                               atol=1e-14)


@pytest.mark.parametrize("T, xm", [(0.05, 0.2), (0.08, 0.4), (0.12, 0.6), (0.3, 0.35), (0.9, 0.5)])
def test_max_thickness_and_position(T, xm):
    p = BladeParams(max_thickness=T, max_thickness_position=xm, le_radius=min(0.007, T / 4), chord=1.7)
    g = blade_contour(p, 2000)
    # thickness measured as the distance between the two sides at each station
    t = np.linalg.norm(g.upper - g.lower, axis=1)
    k = int(np.argmax(t))
    assert t[k] == pytest.approx(T * p.chord, rel=1e-4)
    assert g.xi[k] == pytest.approx(xm, abs=0.005)
    # and the chordwise position measured on the contour itself
    x = _chordwise(g)[[g.lower_indices[k], g.upper_indices[k]]].mean()
    assert x == pytest.approx(xm, abs=0.01)


@pytest.mark.parametrize("name", ["default", "high_turning", "unrealistically_thick", "negative_angles"])
def test_le_radius(name):
    p = DESIGNS[name]
    g = blade_contour(p, 600)
    c = g.contour
    r = _circle_radius(np.vstack([c[-2:], c[:3]]))
    assert r == pytest.approx(p.le_radius * p.chord, rel=0.02)


@pytest.mark.parametrize("name", ["default", "aft_thick_round_te", "high_turning"])
def test_round_te_diameter(name):
    p = DESIGNS[name]
    g = blade_contour(p, 600)
    # stations well inside the TE arc (it starts at least te/2 * (1 - sin theta) ahead of the TE)
    on_arc = g.xi > 1.0 - 0.2 * p.te_thickness
    idx = np.unique(np.r_[g.lower_indices[on_arc], g.upper_indices[on_arc]])
    assert idx.size >= 5
    d = 2.0 * _circle_radius(g.contour[idx])
    assert d == pytest.approx(p.te_thickness * p.chord, rel=0.01)
    # smooth: the contour turns at the TE point by about as much as at its neighbours
    turn = [(_angle(g.contour[i + 1] - g.contour[i]) - _angle(g.contour[i] - g.contour[i - 1])) % 360.0
            for i in (g.i_te - 1, g.i_te, g.i_te + 1)]
    assert turn[1] < 1.2 * max(turn[0], turn[2]) and turn[1] < 15.0


def test_sharp_te_is_limit_of_round_te():
    p = BladeParams(te_thickness=0.0)
    g = blade_contour(p, 300)
    a = g.contour[g.i_te] - g.contour[g.i_te - 1]
    b = g.contour[g.i_te + 1] - g.contour[g.i_te]
    turn = (_angle(b) - _angle(a)) % 360.0
    assert 150.0 < turn < 180.0  # a corner: the wedge angle is 180 - turn
    g_eps = blade_contour(dataclasses.replace(p, te_thickness=1e-8), 300)
    assert np.abs(g_eps.contour - g.contour).max() < 1e-7


@pytest.mark.parametrize("loading", [0.2, 0.35, 0.5, 0.65, 0.8])
def test_loading_is_max_camber_position(loading):
    # with the stagger at the mean metal angle, loading is the maximum-camber position
    p = BladeParams(inlet_metal_angle=50.0, outlet_metal_angle=10.0, stagger=30.0, loading=loading)
    g = blade_contour(p, 1000)
    u = (g.te - g.le) / g.chord
    camber = (g.camber - g.le) @ np.array([-u[1], u[0]])
    assert g.xi[np.argmax(camber)] == pytest.approx(loading, abs=0.005)
    # there the camber line is parallel to the mean metal angle
    k = int(np.argmin(np.abs(g.xi - loading)))
    assert g.camber_angle[k] == pytest.approx(30.0, abs=0.2)


def test_metal_angles_from_contour_midline():
    p = DESIGNS["high_turning"]
    g = blade_contour(p, 400)
    mid = 0.5 * (g.contour[g.lower_indices] + g.contour[g.upper_indices])
    assert _angle(mid[1] - mid[0]) == pytest.approx(p.inlet_metal_angle, abs=0.5)
    assert _angle(mid[-1] - mid[-2]) == pytest.approx(p.outlet_metal_angle, abs=0.5)


def test_deterministic_and_continuous():
    p = DESIGNS["aft_thick_round_te"]
    g = blade_contour(p)
    np.testing.assert_array_equal(g.contour, blade_contour(p).contour)
    for name in PARAMETERS:
        for eps in (1e-7, 1e-5):
            q = dataclasses.replace(p, **{name: getattr(p, name) + eps})
            moved = np.abs(blade_contour(q, bounds=None).contour - g.contour).max()
            assert moved < 10.0 * eps, (name, eps, moved)  # Lipschitz: a small change moves every point a little


def test_geometry_is_read_only():
    g = blade_contour(BladeParams())
    with pytest.raises(ValueError):
        g.contour[0, 0] = 1.0


# ---------------------------------------------------------------------------
# invalid designs


def test_non_finite():
    for bad in (np.nan, np.inf):
        with pytest.raises(GeometryError, match="non-finite"):
            blade_contour(BladeParams(max_thickness=bad))
        with pytest.raises(GeometryError, match="non-finite"):
            blade_contour(BladeParams(stagger=bad), bounds=None)


def test_out_of_bounds():
    with pytest.raises(GeometryError, match=r"loading = 0.9 not in \[0.2, 0.8\]"):
        blade_contour(BladeParams(loading=0.9))
    with pytest.raises(GeometryError, match="max_thickness.*le_radius"):
        check_bounds(BladeParams(max_thickness=1.5, le_radius=0.6))
    tight = {"max_thickness": (0.05, 0.1)}
    check_bounds(BladeParams(max_thickness=0.08), tight)
    with pytest.raises(GeometryError, match="max_thickness = 0.12"):
        check_bounds(BladeParams(max_thickness=0.12), tight)


@pytest.mark.parametrize("changes", [{"max_thickness": 0.0}, {"max_thickness": -0.05},
                                     {"te_thickness": -0.01}, {"te_thickness": 0.08}])
def test_non_positive_thickness(changes):
    # outside the bounds on purpose: the geometric check must hold on its own
    with pytest.raises(GeometryError, match="thickness"):
        blade_contour(dataclasses.replace(BladeParams(), **changes), bounds=None)


def test_le_circle_wider_than_blade():
    with pytest.raises(GeometryError, match="le_radius must not exceed"):
        blade_contour(BladeParams(max_thickness=0.05, le_radius=0.03))


def test_camber_cannot_reach_stagger():
    with pytest.raises(GeometryError, match="from the chord line"):
        blade_contour(BladeParams(inlet_metal_angle=60.0, outlet_metal_angle=50.0, stagger=-40.0))


def test_self_intersecting_blade():
    p = BladeParams(inlet_metal_angle=52.0, outlet_metal_angle=-52.0, stagger=-32.0, loading=0.8,
                    max_thickness=0.4, le_radius=0.05, te_thickness=0.02)
    with pytest.raises(GeometryError, match="intersects itself"):
        blade_contour(p)


def test_fold_over_on_concave_side():
    # thick and strongly cambered, but not (yet) a crossing polygon
    p = BladeParams(inlet_metal_angle=45.0, outlet_metal_angle=-67.0, stagger=-25.0, loading=0.8,
                    max_thickness=0.2, le_radius=0.05, te_thickness=0.02)
    with pytest.raises(GeometryError, match="folds over"):
        blade_contour(p)


def test_check_contour_rejects_bow_tie_and_clockwise():
    bow_tie = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(GeometryError, match="intersects itself"):
        check_contour(bow_tie)
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    check_contour(square)
    with pytest.raises(GeometryError, match="counter-clockwise"):
        check_contour(square[::-1])


def test_assemble_geometry_rejects_crossing_sides():
    # a hand-made camber + thickness whose sides cross: the generic assembly checks it
    xi = np.linspace(0.0, 1.0, 41)
    half = 0.05 * np.sin(np.pi * xi)
    half[20] = -0.05  # the sides swap over at mid-chord
    with pytest.raises(GeometryError, match="intersects itself"):
        assemble_geometry(xi, 0 * xi, 0 * xi, half, chord=1.0, stagger=0.0)


# ---------------------------------------------------------------------------
# cascade checks


def test_overlap_with_periodic_neighbour():
    g = blade_contour(BladeParams(max_thickness=0.3, le_radius=0.05))
    with pytest.raises(GeometryError, match="overlaps its periodic neighbour"):
        check_cascade(g, pitch=0.2)
    gap = check_cascade(g, pitch=1.0)
    assert gap.distance > 0.0
    with pytest.raises(GeometryError, match="min_gap"):
        check_cascade(g, pitch=1.0, min_gap=gap.distance * 1.01)
    check_cascade(g.contour, pitch=1.0, min_gap=gap.distance * 0.99)
    with pytest.raises(InputError, match="pitch"):
        check_cascade(g, pitch=0.0)


def test_unrealistically_thick_blade_narrow_passage():
    # the paper's case: thickness slightly less than the pitch, a narrow passage
    # over a good part of the chord, but no overlap
    p = BladeParams(inlet_metal_angle=20.0, outlet_metal_angle=20.0, stagger=20.0, max_thickness=0.9,
                    max_thickness_position=0.5, le_radius=0.45, te_thickness=0.05)
    pitch = 0.92
    g = blade_contour(p, 400)
    gap = check_cascade(g, pitch)
    assert 0.0 < gap.distance < 0.05 * pitch
    prof = gap_profile(g, pitch)
    assert prof.gap.min() == pytest.approx(gap.distance, rel=1e-3)
    assert prof.fraction_below(0.05 * pitch) >= 0.3
    assert prof.fraction_below(0.0) == 0.0 and prof.fraction_below(pitch) == 1.0


def test_gap_profile_of_symmetric_blade():
    # flat symmetric blade, stagger 0: the local gap at the maximum-thickness
    # station is straight up to the neighbour, pitch - T
    p = BladeParams(inlet_metal_angle=0.0, outlet_metal_angle=0.0, stagger=0.0, max_thickness=0.1,
                    max_thickness_position=0.4, le_radius=0.005, chord=2.0)
    g = blade_contour(p, 400)
    prof = gap_profile(g, pitch=1.0)
    assert prof.xi.shape == prof.gap.shape == (201,)
    k = int(np.argmin(prof.gap))
    assert prof.xi[k] == pytest.approx(0.4, abs=0.01)
    assert prof.gap[k] == pytest.approx(1.0 - 0.2, rel=1e-4)
    assert prof.gap[k] < prof.gap[0] < 1.0 and prof.gap[k] < prof.gap[-1] < 1.0


def test_gap_profile_fraction_below():
    prof = GapProfile(np.array([0.0, 0.5, 1.0]), np.array([1.0, 0.0, 1.0]))
    assert prof.fraction_below(0.5) == pytest.approx(0.5)
    assert prof.fraction_below(0.25) == pytest.approx(0.25)
    assert prof.fraction_below(2.0) == 1.0 and prof.fraction_below(-1.0) == 0.0


# ---------------------------------------------------------------------------
# polyline utilities


def _circle(n=400, r=1.0, centre=(0.0, 0.0)):
    t = 2.0 * np.pi * np.arange(n) / n
    return np.c_[centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)]


def test_area_and_arc_length():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
    assert polygon_area(square) == 2.0 and polygon_area(square[::-1]) == -2.0
    assert polygon_area(square + 1e6) == pytest.approx(2.0, rel=1e-9)
    np.testing.assert_allclose(arc_length(square), [0, 2, 3, 5])
    np.testing.assert_allclose(arc_length(square, closed=True), [0, 2, 3, 5, 6])


def test_segment_distance_hand_cases():
    # parallel segments one apart, overlapping in x
    d, a, b = segment_distance([0.0, 0.0], [1.0, 0.0], [0.5, 1.0], [2.0, 1.0])
    assert d == pytest.approx(1.0) and a[1] == 0.0 and b[1] == 1.0
    # disjoint: end point to end point
    d, a, b = segment_distance([0.0, 0.0], [1.0, 0.0], [2.0, 1.0], [3.0, 2.0])
    assert d == pytest.approx(np.sqrt(2.0))
    np.testing.assert_allclose(a, [1.0, 0.0])
    np.testing.assert_allclose(b, [2.0, 1.0])
    # crossing
    d, a, b = segment_distance([0.0, 0.0], [2.0, 2.0], [0.0, 2.0], [2.0, 0.0])
    assert d == 0.0
    np.testing.assert_allclose(a, [1.0, 1.0])
    # collinear and overlapping / disjoint
    assert segment_distance([0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [3.0, 0.0])[0] == 0.0
    assert segment_distance([0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0])[0] == pytest.approx(1.0)
    # vectorised over pairs
    d = segment_distance(np.zeros((3, 2)), [[1.0, 0.0]] * 3, [[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]],
                         [[1.0, 1.0], [1.0, 2.0], [1.0, 3.0]])[0]
    np.testing.assert_allclose(d, [1.0, 2.0, 3.0])


def test_gap_two_parallel_segments():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    gap = gap_to_curve(square, [[-5.0, 3.0], [5.0, 3.0]])
    assert gap.distance == pytest.approx(2.0)
    assert gap.where[0, 1] == pytest.approx(1.0) and gap.where[1, 1] == pytest.approx(3.0)
    assert 0.0 <= gap.where[0, 0] <= 1.0


def test_gap_circle_and_line():
    circle = _circle(400, r=1.0, centre=(0.0, 0.0))  # has a vertex at (0, 1)
    gap = gap_to_curve(circle, [[-3.0, 2.5], [3.0, 2.5]])
    assert gap.distance == pytest.approx(1.5, abs=1e-12)
    np.testing.assert_allclose(gap.where, [[0.0, 1.0], [0.0, 2.5]], atol=1e-12)
    # a tilted line x + y = 3: distance 3/sqrt(2) - 1 (up to the polygon's sagitta)
    gap = gap_to_curve(circle, [[0.0, 3.0], [3.0, 0.0]])
    assert gap.distance == pytest.approx(3.0 / np.sqrt(2.0) - 1.0, abs=1e-4)
    # a crossing line touches: zero
    assert gap_to_curve(circle, [[-3.0, 0.5], [3.0, 0.5]]).distance == 0.0
    # point distances
    d, _ = point_to_polyline([[0.0, 0.0], [0.0, 3.0]], circle, closed=True)
    np.testing.assert_allclose(d, [1.0, 2.0], atol=1e-4)


def test_gap_to_curve_equals_the_all_pairs_minimum():
    """The pruned search measures only pairs that can beat the nearest vertices: the same
    distance and the same closest points as measuring every pair (seeded random curves, wiggly
    and crossing ones included)."""
    from warp_opt.geometry.contour import segments
    rng = np.random.default_rng(11)
    for trial in range(40):
        n, m = rng.integers(3, 60), rng.integers(2, 60)
        t = np.sort(rng.uniform(0.0, 2.0 * np.pi, n))
        radius = 1.0 + 0.3 * rng.uniform(-1.0, 1.0, n)
        contour = np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1)
        curve = np.cumsum(rng.normal(0.0, 0.3, (m, 2)), axis=0) + rng.uniform(-2.0, 2.0, 2)
        a1, b1 = segments(contour, True)
        a2, b2 = segments(curve, False)
        d, on_p, on_q = segment_distance(a1[:, None], b1[:, None], a2[None], b2[None])
        i, j = np.unravel_index(np.argmin(d), d.shape)
        gap = gap_to_curve(contour, curve)
        assert gap.distance == d[i, j]
        np.testing.assert_array_equal(gap.where, [on_p[i, j], on_q[i, j]])


def test_neighbour_gap_circle():
    circle = _circle(400, r=1.0)
    gap = neighbour_gap(circle, pitch=3.0)
    assert gap.distance == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(gap.where, [[0.0, 1.0], [0.0, 2.0]], atol=1e-12)
    assert neighbour_gap(circle, pitch=1.5).distance == 0.0
    with pytest.raises(InputError):
        neighbour_gap(circle, pitch=-1.0)


def test_neighbour_gap_of_blade_spanning_several_pitches():
    # a thin slanted bar three pitches tall: its copies sit side by side, the
    # nearest one pitch away at the perpendicular distance of the parallel edges
    w, d, height, pitch = 0.05, 2.0, 3.0, 1.0
    bar = np.array([[0.0, 0.0], [w, 0.0], [w + d, height], [d, height]])
    expected = (d * pitch / height - w) * height / np.hypot(height, d)
    gap = neighbour_gap(bar, pitch)
    assert gap.distance == pytest.approx(expected, rel=1e-12)
    brute = min(gap_to_curve(bar, bar + [0.0, k * pitch], closed_curve=True).distance for k in (1, 2, 3, 4))
    assert gap.distance == pytest.approx(brute, rel=1e-12)
    assert check_cascade(bar, pitch).distance == pytest.approx(expected, rel=1e-12)
    with pytest.raises(GeometryError, match="overlaps"):
        check_cascade(bar, pitch=0.05)


def test_self_intersections_and_crossings():
    bow_tie = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    np.testing.assert_array_equal(self_intersections(bow_tie), [[0, 2]])
    assert is_simple(_circle(50))
    # a repeated point is degenerate
    assert not is_simple(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    # touching at a vertex counts
    touching = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.5, 2.0]])
    assert not is_simple(touching)
    # open polyline: a loop
    loop = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.0], [1.0, -1.0]])
    assert not is_simple(loop, closed=False)
    c = _circle(64)
    assert crossings(c, c + [1.5, 0.0]).shape[0] == 2
    assert crossings(c, c + [2.5, 0.0]).shape[0] == 0


# ---------------------------------------------------------------------------
# double circular arc


@pytest.mark.parametrize("p", [DCAParams(), DCAParams(edge_radius=0.0),
                               DCAParams(inlet_metal_angle=10.0, outlet_metal_angle=10.0, edge_radius=0.02),
                               DCAParams(inlet_metal_angle=60.0, outlet_metal_angle=-40.0, max_thickness=0.1,
                                         chord=3.0),
                               DCAParams(inlet_metal_angle=-30.0, outlet_metal_angle=20.0)])
def test_dca_invariants(p):
    g = dca_contour(p, 300)
    _check_invariants(g, p, 300, symmetric=False)
    assert p.stagger == 0.5 * (p.inlet_metal_angle + p.outlet_metal_angle)
    # maximum thickness at mid-chord, as the distance between the sides
    t = np.linalg.norm(g.upper - g.lower, axis=1)
    k = int(np.argmax(t))
    assert t[k] == pytest.approx(p.max_thickness * p.chord, rel=1e-4)
    assert _chordwise(g)[g.lower_indices[k]] == pytest.approx(0.5, abs=0.01)


def test_dca_surfaces_and_edges_are_circles():
    p = DCAParams(max_thickness=0.1, edge_radius=0.02)
    g = dca_contour(p, 600)
    c = g.contour
    assert _circle_radius(np.vstack([c[-3:], c[:4]])) == pytest.approx(0.02, rel=1e-6)
    assert _circle_radius(c[g.i_te - 3:g.i_te + 4]) == pytest.approx(0.02, rel=1e-6)
    # well inside each surface arc, the points lie on one circle
    k = g.i_te
    for side in (c[k // 4:3 * k // 4], c[k + k // 4:k + 3 * k // 4]):
        r, residual = _circle_fit(side)
        assert residual < 1e-9 * r


def test_dca_invalid():
    with pytest.raises(GeometryError, match="edge_radius"):
        dca_contour(DCAParams(max_thickness=0.04, edge_radius=0.02))
    with pytest.raises(GeometryError, match="non-finite"):
        dca_contour(DCAParams(max_thickness=np.nan))
    with pytest.raises(GeometryError, match="outside its bounds"):
        dca_contour(DCAParams(max_thickness=0.7))
    g = dca_contour(DCAParams(max_thickness=0.3, edge_radius=0.02))
    with pytest.raises(GeometryError, match="overlaps"):
        check_cascade(g, pitch=0.15)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.fixed_dictionaries({name: st.floats(lo, hi) for name, (lo, hi, _, _) in DCA_PARAMETERS.items()}))
def test_random_dca_designs_are_valid_or_rejected(values):
    p = DCAParams(**values)
    try:
        g = dca_contour(p, 120)
    except GeometryError as exc:
        assert str(exc)
        return
    _check_invariants(g, p, 120, symmetric=False)


# ---------------------------------------------------------------------------
# property test over the whole box

_BOX = {name: st.floats(lo, hi, allow_nan=False) for name, (lo, hi, _, _) in PARAMETERS.items()}
_BOX["chord"] = st.floats(0.01, 100.0)


@settings(max_examples=200, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.fixed_dictionaries(_BOX))
def test_random_designs_are_valid_or_rejected(values):
    p = BladeParams(**values)
    try:
        g = blade_contour(p, 200)
    except GeometryError as exc:
        assert str(exc)  # a reason is given
        event("rejected: " + re.sub(r"[-+]?\d[\d.e+-]*", "#", str(exc))[:40])
        return
    event("valid")
    _check_invariants(g, p, 200)


# Compressor-like blades: most of these are valid, so the invariants get exercised.
_TYPICAL = {
    "inlet_metal_angle": st.floats(20.0, 60.0),
    "outlet_metal_angle": st.floats(-10.0, 30.0),
    "stagger_fraction": st.floats(0.2, 0.8),
    "loading": st.floats(0.2, 0.8),
    "max_thickness": st.floats(0.02, 0.25),
    "max_thickness_position": st.floats(0.2, 0.6),
    "le_radius_fraction": st.floats(0.05, 1.0),
    "te_thickness_fraction": st.floats(0.0, 0.5),
}


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.fixed_dictionaries(_TYPICAL))
def test_typical_designs_are_valid(v):
    b1, b2 = v["inlet_metal_angle"], v["outlet_metal_angle"]
    T = v["max_thickness"]
    p = BladeParams(inlet_metal_angle=b1, outlet_metal_angle=b2, stagger=b2 + v["stagger_fraction"] * (b1 - b2),
                    loading=v["loading"], max_thickness=T, max_thickness_position=v["max_thickness_position"],
                    le_radius=max(0.001, v["le_radius_fraction"] * 2.0 * T * T),
                    te_thickness=min(0.1, v["te_thickness_fraction"] * T))
    _check_invariants(blade_contour(p, 200), p, 200)
