"""The pymoo Problem that chains blade geometry -> morph of the base mesh -> evaluator.

``CascadeProblem(case)`` reads the case's ``[optimization]`` table (design variables and
their bounds, objectives, constraints, optimiser settings) and ``[evaluator]`` table, and
evaluates a design vector x in three stages:

1. geometry -- x -> the case's design variables -> :func:`~warp_opt.cases.build_design`:
   the case builds the blade (its parameterisation, the ``[blade]`` filling the rest), runs
   the cascade checks (:mod:`warp_opt.geometry.cascade`: overlap with the periodic
   neighbour, gap at least ``min_gap`` of the pitch, inside the passage) and returns the
   blade nodes' motion -- all decided from the geometry alone, before any morph;
2. morph -- the blade nodes of the base mesh displaced onto the new contour, the rest
   adapted by the :class:`~warp_opt.morph.Morpher`, which is built once per process and
   per case and reused for every design (topology, units, weights and the predictor's
   factorisation are cached in it);
3. evaluation -- the evaluator (``stub``, ``command``, ``potential``) on the morphed mesh.

``_evaluate`` never raises.  A design that fails anywhere gets F = ``penalty`` (1e3 by
default) for every objective and G > 0, and its record says where and why.  Constraints,
feasible when <= 0::

    G[0] geometry   min_gap - gap / pitch for a valid contour, 1 for a rejected one
    G[1] mesh       min_quality - (minimum cell quality) for a valid mesh,
                    1 + that for an invalid one (inverted or too poor cells)
    G[2:]           the evaluator's constraints named in [optimization] constraints
                    (1 when the evaluator was not reached or failed)

Every evaluation leaves a record (a JSON-ready dict): x, params, F, G, objectives,
constraints, status (ok | infeasible_geometry | invalid_mesh | evaluation_failed |
error), valid (the mesh), feasible (all G <= 0), reason, quality {min, mean, std, p5,
median}, inverted, seconds {geometry, morph, evaluation, total}, info.

The Problem pickles cheaply (the case and the settings; no mesh, no Morpher): a Dask
worker rebuilds the base mesh and the Morpher once, at its first design, and checks that
its base mesh is the main process's (same digest).

The optimisation loop is :mod:`warp_opt.optimize.loop`; the ``[optimization]`` table is
read by :mod:`warp_opt.optimize.spec`.
"""
from __future__ import annotations

import inspect
import json
import math
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymoo.core.problem import ElementwiseProblem, LoopedElementwiseEvaluation, Problem

from warp_opt.cases import Case, DesignLimits, build_design, design_overrides, load_case
from warp_opt.errors import GeometryError, InfeasibleDesign, InputError, WarpOptError, interruption
from warp_opt.evaluate import EvaluationError, get_evaluator
from warp_opt.geometry import crossings
from warp_opt.optimize.context import BASE_MESH_FILE, Context, context_for, reproducible_base_mesh, save_base_mesh
from warp_opt.optimize.spec import (
    ERROR,
    EVALUATION,
    FAIL_G,
    GEOMETRY,
    MESH,
    OK,
    evaluator_config,
    optimization_spec,
)
from warp_opt.util.hashing import array_digest, text_digest


def _blank_record(x: np.ndarray, n_obj: int, n_constr: int, penalty: float) -> dict:
    return {"x": [float(v) for v in x], "params": {}, "F": [penalty] * n_obj, "G": [FAIL_G] * n_constr,
            "objectives": {}, "constraints": {}, "status": ERROR, "valid": False, "feasible": False,
            "reason": "", "quality": {}, "inverted": None,
            "seconds": {"geometry": 0.0, "morph": 0.0, "evaluation": 0.0, "total": 0.0}, "info": {}}


@dataclass
class Design:
    """One evaluated design: its record, and the morphed mesh and geometry when asked for.

    Attributes
    ----------
    record : dict
        The evaluation's record (module docstring).
    mesh : Mesh or None
        The morphed mesh (valid or not), with ``keep_mesh``.
    quality : (M,) float array or None
        Its cell qualities.
    geometry : BladeGeometry or None
        The design's blade.
    """

    record: dict
    mesh: object = None
    quality: np.ndarray = None
    geometry: object = None


