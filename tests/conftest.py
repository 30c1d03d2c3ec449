"""Fixtures: the real meshes in tests/data (read only; provenance in tests/data/README.md) and small made-up ones."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent / "data"
NACA = DATA / "naca0012_inv.su2"
ELBOW = DATA / "elbow2.mesh"


@pytest.fixture(scope="session")
def naca_mesh():
    from warp_opt.io import read_mesh
    return read_mesh(NACA)


def structured_square(n: int = 8, jitter: float = 0.0, seed: int = 0):
    """A unit square of 2 n^2 triangles (groups: bottom, right, top, left), optionally jittered."""
    from warp_opt.mesh.model import BoundaryGroup, Mesh
    xs = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    pts = np.c_[X.ravel(), Y.ravel()]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    cells = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    if jitter:
        rng = np.random.default_rng(seed)
        inner = (pts > 0).all(1) & (pts < 1).all(1)
        pts[inner] += rng.uniform(-jitter, jitter, (inner.sum(), 2)) / n
    groups = {
        "bottom": BoundaryGroup("bottom", np.c_[idx[:-1, 0], idx[1:, 0]]),
        "right": BoundaryGroup("right", np.c_[idx[n, :-1], idx[n, 1:]]),
        "top": BoundaryGroup("top", np.c_[idx[1:, n], idx[:-1, n]]),
        "left": BoundaryGroup("left", np.c_[idx[0, 1:], idx[0, :-1]]),
    }
    return Mesh(pts, cells, groups)


def structured_cube(n: int = 4):
    """A unit cube of 6 n^3 tetrahedra (Kuhn subdivision), one group 'boundary'."""
    from warp_opt.mesh.model import Mesh
    xs = np.linspace(0.0, 1.0, n + 1)
    X, Y, Z = np.meshgrid(xs, xs, xs, indexing="ij")
    pts = np.c_[X.ravel(), Y.ravel(), Z.ravel()]
    idx = np.arange((n + 1) ** 3).reshape(n + 1, n + 1, n + 1)
    cells = []
    perms = [(0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)]
    for i in range(n):
        for j in range(n):
            for k in range(n):
                for p in perms:
                    v = np.array([i, j, k])
                    tet = [idx[tuple(v)]]
                    for axis in p:
                        v = v.copy()
                        v[axis] += 1
                        tet.append(idx[tuple(v)])
                    cells.append(tet)
    return Mesh(pts, np.array(cells))
