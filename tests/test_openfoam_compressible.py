"""The compressible path of the openfoam evaluator: the gas, the mixed-out average with energy, the
outer iteration on the outlet pressure (pure Python, always run), then rhoSimpleFoam on the coarse
passage of tests/test_openfoam.py (skipped when OpenFOAM is missing)."""
from __future__ import annotations

import math
import shutil
import subprocess
import sys

import numpy as np
import pytest

from warp_opt.errors import InputError
from warp_opt.evaluate import EvaluationError
from warp_opt.evaluate.openfoam import OpenFOAMEvaluator
from warp_opt.evaluate.openfoam import compressible as cf
from warp_opt.evaluate.openfoam.dictionaries import Physics

needs_rho = pytest.mark.skipif(shutil.which("rhoSimpleFoam") is None, reason="OpenFOAM's rhoSimpleFoam missing")


def _stopped_at(criterion, values, residual):
    """The iteration at which a monitor with ``criterion`` stops a run logging ``values`` (loss,
    outlet angle per iteration) and ``residual(i)``; None if it never does."""
    from test_openfoam import _log

    from warp_opt.evaluate.openfoam.run import Monitor

    m = Monitor(criterion, ("Ux", "Uy", "p"))
    for line in _log(values, residual):
        m.feed(line)
        if m.converged:
            return m.history.last
    return None


def _gas(**kw) -> cf.Gas:
    return cf.gas(Physics(38.0, kw.pop("reynolds", 1.45e5)), kw.pop("mach", 0.6), kw.pop("exit_mach", None),
                  288.15)


def test_the_inlet_state_has_the_asked_mach_and_reynolds_numbers():
    for mach, re_ in ((0.1, 5e5), (0.6, 1.45e5), (0.85, 1e6)):
        g = _gas(mach=mach, reynolds=re_)
        a1 = math.sqrt(cf.GAMMA * cf.R_GAS * g.t1)
        assert g.speed / a1 == pytest.approx(mach, rel=1e-12)
        assert g.rho1 * g.speed * g.chord / cf.sutherland(g.t1) == pytest.approx(re_, rel=1e-12)
        assert g.p1 == pytest.approx(g.rho1 * cf.R_GAS * g.t1)
        assert g.p01 / g.p1 == pytest.approx((1 + 0.2 * mach ** 2) ** 3.5)
    assert cf.sutherland(273.15) == pytest.approx(1.716e-5, rel=2e-3)     # air at 0 C


def test_an_exit_reynolds_number_is_the_exit_isentropic_one():
    """``exit_reynolds`` (with ``exit_mach``): rho2is W2is c / mu(T2is) of the isentropic expansion
    from the inflow's total state to the asked exit Mach number, on the geometry's chord."""
    from types import SimpleNamespace

    for exit_mach, re2, t0, chord in ((0.70, 7.0e4, 300.0, 0.05229), (0.90, 7.0e4, 300.0, 1.0), (0.5, 3e5, 288.15, 0.2)):
        ev = OpenFOAMEvaluator(inlet_angle=37.3, exit_mach=exit_mach, exit_reynolds=re2, total_temperature=t0)
        g = ev.physics(None, SimpleNamespace(chord=chord))
        t2 = t0 / (1.0 + 0.2 * exit_mach ** 2)
        p2 = g.p01 / (1.0 + 0.2 * exit_mach ** 2) ** 3.5
        w2 = exit_mach * math.sqrt(cf.GAMMA * cf.R_GAS * t2)
        assert p2 / (cf.R_GAS * t2) * w2 * chord / cf.sutherland(t2) == pytest.approx(re2, rel=1e-9)
        assert g.exit_isentropic_reynolds == pytest.approx(re2, rel=1e-9)
    # an inlet-Mach case has none; the default inlet Reynolds number stays 5e5
    assert _gas(mach=0.6).exit_isentropic_reynolds is None
    assert OpenFOAMEvaluator(inlet_angle=37.3, exit_mach=0.7).reynolds == 5.0e5


