"""Tetrahedral morphing: the eq. (8) check, sliding on planes, periodic faces, the paper's 3D cases,
and a real tetrahedral mesh from elsewhere (sfepy's pipe elbow)."""
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import ELBOW
from warp_opt.cases import build_case, load_case
from warp_opt.cases.run import run_case
from warp_opt.cli import main
from warp_opt.io import read_mesh
from warp_opt.mesh.quality import mean_ratio
from warp_opt.morph import Morpher
from warp_opt.morph.driver import PAPER_LITERAL

CASES = Path(__file__).resolve().parents[1] / "cases"


def coarse(name, size, **edits):
    case = load_case(CASES / f"{name}.toml")
    case.tables["mesh"]["size"] = size
    for table, values in edits.items():
        case.tables[table].update(values)
    return case


@pytest.mark.slow
def test_paper_scheme_needs_the_eq8_check_in_3d():
    """Paper section 5: without the check some tetrahedra stay inverted; with it none do."""
    built = build_case(coarse("duct3d", 1.2))
    opts = dict(PAPER_LITERAL, guard=1, predictor=False, max_substeps=1)
    without = Morpher(built.mesh, built.treatment, check=False, **opts).morph(built.motion).report
    with_check = Morpher(built.mesh, built.treatment, check=True, **opts).morph(built.motion).report
    assert without.inverted_prescribed > 0
    assert without.inverted > 0 and not without.valid
    assert with_check.inverted == 0 and with_check.valid


@pytest.mark.parametrize("name,size", [("duct3d", 1.0), ("wedge3d", 1.0)])
def test_3d_cases_valid(tmp_path, name, size):
    rep = run_case(coarse(name, size), tmp_path, figures=False)
    assert rep["valid"] and rep["inverted"] == 0 and rep["final_quality"]["min"] >= 0.01
    assert rep["inverted_prescribed"] > 0
    assert rep["sliding_error"] <= 1e-12
    again = read_mesh(rep["final_mesh"])
    assert mean_ratio(again.points, again.cells).min() == pytest.approx(rep["final_quality"]["min"], rel=1e-9)
    if name == "duct3d":
        assert rep["final_quality"]["mean"] >= rep["initial_quality"]["mean"] - 0.01
        assert rep["axis_ratio_mid"] >= 1.75
    else:
        assert rep["periodic_error"] <= 1e-10 * rep["pitch"]
        assert rep["gap_fraction_of_pitch"] == pytest.approx(0.10, abs=1e-9)


def test_sliding_nodes_stay_on_their_planes_and_move():
    built = build_case(coarse("wedge3d", 1.0))
    r = Morpher(built.mesh, built.treatment).morph(built.motion)
    assert r.valid
    x0, x = built.mesh.points, r.mesh.points
    blade = built.mesh.group("blade").nodes
    for name, z in (("hub", 0.0), ("shroud", built.case.table("wedge")["span"])):
        nodes = np.setdiff1d(built.mesh.group(name).nodes, blade)
        assert np.abs(x[nodes, 2] - z).max() <= 1e-12
        assert np.linalg.norm(x[nodes] - x0[nodes], axis=1).max() > 1e-3   # they really slide


def test_wedge_free_periodic_faces_stay_periodic():
    built = build_case(coarse("wedge3d", 1.2, case={"mode": "free-periodic"}))
    # the case object was edited after loading: rebuild its treatment for the mode
    from warp_opt.cases import with_boundary_table
    from warp_opt.mesh.modes import treatment_for_mode
    built.case.mode = "free-periodic"
    treatment = with_boundary_table(built.case, treatment_for_mode(built.mesh, "free-periodic"))
    r = Morpher(built.mesh, treatment).morph(built.motion)
    assert r.valid
    pair = built.mesh.periodic[0]
    x = r.mesh.points
    assert np.array_equal(x[pair.upper], x[pair.lower] + pair.translation)
    assert r.report.max_free_motion > 1e-3


