"""The compressible path of the ``openfoam`` evaluator: rhoSimpleFoam at the inlet (or exit) Mach number.

Gas: air as a perfect gas (R = 287.05 J/(kg K), constant cp = 1004.7 J/(kg K), gamma = 1.4),
Sutherland's viscosity (As = 1.458e-6, Ts = 110.4 K).  Units are SI with the mesh's length unit as
metres.  The inlet state follows from the total temperature ``T01`` (``total_temperature``), the
Mach number asked for and the Reynolds number on the chord and the inlet speed:
``T1 = T01 / (1 + (g - 1)/2 M1^2)``, ``W1 = M1 sqrt(g R T1)``, ``rho1 = Re mu(T1) / (W1 c)``,
``p1 = rho1 R T1`` and ``p01 = p1 (T01 / T1)^(g/(g-1))``: Mach and Reynolds are set independently
(the total pressure carries the Reynolds number).

Boundary conditions:

* inlet: total pressure ``p01`` (isentropic, ``totalPressure`` with ``psi``), total temperature ``T01``,
  the velocity's direction at the inlet angle and its magnitude from the flux
  (``pressureDirectedInletOutletVelocity``), the turbulence as the incompressible path's, in SI;
* outlet: static pressure ``p2`` (``fixedValue``), everything else ``inletOutlet``;
* blade: no slip, adiabatic; the incompressible path's wall functions and ``alphat``'s.

The outlet pressure is found by an outer iteration (:func:`outlet_pressure_step`): a converged run
gives the mixed-out inlet Mach number (or the exit isentropic Mach number), the outlet pressure is
moved so that it is the one asked for, and the run continues from its own fields (moved to the new
inlet state, :func:`rescale_to_outlet_pressure`) until it is within :data:`MACH_TOLERANCE`; the
last, strict run starts from one more step.  Each step keeps the measured pressure-rise fraction
``(p2 - p1) / (p01 - p1)`` and puts the inlet at the asked state (the first step), then a secant on
the measured Mach numbers.  An outlet pressure lowered without the inlet Mach number following is a
choked passage: an evaluation error with that reason.

Results on the measurement planes (:func:`plane_results`): the mixed-out state conserving mass,
both momentum components and total enthalpy (:func:`mixed_out_compressible`), so

* ``loss_coefficient = (p01 - p02) / (p01 - p1)`` (isentropic loss, mixed-out), the mass-averaged
  total pressure's beside it;
* ``mach_inlet``, ``mach_exit``, ``pressure_ratio = p2 / p1``, ``exit_isentropic_mach``;
* ``isentropic_mach``: ``M_is = sqrt(2/(g-1) ((p01/p)^((g-1)/g) - 1))`` on the blade's faces
  (``x_c``, ``mach``, ``side``) and its maximum ``isentropic_mach_max``.
"""
from __future__ import annotations

import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warp_opt.errors import InputError
from warp_opt.evaluate import EvaluationError
from warp_opt.evaluate.openfoam.dictionaries import Physics, foam_dict, initial_fields, turbulence_div_schemes
from warp_opt.evaluate.openfoam.fields import internal_field, latest_time, patch_values
from warp_opt.evaluate.openfoam.planes import BAND, face_plane, place_planes, plane_band
from warp_opt.evaluate.openfoam.polymesh import cell_blocks

