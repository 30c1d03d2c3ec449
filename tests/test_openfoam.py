"""The OpenFOAM evaluator: the extruded polyMesh (pure numpy, always run), then simpleFoam runs on a
coarse cascade passage (skipped with the install hint when OpenFOAM is missing)."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from warp_opt.errors import InputError
from warp_opt.evaluate import EvaluationError
from warp_opt.evaluate.openfoam import INSTALL_HINT, OpenFOAMEvaluator, OpenFOAMMissing, available
from warp_opt.evaluate.openfoam.polymesh import extrude, passage_polymesh
from warp_opt.evaluate.openfoam.run import Convergence, Monitor

needs_openfoam = pytest.mark.skipif(not available(), reason=INSTALL_HINT)

# the README case's blade on a coarse passage (about 2 000 triangles)
PASSAGE = """
[cascade]
pitch = 0.8
x_inlet = -1.0
x_outlet = 2.0
[mesh]
size = 2.0
n_points = 300
[blade]
inlet_metal_angle = 40.0
outlet_metal_angle = 5.0
stagger = 20.0
loading = 0.5
max_thickness = 0.1
max_thickness_position = 0.4
le_radius = 0.01
te_thickness = 0.01
"""
CASE = '[case]\nname = "openfoam_test"\nmode = "free-all"' + PASSAGE + "[design]\n{design}\n"


def _built(tmp_path, design: str):
    from warp_opt.cases import build_case, load_case
    from warp_opt.morph import Morpher

    path = tmp_path / f"case{abs(hash(design))}.toml"
    path.write_text(CASE.format(design=design))
    case = load_case(path)
    built = build_case(case)
    result = Morpher(built.mesh, built.treatment, min_quality=case.min_quality).morph(built.motion)
    assert result.report.valid
    return built, result.mesh


@pytest.fixture(scope="module")
def passages(tmp_path_factory):
    """(base mesh, base geometry), and two morphs of it: a new design and the base blade shifted pitchwise."""
    tmp = tmp_path_factory.mktemp("openfoam_cases")
    built, _ = _built(tmp, "")
    design, design_mesh = _built(tmp, "inlet_metal_angle = 42.0\noutlet_metal_angle = 3.0\nmax_thickness = 0.12")
    shifted, shifted_mesh = _built(tmp, "pitchwise_shift = 0.2")
    return {"base": (built.mesh, built.base), "design": (design_mesh, design.new),
            "shifted": (shifted_mesh, shifted.new)}


# -- the polyMesh, without OpenFOAM ----------------------------------------------------------
def _cell_closure(poly):
    """Per cell, the sum of its outward face-area vectors (zero for a closed cell) and its faces."""
    faces = [poly.internal] + [f for p in poly.patches for f in p.faces]
    owner = np.concatenate([poly.owner] + [p.cells for p in poly.patches])
    total = np.zeros((poly.n_cells, 3))
    centre = np.zeros((poly.n_cells, 3))
    count = np.zeros(poly.n_cells)
    start = 0
    for block in faces:
        p = poly.points[block]
        area = 0.5 * sum(np.cross(p[:, j] - p[:, 0], p[:, j + 1] - p[:, 0]) for j in range(1, block.shape[1] - 1))
        own = owner[start:start + len(block)]
        np.add.at(total, own, area)
        if start < len(poly.internal):
            np.add.at(total, poly.neighbour[start:start + len(block)], -area)
        start += len(block)
    return total, centre, count


def _square(n=4, shape="quads"):
    """Unit square: quads, triangles, or mixed (the first column of quads split into triangles)."""
    xs = np.linspace(0, 1, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    pts = np.c_[X.ravel(), Y.ravel()]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    first = np.arange(len(a)) < n
    if shape == "quads":
        cells = [np.c_[a, b, c, d]]
    elif shape == "triangles":
        cells = [np.c_[a, b, c], np.c_[a, c, d]]
    else:
        cells = [np.c_[a, b, c, d][~first], np.c_[a, b, c][first], np.c_[a, c, d][first][:, ::-1]]
    boundary = {"bottom": np.c_[idx[:-1, 0], idx[1:, 0]], "top": np.c_[idx[1:, n], idx[:-1, n]],
                "left": np.c_[idx[0, 1:], idx[0, :-1]], "right": np.c_[idx[n, :-1], idx[n, 1:]]}
    return pts, cells, boundary, idx


@pytest.mark.parametrize("shape", ["quads", "triangles", "mixed"])
def test_extrusion_is_closed_upper_triangular_and_outward(shape):
    pts, cells, boundary, idx = _square(shape=shape)   # (mixed: one triangle block stored clockwise)
    poly = extrude(pts, cells, boundary, cyclic=("bottom", "top", idx[:, 0], idx[:, -1]), thickness=0.1)
    n_cells = sum(len(c) for c in cells)
    assert poly.n_cells == n_cells
    assert np.all(poly.owner < poly.neighbour)
    key = poly.owner.astype(np.int64) * n_cells + poly.neighbour
    assert np.all(np.diff(key) > 0)                        # upper-triangular order
    total, _, _ = _cell_closure(poly)
    assert np.abs(total).max() < 1e-12                     # every cell closed with consistently oriented faces
    # every face points out of its owner: from the owner's centroid towards the face
    centroid = np.zeros((n_cells, 3))
    centroid[:, :2] = np.concatenate([pts[c].mean(axis=1) for c in cells])
    centroid[:, 2] = 0.05
    faces_per_cell = np.bincount(np.concatenate([poly.owner, poly.neighbour]), minlength=n_cells)
    for p in [*poly.patches]:
        start = 0
        for block in p.faces:
            q = poly.points[block]
            own = p.cells[start:start + len(block)]
            start += len(block)
            normal = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])
            assert np.all(np.einsum("ij,ij->i", normal, q.mean(axis=1) - centroid[own]) > 0), p.name
            faces_per_cell += np.bincount(own, minlength=n_cells)
    # hexahedra from quads (6 faces), prisms from triangles (5)
    sizes = np.concatenate([np.full(len(c), c.shape[1]) for c in cells])
    assert np.array_equal(faces_per_cell, sizes + 2)


def test_cyclic_faces_are_translated_images_point_by_point():
    pts, cells, boundary, idx = _square(n=5)
    poly = extrude(pts, cells, boundary, cyclic=("bottom", "top", idx[:, 0], idx[:, -1]), thickness=0.1)
    lower, upper = poly.patch("bottom"), poly.patch("top")
    a, b = poly.points[lower.faces[0]], poly.points[upper.faces[0]]
    # point 0 pairs with point 0, then the upper face runs backwards (cyclicPolyPatch's convention)
    assert np.allclose(b[:, 0], a[:, 0] + [0, 1, 0])
    assert np.allclose(b[:, 1:], a[:, :0:-1] + [0, 1, 0])
    with pytest.raises(InputError, match="node-matched|partner|image"):
        extrude(pts, cells, boundary, cyclic=("bottom", "top", idx[:, 0], idx[::-1, -1]), thickness=0.1)


def test_every_boundary_edge_needs_a_group():
    pts, cells, boundary, _ = _square()
    boundary.pop("left")
    with pytest.raises(InputError, match="in no group"):
        extrude(pts, cells, boundary)


def test_passage_polymesh_keeps_the_cell_numbering_of_a_morph(passages):
    base, _ = passages["base"]
    design, _ = passages["design"]
    a, b = passage_polymesh(base), passage_polymesh(design)
    assert np.array_equal(a.owner, b.owner) and np.array_equal(a.neighbour, b.neighbour)
    assert [p.name for p in a.patches] == [p.name for p in b.patches]
    assert a.patch("blade").n_faces == len(base.group("blade").facets)


# -- the convergence monitor, on a made-up log ---------------------------------------------
def _log(values, residual):
    for chunk in _log_chunks(values, residual):
        yield from chunk.splitlines(keepends=True)


def _log_chunks(values, residual):
    for i, (loss, angle) in enumerate(values, 1):
        yield f"Time = {i}\n"
        for f in ("Ux", "Uy", "p"):
            yield f"smoothSolver:  Solving for {f}, Initial residual = {residual(i)}, Final residual = 1e-9, " \
                  "No Iterations 2\n"
        p0o = 0.5 - 0.5 * loss
        yield f"    weightedAverage(inlet) of p0 = 0.5\n    weightedAverage(outlet) of p0 = {p0o}\n"
        t = math.tan(math.radians(angle))
        yield f"    weightedAverage(outlet) of U = (0.8 {0.8 * t} 0)\n"
        yield "    areaAverage(inlet) of p = -0.15\n    areaAverage(outlet) of p = 0\n"


def test_monitor_needs_residuals_and_settled_objectives():
    c = Convergence(residual=1e-4, window=10, loss_rel=1e-3, angle=0.01)
    # residuals low from the start, but the loss still drifting: not converged until it settles
    drifting = [(0.03 * (1 + 0.5 * math.exp(-i / 10)), 15.0) for i in range(120)]
    m = Monitor(c, ("Ux", "Uy", "p"))
    stop = None
    for line in _log(drifting, lambda i: 1e-6):
        m.feed(line)
        if m.converged and stop is None:
            stop = m.history.last.number
    assert stop is not None and 45 < stop < 80
    # settled objectives but residuals above target: never converged
    m = Monitor(c, ("Ux", "Uy", "p"))
    for line in _log([(0.03, 15.0)] * 40, lambda i: 1e-3):
        m.feed(line)
    assert not m.converged and "residuals above" in m.why_not()
    m = Monitor(c, ("Ux", "Uy", "p"))
    for line in _log([(0.03, 15.0)] * 40, lambda i: 1e-6 * 10 ** i):
        m.feed(line)
        if m.diverged:
            break
    assert "residual reached" in m.diverged
    first = m.history.iterations[0]
    assert first.loss == pytest.approx(0.03) and first.outlet_angle == pytest.approx(15.0)
    assert first.pressure_rise == pytest.approx(0.3)


def test_options_are_checked():
    with pytest.raises(InputError, match="inlet_angle"):
        OpenFOAMEvaluator()
    with pytest.raises(InputError, match="turbulence"):
        OpenFOAMEvaluator(inlet_angle=40.0, turbulence="kEpsilonX")
    with pytest.raises(InputError, match="unknown key"):
        OpenFOAMEvaluator(inlet_angle=40.0, reynold=1e5)


def test_missing_openfoam_is_an_input_error_with_the_install_hint(passages, monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    mesh, geometry = passages["base"]
    with pytest.raises(OpenFOAMMissing, match="apt-get install openfoam") as e:
        OpenFOAMEvaluator(inlet_angle=40.0).evaluate(mesh, geometry, {})
    assert isinstance(e.value, InputError)


# -- simpleFoam ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def solved(passages, tmp_path_factory):
    """The base design prepared (solved cold, its fields kept), then the two morphs solved warm and cold."""
    if not available():
        pytest.skip(INSTALL_HINT)
    run_dir = tmp_path_factory.mktemp("openfoam_run")
    ev = OpenFOAMEvaluator(inlet_angle=40.0)
    mesh, geometry = passages["base"]
    prepared = ev.prepare(run_dir, mesh, geometry)
    out = {"prepared": prepared, "run_dir": run_dir, "evaluator": ev}
    for name in ("design", "shifted"):
        m, g = passages[name]
        out[name, "warm"] = ev.evaluate(m, g, {"prepared": prepared}).info
        cold = OpenFOAMEvaluator(inlet_angle=40.0, warm_start=False)
        out[name, "cold"] = cold.evaluate(m, g, {"workdir": str(run_dir), "name": name}).info
    return out


@needs_openfoam
def test_check_mesh_passes_on_base_and_morphed_meshes(solved):
    base = solved["prepared"]["base"]
    for result in (base, solved["design", "cold"], solved["shifted", "cold"]):
        assert result["check_mesh"]["ok"]
        assert 0 < result["check_mesh"]["non_orthogonality_max"] < 70
    assert not (solved["run_dir"] / "design").exists()        # the case directory is removed unless keep


@needs_openfoam
def test_a_converged_run_is_a_plausible_compressor_cascade(solved, passages):
    from warp_opt.evaluate.potential import PotentialEvaluator

    base = solved["prepared"]["base"]
    assert base["converged"] and base["openfoam_version"] == "v1912"
    assert 0.0 < base["loss_coefficient"] < 0.2
    assert 0.0 < base["pressure_rise_coefficient"] < 1.0
    assert max(base["residuals"].values()) <= 3e-4
    assert base["y_plus"]["max"] > base["y_plus"]["mean"] > 0
    assert base["deviation_deg"] == pytest.approx(base["outlet_angle_deg"] - 5.0)
    mesh, geometry = passages["base"]
    inviscid = PotentialEvaluator(inlet_angle=40.0).solve(mesh, geometry).outlet_angle_deg
    # viscous deviation: the flow turns less than the inviscid flow (k-omega SST on these wall-function
    # meshes: 6-8 degrees less, its suction side separating ahead of the trailing edge; docs/openfoam.md)
    assert inviscid + 1.0 <= base["outlet_angle_deg"] <= inviscid + 10.0


@needs_openfoam
def test_a_pitchwise_translated_blade_is_the_same_cascade(solved):
    base, shifted = solved["prepared"]["base"], solved["shifted", "cold"]
    assert shifted["outlet_angle_deg"] == pytest.approx(base["outlet_angle_deg"], abs=0.2)
    assert shifted["loss_coefficient"] == pytest.approx(base["loss_coefficient"], rel=0.02)


@needs_openfoam
def test_warm_start_reaches_the_cold_answer(solved):
    for name in ("design", "shifted"):
        warm, cold = solved[name, "warm"], solved[name, "cold"]
        assert warm["warm_start"] and not cold["warm_start"] and warm["converged"]
        assert warm["loss_coefficient"] == pytest.approx(cold["loss_coefficient"], rel=0.01)
        assert warm["outlet_angle_deg"] == pytest.approx(cold["outlet_angle_deg"], abs=0.1)
        assert warm["iterations"] < cold["iterations"]
    # the design changed the flow: the warm run found its own answer, not the base design's
    d, b = solved["design", "warm"], solved["prepared"]["base"]
    assert abs(d["loss_coefficient"] / b["loss_coefficient"] - 1) > 0.02


@needs_openfoam
def test_prepare_reuses_the_stored_base_fields(solved, passages):
    ev = OpenFOAMEvaluator(inlet_angle=40.0)
    mesh, geometry = passages["base"]
    again = ev.prepare(solved["run_dir"], mesh, geometry)
    assert again["base_iterations"] == solved["prepared"]["base_iterations"]
    assert again["base"]["loss_coefficient"] == solved["prepared"]["base"]["loss_coefficient"]


@needs_openfoam
def test_an_unconverged_run_is_an_evaluation_error(passages):
    mesh, geometry = passages["base"]
    with pytest.raises(EvaluationError, match="not converged after 30 iterations"):
        OpenFOAMEvaluator(inlet_angle=40.0, max_iterations=30, window=10, check_mesh=False).evaluate(mesh, geometry)


@needs_openfoam
def test_a_relative_run_directory_reaches_the_tools(passages, tmp_path, monkeypatch):
    # the tools run inside the case directory: a relative one must not be handed to them as such
    monkeypatch.chdir(tmp_path)
    mesh, geometry = passages["base"]
    with pytest.raises(EvaluationError, match="not converged after 30 iterations"):    # checkMesh passed, the solver ran
        OpenFOAMEvaluator(inlet_angle=40.0, max_iterations=30, window=10).evaluate(
            mesh, geometry, {"workdir": "run/work", "name": "relative"})


@needs_openfoam
def test_a_timeout_kills_the_run(passages):
    mesh, geometry = passages["base"]
    # a residual target no run reaches: the timeout, not convergence, ends it on any machine
    with pytest.raises(EvaluationError, match="timed out"):
        OpenFOAMEvaluator(inlet_angle=40.0, timeout=1.0, check_mesh=False, residual_tolerance=1e-14,
                          max_iterations=1000000).evaluate(mesh, geometry)


def test_threads_are_bounded():
    from warp_opt.evaluate.openfoam.run import openfoam_env
    env = openfoam_env()
    assert env["OMP_NUM_THREADS"] == "1"
    assert os.path.isdir(env.get("WM_PROJECT_DIR", "/")) or not available()


@needs_openfoam
def test_a_mixed_triangle_quad_mesh_extrudes_to_prisms_and_hexahedra(tmp_path):
    from pathlib import Path

    from warp_opt.evaluate.openfoam.dictionaries import Physics, write_case
    from warp_opt.evaluate.openfoam.polymesh import cell_blocks
    from warp_opt.evaluate.openfoam.run import check_mesh
    from warp_opt.io import read_mesh

    path = Path(__file__).parent / "data" / "viscous_naca_quad.msh"
    if not path.exists():
        pytest.skip(f"{path.name} not present")
    mesh = read_mesh(path)
    blocks = cell_blocks(mesh)
    assert sorted(b.shape[1] for b in blocks) == [3, 4]
    extrude(mesh.points, blocks, {n: g.facets for n, g in mesh.groups.items()}, wall=("airfoil",)).write(tmp_path)
    write_case(tmp_path, Physics(0.0), 10, ())
    checked = check_mesh(tmp_path)
    assert checked.ok, checked.failed
    text = (tmp_path / "log.checkMesh").read_text()
    assert f"hexahedra:     {len(mesh.blocks['quad'])}" in text


def test_the_warm_start_correction_is_the_inviscid_velocity_field(passages):
    from warp_opt.evaluate.openfoam import potential_velocity
    from warp_opt.evaluate.potential import PotentialEvaluator

    mesh, geometry = passages["design"]
    velocity = potential_velocity(mesh, geometry, 40.0)
    solution = PotentialEvaluator(inlet_angle=40.0).solve(mesh, geometry)
    centres = mesh.points[mesh.cells].mean(axis=1)
    for near, angle in ((centres[:, 0] < -0.9, 40.0), (centres[:, 0] > 1.9, solution.outlet_angle_deg)):
        u, v = velocity[near].mean(axis=0)
        assert math.degrees(math.atan2(v, u)) == pytest.approx(angle, abs=0.05)
    # per unit inlet speed, and the same axial velocity far up- and downstream (continuity)
    assert np.hypot(*velocity[centres[:, 0] < -0.9].mean(axis=0)) == pytest.approx(1.0, abs=1e-3)


@needs_openfoam
def test_base_fields_out_of_reach_mean_a_cold_start(passages, tmp_path):
    mesh, geometry = passages["design"]
    result = OpenFOAMEvaluator(inlet_angle=40.0, check_mesh=False).evaluate(
        mesh, geometry, {"prepared": {"base_fields": str(tmp_path / "elsewhere")}}).info
    assert result["converged"] and not result["warm_start"]


def test_the_command_line_without_openfoam_says_how_to_install_it(passages, monkeypatch, tmp_path, capsys):
    from warp_opt.cli import main
    from warp_opt.io import write_mesh

    mesh, _ = passages["base"]
    write_mesh(tmp_path / "passage.msh", mesh)
    monkeypatch.setenv("PATH", str(tmp_path))
    code = main(["evaluate", str(tmp_path / "passage.msh"), "--evaluator", "openfoam", "--inlet-angle", "40"])
    err = capsys.readouterr().err
    assert code == 2 and "apt-get install openfoam" in err and len(err.strip().splitlines()) == 1


def test_a_warm_run_relaxes_less_and_its_cold_fallback_as_a_cold_run(tmp_path):
    import re

    from warp_opt.evaluate.openfoam import reset_to_cold
    from warp_opt.evaluate.openfoam.dictionaries import COLD_SOLUTION, WARM_SOLUTION, Physics, fv_solution, write_case

    def relaxation(text):
        return [float(v) for v in re.findall(r'(?m)^\s+(?:U|"\.\*")\s+([\d.]+);', text)]

    assert relaxation(fv_solution()) == [COLD_SOLUTION["relaxation"], COLD_SOLUTION["turbulence_relaxation"]]
    assert relaxation(fv_solution(warm=True)) == [WARM_SOLUTION["relaxation"], WARM_SOLUTION["turbulence_relaxation"]]
    assert WARM_SOLUTION["relaxation"] > COLD_SOLUTION["relaxation"]
    write_case(tmp_path, Physics(40.0), 10, (), warm=True)
    assert relaxation((tmp_path / "system" / "fvSolution").read_text()) == relaxation(fv_solution(warm=True))
    reset_to_cold(tmp_path, Physics(40.0), ())   # the failed warm start's retry is an ordinary cold run
    assert (tmp_path / "system" / "fvSolution").read_text() == fv_solution()


def test_the_inviscid_velocity_of_a_wall_layer_passage_is_per_cell(tmp_path):
    """Quadrilaterals in the wall layer: one velocity per polyMesh cell, the inflow's and the outflow's angles."""
    from warp_opt.cases import base_geometry, base_mesh, load_case
    from warp_opt.evaluate.openfoam import potential_velocity
    from warp_opt.evaluate.potential import PotentialEvaluator

    text = CASE.format(design="").replace(
        "n_points = 300", "n_points = 300\nboundary_layer = { first_height = 1e-3, ratio = 1.3, thickness = 0.01, "
                          "quads = true }")
    (tmp_path / "wall.toml").write_text(text)
    case = load_case(tmp_path / "wall.toml")
    geometry = base_geometry(case)
    mesh = base_mesh(case, geometry)
    assert mesh.is_mixed
    velocity = potential_velocity(mesh, geometry, 40.0)
    assert velocity.shape == (passage_polymesh(mesh).n_cells, 2)
    centres = mesh.cell_centroids()
    outlet = PotentialEvaluator(inlet_angle=40.0).solve(mesh, geometry).outlet_angle_deg
    for near, angle in ((centres[:, 0] < -0.9, 40.0), (centres[:, 0] > 1.9, outlet)):
        u, v = velocity[near].mean(axis=0)
        assert math.degrees(math.atan2(v, u)) == pytest.approx(angle, abs=0.05)


# -- the defects of the trustworthy-RANS work, each pinned -----------------------------------
DATA = os.path.join(os.path.dirname(__file__), "data")


def _tree(d):
    """{relative path: bytes} of every file below d."""
    from pathlib import Path
    d = Path(d)
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_the_cold_retry_keeps_nothing_of_the_warm_attempt(tmp_path):
    from warp_opt.evaluate.openfoam import reset_to_cold
    from warp_opt.evaluate.openfoam.dictionaries import Physics, fv_solution, write_case

    physics = Physics(40.0)
    cold, warm = tmp_path / "cold", tmp_path / "warm"
    write_case(cold, physics, 10, ("periodic_lower", "periodic_upper"))
    write_case(warm, physics, 10, ("periodic_lower", "periodic_upper"))
    # the warm attempt: copied base fields and fluxes in 0/, its time directory, post-processing, log
    for name in ("U", "p", "k", "omega", "nut", "phi"):
        (warm / "0" / name).write_text("copied base field\n")
    (warm / "0" / "uniform").mkdir()
    (warm / "0" / "uniform" / "time").write_text("value 57;\n")
    (warm / "57").mkdir()
    (warm / "57" / "U").write_text("warm answer\n")
    (warm / "postProcessing" / "yPlus" / "0").mkdir(parents=True)
    (warm / "postProcessing" / "yPlus" / "0" / "yPlus.dat").write_text("57 blade 1 2 1.5\n")
    (warm / "system" / "fvSolution").write_text(fv_solution(warm=True))
    (warm / "log.simpleFoam").write_text("warm log\n")
    reset_to_cold(warm, physics, ("periodic_lower", "periodic_upper"))
    after = _tree(warm)
    assert after.pop("log.simpleFoam.warm") == b"warm log\n"
    assert after == _tree(cold)                 # the case a cold run starts from, file for file


def test_the_answer_names_the_attempt_that_gave_it():
    from warp_opt.evaluate.openfoam import attempt_record
    from warp_opt.evaluate.openfoam.run import History, RunResult

    ok, failed = RunResult(80, True, History(), 1.0), RunResult(3000, False, History(), 1.0, "not converged")
    retried = attempt_record([("warm", failed), ("cold", ok)])
    assert retried["answered_by"] == "cold" and retried["warm_start"] is False and retried["warm_start_failed"]
    warm = attempt_record([("warm", ok)])
    assert warm["answered_by"] == "warm" and warm["warm_start"] is True and not warm["warm_start_failed"]
    cold = attempt_record([("cold", ok)])
    assert cold["answered_by"] == "cold" and cold["warm_start"] is False and not cold["warm_start_failed"]


def test_the_evaluations_csv_says_which_attempt_answered(tmp_path):
    import csv

    from warp_opt.optimize.store import ResultStore

    base = {"x": [0.1], "F": [0.03], "G": [], "status": "ok", "valid": True, "reason": "", "quality": {},
            "seconds": {}}
    with ResultStore(tmp_path) as store:
        store.add(0, 0, {**base, "info": {"evaluator": {"iterations": 3080, "warm_start": False,
                                                         "answered_by": "cold"}}})
        store.add(0, 1, {**base, "info": {"evaluator": {"iterations": 70, "warm_start": True,
                                                         "answered_by": "warm"}}})
        path = store.export_csv(tmp_path / "evaluations.csv", ["v"], ["loss"], [])
    rows = list(csv.DictReader(open(path)))
    assert [(r["warm_start"], r["answered_by"]) for r in rows] == [("0", "cold"), ("1", "warm")]


def test_check_mesh_output_is_parsed_as_printed():
    from warp_opt.evaluate.openfoam.run import parse_check_mesh

    def read(name):
        return open(os.path.join(DATA, name)).read()

    ok = parse_check_mesh(read("checkmesh_v1912_ok.log"))
    assert ok.ok and ok.failed == ""
    assert ok.non_orthogonality_max == pytest.approx(29.72213989) and ok.skewness_max == pytest.approx(0.4921660832)
    skew = parse_check_mesh(read("checkmesh_v1912_skew_failed.log"))   # "= 4.96875, 2 highly skew faces"
    assert not skew.ok and skew.skewness_max == 4.96875 and "highly skew faces" in skew.failed
    layer = parse_check_mesh(read("checkmesh_v1912_nonortho89.log"))   # a warning only: checkMesh says OK
    assert layer.ok and layer.non_orthogonality_max == pytest.approx(89.46985371)
    # a number followed by a comma, lines missing, an output cut off before its verdict
    assert parse_check_mesh("  ***Max skewness = 20.48431204, 1 highly skew faces\n"
                            "Failed 1 mesh checks.\n").skewness_max == 20.48431204
    cut = parse_check_mesh(read("checkmesh_v1912_ok.log")[:2000])
    assert not cut.ok and "no verdict" in cut.failed and math.isnan(cut.skewness_max)
    bare = parse_check_mesh("Checking geometry...\n\nMesh OK.\n")
    assert bare.ok and math.isnan(bare.non_orthogonality_max)


@needs_openfoam
def test_a_failed_check_mesh_is_an_evaluation_error_with_its_reason(passages, monkeypatch):
    from warp_opt.evaluate.openfoam import run

    text = open(os.path.join(DATA, "checkmesh_v1912_skew_failed.log")).read()
    monkeypatch.setattr(run, "run_tool", lambda *a, **k: text)
    mesh, geometry = passages["base"]
    with pytest.raises(EvaluationError, match=r"checkMesh failed.*Max skewness = 4\.96875, 2 highly skew faces"):
        OpenFOAMEvaluator(inlet_angle=40.0).evaluate(mesh, geometry, {})
    layer = open(os.path.join(DATA, "checkmesh_v1912_nonortho89.log")).read()
    monkeypatch.setattr(run, "run_tool", lambda *a, **k: layer)
    with pytest.raises(EvaluationError, match="89.5 deg non-orthogonality.*quads = true"):
        OpenFOAMEvaluator(inlet_angle=40.0).evaluate(mesh, geometry, {})


def test_spalart_allmaras_inflow_is_three_laminar_viscosities():
    from warp_opt.evaluate.openfoam.dictionaries import Physics, initial_fields

    physics = OpenFOAMEvaluator(inlet_angle=40.0, turbulence="SpalartAllmaras", reynolds=5e5).physics(
        None, type("G", (), {"chord": 1.0})())
    assert physics.nu_tilda == pytest.approx(3.0 * 1.0 / 5e5)
    text = initial_fields(physics, ())["nuTilda"]
    assert f"internalField   uniform {3.0 / 5e5:.10g};" in text
    five = Physics(40.0, reynolds=5e5, turbulence="SpalartAllmaras", nu_tilda_ratio=5.0)
    assert five.nu_tilda == pytest.approx(5.0 / 5e5)
    with pytest.raises(InputError, match="nu_tilda_ratio"):
        OpenFOAMEvaluator(inlet_angle=40.0, nu_tilda_ratio=0.0)


def test_the_warm_start_signature_holds_every_setting_of_the_answer(passages, monkeypatch):
    from warp_opt.evaluate.openfoam import dictionaries, evaluator

    monkeypatch.setattr(evaluator, "openfoam_version", lambda: "Using: OpenFOAM- (1912)")
    mesh, geometry = passages["base"]

    def signature(**options):
        ev = OpenFOAMEvaluator(inlet_angle=40.0, **options)
        return ev.signature(mesh, ev.physics(mesh, geometry))

    base = signature()
    assert signature() == base
    for options in ({"residual_tolerance": 1e-4}, {"loss_tolerance": 1e-3}, {"turbulence": "SpalartAllmaras"},
                    {"intensity": 0.05}, {"length_scale": 0.01}, {"reynolds": 2e5}, {"max_iterations": 2000}):
        assert signature(**options) != base, options
    monkeypatch.setitem(dictionaries.COLD_SOLUTION, "relaxation", 0.8)            # relaxation
    assert signature() != base
    monkeypatch.setitem(dictionaries.COLD_SOLUTION, "relaxation", 0.9)
    assert signature() == base
    monkeypatch.setattr(evaluator, "fv_schemes", lambda t: "div(phi,U) Gauss upwind;")   # schemes
    assert signature() != base
    monkeypatch.undo()
    monkeypatch.setattr(evaluator, "openfoam_version", lambda: "Using: OpenFOAM-10")       # another version
    assert signature() != base


# -- the measurement planes -------------------------------------------------------------------
def test_mixed_out_of_a_uniform_profile_is_itself():
    from warp_opt.evaluate.openfoam.planes import mass_averaged, mixed_out

    y = np.linspace(0.3, 1.1, 41)
    a = math.radians(20.0)
    m = mixed_out(y, np.full_like(y, math.cos(a)), np.full_like(y, math.sin(a)), np.full_like(y, 0.2))
    assert m["angle_deg"] == pytest.approx(20.0) and m["p"] == pytest.approx(0.2)
    assert m["p0"] == pytest.approx(0.7) and m["pitch"] == pytest.approx(0.8)
    w = mass_averaged(y, np.full_like(y, math.cos(a)), np.full_like(y, math.sin(a)), np.full_like(y, 0.2))
    assert w["angle_deg"] == pytest.approx(20.0) and w["p0"] == pytest.approx(0.7)


def test_mixed_out_of_a_wake_against_its_integrals():
    """A cosine-squared wake in u, a uniform v and p: the mixed-out state from the closed-form
    integrals of the profile; mixing loses total pressure (mixed-out below mass-averaged)."""
    from warp_opt.evaluate.openfoam.planes import mass_averaged, mixed_out

    s, d, w, v0, p = 0.8, 0.3, 0.2, 0.15, -0.1
    y = np.linspace(0.0, s, 4001)
    u = 0.7 * (1 - d * np.where(np.abs(y - 0.4) < w / 2, np.cos(np.pi * (y - 0.4) / w) ** 2, 0.0))
    m = mixed_out(y, u, np.full_like(y, v0), np.full_like(y, p))
    # int u = 0.7 (s - d w / 2); int u^2 = 0.49 (s - d w + 3 d^2 w / 8)
    iu, iuu = 0.7 * (s - d * w / 2), 0.49 * (s - d * w + 3 * d * d * w / 8)
    um, vm = iu / s, v0                              # int u v = v0 int u
    pm = (iuu + p * s - iu * um) / s
    assert m["u"] == pytest.approx(um, rel=1e-6) and m["v"] == pytest.approx(vm, rel=1e-6)
    assert m["p"] == pytest.approx(pm, rel=1e-5, abs=1e-7)
    assert m["p0"] == pytest.approx(pm + 0.5 * (um ** 2 + vm ** 2), rel=1e-5)
    assert m["angle_deg"] == pytest.approx(math.degrees(math.atan2(vm, um)), abs=1e-6)
    assert m["p0"] < mass_averaged(y, u, np.full_like(y, v0), np.full_like(y, p))["p0"]


def test_planes_outside_or_near_the_boundaries_move_inside_with_a_warning():
    from warp_opt.evaluate.openfoam.planes import place_planes

    pts = np.array([[-1.0, 0.0], [0.0, 0.0], [0.8, 0.0], [1.3, 0.0], [1.0, 0.3]])
    blade, inlet, outlet = [1, 2, 4], [0], [3]        # axial chord 1, LE at 0, TE at 1, outlet at 1.3
    x1, x2, cax, warnings = place_planes(pts, blade, inlet, outlet, 0.5, 1.0)
    assert cax == pytest.approx(1.0) and x1 == pytest.approx(-0.5)
    assert x2 == pytest.approx(1.1) and len(warnings) == 1 and "outside the domain" in warnings[0]
    x1, x2, _, warnings = place_planes(pts, blade, inlet, outlet, 0.9, 0.2)
    assert x1 == pytest.approx(-0.8) and x2 == pytest.approx(1.1)   # 0.9 -> 0.8 ahead, 0.2 -> 0.1 behind
    assert len(warnings) == 2 and "within 0.2 axial chord" in warnings[0]


def test_a_face_plane_of_a_uniform_flow_is_that_flow(passages):
    """Uniform velocity and pressure, the face fluxes of it: one pitch of area, the inlet's mass flow,
    the mixed-out and mass-averaged states equal to the flow, on planes at any position."""
    from warp_opt.evaluate.openfoam.planes import face_plane
    from warp_opt.evaluate.openfoam.polymesh import cell_blocks
    from warp_opt.evaluate.potential_solver import periodic_pair

    mesh, _ = passages["base"]
    poly = passage_polymesh(mesh)
    pts, depth = poly.points[:, :2], poly.points[poly.n_nodes_2d, 2]
    a = math.radians(38.0)
    w = np.array([math.cos(a), math.sin(a)])

    def phi(edges):          # U . S per face, S out of the owner (right of tail -> head), times the depth
        d = pts[edges[:, 1]] - pts[edges[:, 0]]
        return (d[:, 1] * w[0] - d[:, 0] * w[1]) * depth

    centres = np.concatenate([mesh.points[b].mean(axis=1) for b in cell_blocks(mesh)])
    u = np.tile([w[0], w[1], 0.0], (poly.n_cells, 1))
    p = np.full(poly.n_cells, 0.25)
    lower, upper = (q.name for q in poly.patches if q.type == "cyclic")
    _, _, pitch = periodic_pair(mesh)
    for x, band in ((-0.6, 0.0), (-0.2, 0.0), (1.2, 0.0), (1.7, 0.0), (-0.6, 0.19), (1.4, 0.19)):
        # ahead of the blade row and behind it; one staircase and a band of them
        plane = face_plane(poly, centres, phi(poly.internal[:, :2]), phi(poly.patch(lower).edges),
                           phi(poly.patch(upper).edges), u, p, x, lower, upper, band=band)
        assert plane.area == pytest.approx([pitch, 0.0], abs=1e-9)
        assert plane.mass_flow == pytest.approx(pitch * w[0], rel=1e-9)
        m = plane.mixed_out()
        assert m["angle_deg"] == pytest.approx(38.0, abs=1e-7) and m["p"] == pytest.approx(0.25, abs=1e-9)
        assert m["p0"] == pytest.approx(0.75, abs=1e-9) and plane.mass_averaged()["p0"] == pytest.approx(0.75)


def test_a_wake_read_on_a_band_of_planes_does_not_depend_on_where_the_staircase_falls(passages):
    """A periodic Gaussian wake, u(y) (divergence free, its exact face fluxes), swept through the
    wake region of one triangulation: one staircase's mixed-out total pressure wanders with x by
    about half the profile's mixing loss (its faces' interpolated values are off by a fraction of
    their cells' difference); the band's average by less than a quarter of it."""
    from warp_opt.evaluate.openfoam.planes import BAND, face_plane, mass_averaged, mixed_out, plane_band
    from warp_opt.evaluate.openfoam.polymesh import cell_blocks
    from warp_opt.evaluate.potential_solver import periodic_pair

    mesh, _ = passages["base"]
    poly = passage_polymesh(mesh)
    pts, depth = poly.points[:, :2], poly.points[poly.n_nodes_2d, 2]
    _, _, pitch = periodic_pair(mesh)

    def velocity(xy):
        t = ((xy[..., 1] - 0.1) / pitch) % 1.0 - 0.5
        u = 1.0 - 0.4 * np.exp(-(t * pitch / 0.1) ** 2)
        return np.stack([u, np.full_like(u, 0.2)], -1)

    def phi(edges):          # int U . n along the face (Gauss-Legendre), times the depth
        a, b = pts[edges[:, 0]], pts[edges[:, 1]]
        d = b - a
        nodes, weights = np.polynomial.legendre.leggauss(6)
        w = sum(q / 2 * velocity(a + (t + 1) / 2 * d) for t, q in zip(nodes, weights))
        return (d[:, 1] * w[:, 0] - d[:, 0] * w[:, 1]) * depth

    centres = np.concatenate([mesh.points[b].mean(axis=1) for b in cell_blocks(mesh)])
    u = np.c_[velocity(centres), np.zeros(len(centres))]
    p = np.zeros(poly.n_cells)
    lower, upper = (q.name for q in poly.patches if q.type == "cyclic")
    fluxes = (phi(poly.internal[:, :2]), phi(poly.patch(lower).edges), phi(poly.patch(upper).edges))
    y = np.linspace(0.0, pitch, 4001)
    w = velocity(np.c_[np.zeros_like(y), y])
    exact = mixed_out(y, w[:, 0], w[:, 1], 0 * y)
    mixing = mass_averaged(y, w[:, 0], w[:, 1], 0 * y)["p0"] - exact["p0"]
    xb = mesh.points[mesh.group("blade").nodes, 0]
    cax, x_te = float(xb.max() - xb.min()), float(xb.max())
    last = float(centres[poly.patch("outlet").cells, 0].min())
    errors = {"staircase": [], "band": []}
    for x in np.linspace(x_te + 0.3 * cax, last - 0.05 * cax, 9):
        band = plane_band(poly, centres, x, BAND * cax)
        assert 0.0 < band <= BAND * cax and x + band <= last + 1e-12
        for kind, h in (("staircase", 0.0), ("band", band)):
            plane = face_plane(poly, centres, *fluxes, u, p, x, lower, upper, band=h)
            assert plane.mass_flow == pytest.approx(exact["mass_flow"], rel=1e-6)   # every plane: all of it
            assert plane.area == pytest.approx([pitch, 0.0], abs=1e-9)
            errors[kind].append(plane.mixed_out()["p0"] - exact["p0"])
    # the staircase's wanders by half the mixing loss (0.52 here), the band's by a fifth (0.19,
    # what is left: this coarse mesh's interpolation error growing with its cells downstream)
    assert np.ptp(errors["staircase"]) > 0.4 * mixing
    assert np.ptp(errors["band"]) < 0.25 * mixing and np.abs(errors["band"]).max() < 0.35 * mixing


def test_a_y_plus_wall_layer_is_sized_by_the_flat_plate_at_the_case_reynolds_number(tmp_path):
    from warp_opt.meshing.passage import check_boundary_layer, flat_plate_first_height

    # c_f = 0.026 Re^(-1/7) = 0.003988 at Re 5e5: u_tau = 0.04466, nu = 2e-6, the centre at y+ 1
    assert flat_plate_first_height(1.0, 5e5) == pytest.approx(2 * 2e-6 / 0.044655, rel=1e-3)
    bl = check_boundary_layer({"y_plus": 1}, reynolds=5e5)
    assert bl["first_height"] == pytest.approx(8.96e-5, rel=2e-3) and bl["quads"] and bl["ratio"] == 1.2
    assert bl["thickness"] == pytest.approx(0.37 * 5e5 ** -0.2) and bl["reynolds"] == 5e5
    low = check_boundary_layer({"y_plus": 1, "reynolds": 2.45e5}, reynolds=5e5)    # the table's own wins
    assert low["first_height"] > bl["first_height"] and low["reynolds"] == 2.45e5
    assert check_boundary_layer({"y_plus": 2}, reynolds=5e5)["first_height"] == pytest.approx(2 * bl["first_height"])
    with pytest.raises(InputError, match="unknown key"):
        check_boundary_layer({"y_plus": 1, "first_height": 1e-4})
    with pytest.raises(InputError, match="y_plus must be a positive"):
        check_boundary_layer({"y_plus": 0})
    # from a case: the [evaluator] table's Reynolds number sizes the layer, quadrilaterals on the blade
    from warp_opt.cases import base_geometry, base_mesh, load_case
    from warp_opt.evaluate.openfoam import wall_warnings

    text = CASE.format(design="").replace("n_points = 300", "n_points = 300\nboundary_layer = { y_plus = 1 }")
    (tmp_path / "yplus.toml").write_text(text + '\n[evaluator]\nname = "openfoam"\ninlet_angle = 40.0\n'
                                                'reynolds = 2.45e5\n')
    case = load_case(tmp_path / "yplus.toml")
    mesh = base_mesh(case, base_geometry(case))
    assert mesh.info["meshing"]["boundary_layer"]["reynolds"] == 2.45e5
    assert wall_warnings(mesh, 2.5) == []
    assert "y+ reaches 6.0" in " ".join(wall_warnings(mesh, 6.0))
    bare = load_case(tmp_path / "yplus.toml")
    bare.tables["mesh"]["boundary_layer"] = None
    assert "no quadrilateral wall layer" in wall_warnings(base_mesh(bare, base_geometry(bare)), 1.0)[0]


def test_transition_model_fields_and_inflow_decay(passages, tmp_path):
    from warp_opt.evaluate.openfoam.dictionaries import Physics, fv_schemes, initial_fields
    from warp_opt.evaluate.openfoam.evaluator import approach_length

    lm = Physics(40.0, reynolds=2.45e5, turbulence="kOmegaSSTLM", intensity=0.02)
    assert lm.solved == ("Ux", "Uy", "p", "k", "omega", "ReThetat", "gammaInt")
    # Langtry & Menter's correlation at Tu 2 %: 331.5 (2 - 0.5658)^-0.671; at 1 %: 1173.51 - 589.428 + 0.2196
    assert lm.re_theta_t == pytest.approx(331.5 * 1.4342 ** -0.671, rel=1e-4)
    assert Physics(40.0, intensity=0.01).re_theta_t == pytest.approx(584.30, abs=0.01)
    fields = initial_fields(lm, ())
    assert {"ReThetat", "gammaInt", "k", "omega"} <= set(fields)
    assert f"uniform {lm.re_theta_t:.10g}" in fields["ReThetat"]
    assert "div(phi,gammaInt) bounded Gauss upwind" in fv_schemes("kOmegaSSTLM")
    # the leading-edge intensity: the inlet omega is the one whose decay reaches it
    mesh, geometry = passages["base"]
    ev = OpenFOAMEvaluator(inlet_angle=40.0, turbulence="kOmegaSSTLM", intensity=0.03, intensity_leading_edge=0.01)
    physics = ev.physics(mesh, geometry)
    assert physics.intensity_after(approach_length(mesh, 40.0)) == pytest.approx(0.01, rel=1e-9)
    default = OpenFOAMEvaluator(inlet_angle=40.0).physics(mesh, geometry)
    assert default.omega == pytest.approx(math.sqrt(1.5 * 0.02 ** 2) / (0.09 ** 0.25 * 0.02 * default.chord))
    with pytest.raises(InputError, match="intensity_leading_edge"):
        OpenFOAMEvaluator(inlet_angle=40.0, intensity=0.02, intensity_leading_edge=0.03)


@needs_openfoam
def test_a_failed_warm_start_is_answered_cold_from_a_cold_case(solved, passages, monkeypatch):
    """The warm attempt fails (made to, after leaving a time directory behind): the retry runs on a case
    with nothing of it, and the answer says so."""
    import shutil

    from warp_opt.evaluate.openfoam import evaluator
    from warp_opt.evaluate.openfoam.run import History, RunResult

    real, seen = evaluator.run_solver, []

    def failing_first(case_dir, *args, **kwargs):
        if not seen:
            seen.append(sorted(p.name for p in (case_dir / "0").iterdir()))
            shutil.copytree(case_dir / "0", case_dir / "40")
            return RunResult(40, False, History(), 0.1, "diverged: made to")
        seen.append(sorted(p.name for p in (case_dir / "0").iterdir()) + sorted(
            p.name for p in case_dir.iterdir() if p.is_dir()))
        return real(case_dir, *args, **kwargs)

    monkeypatch.setattr(evaluator, "run_solver", failing_first)
    mesh, geometry = passages["design"]
    result = solved["evaluator"].evaluate(mesh, geometry, {"prepared": solved["prepared"]}).info
    assert "phi" in seen[0]                                  # the warm attempt had the base fluxes
    assert "phi" not in seen[1] and "40" not in seen[1]      # the cold one has none of it
    assert result["answered_by"] == "cold" and result["warm_start"] is False and result["warm_start_failed"]
    cold = solved["design", "cold"]
    assert result["loss_coefficient"] == pytest.approx(cold["loss_coefficient"], rel=1e-3)