def test_exit_reynolds_needs_exit_mach_and_excludes_reynolds():
    with pytest.raises(InputError, match="exit_reynolds: .* needs exit_mach"):
        OpenFOAMEvaluator(inlet_angle=37.3, mach=0.6, exit_reynolds=7e4)
    with pytest.raises(InputError, match="one of reynolds .* and exit_reynolds"):
        OpenFOAMEvaluator(inlet_angle=37.3, exit_mach=0.7, exit_reynolds=7e4, reynolds=1e5)
    # the points of a multi-point case are evaluators of the same options
    ev = OpenFOAMEvaluator(inlet_angle=37.3, exit_mach=0.7, exit_reynolds=7e4, operating_points=[0.0, 5.0],
                           objectives=["loss@design", "loss@off_design"])
    assert [e.exit_reynolds for e in ev.points.evaluators] == [7e4, 7e4]


def test_the_turbulence_inflow_is_the_incompressible_one_in_si():
    g = _gas(mach=0.6)
    fields = cf.initial_fields_compressible(g, ("periodic_lower", "periodic_upper"))
    w = g.speed
    k = float(fields["k"].split("internalField   uniform ")[1].split(";")[0])
    omega = float(fields["omega"].split("internalField   uniform ")[1].split(";")[0])
    assert k == pytest.approx(1.5 * (0.02 * w) ** 2, rel=1e-9)
    assert omega == pytest.approx(math.sqrt(k) / (0.09 ** 0.25 * 0.02 * g.chord), rel=1e-9)
    sa = cf.gas(Physics(38.0, 1.45e5, "SpalartAllmaras"), 0.6, None, 288.15)
    nt = cf.initial_fields_compressible(sa, ("a", "b"))["nuTilda"]
    assert float(nt.split("internalField   uniform ")[1].split(";")[0]) == pytest.approx(3 * sa.nu, rel=1e-9)
    assert set(fields) == {"U", "p", "T", "k", "omega", "nut", "alphat"}
    lm = cf.gas(Physics(38.0, 1.45e5, "kOmegaSSTLM"), 0.6, None, 288.15)
    lm_fields = cf.initial_fields_compressible(lm, ("a", "b"))
    assert set(lm.fields) == set(lm_fields) and {"ReThetat", "gammaInt"} <= set(lm_fields)
    assert {"ReThetat", "gammaInt"} <= set(lm.solved) and "div(phi,ReThetat)" in cf.fv_schemes("kOmegaSSTLM")


def _uniform(mach, angle, p=1.0e5, t0=288.15, s=0.8):
    t = t0 / (1 + 0.2 * mach ** 2)
    w = mach * math.sqrt(cf.GAMMA * cf.R_GAS * t)
    u, v = w * math.cos(math.radians(angle)), w * math.sin(math.radians(angle))
    rho = p / (cf.R_GAS * t)
    return u, v, p, t, rho, s


def test_the_mixed_out_state_of_a_uniform_flow_is_itself():
    for mach in (0.1, 0.6, 0.9):
        u, v, p, t, rho, s = _uniform(mach, 40.0)
        m = rho * u * s
        mo = cf.mixed_out_compressible(m, m * u + p * s, m * v, m * (cf.CP * t + 0.5 * (u * u + v * v)), s)
        assert mo["u"] == pytest.approx(u, rel=1e-10) and mo["v"] == pytest.approx(v, rel=1e-10)
        assert mo["p"] == pytest.approx(p, rel=1e-10) and mo["T"] == pytest.approx(t, rel=1e-10)
        assert mo["mach"] == pytest.approx(mach, rel=1e-10)


def test_mixing_a_wake_conserves_mass_momentum_and_energy_and_loses_total_pressure():
    y = np.linspace(0.0, 0.8, 401)
    u0, v0, p, t0, rho0, s = _uniform(0.5, 20.0)
    deficit = 1 - 0.4 * np.exp(-((y - 0.4) / 0.05) ** 2)
    u, v = u0 * deficit, v0 * deficit
    h0 = cf.CP * 288.15                           # adiabatic: uniform total enthalpy
    t = (h0 - 0.5 * (u * u + v * v)) / cf.CP
    rho = p / (cf.R_GAS * t)
    trap = lambda f: float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(y)))  # noqa: E731
    m, fx, fy = trap(rho * u), trap(rho * u * u + p), trap(rho * u * v)
    mo = cf.mixed_out_compressible(m, fx, fy, m * h0, s)
    rho_m = mo["p"] / (cf.R_GAS * mo["T"])
    assert rho_m * mo["u"] * s == pytest.approx(m, rel=1e-10)
    assert rho_m * mo["u"] ** 2 * s + mo["p"] * s == pytest.approx(fx, rel=1e-10)
    assert mo["T0"] == pytest.approx(288.15, rel=1e-12)
    mach = np.hypot(u, v) / np.sqrt(cf.GAMMA * cf.R_GAS * t)
    p0_mass = trap(rho * u * p * cf.isentropic_ratio(mach)) / m
    assert mo["p"] > p                          # mixing raises the static pressure
    assert mo["p0"] < p0_mass < p * cf.isentropic_ratio(0.5)   # and loses total pressure