#: the keywords pymoo's Problem itself takes
_PYMOO_KEYWORDS = frozenset(inspect.signature(Problem.__init__).parameters) - {"self", "kwargs"}


class CascadeProblem(ElementwiseProblem):
    """pymoo ElementwiseProblem over a case's design variables (module docstring).

    Parameters
    ----------
    case
        a Case or a path to a case file with an ``[optimization]`` table.
    elementwise_runner
        pymoo's elementwise runner: ``LoopedElementwiseEvaluation`` (the
        default, in this process), ``DaskParallelization``, or one of
        :mod:`warp_opt.optimize.parallel`.
    workdir
        root directory for evaluators that write files (``command``).
    kwargs
        passed to pymoo's Problem (``callback``, ``replace_nan_values_by``, ...); the
        case sets n_var, n_obj, n_ieq_constr, xl and xu.

    Notes
    -----
    A :class:`~warp_opt.optimize.callback.RunStore` among the callbacks of the algorithm that
    evaluates the problem stores every evaluation as it completes (see there).
    """

    #: the RunStore storing this problem's evaluations, while one does (run_optimization, evaluate)
    run_store = None

    def __init__(self, case, elementwise_runner=None, workdir=None, **kwargs):
        fixed = sorted({"n_var", "n_obj", "n_ieq_constr", "n_eq_constr", "n_constr", "xl", "xu", "vars",
                        "elementwise"} & set(kwargs))
        if fixed:
            raise InputError(f"CascadeProblem: {', '.join(fixed)} come from the case; do not pass them")
        # pymoo's Problem drops keywords it does not know without a word: a misspelt one is refused here
        unknown = sorted(set(kwargs) - _PYMOO_KEYWORDS)
        if unknown:
            raise InputError(f"CascadeProblem: unknown keyword {', '.join(unknown)} "
                             f"(pymoo's Problem takes: {', '.join(sorted(_PYMOO_KEYWORDS))})")

        case = case if isinstance(case, Case) else load_case(case)
        self.case = case
        self.spec = optimization_spec(case)
        self.evaluator_name, self.evaluator_options = evaluator_config(case)
        try:
            probe = get_evaluator(self.evaluator_name, **self.evaluator_options)
        except TypeError as e:   # unknown or missing option of the factory
            raise InputError(f"{case.path}: [evaluator] {self.evaluator_name}: {e}") from None
        except InputError as e:
            raise InputError(f"{case.path}: {e}") from None
        self.objective_names = self._select(self.spec.objectives, probe.objective_names, "objective")
        self.evaluator_constraints = self._select(self.spec.constraints, probe.constraint_names, "constraint")
        self.constraint_names = ("geometry", "mesh", *self.evaluator_constraints)
        self.variable_names = tuple(v.name for v in self.spec.variables)
        self.pitch = float(case.table("cascade")["pitch"])
        self.limits = DesignLimits(self.spec.min_gap, self.spec.max_chord_angle, self.spec.geometry_bands)
        super().__init__(n_var=len(self.spec.variables), n_obj=len(self.objective_names),
                         n_ieq_constr=len(self.constraint_names),
                         xl=np.array([v.lower for v in self.spec.variables]),
                         xu=np.array([v.upper for v in self.spec.variables]),
                         elementwise_runner=elementwise_runner or LoopedElementwiseEvaluation(), **kwargs)
        self.workdir = None if workdir is None else str(workdir)
        self.records: list[dict] = []
        self.evaluator_state: dict = {}   # what the evaluator's prepare() returned (prepare_evaluator)
        self.expected_digest: str | None = None
        self._key = text_digest(json.dumps(
            [case.mode, case.min_quality, case.tables, self.evaluator_name], sort_keys=True, default=str))
        self._probe = probe      # becomes this process's evaluator if the context is built here
        self._context: Context | None = None
        self.base_mesh_file: str | None = None    # the run's own base mesh (keep_base_mesh)

    def _select(self, wanted, available, what) -> tuple[str, ...]:
        if wanted is None:
            return tuple(available)
        missing = [n for n in wanted if n not in available]
        if missing:
            raise InputError(f"{self.case.path}: [optimization] {what}s: the {self.evaluator_name} evaluator has "
                             f"no {what} {', '.join(missing)} (it has: {', '.join(available) or 'none'})")
        return tuple(wanted)

    # -- pickling: the case and settings only -------------------------------------------
    def __getstate__(self):
        state = self.__dict__.copy()
        state.update(_context=None, _probe=None, records=[], elementwise_runner=LoopedElementwiseEvaluation(),
                     run_store=None)
        return state

    # -- the cached context ---------------------------------------------------------------
    @property
    def context(self) -> Context:
        """Base geometry and mesh, Morpher and evaluator of this process (built at first use)."""
        if self._context is None:
            probe = self._probe
            self._context = context_for(self._key + (self.base_mesh_file or ""), lambda: Context(
                self.case, self.evaluator_name, self.evaluator_options, probe, self.base_mesh_file))
        return self._context

    def keep_base_mesh(self, run_dir) -> None:
        """For a case whose base mesh gmsh does not reproduce (a boundary layer), the run keeps the
        one it started with in ``run_dir``; this process, the workers and every resume morph that
        one instead of meshing again.  Call before :meth:`prepare`; other cases need nothing."""
        if reproducible_base_mesh(self.case):
            return
        path = Path(run_dir) / BASE_MESH_FILE
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            save_base_mesh(self.context.mesh, path)
        if self.base_mesh_file != str(path):
            self.base_mesh_file = str(path)
            self._context = None
            self.expected_digest = None

    def prepare(self) -> Context:
        """Build the context now (in the main process) and record its base-mesh digest, so that
        workers can check they morph the same base mesh."""
        ctx = self.context
        self.expected_digest = ctx.digest
        return ctx

    def prepare_evaluator(self, run_dir) -> dict:
        """Call the evaluator's optional ``prepare(run_dir, base_mesh, base_geometry, context)`` once per
        run, before any evaluation (the openfoam evaluator solves the base design there and keeps its
        fields in ``run_dir`` for the warm starts).  What it returns is kept in ``evaluator_state``,
        pickled with the problem to every worker and handed to every design's evaluation as
        ``context['prepared']``."""
        ctx = self.context
        hook = getattr(ctx.evaluator, "prepare", None)
        if hook is not None:
            self.evaluator_state = dict(hook(run_dir, ctx.mesh, ctx.base, {"pitch": self.pitch, "case": self.case.name,
                                                                        "workdir": self.workdir}) or {})
        return self.evaluator_state

    # -- x -> the case's design variables ------------------------------------------------------
    def values_of(self, x) -> dict:
        """{design variable: value} of design vector x."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape[0] != self.n_var:
            raise InputError(f"design vector has {x.shape[0]} values, the case has {self.n_var} variables")
        return dict(zip(self.variable_names, (float(v) for v in x)))

    def params_of(self, x) -> dict:
        """The geometry's overrides of design vector x (derived variables resolved by the case)."""
        return design_overrides(self.case, self.values_of(x))

    # -- one design -------------------------------------------------------------------------
    def evaluate_design(self, x, keep_mesh: bool = False) -> Design:
        """Evaluate x; never raises.  keep_mesh: also return the morphed mesh and geometry."""
        t_start = time.perf_counter()
        x = np.asarray(x, dtype=float).reshape(-1)
        rec = _blank_record(x, self.n_obj, self.n_constr, self.spec.penalty)
        design = Design(rec)
        seconds = rec["seconds"]
        stage = "set-up"
        try:
            ctx = self.context
            if self.expected_digest and ctx.digest != self.expected_digest:
                raise RuntimeError("the base mesh built in this process differs from the main process's "
                                   "(a different gmsh version on this worker?)")
            stage = "geometry"
            t = time.perf_counter()
            try:
                built = build_design(self.case, self.values_of(x), self.limits, mesh=ctx.mesh, base=ctx.base,
                                     curves=ctx.curves, treatment=ctx.treatment)
                geometry, motion, gap = built.new, built.motion, built.gap.distance
                rec["params"] = geometry.params.as_dict()
            except (GeometryError, InfeasibleDesign) as e:
                rec.update(status=GEOMETRY, reason=str(e))
                rec["G"][0] = getattr(e, "g_value", FAIL_G)
                return design
            finally:
                seconds["geometry"] = time.perf_counter() - t
            rec["G"][0] = self.spec.min_gap - gap / self.pitch
            rec["info"]["gap_fraction"] = gap / self.pitch
            design.geometry = geometry

            stage = "morph"
            t = time.perf_counter()
            result = ctx.morpher.morph(motion)
            valid, reason = self._mesh_check(result, ctx)
            seconds["morph"] = time.perf_counter() - t
            q = result.quality
            rec["quality"] = {"min": float(q.min()), "mean": float(q.mean()), "std": float(q.std()),
                              "p5": float(np.percentile(q, 5)), "median": float(np.median(q))}
            rec["inverted"] = int(np.count_nonzero(q <= 0.0))
            rec["info"]["morph"] = {"iterations": result.report.iterations, "substeps": result.report.substeps,
                                    "attempts": result.report.attempts}
            if keep_mesh:
                design.mesh, design.quality = result.mesh, q
            shortfall = result.shortfall    # the validity rule's margin: quality, or relative for stretched cells
            if not valid:
                rec.update(status=MESH, reason=reason)
                rec["G"][1] = FAIL_G + max(shortfall, 0.0)
                return design
            rec["valid"] = True
            rec["G"][1] = shortfall

            stage = "evaluation"
            t = time.perf_counter()
            try:
                evaluation = ctx.evaluator.evaluate(result.mesh, geometry, self._evaluator_context(rec))
                F, G = self._collect(evaluation)
            except WarpOptError as e:     # EvaluationError, or an InputError of the evaluator
                rec.update(status=EVALUATION, reason=str(e))
                return design
            finally:
                seconds["evaluation"] = time.perf_counter() - t
            rec["F"] = F
            rec["G"][2:] = G
            rec["objectives"] = dict(evaluation.objectives)
            rec["constraints"] = dict(evaluation.constraints)
            rec["info"]["evaluator"] = _jsonable(evaluation.info)
            rec["status"] = OK
            rec["feasible"] = bool(all(g <= 0.0 for g in rec["G"]))
            if not rec["feasible"]:
                rec["reason"] = "constraint(s) violated: " + ", ".join(
                    n for n, g in zip(self.constraint_names, rec["G"]) if g > 0.0)
            return design
        except Exception as e:   # noqa: BLE001 - the contract: never raise, record the reason
            if (stop := interruption(e)) is not None:
                raise stop from None          # the run is stopping: nothing to record of this design
            rec.update(status=ERROR, reason=f"unexpected error during the {stage}: {type(e).__name__}: {e}",
                       F=[self.spec.penalty] * self.n_obj)
            if stage == "evaluation" or max(rec["G"]) <= 0.0:   # the values computed so far stay
                rec["G"][2:] = [FAIL_G] * (self.n_constr - 2)
                rec["G"][-1] = max(rec["G"][-1], FAIL_G)
            rec["feasible"] = False
            rec["info"]["traceback"] = traceback.format_exc(limit=-6)
            return design
        finally:
            seconds["total"] = time.perf_counter() - t_start
            _finite(rec, self.spec.penalty)

    def _mesh_check(self, result, ctx: Context) -> tuple[bool, str]:
        """The morph's verdict, plus a global check the cell test cannot make: no boundary may
        cross another (every cell positive yet overlapping would need the blade through an
        outer boundary)."""
        if not result.report.valid:
            return False, result.report.reason
        mesh = result.mesh
        blade = mesh.points[ctx.mesh.info["blade_nodes"]]
        for name in ("periodic_lower", "periodic_upper", "inlet", "outlet"):
            if name in mesh.groups and len(crossings(blade, mesh.boundary_polyline(name), True, False)):
                return False, f"the blade crosses the {name} boundary after the morph"
        return True, ""

    def _evaluator_context(self, rec: dict) -> dict:
        name = "x-" + array_digest(np.asarray(rec["x"]), algorithm="sha1")[:16]
        return {"pitch": self.pitch, "case": self.case.name, "mode": self.case.mode,
                "min_quality": self.case.min_quality, "quality": dict(rec["quality"]), "x": list(rec["x"]),
                "params": dict(rec["params"]), "workdir": self.workdir, "name": name,
                "prepared": self.evaluator_state}

    def _collect(self, evaluation) -> tuple[list, list]:
        try:
            F = [float(evaluation.objectives[n]) for n in self.objective_names]
            G = [float(evaluation.constraints[n]) for n in self.evaluator_constraints]
        except KeyError as e:
            raise EvaluationError(f"the {self.evaluator_name} evaluator returned no value for {e}") from None
        bad = [n for n, v in zip([*self.objective_names, *self.evaluator_constraints], F + G) if not math.isfinite(v)]
        if bad:
            raise EvaluationError(f"the {self.evaluator_name} evaluator returned non-finite {', '.join(bad)}")
        return F, G

    def failure_record(self, x, reason: str) -> dict:
        """The record of a design that could not be evaluated at all (e.g. its workers kept dying)."""
        rec = _blank_record(np.asarray(x, dtype=float).reshape(-1), self.n_obj, self.n_constr, self.spec.penalty)
        rec["reason"] = reason
        return rec

    # -- pymoo hooks --------------------------------------------------------------------------
    def _evaluate(self, x, out, *args, **kwargs):
        rec = self.evaluate_design(x).record
        out["F"] = np.asarray(rec["F"], dtype=float)
        out["G"] = np.asarray(rec["G"], dtype=float)
        out["record"] = rec

    def evaluate(self, X, *args, **kwargs):
        """pymoo's evaluate; with a RunStore among the calling algorithm's callbacks (pymoo passes
        ``algorithm=``), the batch's evaluations are stored as they complete."""
        algorithm = kwargs.get("algorithm")
        store = _run_store_of(algorithm) if self.run_store is None else None
        if store is None:
            return super().evaluate(X, *args, **kwargs)
        store.attach(self, algorithm)
        self.run_store = store
        try:
            return super().evaluate(X, *args, **kwargs)
        finally:
            self.run_store = None

    def _evaluate_elementwise(self, X, out, *args, **kwargs):
        runner = self.elementwise_runner
        if self.run_store is not None:
            self.elementwise_runner = self.run_store.storing_runner(runner)
        try:
            super()._evaluate_elementwise(X, out, *args, **kwargs)
        finally:
            self.elementwise_runner = runner
        records = out.pop("record", None)      # gathered here, in the main process, whatever the runner
        if records is not None:
            self.records.extend(records)