def test_elbow_bend_of_the_outlet_leg(tmp_path, capsys):
    """A real tetrahedral mesh with no markers, every cell stored with negative volume."""
    mesh = read_mesh(ELBOW)
    p, b = mesh.points, mesh.topology.boundary_nodes
    sel = b[p[b, 0] > 0.14]                                    # the outlet leg's wall and outlet
    th = np.radians(25.0) * np.clip((0.09 - p[sel, 1]) / 0.09, 0, 1)
    rel = p[sel, :2] - np.array([0.2, 0.09])
    disp = np.zeros_like(p)
    disp[sel, 0] = np.cos(th) * rel[:, 0] - np.sin(th) * rel[:, 1] - rel[:, 0]
    disp[sel, 1] = np.sin(th) * rel[:, 0] + np.cos(th) * rel[:, 1] - rel[:, 1]
    np.save(tmp_path / "bend.npy", disp)
    code = main(["morph", str(ELBOW), "--displace", str(tmp_path / "bend.npy"), "--json",
                 "--out", str(tmp_path / "elbow.vtu")])
    rep = json.loads(capsys.readouterr().out)
    assert code == 0 and rep["valid"]
    assert rep["inverted_prescribed"] > 0 and rep["inverted"] == 0
    out = read_mesh(tmp_path / "elbow.vtu")
    np.testing.assert_allclose(out.points[sel], p[sel] + disp[sel], atol=1e-14)
    assert (mean_ratio(out.points, out.cells) >= 0.01).all()


def _duct_motion(mesh, length, ratio, angle):
    """The duct's wall mapped to ellipses of axis ratio `ratio` at mid-length, major axis at
    `angle` to y (the case's own motion for angle 0)."""
    from warp_opt import BoundaryMotion, Displace
    wall = mesh.group("wall").nodes
    p = mesh.points[wall]
    e = (ratio - 1.0) / (ratio + 1.0) * np.sin(np.pi * p[:, 0] / length) ** 2
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    yz = p[:, 1:] @ rot                                  # to the ellipse's axes
    yz = np.stack([yz[:, 0] * (1 + e), yz[:, 1] * (1 - e)], axis=1) @ rot.T
    new = p.copy()
    new[:, 1:] = yz
    return BoundaryMotion([Displace(wall, new - p)])


def test_random_duct_designs_get_valid_meshes_with_exact_sliding():
    """Seeded random designs: axis ratio 1-2.2 at any orientation of the ellipse.  Every one ends
    valid, with the inlet and outlet nodes still on their planes."""
    built = build_case(coarse("duct3d", 1.1))
    length = built.case.table("duct")["length"]
    m = Morpher(built.mesh, built.treatment, fade=built.case.table("morph")["fade"])
    rng = np.random.default_rng(2026)
    ends = {name: built.mesh.group(name).nodes for name in ("inlet", "outlet")}
    for ratio, angle in zip(rng.uniform(1.0, 2.2, 6), rng.uniform(0.0, np.pi, 6)):
        r = m.morph(_duct_motion(built.mesh, length, ratio, angle))
        assert r.valid, (ratio, angle, r.report.reason)
        assert np.abs(r.mesh.points[ends["inlet"], 0]).max() <= 1e-12 * length
        assert np.abs(r.mesh.points[ends["outlet"], 0] - length).max() <= 1e-12 * length


