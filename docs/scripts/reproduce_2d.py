"""Run the paper's four 2D cascade cases; write the figures and the table of docs/reproduction.md.

    python docs/scripts/reproduce_2d.py          # ~10 s
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

from warp_opt import plotting as figures
from warp_opt.cases import build_case, load_case
from warp_opt.cases.run import run_case
from warp_opt.morph import Morpher

ROOT = Path(__file__).resolve().parents[2]
FIG = ROOT / "docs" / "figures"
GEN = ROOT / "docs" / "generated"
PAPER = {  # section 4: mean / std of the quality
    "initial": (0.915, 0.088), "paper_fixed": (0.812, 0.164), "paper_free_periodic": (0.840, 0.154),
    "paper_free_all": (0.909, 0.095), "paper_thick": (0.443, 0.346)}


def main():
    FIG.mkdir(parents=True, exist_ok=True)
    GEN.mkdir(parents=True, exist_ok=True)
    rows, hist = [], {}
    for name in ("paper_fixed", "paper_free_periodic", "paper_free_all", "paper_thick"):
        case = load_case(ROOT / "cases" / f"{name}.toml")
        out = GEN / name
        rep = run_case(case, out)
        for png in ("mesh.png", "quality_histogram.png"):
            shutil.copy(out / png, FIG / f"{name}_{png}")
        built = build_case(case)
        r = Morpher(built.mesh, built.treatment).morph(built.motion)
        if not hist:
            hist["initial"] = Morpher(built.mesh).initial_quality
        if name != "paper_thick":
            hist[case.mode] = r.quality
        rows.append((name, rep))
        (out / "report.json").write_text(json.dumps(rep, indent=1))
    figures.quality_histograms(hist, FIG / "fig6_quality_histograms.png")
    q0 = rows[0][1]["initial_quality"]
    lines = ["| case | mode | paper mean / std | ours mean / std | ours min | ours final/initial mean | "
             "paper final/initial | gap (% pitch) | gap cells mean / min q | first-cell height ratio min..max | "
             "sweeps | morph s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|",
             f"| initial | - | {PAPER['initial'][0]:.3f} / {PAPER['initial'][1]:.3f} | {q0['mean']:.3f} / "
             f"{q0['std']:.3f} | {q0['min']:.3f} | 1 | 1 | - | - | - | - | - |"]
    for name, r in rows:
        q, p = r["final_quality"], PAPER[name]
        fch = r["first_cell_height"]
        lines.append(
            f"| {name} | {r['mode']} | {p[0]:.3f} / {p[1]:.3f} | {q['mean']:.3f} / {q['std']:.3f} | {q['min']:.3f} | "
            f"{q['mean'] / r['initial_quality']['mean']:.3f} | {p[0] / PAPER['initial'][0]:.3f} | "
            f"{100 * r['gap_fraction_of_pitch']:.1f} | {r['gap_quality']['mean']:.3f} / {r['gap_quality']['min']:.3f} | "
            f"{fch['min_ratio']:.2f}..{fch['max_ratio']:.2f} | {r['iterations']} | {r['seconds']:.2f} |")
    table = "\n".join(lines)
    (GEN / "reproduction_2d.md").write_text(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
