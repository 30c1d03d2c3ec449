"""The 3D predictor's conjugate-gradient tolerance (``cg_rtol``) measured side by side.

    python docs/scripts/cg_tolerance.py > docs/generated/cg_tolerance.md

For the benchmark's duct at 357 000 and 1.2 million tetrahedra and the wedge cascade of
cases/wedge3d.toml: the first design's morph (set-up excluded, the set-up is the same for every
tolerance), a second design (the motion scaled by 0.98; nothing is carried over from the
first design but the set-up), CG iterations, sweeps and quality.  Then the rotation and scaling equivariance of
the morph (tests/test_3d.py's check) at each tolerance.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from warp_opt import BoundaryMotion, Displace, Morpher
from warp_opt.cases import build_case, load_case
from warp_opt.mesh.model import Mesh
from warp_opt.morph import warm_up

ROOT = Path(__file__).resolve().parents[2]
TOLERANCES = (1e-8, 1e-4, 1e-3)


def scaled(motion: BoundaryMotion, s: float) -> BoundaryMotion:
    return BoundaryMotion([type(m)(m.nodes, s * m.displacement) if hasattr(m, "displacement")
                           else type(m)(m.nodes, s * np.asarray(m.vector)) for m in motion.motions])


def cases():
    from warp_opt.bench import bench_case
    for size in (0.3, 0.2):
        case = bench_case("3d", size)
        b = build_case(case)
        yield f"duct, {b.mesh.n_cells} tetrahedra", b, case.table("morph")["fade"]
    case = load_case(ROOT / "cases" / "wedge3d.toml")
    b = build_case(case)
    yield f"wedge, {b.mesh.n_cells} tetrahedra", b, case.table("morph")["fade"]


def timing_table():
    print("| case | cg_rtol | first design s | CG iterations | second design s | CG iterations | sweeps "
          "| mean / min quality |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for label, b, fade in cases():
        for rtol in TOLERANCES:
            m = Morpher(b.mesh, b.treatment, fade=fade, cg_rtol=rtol)
            pred = [s["predictor"] for s in m._setups.values() if s["predictor"] is not None]
            t = time.perf_counter()
            r = m.morph(b.motion).report
            t1 = time.perf_counter() - t
            pred = [s["predictor"] for s in m._setups.values() if s["predictor"] is not None][-1]
            it1 = pred.stats["cg_iterations"]
            t = time.perf_counter()
            m.morph(scaled(b.motion, 0.98))
            t2 = time.perf_counter() - t
            it2 = pred.stats["cg_iterations"] - it1
            print(f"| {label} | {rtol:g} | {t1:.2f} | {it1} | {t2:.2f} | {it2} | {r.iterations} | "
                  f"{r.quality['mean']:.4f} / {r.quality['min']:.4f} |", flush=True)
    print()


def equivariance_table():
    from warp_opt.bench import bench_case
    b = build_case(bench_case("3d", 0.8))
    th, s = 0.9, 2.5
    rot = np.array([[1.0, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]])
    moved = Mesh(b.mesh.points @ rot.T * s, b.mesh.cells, b.mesh.groups)
    d = b.motion.motions[0]
    print(f"Equivariance: the duct of {b.mesh.n_cells} tetrahedra rotated by {th} rad about its axis "
          f"and scaled by {s}, largest deviation from the rotated, scaled result (relative to its size):\n")
    print("| cg_rtol | deviation |")
    print("|---:|---:|")
    for rtol in TOLERANCES:
        base = Morpher(b.mesh, b.treatment, cg_rtol=rtol).morph(b.motion).mesh.points
        r = Morpher(moved, b.treatment, cg_rtol=rtol).morph(
            BoundaryMotion([Displace(d.nodes, d.displacement @ rot.T * s)]))
        err = np.abs(r.mesh.points - base @ rot.T * s).max() / (s * np.ptp(b.mesh.points))
        print(f"| {rtol:g} | {err:.1e} |")
    print()


def main():
    warm_up(3)
    print("### The 3D conjugate-gradient tolerance (seconds on this machine, one process)\n")
    timing_table()
    equivariance_table()


if __name__ == "__main__":
    main()