def test_duct_morph_equivariant_under_rotation_about_its_axis_and_scaling():
    """The predictor's conjugate gradients mix the y and z components only through rotation-invariant
    inner products, and AMG, weights and smoother see the same geometry: rotating the duct (and its
    motion) about its axis and scaling it rotates and scales the result."""
    from warp_opt import BoundaryMotion, Displace
    from warp_opt.mesh.model import Mesh
    built = build_case(coarse("duct3d", 1.2))
    length = built.case.table("duct")["length"]
    motion = _duct_motion(built.mesh, length, 1.8, 0.3)
    base = Morpher(built.mesh, built.treatment).morph(motion).mesh.points
    th, s = 0.9, 2.5
    rot = np.array([[1.0, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]])
    moved = Mesh(built.mesh.points @ rot.T * s, built.mesh.cells, built.mesh.groups)
    d = motion.motions[0]
    r = Morpher(moved, built.treatment).morph(BoundaryMotion([Displace(d.nodes, d.displacement @ rot.T * s)]))
    assert r.valid
    err = np.abs(r.mesh.points - base @ rot.T * s).max() / (s * np.ptp(built.mesh.points))
    assert err <= 1e-12


@pytest.mark.parametrize("name", ["duct3d", "wedge3d"])
def test_a_3d_design_mesh_does_not_depend_on_the_design_morphed_before_it(name):
    """Sweeps, parallel workers and resumed runs morph designs in different orders: the mesh of a
    design must be the same whichever came before (bit for bit).  The conjugate gradients stop
    at a loose tolerance, so a warm start from the previous design's solution would break this."""
    from warp_opt import BoundaryMotion, Translate
    built = build_case(coarse(name, 1.0 if name == "duct3d" else 0.6))
    if name == "duct3d":
        length = built.case.table("duct")["length"]
        first, second = (_duct_motion(built.mesh, length, r, 0.0) for r in (1.8, 1.5))
    else:
        t = built.motion.motions[0]
        first, second = BoundaryMotion([Translate(t.nodes, t.vector)]), BoundaryMotion([Translate(t.nodes, 0.6 * t.vector)])
    m = Morpher(built.mesh, built.treatment)
    m.morph(first)
    after = m.morph(second)
    alone = Morpher(built.mesh, built.treatment).morph(second)
    assert after.valid and alone.valid
    assert np.array_equal(after.mesh.points, alone.mesh.points)


@pytest.mark.parametrize("axis, angle", [((1.0, 2.0, 3.0), 0.7), ((0.0, 0.0, 1.0), np.pi / 4)])
def test_duct_turned_so_its_end_planes_are_oblique_morphs_through_the_coupled_predictor(axis, angle):
    """Rotated about an axis other than its own, the duct's sliding end planes are no longer
    coordinate planes: the predictor solves one vector system (the coupled path), here with
    re-stiffened increments forced.  The morph must stay valid, keep the sliding nodes on their
    planes, and give the same mesh quality as the unturned duct (the scalar path)."""
    from warp_opt import BoundaryMotion, Displace
    from warp_opt.mesh.model import Mesh
    built = build_case(coarse("duct3d", 1.2))
    length = built.case.table("duct")["length"]
    motion = _duct_motion(built.mesh, length, 1.8, 0.3)
    ref = Morpher(built.mesh, built.treatment, restiffen_below=None).morph(motion)
    axis = np.array(axis) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    turned = Mesh(built.mesh.points @ rot.T, built.mesh.cells, built.mesh.groups)
    d = motion.motions[0]
    m = Morpher(turned, built.treatment, restiffen_below=None)
    r = m.morph(BoundaryMotion([Displace(d.nodes, d.displacement @ rot.T)]))
    pred = [s["predictor"] for s in m._setups.values() if s["predictor"] is not None][-1]
    assert pred.coupled and pred.stats["region_cells"] > 0
    assert r.valid and np.all(np.isfinite(r.mesh.points))
    for name in ("inlet", "outlet"):
        nodes = built.mesh.group(name).nodes
        normal = rot @ np.array([1.0, 0.0, 0.0])
        offset = turned.points[nodes] @ normal
        assert np.abs(r.mesh.points[nodes] @ normal - offset).max() <= 1e-12 * length
    assert abs(r.report.quality["mean"] - ref.report.quality["mean"]) <= 1e-3
    assert abs(r.report.quality["min"] - ref.report.quality["min"]) <= 1e-2
