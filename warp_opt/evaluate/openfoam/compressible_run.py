"""One design's compressible run: rhoSimpleFoam inside the outer iteration on the outlet pressure, and its result.

The evaluator (:class:`~.evaluator.OpenFOAMEvaluator`) hands a design here when its options ask for
a Mach number; the warm start, the cold retry and the result keys are the incompressible path's,
with the compressible quantities of :mod:`.compressible` added.
"""
from __future__ import annotations

import logging
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from warp_opt import plotting
from warp_opt.evaluate import BASE_RECORD, EvaluationError
from warp_opt.evaluate.openfoam import compressible as cf
from warp_opt.evaluate.openfoam.fields import chordwise, latest_time, y_plus
from warp_opt.evaluate.openfoam.polymesh import passage_polymesh
from warp_opt.evaluate.openfoam.run import RunResult, find_tool, run_solver

log = logging.getLogger("warp_opt.evaluate.openfoam")
SOLVER = "rhoSimpleFoam"
#: the residual target of the runs that move the outlet pressure, as a multiple of the design's
LOOSE = 10.0


def outer_iteration(ev, work: Path, g: cf.Gas, criterion, mesh, poly) -> tuple[RunResult, list]:
    """Run to convergence, move the outlet pressure towards the Mach number asked for, run on from
    the converged fields (rescaled to the new inlet state); once within
    :data:`.compressible.MACH_TOLERANCE`, one more step and the strict run, whose Mach number must be
    within :data:`.compressible.ANSWER_MACH_TOLERANCE` (else another step and strict run).  (The sum
    of the runs as one RunResult, the [(p2, Mach, p1, iterations, strict)] history.)"""
    target = g.mach if g.mach is not None else g.exit_mach
    key = "mach_inlet" if g.mach is not None else "exit_isentropic_mach"
    history, total, seconds = [], 0, 0.0
    run = None
    # while the outlet pressure moves, each run converges only to ten times the designs' residual
    # target (the base design's too): the Mach number is read to well within its tolerance there,
    # and the strict run comes last
    loose = replace(criterion, residual=max(criterion.residual, ev.criterion.residual) * LOOSE, drift_window=0)
    strict = False
    for _ in range(cf.MAX_OUTER):
        run = run_solver(work, criterion if strict else loose, g.solved, ev.max_iterations, ev.timeout,
                         dynamic_head=g.p01 - g.p1, application=SOLVER)
        total += run.iterations
        seconds += run.seconds
        if not run.converged:
            return RunResult(total, False, run.history, seconds, failure_reason(work, poly, g, run.reason)), history
        planes, _ = cf.plane_results(work, mesh, poly, ev.inlet_plane, ev.outlet_plane)
        p2 = cf.outlet_pressure(latest_time(work) / "p")
        inlet = planes["inlet_state"]
        history.append((p2, planes[key], inlet["p"], run.iterations, strict))
        log.info("outlet pressure %.6g Pa: %s %.4f (asked %.4f), %d iterations", p2, key, planes[key], target,
                 run.iterations)
        error = abs(planes[key] - target)
        if strict and error <= cf.ANSWER_MACH_TOLERANCE:
            return RunResult(total, True, run.history, seconds), history
        # the next outlet pressure, also when this one is within the tolerance: the strict run then
        # starts from the corrected pressure, so the answer's Mach number is the asked one to the
        # step's accuracy (the loss moves by about 3 % per 0.005 of inlet Mach number at Mach 0.6)
        try:
            p_next = cf.outlet_pressure_step(history, target, inlet["p0"], g.exit_mach is not None)
        except EvaluationError as e:
            return RunResult(total, False, run.history, seconds, str(e)), history
        cf.restart_from_latest(work)
        if cf.RESCALE and g.exit_mach is None:
            cf.rescale_to_outlet_pressure(work / "0", g, inlet["p"], inlet["p0"] / float(cf.isentropic_ratio(target)),
                                          inlet["p0"])
        cf.set_outlet_pressure(work / "0" / "p", p_next)
        strict = error <= cf.MACH_TOLERANCE
    reached = ", ".join(f"{h[1]:.4f}" for h in history)
    return RunResult(total, False, run.history, seconds,
                     f"the outlet pressure iteration did not reach {key} {target:g} in {cf.MAX_OUTER} steps "
                     f"(reached {reached})"), history


