"""The morphing engine: the paper's qualitative results and the invariants users rely on."""
import numpy as np
import pytest

from conftest import structured_square
from warp_opt import BoundaryMotion, Displace, Mesh, Morpher, Rotate, Translate
from warp_opt.mesh.model import signed_volumes
from warp_opt.mesh.quality import mean_ratio
from warp_opt.morph.driver import PAPER_LITERAL


def star_mesh(vertices):
    """One interior node at the origin surrounded by the given polygon (counter-clockwise)."""
    v = np.asarray(vertices, float)
    n = len(v)
    pts = np.vstack([[0.0, 0.0], v])
    cells = np.array([[0, 1 + k, 1 + (k + 1) % n] for k in range(n)])
    return Mesh(pts, cells)


# The paper's Fig. 1 (right): a chevron whose vertex centroid lies outside the kernel.
CHEVRON = [[-0.866025, -0.5], [5.196152, -3.0], [0.5, 0.0], [5.196152, 3.0], [-0.866025, 0.5]]
# A valid star with a thin triangle whose opposite edge is nearer than r_min.
THIN = [[1.071, 1.216], [-1.511, 1.267], [-2.744, -0.441], [-1.679, -2.325], [-0.676, -1.577],
        [-0.808, -1.985], [-0.293, -1.617]]


def one_sweep(mesh, **options):
    options.setdefault("anchor", False)
    x, _ = Morpher(mesh, predictor=False, **options).smooth(mesh.points, sweeps=1)
    return signed_volumes(x, mesh.cells)


def test_plain_laplacian_inverts_the_chevron_and_the_constrained_one_does_not():
    mesh = star_mesh(CHEVRON)
    assert (one_sweep(mesh, method="laplace") <= 0).sum() >= 1
    assert (one_sweep(mesh, method="constrained", **PAPER_LITERAL, check=False) > 0).all()
    assert (one_sweep(mesh, method="constrained") > 0).all()


def test_eq8_check_saves_a_thin_triangle_that_eqs_3_4_alone_invert():
    mesh = star_mesh(THIN)
    assert (one_sweep(mesh, **PAPER_LITERAL, check=False) <= 0).any()
    assert (one_sweep(mesh, **PAPER_LITERAL, check=True) > 0).all()


def test_collapsed_shortest_edge_does_not_freeze_the_vertex():
    # node 40 of a 8x8 square pushed onto its neighbour 41: r_min = 0 (eq. 4)
    mesh = structured_square(8)
    x = mesh.points.copy()
    x[40] = x[41]
    literal, h1 = Morpher(mesh, predictor=False, **PAPER_LITERAL, max_sweeps=200).smooth(x)
    ours, h2 = Morpher(mesh, predictor=False, max_sweeps=200).smooth(x)
    assert h1[-1] > 0, "taken literally, eq. (4) freezes both ends of the collapsed edge"
    assert h2[-1] == 0 and (signed_volumes(ours, mesh.cells) > 0).all()
    np.testing.assert_allclose(ours, mesh.points, atol=1e-2)


@pytest.mark.parametrize("method", ["constrained", "laplace", "smart"])
def test_zero_displacement_returns_the_mesh_unchanged(naca_mesh, method):
    air = naca_mesh.group("airfoil").nodes
    for motion in (BoundaryMotion(), BoundaryMotion([Translate(air, np.zeros(2))]),
                   BoundaryMotion([Displace(air, np.zeros((len(air), 2)))])):
        r = Morpher(naca_mesh, method=method).morph(motion)
        assert np.array_equal(r.mesh.points, naca_mesh.points)
        assert r.report.valid and r.report.inverted == 0


def _rotation_displacement(mesh, deg):
    air = mesh.group("airfoil").nodes
    x1 = BoundaryMotion([Rotate(air, deg, np.array([0.25, 0.0]))]).positions(mesh.points, 1.0)
    return air, x1[air] - mesh.points[air]


def test_naca_rotation_by_15_degrees(naca_mesh):
    air = naca_mesh.group("airfoil").nodes
    r = Morpher(naca_mesh).morph(BoundaryMotion([Rotate(air, -15.0, np.array([0.25, 0.0]))]))
    rep = r.report
    assert rep.valid and rep.inverted == 0
    assert rep.inverted_prescribed > 0, "the motion alone folds the mesh"
    assert rep.quality["min"] >= 0.35 and rep.quality["mean"] >= 0.93
    assert rep.initial_quality["mean"] == pytest.approx(0.9625, abs=1e-4)
    assert rep.initial_quality["min"] == pytest.approx(0.558, abs=1e-3)
    # the blade really is where it was sent
    x1 = BoundaryMotion([Rotate(air, -15.0, np.array([0.25, 0.0]))]).positions(naca_mesh.points, 1.0)
    np.testing.assert_allclose(r.mesh.points[air], x1[air], atol=1e-13)
    assert (mean_ratio(r.mesh.points, r.mesh.cells) > 0.35).all()


def test_naca_rotation_30_and_half_chord_translation(naca_mesh):
    air = naca_mesh.group("airfoil").nodes
    motion = BoundaryMotion([Rotate(air, 30.0, np.array([0.25, 0.0])), Translate(air, np.array([0.5, 0.0]))])
    r = Morpher(naca_mesh).morph(motion)
    assert r.report.valid, r.report.reason
    assert (mean_ratio(r.mesh.points, r.mesh.cells) >= 0.01).all()


