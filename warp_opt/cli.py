"""The ``warp-opt`` command line: argparse subcommands, ``main(argv=None) -> int``.

Exit status: 0 success, 1 the morph (or design) could not reach a valid mesh,
2 bad input (one line on stderr, no traceback, no output file left behind).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

from . import __version__
from .errors import InputError, WarpOptError


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: '{text}'") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: '{text}'")
    return v


class _Ordered(argparse.Action):
    """Collect --translate / --rotate / --boundary-file in command-line order: motions compose."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = list(getattr(namespace, self.dest) or [])
        items.append((option_string.lstrip("-").split("-")[0], values))
        setattr(namespace, self.dest, items)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors with exit status 2 in one line (it already does) and
    never prints a traceback."""

    def error(self, message):
        self.exit(2, f"warp-opt: error: {message}\n")


# -- morph -------------------------------------------------------------------------------
def _motion_from_args(mesh, args):
    from .boundary import BoundaryMotion, Rotate, Translate, displacement_motion

    motions = []
    for kind, spec in args.motions or []:
        if kind == "translate":
            group, *nums = spec
            if len(nums) != mesh.dim:
                raise InputError(f"--translate {group}: expected {mesh.dim} numbers for a "
                                 f"{mesh.dim}D mesh, got {len(nums)}")
            motions.append(Translate(mesh.group(group).nodes, np.array([_num(v, "--translate") for v in nums])))
        elif kind == "rotate":
            group, *nums = spec
            if len(nums) != 3:
                raise InputError(f"--rotate {group}: expected DEG CX CY, got {len(nums)} numbers")
            deg, cx, cy = (_num(v, "--rotate") for v in nums)
            center = np.array([cx, cy] + [0.0] * (mesh.dim - 2))
            motions.append(Rotate(mesh.group(group).nodes, deg, center))
        else:
            from .geometry.mapping import map_contour_file
            motions.append(map_contour_file(mesh, *spec))
    if args.displace:
        motions.append(displacement_motion(mesh, _load_npy(args.displace)))
    return BoundaryMotion(motions)


def _num(text, flag) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{flag}: not a number: '{text}'") from None
    if not math.isfinite(v):
        raise InputError(f"{flag}: not a finite number: '{text}'")
    return v


def _load_npy(path):
    import os
    if not os.path.isfile(path):
        raise InputError(f"cannot read '{path}': no such file")
    try:
        return np.load(path, allow_pickle=False)
    except Exception as e:  # numpy raises ValueError/OSError/UnpicklingError for bad files
        raise InputError(f"cannot read '{path}' as a .npy array: {e}") from None


def _treatment(mesh, args):
    from .modes import treatment_for_mode
    return treatment_for_mode(mesh, args.mode, periodic=args.periodic)


def cmd_morph(args) -> int:
    from .io import read_mesh, write_mesh
    from .morph import Morpher
    from .progress import Progress

    mesh = read_mesh(args.mesh)
    motion = _motion_from_args(mesh, args)
    treatment = _treatment(mesh, args)
    morpher = Morpher(mesh, treatment, method=args.method, min_quality=args.min_quality)
    with Progress("morph", not args.json) as bar:
        result = morpher.morph(motion, progress=bar)
    rep = result.report
    out = rep.as_dict()
    out.pop("inverted_history")
    out["periodic_error"] = max([p.error(result.mesh.points) for p in result.mesh.periodic], default=0.0)
    out["output"] = None
    if args.out and (rep.valid or args.force):
        data = {}
        if not args.out.lower().endswith((".su2", ".msh")):   # only VTK-like formats hold fields
            data = {"point_data": {"displacement": result.mesh.points - mesh.points},
                    "cell_data": {"quality": result.quality}}
        write_mesh(args.out, result.mesh, **data)
        out["output"] = args.out
    if args.json:
        print(json.dumps(out))
    else:
        q0, q = rep.initial_quality, rep.quality
        status = "valid" if rep.valid else f"NOT valid: {rep.reason}"
        print(f"{rep.nodes} nodes, {rep.cells} cells: {status}")
        print(f"  quality mean/std/min  initial {q0['mean']:.4f}/{q0['std']:.4f}/{q0['min']:.4f}"
              f"  final {q['mean']:.4f}/{q['std']:.4f}/{q['min']:.4f}")
        print(f"  inverted: {rep.inverted_prescribed} after the prescribed motion, "
              f"{rep.inverted_predictor} after the predictor, {rep.inverted} at the end")
        print(f"  {rep.iterations} sweeps in {rep.substeps} sub-step(s), {rep.seconds:.3f} s "
              f"(set-up {rep.setup_seconds:.3f} s)")
        if out["output"]:
            print(f"  written: {out['output']}")
        elif args.out:
            print("  no output written (use --force to write an invalid mesh)")
    return 0 if rep.valid else 1


def _add_morph(sub):
    from .morph.driver import METHODS

    p = sub.add_parser("morph", help="adapt a mesh to a prescribed boundary motion")
    p.add_argument("mesh", help="input mesh (.msh, .su2, .vtu, .mesh, ...)")
    p.add_argument("--translate", nargs="+", action=_Ordered, dest="motions", metavar=("GROUP", "D"),
                   help="translate GROUP by DX DY [DZ] (repeatable)")
    p.add_argument("--rotate", nargs="+", action=_Ordered, dest="motions", metavar=("GROUP", "X"),
                   help="rotate GROUP by DEG counter-clockwise about (CX, CY) (repeatable)")
    p.add_argument("--displace", metavar="FILE.npy",
                   help="(N, dim) prescribed displacement of boundary nodes (interior rows ignored)")
    p.add_argument("--boundary-file", nargs=2, action=_Ordered, dest="motions", metavar=("GROUP", "FILE"),
                   help="new contour for GROUP (x y per line), mapped by arc length from the leading edge")
    p.add_argument("--method", choices=METHODS, default="constrained")
    p.add_argument("--mode", default="fixed", choices=("fixed", "free-periodic", "free-all"),
                   help="treatment of the outer boundary (default fixed)")
    p.add_argument("--periodic", nargs=2, metavar=("GROUP_A", "GROUP_B"),
                   help="periodic groups, for meshes whose pairs are not stored in the file")
    p.add_argument("--min-quality", type=_finite, default=0.01, metavar="Q",
                   help="validity threshold on the mean-ratio quality (default 0.01)")
    p.add_argument("--out", metavar="FILE", help="output mesh; format from the extension")
    p.add_argument("--force", action="store_true", help="write the output even if it is not valid")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_morph)


# -- case ----------------------------------------------------------------------------------
def cmd_case(args) -> int:
    from .cases import load_case
    from .progress import Progress
    from .runner import run_case

    case = load_case(args.case)
    if args.size is not None:
        if args.size <= 0:
            raise InputError("--size must be positive")
        case.tables["mesh"]["size"] = args.size
    with Progress(f"case {case.name}", not args.json) as bar:
        report = run_case(case, args.out, progress=bar, threads=args.threads)
    if args.json:
        print(json.dumps({k: v for k, v in report.items() if k != "inverted_history"}))
    else:
        if not report.get("nodes"):
            print(f"{case.name} ({case.mode}): infeasible: {report['reason']}")
            return 1
        q0, q = report["initial_quality"], report["final_quality"]
        status = "valid" if report["valid"] else f"NOT valid: {report['reason']}"
        print(f"{case.name} ({case.mode}): {report['nodes']} nodes, {report['cells']} cells: {status}")
        print(f"  quality mean/std/min  initial {q0['mean']:.4f}/{q0['std']:.4f}/{q0['min']:.4f}"
              f"  final {q['mean']:.4f}/{q['std']:.4f}/{q['min']:.4f}")
        if "gap" in report:
            print(f"  gap {report['gap']:.4g} ({100 * report['gap_fraction_of_pitch']:.1f} % of the pitch), "
                  f"periodic error {report['periodic_error']:.2e}")
        if "axis_ratio_mid" in report:
            print(f"  cross-section axis ratio at mid-length {report['axis_ratio_mid']:.3f}")
        print(f"  inverted after the prescribed motion {report['inverted_prescribed']} "
              f"({100 * report['inverted_fraction_prescribed']:.2f} %), largest free-node motion "
              f"{report['max_free_motion']:.4g}")
        print(f"  morph {report['seconds']:.3f} s ({report['iterations']} sweeps); gmsh made the base mesh "
              f"in {report['gmsh_seconds']:.3f} s")
        if args.out:
            print(f"  written into {args.out}/: initial.msh, final.msh and PNG figures")
    return 0 if report["valid"] else 1


def _add_case(sub):
    p = sub.add_parser("case", help="run a case file: base mesh, design change, morph, report")
    p.add_argument("case", help="case file (TOML), e.g. cases/paper_fixed.toml")
    p.add_argument("--out", metavar="DIR", help="write initial.msh, final.msh and PNG figures here")
    p.add_argument("--threads", type=int, default=1, help="gmsh threads for the base mesh (default 1)")
    p.add_argument("--size", type=_finite, metavar="S",
                   help="override the case's [mesh] size (smaller is finer)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_case)


# -- bench ---------------------------------------------------------------------------------
def cmd_bench(args) -> int:
    from .bench import run
    from .progress import Progress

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


def _add_bench(sub):
    p = sub.add_parser("bench", help="morph against gmsh regeneration at several sizes, side by side")
    p.add_argument("--quick", action="store_true", help="small sizes only (under two minutes)")
    p.add_argument("--out", metavar="DIR", help="write performance.png (log-log) here")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_bench)


# -- main ----------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="warp-opt", description="Adapt an existing CFD mesh to a new shape instead of "
                     "regenerating it: mesh morphing for evolutionary shape optimisation.")
    parser.add_argument("--version", action="version", version=f"warp-opt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_morph(sub)
    _add_case(sub)
    _add_bench(sub)
    for extra in _EXTRA_COMMANDS:
        extra(sub)
    return parser


def _pipeline_commands(sub):
    """optimize, sweep and evaluate live in their own modules (they only compose the library)."""
    from . import cli_evaluate, cli_pipeline
    cli_pipeline.add_commands(sub)
    cli_evaluate.add_evaluate(sub)


_EXTRA_COMMANDS: list = [_pipeline_commands]


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:          # usage errors (2) and --help / --version (0)
        return int(e.code or 0)
    try:
        return args.func(args)
    except WarpOptError as e:
        print(f"warp-opt: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("warp-opt: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("warp-opt: error: out of memory", file=sys.stderr)
        return 2
    except Exception as e:  # a bug: still one line, the traceback on request
        if os.environ.get("WARP_OPT_DEBUG"):
            raise
        print(f"warp-opt: internal error: {type(e).__name__}: {e} (set WARP_OPT_DEBUG=1 for the traceback)",
              file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