def test_the_isentropic_mach_number_inverts_the_isentropic_pressure_ratio():
    m = np.array([0.0, 0.3, 0.8, 1.0, 1.4])
    assert cf.isentropic_mach(cf.isentropic_ratio(m), 1.0) == pytest.approx(m, abs=1e-12)


def test_the_first_outlet_pressure_conserves_mass_through_the_one_dimensional_passage():
    g = _gas(mach=0.6)
    p2 = cf.first_outlet_pressure(g, 10.0)
    m2 = float(cf.isentropic_mach(g.p01, p2))
    assert cf.mass_flux_function(m2) * math.cos(math.radians(10.0)) == pytest.approx(
        cf.mass_flux_function(0.6) * math.cos(math.radians(38.0)), rel=1e-9)
    assert g.p1 < p2 < g.p01                      # a decelerating cascade
    assert cf.first_outlet_pressure(g, None) == g.p1
    e = _gas(mach=None, exit_mach=0.5)
    assert cf.isentropic_mach(e.p01, cf.first_outlet_pressure(e, None)) == pytest.approx(0.5)


def test_the_outlet_pressure_step_puts_the_inlet_at_the_asked_mach_number():
    """With the pressure-rise fraction constant (the model the first step assumes) one step lands on it."""
    p01, fraction = 1.0e5, 0.3

    def inlet_mach(p2):         # the inverse of p2 = p1 + fraction (p01 - p1)
        p1 = (p2 - fraction * p01) / (1 - fraction)
        return float(cf.isentropic_mach(p01, p1))

    p2 = 0.9e5
    m = inlet_mach(p2)
    p1 = p01 / cf.isentropic_ratio(m)
    nxt = cf.outlet_pressure_step([(p2, m, p1)], 0.6, p01, exit=False)
    assert inlet_mach(nxt) == pytest.approx(0.6, abs=1e-9)
    # a secant on two points
    m2 = inlet_mach(0.85e5)
    third = cf.outlet_pressure_step([(p2, m, p1), (0.85e5, m2, p01 / cf.isentropic_ratio(m2))], 0.6, p01, False)
    assert abs(inlet_mach(third) - 0.6) < abs(m2 - 0.6)


def test_the_first_strict_run_steps_on_the_model_not_on_a_secant_from_the_loose_run():
    """A loose run's reading (its mass flow still settling) and the strict run's after it span a
    secant of any sign and size: the step from the strict run is the model's, as from a first run;
    two strict runs take their secant."""
    p01, target = 1.0e5, 0.6
    loose = (0.900e5, 0.6020, p01 / cf.isentropic_ratio(0.6020), 300, False)
    strict = (0.901e5, 0.6017, p01 / cf.isentropic_ratio(0.6017), 200, True)
    model = cf.outlet_pressure_step([strict[:3]], target, p01, exit=False)
    assert cf.outlet_pressure_step([loose, strict], target, p01, exit=False) == model
    # the same readings without the run kinds: the secant's tiny slope throws p2 far (the overshoot)
    secant = cf.outlet_pressure_step([loose[:3], strict[:3]], target, p01, exit=False)
    assert abs(secant - strict[0]) > 5 * abs(model - strict[0])
    again = (strict[0] + 120.0, 0.5990, p01 / cf.isentropic_ratio(0.5990), 150, True)
    slope = (again[1] - strict[1]) / (again[0] - strict[0])
    assert cf.outlet_pressure_step([loose, strict, again], target, p01, exit=False) == pytest.approx(
        again[0] + (target - again[1]) / slope)


