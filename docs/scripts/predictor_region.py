"""Where the predictor re-stiffens: the strained-region threshold and growth against the global scheme.

    python docs/scripts/predictor_region.py > docs/generated/predictor_region.md     # ~1 minute

The paper_fixed motion (blade shifted pitchwise to a gap of 10 % of the pitch from the fixed
periodic boundary) on the 162 664-node cascade of the benchmark (mesh size 0.15).  A cell is in
the region when the linear solution's volume ratio to the base leaves [1/(1+s), 1+s] (or the
cell inverts); the region is then grown by `rings` layers.  s < 0 puts every cell in it: the
global re-stiffened scheme.  Seconds: a second design with the set-up reused (the motion
itself again: the predictor starts from the base state every morph).
"""
from __future__ import annotations

import time

from warp_opt.bench import bench_case
from warp_opt.cases import build_case
from warp_opt.morph import Morpher, warm_up

VARIANTS = [("everywhere (global)", -1.0, 0), ("s = 0.05, 6 layers", 0.05, 6), ("s = 0.1, 6 layers (default)", 0.1, 6),
            ("s = 0.25, 20 layers", 0.25, 20), ("s = 0.4, 6 layers", 0.4, 6), ("s = 1, 6 layers", 1.0, 6),
            ("s = 2, 6 layers", 2.0, 6)]


def main():
    warm_up(2)
    built = build_case(bench_case("2d", 0.15))
    print(f"cascade, {built.mesh.n_nodes} nodes, {built.mesh.n_cells} cells\n")
    print("| re-stiffened where | region cells | sweeps | mean / min quality | valid | seconds per design |")
    print("|---|---:|---:|---|---|---:|")
    for label, strain, rings in VARIANTS:
        m = Morpher(built.mesh, built.treatment, region_strain=strain, region_rings=rings)
        m.morph(built.motion)
        t0 = time.perf_counter()
        r = m.morph(built.motion).report
        dt = time.perf_counter() - t0
        pred = [s["predictor"] for s in m._setups.values() if s["predictor"] is not None][-1]
        print(f"| {label} | {len(pred.region_cells)} | {r.iterations} | {r.quality['mean']:.4f} / "
              f"{r.quality['min']:.3f} | {'yes' if r.valid else '**no**'} | {dt:.2f} |", flush=True)


if __name__ == "__main__":
    main()
