"""The openfoam evaluator's validation (docs/openfoam.md): figures and numbers.

On the README case's blade (cases/compressor_cascade_openfoam.toml, its mesh and flow):

1. a blade translated pitchwise in its periodic passage, on its morphed mesh, against the base;
2. a design's morphed mesh against a mesh regenerated around it;
3. the base design on three meshes (cell count doubling), with a Richardson estimate;
4. an incidence sweep: RANS and potential-flow outlet angles, the loss bucket, the
   minimum-loss incidence and its deviation against Carter's rule (the stub's correlation).

    python docs/scripts/openfoam_validation.py [--out docs/generated] [--figures docs/figures]
"""
from __future__ import annotations

import argparse
import json
import math
import re
import tempfile
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "cases" / "compressor_cascade_openfoam.toml"


def _case(text: str, tmp: Path, name: str):
    from warp_opt.cases import load_case
    path = tmp / f"{name}.toml"
    path.write_text(text)
    return load_case(path)


def _with(text: str, table: str, lines: str) -> str:
    """The case text with ``lines`` added to ``[table]`` (created when missing)."""
    if f"[{table}]" in text:
        return text.replace(f"[{table}]", f"[{table}]\n{lines}", 1)
    return text + f"\n[{table}]\n{lines}\n"


def morphed(case):
    """(morphed mesh, design geometry, base mesh) of a case's design change."""
    from warp_opt.cases import build_case
    from warp_opt.morph import Morpher
    built = build_case(case)
    result = Morpher(built.mesh, built.treatment, min_quality=case.min_quality).morph(built.motion)
    if not result.report.valid:
        raise SystemExit(f"{case.name}: the morph gave no valid mesh: {result.report.reason}")
    return result.mesh, built.new, built.mesh


def solve(mesh, geometry, **options):
    from warp_opt.evaluate.openfoam import OpenFOAMEvaluator
    base = {"inlet_angle": 38.0, "warm_start": False}
    t = time.perf_counter()
    r = OpenFOAMEvaluator(**{**base, **options}).evaluate(mesh, geometry).info
    r["wall_seconds"] = time.perf_counter() - t
    print(f"  {options or ''} cells {r['cells']}: loss {r['loss_coefficient']:.5f}, outlet {r['outlet_angle_deg']:.3f} "
          f"deg, {r['iterations']} iterations, {r['wall_seconds']:.1f} s", flush=True)
    return r


def richardson(h, f):
    """Observed order and extrapolated value from three solutions on meshes of representative size h
    (coarse first), any two refinement ratios: the procedure of Celik et al. (2008)."""
    (h1, h2, h3), (f1, f2, f3) = h, f
    r21, r32 = h1 / h2, h2 / h3
    e21, e32 = f1 - f2, f2 - f3
    if e21 == 0 or not 0 < e32 / e21 < 1:
        # oscillating, or the differences growing with refinement: not in the asymptotic range
        return {"order": None, "extrapolated": None, "monotone": e21 * e32 > 0, "converging": False}
    sgn = 1.0
    p = math.log(abs(e21 / e32)) / math.log(r21)
    for _ in range(100):
        q = math.log((r21 ** p - sgn) / (r32 ** p - sgn))
        p = abs(math.log(abs(e21 / e32)) + q) / math.log(r21)
    # extrapolated from the two finest meshes
    ext = (r32 ** p * f3 - f2) / (r32 ** p - 1)
    return {"order": p, "extrapolated": ext, "monotone": True, "converging": True,
            "gci_fine": 1.25 * abs((f2 - f3) / f3) / (r32 ** p - 1)}