def test_an_inlet_mach_number_that_does_not_follow_the_outlet_pressure_is_choked():
    with pytest.raises(EvaluationError, match="choked"):
        cf.outlet_pressure_step([(0.80e5, 0.55, 0.7e5), (0.75e5, 0.5505, 0.7e5)], 0.6, 1.0e5, exit=False)


def test_the_outlet_pressure_is_rewritten_in_a_field_file(tmp_path):
    g = _gas()
    path = tmp_path / "p"
    path.write_text(cf.initial_fields_compressible(g, ("a", "b"), p2=1234.5)["p"])
    assert cf.outlet_pressure(path) == 1234.5
    cf.set_outlet_pressure(path, 987.25)
    assert cf.outlet_pressure(path) == 987.25
    assert "totalPressure" in path.read_text()              # the inlet untouched


def test_the_density_is_relaxed_to_0_02_cold_and_warm():
    """0.05, OpenFOAM's tutorials' density relaxation, lets the SIMPLE iteration grow on the LRN-like
    case's mesh refined once (docs/compressible.md, "Grid convergence"); the written fvSolution says 0.02."""
    import re

    for warm in (False, True):
        text = cf.fv_solution(warm=warm)
        fields = re.search(r"fields\s*\{(.*?)\}", text, re.S).group(1)
        assert float(re.search(r"\brho\s+([0-9.eE+-]+);", fields).group(1)) == 0.02
    assert "rho             0.02;" in cf.numerics()["fvSolution"]          # in the warm-start signature


def test_the_density_relaxation_is_a_case_key_in_the_written_case_and_the_signature(tmp_path):
    """Finer meshes may need a smaller factor; a steady answer does not depend on it, but a warm start
    from fields of other numerics is not the same run."""
    ev = OpenFOAMEvaluator(inlet_angle=38.0, mach=0.6, density_relaxation=0.01)
    g = ev.physics(None, type("G", (), {"chord": 1.0})())
    assert g.density_relaxation == 0.01
    cf.write_case(tmp_path, g, 100, ("periodic_lower", "periodic_upper"))
    assert "rho             0.01;" in (tmp_path / "system" / "fvSolution").read_text()
    assert ev.numerics() != OpenFOAMEvaluator(inlet_angle=38.0, mach=0.6).numerics()
    for bad in (0.0, 1.5, -0.1):
        with pytest.raises(InputError, match="density_relaxation"):
            OpenFOAMEvaluator(inlet_angle=38.0, mach=0.6, density_relaxation=bad)


def test_a_compressible_design_converges_tighter_unless_the_case_says_otherwise():
    """The slow mass-flow mode of rhoSimpleFoam stops runs early at 3e-4 (docs/compressible.md)."""
    assert OpenFOAMEvaluator(inlet_angle=38.0).criterion.residual == 3.0e-4
    for key in ("mach", "exit_mach"):
        assert OpenFOAMEvaluator(inlet_angle=38.0, **{key: 0.6}).criterion.residual == cf.RESIDUAL_TOLERANCE == 1.0e-4
    assert OpenFOAMEvaluator(inlet_angle=38.0, mach=0.6, residual_tolerance=3e-4).criterion.residual == 3.0e-4
    # the multi-point evaluators inherit it
    ev = OpenFOAMEvaluator(inlet_angle=38.0, mach=0.6, operating_points=[0.0, 5.0], objectives=["loss@mean"])
    assert {e.criterion.residual for e in ev.points.evaluators} == {1.0e-4}
    assert cf.ANSWER_MACH_TOLERANCE == 0.0005


@pytest.mark.parametrize("options, words", [
    ({"mach": 0.0}, "mach"), ({"mach": -0.3}, "mach"), ({"mach": 1.2}, "mach"), ({"exit_mach": 1.5}, "exit_mach"),
    ({"mach": 0.5, "exit_mach": 0.4}, "not both"), ({"objectives": ["isentropic_mach_max"]}, "compressible only"),
    ({"max_isentropic_mach": 1.0}, "compressible only"), ({"mach": 0.5, "turbulence": "kOmegaSSTX"}, "turbulence"),
])
def test_bad_compressible_options_are_input_errors(options, words):
    with pytest.raises(InputError, match=words):
        OpenFOAMEvaluator(inlet_angle=38.0, **options).physics(None, type("G", (), {"chord": 1.0})())