GAMMA = 1.4
MOL_WEIGHT = 28.9647                     # air, kg/kmol
R_GAS = 8314.47 / MOL_WEIGHT             # 287.05 J/(kg K)
CP = GAMMA * R_GAS / (GAMMA - 1.0)       # 1004.7 J/(kg K)
SUTHERLAND_AS, SUTHERLAND_TS = 1.458e-6, 110.4
#: a run's inlet Mach number (or exit isentropic Mach number) within this of the one asked for: the
#: next run is the strict one
MACH_TOLERANCE = 0.006
#: the answer's Mach number within this of the one asked for (the strict run's; one that drifted
#: further while converging takes another step): the loss moves by ~0.55 % per 0.001 at Mach 0.6
ANSWER_MACH_TOLERANCE = 0.0005
#: the designs' residual target (``residual_tolerance``'s default here): at the incompressible
#: path's 3e-4 the shipped case's strict runs stopped on the slow mass-flow mode, warm and cold up to
#: 2 % apart; at 1e-4 they lie within 0.5 % of the converged loss (docs/compressible.md)
RESIDUAL_TOLERANCE = 1.0e-4
#: the density's relaxation factor (``[evaluator] density_relaxation``).  0.05, OpenFOAM's
#: rhoSimpleFoam tutorials', grows on the LRN-like case's mesh refined once (44 816 cells) and fails
#: on the SPLEEN cascade above exit Mach 0.65; 0.02 converges both.  A steady answer does not depend
#: on it, only the path: finer meshes may need less (docs/compressible.md, grid convergence)
DENSITY_RELAXATION = 0.02
#: an outlet-pressure step moves the converged fields to the new inlet state (rescale_to_outlet_pressure)
RESCALE = True
#: the iterations over which a strict run's objectives are projected (run.Convergence.drift_window)
DRIFT_WINDOW = 40
#: outlet-pressure steps per design before the iteration gives up
MAX_OUTER = 8
#: the Mach numbers a case may ask for: (0, MAX_MACH)
MAX_MACH = 1.2
#: the turbulence models whose compressible fields this module writes
MODELS = ("kOmegaSST", "kOmegaSSTLM", "SpalartAllmaras", "laminar")


def sutherland(t: float) -> float:
    return SUTHERLAND_AS * math.sqrt(t) / (1.0 + SUTHERLAND_TS / t)


def isentropic_ratio(mach) -> np.ndarray | float:
    """p0 / p of an isentropic flow at ``mach``."""
    return (1.0 + 0.5 * (GAMMA - 1.0) * np.asarray(mach) ** 2) ** (GAMMA / (GAMMA - 1.0))


def isentropic_mach(p0, p) -> np.ndarray:
    """The Mach number of an isentropic expansion from ``p0`` to ``p``."""
    r = np.maximum(np.asarray(p0, float) / np.asarray(p, float), 1.0)
    return np.sqrt(2.0 / (GAMMA - 1.0) * (r ** ((GAMMA - 1.0) / GAMMA) - 1.0))


@dataclass(frozen=True)
class Gas(Physics):
    """The incompressible :class:`Physics` (angle, Re, turbulence, chord) plus the Mach number asked for:
    ``mach`` (inlet) or ``exit_mach`` (exit isentropic), and the total temperature."""

    mach: float | None = None
    exit_mach: float | None = None
    total_temperature: float = 288.15
    density_relaxation: float = DENSITY_RELAXATION

    @property
    def design_mach(self) -> float:
        """The inlet Mach number the inflow state is built on (an exit-Mach case: a first guess)."""
        return self.mach if self.mach is not None else min(0.6 * self.exit_mach, 0.7)

    @property
    def t1(self) -> float:
        return self.total_temperature / (1.0 + 0.5 * (GAMMA - 1.0) * self.design_mach ** 2)

    @property
    def speed(self) -> float:
        return self.design_mach * math.sqrt(GAMMA * R_GAS * self.t1)

    @property
    def mu1(self) -> float:
        return sutherland(self.t1)

    @property
    def rho1(self) -> float:
        return self.reynolds * self.mu1 / (self.speed * self.chord)

    @property
    def p1(self) -> float:
        return self.rho1 * R_GAS * self.t1

    @property
    def p01(self) -> float:
        return self.p1 * float(isentropic_ratio(self.design_mach))

    @property
    def exit_isentropic_reynolds(self) -> float | None:
        """An exit-Mach case's ``rho2is W2is c / mu(T2is)``: the isentropic expansion from the inflow's
        total state to the exit Mach number asked for (None for an inlet-Mach case)."""
        if self.exit_mach is None:
            return None
        t2 = self.total_temperature / (1.0 + 0.5 * (GAMMA - 1.0) * self.exit_mach ** 2)
        rho2 = self.p01 / float(isentropic_ratio(self.exit_mach)) / (R_GAS * t2)
        return rho2 * self.exit_mach * math.sqrt(GAMMA * R_GAS * t2) * self.chord / sutherland(t2)

    @property
    def nu(self) -> float:                 # the inlet's kinematic viscosity, SI
        return self.mu1 / self.rho1

    @property
    def fields(self) -> tuple[str, ...]:
        turb = {"kOmegaSST": ("k", "omega", "nut", "alphat"),
                "kOmegaSSTLM": ("k", "omega", "nut", "ReThetat", "gammaInt", "alphat"),
                "SpalartAllmaras": ("nuTilda", "nut", "alphat"),
                "laminar": ()}[self.turbulence]
        return ("U", "p", "T", *turb)

    @property
    def solved(self) -> tuple[str, ...]:
        turb = {"kOmegaSST": ("k", "omega"), "kOmegaSSTLM": ("k", "omega", "ReThetat", "gammaInt"),
                "SpalartAllmaras": ("nuTilda",), "laminar": ()}[self.turbulence]
        return ("Ux", "Uy", "p", "e", *turb)


