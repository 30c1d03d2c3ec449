"""Mixed elements: corner-based quality, inversion, and every format keeping the cell types."""
from pathlib import Path

import numpy as np
import pytest

from warp_opt.errors import InputError
from warp_opt.io import read_mesh, write_mesh
from warp_opt.mesh import Mesh
from warp_opt.mesh.cells import CORNERS, corner_quality, corner_simplices, reduce_min

DATA = Path(__file__).parent / "data"
QUAD = DATA / "viscous_naca_quad.msh"

IDEAL = {
    "triangle": np.array([[0, 0], [1, 0], [0.5, np.sqrt(3) / 2]]),
    "quad": np.array([[0, 0], [1, 0], [1, 1], [0, 1]]),
    "tetra": np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0], [0.5, np.sqrt(3) / 6, np.sqrt(2 / 3)]]),
    "wedge": np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0], [0, 0, 1], [1, 0, 1], [0.5, np.sqrt(3) / 2, 1]]),
    "pyramid": np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, np.sqrt(0.5)]]),
    "hexahedron": np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]),
}


def cell_quality(kind, points):
    conn = np.arange(len(points))[None, :]
    simp, owner, k = corner_simplices({kind: conn})
    return reduce_min(corner_quality(np.asarray(points, float), simp, k), owner, 1)[0]


@pytest.mark.parametrize("kind", list(IDEAL))
def test_the_ideal_cell_has_quality_one_under_any_rigid_motion_and_scaling(kind):
    p = IDEAL[kind].astype(float)
    assert cell_quality(kind, p) == pytest.approx(1.0, abs=1e-12)
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(p.shape[1], p.shape[1])))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    assert cell_quality(kind, 3.7 * p @ q.T + 0.4) == pytest.approx(1.0, abs=1e-12)
    stretched = p * np.r_[1.0, 0.2, 1.0][: p.shape[1]]
    assert 0 < cell_quality(kind, stretched) < 0.9


def test_a_quad_with_a_reflex_corner_is_inverted_though_its_area_is_positive():
    dart = np.array([[0, 0], [2, 1], [0, 2], [0.8, 1.0]])     # corner 3 reflex
    shoelace = 0.5 * sum(dart[i, 0] * dart[(i + 1) % 4, 1] - dart[(i + 1) % 4, 0] * dart[i, 1] for i in range(4))
    assert shoelace > 0
    assert cell_quality("quad", dart) <= 0
    assert cell_quality("quad", np.array([[0, 0], [2, 0], [2, 1], [0, 1]])) == pytest.approx(0.8)  # 2 ab / (a^2 + b^2)


def test_pyramid_apex_is_judged_by_the_tetrahedra_of_both_base_diagonals():
    p = IDEAL["pyramid"].copy()
    tets = {tuple(sorted(c)) for c in CORNERS["pyramid"].tolist()}
    assert tets == {(0, 1, 2, 4), (0, 2, 3, 4), (0, 1, 3, 4), (1, 2, 3, 4)}
    oblique = p.copy()
    oblique[4] = [1.6, 0.5, 0.3]    # apex beyond an edge but above the base: a valid oblique pyramid
    assert cell_quality("pyramid", oblique) > 0
    folded = p.copy()
    folded[2, 2] = 1.5              # a base corner lifted far above the apex
    simp, owner, k = corner_simplices({"pyramid": np.arange(5)[None, :]})
    vol = np.linalg.det(np.stack([folded[simp[:, j]] - folded[simp[:, 0]] for j in (1, 2, 3)], axis=2))
    # the tetrahedra of the diagonal 0-2 fold, those of 1-3 do not: one diagonal alone would miss it
    assert (vol > 0).sum() == 2 and cell_quality("pyramid", folded) <= 0
    below = p.copy()
    below[4, 2] = -0.1               # the apex through the base
    assert cell_quality("pyramid", below) <= 0


def test_quad_mesh_reads_with_its_cell_types_and_round_trips(tmp_path):
    mesh = read_mesh(QUAD)
    assert mesh.is_mixed and set(mesh.cell_types()) == {"triangle", "quad"}
    assert mesh.topology.overlapping_facets(mesh.points) == 0
    for ext in ("msh", "su2", "vtu", "mesh"):
        out = tmp_path / f"copy.{ext}"
        write_mesh(out, mesh)
        again = read_mesh(out)
        assert again.cell_types() == mesh.cell_types(), ext
        assert np.array_equal(again.points, mesh.points), ext
        for (t, a), (u, b) in zip(mesh.blocks.items(), again.blocks.items()):
            assert t == u and np.array_equal(a, b), ext
        if ext != "vtu":
            assert sorted(again.groups) == sorted(mesh.groups) if ext != "mesh" else len(again.groups) == len(mesh.groups)


def test_bad_cells_are_one_clear_error():
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    with pytest.raises(InputError, match="unsupported cell type"):
        Mesh(pts, {"polygon": np.array([[0, 1, 2, 3]])})
    with pytest.raises(InputError, match="mixes dimensions"):
        Mesh(pts, {"triangle": np.array([[0, 1, 2]]), "tetra": np.array([[0, 1, 2, 3]])})
