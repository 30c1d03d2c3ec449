"""The openfoam evaluator on a wall-resolved passage (docs/openfoam.md, "On a wall-resolved mesh").

The shipped case's triangle mesh puts the first cell at y+ 30 and the boundary layer in 3-5
cells.  This script measures what a quadrilateral wall layer (first height 8e-5 chord, y+ ~1,
growth 1.2, 2 % of the chord thick; gmsh's BoundaryLayer field) changes:

1. the outlet angle against the inviscid one: the README case's blade at 38 deg and a lightly
   loaded blade (18 deg camber) at its leading-edge metal angle, on triangles and on the wall
   layer, k-omega SST and Spalart-Allmaras; the outlet one chord or three behind the blade;
   where SST's suction-side wall shear reverses;
2. three wall-layer meshes, every length scale refined by about sqrt(2) (the far-field size,
   the blade spacing and the first height), with a Richardson estimate;
3. a design's morphed mesh against one regenerated around it, and the blade translated with
   the periodic boundaries fixed.

    python docs/scripts/openfoam_wall_layer.py [--out DIR]    (about 3 minutes)

Writes ``openfoam_wall_layer.json`` in ``--out``.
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
from openfoam_validation import CASE, _case, _with, morphed, richardson

WALL_LAYER = "boundary_layer = {{ first_height = {h:g}, ratio = 1.2, thickness = 0.02, quads = true }}"
#: a lightly loaded blade of the same family: 18 deg camber, at its leading-edge metal angle
LIGHT = {"inlet_metal_angle": 30.0, "outlet_metal_angle": 12.0, "stagger": 21.0}


def variant(text: str, wall_layer: float | None = None, **keys) -> str:
    """The case text with a wall layer of first height ``wall_layer`` and ``key = value`` lines replaced."""
    if wall_layer:
        text = _with(text, "mesh", WALL_LAYER.format(h=wall_layer))
        # the layer's stretched cells: the validity rule's relative quality (docs/viscous.md)
        text = text.replace("min_quality = 0.01", "min_quality = 0.01\nmin_relative_quality = 0.2")
    for key, value in keys.items():
        text, n = re.subn(rf"(?m)^{key} = \S+", f"{key} = {value}", text, count=1)
        if n != 1:
            raise SystemExit(f"no key {key} in the case")
    return text


def reversed_suction_side(case_dir) -> list | None:
    """[first, last] x/c where the suction side's wall shear points upstream (None if nowhere)."""
    from warp_opt.evaluate.openfoam.fields import latest_time, patch_values
    from warp_opt.evaluate.openfoam.run import run_tool

    case_dir = Path(case_dir)
    run_tool(["simpleFoam", "-case", str(case_dir), "-postProcess", "-func", "wallShearStress", "-latestTime"],
             case_dir, 120.0, "log.wallShearStress")
    pm = case_dir / "constant" / "polyMesh"

    def body(name):
        m = re.search(r"\n(\d+)\n\(\n(.*?)\n\)\n", (pm / name).read_text(), re.S)
        return m.group(2)

    points = np.array(body("points").replace("(", " ").replace(")", " ").split(), float).reshape(-1, 3)[:, :2]
    b = re.search(r"blade\s*\{[^}]*nFaces\s+(\d+);[^}]*startFace\s+(\d+);", (pm / "boundary").read_text(), re.S)
    n, start = int(b.group(1)), int(b.group(2))
    faces = body("faces").splitlines()[start:start + n]
    centres = np.array([points[[int(v) for v in f[f.index("(") + 1:-1].split()]].mean(axis=0) for f in faces])
    final = latest_time(case_dir)
    tau = patch_values(final / "wallShearStress", "blade", n)[:, :2]
    p = patch_values(final / "p0", "blade", n)
    le, te = centres[np.argmin(centres[:, 0])], centres[np.argmax(centres[:, 0])]
    d = (te - le) / np.linalg.norm(te - le)
    x_c = (centres - le) @ d / np.linalg.norm(te - le)
    offset = d[0] * (centres - le)[:, 1] - d[1] * (centres - le)[:, 0]
    # the two sides split at the middle of each chordwise bin (the camber line), not at the chord line
    upper = np.zeros(n, bool)
    bins = np.clip((x_c * 50).astype(int), 0, 49)
    for i in np.unique(bins):
        m = bins == i
        upper[m] = offset[m] > 0.5 * (offset[m].max() + offset[m].min())
    suction = upper if p[upper].mean() < p[~upper].mean() else ~upper
    # OpenFOAM's wallShearStress is the stress on the wall's fluid side: the near-wall flow runs along -tau
    back = suction & (-(tau @ d) < 0) & (x_c > 0.05)
    return [float(x_c[back].min()), float(x_c[back].max())] if back.any() else None