def check_mach(key: str, value) -> None:
    if value is not None and not (0.0 < value < MAX_MACH):
        raise InputError(f"[evaluator] {key}: expected a Mach number in (0, {MAX_MACH:g}), got {value!r}")


def gas(physics: Physics, mach, exit_mach, total_temperature, density_relaxation=DENSITY_RELAXATION) -> Gas:
    if physics.turbulence not in MODELS:
        raise InputError(f"[evaluator] turbulence '{physics.turbulence}' has no compressible set-up yet "
                         f"(with mach / exit_mach: {', '.join(MODELS)})")
    return Gas(**physics.__dict__, mach=mach, exit_mach=exit_mach, total_temperature=total_temperature,
               density_relaxation=density_relaxation)


# -- the case files -------------------------------------------------------------------------------
def thermophysical_properties() -> str:
    body = f"""
thermoType
{{
    type            hePsiThermo;
    mixture         pureMixture;
    transport       sutherland;
    thermo          hConst;
    equationOfState perfectGas;
    specie          specie;
    energy          sensibleInternalEnergy;
}}
mixture         // air, a perfect gas with Sutherland's viscosity
{{
    specie          {{ molWeight {MOL_WEIGHT}; }}
    thermodynamics  {{ Cp {CP:.6g}; Hf 0; }}
    transport       {{ As {SUTHERLAND_AS}; Ts {SUTHERLAND_TS}; }}
}}
"""
    return foam_dict("dictionary", "thermophysicalProperties", "constant", body)


def control_dict(max_iterations: int) -> str:
    """The incompressible path's controlDict for rhoSimpleFoam: total pressure of the compressible flow
    (isentropic) in the flux-weighted averages the monitor reads."""
    from warp_opt.evaluate.openfoam.dictionaries import control_dict as incompressible

    text = incompressible(max_iterations).replace("application     simpleFoam;", "application     rhoSimpleFoam;")
    text = re.sub(r"mode            total;\n\s*result          p0;\n\s*rho             rhoInf;\n\s*rhoInf          1;\n"
                  r"\s*pRef            0;", "mode            isentropic;\n        result          p0;", text)
    return text


def fv_schemes(turbulence: str) -> str:
    turb = turbulence_div_schemes(turbulence)
    body = f"""
ddtSchemes      {{ default steadyState; }}
gradSchemes
{{
    default         Gauss linear;
}}
divSchemes
{{
    default         none;
    div(phi,U)      bounded Gauss linearUpwind grad(U);
    div(phi,e)      bounded Gauss linearUpwind grad(e);
    div(phi,K)      bounded Gauss linearUpwind grad(K);
    div(phi,Ekp)    bounded Gauss linearUpwind grad(Ekp);
    div(phid,p)     Gauss upwind;
    {turb}
    div(((rho*nuEff)*dev2(T(grad(U))))) Gauss linear;
}}
laplacianSchemes {{ default Gauss linear limited corrected 0.5; }}
interpolationSchemes {{ default linear; }}
snGradSchemes   {{ default limited corrected 0.5; }}
wallDist        {{ method meshWave; }}
"""
    return foam_dict("dictionary", "fvSchemes", "system", body)


#: relaxation of a cold and of a warm run: SIMPLE (not SIMPLEC: ``consistent yes`` with the pressure
#: unrelaxed diverged within 5 iterations at Mach 0.6); the density's is ``density_relaxation``
COLD_SOLUTION = {"p": 0.3, "U": 0.7, "e": 0.7, "turbulence": 0.7}
WARM_SOLUTION = {"p": 0.3, "U": 0.7, "e": 0.7, "turbulence": 0.7}