def test_a_mach_number_out_of_range_on_the_command_line_is_one_line_and_exit_2(tmp_path):
    mesh = tmp_path / "none.msh"
    mesh.write_text("")
    for value in ("0", "1.2", "-1"):
        out = subprocess.run([sys.executable, "-m", "warp_opt.cli", "evaluate", str(mesh), "--evaluator", "openfoam",
                              "--inlet-angle", "38", f"--mach={value}"], capture_output=True, text=True)
        assert out.returncode == 2
        assert len(out.stderr.strip().splitlines()) == 1 and "mach" in out.stderr


def test_the_compressible_options_change_the_warm_start_signature(monkeypatch):
    from warp_opt.evaluate.openfoam.evaluator import topology_signature

    class FakeMesh:
        simplices = np.zeros((1, 3), dtype=np.int64)
        groups = {}

    a = OpenFOAMEvaluator(inlet_angle=38.0, mach=0.6).physics(None, type("G", (), {"chord": 1.0})())
    b = OpenFOAMEvaluator(inlet_angle=38.0, mach=0.61).physics(None, type("G", (), {"chord": 1.0})())
    assert topology_signature(FakeMesh, a) != topology_signature(FakeMesh, b)


def test_a_slow_drift_is_not_taken_for_a_settled_loss():
    """rhoSimpleFoam's slowest mode at Mach 0.6: the loss and the residuals decay together over ~100
    iterations, the loss still 2.5 % from its end when the residuals pass 3e-4 (as measured on the
    test passage).  The spread over a short window is small long before the loss is there; the
    projection waits."""
    from test_openfoam import _log

    from warp_opt.evaluate.openfoam.run import Convergence, Monitor

    tau, final = 100.0, 0.0575
    values = [(final * (1 + 0.25 * math.exp(-i / tau)), 17.4) for i in range(1500)]
    residual = lambda i: 3e-3 * math.exp(-i / tau)  # noqa: E731

    plain = _stopped_at(Convergence(residual=3e-4), values, residual)
    projected = _stopped_at(Convergence(residual=3e-4, drift_window=cf.DRIFT_WINDOW), values, residual)
    assert plain is not None and projected is not None
    assert abs(plain.loss / final - 1) > 0.01                 # the window's spread alone: 1-2 % off
    assert abs(projected.loss / final - 1) <= 0.006           # within the tolerance (0.5 %) and a bit
    assert projected.number < 1000                            # not the iteration limit
    # a residual that no longer falls: the projection assumes a long convergence time, not none
    flat = Monitor(Convergence(residual=3e-4, drift_window=40), ("Ux", "Uy", "p"))
    for line in _log([(0.05 + 1e-5 * i, 17.4) for i in range(60)], lambda i: 1e-4):
        flat.feed(line)
    assert flat.projected()["tau"] == pytest.approx(400.0) and not flat.converged
    assert "projected remaining change" in flat.why_not()


def test_the_base_designs_convergence_time_floors_the_projection():
    """A warm design's residuals fall fast (the start is near) while the loss still follows the slow
    mode: the residuals' own time understates it; the base design's measured time does not."""
    from test_openfoam import _log

    from warp_opt.evaluate.openfoam.compressible_run import convergence_time
    from warp_opt.evaluate.openfoam.run import Convergence, Monitor

    final = 0.0638
    values = [(final * (1 - 0.04 * math.exp(-i / 200.0)), 16.6) for i in range(2000)]
    residual = lambda i: 1e-2 * math.exp(-i / 40.0) + 1e-5 * math.exp(-i / 200.0)  # noqa: E731

    plain = _stopped_at(Convergence(residual=3e-4, drift_window=40), values, residual)
    floored = _stopped_at(Convergence(residual=3e-4, drift_window=40, drift_tau_min=200.0), values, residual)
    assert abs(plain.loss / final - 1) > 0.006
    assert abs(floored.loss / final - 1) <= 0.006 and floored.number < 1500
    # the time measured on a run's last iterations: a clean exponential decay gives its time back
    m = Monitor(Convergence(residual=1e-12), ("Ux", "Uy", "p"))
    for line in _log([(0.05, 17.0)] * 400, lambda i: 1e-3 * math.exp(-i / 150.0)):
        m.feed(line)
    assert convergence_time(m.history) == pytest.approx(150.0, rel=1e-3)
    assert "drift_tau_min" not in Convergence(drift_tau_min=5.0).as_dict()      # not in the signature


