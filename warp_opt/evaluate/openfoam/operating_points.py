"""Multi-point objectives: every design solved at several incidences, its objectives over them.

``[evaluator] operating_points = [0.0, -5.0, 5.0]``: incidences in degrees, each added to
``inlet_angle``; the first is the design point.  Objective and constraint names take a suffix
(:func:`parse_name`):

* ``NAME@design``: at the first point (a name without a suffix means the same);
* ``NAME@off_design``: the mean over the other points;
* ``NAME@mean``, ``NAME@max``: the mean and the maximum over all points;
* ``NAME@-5``: at the point of incidence -5 deg.

Each point is an :class:`~.evaluator.OpenFOAMEvaluator` of its own inlet angle (its own base design
solved once in ``run_dir/operating_points/<label>``, every design's point warm-started from the
base design's fields at that point).  A point that fails makes the design fail with that point's
reason.  Inside a Dask worker the points of one design are submitted to the cluster through
``distributed.worker_client`` (they run in parallel when the cluster has the room); elsewhere
one after another.

In a run each point's answer is kept as it is reached, in
``run_dir/operating_points/<label>/solved/<key>.json`` (``key``: the design's morphed mesh and
the point's settings): a design interrupted between its points, resumed, solves only the points it
had not reached, and a design the run has solved already at a point (the report's best designs)
reads that answer back.
"""
from __future__ import annotations

import functools
import json
import logging
import math
from pathlib import Path

import numpy as np

from warp_opt.errors import InputError
from warp_opt.evaluate import Evaluation, EvaluationError
from warp_opt.util.atomic import atomic_write_text
from warp_opt.util.hashing import array_digest, text_digest

log = logging.getLogger("warp_opt.evaluate.openfoam")

#: the incidences a case may ask for, deg
MAX_INCIDENCE = 30.0
AGGREGATES = ("design", "off_design", "mean", "max")
#: the quantities written as columns for every point (plus a compressible run's own columns)
COLUMNS = ("loss_coefficient", "outlet_angle_deg", "pressure_rise_coefficient")
#: a point's answers kept in a run, beside its base design
SOLVED_DIR = "solved"


def label(incidence: float) -> str:
    """A point's name in columns and directories: ``+0``, ``-5``, ``+2.5``."""
    return f"{incidence:+g}"


def check_points(points, inlet_angle: float) -> tuple[float, ...]:
    if not isinstance(points, (list, tuple)) or not points:
        raise InputError(f"[evaluator] operating_points: expected a non-empty list of incidences (deg), got {points!r}")
    out = []
    for p in points:
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not math.isfinite(p):
            raise InputError(f"[evaluator] operating_points: expected numbers (incidences, deg), got {p!r}")
        if abs(p) > MAX_INCIDENCE:
            raise InputError(f"[evaluator] operating_points: incidence {p:g} deg outside +-{MAX_INCIDENCE:g} deg")
        if abs(inlet_angle + p) >= 89.0:
            raise InputError(f"[evaluator] operating_points: inlet angle {inlet_angle:g} + {p:g} deg outside (-89, 89)")
        out.append(float(p))
    if len(set(out)) != len(out):
        raise InputError(f"[evaluator] operating_points: an incidence twice in {points}")
    return tuple(out)


def parse_name(name: str, known, points: tuple) -> tuple[str, str | float]:
    """(quantity, aggregate or incidence) of an objective or constraint name; InputError if unknown."""
    base, _, suffix = name.partition("@")
    if base not in known:
        raise InputError(f"[evaluator] {name}: unknown quantity '{base}' (known: {', '.join(known)})")
    if not suffix:
        return base, "design"
    if suffix in AGGREGATES:
        if suffix == "off_design" and len(points) < 2:
            raise InputError(f"[evaluator] {name}: off_design needs more than one operating point")
        return base, suffix
    try:
        incidence = float(suffix)
    except ValueError:
        raise InputError(f"[evaluator] {name}: suffix '@{suffix}' is none of {', '.join(AGGREGATES)} "
                         f"or an incidence of operating_points") from None
    if incidence not in points:
        raise InputError(f"[evaluator] {name}: no operating point at {incidence:g} deg (points: "
                         f"{', '.join(f'{p:g}' for p in points)})")
    return base, incidence


def aggregate(values: list, which) -> float:
    """One objective over the points' values (the design point first)."""
    if which == "design":
        return values[0]
    if which == "off_design":
        return float(np.mean(values[1:]))
    if which == "mean":
        return float(np.mean(values))
    if which == "max":
        return float(np.max(values))
    raise ValueError(which)


