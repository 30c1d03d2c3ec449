"""Multi-point objectives of the openfoam evaluator: names, aggregates, a failing point, the base design
per point, the points on a Dask cluster.  Each point's solve is replaced by a made-up flow whose loss
grows with the incidence squared, so these run without OpenFOAM."""
from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from warp_opt.errors import InputError
from warp_opt.evaluate import EvaluationError
from warp_opt.evaluate.openfoam import OpenFOAMEvaluator
from warp_opt.evaluate.openfoam.operating_points import parse_name

DESIGN = 43.0
#: what the kept answers' key reads of a mesh
MESH = SimpleNamespace(points=np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), simplices=np.array([[0, 1, 2]]))


def fake_solve(self, mesh, geometry=None, context=None, base_dir=None, keep_case=False, criterion=None):
    i = self.inlet_angle - DESIGN
    try:                                # the Dask task this point runs in, if any
        from distributed import get_worker
        task = str(get_worker().get_current_task())
    except (ImportError, ValueError):
        task = None
    if i == 7.0:
        raise EvaluationError("openfoam: diverged: the p residual reached 12 at iteration 40")
    return {"loss_coefficient": 0.02 + 1e-3 * i * i, "outlet_angle_deg": 10.0 + 0.1 * i,
            "pressure_rise_coefficient": 0.3 - 0.01 * i, "turning_deg": self.inlet_angle - 10.0 - 0.1 * i,
            "iterations": 100 + int(i), "warm_start": base_dir is not None,
            "answered_by": "warm" if base_dir is not None else "cold", "seconds": 1.0,
            "base_dir": None if base_dir is None else str(base_dir), "name": (context or {}).get("name"), "task": task}


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(OpenFOAMEvaluator, "solve", fake_solve)


def _ev(**kw):
    return OpenFOAMEvaluator(inlet_angle=DESIGN, operating_points=kw.pop("points", [0.0, -5.0, 5.0]), **kw)


def test_the_suffixes_pick_a_point_or_an_aggregate(fake):
    names = ["loss@design", "loss@off_design", "loss@mean", "loss@max", "loss@-5", "outlet_angle@+5", "loss"]
    ev = _ev(objectives=names)
    assert ev.objective_names == tuple(names)
    assert [e.inlet_angle for e in ev.points.evaluators] == [43.0, 38.0, 48.0]
    f = ev.evaluate(None, None, {"name": "d1"}).objectives
    loss = {0: 0.02, -5: 0.045, 5: 0.045}
    assert f["loss@design"] == pytest.approx(loss[0]) and f["loss"] == pytest.approx(loss[0])
    assert f["loss@off_design"] == pytest.approx((loss[-5] + loss[5]) / 2)
    assert f["loss@mean"] == pytest.approx(sum(loss.values()) / 3)
    assert f["loss@max"] == pytest.approx(0.045) and f["loss@-5"] == pytest.approx(0.045)
    assert f["outlet_angle@+5"] == pytest.approx(10.5)


def test_every_point_and_quantity_is_a_column_and_the_design_point_answers_at_the_top(fake):
    info = _ev(objectives=["loss@design"]).evaluate(None, None, {"name": "d1"}).info
    assert info["columns"]["loss_coefficient@-5"] == pytest.approx(0.045)
    assert info["columns"]["outlet_angle_deg@+5"] == pytest.approx(10.5)
    assert set(info["points"]) == {"+0", "-5", "+5"}
    assert info["loss_coefficient"] == pytest.approx(0.02) and info["iterations"] == 300
    assert [info["points"][k]["name"] for k in ("+0", "-5", "+5")] == ["d1_+0", "d1_-5", "d1_+5"]


def test_a_failing_point_fails_the_design_with_its_reason(fake):
    ev = _ev(points=[0.0, 7.0], objectives=["loss@design", "loss@off_design"])
    with pytest.raises(EvaluationError, match=r"operating point \+7 deg \(inlet angle 50\): openfoam: diverged"):
        ev.evaluate(None, None, {})