def fv_solution(warm: bool = False, transonic: bool = False, density: float = DENSITY_RELAXATION) -> str:
    o = {**(WARM_SOLUTION if warm else COLD_SOLUTION), "rho": density}
    body = f"""
solvers
{{
    p
    {{
        solver          GAMG;
        smoother        GaussSeidel;
        tolerance       1e-8;
        relTol          0.01;
    }}
    "(U|e|k|omega|nuTilda|ReThetat|gammaInt)"
    {{
        solver          smoothSolver;
        smoother        symGaussSeidel;
        tolerance       1e-10;
        relTol          0.01;
    }}
}}
SIMPLE
{{
    nNonOrthogonalCorrectors 0;
    consistent      no;
    transonic       {'yes' if transonic else 'no'};
    pMinFactor      0.2;
    pMaxFactor      2;
}}
relaxationFactors
{{
    fields
    {{
        p               {o['p']:g};
        rho             {o['rho']:g};
    }}
    equations
    {{
        U               {o['U']:g};
        e               {o['e']:g};
        "(k|omega|nuTilda|ReThetat|gammaInt)" {o['turbulence']:g};
    }}
}}
"""
    return foam_dict("dictionary", "fvSolution", "system", body)


_NUMBER = re.compile(r"(uniform\s+)([-+0-9.eE]+)")


def _scaled(text: str, factor: float) -> str:
    """An incompressible field file (inlet speed 1) in SI: its uniform values times ``factor``."""
    return _NUMBER.sub(lambda m: f"{m.group(1)}{float(m.group(2)) * factor:.10g}", text)


def initial_fields_compressible(g: Gas, cyclic, p2: float | None = None) -> dict[str, str]:
    """The 0/ files of a cold start; the outlet at ``p2`` (default: the inlet's static pressure)."""
    from warp_opt.evaluate.openfoam.dictionaries import foam_field

    ux, uy = g.velocity
    w = g.speed
    u = f"uniform ({ux * w:.10g} {uy * w:.10g} 0)"
    direction = f"uniform ({ux:.12g} {uy:.12g} 0)"
    p2 = g.p1 if p2 is None else p2
    common = {c: {"type": "cyclic"} for c in cyclic}
    common.update(front={"type": "empty"}, back={"type": "empty"})
    out = {}
    # the turbulence fields are the incompressible path's in SI: a quantity of dimensions [0 a -b]
    # scales with the speed to the power b (the length, the chord, is the same)
    for name, text in initial_fields(Physics(**{k: getattr(g, k) for k in Physics.__dataclass_fields__}),
                                     cyclic).items():
        if name in ("U", "p"):
            continue
        b = -int(re.search(r"dimensions\s+\[\S+ \S+ (\S+)", text).group(1))
        out[name] = _scaled(text, w ** b)
    out["U"] = foam_field("U", "volVectorField", "[0 1 -1 0 0 0 0]", u,
                      {"inlet": {"type": "pressureDirectedInletOutletVelocity", "inletDirection": direction,
                                 "value": u},
                       "outlet": {"type": "inletOutlet", "inletValue": "uniform (0 0 0)", "value": u},
                       "blade": {"type": "noSlip"}, **common})
    out["p"] = foam_field("p", "volScalarField", "[1 -1 -2 0 0 0 0]", f"uniform {g.p1:.10g}",
                      {"inlet": {"type": "totalPressure", "p0": f"uniform {g.p01:.10g}", "psi": "thermo:psi",
                                 "gamma": f"{GAMMA}", "value": f"uniform {g.p1:.10g}"},
                       "outlet": {"type": "fixedValue", "value": f"uniform {p2:.10g}"},
                       "blade": {"type": "zeroGradient"}, **common})
    t = f"uniform {g.t1:.10g}"
    out["T"] = foam_field("T", "volScalarField", "[0 0 0 1 0 0 0]", t,
                      {"inlet": {"type": "totalTemperature", "T0": f"uniform {g.total_temperature:.10g}",
                                 "gamma": f"{GAMMA}", "value": t},
                       "outlet": {"type": "inletOutlet", "inletValue": t, "value": t},
                       "blade": {"type": "zeroGradient"}, **common})
    if g.turbulence != "laminar":
        out["alphat"] = foam_field("alphat", "volScalarField", "[1 -1 -1 0 0 0 0]", "uniform 0",
                               {"inlet": {"type": "calculated", "value": "uniform 0"},
                                "outlet": {"type": "calculated", "value": "uniform 0"},
                                "blade": {"type": "compressible::alphatWallFunction", "Prt": "0.85",
                                          "value": "uniform 0"}, **common})
    return out