def solve(text: str, tmp: Path, name: str, potential: bool = True, separation: bool = False, **options) -> dict:
    from warp_opt.evaluate.openfoam import OpenFOAMEvaluator
    from warp_opt.evaluate.potential import PotentialEvaluator

    mesh, geometry, _ = morphed(_case(text, tmp, name))
    o = {"inlet_angle": 38.0, "warm_start": False, **options}
    if separation:
        o.update(keep=True, workdir=str(tmp / f"{name}-run"))
    t = time.perf_counter()
    try:
        r = OpenFOAMEvaluator(**o).evaluate(mesh, geometry).info
    except Exception as e:  # noqa: BLE001 - a failed run is a row with its reason
        print(f"  {name}: {e}", flush=True)
        return {"error": str(e)}
    out = {k: r[k] for k in ("loss_coefficient", "outlet_angle_deg", "iterations", "cells", "y_plus")}
    out["seconds"] = time.perf_counter() - t
    if potential:
        out["potential_outlet_angle_deg"] = PotentialEvaluator(inlet_angle=o["inlet_angle"]).solve(
            mesh, geometry).outlet_angle_deg
        out["above_inviscid_deg"] = out["outlet_angle_deg"] - out["potential_outlet_angle_deg"]
    if separation:
        out["suction_side_reversed_x_c"] = reversed_suction_side(r["case_dir"])
    print(f"  {name}: cells {out['cells']}, loss {out['loss_coefficient']:.5f}, outlet {out['outlet_angle_deg']:.3f} deg"
          + (f" ({out['above_inviscid_deg']:+.2f} on the inviscid)" if potential else "")
          + f", y+ {out['y_plus']['mean']:.1f}, {out['iterations']} iterations"
          + (f", reversed {out['suction_side_reversed_x_c']}" if separation else ""), flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "generated"))
    ap.add_argument("--figures", default=str(Path(__file__).resolve().parents[1] / "figures"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = CASE.read_text()
    report: dict = {"wall_layer": WALL_LAYER.format(h=8e-5)}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        print("1. the outlet angle against the inviscid one")
        dev = report["deviation"] = {}
        for blade, keys, a1 in (("readme", {}, 38.0), ("light", LIGHT, 30.0)):
            for mesh, h in (("triangles", None), ("wall_layer", 8e-5)):
                for model in ("kOmegaSST", "SpalartAllmaras"):
                    # SA on the wall layer: Ux stalls near 5e-4 with the objectives steady, so its own target
                    extra = {"residual_tolerance": 1e-3} if (mesh, model) == ("wall_layer", "SpalartAllmaras") else {}
                    dev[f"{blade} {mesh} {model}"] = solve(
                        variant(text, h, **keys), tmp, f"{blade}-{mesh}-{model}", inlet_angle=a1, turbulence=model,
                        separation=model == "kOmegaSST", **extra)
        for mesh, h in (("triangles", None), ("wall_layer", 8e-5)):
            dev[f"readme {mesh} kOmegaSST outlet 3 chords behind"] = solve(
                variant(text, h, x_outlet=4.0), tmp, f"readme-{mesh}-long")

        print("2. three wall-layer meshes")
        grid = []
        for size, n_points, h in ((1.4, 212, 1.13e-4), (1.0, 300, 8e-5), (0.7, 424, 5.66e-5)):
            r = solve(variant(text, h, size=size, n_points=n_points), tmp, f"grid-{size}", potential=False)
            grid.append({"size": size, "n_points": n_points, "first_height": h, **r})
        hs = [1.0 / math.sqrt(r["cells"]) for r in grid]
        report["grid"] = {"meshes": grid, "loss": richardson(hs, [r["loss_coefficient"] for r in grid]),
                          "outlet_angle": richardson(hs, [r["outlet_angle_deg"] for r in grid])}
        print("  loss:", report["grid"]["loss"], "\n  outlet angle:", report["grid"]["outlet_angle"])

        print("3. morphed against regenerated; translated with the periodic boundaries fixed")
        wall = variant(text, 8e-5)
        design = {"inlet_metal_angle": 42.0, "outlet_metal_angle": 2.0, "max_thickness": 0.13}
        morph_r = solve(_with(wall, "design", "\n".join(f"{k} = {v}" for k, v in design.items())), tmp, "morphed",
                        potential=False)
        regen_r = solve(variant(wall, None, **design), tmp, "regenerated", potential=False)
        base = solve(wall, tmp, "base", potential=False)
        fixed_text = _with(re.sub(r'(?m)^mode = "free-all"', 'mode = "fixed"', wall), "design", "pitchwise_shift = 0.08")
        fixed = solve(fixed_text, tmp, "fixed-shift", potential=False)
        report["regenerated"] = {"design": design, "morphed": morph_r, "regenerated": regen_r,
                                 "angle_difference": morph_r["outlet_angle_deg"] - regen_r["outlet_angle_deg"],
                                 "loss_ratio": morph_r["loss_coefficient"] / regen_r["loss_coefficient"] - 1}
        report["translation_fixed"] = {"shift": 0.08, "base": base, "shifted": fixed,
                                       "angle_difference": fixed["outlet_angle_deg"] - base["outlet_angle_deg"],
                                       "loss_ratio": fixed["loss_coefficient"] / base["loss_coefficient"] - 1}
        for key in ("regenerated", "translation_fixed"):
            print(f"  {key}: outlet angle {report[key]['angle_difference']:+.3f} deg, "
                  f"loss {100 * report[key]['loss_ratio']:+.2f} %")
    (out / "openfoam_wall_layer.json").write_text(json.dumps(report, indent=1, default=float))
    figure(report, Path(args.figures) / "openfoam_wall_layer.png")
    return 0


def figure(report: dict, path: Path) -> None:
    """Left: the outlet angle above the inviscid one per blade, mesh and model; right: the wall-layer meshes."""
    from matplotlib.figure import Figure

    from warp_opt.plotting import save

    fig = Figure(figsize=(11, 4.2))
    ax1, ax2 = fig.subplots(1, 2)
    dev = report["deviation"]
    groups = [("README blade, 38 deg", "readme"), ("18-deg camber, 30 deg", "light")]
    x = np.arange(len(groups))
    for j, (mesh, model, label) in enumerate((("triangles", "kOmegaSST", "SST, triangles"),
                                              ("wall_layer", "kOmegaSST", "SST, wall layer"),
                                              ("triangles", "SpalartAllmaras", "SA, triangles"),
                                              ("wall_layer", "SpalartAllmaras", "SA, wall layer"))):
        vals = [dev[f"{key} {mesh} {model}"].get("above_inviscid_deg", np.nan) for _, key in groups]
        ax1.bar(x + (j - 1.5) * 0.2, vals, 0.2, label=label)
    ax1.axhspan(-0.5, 4.0, color="0.9", zorder=0, label="-0.5 to +4 deg")
    ax1.set_xticks(x, [g for g, _ in groups], fontsize=9)
    ax1.set_ylabel("RANS outlet angle - inviscid (deg)")
    ax1.grid(True, axis="y", alpha=0.3)
    ax1.legend(fontsize=8)
    g = report["grid"]
    cells = [m["cells"] for m in g["meshes"]]
    ax2.plot(cells, [m["loss_coefficient"] for m in g["meshes"]], "o-", color="C0", label="loss")
    if g["loss"].get("extrapolated") is not None:
        ax2.axhline(g["loss"]["extrapolated"], color="C0", ls=":",
                    label=f"Richardson {g['loss']['extrapolated']:.5f} (order {g['loss']['order']:.2f})")
    ax2.set_xscale("log")
    ax2.set_xlabel("cells")
    ax2.set_ylabel("loss coefficient")
    ax2.grid(True, alpha=0.3)
    twin = ax2.twinx()
    twin.plot(cells, [m["outlet_angle_deg"] for m in g["meshes"]], "s--", color="C1", label="outlet angle")
    twin.set_ylabel("outlet angle (deg)")
    lines = ax2.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax2.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8)
    fig.suptitle("k-omega SST on triangles and on a quadrilateral wall layer (y+ 1); three wall-layer meshes",
                 fontsize=10)
    save(fig, path)


if __name__ == "__main__":
    raise SystemExit(main())