def failure_reason(work: Path, poly, g: cf.Gas, reason: str) -> str:
    """A failed run's reason, said to be a choked passage when its last fields are one (a back
    pressure the cascade cannot pass steadily leaves the run shock-bound, unconverged), with the
    fastest cell's Mach number when they are supersonic anywhere."""
    final = latest_time(work)
    if final is None:                            # nothing written: a crash at its start
        return reason
    try:
        mach = cf.cell_state(final)["mach"]
    except (OSError, ValueError, KeyError):      # a time directory without readable fields
        return reason
    fastest = float(mach.max())
    if cf.choked(poly, mach):
        asked = f"inlet Mach number {g.mach:g}" if g.mach is not None else \
            f"exit isentropic Mach number {g.exit_mach:g}"
        return (f"choked: the supersonic flow spans the passage, no subsonic path joins the outlet to the inlet "
                f"(its fastest cell at Mach {fastest:.2f}); the cascade does not pass the {asked} steadily "
                f"({reason})")
    if fastest >= 1.0:
        return f"{reason}; the flow is supersonic in the passage (its fastest cell at Mach {fastest:.2f})"
    return reason


def convergence_time(history, last: int = 200) -> float | None:
    """The iterations in which the largest initial residual falls by e over a run's last ``last``
    iterations (a least-squares fit of its logarithm), or None when it does not fall."""
    its = history.iterations[-last:]
    if len(its) < 20:
        return None
    n = np.array([i.number for i in its], float)
    r = np.log(np.maximum([max(i.residuals.values()) for i in its], 1e-300))
    slope = float(np.polyfit(n, r, 1)[0])
    return -1.0 / slope if slope < 0 else None


def base_convergence_time(base_dir) -> float:
    """The base design's :func:`convergence_time` (0 when not recorded)."""
    import json

    try:
        meta = json.loads((Path(base_dir) / BASE_RECORD).read_text())
    except (OSError, ValueError, TypeError):
        return 0.0
    return float((meta.get("result") or {}).get("convergence_time") or 0.0)


def reset_to_cold(work: Path, g: cf.Gas, cyclic, p2: float | None) -> None:
    """The compressible :func:`.evaluator.reset_to_cold`: uniform fields, no flux, no other time
    directory; the outlet pressure the warm attempt had found kept as the first guess."""
    if (work / f"log.{SOLVER}").is_file():
        (work / f"log.{SOLVER}").replace(work / f"log.{SOLVER}.warm")
    for p in work.iterdir():
        if p.is_dir() and p.name not in ("0", "constant", "system"):
            shutil.rmtree(p)
    shutil.rmtree(work / "0", ignore_errors=True)
    (work / "0").mkdir()
    for name, text in cf.initial_fields_compressible(g, cyclic, p2).items():
        (work / "0" / name).write_text(text)
    (work / "system" / "fvSolution").write_text(cf.fv_solution(warm=False, density=g.density_relaxation))
    (work / "stop").unlink(missing_ok=True)


def _inviscid_outlet_angle(ev, mesh, geometry, context) -> float | None:
    """The potential flow's outlet angle on the design's mesh, or None where it does not apply."""
    from warp_opt.errors import WarpOptError
    from warp_opt.evaluate.potential import PotentialEvaluator

    if ev.mach is None or mesh.dim != 2:
        return None
    try:
        return PotentialEvaluator(inlet_angle=ev.inlet_angle).solve(mesh, geometry, context).outlet_angle_deg
    except WarpOptError:
        return None


def solve(ev, mesh, geometry, context: dict, base_dir: Path | None, keep_case: bool, criterion) -> dict:
    """The design's result dict; EvaluationError when the run fails (diverged, choked, unconverged)."""
    from warp_opt.evaluate.openfoam.outcome import attempt_record

    find_tool(SOLVER)
    t0 = time.perf_counter()
    g = ev.physics(mesh, geometry)
    poly = passage_polymesh(mesh)
    cyclic = tuple(p.name for p in poly.patches if p.type == "cyclic")
    work = ev._directory(context)
    try:
        poly.write(work)
        fields = ev._warm_fields(base_dir, mesh, g)
        # a warm start takes the base design's outlet pressure with its fields; a cold one a first guess
        p2 = None if fields is not None else \
            cf.first_outlet_pressure(g, _inviscid_outlet_angle(ev, mesh, geometry, context))
        cf.write_case(work, g, ev.max_iterations, cyclic, p2=p2)
        checked = ev._checked(work)
        attempts = []
        tau = base_convergence_time(base_dir) if fields is not None else 0.0
        if tau:
            criterion = replace(criterion, drift_tau_min=tau)
        if fields is not None:
            for f in fields.iterdir():
                shutil.copy2(f, work / "0" / f.name)
            ev._correct(work, Path(base_dir), mesh, geometry, context, speed=g.speed)
            (work / "system" / "fvSolution").write_text(cf.fv_solution(warm=True, density=g.density_relaxation))
            p2 = cf.outlet_pressure(work / "0" / "p")
            run, history = outer_iteration(ev, work, g, criterion, mesh, poly)
            attempts.append(("warm", run))
            if not run.converged:
                log.info("warm start failed (%s): solving cold", run.reason)
                reset_to_cold(work, g, cyclic, p2)
        if not attempts or not attempts[-1][1].converged:
            run, history = outer_iteration(ev, work, g, criterion, mesh, poly)
            attempts.append(("cold", run))
        if not run.converged:
            raise EvaluationError(f"openfoam: {run.reason}" + (
                f" (after a failed warm start: {attempts[0][1].reason})" if len(attempts) > 1 else ""))
        result = _result(ev, work, poly, mesh, geometry, g, run, attempts, checked, context, history)
        result.update(attempt_record(attempts))
        result["seconds"] = time.perf_counter() - t0
        out_dir = context.get("out_dir")
        if out_dir:
            shutil.copy2(work / "isentropic_mach.png", Path(out_dir) / "isentropic_mach.png")
            result["isentropic_mach_plot"] = str(Path(out_dir) / "isentropic_mach.png")
        return result
    finally:
        if not (ev.keep or keep_case):
            shutil.rmtree(work, ignore_errors=True)


