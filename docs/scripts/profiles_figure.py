"""docs/figures/profiles.png: the shipped NACA 65-410 as cases/imported_ffd.toml places it, its
FFD lattice, and a few perturbed blades (FFD and camber/thickness), with the measured values.

    python docs/scripts/profiles_figure.py

Prints the measured values of each blade drawn (a Markdown table for docs/profiles.md).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from warp_opt.geometry.ffd import ffd_lattice
from warp_opt.geometry.parameterisation import make_parameterisation
from warp_opt.geometry.profile import load_profile, profile_geometry

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    profile = load_profile(ROOT / "cases" / "profiles" / "naca65-410.dat", rotate=30.0)
    base = profile_geometry(profile, 200)
    ffd = make_parameterisation({"kind": "ffd", "nx": 4, "ny": 3, "max_displacement": 0.02}, base)
    ct = make_parameterisation({"kind": "camber_thickness", "n_camber": 4, "n_thickness": 4}, base)
    rng = np.random.default_rng(2)
    designs = []
    for k in range(3):      # random corners of the lattice's box: the largest moves it allows
        x = rng.choice([-0.02, 0.02], len(ffd.names))
        designs.append((f"FFD corner {k + 1}", ffd.geometry(dict(zip(ffd.names, x)))))
    designs.append(("camber +2 %", ct.geometry({f"camber_{k}": 0.02 for k in range(1, 5)})))
    designs.append(("thickness +20 %", ct.geometry({f"thickness_{k}": 0.2 for k in range(1, 5)})))

    fig = Figure(figsize=(10, 4.6))
    FigureCanvasAgg(fig)
    ax, bx = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for a in (ax, bx):
        a.set_aspect("equal")
        a.plot(*np.vstack([base.contour, base.contour[:1]]).T, "k-", lw=1.6, label="base (NACA 65-410)")
    cp = ffd_lattice(base, 4, 3).control_points()
    for i in range(cp.shape[0]):
        ax.plot(cp[i, :, 0], cp[i, :, 1], color="0.7", lw=0.8)
    for j in range(cp.shape[1]):
        ax.plot(cp[:, j, 0], cp[:, j, 1], color="0.7", lw=0.8)
    ax.plot(cp[..., 0].ravel(), cp[..., 1].ravel(), "o", color="0.5", ms=4, label="FFD control points")
    for (name, g), colour in zip(designs[:3], ("tab:blue", "tab:orange", "tab:green")):
        ax.plot(*np.vstack([g.contour, g.contour[:1]]).T, "-", color=colour, lw=1.0, label=name)
    for (name, g), colour in zip(designs[3:], ("tab:red", "tab:purple")):
        bx.plot(*np.vstack([g.contour, g.contour[:1]]).T, "-", color=colour, lw=1.0, label=name)
    bx.plot(*base.camber.T, "k:", lw=0.8, label="base camber line (measured)")
    ax.set_title("4 x 3 FFD lattice, corners of the +-2 % chord box")
    bx.set_title("camber and thickness B-splines")
    for a in (ax, bx):
        a.legend(fontsize=7, loc="upper left")
        a.set_xlabel("x")
    ax.set_ylabel("y")
    fig.tight_layout()
    out = ROOT / "docs" / "figures" / "profiles.png"
    fig.savefig(out, dpi=130)
    print(f"written {out.relative_to(ROOT)}\n")
    print("| blade | moved (max, / chord) | inlet / outlet metal angle (deg) | max thickness / chord | area / chord^2 |")
    print("|---|---|---|---|---|")
    for name, g in [("base", base), *designs]:
        m = g.params
        moved = np.hypot(*(g.contour - base.contour).T).max() / base.chord
        print(f"| {name} | {moved:.4f} | {m.inlet_metal_angle:.1f} / {m.outlet_metal_angle:.1f} | "
              f"{m.max_thickness:.4f} | {g.area / g.chord ** 2:.4f} |")


if __name__ == "__main__":
    main()
