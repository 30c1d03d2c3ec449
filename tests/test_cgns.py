"""CGNS/HDF5 (.cgns): round trips of 2D and 3D meshes (nodes, cells, named boundary groups,
periodic pairs), the SIDS tree other readers rely on, foreign layouts (vertex BCs, element
lists, MIXED sections, no BCs at all), refusals, and other readers opening what we write."""
import json
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import structured_cube, structured_square
from warp_opt.cli import main
from warp_opt.errors import InputError
from warp_opt.io import cgns, read_mesh, write_mesh
from warp_opt.mesh import BoundaryGroup, Mesh, PeriodicPair

DATA = Path(__file__).resolve().parent / "data"
NACA = DATA / "naca0012_inv.su2"


def _text(g) -> str:
    return bytes(g[" data"][()].astype(np.uint8)).decode()


def _label(g) -> str:
    return g.attrs["label"].decode()


def _assert_same(a: Mesh, b: Mesh) -> None:
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.cells, b.cells)
    assert list(a.groups) == list(b.groups)
    for name in a.groups:
        np.testing.assert_array_equal(a.groups[name].facets, b.groups[name].facets)


def test_naca_round_trip_keeps_nodes_cells_and_group_names(tmp_path):
    mesh = read_mesh(NACA)
    out = tmp_path / "naca.cgns"
    write_mesh(out, mesh)
    again = read_mesh(out)
    _assert_same(mesh, again)
    assert sorted(again.groups) == ["airfoil", "farfield"]
    with h5py.File(out, "r") as f:
        zone = f["Base/Zone1"]
        assert _label(f["Base"]) == "CGNSBase_t" and list(f["Base"][" data"][()]) == [2, 2]
        assert _label(zone) == "Zone_t" and _text(zone["ZoneType"]) == "Unstructured"
        assert zone[" data"][()].ravel().tolist() == [mesh.n_nodes, mesh.n_cells, 0]
        assert "CoordinateZ" not in zone["GridCoordinates"]
        np.testing.assert_array_equal(zone["GridCoordinates/CoordinateX/ data"][()], mesh.points[:, 0])
        # the volume section TRI_3 (5) numbered first, then one BAR_2 (3) section per group
        assert zone["GridElements"][" data"][()].tolist() == [5, 0]
        assert zone["GridElements/ElementRange/ data"][()].tolist() == [1, mesh.n_cells]
        first = mesh.n_cells + 1
        for name in ("airfoil", "farfield"):
            n = len(mesh.groups[name].facets)
            assert _label(zone[name]) == "Elements_t" and zone[name][" data"][()].tolist() == [3, 0]
            assert zone[f"{name}/ElementRange/ data"][()].tolist() == [first, first + n - 1]
            bc = zone[f"ZoneBC/{name}"]
            assert _label(bc) == "BC_t" and _text(bc) == "FamilySpecified"
            assert bc["PointRange/ data"][()].ravel().tolist() == [first, first + n - 1]
            assert _text(bc["GridLocation"]) == "EdgeCenter" and _text(bc["FamilyName"]) == name
            assert _label(f[f"Base/{name}"]) == "Family_t"
            first += n


