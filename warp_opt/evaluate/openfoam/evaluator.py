"""The ``openfoam`` evaluator: options, the base design's warm-start fields, one design's run and its result.

See the package docstring for what it computes; :data:`OPTIONS` for the ``[evaluator]`` keys.
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from warp_opt import plotting
from warp_opt.errors import InputError
from warp_opt.evaluate import BASE_RECORD, Evaluation, EvaluationError, design_directory, select_objectives
from warp_opt.evaluate.openfoam.compressible import DENSITY_RELAXATION
from warp_opt.evaluate.openfoam.dictionaries import (
    BETA,
    BETA_STAR,
    TURBULENCE_MODELS,
    Physics,
    control_dict,
    fv_schemes,
    fv_solution,
    initial_fields,
    write_case,
)
from warp_opt.evaluate.openfoam.fields import (
    chordwise,
    cp_sides,
    internal_field,
    latest_time,
    patch_values,
    replace_internal_field,
    y_plus,
)
from warp_opt.evaluate.openfoam.outcome import attempt_record, blade_sides, wall_warnings
from warp_opt.evaluate.openfoam.planes import BAND, face_plane, place_planes, plane_band
from warp_opt.evaluate.openfoam.polymesh import cell_blocks, passage_polymesh
from warp_opt.evaluate.openfoam.run import Convergence, check_mesh, find_tool, openfoam_version, run_solver
from warp_opt.util.atomic import atomic_write_text
from warp_opt.util.schema import REQUIRED, OneOf, Range, check_table

log = logging.getLogger("warp_opt.evaluate.openfoam")

#: objective name -> (what it minimises, from the result dict)
OBJECTIVES = {
    "loss": ("mixed-out total-pressure loss coefficient", lambda r: r["loss_coefficient"]),
    "neg_pressure_rise": ("-(mixed-out static pressure rise coefficient)", lambda r: -r["pressure_rise_coefficient"]),
    "neg_turning": ("-(inlet - mixed-out outlet flow angle), deg", lambda r: -r["turning_deg"]),
    "outlet_angle": ("mixed-out outlet flow angle, deg", lambda r: r["outlet_angle_deg"]),
    # compressible only (mach or exit_mach):
    "isentropic_mach_max": ("the blade's highest isentropic Mach number", lambda r: r["isentropic_mach_max"]),
    "mach_exit": ("mixed-out exit Mach number", lambda r: r["mach_exit"]),
}
COMPRESSIBLE_OBJECTIVES = ("isentropic_mach_max", "mach_exit")
DEFAULT_OBJECTIVES = ("loss", "neg_pressure_rise")
POSITIVE = Range(0.0, open_lower=True)
DEFAULT_REYNOLDS = 5.0e5
#: option -> (type, default, rule, meaning); the schema of util/schema.py is the first three
OPTIONS = {
    "inlet_angle": (float, REQUIRED, Range(-89.0, 89.0, True, True), "inlet flow angle, degrees from the x axis"),
    "reynolds": (float, None, POSITIVE, "Reynolds number on the chord and the inlet speed (default 5e5)"),
    "turbulence": (str, "kOmegaSST", OneOf(TURBULENCE_MODELS), " | ".join(TURBULENCE_MODELS)),
    "intensity": (float, 0.02, POSITIVE, "inlet turbulence intensity"),
    "length_scale": (float, 0.02, POSITIVE, "inlet turbulence length scale / chord"),
    "intensity_leading_edge": (float, None, POSITIVE, "k-omega models: Tu reached at the leading edge; sets the "
                                                      "inlet omega from the free-stream decay (not length_scale)"),
    "nu_tilda_ratio": (float, 3.0, POSITIVE, "Spalart-Allmaras: inlet nuTilda / nu"),
    "inlet_plane": (float, 0.5, Range(0.0), "measurement plane, axial chords ahead of the leading edge"),
    "outlet_plane": (float, 1.0, Range(0.0), "measurement plane, axial chords behind the trailing edge"),
    "objectives": ((list, tuple), DEFAULT_OBJECTIVES, None, f"names from {', '.join(OBJECTIVES)}"),
    "warm_start": (bool, True, None, "start every design from the base design's converged fields"),
    "warm_correction": (bool, True, None, "add the inviscid velocity change from the base design to the copied "
                                          "velocity"),
    "max_iterations": (int, 3000, Range(1), "SIMPLE iteration limit of one run"),
    "residual_tolerance": (float, None, POSITIVE, "initial residual every solved field must be below (default "
                                                  "3e-4; with a Mach number 1e-4)"),
    "window": (int, 20, Range(2), "iterations over which the objectives must have settled"),
    "loss_tolerance": (float, 5.0e-3, POSITIVE, "relative spread of the loss allowed over the window"),
    "angle_tolerance": (float, 0.05, POSITIVE, "spread of the outlet angle allowed over the window, deg"),
    "timeout": (float, 900.0, POSITIVE, "seconds one solver run may take"),
    "check_mesh": (bool, True, None, "run checkMesh on every design's mesh (a failed check is an EvaluationError)"),
    "keep": (bool, False, None, "keep every design's case directory"),
    "workdir": (str, None, None, "root of the case directories when the caller gives none"),
    # the compressible path (rhoSimpleFoam; compressible.py): one of mach, exit_mach
    "mach": (float, None, Range(0.0, 1.2, True, True), "inlet Mach number (compressible: rhoSimpleFoam)"),
    "exit_mach": (float, None, Range(0.0, 1.2, True, True), "exit isentropic Mach number (compressible: rhoSimpleFoam)"),
    "density_relaxation": (float, DENSITY_RELAXATION, Range(0.0, 1.0, True, False),
                           "compressible: the density's SIMPLE relaxation factor (finer meshes may need less)"),
    "exit_reynolds": (float, None, POSITIVE, "with exit_mach, in place of reynolds: the exit isentropic Reynolds "
                                             "number on the chord"),
    "total_temperature": (float, 288.15, POSITIVE, "compressible: inlet total temperature, K"),
    "max_isentropic_mach": (float, None, POSITIVE, "compressible: constraint isentropic_mach_max <= this"),
    # multi-point objectives (operating_points.py)
    "operating_points": (list, None, None, "incidences (deg) added to inlet_angle, the first the design point; "
                                           "objectives NAME@design, @off_design, @mean, @max, @INCIDENCE"),
}
SCHEMA = {key: entry[:3] for key, entry in OPTIONS.items()}
BASE_DIR = "openfoam_base"
#: non-orthogonality (deg) above which simpleFoam diverges on these meshes: a stretched-triangle wall
#: layer's split quadrilaterals (89 deg) crash it within 20 iterations (docs/openfoam.md, Limits)
MAX_NON_ORTHOGONALITY = 80.0
#: the base design's residual target, as a fraction of the designs' (prepare)
BASE_RESIDUAL = 0.01
WARM_FIELDS = {"kOmegaSST": ("U", "p", "k", "omega", "nut"),
               "kOmegaSSTLM": ("U", "p", "k", "omega", "nut", "ReThetat", "gammaInt"),
               "SpalartAllmaras": ("U", "p", "nuTilda", "nut"), "laminar": ("U", "p")}


def approach_length(mesh, inlet_angle: float) -> float:
    """The free stream's path from the inlet to the leading edge: the axial gap over cos(inlet angle)."""
    x_in = float(mesh.points[mesh.group("inlet").nodes, 0].max())
    x_le = float(mesh.points[mesh.group("blade").nodes, 0].min())
    return (x_le - x_in) / math.cos(math.radians(inlet_angle))