class OperatingPoints:
    """The multi-point side of an OpenFOAMEvaluator (``owner``): one evaluator per point."""

    def __init__(self, owner, points: tuple, objectives, objective_table: dict):
        self.points = points
        self.table = objective_table
        self.objectives = {n: parse_name(n, objective_table, points) for n in objectives}
        options = {k: v for k, v in owner.options.items() if k not in ("operating_points", "objectives")}
        self.evaluators = [type(owner)(**{**options, "inlet_angle": owner.inlet_angle + p}) for p in points]
        self.constraints = {}
        if owner.max_isentropic_mach is not None:
            self.constraints["isentropic_mach_max@max"] = owner.max_isentropic_mach

    @property
    def labels(self) -> list[str]:
        return [label(p) for p in self.points]

    def prepare(self, run_dir, base_mesh, base_geometry=None, context: dict | None = None) -> dict:
        """Every point's base design, solved once, in ``run_dir/operating_points/<label>``."""
        out, iterations, errors = {}, 0, {}
        for p, lab, ev in zip(self.points, self.labels, self.evaluators):
            point_dir = Path(run_dir) / "operating_points" / lab
            prepared = ev.prepare(point_dir, base_mesh, base_geometry, context)
            out[lab] = {**prepared, "solved_dir": str(point_dir / SOLVED_DIR)}
            iterations += prepared.get("base_iterations") or 0
            if prepared.get("base_error"):
                errors[lab] = prepared["base_error"]
                log.warning("operating point %+g deg (inlet angle %g): the base design was not solved (%s): "
                            "this point's designs start cold", p, ev.inlet_angle, prepared["base_error"])
        return {"points": out, "base_iterations": iterations, "base_errors": errors}

    def _context(self, context: dict, k: int) -> dict:
        lab = self.labels[k]
        c = dict(context)
        c["prepared"] = ((context.get("prepared") or {}).get("points") or {}).get(lab) or {}
        if "name" in c:
            c["name"] = f"{c['name']}_{lab}"
        if c.get("out_dir"):
            d = Path(c["out_dir"]) / f"point{lab}"
            d.mkdir(parents=True, exist_ok=True)
            c["out_dir"] = str(d)
        return c

    @functools.cached_property
    def _settings(self) -> list[str]:
        """Each point's settings digest, the half of its kept answers' key that no design changes."""
        return [text_digest(json.dumps({"options": ev.options, "inlet_angle": ev.inlet_angle,
                                        "numerics": ev.numerics()}, sort_keys=True, default=str), "sha1")
                for ev in self.evaluators]

    def _solve_points(self, mesh, geometry, context: dict) -> list:
        """[(result or None, reason)] per point: on the Dask cluster from inside a worker, else serially."""
        jobs = [(ev, self._context(context, k)) for k, ev in enumerate(self.evaluators)]
        if any(c["prepared"].get("solved_dir") for _, c in jobs):     # in a run: where each answer is kept
            shape = array_digest(mesh.points, mesh.simplices, algorithm="sha1", shapes=True)
            for (_, c), settings in zip(jobs, self._settings):
                solved = c["prepared"].get("solved_dir")
                c["kept_answer"] = str(Path(solved) / f"{text_digest(shape + settings, 'sha1')}.json") \
                    if solved else None
        try:
            from distributed import get_worker, worker_client
            get_worker()
        except (ImportError, ValueError):
            return [_one(ev, mesh, geometry, c) for ev, c in jobs]
        with worker_client() as client:       # secedes this task's thread while the points run
            futures = [client.submit(_one, ev, mesh, geometry, c, pure=False) for ev, c in jobs]
            return client.gather(futures)

    def evaluate(self, mesh, geometry=None, context: dict | None = None) -> Evaluation:
        context = context or {}
        answers = self._solve_points(mesh, geometry, context)
        for p, ev, (result, reason) in zip(self.points, self.evaluators, answers):
            if result is None:
                raise EvaluationError(f"operating point {p:+g} deg (inlet angle {ev.inlet_angle:g}): {reason}")
        results = [r for r, _ in answers]
        objectives = {}
        for name, (base, which) in self.objectives.items():
            values = [float(self.table[base][1](r)) for r in results]
            objectives[name] = values[self.points.index(which)] if isinstance(which, float) else \
                aggregate(values, which)
        constraints = {n: max(r["isentropic_mach_max"] for r in results) - limit
                       for n, limit in self.constraints.items()}
        bad = [k for k, v in {**objectives, **constraints}.items() if not math.isfinite(v)]
        if bad:
            raise EvaluationError(f"openfoam: non-finite {', '.join(bad)}")
        columns = {}
        for lab, r in zip(self.labels, results):
            for q in (*COLUMNS, *(r.get("columns") or {})):
                columns[f"{q}@{lab}"] = r.get(q, (r.get("columns") or {}).get(q))
        info = {**results[0], "points": dict(zip(self.labels, results)), "operating_points": list(self.points),
                "columns": columns, "iterations": int(sum(r["iterations"] for r in results)),
                "warm_start": all(r.get("warm_start") for r in results),
                "answered_by": ",".join(r.get("answered_by", "") for r in results),
                "seconds": float(sum(r.get("seconds", 0.0) for r in results))}
        return Evaluation(objectives, constraints, info)


def _one(ev, mesh, geometry, context):
    """One point's (result, "") or (None, its reason): a failure is data here, the caller names the point.
    An answer the run keeps for this mesh and point is read back; a new one is kept (a failure is not:
    a resumed run tries it again)."""
    prepared = context.get("prepared") or {}
    kept = Path(context["kept_answer"]) if context.get("kept_answer") else None
    if kept is not None and kept.is_file():
        try:
            result = json.loads(kept.read_text())
            log.info("operating point inlet angle %g: this mesh was solved there before in this run (%s): read back",
                     ev.inlet_angle, kept.name)
            return result, ""
        except (OSError, ValueError) as e:        # unreadable: solved again, and kept again below
            log.warning("cannot read the kept answer %s (%s): solving the point again", kept, e)
    base = prepared.get("base_fields") or ev.base_dir
    try:
        result = ev.solve(mesh, geometry, context, base_dir=Path(base) if base and ev.warm_start else None)
    except EvaluationError as e:
        return None, str(e)
    if kept is not None:
        try:
            kept.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(kept, json.dumps(result, default=_plain))
        except (OSError, TypeError, ValueError) as e:   # not writable, or not JSON: the answer stands unkept
            log.warning("cannot keep the point's answer in %s: %s", kept.parent, e)
    return result, ""


def _plain(value):
    """json.dumps' fallback for a result's numpy values (repr-exact floats: a read-back answer is the same)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")