def _field(name, kind, values, dims):
    body = "\n".join(f"({a:.17g} {b:.17g} {c:.17g})" for a, b, c in values) if kind == "vector" else \
        "\n".join(f"{v:.17g}" for v in values)
    cls = "volVectorField" if kind == "vector" else "volScalarField"
    return (f"FoamFile\n{{\n    version 2.0;\n    format ascii;\n    class {cls};\n    object {name};\n}}\n"
            f"dimensions {dims};\ninternalField   nonuniform List<{kind}> \n{len(values)}\n(\n{body}\n)\n;\n"
            "boundaryField\n{\n    outlet\n    {\n        type fixedValue;\n        value uniform 1;\n    }\n}\n")


def test_an_outlet_pressure_step_moves_the_fields_to_the_new_inlet_state(tmp_path):
    """A uniform isentropic flow at Mach 0.58 rescaled to the inlet state of Mach 0.60: every cell keeps
    its pressure coefficient and total temperature, and the uniform cells are at the new Mach number."""
    g = _gas(mach=0.6)
    p01, t0 = g.p01, g.total_temperature

    def state(mach):
        p = p01 / cf.isentropic_ratio(mach)
        t = t0 / (1 + 0.2 * mach ** 2)
        return p, t, mach * math.sqrt(cf.GAMMA * cf.R_GAS * t)

    p_a, t_a, w_a = state(0.58)
    p_cell = np.array([p_a, p_a, 0.5 * (p_a + p01)])          # two free-stream cells, one near stagnation
    t_cell = np.array([t_a, t_a, t0 - 0.2 * (t0 - t_a)])
    w_cell = np.array([w_a, w_a, 0.3 * w_a])
    u = np.stack([w_cell * 0.8, w_cell * 0.6, 0 * w_cell], axis=1)
    (tmp_path / "p").write_text(_field("p", "scalar", p_cell, "[1 -1 -2 0 0 0 0]"))
    (tmp_path / "T").write_text(_field("T", "scalar", t_cell, "[0 0 0 1 0 0 0]"))
    (tmp_path / "U").write_text(_field("U", "vector", u, "[0 1 -1 0 0 0 0]"))
    (tmp_path / "rho").write_text(_field("rho", "scalar", p_cell / (cf.R_GAS * t_cell), "[1 -3 0 0 0 0 0]"))
    (tmp_path / "phi").write_text("flux")
    p_b, t_b, w_b = state(0.60)
    cf.rescale_to_outlet_pressure(tmp_path, g, p_a, p_b, p01)
    from warp_opt.evaluate.openfoam.fields import internal_field  # the files keep 10 digits
    p, t, u2, rho = (internal_field(tmp_path / f) for f in ("p", "T", "U", "rho"))
    assert (p - p_b) / (p01 - p_b) == pytest.approx((p_cell - p_a) / (p01 - p_a), abs=1e-7)
    assert p[:2] == pytest.approx(p_b, rel=1e-7) and t[:2] == pytest.approx(t_b, rel=1e-7)
    assert np.linalg.norm(u2[:2], axis=1) == pytest.approx(w_b, rel=1e-7)
    assert u2[0, 1] / u2[0, 0] == pytest.approx(0.75)                  # the direction kept
    t_total = t + np.sum(u2 ** 2, axis=1) / (2 * cf.CP)
    assert t_total == pytest.approx(t_cell + w_cell ** 2 / (2 * cf.CP), rel=1e-7)
    assert rho == pytest.approx(p / (cf.R_GAS * t), rel=1e-7)
    assert not (tmp_path / "phi").exists()


# -- rhoSimpleFoam on the coarse passage of tests/test_openfoam.py -------------------------------------
@pytest.fixture(scope="module")
def passages(tmp_path_factory):
    from test_openfoam import _built

    tmp = tmp_path_factory.mktemp("compressible_cases")
    built, _ = _built(tmp, "")
    design, design_mesh = _built(tmp, "inlet_metal_angle = 42.0\noutlet_metal_angle = 3.0\nmax_thickness = 0.12")
    return {"base": (built.mesh, built.base), "design": (design_mesh, design.new)}


