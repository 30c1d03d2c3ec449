"""warp-opt sweep: space-filling samples with the extremes, every sample counted, the worst saved."""
import json
import sqlite3

import numpy as np
import pytest
from test_problem import write_case

from warp_opt.cli import main
from warp_opt.io import read_mesh
from warp_opt.mesh.quality import mean_ratio
from warp_opt.optimize.sweep import sample_designs, summarize, worst_designs


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_samples_include_the_extremes():
    lo, hi = np.array([0.0, -1.0, 10.0]), np.array([1.0, 1.0, 20.0])
    X = sample_designs(lo, hi, 40, seed=5)
    assert X.shape == (40, 3)
    assert np.all(X >= lo) and np.all(X <= hi)
    centre = 0.5 * (lo + hi)
    assert np.array_equal(X[0], centre)
    for j in range(3):                       # the axial extremes
        for bound in (lo, hi):
            p = centre.copy()
            p[j] = bound[j]
            assert any(np.array_equal(p, x) for x in X[1:7])
    corners = {tuple(np.where(b, hi, lo)) for b in np.ndindex(2, 2, 2)}
    assert corners <= {tuple(x) for x in X}   # 2^3 = 8 <= 40 / 3: every corner
    # the rest is a Latin hypercube: one sample per stratum in each variable
    rest = (X[15:] - lo) / (hi - lo)
    for j in range(3):
        assert sorted(np.floor(rest[:, j] * len(rest)).astype(int)) == list(range(len(rest)))
    assert np.array_equal(X, sample_designs(lo, hi, 40, seed=5))
    assert not np.array_equal(X, sample_designs(lo, hi, 40, seed=6))
    assert sample_designs(lo, hi, 3, seed=5).shape == (3, 3)
    assert len({tuple(x) for x in sample_designs(lo, hi, 20, seed=1)[:7]}) == 7   # no corners below 24 samples


def test_summary_counts():
    def rec(status, valid, qmin=None, feasible=False, reason="r"):
        return {"status": status, "valid": valid, "feasible": feasible, "reason": reason,
                "quality": {} if qmin is None else {"min": qmin},
                "seconds": {"geometry": 0.01, "morph": 0.1 if qmin is not None else 0.0, "evaluation": 0.001,
                            "total": 0.2}}
    records = [rec("ok", True, 0.5, True, ""), rec("ok", True, 0.2), rec("infeasible_geometry", False),
               rec("invalid_mesh", False, 0.001), rec("evaluation_failed", True, 0.3), rec("error", False)]
    s = summarize(records, 2.0)
    assert (s["samples"], s["feasible_geometry"], s["valid_meshes"], s["invalid_meshes"], s["failed"]) == (6, 5, 3, 1, 2)
    assert s["quality_min"]["min"] == 0.2 and s["quality_min"]["median"] == 0.3
    assert s["feasible_designs"] == 1 and s["seconds"] == 2.0
    assert worst_designs(records, 3) == [3, 1, 4]


@pytest.mark.slow
def test_sweep_json_and_outputs(capsys, tmp_path):
    case = write_case(tmp_path, name="sweepy")
    out_dir = tmp_path / "sweep"
    code, out, err = run(capsys, "sweep", case, "--samples", 30, "--seed", 2, "--out", out_dir, "--json")
    assert code == 0, err
    s = json.loads(out)
    for key in ("samples", "feasible_geometry", "valid_meshes", "invalid_meshes", "failed", "quality_min", "seconds"):
        assert key in s
    assert s["samples"] == 30 and set(s["quality_min"]) == {"min", "p5", "median"}
    assert s["failed"] == 0 and s["invalid_meshes"] == 0
    assert s["valid_meshes"] + s["invalid_meshes"] + (s["samples"] - s["feasible_geometry"]) == 30
    assert s["feasible_geometry"] >= 15
    con = sqlite3.connect(out_dir / "evaluations.sqlite")
    assert con.execute("SELECT COUNT(*), COUNT(DISTINCT idx) FROM evaluations").fetchone() == (30, 30)
    # the worst designs, with their meshes, lowest quality first
    assert len(s["worst"]) == 5
    qs = [w["quality_min"] for w in s["worst"]]
    assert qs == sorted(qs) and qs[0] == s["quality_min"]["min"]
    for w in s["worst"]:
        m = read_mesh(w["mesh"])
        assert mean_ratio(m.points, m.cells).min() == pytest.approx(w["quality_min"], rel=1e-9)
    assert (out_dir / "quality.png").is_file() and (out_dir / "evaluations.csv").is_file()
    # deterministic: the same seed gives the same records
    code, out2, err = run(capsys, "sweep", case, "--samples", 30, "--seed", 2, "--out", tmp_path / "again", "--json")
    again = sqlite3.connect(tmp_path / "again" / "evaluations.sqlite")
    q = "SELECT idx, x, F, G, status FROM evaluations ORDER BY idx"
    assert again.execute(q).fetchall() == con.execute(q).fetchall()


def test_sweep_text_output_and_errors(capsys, tmp_path):
    case = write_case(tmp_path, name="texty")
    code, out, err = run(capsys, "sweep", case, "--samples", 4, "--out", tmp_path / "s")
    assert code == 0, err
    assert "4 samples" in out and "valid meshes" in out
    code, out, err = run(capsys, "sweep", case, "--samples", 4, "--out", tmp_path / "s")
    assert code == 2 and "already holds a run" in err
    code, out, err = run(capsys, "sweep", case, "--samples", 0)
    assert code == 2 and "at least 1" in err
    code, out, err = run(capsys, "sweep", case, "--samples", 4, "--workers", 2, "--scheduler", "tcp://x:1")
    assert code == 2 and "not allowed with" in err
    code, out, err = run(capsys, "sweep", tmp_path / "none.toml", "--samples", 4)
    assert code == 2 and "no such file" in err


@pytest.mark.slow
def test_sweep_through_the_supernodal_cholesky(capsys, tmp_path, monkeypatch):
    """Random designs with every predictor system factorised by the supernodal Cholesky (used from
    10 000 unknowns; these meshes are smaller): the same verdict for every design as with QDLDL,
    every feasible one valid, the qualities equal to rounding."""
    from warp_opt.linalg import cholesky
    from warp_opt.linalg.factor import Factor
    case = write_case(tmp_path, name="supernodal")
    q = "SELECT idx, status, G FROM evaluations ORDER BY idx"
    rows = {}
    built = []
    original = cholesky.Cholesky.__init__

    def counted(self, *args, **kwargs):
        built.append(1)
        original(self, *args, **kwargs)

    monkeypatch.setattr(cholesky.Cholesky, "__init__", counted)
    for label, threshold in (("ldl", Factor.SUPERNODAL_FROM), ("cholesky", 1)):
        monkeypatch.setattr(Factor, "SUPERNODAL_FROM", threshold)
        out_dir = tmp_path / label
        code, out, err = run(capsys, "sweep", case, "--samples", 24, "--seed", 5, "--out", out_dir, "--json")
        assert code == 0, err
        s = json.loads(out)
        assert s["failed"] == 0 and s["invalid_meshes"] == 0 and s["valid_meshes"] > 0
        rows[label] = (s, sqlite3.connect(out_dir / "evaluations.sqlite").execute(q).fetchall(), len(built))
    (s1, r1, n1), (s2, r2, n2) = rows["ldl"], rows["cholesky"]
    assert n1 == 0 and n2 > n1          # the second sweep's systems did go through it
    assert [r[:2] for r in r1] == [r[:2] for r in r2]
    assert s2["quality_min"]["min"] == pytest.approx(s1["quality_min"]["min"], rel=1e-6)
