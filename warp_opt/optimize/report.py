"""A finished run's human-facing outputs, written into its directory.

The store (``evaluations.sqlite``) holds every evaluation; this module adds what a person
reads afterwards, the same from the CLI and from the Python API:

* an optimisation (:func:`report_optimization`, called by
  :func:`~warp_opt.optimize.loop.run_optimization`): ``evaluations.csv``; ``best/``, up to
  ``[optimization] best`` designs spread along the final front, each re-evaluated here for
  its mesh (``design_NN.msh``) and record (``design_NN.json``); ``front.png`` (two or more
  objectives, with ``hypervolume.png``, the front's hypervolume against the number of
  evaluations) or ``convergence.png`` (one), and ``quality.png``; a surrogate run's
  low-fidelity rows are in the CSV, not in the figures;
* a sweep (:func:`report_sweep`): ``evaluations.csv``, ``worst/`` (the worst designs with
  their meshes and before/after figures) and ``quality.png``.

Re-evaluating a design is deterministic, so a best design's record reproduces the stored
one (``best_reproduced``).  A multi-point RANS design's points are read back from the answers the
run kept when the morph gives the same mesh bit for bit (the key of those answers): there the
check is the morph's.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from warp_opt import plotting
from warp_opt.optimize.callback import attach_run_log, detach_run_log
from warp_opt.optimize.store import ResultStore
from warp_opt.optimize.surrogate.history import plot_hypervolume
from warp_opt.util.atomic import atomic_write_text

logger = logging.getLogger(__name__)


@dataclass
class RunReport:
    """What :func:`report_optimization` or :func:`report_sweep` wrote.

    csv : the evaluations as CSV; designs : one entry per written design (``record``, ``mesh``
    path or None, ``figure`` path or None, ``quality`` (M,) array or None); figures : the PNG
    files; reproduced : every re-evaluated design gave its stored objectives again.
    """

    csv: Path
    designs: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    reproduced: bool = True


def write_design(problem, x, folder, stem: str, figure: bool = False) -> dict:
    """Re-evaluate design vector x in this process and write its mesh (``stem.msh``, when the
    morph gave one), its record (``stem.json``) and, if ``figure``, the before/after plot."""
    from warp_opt.io import write_mesh

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    d = problem.evaluate_design(x, keep_mesh=True)
    entry = {"record": d.record, "mesh": None, "figure": None}
    if d.mesh is not None:
        path = folder / f"{stem}.msh"
        write_mesh(path, d.mesh)
        entry["mesh"] = str(path)
        if figure:
            ctx = problem.context
            plotting.mesh_before_after(ctx.mesh, d.mesh, ctx.morpher.initial_quality, d.quality,
                                       folder / f"{stem}.png", title=f"{stem}: {d.record['status']}")
            entry["figure"] = str(folder / f"{stem}.png")
    atomic_write_text(folder / f"{stem}.json", json.dumps(entry, indent=1))
    entry["quality"] = d.quality
    return entry


def _export_csv(problem, directory: Path):
    with ResultStore(directory) as store:
        csv = store.export_csv(directory / "evaluations.csv", problem.variable_names, problem.objective_names,
                               problem.constraint_names)
        return csv, store.records()


def front_picks(n: int, count: int) -> list[int]:
    """Up to ``count`` indices spread evenly over a front of ``n`` designs (its ends included)."""
    if not count or not n:
        return []
    return sorted(set(np.round(np.linspace(0, n - 1, min(count, n))).astype(int).tolist()))


def report_optimization(problem, result, directory) -> RunReport:
    """The outputs of a finished optimisation (module docstring) for ``result``, an
    :class:`~warp_opt.optimize.loop.OptimizationResult` of ``problem`` in ``directory``."""
    directory = Path(directory)
    run_log = attach_run_log(directory)        # the report's lines belong to the run's log too
    try:
        return _report_optimization(problem, result, directory)
    finally:
        detach_run_log(run_log)


def _report_optimization(problem, result, directory: Path) -> RunReport:
    csv, records = _export_csv(problem, directory)
    records = [r for r in records if r["fidelity"] == "high"]     # a low fidelity's rows are not the run's designs
    picks = front_picks(len(result.X), problem.spec.best)
    best = [write_design(problem, result.X[i], directory / "best", f"design_{k:02d}") for k, i in enumerate(picks)]
    reproduced = all(np.array_equal(b["record"]["F"], result.F[i]) for b, i in zip(best, picks))
    logger.info("wrote %s, %d best design(s) in %s", csv.name, len(best), directory / "best")
    names = problem.objective_names
    if problem.n_obj >= 2:
        figures = [plotting.optimization_front(records, result, names, directory / "front.png")]
        hv = plot_hypervolume(records, names, directory / "hypervolume.png")
        figures += [hv] if hv else []
    else:
        figures = [plotting.optimization_convergence(records, names[0], directory / "convergence.png")]
    figures.append(plotting.design_quality(records, problem.case.min_quality, directory / "quality.png",
                                           {f"best design {k}": b["quality"] for k, b in enumerate(best)
                                            if b["quality"] is not None}))
    return RunReport(csv, best, figures, reproduced)


def report_sweep(problem, result, directory) -> RunReport:
    """The outputs of a finished sweep: ``result`` a :class:`~warp_opt.optimize.sweep.SweepResult`
    of ``problem`` in ``directory``; the worst designs get their mesh and before/after figure."""
    from warp_opt.optimize.sweep import worst_designs

    directory = Path(directory)
    csv, _ = _export_csv(problem, directory)
    worst = []
    for i in worst_designs(result.records, problem.spec.worst):
        entry = write_design(problem, result.X[i], directory / "worst", f"sample_{i:04d}", figure=True)
        entry["sample"] = int(i)
        worst.append(entry)
    figures = [plotting.design_quality(result.records, problem.case.min_quality, directory / "quality.png")]
    reproduced = all(np.array_equal(e["record"]["F"], result.records[e["sample"]]["F"]) for e in worst)
    return RunReport(csv, worst, figures, reproduced)