def test_the_base_design_is_solved_once_per_point_and_each_point_starts_from_its_own(fake, monkeypatch, tmp_path):
    calls = []

    def fake_prepare(self, run_dir, base_mesh, base_geometry=None, context=None):
        calls.append((self.inlet_angle, str(run_dir)))
        return {"base_iterations": 10, "base_fields": str(run_dir / "openfoam_base")}

    monkeypatch.setattr(OpenFOAMEvaluator, "prepare", fake_prepare)
    ev = _ev(objectives=["loss@design", "loss@off_design"])
    prepared = OpenFOAMEvaluator.__dict__["prepare"]     # the patched one: the owner dispatches itself
    assert prepared is fake_prepare
    state = ev.points.prepare(tmp_path, None)
    assert [a for a, _ in calls] == [43.0, 38.0, 48.0]
    assert len({d for _, d in calls}) == 3 and state["base_iterations"] == 30
    info = ev.evaluate(MESH, None, {"prepared": state}).info
    for label, r in info["points"].items():
        assert r["base_dir"] == str(tmp_path / "operating_points" / label / "openfoam_base")


def test_a_run_keeps_each_points_answer_for_its_mesh_and_reads_it_back(monkeypatch, tmp_path):
    solved = []

    def counting_solve(self, mesh, *args, **kw):
        solved.append(self.inlet_angle)
        return fake_solve(self, mesh, *args, **kw)

    monkeypatch.setattr(OpenFOAMEvaluator, "solve", counting_solve)
    monkeypatch.setattr(OpenFOAMEvaluator, "prepare", lambda self, run_dir, *a, **k: {})
    ev = _ev(points=[0.0, -5.0, 7.0], objectives=["loss@design", "loss@off_design"])
    state = ev.points.prepare(tmp_path, None)
    with pytest.raises(EvaluationError, match=r"\+7 deg"):
        ev.evaluate(MESH, None, {"prepared": state})
    assert solved == [43.0, 38.0, 50.0]
    kept = sorted(p.parent.parent.name for p in tmp_path.glob("operating_points/*/solved/*.json"))
    assert kept == ["+0", "-5"]                 # the failure is not kept
    with pytest.raises(EvaluationError, match=r"\+7 deg"):
        ev.evaluate(MESH, None, {"prepared": state})
    assert solved == [43.0, 38.0, 50.0, 50.0]   # the same mesh: the answers read back, the failure tried again

    ev = _ev(objectives=["loss@design", "loss@off_design"])
    state = ev.points.prepare(tmp_path / "run2", None)
    first = ev.evaluate(MESH, None, {"prepared": state})
    again = ev.evaluate(MESH, None, {"prepared": state})
    assert again.objectives == first.objectives and again.info["points"] == first.info["points"]
    moved = SimpleNamespace(points=MESH.points + 1e-12, simplices=MESH.simplices)
    ev.evaluate(moved, None, {"prepared": state})
    assert solved[4:] == [43.0, 38.0, 48.0] * 2   # another mesh is solved
    assert ev.evaluate(MESH, None, {}).objectives == first.objectives and len(solved) == 13   # outside a run: solved


@pytest.mark.parametrize("kw, words", [
    ({"points": [0.0, 31.0]}, "outside"), ({"points": [0.0, -30.5]}, "outside"), ({"points": []}, "non-empty"),
    ({"points": [0.0, 0.0]}, "twice"), ({"points": [0.0, "5"]}, "numbers"),
    ({"points": [0.0], "objectives": ["loss@off_design"]}, "more than one"),
    ({"objectives": ["loss@3"]}, "no operating point"), ({"objectives": ["loss@worst"]}, "suffix"),
])
def test_bad_operating_points_are_input_errors(kw, words):
    with pytest.raises(InputError, match=words):
        _ev(**kw)


