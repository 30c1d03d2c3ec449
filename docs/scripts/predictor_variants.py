"""Predictor choices measured on the hardest motions: chi (size stiffening), gamma (re-stiffening
of compressed cells) and the number of increments.  Markdown table to stdout.

    python docs/scripts/predictor_variants.py > docs/generated/predictor.md
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from warp_opt import BoundaryMotion, Morpher, Rotate, Translate
from warp_opt.cases import build_case, load_case
from warp_opt.io import read_mesh
from warp_opt.morph import warm_up

ROOT = Path(__file__).resolve().parents[2]


def motions():
    for name in ("paper_fixed",):
        text = (ROOT / "cases" / f"{name}.toml").read_text()
        yield "cascade, gap 10 % pitch, straight periodic lines", build_case(load_case(ROOT / "cases" / f"{name}.toml"))
        camber = ROOT / "docs" / "generated" / "camber_fixed.toml"
        camber.write_text(text.replace('periodic_shape = "straight"', 'periodic_shape = "camber"'))
        yield "cascade, gap 10 % pitch, camber-following periodic lines", build_case(load_case(camber))
    naca = read_mesh(ROOT / "tests" / "data" / "naca0012_inv.su2")
    air = naca.group("airfoil").nodes

    class N:
        mesh, treatment = naca, None
        motion = BoundaryMotion([Rotate(air, 30.0, np.array([0.25, 0.0])), Translate(air, np.array([0.5, 0.0]))])
    yield "NACA 0012, rotate 30 deg + 0.5 chord", N


VARIANTS = [("linear, chi=0", dict(chi=0.0, gamma=0.0, predictor_steps=1)),
            ("linear, chi=1", dict(chi=1.0, gamma=0.0, predictor_steps=1)),
            ("4 steps, chi=1, gamma=1", dict(chi=1.0, gamma=1.0)),
            ("4 steps, chi=0.5, gamma=2", dict(chi=0.5, gamma=2.0)),
            ("3 steps, chi=1, gamma=2", dict(predictor_steps=3)),
            ("4 steps, chi=1, gamma=2 (default)", dict()),
            ("8 steps, chi=1, gamma=2", dict(predictor_steps=8))]


def main():
    warm_up(2)
    print("| motion | predictor | inverted after predictor | final inverted | final mean q | final min q | seconds |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for label, b in motions():
        for name, opts in VARIANTS:
            t0 = time.perf_counter()
            r = Morpher(b.mesh, b.treatment, max_substeps=1, **opts).morph(b.motion).report
            print(f"| {label} | {name} | {r.inverted_predictor} | {r.inverted} | {r.quality['mean']:.3f} | "
                  f"{r.quality['min']:.3f} | {time.perf_counter() - t0:.2f} |", flush=True)


if __name__ == "__main__":
    main()
