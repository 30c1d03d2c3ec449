"""Two rules measured side by side: over-relaxation of the constrained sweep (omega) and the
re-stiffening trigger (restiffen_below: re-stiffened predictor increments only when the linear
solution squeezes some cell below that volume ratio).  Markdown tables to stdout.

    python docs/scripts/sweep_rules.py > docs/generated/sweep_rules.md

1. The 500-sample sweep of cases/compressor_cascade.toml (seed 0, the designs of
   `warp-opt sweep --samples 500 --seed 0`): every geometrically feasible design morphed with
   each setting, its mesh quality compared design by design with the reference setting's
   (omega 1, always re-stiffen).
2. The duct of benchmark size 0.3 (357 000 tetrahedra) and SU2's NACA 0012 mesh: seconds per
   design with the set-up reused (a second, 0.98x design), sweeps and quality.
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
VARIANTS = [("omega 1, always re-stiffen (reference)", dict(omega=1.0, restiffen_below=None)),
            ("omega 1, re-stiffen below 0.3", dict(omega=1.0, restiffen_below=0.3)),
            ("omega 1, re-stiffen below 0.5", dict(omega=1.0, restiffen_below=0.5)),
            ("omega 1, re-stiffen below 0.7", dict(omega=1.0, restiffen_below=0.7)),
            ("omega 1.3, re-stiffen below 0.7", dict(omega=1.3, restiffen_below=0.7)),
            ("**omega 1.5, re-stiffen below 0.7 (default)**", dict(omega=1.5, restiffen_below=0.7)),
            ("omega 1.7, re-stiffen below 0.7", dict(omega=1.7, restiffen_below=0.7))]


def sweep_table(samples: int = 500, seed: int = 0):
    from warp_opt.optimize.problem import CascadeProblem
    from warp_opt.optimize.sweep import sample_designs
    problem = CascadeProblem(load_case(ROOT / "cases" / "compressor_cascade.toml"))
    ctx = problem.prepare()
    X = sample_designs(problem.xl, problem.xu, samples, seed)
    morph = problem.case.table("morph")
    rows, ref = [], None
    for name, opts in VARIANTS:
        ctx.morpher = Morpher(ctx.mesh, ctx.treatment, min_quality=problem.case.min_quality,
                              method=morph["method"], predictor_steps=morph["predictor_steps"], **opts)
        out = {}
        for i, x in enumerate(X):
            rec = problem.evaluate_design(x).record
            if rec.get("quality"):
                out[i] = (rec["valid"], rec["quality"]["mean"], rec["quality"]["min"], rec["seconds"]["morph"])
        ref = ref or out
        keys = sorted(set(out) & set(ref))
        a = np.array([ref[k][1:] for k in keys])
        b = np.array([out[k][1:] for k in keys])
        rows.append((name, sum(out[k][0] for k in keys), len(keys), (b[:, 0] - a[:, 0]).mean(),
                     (b[:, 0] - a[:, 0]).min(), (b[:, 1] - a[:, 1]).mean(), (b[:, 1] - a[:, 1]).min(),
                     b[:, 1].min(), 1e3 * b[:, 2].mean()))
    print(f"### {samples}-sample sweep, seed {seed}: each design against the first row's\n")
    print("| setting | valid / meshed | mean quality: mean change | worst change | min quality: mean change "
          "| worst change | lowest min | ms per morph |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} / {r[2]} | {r[3]:+.5f} | {r[4]:+.4f} | {r[5]:+.4f} | {r[6]:+.4f} | "
              f"{r[7]:.4f} | {r[8]:.1f} |")
    print()


def motions():
    from warp_opt.bench import bench_case
    case = bench_case("3d", 0.3)
    b = build_case(case)
    yield f"duct, {b.mesh.n_cells} tetrahedra", b.mesh, b.treatment, b.motion, case.table("morph")["fade"]
    naca = read_mesh(ROOT / "tests" / "data" / "naca0012_inv.su2")
    air = naca.group("airfoil").nodes
    yield "NACA 0012, -15 deg", naca, None, BoundaryMotion([Rotate(air, -15.0, np.array([0.25, 0.0]))]), 0.0
    yield ("NACA 0012, 30 deg + 0.5 chord", naca, None,
           BoundaryMotion([Rotate(air, 30.0, np.array([0.25, 0.0])), Translate(air, np.array([0.5, 0.0]))]), 0.0)


def motion_table():
    print("### Single motions (seconds per design with the set-up reused: a 0.98x second design)\n")
    print("| motion | setting | linear min volume ratio | re-stiffened | sweeps | mean / min quality "
          "| seconds per design |")
    print("|---|---|---:|---|---:|---|---:|")
    for label, mesh, treatment, motion, fade in motions():
        second = type(motion)([type(m)(m.nodes, 0.98 * m.displacement) if hasattr(m, "displacement") else m
                               for m in motion.motions])
        for name, opts in VARIANTS:
            m = Morpher(mesh, treatment, fade=fade, **opts)
            r = m.morph(motion).report
            pred = [s["predictor"] for s in m._setups.values() if s["predictor"] is not None][-1]
            stats = dict(pred.stats)
            t = time.perf_counter()
            m.morph(second)
            dt = time.perf_counter() - t
            print(f"| {label} | {name} | {stats.get('linear_min_ratio', float('nan')):.3f} | "
                  f"{'yes' if stats.get('region_cells') else 'no'} | {r.iterations} | "
                  f"{r.quality['mean']:.4f} / {r.quality['min']:.4f} | {dt:.3f} |", flush=True)
    print()


def main():
    warm_up(2)
    warm_up(3)
    sweep_table()
    motion_table()


if __name__ == "__main__":
    main()