@needs_rho
def test_at_mach_0_1_the_compressible_path_is_the_incompressible_one(passages, tmp_path):
    mesh, geometry = passages["base"]
    inc = OpenFOAMEvaluator(inlet_angle=38.0).evaluate(mesh, geometry, {}).info
    ev = OpenFOAMEvaluator(inlet_angle=38.0, mach=0.1, objectives=["loss", "isentropic_mach_max"])
    evaluation = ev.evaluate(mesh, geometry, {"out_dir": str(tmp_path)})
    comp = evaluation.info
    assert comp["solver"] == "rhoSimpleFoam kOmegaSST" and comp["converged"]
    assert comp["mach_inlet"] == pytest.approx(0.1, abs=0.01)
    assert comp["loss_coefficient"] == pytest.approx(inc["loss_coefficient"], rel=0.02)
    assert comp["outlet_angle_deg"] == pytest.approx(inc["outlet_angle_deg"], abs=0.2)
    # the isentropic Mach number at low speed: M_is^2 / M1^2 = 1 - Cp (Bernoulli) to a few per cent
    m = np.asarray(comp["isentropic_mach"]["mach"])
    assert comp["isentropic_mach_max"] == pytest.approx(m.max())
    assert (m.max() / comp["mach_inlet"]) ** 2 == pytest.approx(1 - inc["cp_min"], rel=0.05)
    assert set(comp["isentropic_mach"]["side"]) == {"suction", "pressure"}
    assert comp["pressure_ratio"] > 1.0 and comp["mach_exit"] < comp["mach_inlet"]    # a compressor cascade
    assert evaluation.objectives["isentropic_mach_max"] == comp["isentropic_mach_max"]
    assert (tmp_path / "isentropic_mach.png").stat().st_size > 0


@needs_rho
@pytest.mark.slow
def test_at_mach_0_6_a_warm_design_reaches_its_cold_answer_at_the_asked_mach(passages, tmp_path):
    """The same converged state from both starts: the loss moves by about 3 % per 0.005 of inlet Mach
    number here, so both must end at the asked Mach number, not anywhere within the tolerance."""
    mesh, geometry = passages["base"]
    ev = OpenFOAMEvaluator(inlet_angle=38.0, mach=0.6)
    prepared = ev.prepare(tmp_path, mesh, geometry)
    base = prepared["base"]
    assert base["mach_inlet"] == pytest.approx(0.6, abs=0.01)
    assert {"T", "p", "U", "phi"} <= {f.name for f in (tmp_path / "openfoam_base" / "fields").iterdir()}
    m, g = passages["design"]
    warm = ev.evaluate(m, g, {"prepared": prepared}).info
    cold = OpenFOAMEvaluator(inlet_angle=38.0, mach=0.6, warm_start=False).evaluate(m, g, {}).info
    assert warm["warm_start"] and not cold["warm_start"]
    for r in (warm, cold):
        assert r["mach_inlet"] == pytest.approx(0.6, abs=cf.ANSWER_MACH_TOLERANCE)
    # 0.55 % of loss per 0.001 of Mach number: the two answers' tolerances alone allow 0.55 %
    assert warm["loss_coefficient"] == pytest.approx(cold["loss_coefficient"], rel=0.01)
    assert warm["outlet_angle_deg"] == pytest.approx(cold["outlet_angle_deg"], abs=0.05)
    assert warm["iterations"] < cold["iterations"]


def test_a_solver_killed_by_a_floating_point_exception_is_said_to_have_diverged(tmp_path, monkeypatch):
    """rhoSimpleFoam's SIGFPE stack trace is longer than the lines the monitor keeps: the signal decides."""
    from warp_opt.evaluate.openfoam.run import Convergence, run_solver

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    tool = bin_dir / "fakeFoam"
    tool.write_text("#!/bin/sh\necho 'Time = 1'\nfor i in $(seq 60); do echo \"#$i  Foam::stack frame\"; done\n"
                    "kill -FPE $$\n")
    tool.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}:{__import__('os').environ['PATH']}")
    (tmp_path / "case").mkdir()
    run = run_solver(tmp_path / "case", Convergence(), ("p",), 10, 30.0, application="fakeFoam")
    assert not run.converged and "floating point exception" in run.reason, run.reason