def check_options(options: dict) -> dict:
    """The ``[evaluator]`` table checked against :data:`OPTIONS` (util/schema.py), then what ties two
    options together."""
    values = check_table("[evaluator]", options, SCHEMA)
    le = values["intensity_leading_edge"]
    if le is not None and not le < values["intensity"]:
        raise InputError(f"[evaluator] intensity_leading_edge: expected a number below intensity "
                         f"({values['intensity']:g}), got {le!r}")
    from warp_opt.evaluate.openfoam.compressible import check_mach
    check_mach("mach", values["mach"])
    check_mach("exit_mach", values["exit_mach"])
    if values["mach"] is not None and values["exit_mach"] is not None:
        raise InputError("[evaluator] give one of mach (inlet) and exit_mach (exit isentropic), not both")
    compressible = values["mach"] is not None or values["exit_mach"] is not None
    if values["exit_reynolds"] is not None:
        if values["exit_mach"] is None:
            raise InputError("[evaluator] exit_reynolds: the exit isentropic Reynolds number needs exit_mach")
        if values["reynolds"] is not None:
            raise InputError("[evaluator] give one of reynolds (inlet) and exit_reynolds (exit isentropic), not both")
    elif values["reynolds"] is None:
        values["reynolds"] = DEFAULT_REYNOLDS
    if not compressible:
        names = [values["objectives"]] if isinstance(values["objectives"], str) else values["objectives"]
        bad = [n for n in names if n.partition("@")[0] in COMPRESSIBLE_OBJECTIVES]
        if bad or values["max_isentropic_mach"] is not None:
            raise InputError(f"[evaluator] {', '.join(bad) or 'max_isentropic_mach'}: compressible only "
                             "(give mach or exit_mach)")
    if values["residual_tolerance"] is None:
        from warp_opt.evaluate.openfoam.compressible import RESIDUAL_TOLERANCE
        values["residual_tolerance"] = RESIDUAL_TOLERANCE if compressible else Convergence.residual
    if values["window"] >= values["max_iterations"]:
        raise InputError(f"[evaluator] window ({values['window']}) must be below max_iterations "
                         f"({values['max_iterations']})")
    return values


