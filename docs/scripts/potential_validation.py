"""Validation of the potential-flow evaluator against known inviscid results (markdown on stdout).

1. NACA 0012 (closed TE) in a cascade of pitch/chord 10, inlet and outlet 1.5 pitches from the
   blade, vector-mean flow angle 5 deg to the chord, against the isolated airfoil
   (docs/scripts/potential_panel.py) and the flat-plate cascade interference factor.
2. Flat-plate cascades at solidity 1, staggers 0, 30, 45 deg, 5 deg incidence to the mean flow,
   against the exact conformal-mapping solution (warp_opt.evaluate.potential_solver.
   flat_plate_cascade); plates 1 %, 0.5 %, 0.25 % thick (NACA 00tt shape, sharp TE) and the
   linear extrapolation to zero thickness.
3. Cp along the 0.5 % plate at stagger 30 deg against the exact distribution:
   docs/figures/potential_flatplate_cp.png.

    python docs/scripts/potential_validation.py        (tables pasted into docs/potential.md)
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from potential_panel import hess_smith, naca4_symmetric  # noqa: E402

from warp_opt.evaluate.potential_solver import solve_passage  # noqa: E402
from warp_opt.evaluate.reference import flat_plate_cascade  # noqa: E402
from warp_opt.meshing.passage import passage_mesh  # noqa: E402

FIG = Path(__file__).resolve().parents[1] / "figures"


def staggered(t, n, stagger):
    g = math.radians(stagger)
    rot = np.array([[math.cos(g), math.sin(g)], [-math.sin(g), math.cos(g)]])
    return naca4_symmetric(t, n) @ rot


def mesh_for(contour, pitch, size, distance=1.5):
    x0 = contour[:, 0].min() - distance * pitch
    x1 = contour[:, 0].max() + distance * pitch
    return passage_mesh(contour, pitch, x_inlet=x0, x_outlet=x1, periodic_shape="straight", size_factor=size)


def naca0012() -> None:
    ref = []
    for n in (400, 800, 1600):
        ref.append(hess_smith(naca4_symmetric(0.12, n), n // 2, 5.0)["cl"])
    d1, d2 = ref[1] - ref[0], ref[2] - ref[1]
    p = math.log2(d1 / d2)
    isolated = ref[2] + d2 / (2 ** p - 1)
    k = flat_plate_cascade(0.0, 0.1, mean_angle=5.0).lift_ratio
    print("## NACA 0012, pitch/chord 10, vector-mean angle 5 deg\n")
    print(f"Isolated airfoil (Hess-Smith panels, Richardson-extrapolated): C_L = {isolated:.4f}; "
          f"flat-plate cascade factor at s/c = 10: K = {k:.4f}.\n")
    print("| contour points | nodes | C_L (circulation) | C_L (surface pressure) | vs isolated | "
          "vs isolated x K | inlet / outlet angle (deg) |")
    print("|---|---|---|---|---|---|---|")
    for n in (200, 400, 800):
        mesh = mesh_for(naca4_symmetric(0.12, n), 10.0, 400 / n)
        r = solve_passage(mesh, mean_angle=5.0)
        print(f"| {n} | {mesh.n_nodes} | {r.lift_coefficient:.4f} | {r.lift_coefficient_pressure:.4f} | "
              f"{100 * (r.lift_coefficient / isolated - 1):+.2f} % | {100 * (r.lift_coefficient / (k * isolated) - 1):+.2f} % | "
              f"{r.inlet_angle_deg:.3f} / {r.outlet_angle_deg:.3f} |")
    print()


def flat_plates() -> None:
    print("## Flat-plate cascades, solidity 1, incidence 5 deg to the vector-mean flow\n")
    print("| stagger | exact C_L | exact outlet angle | plate t/c | nodes | C_L | error | outlet angle | error (deg) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for stagger in (0.0, 30.0, 45.0):
        exact = flat_plate_cascade(stagger, 1.0, mean_angle=stagger + 5.0)
        cls, a2s = [], []
        for t in (0.01, 0.005, 0.0025):
            mesh = mesh_for(staggered(t, 400, stagger), 1.0, 1.0)
            r = solve_passage(mesh, mean_angle=stagger + 5.0)
            cls.append(r.lift_coefficient)
            a2s.append(r.outlet_angle_deg)
            print(f"| {stagger:.0f} | {exact.lift_coefficient:.4f} | {exact.outlet_angle_deg:.3f} | {t:g} | "
                  f"{mesh.n_nodes} | {r.lift_coefficient:.4f} | "
                  f"{100 * (r.lift_coefficient / exact.lift_coefficient - 1):+.2f} % | {r.outlet_angle_deg:.3f} | "
                  f"{r.outlet_angle_deg - exact.outlet_angle_deg:+.3f} |")
        cl0, a0 = 2 * cls[-1] - cls[-2], 2 * a2s[-1] - a2s[-2]
        print(f"| {stagger:.0f} | | | 0 (extrapolated) | | {cl0:.4f} | "
              f"{100 * (cl0 / exact.lift_coefficient - 1):+.2f} % | {a0:.3f} | {a0 - exact.outlet_angle_deg:+.3f} |")
    print()


def plate_cp() -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stagger = 30.0
    exact = flat_plate_cascade(stagger, 1.0, mean_angle=stagger + 5.0, n_surface=600)
    mesh = mesh_for(staggered(0.005, 400, stagger), 1.0, 1.0)
    r = solve_passage(mesh, mean_angle=stagger + 5.0)
    lower, upper = r.sides()
    fig, ax = plt.subplots(figsize=(6.8, 4.6))
    for k, (idx, name) in enumerate(((lower, "lower (pressure)"), (upper, "upper (suction)"))):
        ax.plot(exact.surface_x[k], exact.surface_cp[k], "k-" if k == 0 else "k--", lw=1.0,
                label=f"exact flat plate, {name}")
        ax.plot(r.chordwise[idx], r.cp[idx], "o", ms=2.5, label=f"FEM, 0.5 % plate, {name}")
    ax.set_ylim(1.0, -2.5)
    ax.set_xlabel("x / c")
    ax.set_ylabel("Cp = 1 - (W / W1)^2")
    ax.set_title(f"Flat-plate cascade, stagger {stagger:.0f} deg, solidity 1, incidence 5 deg "
                 f"({mesh.n_nodes} nodes)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    FIG.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG / "potential_flatplate_cp.png", dpi=110, bbox_inches="tight")
    # the loading away from the edges, against the exact one
    x = np.linspace(0.1, 0.9, 9)
    fem = np.interp(x, r.chordwise[lower], r.cp[lower]) - np.interp(x, r.chordwise[upper], r.cp[upper])
    ex = (np.interp(x, exact.surface_x[0], exact.surface_cp[0]) - np.interp(x, exact.surface_x[1], exact.surface_cp[1]))
    print("## Cp along the flat plate (stagger 30 deg, t/c = 0.5 %)\n")
    print("Loading Cp_lower - Cp_upper at x/c = 0.1 ... 0.9:\n")
    print("| x/c | " + " | ".join(f"{v:.1f}" for v in x) + " |")
    print("|---|" + "---|" * len(x))
    print("| exact | " + " | ".join(f"{v:.3f}" for v in ex) + " |")
    print("| FEM | " + " | ".join(f"{v:.3f}" for v in fem) + " |")
    print()


if __name__ == "__main__":
    naca0012()
    flat_plates()
    plate_cp()