def test_a_passage_is_choked_when_the_supersonic_cells_cut_it(passages):
    from warp_opt.evaluate.openfoam.polymesh import cell_blocks, passage_polymesh

    mesh, _ = passages["base"]
    poly = passage_polymesh(mesh)
    centres = np.concatenate([mesh.points[b].mean(axis=1) for b in cell_blocks(mesh)])
    x, blade = centres[:, 0], mesh.points[mesh.group("blade").nodes]
    assert not cf.choked(poly, np.full(poly.n_cells, 0.6))
    assert cf.choked(poly, np.full(poly.n_cells, 1.2))                   # a supersonic outflow
    # a supersonic pocket on the suction side, short of the next blade: the subsonic flow goes round it
    near = np.min(np.linalg.norm(centres[:, None, :] - blade[None, ::5], axis=2), axis=1) < 0.05
    assert not cf.choked(poly, np.where(near & (x > 0.2) & (x < 0.5), 1.3, 0.6))
    # a band across the whole passage downstream of the blade: nothing downstream reaches the inlet
    assert cf.choked(poly, np.where((x > 1.3) & (x < 1.4), 1.05, 0.6))
    # and one ahead of the blade
    assert cf.choked(poly, np.where((x > -0.5) & (x < -0.4), 1.05, 0.6))


def test_a_failed_runs_reason_names_a_choked_or_supersonic_passage(passages, tmp_path):
    from warp_opt.evaluate.openfoam.compressible_run import failure_reason
    from warp_opt.evaluate.openfoam.polymesh import cell_blocks, passage_polymesh

    mesh, _ = passages["base"]
    poly = passage_polymesh(mesh)
    x = np.concatenate([mesh.points[b].mean(axis=1) for b in cell_blocks(mesh)])[:, 0]
    g = _gas(exit_mach=0.95, mach=None)
    reason = "not converged after 1500 iterations"
    assert failure_reason(tmp_path, poly, g, reason) == reason                  # nothing written

    def written(mach):
        final = tmp_path / "1500"
        final.mkdir(exist_ok=True)
        t = np.full(poly.n_cells, 280.0)
        u = mach * np.sqrt(cf.GAMMA * cf.R_GAS * t)
        (final / "T").write_text(_field("T", "scalar", t, "[0 0 0 1 0 0 0]"))
        (final / "p").write_text(_field("p", "scalar", np.full(poly.n_cells, 1.0e5), "[1 -1 -2 0 0 0 0]"))
        (final / "U").write_text(_field("U", "vector", np.stack([u, 0 * u, 0 * u], axis=1), "[0 1 -1 0 0 0 0]"))
        return failure_reason(tmp_path, poly, g, reason)

    assert written(np.full(poly.n_cells, 0.6)) == reason
    scattered = (x > 0.3) & (x < 0.32) & (np.arange(poly.n_cells) % 7 == 0)   # supersonic cells that cut nothing
    pocket = written(np.where(scattered, 1.2, 0.6))
    assert pocket.startswith(reason) and "supersonic in the passage (its fastest cell at Mach 1.20)" in pocket
    band = written(np.where((x > 1.3) & (x < 1.4), 1.05, 0.6))
    assert band.startswith("choked: the supersonic flow spans the passage") and "exit isentropic Mach number 0.95" \
        in band and band.endswith(f"({reason})")


@needs_rho
def test_an_exit_mach_number_the_cascade_cannot_pass_is_an_error_that_says_choked(passages):
    mesh, geometry = passages["base"]
    with pytest.raises(EvaluationError, match="choked: the supersonic flow spans the passage") as e:
        OpenFOAMEvaluator(inlet_angle=38.0, exit_mach=0.95, max_iterations=1500).evaluate(mesh, geometry, {})
    assert "exit isentropic Mach number 0.95" in str(e.value) and "not converged" in str(e.value)


@needs_rho
@pytest.mark.slow
def test_an_exit_mach_number_is_reached_by_the_outlet_pressure(passages):
    mesh, geometry = passages["base"]
    r = OpenFOAMEvaluator(inlet_angle=38.0, exit_mach=0.45).evaluate(mesh, geometry, {}).info
    assert r["exit_isentropic_mach"] == pytest.approx(0.45, abs=0.01)
    assert r["mach_inlet"] > r["mach_exit"] and r["mach_asked_for"] == "exit isentropic"