def test_3d_tetra_round_trip_with_data_and_periodic_pairs(tmp_path):
    cube = structured_cube(3)
    pts = cube.points
    lo, hi = np.flatnonzero(pts[:, 0] == 0.0), np.flatnonzero(pts[:, 0] == 1.0)
    lo, hi = lo[np.lexsort(pts[lo, 1:].T)], hi[np.lexsort(pts[hi, 1:].T)]
    faces = cube.topology.boundary_facets
    side = {name: faces[np.all(np.isin(faces, nodes), axis=1)] for name, nodes in (("x0", lo), ("x1", hi))}
    rest = faces[~np.all(np.isin(faces, lo), axis=1) & ~np.all(np.isin(faces, hi), axis=1)]
    groups = {"x0": BoundaryGroup("x0", side["x0"]), "x1": BoundaryGroup("x1", side["x1"]),
              "walls": BoundaryGroup("walls", rest)}
    mesh = Mesh(pts, cube.cells, groups, [PeriodicPair(lo, hi, np.array([1.0, 0.0, 0.0]), "x0", "x1")])
    out = tmp_path / "cube.cgns"
    quality = np.linspace(0.0, 1.0, mesh.n_cells)
    write_mesh(out, mesh, point_data={"displacement": pts * 0.5}, cell_data={"quality": quality})
    again = read_mesh(out)
    _assert_same(mesh, again)
    assert len(again.periodic) == 1
    p = again.periodic[0]
    np.testing.assert_array_equal(p.lower, lo)
    np.testing.assert_array_equal(p.upper, hi)
    np.testing.assert_allclose(p.translation, [1.0, 0.0, 0.0], atol=1e-15)
    assert (p.lower_name, p.upper_name) == ("x0", "x1")
    with h5py.File(out, "r") as f:
        zone = f["Base/Zone1"]
        assert zone["GridElements"][" data"][()].tolist() == [10, 0]          # TETRA_4
        assert all(zone[g][" data"][()].tolist() == [5, 0] for g in groups)    # TRI_3 faces
        assert _text(zone["ZoneBC/walls/GridLocation"]) == "FaceCenter"
        np.testing.assert_array_equal(zone["FlowSolution/displacementZ/ data"][()], pts[:, 2] * 0.5)
        assert _text(zone["FlowSolutionCells/GridLocation"]) == "CellCenter"
        np.testing.assert_array_equal(zone["FlowSolutionCells/quality/ data"][()], quality)
        gc = zone["ZoneGridConnectivity/periodic_1"]
        assert _text(gc["GridConnectivityType"]) == "Abutting1to1" and _text(gc) == "Zone1"
    if shutil.which("cgnscheck"):           # the CGNS library accepts the periodic connection and the data
        run = subprocess.run(["cgnscheck", str(out)], capture_output=True, text=True, timeout=60)
        assert run.returncode == 0 and "ERROR" not in run.stdout + run.stderr, run.stdout
        assert "checking periodic property" in run.stdout