def write_case(case_dir, g: Gas, max_iterations: int, cyclic, p2: float | None = None, warm: bool = False,
               fields: bool = True) -> None:
    from warp_opt.evaluate.openfoam.dictionaries import turbulence_properties

    d = Path(case_dir)
    for sub in ("system", "constant", "0"):
        (d / sub).mkdir(parents=True, exist_ok=True)
    (d / "system" / "controlDict").write_text(control_dict(max_iterations))
    (d / "system" / "fvSchemes").write_text(fv_schemes(g.turbulence))
    (d / "system" / "fvSolution").write_text(fv_solution(warm, density=g.density_relaxation))
    (d / "constant" / "turbulenceProperties").write_text(turbulence_properties(g.turbulence))
    (d / "constant" / "thermophysicalProperties").write_text(thermophysical_properties())
    (d / "system" / "fvOptions").write_text(fv_options(g))
    if fields:
        for name, text in initial_fields_compressible(g, cyclic, p2).items():
            (d / "0" / name).write_text(text)


def fv_options(g: Gas) -> str:
    """A temperature limit for the first iterations of a cold start: the energy equation there can
    overshoot to a negative temperature (a floating-point exception at Mach 0.5 at iteration 4);
    the limits, 0.3 and 3 times the total temperature, are far outside any converged state."""
    body = f"""
limitT
{{
    type            limitTemperature;
    min             {0.3 * g.total_temperature:.6g};
    max             {3.0 * g.total_temperature:.6g};
    selectionMode   all;
}}
"""
    return foam_dict("dictionary", "fvOptions", "system", body)


def numerics(density: float = DENSITY_RELAXATION) -> dict:
    return {"fvSchemes": fv_schemes("kOmegaSST"), "fvSolution": fv_solution(False, density=density), "fvSolution_warm":
            fv_solution(True, density=density), "thermo": thermophysical_properties(), "fvOptions": "limitTemperature 0.3-3 T01",
            "mach_tolerance": MACH_TOLERANCE, "answer_mach_tolerance": ANSWER_MACH_TOLERANCE,
            "outer": "step before the strict run" + (", fields rescaled" if RESCALE else "")}


_OUTLET = re.compile(r"(\n    outlet\s*\n    \{)(.*?)(\n    \})", re.S)


def set_outlet_pressure(path, p2: float) -> None:
    """Rewrite the outlet patch of a p file (ours or one OpenFOAM wrote) as a fixed ``p2``."""
    text = Path(path).read_text()
    new, n = _OUTLET.subn(lambda m: f"{m.group(1)}\n        type            fixedValue;\n"
                                    f"        value           uniform {p2:.10g};{m.group(3)}", text, count=1)
    if n != 1:
        raise EvaluationError(f"{path}: no outlet patch to set the outlet pressure on")
    Path(path).write_text(new)


def outlet_pressure(path) -> float:
    m = _OUTLET.search(Path(path).read_text())
    v = re.search(r"value\s+uniform\s+([-+0-9.eE]+)", m.group(2)) if m else None
    if v is None:
        raise EvaluationError(f"{path}: the outlet pressure is not a uniform value")
    return float(v.group(1))