@pytest.mark.parametrize("supernodal", [False, True])
def test_equivariance_under_similarity(naca_mesh, monkeypatch, supernodal):
    """Also with the supernodal Cholesky (used from 10 000 unknowns), whose nested dissection
    cuts a rotated mesh along other lines: a different ordering, the same mesh to rounding."""
    if supernodal:
        from warp_opt.linalg.factor import Factor
        monkeypatch.setattr(Factor, "SUPERNODAL_FROM", 1)
    air, d = _rotation_displacement(naca_mesh, -15.0)
    base = Morpher(naca_mesh).morph(BoundaryMotion([Displace(air, d)])).mesh.points
    th, s, t = 0.7, 3.7, np.array([5.0, -2.0])
    for reflect in (False, True):
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        if reflect:
            rot = rot @ np.diag([1.0, -1.0])
        moved = Mesh(naca_mesh.points @ rot.T * s + t, naca_mesh.cells, naca_mesh.groups)
        r = Morpher(moved).morph(BoundaryMotion([Displace(air, d @ rot.T * s)]))
        scale = s * np.ptp(naca_mesh.points)
        assert np.abs(r.mesh.points - (base @ rot.T * s + t)).max() <= 1e-12 * scale


def test_continuity_in_the_displacement(naca_mesh):
    """Lipschitz in the displacement, up to the stopping tolerance (tol x the local edge length)."""
    air, d = _rotation_displacement(naca_mesh, -10.0)
    m = Morpher(naca_mesh)
    x0 = m.morph(BoundaryMotion([Displace(air, d)])).mesh.points
    e = naca_mesh.topology.edges
    near = np.isin(e, air).any(axis=1)
    h = np.linalg.norm(naca_mesh.points[e[near, 1]] - naca_mesh.points[e[near, 0]], axis=1).max()
    for eps in (1e-2, 1e-3, 1e-6):
        x1 = m.morph(BoundaryMotion([Displace(air, d * (1 + eps))])).mesh.points
        change = np.abs(x1 - x0).max()
        assert change <= 20 * eps * np.abs(d).max() + 10 * m.options.tol * h


def test_deterministic_and_setup_reused(naca_mesh):
    air, d = _rotation_displacement(naca_mesh, -10.0)
    m = Morpher(naca_mesh)
    a = m.morph(BoundaryMotion([Displace(air, d)]))
    b = m.morph(BoundaryMotion([Displace(air, d)]))
    assert m.setup_seconds > 0
    assert np.array_equal(a.mesh.points, b.mesh.points)
    assert a.mesh.topology is naca_mesh.topology
    assert len(m._setups) == 1


def test_report_counts_each_stage(naca_mesh):
    air = naca_mesh.group("airfoil").nodes
    rep = Morpher(naca_mesh).morph(BoundaryMotion([Rotate(air, -15.0, np.array([0.25, 0.0]))])).report
    assert rep.inverted_prescribed >= rep.inverted_predictor >= rep.inverted == 0
    assert rep.iterations > 0 and rep.seconds >= rep.setup_seconds > 0
    assert rep.inverted_history[-1] == 0


@pytest.mark.parametrize("seed", range(4))
def test_random_extreme_motions_are_valid_or_reported(naca_mesh, seed):
    """Never a tangled mesh reported as valid: validity is re-checked on the returned points."""
    rng = np.random.default_rng(seed)
    air = naca_mesh.group("airfoil").nodes
    motion = BoundaryMotion([Rotate(air, rng.uniform(-45, 45), rng.uniform(-0.5, 1.0, 2)),
                             Translate(air, rng.uniform(-1.5, 1.5, 2))])
    r = Morpher(naca_mesh).morph(motion)
    q = mean_ratio(r.mesh.points, r.mesh.cells)
    assert r.report.valid == bool((q >= 0.01).all())
    if not r.report.valid:
        assert r.report.reason


def test_plain_laplacian_and_no_predictor_are_worse(naca_mesh):
    """What each part contributes (the docs' comparison in miniature)."""
    air = naca_mesh.group("airfoil").nodes
    motion = BoundaryMotion([Rotate(air, -15.0, np.array([0.25, 0.0]))])
    ours = Morpher(naca_mesh).morph(motion).report
    plain = Morpher(naca_mesh, method="laplace", max_substeps=1).morph(motion).report
    assert ours.valid and ours.quality["min"] > plain.quality["min"]


def test_repair_raises_the_last_cells_above_the_threshold():
    """A valid mesh with one sliver below min_quality: the repair lifts it without inverting anything."""
    from warp_opt.mesh.quality import mean_ratio
    from warp_opt.morph.repair import repair
    mesh = structured_square(8)
    x = mesh.points.copy()
    # node 40 (0.5, 0.5) pushed almost onto the edge between nodes 30 and 39 (y = 0.375)
    x[40] = [0.45, 0.375 + 3e-4]
    q0 = mean_ratio(x, mesh.cells)
    assert (q0 > 0).all() and q0.min() < 0.01
    units = Morpher(mesh, predictor=False)._setup(np.zeros(0, dtype=np.int64))["units"]
    repair(x, mesh.cells, units, q0, 0.3)
    q = mean_ratio(x, mesh.cells)
    assert (q > 0).all() and q.min() >= 0.3