def test_morphed_naca_to_cgns_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "morphed.cgns"
    args = ["morph", str(NACA), "--rotate", "airfoil", "3", "0.25", "0", "--json"]
    assert main([*args, "--out", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["valid"] and report["output"] == str(out)
    assert main([*args, "--out", str(tmp_path / "morphed.su2")]) == 0
    capsys.readouterr()
    with h5py.File(out, "r") as f:
        bcs = f["Base/Zone1/ZoneBC"]
        assert sorted(bcs) == ["airfoil", "farfield"] and all(_label(bcs[k]) == "BC_t" for k in bcs)
        dx = f["Base/Zone1/FlowSolution/displacementX/ data"][()]
    morphed, base = read_mesh(out), read_mesh(NACA)
    assert morphed.n_nodes == base.n_nodes == 5233
    np.testing.assert_array_equal(morphed.points, read_mesh(tmp_path / "morphed.su2").points)
    np.testing.assert_array_equal(morphed.cells, base.cells)
    np.testing.assert_array_equal(dx, morphed.points[:, 0] - base.points[:, 0])
    assert np.abs(dx).max() > 1e-3                    # the airfoil did move


# -- files as other writers make them --------------------------------------------------------------
def _foreign(path, points, sections, bcs=(), cell_dim=2):
    """A CGNS tree written node by node: sections [(name, code, (k, n) 1-based rows or a MIXED
    stream, count, offsets)], bcs [(name, {child: (label, data)})]."""
    with h5py.File(path, "w") as f:
        base = cgns.node(f, "B", "CGNSBase_t", np.array([cell_dim, points.shape[1]], dtype=np.int32))
        zone = cgns.node(base, "fluid", "Zone_t", np.array([[len(points)], [1], [0]], dtype=np.int32))
        cgns.node(zone, "ZoneType", "ZoneType_t", cgns.chars("Unstructured"))
        grid = cgns.node(zone, "GridCoordinates", "GridCoordinates_t")
        for j in range(points.shape[1]):
            cgns.node(grid, "Coordinate" + "XYZ"[j], "DataArray_t", np.ascontiguousarray(points[:, j]))
        first = 1
        for name, code, conn, count, offsets in sections:
            s = cgns.node(zone, name, "Elements_t", np.array([code, 0], dtype=np.int32))
            cgns.node(s, "ElementRange", "IndexRange_t", np.array([first, first + count - 1], dtype=np.int32))
            cgns.node(s, "ElementConnectivity", "DataArray_t", np.asarray(conn, dtype=np.int32).ravel())
            if offsets is not None:
                cgns.node(s, "ElementStartOffset", "DataArray_t", np.asarray(offsets, dtype=np.int32))
            first += count
        if bcs:
            zbc = cgns.node(zone, "ZoneBC", "ZoneBC_t")
            for name, children in bcs:
                bc = cgns.node(zbc, name, "BC_t", cgns.chars("BCWall"))
                for child, (label, data) in children.items():
                    cgns.node(bc, child, label, data)


def _square_parts():
    sq = structured_square(2)
    return sq, sq.points, sq.cells + 1, {k: g.facets + 1 for k, g in sq.groups.items()}


def test_foreign_vertex_bcs_element_lists_and_unreferenced_sections(tmp_path):
    sq, pts, tri, facets = _square_parts()
    n = len(tri)
    bottom, right, top, left = (facets[k] for k in ("bottom", "right", "top", "left"))
    sections = [("cells", 5, tri, n, None), ("edges", 3, np.concatenate([bottom, right, top]), 3 * len(bottom), None),
                ("lefty", 3, left, len(left), None)]
    i32 = np.int32
    bcs = [("floor", {"PointList": ("IndexArray_t", np.unique(bottom).astype(i32)[:, None])}),     # Vertex
           ("east", {"PointList": ("IndexArray_t", (n + len(bottom) + np.arange(1, len(right) + 1)).astype(i32)[:, None]),
                     "GridLocation": ("GridLocation_t", cgns.chars("EdgeCenter"))}),
           ("roof", {"ElementRange": ("IndexRange_t", np.array([n + 2 * len(bottom) + 1, n + 3 * len(bottom)], i32))})]
    path = tmp_path / "foreign.cgns"
    _foreign(path, pts, sections, bcs)
    mesh = cgns.read(str(path))
    assert set(mesh.groups) == {"floor", "east", "roof", "lefty"}
    for name, ref in (("floor", "bottom"), ("east", "right"), ("roof", "top"), ("lefty", "left")):
        np.testing.assert_array_equal(mesh.groups[name].facets, sq.groups[ref].facets)
    np.testing.assert_array_equal(mesh.cells, sq.cells)


@pytest.mark.parametrize("offsets", [False, True])
def test_foreign_mixed_section(tmp_path, offsets):
    sq, pts, tri, facets = _square_parts()
    rows = [np.r_[5, t] for t in tri] + [np.r_[3, e] for e in facets["bottom"]]
    stream = np.concatenate(rows)
    start = np.r_[0, np.cumsum([len(r) for r in rows])] if offsets else None
    path = tmp_path / "mixed.cgns"
    _foreign(path, pts, [("all", 20, stream, len(rows), start)])
    mesh = cgns.read(str(path))
    np.testing.assert_array_equal(mesh.cells, sq.cells)
    assert list(mesh.groups) == ["all"]               # the section's facets, named after it
    np.testing.assert_array_equal(mesh.groups["all"].facets, sq.groups["bottom"].facets)


def test_foreign_vertex_bc_without_boundary_sections(tmp_path):
    sq, pts, tri, facets = _square_parts()
    left = np.unique(facets["left"]).astype(np.int32)[:, None]
    path = tmp_path / "nobnd.cgns"
    _foreign(path, pts, [("cells", 5, tri, len(tri), None)], [("west", {"PointList": ("IndexArray_t", left)})])
    mesh = cgns.read(str(path))
    assert list(mesh.groups) == ["west"]
    assert sorted(map(tuple, np.sort(mesh.groups["west"].facets, axis=1))) == \
        sorted(map(tuple, np.sort(sq.groups["left"].facets, axis=1)))


# -- refusals: one clear InputError, no file left behind -----------------------------------------
def test_refusals(tmp_path):
    sq, pts, tri, facets = _square_parts()
    cases = {}
    (tmp_path / "text.cgns").write_text("not hdf5")
    cases["text.cgns"] = "not a CGNS file"
    (tmp_path / "adf.cgns").write_bytes(b"@(#)ADF Database Version A02011>" + bytes(100))
    cases["adf.cgns"] = "adf2hdf"
    _foreign(tmp_path / "ngon.cgns", pts, [("cells", 22, tri, len(tri), None)])
    cases["ngon.cgns"] = "NGON_n"
    _foreign(tmp_path / "badnode.cgns", pts, [("cells", 5, tri + 100, len(tri), None)])
    cases["badnode.cgns"] = "refers to node"
    with h5py.File(tmp_path / "two.cgns", "w") as f:
        base = cgns.node(f, "B", "CGNSBase_t", np.array([2, 2], dtype=np.int32))
        for z in ("a", "b"):
            cgns.node(cgns.node(base, z, "Zone_t", np.zeros((3, 1), np.int32)), "ZoneType", "ZoneType_t",
                      cgns.chars("Unstructured"))
    cases["two.cgns"] = "2 unstructured zones"
    with h5py.File(tmp_path / "structured.cgns", "w") as f:
        base = cgns.node(f, "B", "CGNSBase_t", np.array([3, 3], dtype=np.int32))
        cgns.node(cgns.node(base, "z", "Zone_t", np.zeros((3, 3), np.int32)), "ZoneType", "ZoneType_t",
                  cgns.chars("Structured"))
    cases["structured.cgns"] = "structured CGNS zones are not supported"
    for name, words in cases.items():
        with pytest.raises(InputError, match=words) as e:
            read_mesh(tmp_path / name)
        assert "\n" not in str(e.value) and name in str(e.value)
    long = Mesh(sq.points, sq.cells, {"x" * 40: BoundaryGroup("x" * 40, facets["left"] - 1)})
    with pytest.raises(InputError, match="not a valid CGNS node name"):
        write_mesh(tmp_path / "long.cgns", long)
    assert not list(tmp_path.glob("*long*"))


# -- other readers -------------------------------------------------------------------------------
def test_cgnscheck_accepts_what_we_write(tmp_path):
    check = shutil.which("cgnscheck")
    if check is None:
        pytest.skip("cgnscheck (the CGNS library's checker, Debian package cgns-convert) is not installed")
    mesh = read_mesh(NACA)
    write_mesh(tmp_path / "naca.cgns", mesh, point_data={"d": mesh.points}, cell_data={"q": mesh.volumes()})
    write_mesh(tmp_path / "cube.cgns", structured_cube(2))
    for name in ("naca.cgns", "cube.cgns"):
        run = subprocess.run([check, str(tmp_path / name)], capture_output=True, text=True, timeout=60)
        assert run.returncode == 0 and "ERROR" not in run.stdout + run.stderr, run.stdout + run.stderr
        assert "checking complete" in run.stdout
    listing = subprocess.run([shutil.which("cgnslist") or "cgnslist", str(tmp_path / "naca.cgns")],
                             capture_output=True, text=True, timeout=60).stdout
    assert "airfoil" in listing and "farfield" in listing and "ZoneBC" in listing


def test_meshio_reads_our_tetrahedra(tmp_path):
    import meshio
    cube = structured_cube(3)
    write_mesh(tmp_path / "cube.cgns", cube)
    other = meshio.read(tmp_path / "cube.cgns")          # meshio's own reader: tetrahedra of Base/Zone1
    np.testing.assert_array_equal(other.points, cube.points)
    assert [c.type for c in other.cells] == ["tetra"]
    np.testing.assert_array_equal(other.cells[0].data, cube.cells)


def test_vtk_reads_our_zone_and_patches(tmp_path):
    vtk = pytest.importorskip("vtk", reason="VTK's vtkCGNSReader is optional (pip install vtk)")
    mesh = read_mesh(NACA)
    write_mesh(tmp_path / "naca.cgns", mesh)
    reader = vtk.vtkCGNSReader()
    reader.SetFileName(str(tmp_path / "naca.cgns"))
    reader.UpdateInformation()
    reader.EnableAllBases()
    reader.LoadBndPatchOn()
    reader.Update()
    found = {}

    def walk(obj, name):
        if obj is None:
            return
        if obj.IsA("vtkMultiBlockDataSet"):
            for i in range(obj.GetNumberOfBlocks()):
                walk(obj.GetBlock(i), obj.GetMetaData(i).Get(vtk.vtkCompositeDataSet.NAME()))
        else:
            found[name] = (obj.GetNumberOfPoints(), obj.GetNumberOfCells())

    walk(reader.GetOutput(), "")
    assert found["Internal"] == (mesh.n_nodes, mesh.n_cells)
    assert found["airfoil"][1] == len(mesh.groups["airfoil"].facets)
    assert found["farfield"][1] == len(mesh.groups["farfield"].facets)


def test_mixed_cells_round_trip_section_by_section(tmp_path):
    pytest.importorskip("warp_opt.mesh.cells", reason="mixed-element meshes are not in this build")
    # a 4 x 2 strip: quads in the left half, each right-half square as two triangles
    xs, ys = np.linspace(0.0, 4.0, 5), np.linspace(0.0, 2.0, 3)
    pts = np.array([(x, y) for y in ys for x in xs])
    node = {(i, j): j * 5 + i for j in range(3) for i in range(5)}
    quads, tris = [], []
    for j in range(2):
        for i in range(4):
            a, b, c, d = node[i, j], node[i + 1, j], node[i + 1, j + 1], node[i, j + 1]
            if i < 2:
                quads.append([a, b, c, d])
            else:
                tris += [[a, b, c], [a, c, d]]
    bottom = np.array([[node[i, 0], node[i + 1, 0]] for i in range(4)])
    mesh = Mesh(pts, {"quad": np.array(quads), "triangle": np.array(tris)}, {"bottom": BoundaryGroup("bottom", bottom)})
    write_mesh(tmp_path / "mixed.cgns", mesh)
    with h5py.File(tmp_path / "mixed.cgns", "r") as f:
        zone = f["Base/Zone1"]
        assert zone["GridElements_QUAD_4"][" data"][()].tolist() == [7, 0]
        assert zone["GridElements_TRI_3"][" data"][()].tolist() == [5, 0]
        assert zone[" data"][()].ravel().tolist() == [15, 12, 0]
    again = read_mesh(tmp_path / "mixed.cgns")
    assert list(again.topology.blocks) == ["quad", "triangle"]
    for kind in ("quad", "triangle"):
        np.testing.assert_array_equal(again.topology.blocks[kind], mesh.topology.blocks[kind])
    np.testing.assert_array_equal(again.groups["bottom"].facets, bottom)


def test_files_the_cgns_library_wrote_are_read(tmp_path):
    """The CGNS library's own tools rewrite our file (cgnscompress copies it node by node) and
    write one from scratch (tetgen_to_cgns: sections, no BCs); both read back."""
    if not (shutil.which("cgnscompress") and shutil.which("tetgen_to_cgns")):
        pytest.skip("the CGNS library's tools (Debian package cgns-convert) are not installed")
    mesh = read_mesh(NACA)
    write_mesh(tmp_path / "ours.cgns", mesh)
    subprocess.run(["cgnscompress", str(tmp_path / "ours.cgns"), str(tmp_path / "theirs.cgns")], check=True,
                   capture_output=True, timeout=60)
    _assert_same(mesh, read_mesh(tmp_path / "theirs.cgns"))
    # two tetrahedra and two boundary triangles in tetgen's text format, converted by the library
    (tmp_path / "t.node").write_text("5 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n")
    (tmp_path / "t.ele").write_text("2 4 0\n1 1 2 3 4\n2 2 3 4 5\n")
    (tmp_path / "t.face").write_text("2 1\n1 1 3 2 7\n2 1 2 4 7\n")
    subprocess.run(["tetgen_to_cgns", "t", "t.cgns"], cwd=tmp_path, check=True, capture_output=True, timeout=60)
    tets = read_mesh(tmp_path / "t.cgns")
    assert (tets.n_nodes, tets.n_cells) == (5, 2) and list(tets.groups) == ["Triangles"]
    np.testing.assert_array_equal(tets.groups["Triangles"].facets, [[0, 2, 1], [0, 1, 3]])