def _result(ev, work, poly, mesh, geometry, g, run, attempts, checked, context, history) -> dict:
    from warp_opt.evaluate.openfoam.outcome import blade_sides, wall_warnings

    last = run.history.last
    planes, warnings = cf.plane_results(work, mesh, poly, ev.inlet_plane, ev.outlet_plane)
    blade = poly.patch("blade")
    p01 = planes["inlet_state"]["p0"]
    mach = cf.blade_isentropic_mach(work, poly, p01)
    le, te, first = blade_sides(mesh, geometry, blade.edges, context.get("blade_nodes"))
    centres = 0.5 * (mesh.points[blade.edges[:, 0]] + mesh.points[blade.edges[:, 1]])
    x_c, _ = chordwise(centres, mesh.points[le], mesh.points[te])
    # the suction side is the side of the higher mean Mach number
    suction_first = mach[first].mean() > mach[~first].mean()
    side = np.where(first == suction_first, "suction", "pressure")
    order = np.argsort(x_c)
    yp = y_plus(work)
    warnings += wall_warnings(mesh, yp["max"])
    target = g.mach if g.mach is not None else g.exit_mach
    if planes["mach_max"] >= 1.0:
        warnings.append(f"the flow is supersonic in the passage (Mach {planes['mach_max']:.3f} at its fastest cell)")
    for w in warnings:
        log.warning("openfoam: %s", w)
    metal = getattr(getattr(geometry, "params", None), "outlet_metal_angle", None)
    a2 = planes["outlet_angle_deg"]
    p_in = planes["inlet_state"]["p"]
    result = {
        "inlet_angle_deg": g.inlet_angle, **planes,
        "turning_deg": g.inlet_angle - a2,
        "deviation_deg": None if metal is None else a2 - float(metal),
        "mach_asked": target, "mach_asked_for": "inlet" if g.mach is not None else "exit isentropic",
        "isentropic_mach": {"x_c": x_c[order].tolist(), "mach": mach[order].tolist(),
                            "side": side[order].tolist()},
        "isentropic_mach_max": float(mach.max()),
        "outlet_pressure_steps": [{"p2": p, "mach": m, "p1": q, "iterations": n, "strict": s}
                                  for p, m, q, n, s in history],
        "convergence_time": convergence_time(run.history),
        "at_boundaries": {"loss_coefficient": last.loss, "outlet_angle_deg": last.outlet_angle,
                          "pressure_rise_coefficient": last.pressure_rise},
        "y_plus": {"mean": yp["mean"], "max": yp["max"]}, "warnings": warnings,
        "iterations": int(sum(r.iterations for _, r in attempts)), "converged": True,
        "residuals": dict(last.residuals),
        "solver": f"{SOLVER} {g.turbulence}", "openfoam_version": run.history.version,
        "reynolds": g.reynolds, "exit_reynolds": g.exit_isentropic_reynolds, "chord": g.chord, "cells": poly.n_cells,
        "gas": {"gamma": cf.GAMMA, "R": cf.R_GAS, "cp": cf.CP, "total_temperature": g.total_temperature,
                "viscosity": "Sutherland"},
        "check_mesh": None if checked is None else checked.as_dict(),
        "cp_min": float(np.min((cf.internal_field(latest_time(work) / "p")[blade.cells] - p_in) / (p01 - p_in))),
        "case_dir": str(work) if ev.keep else None,
    }
    result["columns"] = {k: result[k] for k in ("loss_coefficient_mass_averaged", "mach_inlet", "mach_exit",
                                                "pressure_ratio", "exit_isentropic_mach", "isentropic_mach_max")}
    title = (f"{SOLVER} {g.turbulence}, M1 {planes['mach_inlet']:.3f}, Re {g.reynolds:.3g}: "
             f"outlet {a2:.2f} deg, loss {planes['loss_coefficient']:.4f}")
    sides = [(f"{s} side", x_c[order][side[order] == s], mach[order][side[order] == s])
             for s in ("suction", "pressure")]
    plotting.surface_pressure(sides, work / "isentropic_mach.png", title=title,
                              ylabel="isentropic Mach number", invert=False)
    return result
