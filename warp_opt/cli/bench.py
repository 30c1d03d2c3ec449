"""``warp-opt bench``: morphing against gmsh regeneration, side by side."""
from __future__ import annotations

import json


def cmd_bench(args) -> int:
    from warp_opt.bench import run
    from warp_opt.optimize.progress import Progress

    with Progress("bench", not args.json) as bar:
        results = run(quick=args.quick, progress=bar, out_dir=args.out)
    if args.json:
        print(json.dumps(results))
        return 0
    for kind in ("2d", "3d"):
        rows = results[kind]["rows"]
        print(f"{'2D cascade, blade shifted to a 10 % gap (fixed)' if kind == '2d' else '3D duct, circle to ellipse 1.8'}:")
        print("   cells     nodes   gmsh s  morph s  ratio  reuse s  ratio  jit s  laplace s  sweeps  valid  "
              "mean q  min q  peak MB  kB/cell")
        for r in rows:
            if "error" in r:
                print(f"  size {r['size']}: failed: {r['error']}")
                continue
            print(f"{r['cells']:8d} {r['nodes']:9d} {r['gmsh_seconds']:8.2f} {r['morph_seconds']:8.2f} "
                  f"{r['ratio_to_gmsh']:6.2f} {r['reuse_seconds']:8.2f} {r['reuse_ratio_to_gmsh']:6.2f} "
                  f"{r['jit_seconds']:6.2f} {r['laplace_seconds']:10.2f} {r['iterations']:7d} {str(r['valid']):>6} "
                  f"{r['quality']['mean']:7.3f} {r['quality']['min']:6.3f} {r['peak_rss_mb']:8.0f} "
                  f"{r['kb_per_cell']:8.2f}")
            cli = r.get("cli")
            if cli and "seconds" in cli:
                print(f"{'':17s} `warp-opt morph --json` on gmsh's own file: {cli['seconds']:.2f} s "
                      f"({100.0 * (cli['seconds'] / r['morph_seconds'] - 1.0):+.0f} % of the morph above), "
                      f"valid {cli['valid']}")
            ref = r.get("delaunay")
            if ref:
                print(f"{'':17s} gmsh's Delaunay mesher on the same geometry: {ref['cells']} cells in "
                      f"{ref['gmsh_seconds']:.2f} s (the morph above: {ref['ratio']:.2f} x that)")
        exp = results[kind]["exponent"]
        if exp is not None:
            print(f"  morph time ~ N^{exp:.2f} (first design), N^{results[kind]['exponent_reuse']:.2f} (set-up reused)")
    print(f"{results['seconds']:.0f} s in all")
    return 0


def add_command(sub):
    p = sub.add_parser("bench", help="morph against gmsh regeneration at several sizes, side by side")
    p.add_argument("--quick", action="store_true", help="small sizes only (about 20 s on 2 cores)")
    p.add_argument("--out", metavar="DIR", help="write performance.png (log-log) here")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_bench)


