"""The benchmark tables of docs/performance.md, rendered from docs/generated/bench.json.

    warp-opt bench --out docs/figures --json > docs/generated/bench.json
    python docs/scripts/bench_table.py            # markdown on stdout, pasted into docs/performance.md
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def n(v: int) -> str:
    return f"{v:,}".replace(",", " ")


def main(path: Path) -> None:
    data = json.loads(path.read_text())
    print(f"{data['machine_cpus']} cores, {data['seconds']:.0f} s in all.")
    print()
    print("| case | cells | nodes | gmsh s | morph s (ratio) | reuse s (ratio) | CLI s (vs morph) | JIT s "
          "| plain Laplacian s | sweeps | valid | mean quality initial -> final / min | peak RSS MB (kB/cell) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---|")
    for kind, label in (("2d", "2D cascade"), ("3d", "3D duct")):
        for r in data[kind]["rows"]:
            cli = r.get("cli")
            cli_s = (f"{cli['seconds']:.2f} ({100 * (cli['seconds'] / r['morph_seconds'] - 1):+.0f} %)"
                     if cli else "-")
            print(f"| {label} | {n(r['cells'])} | {n(r['nodes'])} | {r['gmsh_seconds']:.2f} "
                  f"| {r['morph_seconds']:.2f} (**{r['ratio_to_gmsh']:.2f}**) "
                  f"| {r['reuse_seconds']:.2f} (**{r['reuse_ratio_to_gmsh']:.3f}**) | {cli_s} "
                  f"| {r['jit_seconds']:.2f} | {r['laplace_seconds']:.2f} | {r['iterations']} "
                  f"| {'yes' if r['valid'] and r['reuse_valid'] else 'no'} "
                  f"| {r['initial_quality']['mean']:.3f} -> {r['quality']['mean']:.3f} / {r['quality']['min']:.3f} "
                  f"| {r['peak_rss_mb']:.0f} ({r['kb_per_cell']:.2f}) |")
    print()
    print("| duct size | HXT: tetrahedra, s | Delaunay: tetrahedra, s | morph, first design s | morph / Delaunay |")
    print("|---|---|---|---:|---:|")
    for r in data["3d"]["rows"]:
        d = r.get("delaunay")
        if d:
            print(f"| {r['size']:g} | {n(r['cells'])}, {r['gmsh_seconds']:.2f} | {n(d['cells'])}, "
                  f"{d['gmsh_seconds']:.2f} | {r['morph_seconds']:.2f} | {d['ratio']:.2f} |")
    print()
    for kind in ("2d", "3d"):
        print(f"{kind}: exponent {data[kind]['exponent']:.3f}, set-up reused {data[kind]['exponent_reuse']:.3f}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "generated" / "bench.json")
