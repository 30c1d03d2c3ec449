"""The plotting module: figures are drawn on Figure objects (the user's pyplot backend is never
switched) and written atomically; mixed meshes are drawn per cell."""
import matplotlib
import numpy as np

from warp_opt import plotting
from warp_opt.mesh.model import Mesh


def _prism_column():
    """Two triangular prisms stacked in z (a wall layer's column), one cell block."""
    base = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    pts = np.vstack([np.c_[base, np.full(3, z)] for z in (0.0, 0.1, 0.3)])
    cells = np.array([[0, 1, 2, 3, 4, 5], [3, 4, 5, 6, 7, 8]])
    return Mesh(pts, {"wedge": cells})


def test_a_planar_cut_of_prisms_is_coloured_by_their_cells(tmp_path):
    mesh = _prism_column()
    polys, owners, _ = plotting._cut_polygons(mesh, 2, 0.2)      # through the upper prism only
    assert len(polys) > 0 and set(owners.tolist()) == {1}
    backend = matplotlib.get_backend()
    out = plotting.planar_cut(mesh, np.array([0.3, 0.9]), "z", 0.2, tmp_path / "cut.png")
    assert out.stat().st_size > 0 and matplotlib.get_backend() == backend
    assert [p.name for p in tmp_path.iterdir()] == ["cut.png"]      # no temporary left behind