def rescale_to_outlet_pressure(directory: Path, g: Gas, p1_old: float, p1_new: float, p01: float) -> None:
    """Move a converged state (the fields in ``directory``) to the inlet static pressure ``p1_new``,
    keeping every cell's pressure coefficient ``(p - p1) / (p01 - p1)`` (the model the outlet-pressure
    step assumes) and total temperature: the speed scaled by the ratio of the isentropic speeds at
    the old and the new pressure (within 0.8-1.25), the density from the new pressure and
    temperature, the face flux removed (rhoSimpleFoam rebuilds it from rho U).  Without it the
    outlet's pressure step alone travels through the passage as a slow SIMPLE transient: 350
    iterations after a 0.3 % step on the test passage at Mach 0.6."""
    from warp_opt.evaluate.openfoam.fields import replace_internal_field

    d = Path(directory)
    p = internal_field(d / "p")
    u = internal_field(d / "U")
    t = internal_field(d / "T")
    cp = (p - p1_old) / (p01 - p1_old)
    p_new = p1_new + cp * (p01 - p1_new)

    def speed(pressure):                  # the isentropic speed from (p01, T01) to ``pressure``
        m = isentropic_mach(p01, pressure)
        return m * np.sqrt(GAMMA * R_GAS * g.total_temperature / (1.0 + 0.5 * (GAMMA - 1.0) * m * m))

    w_old, w_new = speed(p), speed(p_new)
    ratio = np.clip(np.where(w_old > 1e-6 * g.speed, w_new / np.maximum(w_old, 1e-300), 1.0), 0.8, 1.25)
    u_new = u * ratio[:, None]
    t_new = t + (np.sum(u[:, :2] ** 2, axis=1) - np.sum(u_new[:, :2] ** 2, axis=1)) / (2.0 * CP)
    replace_internal_field(d / "p", p_new)
    replace_internal_field(d / "U", u_new)
    replace_internal_field(d / "T", t_new)
    if (d / "rho").is_file():
        replace_internal_field(d / "rho", internal_field(d / "rho") * (p_new / p) * (t / t_new))
    (d / "phi").unlink(missing_ok=True)


def restart_from_latest(work: Path) -> None:
    """The run's converged fields become the next run's ``0/``; its time and post-processing
    directories go (the next run counts its iterations from 0)."""
    final = latest_time(work)
    if final is None:
        return
    for f in final.iterdir():
        if f.is_file():
            shutil.copy2(f, work / "0" / f.name)
    for p in work.iterdir():
        if p.is_dir() and p.name not in ("0", "constant", "system"):
            shutil.rmtree(p)


# -- the outer iteration on the outlet pressure ---------------------------------------------
def mass_flux_function(mach) -> np.ndarray | float:
    """``rho W / (p0 / sqrt(R T0))`` up to a constant: ``M (1 + (g-1)/2 M^2)^(-(g+1)/(2(g-1)))``."""
    m = np.asarray(mach, float)
    return m * (1.0 + 0.5 * (GAMMA - 1.0) * m * m) ** (-(GAMMA + 1.0) / (2.0 * (GAMMA - 1.0)))


def first_outlet_pressure(g: Gas, outlet_angle_deg: float | None) -> float:
    """The outlet pressure of a cold start: the isentropic one-dimensional passage from the inlet at the
    asked Mach number to the ``outlet_angle_deg`` (the inviscid flow's), mass conserved over the pitch:
    ``f(M2) cos a2 = f(M1) cos a1``.  Without an angle: the inlet's static pressure.  The viscous flow
    turns less, so this outlet pressure is high, the first inlet Mach number low: the safe side."""
    if g.exit_mach is not None:
        return g.p01 / float(isentropic_ratio(g.exit_mach))
    if outlet_angle_deg is None:
        return g.p1
    target = float(mass_flux_function(g.mach)) * math.cos(math.radians(g.inlet_angle)) / \
        math.cos(math.radians(outlet_angle_deg))
    lo, hi = 1e-6, 1.0                        # the subsonic branch, bisected
    if target >= float(mass_flux_function(1.0)):
        return g.p01 / float(isentropic_ratio(1.0))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mass_flux_function(mid) < target else (lo, mid)
    return g.p01 / float(isentropic_ratio(0.5 * (lo + hi)))


