"""docs/compressible.md: what an optimisation of cases/lrn_like_cascade.toml found, read from its run
directory's store: the feasible designs' objectives, the final non-dominated front with each
design's loss at its three points, and the seconds per design.

    warp-opt optimize cases/lrn_like_cascade.toml --out RUN_DIR      # (the case's surrogate run)
    python docs/scripts/lrn_like_front.py RUN_DIR [--out docs/generated]

Writes ``lrn_like_front.md`` and ``.json`` in ``--out`` and copies the run's ``front.png`` to
docs/figures/lrn_like_front.png when the run wrote one.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sqlite3
import statistics
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def main(argv=None) -> int:
    from pymoo.util.nds.non_dominated_sorting import find_non_dominated

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--out", default=str(ROOT / "docs" / "generated"))
    args = ap.parse_args(argv)
    run = Path(args.run)
    con = sqlite3.connect(f"file:{run / 'evaluations.sqlite'}?mode=ro", uri=True)
    try:
        rows = con.execute("SELECT generation, idx, F, G, status, reason, t_evaluation, t_morph, record "
                           "FROM evaluations WHERE fidelity = 'high' ORDER BY generation, idx").fetchall()
    finally:
        con.close()
    designs = []
    for gen, idx, f, g, status, reason, t_eval, t_morph, record in rows:
        rec = json.loads(record)
        feasible = status == "ok" and all(v <= 0.0 for v in json.loads(g))
        points = ((rec.get("info") or {}).get("evaluator") or {}).get("points") or {}
        designs.append({"generation": gen, "index": idx, "F": json.loads(f), "status": status, "reason": reason,
                        "feasible": feasible, "seconds": (t_eval or 0.0) + (t_morph or 0.0) if status == "ok" else None,
                        "loss": {lab: p.get("loss_coefficient") for lab, p in points.items()},
                        "iterations": {lab: p.get("iterations") for lab, p in points.items()},
                        "answered_by": {lab: p.get("answered_by") for lab, p in points.items()}})
    ok = [d for d in designs if d["feasible"]]
    F = np.array([d["F"] for d in ok]) if ok else np.zeros((0, 2))
    front = [ok[i] for i in find_non_dominated(F)] if len(ok) else []
    front.sort(key=lambda d: d["F"][0])
    seconds = [d["seconds"] for d in designs if d["seconds"] is not None]
    statuses = {}
    for d in designs:
        statuses[d["status"]] = statuses.get(d["status"], 0) + 1
    summary = {"designs": len(designs), "feasible": len(ok), "statuses": statuses, "front": front,
               "seconds": {"median": statistics.median(seconds) if seconds else None,
                           "max": max(seconds) if seconds else None, "n": len(seconds)},
               "cold_answers": sum(1 for d in ok for a in d["answered_by"].values() if a != "warm")}
    base = {}
    for lab in ("+0", "-5", "+5"):
        path = run / "operating_points" / lab / "openfoam_base" / "base.json"
        if path.is_file():
            r = json.loads(path.read_text())
            base[lab] = {"loss": r["result"]["loss_coefficient"], "iterations": r["iterations"],
                         "seconds": r["result"].get("seconds")}
    summary["base"] = base
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "lrn_like_front.json").write_text(json.dumps(summary, indent=1))
    lines = [f"{len(designs)} designs, {len(ok)} feasible ({', '.join(f'{k} {v}' for k, v in statuses.items())}); "
             f"RANS seconds per solved design (three points, the morph included): median "
             f"{summary['seconds']['median']:.1f}, largest {summary['seconds']['max']:.1f}; point answers not from "
             f"the warm start: {summary['cold_answers']}.", "",
             "| generation.design | `loss@design` | `loss@off_design` | loss +0 / -5 / +5 | iterations +0 / -5 / +5 |",
             "|---|---|---|---|---|"]
    if len(base) == 3:
        lo = [base[k]["loss"] for k in ("+0", "-5", "+5")]
        lines.append(f"| base | {lo[0]:.5f} | {(lo[1] + lo[2]) / 2:.5f} | {' / '.join(f'{v:.5f}' for v in lo)} | "
                     f"{' / '.join(str(base[k]['iterations']) for k in ('+0', '-5', '+5'))} (cold) |")
    for d in front:
        lo, it = d["loss"], d["iterations"]
        lines.append(f"| {d['generation']}.{d['index']} | {d['F'][0]:.5f} | {d['F'][1]:.5f} | "
                     f"{' / '.join(f'{lo[k]:.5f}' for k in ('+0', '-5', '+5'))} | "
                     f"{' / '.join(str(it[k]) for k in ('+0', '-5', '+5'))} |")
    (out / "lrn_like_front.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if (run / "front.png").is_file():
        shutil.copy2(run / "front.png", ROOT / "docs" / "figures" / "lrn_like_front.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
