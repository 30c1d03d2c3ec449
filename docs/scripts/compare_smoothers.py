"""What each part of the morph contributes: plain / smart / constrained Laplacian, each alone and
after the predictor, on the same motions.  Writes a markdown table to stdout.

    python docs/scripts/compare_smoothers.py > docs/generated/smoothers.md
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from warp_opt import BoundaryMotion, Morpher, Rotate, Translate
from warp_opt.io import read_mesh
from warp_opt.morph import warm_up
from warp_opt.morph.driver import PAPER_LITERAL

DATA = Path(__file__).resolve().parents[2] / "tests" / "data"


def cases():
    naca = read_mesh(DATA / "naca0012_inv.su2")
    air = naca.group("airfoil").nodes
    yield "NACA 0012, rotate -15 deg", naca, BoundaryMotion([Rotate(air, -15.0, np.array([0.25, 0.0]))])
    yield ("NACA 0012, rotate 30 deg + 0.5 chord", naca,
           BoundaryMotion([Rotate(air, 30.0, np.array([0.25, 0.0])), Translate(air, np.array([0.5, 0.0]))]))
    try:
        from warp_opt.cases import build_case, load_case
    except ImportError:
        return
    for name in ("paper_fixed",):
        path = Path(__file__).resolve().parents[2] / "cases" / f"{name}.toml"
        if path.exists():
            case = build_case(load_case(path))
            yield f"cascade {name} (gap 10 % pitch)", case.mesh, case.motion


VARIANTS = [
    ("plain Laplacian", dict(method="laplace", predictor=False)),
    ("smart Laplacian", dict(method="smart", predictor=False)),
    ("constrained (paper: eqs. 3-4, 8)", dict(method="constrained", predictor=False, **PAPER_LITERAL)),
    ("constrained (ours)", dict(method="constrained", predictor=False)),
    ("predictor only", dict(method="constrained", max_sweeps=0)),
    ("predictor + plain", dict(method="laplace")),
    ("predictor + smart", dict(method="smart")),
    ("predictor + constrained (paper)", dict(method="constrained", **PAPER_LITERAL)),
    ("predictor + constrained (ours, default)", dict()),
]


def main():
    warm_up(2)
    print("| motion | variant | inverted after motion | after predictor | final inverted | mean q | min q | sweeps | seconds |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for label, mesh, motion in cases():
        for name, opts in VARIANTS:
            t0 = time.perf_counter()
            m = Morpher(mesh, max_substeps=1, **opts)
            r = m.morph(motion).report
            dt = time.perf_counter() - t0
            pred = r.inverted_predictor if opts.get("predictor", True) else "-"
            print(f"| {label} | {name} | {r.inverted_prescribed} | {pred} | {r.inverted} | "
                  f"{r.quality['mean']:.3f} | {r.quality['min']:.3f} | {r.iterations} | {dt:.2f} |")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
