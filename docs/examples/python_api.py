"""warp-opt from Python: morph a mesh, optimise a cascade with pymoo's minimize and the
crash-safe store, plot the front.

    python docs/examples/python_api.py [--case CASE] [--out DIR] [--pop N] [--gen N]

Writes into DIR (default ``python-api-example``): ``rotated.cgns`` (the case's base mesh
with its blade turned by 3 degrees), ``run/`` (every evaluation in evaluations.sqlite, and
run.log) and ``front.png``.  docs/python_api.md explains each step.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.optimize import minimize

from warp_opt import BoundaryMotion, CascadeProblem, Morpher, Rotate, RunStore, treatment_for_mode, write_mesh
from warp_opt.cases import base_geometry, base_mesh, load_case
from warp_opt.optimize.store import ResultStore

ROOT = Path(__file__).resolve().parents[2]


def morph(case, out: Path) -> Path:
    """1. The case's base mesh, its blade turned 3 degrees about the leading edge, morphed."""
    mesh = base_mesh(case, base_geometry(case))
    blade = mesh.group("blade").nodes
    le = mesh.points[blade][np.argmin(mesh.points[blade, 0])]
    morpher = Morpher(mesh, treatment_for_mode(mesh, case.mode), min_quality=case.min_quality)
    result = morpher.morph(BoundaryMotion([Rotate(blade, 3.0, le)]))
    if not result.report.valid:
        raise SystemExit(f"the morph did not reach a valid mesh: {result.report.reason}")
    path = out / "rotated.cgns"
    write_mesh(path, result.mesh, point_data={"displacement": result.mesh.points - mesh.points},
               cell_data={"quality": result.quality})
    print(f"morphed: {mesh.n_nodes} nodes, minimum quality {result.quality.min():.3f} -> {path}")
    return path


def optimise(case, out: Path, pop: int, gen: int):
    """2. NSGA-II through pymoo's own minimize; RunStore stores each evaluation as it completes."""
    problem = CascadeProblem(case)
    res = minimize(problem, NSGA2(pop_size=pop), ("n_gen", gen), seed=1, callback=RunStore(out / "run"))
    with ResultStore(out / "run") as store:
        records = store.records()
    print(f"optimised: {len(records)} evaluations stored, {len(np.atleast_2d(res.F))} designs on the front")
    return problem, res, records


def plot_front(problem, res, records, out: Path) -> Path:
    """3. Every evaluated design and the final front, on a matplotlib Figure (no pyplot)."""
    fig = Figure(figsize=(6.0, 4.5))
    ax = fig.add_subplot()
    for feasible, style in ((False, dict(c="#e0a0a0", marker="x", label="scored, a constraint violated")),
                            (True, dict(c="0.5", label="scored, feasible"))):
        F = np.array([r["F"] for r in records if r["status"] == "ok" and r["feasible"] == feasible])
        if len(F):
            ax.scatter(F[:, 0], F[:, 1], s=14, **style)
    if res.F is not None:
        front = np.atleast_2d(res.F)
        front = front[np.argsort(front[:, 0])]
        ax.plot(front[:, 0], front[:, 1], "o-", c="C3", label="final front")
    ax.set_xlabel(problem.objective_names[0])
    ax.set_ylabel(problem.objective_names[1])
    ax.legend()
    path = out / "front.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    print(f"plotted: {path}")
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", default=str(ROOT / "cases" / "compressor_cascade.toml"))
    p.add_argument("--out", default="python-api-example")
    p.add_argument("--pop", type=int, default=8)
    p.add_argument("--gen", type=int, default=3)
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    case = load_case(args.case)
    morph(case, out)
    problem, res, records = optimise(case, out, args.pop, args.gen)
    plot_front(problem, res, records, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