def main(argv=None) -> int:
    from warp_opt.cases import base_geometry, base_mesh
    from warp_opt.evaluate.potential import PotentialEvaluator
    from warp_opt.evaluate.stub import carter_deviation

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "generated"))
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures"))
    args = ap.parse_args(argv)
    out, figs = Path(args.out), Path(args.figures)
    out.mkdir(parents=True, exist_ok=True)
    figs.mkdir(parents=True, exist_ok=True)
    text = CASE.read_text()
    report: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base_case = _case(text, tmp, "base")
        mesh0, base0, _ = morphed(base_case)
        print("1. pitchwise translation")
        base = solve(mesh0, base0)
        pitch = base_case.table("cascade")["pitch"]
        shifted_mesh, shifted_geo, _ = morphed(_case(_with(text, "design", f"pitchwise_shift = {0.25 * pitch}"),
                                                     tmp, "shifted"))
        shifted = solve(shifted_mesh, shifted_geo)
        report["translation"] = {"shift": 0.25 * pitch, "base": base, "shifted": shifted,
                                 "angle_difference": shifted["outlet_angle_deg"] - base["outlet_angle_deg"],
                                 "loss_ratio": shifted["loss_coefficient"] / base["loss_coefficient"] - 1}

        # with the periodic boundaries fixed the morph must deform the passage (free-all translates it whole)
        fixed_text = _with(re.sub(r'(?m)^mode = "free-all"', 'mode = "fixed"', text), "design",
                           f"pitchwise_shift = {0.1 * pitch}")
        fmesh, fgeo, fbase = morphed(_case(fixed_text, tmp, "fixed"))
        fixed = solve(fmesh, fgeo)
        moved = np.abs(fmesh.points - fbase.points).max(axis=1)
        report["translation"].update(fixed_shift=0.1 * pitch, fixed=fixed,
                                     fixed_angle_difference=fixed["outlet_angle_deg"] - base["outlet_angle_deg"],
                                     fixed_loss_ratio=fixed["loss_coefficient"] / base["loss_coefficient"] - 1,
                                     fixed_nodes_moved_less_than_shift=int(np.count_nonzero(moved < 0.99 * 0.1 * pitch)))

        print("2. morphed against regenerated")
        design = "inlet_metal_angle = 42.0\noutlet_metal_angle = 2.0\nmax_thickness = 0.13"
        dmesh, dgeo, _ = morphed(_case(_with(text, "design", design), tmp, "design"))
        morph_r = solve(dmesh, dgeo)
        # a mesh generated around the design itself (the design's parameters as the base blade)
        regen_text = text
        for key, value in (("inlet_metal_angle", 42.0), ("outlet_metal_angle", 2.0), ("max_thickness", 0.13)):
            regen_text = re.sub(rf"(?m)^{key} = [0-9.]+", f"{key} = {value}", regen_text, count=1)
        regen_case = _case(regen_text, tmp, "regen")
        rgeo = base_geometry(regen_case)
        regen_r = solve(base_mesh(regen_case, rgeo), rgeo)
        report["regenerated"] = {"design": design, "morphed": morph_r, "regenerated": regen_r,
                                 "angle_difference": morph_r["outlet_angle_deg"] - regen_r["outlet_angle_deg"],
                                 "loss_ratio": morph_r["loss_coefficient"] / regen_r["loss_coefficient"] - 1}

        print("3. three meshes")
        grid = []
        for size in (1.4, 1.0, 0.7):
            c = _case(re.sub(r"(?m)^size = [0-9.]+", f"size = {size}", text), tmp, f"size{size}")
            g = base_geometry(c)
            r = solve(base_mesh(c, g), g)
            grid.append({"size": size, **r})
        h = [1.0 / math.sqrt(r["cells"]) for r in grid]
        report["grid"] = {"meshes": grid,
                          "loss": richardson(h, [r["loss_coefficient"] for r in grid]),
                          "outlet_angle": richardson(h, [r["outlet_angle_deg"] for r in grid])}

        print("4. incidence sweep")
        params = base_case.table("blade")
        solidity = params["chord"] / pitch
        camber = params["inlet_metal_angle"] - params["outlet_metal_angle"]
        carter = params["outlet_metal_angle"] + carter_deviation(camber, params["outlet_metal_angle"], solidity,
                                                                  params["loading"])
        sweep = []
        for a1 in (20.0, 24.0, 28.0, 31.0, 34.0, 36.0, 38.0, 40.0, 42.0, 44.0):
            pot = PotentialEvaluator(inlet_angle=a1).solve(mesh0, base0).outlet_angle_deg
            try:
                r = solve(mesh0, base0, inlet_angle=a1)
                sweep.append({"inlet_angle": a1, "incidence": a1 - params["inlet_metal_angle"], "potential": pot,
                              "rans": r["outlet_angle_deg"], "loss": r["loss_coefficient"],
                              "deviation": r["deviation_deg"], "iterations": r["iterations"]})
            except Exception as e:  # noqa: BLE001 - a failed point is recorded with its reason
                sweep.append({"inlet_angle": a1, "incidence": a1 - params["inlet_metal_angle"], "potential": pot,
                              "error": str(e)})
        ok = [s for s in sweep if "loss" in s]
        best = min(ok, key=lambda s: s["loss"])
        # the bucket's minimum from a parabola through the lowest point and its neighbours
        k = ok.index(best)
        if 0 < k < len(ok) - 1:
            i3 = np.array([ok[j]["incidence"] for j in (k - 1, k, k + 1)])
            l3 = np.array([ok[j]["loss"] for j in (k - 1, k, k + 1)])
            a, b, _ = np.polyfit(i3, l3, 2)
            i_min = float(-b / (2 * a)) if a > 0 else best["incidence"]
        else:
            i_min = best["incidence"]
        report["incidence"] = {"sweep": sweep, "minimum_loss_incidence": i_min, "minimum_loss": best["loss"],
                               "deviation_at_minimum": best["deviation"], "carter_outlet_angle": carter,
                               "carter_deviation": carter - params["outlet_metal_angle"],
                               "stub_reference_incidence": 0.0}

    (out / "openfoam_validation.json").write_text(json.dumps(report, indent=1, default=float))
    _figures(report, figs)
    return 0


