"""docs/compressible.md, the shipped case: its three base designs (one per operating point), then
designs solved warm at every point with their morph, timed.

    python docs/scripts/lrn_like_design_times.py [RUN_DIR] [N] [--replay] [--parallel]

RUN_DIR (default ``run-lrn``) keeps the base designs' fields: a second call reuses them.  The
designs: the lattice shifted by a quarter of its box (the base blade translated), then N - 1
designs uniform in half the box (seed 1).  With ``--replay`` RUN_DIR is a copy of an optimisation's
run directory (``warp-opt optimize cases/lrn_like_cascade.toml --out RUN_DIR``): its base designs
are reused and its first N stored designs inside the bands are solved again, each beside the
iterations and outlet-pressure steps the run stored (iterations are exact, so the two agree
whatever the machine's load; seconds are not).  Prints each base design and, per design, the
seconds and every point's iterations, Mach number, loss and outlet-pressure steps; the replay
ends with the totals.  Every point is solved: the answers the run kept are not read back.  With
``--parallel`` each design is a task of a local Dask cluster of two one-thread workers, its points
tasks of their own, as ``warp-opt optimize --workers 2`` runs them (two points at a time).
"""
import os
import sys
import time
from pathlib import Path

import numpy as np

from warp_opt.optimize.problem import CascadeProblem
from warp_opt.optimize.store import ResultStore

ROOT = Path(__file__).resolve().parents[2]
args = [a for a in sys.argv[1:] if not a.startswith("--")]
replay = "--replay" in sys.argv
parallel = "--parallel" in sys.argv
run = Path(args[0] if args else "run-lrn").resolve()
n = int(args[1]) if len(args) > 1 else 4
KEYS = ("loss_coefficient", "outlet_angle_deg", "mach_inlet", "iterations", "seconds", "isentropic_mach_max")


def show(label, r):
    steps = [(round(q["p2"], 2), round(q["mach"], 4)) for q in r.get("outlet_pressure_steps", [])]
    print(f"  {label}", {k: r.get(k) for k in KEYS}, "steps", steps, flush=True)


def points(rec):
    return (rec.get("info") or {}).get("evaluator", {}).get("points") or {}


def designs(p):
    """(x, the stored record or None) of the designs to solve."""
    if replay:
        with ResultStore(run) as store:
            stored = [r for r in store.records() if points(r)]
        return [(np.asarray(r["x"], float), r) for r in stored[:n]]
    rng = np.random.default_rng(1)
    return [(0.5 * (p.xl + p.xu) + (rng.uniform(-0.5, 0.5, p.n_var) if k else np.full(p.n_var, 0.25))
             * (p.xu - p.xl), None) for k in range(n)]


print("load:", os.getloadavg())
p = CascadeProblem(ROOT / "cases" / "lrn_like_cascade.toml", workdir=str(run / "work"))
p.keep_base_mesh(run)
p.prepare()
t = time.perf_counter()
state = p.prepare_evaluator(run)
print(f"base designs: {time.perf_counter() - t:.1f} s; errors: {state.get('base_errors')}")
for point in state["points"].values():
    point.pop("solved_dir", None)       # solve every point, as the run did
client = None
if parallel:
    from distributed import Client, LocalCluster
    client = Client(LocalCluster(n_workers=2, threads_per_worker=1, processes=True))


def evaluate(x):
    if client is None:
        return p.evaluate_design(x).record
    t0 = time.perf_counter()
    rec = client.submit(p.evaluate_design, x, pure=False).result().record
    rec["seconds"]["wall"] = time.perf_counter() - t0
    return rec


for label, s in state["points"].items():
    show(label, s.get("base") or {})
totals = np.zeros(4)
for k, (x, old) in enumerate(designs(p)):
    print("load:", os.getloadavg())
    rec = evaluate(x)
    print(f"design {k}: {rec['status']} {rec['reason']} seconds {rec['seconds']}", flush=True)
    for label, r in points(rec).items():
        show(label, r)
        if old is not None:
            o = points(old)[label]
            print(f"    stored: {o['iterations']} iterations, loss {o['loss_coefficient']:.5f}, steps "
                  f"{[round(q['mach'], 4) for q in o['outlet_pressure_steps']]}")
            totals += [r["iterations"], o["iterations"], len(r["outlet_pressure_steps"]),
                       len(o["outlet_pressure_steps"])]
if replay:
    print(f"total iterations {totals[0]:.0f} now against {totals[1]:.0f} stored "
          f"({totals[0] / totals[1]:.3f}); outlet-pressure runs {totals[2]:.0f} against {totals[3]:.0f}")