def _run_store_of(algorithm):
    """The RunStore among ``algorithm``'s callbacks (CallbackCollections searched), or None.
    Known by what it does, so that this module need not import the callback's."""
    stack = [getattr(algorithm, "callback", None)]
    while stack:
        c = stack.pop()
        if hasattr(c, "storing_runner") and hasattr(c, "attach"):
            return c
        stack.extend(getattr(c, "callbacks", ()) or ())
    return None


def _finite(rec: dict, penalty: float) -> None:
    """Last line of defence for pymoo (NSGA-II breaks on NaN): non-finite F or G become the
    penalty and a failed constraint, and the design an error."""
    F, G = np.asarray(rec["F"], dtype=float), np.asarray(rec["G"], dtype=float)
    if np.all(np.isfinite(F)) and np.all(np.isfinite(G)):
        return
    rec["F"] = [float(v) if math.isfinite(v) else penalty for v in F]
    rec["G"] = [float(v) if math.isfinite(v) else FAIL_G for v in G]
    if rec["status"] == OK:
        rec["F"] = [penalty] * len(F)
    rec["reason"] = (rec["reason"] + "; " if rec["reason"] else "") + "non-finite F or G replaced"
    rec["status"], rec["feasible"] = ERROR, False
    if max(rec["G"]) <= 0.0:
        rec["G"][-1] = FAIL_G


def record_out(record: dict) -> dict:
    """The pymoo output dict of a stored record (replayed evaluations)."""
    return {"F": np.asarray(record["F"], dtype=float), "G": np.asarray(record["G"], dtype=float),
            "record": record}


def _jsonable(value):
    """Evaluator info made JSON-safe (numpy scalars and arrays to lists, others to str)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)