def _figures(report: dict, figs: Path) -> None:
    from warp_opt.plotting import save

    inc = report["incidence"]
    ok = [s for s in inc["sweep"] if "loss" in s]
    fig = Figure(figsize=(11, 4.2))
    ax1, ax2 = fig.subplots(1, 2)
    i = [s["incidence"] for s in ok]
    ax1.plot(i, [s["loss"] for s in ok], "o-", label="RANS (simpleFoam, k-omega SST)")
    ax1.axvline(inc["minimum_loss_incidence"], color="k", ls=":", lw=1,
                label=f"minimum-loss incidence {inc['minimum_loss_incidence']:.1f} deg")
    ax1.axvline(inc["stub_reference_incidence"], color="C3", ls="--", lw=1, label="the stub's reference incidence (0)")
    ax1.set_xlabel("incidence i = a1 - inlet metal angle (deg)")
    ax1.set_ylabel("total-pressure loss coefficient")
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=8)
    ax2.plot(i, [s["rans"] for s in ok], "o-", label="RANS")
    ax2.plot([s["incidence"] for s in inc["sweep"]], [s["potential"] for s in inc["sweep"]], "s-",
             label="potential flow (inviscid)")
    ax2.axhline(inc["carter_outlet_angle"], color="C3", ls="--", lw=1, label="Carter's rule (C.1)")
    ax2.set_xlabel("incidence (deg)")
    ax2.set_ylabel("outlet flow angle (deg)")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=8)
    fig.suptitle("README case's blade, Re 5e5: the loss bucket and the outlet angle", fontsize=10)
    save(fig, figs / "openfoam_incidence.png")

    g = report["grid"]
    fig = Figure(figsize=(11, 4.0))
    axes = fig.subplots(1, 2)
    for ax, key, name in ((axes[0], "loss_coefficient", "loss"), (axes[1], "outlet_angle_deg", "outlet_angle")):
        cells = [m["cells"] for m in g["meshes"]]
        ax.plot(cells, [m[key] for m in g["meshes"]], "o-", label="RANS")
        est = g[name]
        if est.get("extrapolated") is not None:
            ax.axhline(est["extrapolated"], color="k", ls=":", label=f"Richardson (order {est['order']:.2f})")
        ax.set_xscale("log")
        ax.set_xlabel("cells")
        ax.set_ylabel(key.replace("_", " "))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Three meshes (cells doubling), base design at 38 deg", fontsize=10)
    save(fig, figs / "openfoam_grid.png")

    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.subplots()
    rows = [("base", report["translation"]["base"]), ("translated", report["translation"]["shifted"]),
            ("translated, fixed", report["translation"]["fixed"]), ("design, morphed", report["regenerated"]["morphed"]),
            ("design, regenerated", report["regenerated"]["regenerated"])]
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r["loss_coefficient"] * 100 for _, r in rows], 0.4, label="loss x 100")
    ax.bar(x + 0.2, [r["outlet_angle_deg"] / 10 for _, r in rows], 0.4, label="outlet angle / 10 deg")
    ax.set_xticks(x, [n for n, _ in rows], fontsize=8)
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_title("Translation invariance and morphed against regenerated meshes", fontsize=9)
    save(fig, figs / "openfoam_invariance.png")


if __name__ == "__main__":
    raise SystemExit(main())
