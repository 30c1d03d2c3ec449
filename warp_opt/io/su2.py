"""SU2 native mesh (.su2), read and written here: meshio replaces marker names by numbers.

Kept: NDIME, the elements of NELEM, the points of NPOIN, and every marker (MARKER_TAG /
MARKER_ELEMS) as a boundary group of that name.  Element and point lines may carry a
trailing index, which is ignored: point i is the i-th line.  "%" starts a comment.
"""
from __future__ import annotations

import numpy as np

from warp_opt.errors import InputError
from warp_opt.io.build import FACET, build_mesh, runs
from warp_opt.io.text import Lines, read_lines
from warp_opt.mesh.model import Mesh
from warp_opt.util.atomic import atomic_write

# VTK cell type -> (meshio name, nodes per element)
_TYPES = {3: ("line", 2), 5: ("triangle", 3), 9: ("quad", 4), 10: ("tetra", 4),
          12: ("hexahedron", 8), 13: ("wedge", 6), 14: ("pyramid", 5)}
_VTK = {name: vtk for vtk, (name, _) in _TYPES.items()}


def read(path: str) -> Mesh:
    cur = read_lines(path, comment="%")
    dim, points, blocks = None, None, []
    while not cur.done():
        key, value = _keyword(cur)
        if key == "NDIME":
            dim = _int(cur, value, "NDIME")
            if dim not in (2, 3):
                raise cur.error(f"NDIME must be 2 or 3, got {dim}")
        elif key == "NELEM":
            blocks += _elements(cur, _int(cur, value, "NELEM"), "an element of NELEM", ())
        elif key == "NPOIN":
            if dim is None:
                raise cur.error("NPOIN before NDIME")
            n = _int(cur, value, "NPOIN")  # "NPOIN= N M": M counts the domain points of a partition
            rows = cur.rows(n, f"a point of NPOIN= {n}: {dim} coordinates [index]", float, {dim, dim + 1})
            points = np.array([r[:dim] for r in rows]).reshape(n, dim)
        elif key == "NMARK":
            for _ in range(_int(cur, value, "NMARK")):
                name = _expect(cur, "MARKER_TAG")
                n = _int(cur, _expect(cur, "MARKER_ELEMS"), "MARKER_ELEMS")
                blocks += _elements(cur, n, f"an element of marker '{name}'", (name,))
        # other keywords (e.g. NZONE) carry nothing a single-zone mesh needs
    if points is None or not blocks:
        raise InputError(f"{path}: not a complete SU2 mesh (NDIME, NELEM and NPOIN are needed)")
    return build_mesh(path, points, blocks)


def _keyword(cur: Lines) -> tuple[str, str]:
    line = cur.next("a keyword")
    key, sep, value = line.partition("=")
    if not sep:
        raise cur.error(f"expected a keyword such as NPOIN=, got '{line[:80]}'")
    return key.strip().upper(), value.strip()


def _expect(cur: Lines, keyword: str) -> str:
    key, value = _keyword(cur)
    if key != keyword:
        raise cur.error(f"expected {keyword}=, got {key}=")
    return value


def _int(cur: Lines, value: str, keyword: str) -> int:
    try:
        return int(value.split()[0])
    except (ValueError, IndexError):
        raise cur.error(f"{keyword}= needs a number, got '{value[:80]}'") from None


def _elements(cur: Lines, n: int, what: str, names: tuple) -> list:
    """n element lines "type node... [index]" -> blocks [(cell type, (k, nodes) array, names)]."""
    start = cur.pos
    rows = cur.rows(n, what, int)
    types = []
    for at, r in enumerate(rows, start):
        if not r or r[0] not in _TYPES or len(r) - 1 - _TYPES[r[0]][1] not in (0, 1):
            raise cur.error(f"expected {what}: a known VTK type and its nodes", at)
        types.append(r[0])
    return [(_TYPES[t][0], np.array([r[1:1 + _TYPES[t][1]] for r in rows[s]], np.int64), names)
            for t, s in runs(types)]


def write(path: str, mesh: Mesh, point_data=None, cell_data=None) -> None:
    """Write NDIME, NELEM, NPOIN (with indices, as SU2 writes them) and one marker per group."""
    if point_data or cell_data:
        raise InputError(f"cannot write '{path}': .su2 output holds no point or cell data; use .vtu")
    d, m, n = mesh.dim, mesh.n_cells, mesh.n_nodes
    with atomic_write(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(f"NDIME= {d}\nNELEM= {m}\n")
        start = 0
        for kind, conn in mesh.blocks.items():
            np.savetxt(f, np.column_stack([np.full(len(conn), _VTK[kind]), conn,
                                           np.arange(start, start + len(conn))]), fmt="%d")
            start += len(conn)
        f.write(f"NPOIN= {n}\n")
        np.savetxt(f, np.column_stack([mesh.points, np.arange(n)]), fmt=["%.17g"] * d + ["%d"])
        f.write(f"NMARK= {len(mesh.groups)}\n")
        for g in mesh.groups.values():
            f.write(f"MARKER_TAG= {g.name}\nMARKER_ELEMS= {len(g.facets) + len(g.quads)}\n")
            np.savetxt(f, np.column_stack([np.full(len(g.facets), _VTK[FACET[d]]), g.facets]), fmt="%d")
            if len(g.quads):
                np.savetxt(f, np.column_stack([np.full(len(g.quads), _VTK["quad"]), g.quads]), fmt="%d")
