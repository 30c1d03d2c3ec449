"""The paper's 3D cases at three mesh sizes, with and without the eq. (8) check.

    python docs/scripts/reproduce_3d.py > docs/generated/reproduction_3d.md     # ~10 minutes

For each size: our default morph (predictor + constrained smoothing with the eq. (8)
check), the same without the check, and the paper's scheme taken literally (no
predictor, 1/n weights, r = r_min, the eq. (8) check with the smart-Laplacian
quality test of its section 5) with and without the check.
"""
from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

from warp_opt.cases import build_case, load_case
from warp_opt.cases.run import run_case
from warp_opt.morph import Morpher, warm_up
from warp_opt.morph.driver import PAPER_LITERAL

ROOT = Path(__file__).resolve().parents[2]
SIZES = {"duct3d": (0.6, 0.4, 0.265), "wedge3d": (0.5, 0.25, 0.175)}
PAPER = {"duct3d": "0.810 / 0.113 -> 0.823 / 0.116", "wedge3d": "0.810 / 0.113 -> 0.777 / 0.153"}


def main():
    warm_up(3)
    gen = ROOT / "docs" / "generated"
    figs = ROOT / "docs" / "figures"
    print("| case | size | nodes | tetrahedra | inverted by the motion | variant | final inverted (fraction) "
          "| valid | mean / std | min | sweeps | morph s | gmsh s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, sizes in SIZES.items():
        for size in sizes:
            case = load_case(ROOT / "cases" / f"{name}.toml")
            case.tables["mesh"]["size"] = size
            out = gen / f"{name}_{size}"
            rep = run_case(case, out, figures=(size == sizes[0] or size == sizes[-1]))
            (out / "report.json").write_text(json.dumps(rep, indent=1))
            if size == sizes[-1]:
                for png in ("cut.png", "inverted_history.png", "quality_histogram.png"):
                    if (out / png).exists():
                        shutil.copy(out / png, figs / f"{name}_{png}")
            q0 = rep["initial_quality"]
            row = (f"| {name} | {size} | {rep['nodes']} | {rep['cells']} | {rep['inverted_prescribed']} "
                   f"({100 * rep['inverted_fraction_prescribed']:.2f} %) |")
            print(f"{row} initial | - | - | {q0['mean']:.3f} / {q0['std']:.3f} | {q0['min']:.3f} | - | - | - |")
            q = rep["final_quality"]
            print(f"{row} ours (default) | {rep['inverted']} | {rep['valid']} | {q['mean']:.3f} / {q['std']:.3f} | "
                  f"{q['min']:.3f} | {rep['iterations']} | {rep['seconds']:.1f} | {rep['gmsh_seconds']:.1f} |")
            sys.stdout.flush()
            built = build_case(case)
            m = case.table("morph")
            for label, opts in (("ours without eq. (8)", dict(check=False, fade=m["fade"])),
                                ("paper literal, eq. (8) on", dict(PAPER_LITERAL, guard=1, predictor=False)),
                                ("paper literal, eq. (8) off", dict(PAPER_LITERAL, guard=1, predictor=False,
                                                                    check=False))):
                t0 = time.perf_counter()
                r = Morpher(built.mesh, built.treatment, max_substeps=1, **opts).morph(built.motion).report
                q = r.quality
                print(f"{row} {label} | {r.inverted} ({100 * r.inverted / r.cells:.3f} %) | {r.valid} | "
                      f"{q['mean']:.3f} / {q['std']:.3f} | {q['min']:.3f} | {r.iterations} | "
                      f"{time.perf_counter() - t0:.1f} | - |", flush=True)
        print(f"| {name} | paper | | | | paper (mean / std before -> after) | | | {PAPER[name]} | | | | |")


if __name__ == "__main__":
    main()