def outlet_pressure_step(history: list, target: float, p01: float, exit: bool) -> float:
    """The next outlet pressure from ``history`` [(p2 at the outlet, measured Mach, inlet static p1[,
    iterations, strict]), ...] (``strict``: the run met the design's full criterion, not the loose one).

    Inlet Mach: the first step keeps the measured ``(p2 - p1) / (p01 - p1)`` and puts p1 at the
    asked Mach number; later steps are a secant on (p2, Mach) across two runs of the same kind.
    Exit Mach: the outlet pressure is scaled by the ratio of the asked isentropic exit pressure to
    the measured one (nearly a boundary value itself), a secant once two steps are known.  Raises
    EvaluationError for a choked passage."""
    if len(history) >= 2 and len(history[-1]) > 4 and history[-1][4] != history[-2][4]:
        # across the last loose run and the first strict one a secant measures the loose run's
        # unsettled mass flow: on the shipped case's optimisation -0.4 to +800 per p01 against the
        # settled runs' -2.2 to -3.5, each such step overshooting into one or two more strict runs
        history = history[-1:]
    p2, m, p1 = history[-1][:3]
    if len(history) >= 2:
        q2, n = history[-2][:2]
        dp = (p2 - q2) / p01
        if not exit and abs(dp) > 0.005 and abs(m - n) < 0.002 and m < target and p2 < q2:
            raise EvaluationError(
                f"choked: the inlet Mach number stays at {m:.3f} as the outlet pressure falls "
                f"({q2 / p01:.4f} -> {p2 / p01:.4f} p01): the passage cannot take the Mach {target:g} asked for")
        # a secant across a step of less than 0.05 % of p01 measures the runs' drift, not the slope
        slope = (m - n) / (p2 - q2) if abs(dp) >= 5e-4 else 0.0
        if slope < 0.0:                  # Mach falls as the outlet pressure rises: the secant's sign
            step = (target - m) / slope
            return p2 + max(min(step, 0.1 * p01), -0.1 * p01)
    if exit:
        return p2 * (p01 / float(isentropic_ratio(target))) / (p01 / float(isentropic_ratio(m)))
    fraction = (p2 - p1) / (p01 - p1)
    p1_new = p01 / float(isentropic_ratio(target))
    return p1_new + fraction * (p01 - p1_new)


# -- the results on the planes ----------------------------------------------------------------
def mixed_out_compressible(m: float, fx: float, fy: float, h: float, s: float) -> dict:
    """The uniform state of a constant-area mixing of a flow with mass flux ``m``, momentum fluxes
    ``fx`` (pressure force included), ``fy`` and total-enthalpy flux ``h`` through a pitch ``s`` (per
    unit span): ``rho u s = m``, ``m u + p s = F_x``, ``m v = F_y``, ``cp T + (u^2 + v^2)/2 = H/m``
    with ``p = rho R T``: a quadratic in u whose subsonic root is taken."""
    v = fy / m
    h0 = h / m
    k = CP / R_GAS
    a, b, c = 0.5 - k, k * fx / m, 0.5 * v * v - h0
    disc = b * b - 4 * a * c
    if disc < 0:
        raise EvaluationError("the mixed-out state does not exist (the plane's fluxes admit no uniform flow)")
    roots = sorted((-b + sg * math.sqrt(disc)) / (2 * a) for sg in (1.0, -1.0))
    u = roots[0] if roots[0] > 0 else roots[1]      # the subsonic one (the other is supersonic)
    p = (fx - m * u) / s
    t = (h0 - 0.5 * (u * u + v * v)) / CP
    mach = math.hypot(u, v) / math.sqrt(GAMMA * R_GAS * t)
    return {"u": u, "v": v, "p": p, "T": t, "mach": mach, "p0": p * float(isentropic_ratio(mach)),
            "T0": h0 / CP, "angle_deg": math.degrees(math.atan2(v, u)), "mass_flow": m, "pitch": s}


def cell_state(final: Path) -> dict:
    u, p, t = internal_field(final / "U"), internal_field(final / "p"), internal_field(final / "T")
    mach = np.linalg.norm(u[:, :2], axis=1) / np.sqrt(GAMMA * R_GAS * t)
    return {"U": u, "p": p, "T": t, "mach": mach, "p0": p * isentropic_ratio(mach)}


