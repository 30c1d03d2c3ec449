"""Make the boundary-layer test meshes (gmsh 4.15's BoundaryLayer field): ``python viscous_meshes.py``.

* viscous_naca_tri.msh, viscous_naca_quad.msh: a NACA 0012 of chord 1 (physical group
  ``airfoil``) in a box (``inlet``, ``outlet``, ``farfield``); a layer of first height 2e-4,
  growth 1.2 and thickness 0.02 on the airfoil, of triangles or of quads; wall spacing 0.05,
  so the first cells' mean ratio (down to 0.006) is below the default min_quality.
* viscous_cascade.mesh: a periodic cascade passage (pitch 1, NACA 0012 staggered 30 deg) with
  a quad layer on the blade, written as Medit with numeric references only, as another
  framework's mesher would: blade 1-3, periodic lower 4 / upper 5, inlet 6, outlet 7, cells 1;
  coordinates printed to 8 digits, so the periodic sides match to about 1e-8 only.
"""
import gmsh
import numpy as np


def naca(n):
    b = 0.5 * (1 - np.cos(np.linspace(0, np.pi, n)))
    y = 0.6 * (0.2969 * np.sqrt(b) - 0.1260 * b - 0.3516 * b**2 + 0.2843 * b**3 - 0.1036 * b**4)
    return np.vstack([np.column_stack([b[::-1], y[::-1]]), np.column_stack([b[1:], -y[1:]])[:-1]])


def boundary_layer(curves, fan, quads):
    f = gmsh.model.mesh.field.add("BoundaryLayer")
    gmsh.model.mesh.field.setNumbers(f, "CurvesList", curves)
    gmsh.model.mesh.field.setNumber(f, "Size", 2e-4)
    gmsh.model.mesh.field.setNumber(f, "Ratio", 1.2)
    gmsh.model.mesh.field.setNumber(f, "Thickness", 0.02)
    gmsh.model.mesh.field.setNumber(f, "Quads", int(quads))
    gmsh.model.mesh.field.setNumbers(f, "FanPointsList", [fan])
    gmsh.model.mesh.field.setAsBoundaryLayer(f)


def naca_in_box(out, quads, h_wall=0.05, h_far=0.3, n=60):
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    geo = gmsh.model.geo
    tags = [geo.addPoint(x, y, 0, h_wall) for x, y in naca(n)]
    up = geo.addSpline(tags[:n])
    lo = geo.addSpline(tags[n - 1:] + [tags[0]])
    box = [geo.addPoint(x, y, 0, h_far) for x, y in [(-1.5, -1.5), (2.5, -1.5), (2.5, 1.5), (-1.5, 1.5)]]
    sides = [geo.addLine(box[i], box[(i + 1) % 4]) for i in range(4)]
    surf = geo.addPlaneSurface([geo.addCurveLoop(sides), geo.addCurveLoop([up, lo])])
    geo.synchronize()
    for dim, ents, name in [(1, [up, lo], "airfoil"), (1, [sides[3]], "inlet"), (1, [sides[1]], "outlet"),
                            (1, [sides[0], sides[2]], "farfield"), (2, [surf], "fluid")]:
        gmsh.model.addPhysicalGroup(dim, ents, name=name)
    boundary_layer([up, lo], tags[0], quads)
    d = gmsh.model.mesh.field.add("Distance")
    gmsh.model.mesh.field.setNumbers(d, "CurvesList", [up, lo])
    th = gmsh.model.mesh.field.add("Threshold")
    for key, v in [("InField", d), ("SizeMin", h_wall), ("SizeMax", h_far), ("DistMin", 0.03), ("DistMax", 1.0)]:
        gmsh.model.mesh.field.setNumber(th, key, v)
    gmsh.model.mesh.field.setAsBackgroundMesh(th)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.model.mesh.generate(2)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.write(out)
    gmsh.finalize()


def cascade_medit(out, quads=True, h_wall=0.03, stagger=30.0):
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    geo = gmsh.model.geo
    c, s = np.cos(np.radians(stagger)), np.sin(np.radians(stagger))
    p = (naca(60) - [0.5, 0.0]) @ np.array([[c, -s], [s, c]])
    tags = [geo.addPoint(x, y, 0, h_wall) for x, y in p]
    blade = [geo.addSpline(tags[:31]), geo.addSpline(tags[30:90]), geo.addSpline(tags[89:] + [tags[0]])]
    box = [geo.addPoint(x, y, 0, 0.08) for x, y in [(-1.2, -0.5), (1.2, -0.5), (1.2, 0.5), (-1.2, 0.5)]]
    lower, outlet = geo.addLine(box[0], box[1]), geo.addLine(box[1], box[2])
    upper, inlet = geo.addLine(box[3], box[2]), geo.addLine(box[3], box[0])
    surf = geo.addPlaneSurface([geo.addCurveLoop([lower, outlet, -upper, inlet]), geo.addCurveLoop(blade)])
    geo.synchronize()
    gmsh.model.mesh.setPeriodic(1, [upper], [lower], [1, 0, 0, 0, 0, 1, 0, 1.0, 0, 0, 1, 0, 0, 0, 0, 1])
    boundary_layer(blade, tags[0], quads)
    refs = [[blade[0]], [blade[1]], [blade[2]], [lower], [upper], [inlet], [outlet]]
    for ref, ents in enumerate(refs, 1):
        gmsh.model.addPhysicalGroup(1, ents, ref)
    gmsh.model.addPhysicalGroup(2, [surf], 8)
    gmsh.model.mesh.generate(2)
    node_tags, xyz, _ = gmsh.model.mesh.getNodes()
    index = {int(t): i + 1 for i, t in enumerate(node_tags)}
    edges = []
    for ref, ents in enumerate(refs, 1):
        for ent in ents:
            for conn in gmsh.model.mesh.getElements(1, ent)[2]:
                edges += [(index[a], index[b], ref) for a, b in np.asarray(conn, int).reshape(-1, 2)]
    blocks = {3: [], 4: []}
    for etype, _, conn in zip(*gmsh.model.mesh.getElements(2, surf)):
        k = gmsh.model.mesh.getElementProperties(etype)[3]
        blocks[k] += [[index[int(v)] for v in row] for row in np.asarray(conn, int).reshape(-1, k)]
    x = xyz.reshape(-1, 3)
    with open(out, "w") as f:
        f.write(f"MeshVersionFormatted 2\n\nDimension 3\n\nVertices\n{len(x)}\n")
        f.writelines(f"{a:.8g} {b:.8g} 0 0\n" for a, b, _ in x)
        f.write(f"\nEdges\n{len(edges)}\n")
        f.writelines(f"{a} {b} {r}\n" for a, b, r in edges)
        for k, word in ((3, "Triangles"), (4, "Quadrilaterals")):
            if blocks[k]:
                f.write(f"\n{word}\n{len(blocks[k])}\n")
                f.writelines(" ".join(map(str, row)) + " 1\n" for row in blocks[k])
        f.write("\nEnd\n")
    gmsh.finalize()


if __name__ == "__main__":
    naca_in_box("viscous_naca_tri.msh", quads=False)
    naca_in_box("viscous_naca_quad.msh", quads=True)
    cascade_medit("viscous_cascade.mesh", quads=True)
