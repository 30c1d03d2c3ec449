"""The 2D predictor's sparse factorisations measured side by side: our supernodal Cholesky after
the geometric nested dissection (linalg/cholesky.py, linalg/ordering.py) against QDLDL.

    python docs/scripts/factorisations.py > docs/generated/factorisations.md

For the benchmark's 2D cascade at each size and for cases/paper_fixed.toml, the matrices the
morph of its first design factorises (captured from the predictor: the base matrix and the
re-stiffened region's): each solver
from scratch (for ours: ordering, analysis and numeric part), a numeric re-factorisation of the
same matrix, a solve with two right-hand sides, and the fill and work of each ordering.  Every
timing is the best of three in this one process.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import qdldl
import scipy.sparse as sp

from warp_opt.bench import bench_case
from warp_opt.cases import build_case, load_case
from warp_opt.linalg import cholesky
from warp_opt.linalg.ordering import nested_dissection
from warp_opt.morph import Morpher, predictor, warm_up

ROOT = Path(__file__).resolve().parents[2]


def captured(built, fade):
    """The distinct matrices (by size) the morph of built's motion factorises, with their points."""
    got = {}
    orig = predictor.Factor.refactor

    def refactor(self, a, points):
        if a.shape[0] > 1 and a.shape[0] not in got:
            got[a.shape[0]] = (sp.csc_matrix(a), np.array(points()))
        return orig(self, a, points)

    predictor.Factor.refactor = refactor
    try:
        Morpher(built.mesh, built.treatment, fade=fade).morph(built.motion)
    finally:
        predictor.Factor.refactor = orig
    return [got[k] for k in sorted(got, reverse=True)]


def best(f, repeat=3):
    out, t = None, np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        t = min(t, time.perf_counter() - t0)
    return out, t


def work(a, order):
    """Entries of L and the sum of squared column counts for a symmetric ordering."""
    iperm = np.empty_like(order)
    iperm[order] = np.arange(len(order))
    parent = cholesky._etree(a.indptr, a.indices, order, iperm)
    counts = cholesky._column_counts(a.indptr, a.indices, order, iperm, parent).astype(float)
    return counts.sum(), (counts ** 2).sum()


def row(label, a, xy):
    a.sort_indices()
    n = a.shape[0]
    b = np.random.default_rng(0).random((n, 2))
    ours, t_ours = best(lambda: cholesky.Cholesky(a, xy))
    _, t_order = best(lambda: nested_dissection(a.indptr, a.indices, xy, parallel_from=cholesky.PARALLEL_FROM))
    _, t_num = best(lambda: ours.refactor(a))
    x, t_solve = best(lambda: ours.solve(b))
    upper = sp.triu(a, format="csc")
    ldl, t_q = best(lambda: qdldl.Solver(upper, upper=True))
    _, t_qnum = best(lambda: ldl.update(upper, upper=True))
    xq, t_qsolve = best(lambda: np.stack([ldl.solve(b[:, j]) for j in range(2)], axis=1))
    assert np.abs(x - xq).max() <= 1e-8 * np.abs(xq).max()
    fill, flops = work(a, ours.perm)
    amd = np.asarray(ldl.factors()[2], dtype=np.int64)      # QDLDL's own AMD permutation
    qfill, qflops = work(a, amd)
    return (f"| {label} | {num(n)} | {t_ours:.4f} ({t_order:.4f}) | {t_num:.4f} | {t_solve:.4f} | "
            f"{t_q:.4f} | {t_qnum:.4f} | {t_qsolve:.4f} | {fill / 1e6:.2f} / {qfill / 1e6:.2f} | "
            f"{flops / 1e9:.3f} / {qflops / 1e9:.3f} |")


def num(n: int) -> str:
    return f"{n:,}".replace(",", " ")


def main():
    warm_up(2)
    print("# Sparse factorisations of the 2D predictor\n")
    print("`python docs/scripts/factorisations.py` (times in s, best of three; ours = supernodal "
          "Cholesky after geometric nested dissection, QDLDL = LDL^T after AMD).  The predictor "
          f"uses ours from {num(predictor.Factor.SUPERNODAL_FROM)} unknowns.\n")
    print("| matrix | unknowns | ours: from scratch (of it: ordering) | ours: numeric | ours: solve, 2 rhs "
          "| QDLDL: from scratch | QDLDL: numeric | QDLDL: solve, 2 rhs | entries of L (M) ours / AMD "
          "| work (G) ours / AMD |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for size in (0.6, 0.3, 0.15, 0.07):
        case = bench_case("2d", size)
        built = build_case(case)
        for k, (a, xy) in enumerate(captured(built, case.table("morph")["fade"])):
            label = f"cascade {num(built.mesh.n_nodes)} nodes, {'base' if k == 0 else 'region'}"
            print(row(label, a, xy), flush=True)
    case = load_case(ROOT / "cases" / "paper_fixed.toml")
    built = build_case(case)
    for k, (a, xy) in enumerate(captured(built, case.table("morph")["fade"])):
        print(row(f"cases/paper_fixed.toml, {'base' if k == 0 else 'region'}", a, xy), flush=True)


if __name__ == "__main__":
    main()