def choked(poly, mach: np.ndarray) -> bool:
    """Whether the supersonic cells cut the passage: no path of subsonic cells (face neighbours, the
    periodic pairs joined) from the outlet to the inlet, so no change of the outlet pressure reaches
    the inlet.  ``mach`` per cell."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    subsonic = np.asarray(mach) < 1.0
    a, b = poly.owner[:len(poly.neighbour)], poly.neighbour
    lower, upper = (q for q in poly.patches if q.type == "cyclic")
    a, b = np.concatenate([a, lower.cells]), np.concatenate([b, upper.cells])   # face i pairs face i
    both = subsonic[a] & subsonic[b]
    graph = coo_matrix((np.ones(int(both.sum())), (a[both], b[both])), shape=(poly.n_cells, poly.n_cells))
    _, label = connected_components(graph, directed=False)
    inlet, outlet = poly.patch("inlet").cells, poly.patch("outlet").cells
    return not set(label[inlet[subsonic[inlet]]]) & set(label[outlet[subsonic[outlet]]])


def plane_results(work: Path, mesh, poly, inlet_plane: float, outlet_plane: float) -> tuple[dict, list]:
    """The mixed-out and mass-averaged results on the two measurement planes, and the warnings of a
    plane moved inside the domain."""
    final = latest_time(work)
    x1, x2, cax, warnings = place_planes(mesh.points, mesh.group("blade").nodes, mesh.group("inlet").nodes,
                                         mesh.group("outlet").nodes, inlet_plane, outlet_plane)
    centres = np.concatenate([mesh.points[b].mean(axis=1) for b in cell_blocks(mesh)])
    s = cell_state(final)
    lower, upper = (q.name for q in poly.patches if q.type == "cyclic")
    phi = internal_field(final / "phi")         # mass fluxes, kg/s
    phi_lower = patch_values(final / "phi", lower, poly.patch(lower).n_faces)
    phi_upper = patch_values(final / "phi", upper, poly.patch(upper).n_faces)
    zero = np.zeros_like(s["U"])
    out = []
    bands = []
    for x in (x1, x2):
        args = (poly, centres, phi, phi_lower, phi_upper)
        band = plane_band(poly, centres, x, BAND * cax)
        bands.append(band / cax)
        flow = face_plane(*args, s["U"], s["p"], x, lower, upper, band=band)
        # face_plane's "total pressure" flux sum phi (q_f + |U_f|^2 / 2) of another cell quantity q:
        # q = cp T gives the total-enthalpy flux, q = p0 with U = 0 the mass-weighted total pressure
        enthalpy = face_plane(*args, s["U"], CP * s["T"], x, lower, upper, band=band).total_pressure_flux
        p0_flux = face_plane(*args, zero, s["p0"], x, lower, upper, band=band).total_pressure_flux
        mixed = mixed_out_compressible(flow.mass_flow, float(flow.momentum[0]), float(flow.momentum[1]),
                                       enthalpy, float(flow.area[0]))
        out.append((flow, mixed, p0_flux / flow.mass_flow))
    (a, m1, p0w1), (b, m2, p0w2) = out
    x_le = float(mesh.points[mesh.group("blade").nodes, 0].min())
    result = {
        "outlet_angle_deg": m2["angle_deg"], "outlet_angle_mass_averaged_deg": b.mass_averaged()["angle_deg"],
        "loss_coefficient": (m1["p0"] - m2["p0"]) / (m1["p0"] - m1["p"]),
        "loss_coefficient_mass_averaged": (p0w1 - p0w2) / (m1["p0"] - m1["p"]),
        "pressure_rise_coefficient": (m2["p"] - m1["p"]) / (m1["p0"] - m1["p"]),
        "mach_inlet": m1["mach"], "mach_exit": m2["mach"], "pressure_ratio": m2["p"] / m1["p"],
        "exit_isentropic_mach": float(isentropic_mach(m1["p0"], m2["p"])),
        "inlet_plane_angle_deg": m1["angle_deg"],
        "inlet_state": {k: m1[k] for k in ("p", "p0", "T", "T0", "mach")},
        "exit_state": {k: m2[k] for k in ("p", "p0", "T", "T0", "mach")},
        "mach_max": float(s["mach"].max()),
        "planes": {"inlet_x": x1, "outlet_x": x2, "axial_chord": cax,
                   "inlet_plane": (x_le - x1) / cax, "outlet_plane": (x2 - x_le) / cax - 1.0,
                   "inlet_band": bands[0], "outlet_band": bands[1], "mass_flow_ratio": b.mass_flow / a.mass_flow},
    }
    return result, warnings


def blade_isentropic_mach(work: Path, poly, p01: float) -> np.ndarray:
    """The isentropic Mach number on the blade's faces (the wall's pressure: its cell's, zeroGradient)."""
    p = internal_field(latest_time(work) / "p")
    return isentropic_mach(p01, p[poly.patch("blade").cells])