def topology_signature(mesh, physics: Physics, numerics: dict | None = None) -> str:
    """What a warm start needs to be equal: the cells, the boundary groups, the physics, and every
    setting that changes the converged answer (``numerics``: the schemes, the relaxation and linear
    solver tolerances, the convergence criterion, the OpenFOAM version)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.simplices).tobytes())    # a mixed mesh: its corners stand for its cells
    for name in sorted(mesh.groups):
        h.update(name.encode())
        h.update(np.ascontiguousarray(mesh.groups[name].facets).tobytes())
    h.update(json.dumps(physics.__dict__, sort_keys=True).encode())
    h.update(json.dumps(numerics or {}, sort_keys=True, default=str).encode())
    return h.hexdigest()


class OpenFOAMEvaluator:
    """Evaluator protocol (``warp_opt.evaluate``) over simpleFoam; see the package docstring."""

    name = "openfoam"

    def __init__(self, **options):
        o = check_options(options)
        self.options = o
        self.inlet_angle = o["inlet_angle"]
        self.reynolds = o["reynolds"]
        self.turbulence = o["turbulence"]
        self.intensity, self.length_scale, self.nu_tilda_ratio = o["intensity"], o["length_scale"], o["nu_tilda_ratio"]
        self.intensity_leading_edge = o["intensity_leading_edge"]
        self.points = None     # the multi-point side (operating_points.py), when operating_points are given
        if o["operating_points"] is None:
            self.objective_names = select_objectives(o["objectives"], OBJECTIVES)
        self.mach, self.exit_mach, self.total_temperature = o["mach"], o["exit_mach"], o["total_temperature"]
        self.exit_reynolds = o["exit_reynolds"]
        self.density_relaxation = o["density_relaxation"]
        self.compressible = self.mach is not None or self.exit_mach is not None
        self.max_isentropic_mach = o["max_isentropic_mach"]
        self.constraint_names = () if self.max_isentropic_mach is None else ("isentropic_mach_max",)
        if o["operating_points"] is not None:
            from warp_opt.evaluate.openfoam.operating_points import OperatingPoints, check_points
            names = [o["objectives"]] if isinstance(o["objectives"], str) else o["objectives"]
            self.points = OperatingPoints(self, check_points(o["operating_points"], self.inlet_angle), names,
                                          OBJECTIVES)
            self.objective_names, self.constraint_names = tuple(self.points.objectives), tuple(self.points.constraints)
        self.warm_start, self.warm_correction = o["warm_start"], o["warm_correction"]
        self.check_mesh, self.keep, self.workdir = o["check_mesh"], o["keep"], o["workdir"]
        self.max_iterations, self.timeout = o["max_iterations"], o["timeout"]
        self.inlet_plane, self.outlet_plane = o["inlet_plane"], o["outlet_plane"]
        self.criterion = Convergence(residual=o["residual_tolerance"], window=o["window"],
                                     loss_rel=o["loss_tolerance"], angle=o["angle_tolerance"])
        if self.compressible:
            # rhoSimpleFoam's slowest mode decays over about a hundred iterations: a spread over the
            # window alone stops on a drifting loss (docs/compressible.md, warm and cold)
            from warp_opt.evaluate.openfoam.compressible import DRIFT_WINDOW
            self.criterion = replace(self.criterion, drift_window=DRIFT_WINDOW)
        self.base_dir: Path | None = None   # set by prepare()

    # -- the physics of a design ----------------------------------------------------------
    def physics(self, mesh, geometry=None) -> Physics:
        chord = getattr(geometry, "chord", None) if geometry is not None else None
        if not chord:
            p = mesh.points[mesh.group("blade").nodes]
            chord = float(np.max(np.linalg.norm(p[:, None] - p[None], axis=2)))
        # an exit_reynolds case's inlet Reynolds number is found below, from a unit one
        physics = Physics(self.inlet_angle, self.reynolds or 1.0, self.turbulence, self.intensity, self.length_scale,
                          float(chord), self.nu_tilda_ratio)
        if self.intensity_leading_edge is not None and self.turbulence.startswith("kOmega"):
            # the inlet omega whose free-stream decay takes Tu from intensity to intensity_leading_edge
            t = approach_length(mesh, self.inlet_angle) / physics.chord
            ratio = (self.intensity / self.intensity_leading_edge) ** (2.0 * BETA / BETA_STAR)
            physics = replace(physics, omega_inlet=(ratio - 1.0) / (BETA * t * physics.chord))
        if self.compressible:
            from warp_opt.evaluate.openfoam.compressible import gas
            g = gas(physics, self.mach, self.exit_mach, self.total_temperature, self.density_relaxation)
            if self.exit_reynolds is not None:
                # at fixed Mach numbers and total temperature the densities scale with the inlet
                # Reynolds number, and the exit isentropic one with them
                g = replace(g, reynolds=self.exit_reynolds / g.exit_isentropic_reynolds)
            return g
        return physics

    @property
    def solver(self) -> str:
        return "rhoSimpleFoam" if self.compressible else "simpleFoam"

    def numerics(self) -> dict:
        """Every numerical setting the converged answer depends on (the warm-start signature's)."""
        if self.compressible:
            from warp_opt.evaluate.openfoam.compressible import numerics
            return {**numerics(self.density_relaxation), "controlDict": control_dict(self.max_iterations),
                    "criterion": self.criterion.as_dict(), "base_residual": BASE_RESIDUAL,
                    "openfoam": openfoam_version()}
        return {"fvSchemes": fv_schemes(self.turbulence), "fvSolution": fv_solution(warm=False),
                "fvSolution_warm": fv_solution(warm=True), "controlDict": control_dict(self.max_iterations),
                "criterion": self.criterion.as_dict(), "base_residual": BASE_RESIDUAL,
                "openfoam": openfoam_version()}

    def signature(self, mesh, physics: Physics) -> str:
        return topology_signature(mesh, physics, self.numerics())

    # -- the protocol ----------------------------------------------------------------------
    def evaluate(self, mesh, geometry=None, context: dict | None = None) -> Evaluation:
        """Solve the design (warm from the base fields when prepared), score it."""
        context = context or {}
        if self.points is not None:
            return self.points.evaluate(mesh, geometry, context)
        # the run's prepare() result reaches every design (and every worker) through the context
        base = (context.get("prepared") or {}).get("base_fields") or self.base_dir
        result = self.solve(mesh, geometry, context, base_dir=Path(base) if base and self.warm_start else None)
        objectives = {k: float(OBJECTIVES[k][1](result)) for k in self.objective_names}
        constraints = {} if self.max_isentropic_mach is None else \
            {"isentropic_mach_max": result["isentropic_mach_max"] - self.max_isentropic_mach}
        bad = [k for k, v in {**objectives, **constraints}.items() if not math.isfinite(v)]
        if bad:
            raise EvaluationError(f"openfoam: non-finite {', '.join(bad)}")
        return Evaluation(objectives, constraints, result)

    def prepare(self, run_dir, base_mesh, base_geometry=None, context: dict | None = None) -> dict:
        """Solve the base design once, cold, and keep its converged fields in ``run_dir/openfoam_base``
        (reused as they are when a run resumes and by every worker).  Returns what the run records:
        ``base_iterations``, ``base_fields`` (the directory, for the designs' context), ``base``
        (the base design's result).  A base design that cannot be solved leaves every design cold."""
        from warp_opt.evaluate.openfoam.warm import potential_velocity

        if self.points is not None:
            return self.points.prepare(run_dir, base_mesh, base_geometry, context)
        if not self.warm_start:
            return {}
        find_tool(self.solver)
        d = Path(run_dir) / BASE_DIR
        physics = self.physics(base_mesh, base_geometry)
        signature = self.signature(base_mesh, physics)
        meta_path = d / BASE_RECORD
        if meta_path.is_file():
            meta = json.loads(meta_path.read_text())
            if meta.get("signature") == signature and (d / "fields").is_dir():
                self.base_dir = d
                return {"base_iterations": meta["iterations"], "base_fields": str(d), "base": meta.get("result")}
            log.info("the base fields in %s are of another mesh, flow or numerics: solving the base design again", d)
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
        try:
            # the base fields converged far below the designs' residual target: a field stopped at it
            # still carries the slowest decaying mode, which every warm start would then inherit
            result = self.solve(base_mesh, base_geometry, {**(context or {}), "workdir": str(d), "name": "case"},
                                base_dir=None, keep_case=True,
                                criterion=replace(self.criterion, residual=self.criterion.residual * BASE_RESIDUAL))
        except EvaluationError as e:
            log.warning("the base design could not be solved (%s): every design starts cold", e)
            shutil.rmtree(d, ignore_errors=True)
            return {"base_iterations": None, "base_error": str(e)}
        case = d / "case"
        final = latest_time(case)
        (d / "fields").mkdir()
        names = physics.fields if self.compressible else WARM_FIELDS[self.turbulence]
        for name in (*names, *(("rho",) if (final / "rho").is_file() else ()), "phi"):
            shutil.copy2(final / name, d / "fields" / name)
        shutil.rmtree(case, ignore_errors=True)
        velocity = potential_velocity(base_mesh, base_geometry, self.inlet_angle, (context or {}).get("blade_nodes"))
        if velocity is not None:
            np.save(d / "potential_velocity.npy", velocity)
        meta = {"signature": signature, "iterations": result["iterations"], "result": result}
        atomic_write_text(meta_path, json.dumps(meta, indent=1))
        self.base_dir = d
        return {"base_iterations": result["iterations"], "base_fields": str(d), "base": result}

    # -- one design --------------------------------------------------------------------------
    def _directory(self, context: dict) -> Path:
        return design_directory(context, self.workdir, "openfoam")

    def _warm_fields(self, base_dir: Path | None, mesh, physics: Physics) -> Path | None:
        """The base fields' directory when they belong to this mesh, flow and numerics, else None."""
        if base_dir is None:
            return None
        fields = Path(base_dir) / "fields"
        try:
            meta = json.loads((Path(base_dir) / BASE_RECORD).read_text())
        except (OSError, ValueError):   # a worker that does not see the run directory
            log.warning("no base fields readable in %s: solving cold", base_dir)
            return None
        if meta.get("signature") == self.signature(mesh, physics) and fields.is_dir():
            return fields
        log.warning("the base fields in %s are of another mesh topology, flow or numerics: solving cold", base_dir)
        return None

    def solve(self, mesh, geometry=None, context: dict | None = None, base_dir: Path | None = None,
              keep_case: bool = False, criterion: Convergence | None = None) -> dict:
        """The design's result dict (the JSON keys of the package docstring); EvaluationError when the
        run fails, OpenFOAMMissing when OpenFOAM is not installed."""
        context = context or {}
        criterion = criterion or self.criterion
        if self.compressible:
            from warp_opt.evaluate.openfoam import compressible_run
            return compressible_run.solve(self, mesh, geometry, context, base_dir, keep_case, criterion)
        find_tool("simpleFoam")
        t0 = time.perf_counter()
        physics = self.physics(mesh, geometry)
        poly = passage_polymesh(mesh)
        cyclic = tuple(p.name for p in poly.patches if p.type == "cyclic")
        work = self._directory(context)
        try:
            poly.write(work)
            write_case(work, physics, self.max_iterations, cyclic)
            checked = self._checked(work)
            fields = self._warm_fields(base_dir, mesh, physics)
            attempts = []
            if fields is not None:
                for f in fields.iterdir():
                    shutil.copy2(f, work / "0" / f.name)
                self._correct(work, Path(base_dir), mesh, geometry, context)
                # near its answer, with the cold retry behind it, a warm run takes larger steps (WARM_SOLUTION)
                (work / "system" / "fvSolution").write_text(fv_solution(warm=True))
                run = run_solver(work, criterion, physics.solved, self.max_iterations, self.timeout)
                attempts.append(("warm", run))
                if not run.converged:
                    log.info("warm start failed (%s): solving cold", run.reason)
                    reset_to_cold(work, physics, cyclic)
            if not attempts or not attempts[-1][1].converged:
                run = run_solver(work, criterion, physics.solved, self.max_iterations, self.timeout)
                attempts.append(("cold", run))
            if not run.converged:
                raise EvaluationError(f"openfoam: {run.reason}" + (
                    f" (after a failed warm start: {attempts[0][1].reason})" if len(attempts) > 1 else ""))
            result = self._result(work, poly, mesh, geometry, physics, run, attempts, checked, context)
            result["seconds"] = time.perf_counter() - t0
            out_dir = context.get("out_dir")
            if out_dir:
                shutil.copy2(work / "cp.png", Path(out_dir) / "cp.png")
                result["cp_plot"] = str(Path(out_dir) / "cp.png")
            return result
        finally:
            if not (self.keep or keep_case):
                shutil.rmtree(work, ignore_errors=True)

    def _checked(self, work: Path):
        """checkMesh's verdict on the case's mesh (None when not checked); EvaluationError when it fails."""
        if not self.check_mesh:
            return None
        checked = check_mesh(work)
        if not checked.ok:
            raise EvaluationError(f"checkMesh failed on the design's mesh: {checked.failed}")
        if checked.non_orthogonality_max > MAX_NON_ORTHOGONALITY:
            raise EvaluationError(
                f"the mesh's faces reach {checked.non_orthogonality_max:.1f} deg non-orthogonality "
                f"(checkMesh), beyond the {MAX_NON_ORTHOGONALITY:g} deg simpleFoam solves on; a wall layer "
                "of stretched triangles (boundary_layer quads = false) makes such faces: use quads = true")
        return checked

    def _correct(self, work: Path, base_dir: Path, mesh, geometry, context: dict, speed: float = 1.0) -> None:
        """Add to the copied base velocity the change of the inviscid velocity from the base design to
        this one (the potential evaluator on both meshes, cell by cell, per unit inlet speed, times
        ``speed``): the circulation and the outlet angle the design changed are then in the initial
        field, not left for SIMPLE to find."""
        from warp_opt.evaluate.openfoam.warm import potential_velocity

        path = base_dir / "potential_velocity.npy"
        if not self.warm_correction or not path.is_file():
            return
        velocity = potential_velocity(mesh, geometry, self.inlet_angle, context.get("blade_nodes"))
        base = np.load(path)
        if velocity is None or base.shape != velocity.shape:
            return
        u = internal_field(work / "0" / "U")
        u[:, :2] += speed * (velocity - base)
        replace_internal_field(work / "0" / "U", u)

    def _planes(self, work: Path, mesh, poly) -> tuple[dict, list]:
        """The mixed-out and mass-averaged results on the two measurement planes, and the warnings
        of a plane moved inside the domain."""
        final = latest_time(work)
        x1, x2, cax, warnings = place_planes(mesh.points, mesh.group("blade").nodes, mesh.group("inlet").nodes,
                                             mesh.group("outlet").nodes, self.inlet_plane, self.outlet_plane)
        centres = np.concatenate([mesh.points[b].mean(axis=1) for b in cell_blocks(mesh)])
        u, p = internal_field(final / "U"), internal_field(final / "p")
        lower, upper = (q.name for q in poly.patches if q.type == "cyclic")
        phi = internal_field(final / "phi")
        phi_lower = patch_values(final / "phi", lower, poly.patch(lower).n_faces)
        phi_upper = patch_values(final / "phi", upper, poly.patch(upper).n_faces)
        h1, h2 = (plane_band(poly, centres, x, BAND * cax) for x in (x1, x2))
        a, b = (face_plane(poly, centres, phi, phi_lower, phi_upper, u, p, x, lower, upper, band=h)
                for x, h in ((x1, h1), (x2, h2)))
        m1, m2 = a.mixed_out(), b.mixed_out()
        w1, w2 = a.mass_averaged(), b.mass_averaged()
        q1 = 0.5        # the inlet's dynamic head: |W1| = 1 (dictionaries' units)
        x_le = float(mesh.points[mesh.group("blade").nodes, 0].min())
        out = {
            "outlet_angle_deg": m2["angle_deg"], "outlet_angle_mass_averaged_deg": w2["angle_deg"],
            "loss_coefficient": (m1["p0"] - m2["p0"]) / q1,
            "loss_coefficient_mass_averaged": (w1["p0"] - w2["p0"]) / q1,
            "pressure_rise_coefficient": (m2["p"] - m1["p"]) / q1,
            "inlet_plane_angle_deg": m1["angle_deg"],
            "planes": {"inlet_x": x1, "outlet_x": x2, "axial_chord": cax,
                       "inlet_plane": (x_le - x1) / cax, "outlet_plane": (x2 - x_le) / cax - 1.0,
                       "inlet_band": h1 / cax, "outlet_band": h2 / cax, "mass_flow_ratio": b.mass_flow / a.mass_flow},
        }
        return out, warnings

    def _result(self, work, poly, mesh, geometry, physics, run, attempts, checked, context) -> dict:
        last = run.history.last
        final = latest_time(work)
        blade = poly.patch("blade")
        p_blade = patch_values(final / "p0", "blade", blade.n_faces)   # p0 = p on a no-slip wall
        le, te, lower = blade_sides(mesh, geometry, blade.edges, context.get("blade_nodes"))
        centres = 0.5 * (mesh.points[blade.edges[:, 0]] + mesh.points[blade.edges[:, 1]])
        x_c, _ = chordwise(centres, mesh.points[le], mesh.points[te])
        p1 = -0.5 * last.pressure_rise        # the inlet's area-averaged static pressure; the outlet's is 0
        cp = (p_blade - p1) / 0.5
        yp = y_plus(work)
        planes, warnings = self._planes(work, mesh, poly)
        warnings += wall_warnings(mesh, yp["max"])
        for w in warnings:
            log.warning("openfoam: %s", w)
        metal = getattr(getattr(geometry, "params", None), "outlet_metal_angle", None)
        a2 = planes["outlet_angle_deg"]
        result = {
            "inlet_angle_deg": physics.inlet_angle, **planes,
            "turning_deg": physics.inlet_angle - a2,
            "deviation_deg": None if metal is None else a2 - float(metal),
            "at_boundaries": {"loss_coefficient": last.loss, "outlet_angle_deg": last.outlet_angle,
                              "pressure_rise_coefficient": last.pressure_rise},
            "y_plus": {"mean": yp["mean"], "max": yp["max"]}, "warnings": warnings,
            "iterations": int(sum(r.iterations for _, r in attempts)), "converged": True,
            "residuals": dict(last.residuals), **attempt_record(attempts),
            "solver": f"simpleFoam {physics.turbulence}", "openfoam_version": run.history.version,
            "reynolds": physics.reynolds, "chord": physics.chord, "cells": poly.n_cells,
            "intensity_leading_edge": (physics.intensity_after(approach_length(mesh, physics.inlet_angle))
                                       if physics.turbulence.startswith("kOmega") else None),
            "check_mesh": None if checked is None else checked.as_dict(),
            "cp_min": float(cp.min()), "case_dir": str(work) if self.keep else None,
        }
        title = (f"simpleFoam {physics.turbulence}, Re {physics.reynolds:.3g}: inlet {physics.inlet_angle:.2f}, "
                 f"outlet {a2:.2f} deg, loss {planes['loss_coefficient']:.4f}")
        plotting.surface_pressure(cp_sides(x_c, lower, cp), work / "cp.png", title=title,
                                  ylabel="Cp = (p - p1) / (rho W1^2 / 2)")
        return result


def reset_to_cold(work: Path, physics: Physics, cyclic) -> None:
    """Back to a cold start, as if the warm attempt had never run: ``0/`` holds only the uniform initial
    fields (no copied field, no flux ``phi``), no other time directory, no post-processing output;
    the warm attempt's log kept as ``log.simpleFoam.warm``."""
    work = Path(work)
    if (work / "log.simpleFoam").is_file():
        (work / "log.simpleFoam").replace(work / "log.simpleFoam.warm")
    for p in work.iterdir():
        if p.is_dir() and p.name not in ("0", "constant", "system"):
            shutil.rmtree(p)
    shutil.rmtree(work / "0", ignore_errors=True)
    (work / "0").mkdir()
    for name, text in initial_fields(physics, cyclic).items():
        (work / "0" / name).write_text(text)
    (work / "system" / "fvSolution").write_text(fv_solution(warm=False))
    (work / "stop").unlink(missing_ok=True)
