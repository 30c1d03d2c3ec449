"""The optimisation loop: pymoo driven with ask/tell, every evaluation stored in SQLite as it
completes and the algorithm checkpointed after each generation, so that a killed run resumes
bit for bit; docs/optimization.md describes the run directory and the resume guarantee."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from warp_opt.errors import InputError
from warp_opt.optimize.problem import CascadeProblem
from warp_opt.optimize.spec import ALGORITHMS
from warp_opt.optimize.store import (
    ResultStore,
    check_point_state,
    load_checkpoint,
    read_run,
    save_checkpoint,
    write_run,
)
from warp_opt.util.hashing import text_digest
from warp_opt.version import __version__


@dataclass
class OptimizationResult:
    """The final non-dominated designs (sorted by F, then X) and the run's bookkeeping."""

    F: np.ndarray
    X: np.ndarray
    G: np.ndarray
    feasible: bool                   # False: no feasible design found; F/X hold the least infeasible
    evaluations: int                 # stored evaluations of the whole run (every resume included)
    computed: int                    # evaluations computed by this call (the rest replayed)
    generations: int
    seconds: float
    directory: Path
    history: list = field(default_factory=list)


def make_algorithm(name: str, pop_size: int):
    """pymoo NSGA-II (several objectives) or GA (one objective) with pymoo's default operators."""
    if name == "nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2
        return NSGA2(pop_size=pop_size)
    if name == "ga":
        from pymoo.algorithms.soo.nonconvex.ga import GA
        return GA(pop_size=pop_size)
    raise InputError(f"unknown algorithm '{name}' (known: {', '.join(ALGORITHMS)})")


def run_description(problem: CascadeProblem, settings: dict) -> dict:
    return {"kind": "optimize", "version": __version__, "case_path": str(problem.case.path),
            "case_text": problem.case.text, "settings": settings, "variables": list(problem.variable_names),
            "objectives": list(problem.objective_names), "constraints": list(problem.constraint_names),
            "mesh_digest": problem.expected_digest}


def check_resumable(stored: dict, current: dict, directory) -> None:
    """Refuse (InputError) to continue a run whose case, version or settings differ."""
    if stored.get("kind") != current["kind"]:
        raise InputError(f"cannot resume {directory}: it holds a '{stored.get('kind')}' run, not an optimisation")
    if stored.get("version") != current["version"]:
        raise InputError(f"cannot resume {directory}: it was written by warp-opt {stored.get('version')}, "
                         f"this is warp-opt {current['version']}; a resume would not reproduce the run")
    if stored.get("case_text") != current["case_text"]:
        raise InputError(f"cannot resume {directory}: the case file {current['case_path']} differs from the "
                         f"run's (started from {stored.get('case_path')}); restore it or start a new run")
    for key, value in current["settings"].items():
        if stored.get("settings", {}).get(key) != value:
            raise InputError(f"cannot resume {directory}: {key} = {value!r} differs from the run's "
                             f"{stored['settings'].get(key)!r}")
    if stored.get("mesh_digest") != current["mesh_digest"]:
        raise InputError(f"cannot resume {directory}: the base mesh built now differs from the run's "
                         f"(a different gmsh version?); a resume would not reproduce the run")


def run_optimization(problem: CascadeProblem, directory, *, algorithm: str | None = None,
                     pop_size: int | None = None, generations: int | None = None, seed: int | None = None,
                     resume: bool = False, progress=None) -> OptimizationResult:
    """Run (or continue, ``resume=True``) an optimisation in ``directory``.

    The problem's runner evaluates each generation (see :mod:`warp_opt.parallel`); every
    completed evaluation goes to ``directory/evaluations.sqlite`` at once; after each
    generation's tell the algorithm (population and random generator) is checkpointed.
    A resume loads the checkpoint, asks for the interrupted generation again (the same
    designs: the generator state is the checkpoint's), replays its stored evaluations and
    computes only the missing ones; the evaluation is deterministic, so the run ends bit
    for bit as an uninterrupted one.  progress : callable(fraction, note) or None.
    """
    t0 = time.perf_counter()
    directory = Path(directory)
    stored = read_run(directory)
    # explicit arguments, else (resuming) the run's own settings, else the case's
    given = {"algorithm": algorithm, "pop_size": pop_size, "generations": generations, "seed": seed}
    spec = problem.spec
    fallback = (stored or {}).get("settings", {}) if resume else {}
    defaults = {"algorithm": spec.algorithm, "pop_size": spec.pop_size, "generations": spec.generations,
                "seed": spec.seed}
    settings = {k: v if v is not None else fallback.get(k, defaults[k]) for k, v in given.items()}
    if settings["algorithm"] == "ga" and problem.n_obj != 1:
        raise InputError(f"ga is single-objective and the case has {problem.n_obj} objectives "
                         f"({', '.join(problem.objective_names)}): use nsga2 or list one objective")
    if problem.expected_digest is None:
        problem.prepare()
    current = run_description(problem, settings)
    if resume:
        if stored is None:
            raise InputError(f"cannot resume {directory}: no run there (no run.json)")
        check_resumable(stored, current, directory)
    else:
        if stored is not None:
            raise InputError(f"{directory} already holds a run: continue it with --resume {directory} "
                             f"or choose another --out")
        directory.mkdir(parents=True, exist_ok=True)
        write_run(directory, current)
    problem.prepare_evaluator(directory)     # once per run, before any design (the warm start's base solve)
    state = load_checkpoint(directory) if resume else None
    if state is not None:
        algo, done = state["algorithm"], int(state["generation"])
        check_point_state(state, algo)
    else:
        algo = make_algorithm(settings["algorithm"], settings["pop_size"])
        algo.setup(problem, termination=("n_gen", settings["generations"]), seed=settings["seed"], verbose=False)
        done = 0
    algo.problem = problem
    runner = problem.elementwise_runner
    total = settings["pop_size"] * settings["generations"]
    computed = [0]
    with ResultStore(directory) as store:
        finished = [store.count()]

        def on_result(generation, index, x, out, replayed):
            if not replayed:
                store.add(generation, index, out["record"])
                computed[0] += 1
            finished[0] += 0 if replayed else 1
            if progress is not None:
                progress(min(finished[0] / total, 1.0), f"generation {generation}")

        history = []
        while algo.has_next():
            generation = done + 1
            pop = algo.ask()
            if hasattr(runner, "begin"):
                runner.begin(generation, store.generation(generation), on_result)
            algo.evaluator.eval(problem, pop, algorithm=algo)
            algo.tell(infills=pop)
            done = generation
            keep, algo.problem = algo.problem, None     # the problem holds the runner (a Dask client)
            try:
                save_checkpoint(directory, {"algorithm": algo, "generation": done,
                                            "random_state": algo.random_state.bit_generator.state,
                                            "case_digest": text_digest(problem.case.text)})
            finally:
                algo.problem = keep
            history.append(done)
        evaluations = store.count()
    opt = algo.opt
    F, X, G = (np.atleast_2d(np.asarray(opt.get(k), dtype=float)) for k in ("F", "X", "G"))
    feasible = bool(np.any(opt.get("FEAS")))
    order = sorted(range(len(F)), key=lambda i: (tuple(F[i]), tuple(X[i])))
    return OptimizationResult(F=F[order], X=X[order], G=G[order], feasible=feasible, evaluations=evaluations,
                              computed=computed[0], generations=done, seconds=time.perf_counter() - t0,
                              directory=directory, history=history)