def test_an_incidence_beyond_30_degrees_in_a_case_is_one_line_and_exit_2(tmp_path):
    case = tmp_path / "c.toml"
    case.write_text('[case]\nname = "c"\nmode = "free-all"\n[cascade]\npitch = 0.8\nx_inlet = -1.0\nx_outlet = 2.0\n'
                    '[evaluator]\nname = "openfoam"\ninlet_angle = 40.0\noperating_points = [0.0, 35.0]\n')
    out = subprocess.run([sys.executable, "-m", "warp_opt.cli", "evaluate", str(case)], capture_output=True, text=True)
    assert out.returncode == 2, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "35" in out.stderr


def test_parse_name_without_points_of_that_incidence():
    assert parse_name("loss@+5", {"loss": None}, (0.0, 5.0)) == ("loss", 5.0)
    assert parse_name("loss", {"loss": None}, (0.0,)) == ("loss", "design")


def test_inside_a_dask_worker_the_points_are_tasks_of_the_cluster(fake):
    distributed = pytest.importorskip("distributed")
    ev = _ev(objectives=["loss@design", "loss@off_design"])
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c, \
            distributed.Client(c) as client:
        def design():
            from distributed import get_worker
            info = ev.evaluate(None, None, {}).info
            return str(get_worker().get_current_task()), info
        # one worker thread: the design's task secedes, so its three points can run there
        key, info = client.submit(design, pure=False).result(timeout=60)
    tasks = {r["task"] for r in info["points"].values()}
    assert len(tasks) == 3 and key not in tasks and None not in tasks
    assert info["columns"]["loss_coefficient@+5"] == pytest.approx(0.045)


def test_the_evaluations_csv_has_a_column_per_point_and_quantity(fake, tmp_path):
    import csv

    from warp_opt.optimize.store import ResultStore

    info = _ev(objectives=["loss@design", "loss@off_design"]).evaluate(None, None, {}).info
    base = {"x": [0.1], "F": [0.02, 0.045], "G": [], "status": "ok", "valid": True, "reason": "", "quality": {},
            "seconds": {}}
    with ResultStore(tmp_path) as store:
        store.add(0, 0, {**base, "info": {"evaluator": info}})
        store.add(0, 1, {**base, "status": "evaluation", "info": {}})      # a failed design: empty cells
        path = store.export_csv(tmp_path / "evaluations.csv", ["v"], ["loss@design", "loss@off_design"], [])
    rows = list(csv.DictReader(open(path)))
    assert float(rows[0]["loss_coefficient@-5"]) == pytest.approx(0.045)
    assert float(rows[0]["pressure_rise_coefficient@+0"]) == pytest.approx(0.3)
    assert rows[1]["loss_coefficient@-5"] == "" and rows[0]["answered_by"] == "cold,cold,cold"


def test_a_point_whose_base_design_fails_leaves_its_reason(fake, monkeypatch, tmp_path, caplog):
    from warp_opt.cli.optimize import base_errors

    def fake_prepare(self, run_dir, base_mesh, base_geometry=None, context=None):
        if self.inlet_angle == DESIGN + 5.0:
            return {"base_iterations": None, "base_error": "openfoam: not converged after 3000 iterations"}
        return {"base_iterations": 10, "base_fields": str(run_dir / "openfoam_base")}

    monkeypatch.setattr(OpenFOAMEvaluator, "prepare", fake_prepare)
    ev = _ev(objectives=["loss@design", "loss@off_design"])
    with caplog.at_level("WARNING", logger="warp_opt.evaluate.openfoam"):
        state = ev.points.prepare(tmp_path, None)
    assert state["base_errors"] == {"+5": "openfoam: not converged after 3000 iterations"}
    assert base_errors(state) == state["base_errors"] and state["base_iterations"] == 20
    assert any("+5 deg (inlet angle 48)" in r.getMessage() and "start cold" in r.getMessage() for r in caplog.records)
    info = ev.evaluate(MESH, None, {"prepared": state}).info           # that point's designs cold, the others warm
    assert info["answered_by"] == "warm,warm,cold"
    assert base_errors({"base_iterations": 5}) is None
