"""docs/compressible.md: grid convergence at Mach 0.6 on the shipped case's mesh family.

``cases/lrn_like_cascade.toml`` at its design point (inlet angle 41 deg, Mach 0.6, Re 1.45e5, SST,
the y+ = 1 wall layer), its base mesh refined 0, 1 and 2 times (``[mesh] refine``), every solve
cold and converged ten times tighter than the evaluator's defaults; the observed order, the
extrapolated values and the fine-grid GCI of Celik et al. (2008), as the incompressible grid study
of ``openfoam_verification.py --grid``.

    python docs/scripts/compressible_grid.py [--resume]

Writes ``docs/generated/compressible_grid.json`` and ``.md`` after every level (``--resume``
keeps the levels already there).
"""
from __future__ import annotations

import json
import re
import sys
import tempfile
from pathlib import Path

from openfoam_verification import OUT, ROOT, _with, grid_table, richardson, solve

CASE = ROOT / "cases" / "lrn_like_cascade.toml"
KEYS = ("mach_inlet", "mach_exit", "isentropic_mach_max", "mach_max", "pressure_ratio", "outlet_pressure_steps")
#: ten times tighter than the defaults; the Mach number within 0.001 is the evaluator's own rule
CONVERGENCE = {"residual_tolerance": 3.0e-5, "loss_tolerance": 5.0e-4, "angle_tolerance": 0.005, "timeout": 10800.0,
               # a cold run on the twice-refined mesh is still settling after the case's 3 000
               "max_iterations": 20000,
               # the twice-refined mesh's SIMPLE iteration does not settle at the default 0.02; every
               # level takes the same factor (a steady answer does not depend on it)
               "density_relaxation": 0.01}


def design_point(text: str) -> str:
    """The case at its design point alone: no operating points, the plain objectives."""
    text = re.sub(r"(?m)^operating_points = .*\n", "", text)
    return re.sub(r'(?m)^objectives = \["loss@design", "loss@off_design"\].*$', 'objectives = ["loss"]', text)


def main() -> int:
    import openfoam_verification as v

    v.KEYS = v.KEYS + KEYS
    text = design_point(CASE.read_text())
    path = OUT / "compressible_grid.json"
    done = json.loads(path.read_text()) if path.is_file() and "--resume" in sys.argv else {}
    rows = {r["refine"]: r for r in done.get("meshes", [])}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if "default_tolerances" not in done:
            done["default_tolerances"] = solve(text, tmp, "mach-grid-0-defaults", morph=False, density_relaxation=0.01)
            path.write_text(json.dumps(done, indent=1, default=float))
        for level in (0, 1, 2):
            if level in rows:
                continue
            t = _with(text, "mesh", f"refine = {level}")
            rows[level] = {"refine": level, **solve(t, tmp, f"mach-grid-{level}", morph=False, **CONVERGENCE)}
            done["meshes"] = [rows[k] for k in sorted(rows)]
            write(done)
    write(done)
    return 0


def write(done: dict) -> None:
    """The JSON and the table of the levels solved so far; the Richardson estimates once all three are."""
    meshes = done["meshes"]
    done["convergence"] = CONVERGENCE
    if len(meshes) == 3:
        hs = [2.0 ** -r["refine"] for r in meshes]
        done.update(loss=richardson(hs, [r["loss_coefficient"] for r in meshes]),
                    outlet_angle=richardson(hs, [r["outlet_angle_deg"] for r in meshes]),
                    loss_mass_averaged=richardson(hs, [r["loss_coefficient_mass_averaged"] for r in meshes]))
        lines = grid_table(done)
    else:
        # grid_table's rows and the default-tolerance line, without the estimates three levels give
        padded = {**done, "meshes": meshes + [meshes[-1]] * (3 - len(meshes)),
                  **{q: {"ratio": 0.0, "convergence": "", "order": None}
                     for q in ("loss", "outlet_angle", "loss_mass_averaged")}}
        lines = grid_table(padded)[:2 + len(meshes)] + grid_table(padded)[5:7]
        lines += ["", f"{len(meshes)} of the 3 levels solved: no Richardson estimate yet."]
    (OUT / "compressible_grid.json").write_text(json.dumps(done, indent=1, default=float))
    lines += ["", "| refine | `mach_inlet` | `isentropic_mach_max` | `mach_max` |", "|---|---|---|---|"]
    lines += [f"| {r['refine']} | {r['mach_inlet']:.4f} | {r['isentropic_mach_max']:.3f} | {r['mach_max']:.3f} |"
              for r in meshes]
    (OUT / "compressible_grid.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    raise SystemExit(main())
