"""Mesh refinement of the potential-flow evaluator on a smooth blade: second-order convergence.

A cascade of 20 %-thick ellipses (smooth everywhere, round trailing edge: the Kutta condition
puts the rear stagnation point on the tip), stagger 30 deg, solidity 1, inlet angle 45 deg.
The base passage mesh comes from gmsh; each finer level splits every triangle into four
(edge midpoints; blade midpoints moved onto the exact ellipse, periodic midpoints paired
exactly), so that the error has the smooth asymptotic behaviour a convergence rate needs.
(Independently regenerated gmsh meshes scatter by about 0.005 deg at every level, which hides
the rate below ~1e-2 deg; docs/potential.md.)  The outlet angle is compared with its
Richardson extrapolation; writes docs/figures/potential_convergence.png and prints a table.

    python docs/scripts/potential_convergence.py
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from warp_opt.evaluate.potential_solver import solve_passage
from warp_opt.mesh.model import BoundaryGroup, Mesh, PeriodicPair
from warp_opt.meshing.passage import passage_mesh

FIG = Path(__file__).resolve().parents[1] / "figures"
THICKNESS, STAGGER, PITCH, INLET = 0.20, 30.0, 1.0, 45.0


def ellipse_point(theta, t=THICKNESS, stagger=STAGGER):
    """The blade: x = (1 - cos th) / 2, y = -(t / 2) sin th in the chord frame (LE at th = 0,
    counter-clockwise, TE at th = pi), rotated by the stagger about the LE."""
    x, y = 0.5 * (1 - np.cos(theta)), -0.5 * t * np.sin(theta)
    g = math.radians(stagger)
    return np.stack([x * math.cos(g) - y * math.sin(g), x * math.sin(g) + y * math.cos(g)], axis=-1)


def ellipse_theta(p, t=THICKNESS, stagger=STAGGER):
    g = math.radians(stagger)
    x = p[:, 0] * math.cos(g) + p[:, 1] * math.sin(g)
    y = -p[:, 0] * math.sin(g) + p[:, 1] * math.cos(g)
    return np.arctan2(-y / (0.5 * t), 1 - 2 * x)


def refine(mesh: Mesh) -> Mesh:
    """Split every triangle into four; blade midpoints onto the ellipse, periodic ones paired."""
    n = mesh.n_nodes
    edges = mesh.topology.edges
    keys = edges[:, 0] * n + edges[:, 1]
    order = np.argsort(keys)

    def mid(a, b):
        k = np.minimum(a, b) * n + np.maximum(a, b)
        pos = order[np.searchsorted(keys, k, sorter=order)]
        if not np.array_equal(keys[pos], k):
            raise ValueError("edge not found")
        return n + pos

    pts = np.concatenate([mesh.points, 0.5 * (mesh.points[edges[:, 0]] + mesh.points[edges[:, 1]])])
    c = mesh.cells
    a, b, cc = c[:, 0], c[:, 1], c[:, 2]
    mab, mbc, mca = mid(a, b), mid(b, cc), mid(cc, a)
    cells = np.concatenate([np.c_[a, mab, mca], np.c_[mab, b, mbc], np.c_[mca, mbc, cc], np.c_[mab, mbc, mca]])
    groups = {}
    for name, g in mesh.groups.items():
        f = g.facets
        m = mid(f[:, 0], f[:, 1])
        groups[name] = BoundaryGroup(name, np.concatenate([np.c_[f[:, 0], m], np.c_[m, f[:, 1]]]))
    bf = mesh.group("blade").facets
    th0, th1 = ellipse_theta(pts[bf[:, 0]]), ellipse_theta(pts[bf[:, 1]])
    d = np.angle(np.exp(1j * (th1 - th0)))
    pts[mid(bf[:, 0], bf[:, 1])] = ellipse_point(th0 + 0.5 * d)
    pairs = []
    for pair in mesh.periodic:
        partner = np.full(n, -1)
        partner[pair.lower] = pair.upper
        f = mesh.group(pair.lower_name).facets
        lo = mid(f[:, 0], f[:, 1])
        up = mid(partner[f[:, 0]], partner[f[:, 1]])
        pts[up] = pts[lo] + pair.translation
        pairs.append(PeriodicPair(np.r_[pair.lower, lo], np.r_[pair.upper, up], pair.translation,
                                  pair.lower_name, pair.upper_name))
    return Mesh(pts, cells, groups, pairs)


def main(levels: int = 5) -> None:
    n0 = 64
    contour = ellipse_point(np.linspace(0.0, 2 * np.pi, n0, endpoint=False))
    mesh = passage_mesh(contour, PITCH, x_inlet=-1.5, x_outlet=2.5, periodic_shape="straight", size_factor=1.6)
    le, te = 0, n0 // 2
    rows = []
    for level in range(levels):
        if level:
            mesh = refine(mesh)
        t0 = time.perf_counter()
        r = solve_passage(mesh, inlet_angle=INLET, le_node=le, te_node=te)
        rows.append((level, mesh.n_nodes, r.outlet_angle_deg, r.lift_coefficient, time.perf_counter() - t0))
        print(f"level {level}: {mesh.n_nodes:7d} nodes  outlet {r.outlet_angle_deg:.7f} deg  "
              f"C_L {r.lift_coefficient:.6f}  {rows[-1][-1]:.2f} s", file=sys.stderr, flush=True)
    a = np.array([row[2] for row in rows])
    order = math.log2((a[-3] - a[-2]) / (a[-2] - a[-1]))
    exact = a[-1] + (a[-1] - a[-2]) / (2 ** order - 1)
    print(f"Richardson extrapolation from the three finest levels: outlet angle {exact:.7f} deg, "
          f"observed order {order:.2f}\n")
    print("| level | nodes | h / h0 | outlet angle (deg) | error (deg) | order |")
    print("|---|---|---|---|---|---|")
    err = np.abs(a - exact)
    for i, (level, nodes, alpha, cl, sec) in enumerate(rows):
        p = "" if i == 0 else f"{math.log2(err[i - 1] / err[i]):.2f}"
        print(f"| {level} | {nodes} | 1/{2 ** level} | {alpha:.7f} | {err[i]:.2e} | {p} |")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    h = 0.5 ** np.arange(levels)
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ax.loglog(h[:-1], err[:-1], "o-", label="|outlet angle - Richardson| (deg)")
    ax.loglog(h[:-1], err[0] * h[:-1] ** 2, "k--", label="slope 2")
    ax.set_xlabel("h / h0 (uniform refinement)")
    ax.set_ylabel("error (deg)")
    ax.set_title("Potential flow, 20 % ellipse cascade: outlet angle", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    FIG.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG / "potential_convergence.png", dpi=110, bbox_inches="tight")


if __name__ == "__main__":
    main()
