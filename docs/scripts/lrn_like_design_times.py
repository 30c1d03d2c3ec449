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
tasks of their own, as ``warp-opt optimize --workers 2`` runs them (two points at a time), and
solved again one point after another in this process, the two timed side by side (in turn which
goes first); the script ends with the ratio of their wall times.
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


def main() -> None:
    # the body of a function: the Dask workers of --parallel import this module, and must not run it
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
        client.run(lambda problem: bool(problem.context), p)   # each worker's morph context built, untimed

    def evaluate(x, on_cluster: bool):
        """The design's record, its wall time in ``seconds['wall']``."""
        t0 = time.perf_counter()
        rec = client.submit(p.evaluate_design, x, pure=False).result().record if on_cluster else \
            p.evaluate_design(x).record
        rec["seconds"]["wall"] = time.perf_counter() - t0
        return rec

    for label, s in state["points"].items():
        show(label, s.get("base") or {})
    totals = np.zeros(4)
    walls = []
    for k, (x, old) in enumerate(designs(p)):
        print("load:", os.getloadavg())
        if parallel:
            order = (True, False) if k % 2 else (False, True)
            both = {on: evaluate(x, on) for on in order}
            rec = both[True]
            walls.append((both[True]["seconds"]["wall"], both[False]["seconds"]["wall"]))
            print(f"design {k}: points in parallel {walls[-1][0]:.1f} s, one after another {walls[-1][1]:.1f} s "
                  f"(ratio {walls[-1][0] / walls[-1][1]:.3f}); losses equal: "
                  f"{both[True]['F'] == both[False]['F']}")
        else:
            rec = evaluate(x, False)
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
    if walls:
        w = np.array(walls)
        print(f"wall seconds a design, points in parallel: median {np.median(w[:, 0]):.1f}, mean {w[:, 0].mean():.1f}, "
              f"largest {w[:, 0].max():.1f}; one after another: median {np.median(w[:, 1]):.1f}, mean "
              f"{w[:, 1].mean():.1f}, largest {w[:, 1].max():.1f}; ratio of the sums {w[:, 0].sum() / w[:, 1].sum():.3f}, "
              f"median ratio {np.median(w[:, 0] / w[:, 1]):.3f}")


if __name__ == "__main__":
    main()
