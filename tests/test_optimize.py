"""warp-opt optimize: the run directory, the JSON contract, and kill -9 + --resume ending bit for bit
as an uninterrupted run with no completed evaluation lost."""
import csv
import json
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_problem import write_case

from warp_opt.cli import main
from warp_opt.io import read_mesh
from warp_opt.mesh.quality import mean_ratio

ROOT = Path(__file__).resolve().parents[1]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return write_case(tmp_path_factory.mktemp("opt"), name="opt")


def test_optimize_json_and_run_directory(capsys, case, tmp_path):
    out_dir = tmp_path / "run"
    code, out, err = run(capsys, "optimize", case, "--pop", 8, "--gen", 3, "--seed", 4, "--out", out_dir, "--json")
    assert code == 0, err
    report = json.loads(out)
    for key in ("F", "X", "evaluations", "seconds", "G", "feasible", "best", "csv", "figures"):
        assert key in report
    F, X = np.array(report["F"]), np.array(report["X"])
    assert F.shape[1] == 2 and X.shape == (len(F), 7) and report["feasible"]
    assert [tuple(f) for f in F] == sorted(tuple(f) for f in F)             # deterministic order
    # non-dominated among themselves
    for i in range(len(F)):
        assert not any(np.all(F[j] <= F[i]) and np.any(F[j] < F[i]) for j in range(len(F)))
    assert report["evaluations"] == 24 and report["computed"] == 24 and report["generations"] == 3
    for name in ("evaluations.sqlite", "evaluations.csv", "checkpoint.pkl", "run.json", "front.png", "quality.png"):
        assert (out_dir / name).is_file(), name
    with open(out_dir / "evaluations.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 24 and {r["generation"] for r in rows} == {"1", "2", "3"}
    assert report["best"] and report["best_reproduced"]
    for path in report["best"]:
        m = read_mesh(path)
        q = mean_ratio(m.points, m.cells)
        assert q.min() >= 0.01
    assert err == ""                      # no progress bar when not a terminal / with --json


def test_single_objective_ga_and_refusals(capsys, tmp_path):
    one = write_case(tmp_path, name="one", objectives='["loss"]')
    code, out, err = run(capsys, "optimize", one, "--algorithm", "ga", "--pop", 6, "--gen", 2, "--out",
                         tmp_path / "ga", "--json")
    assert code == 0, err
    report = json.loads(out)
    assert np.array(report["F"]).shape == (1, 1) and (tmp_path / "ga" / "convergence.png").is_file()
    two = write_case(tmp_path, name="two")
    code, out, err = run(capsys, "optimize", two, "--algorithm", "ga", "--out", tmp_path / "ga2")
    assert code == 2 and "ga is single-objective" in err and err.count("\n") == 1
    # an existing run is not overwritten
    code, out, err = run(capsys, "optimize", one, "--algorithm", "ga", "--pop", 6, "--gen", 2, "--out", tmp_path / "ga")
    assert code == 2 and "already holds a run" in err and "--resume" in err


def test_resume_refuses_a_different_case_version_or_settings(capsys, tmp_path):
    case = write_case(tmp_path, name="refuse")
    run_dir = tmp_path / "run"
    code, out, err = run(capsys, "optimize", case, "--pop", 6, "--gen", 2, "--out", run_dir, "--json")
    assert code == 0, err
    # a finished run resumes to the same answer without computing anything
    code, out2, err = run(capsys, "optimize", case, "--resume", run_dir, "--json")
    assert code == 0, err
    assert json.loads(out2)["F"] == json.loads(out)["F"] and json.loads(out2)["computed"] == 0
    code, _, err = run(capsys, "optimize", case, "--resume", run_dir, "--pop", 10)
    assert code == 2 and "pop_size = 10 differs" in err
    case.write_text(case.read_text().replace("min_quality = 0.01", "min_quality = 0.02"))
    code, _, err = run(capsys, "optimize", case, "--resume", run_dir)
    assert code == 2 and "case file" in err and "differs" in err and err.count("\n") == 1
    case.write_text(case.read_text().replace("min_quality = 0.02", "min_quality = 0.01"))
    info = json.loads((run_dir / "run.json").read_text())
    info["version"] = "0.0.1"
    (run_dir / "run.json").write_text(json.dumps(info))
    code, _, err = run(capsys, "optimize", case, "--resume", run_dir)
    assert code == 2 and "warp-opt 0.0.1" in err
    code, _, err = run(capsys, "optimize", case, "--resume", tmp_path / "nothing")
    assert code == 2 and "no run there" in err


# -- kill -9 and resume --------------------------------------------------------------------------
def _cli(*args):
    return [sys.executable, "-m", "warp_opt.cli", *map(str, args)]


def _rows(db: Path) -> dict:
    if not db.is_file():
        return {}
    # read-write, not mode=ro: after a SIGKILL mid-transaction the file has a hot journal,
    # which only a writable connection may roll back (a read-only one raises)
    con = sqlite3.connect(db, timeout=30)
    try:
        return {(g, i): (x, f) for g, i, x, f in con.execute("SELECT generation, idx, x, F FROM evaluations")}
    except sqlite3.OperationalError as e:
        if "no such table" in str(e):         # the table is being created
            return {}
        raise
    finally:
        con.close()


def _kill_at(cmd, run_dir: Path, rows: int, delay: float) -> bool:
    """Start cmd, SIGKILL it once the database holds ``rows`` rows (then ``delay`` s later);
    returns False if it finished first."""
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = run_dir / "evaluations.sqlite"
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline:
        if (run_dir / "run.json").is_file() and len(_rows(db)) >= rows:
            break
        time.sleep(0.005)
    time.sleep(delay)
    if proc.poll() is not None:
        return False
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return True


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 11, 27])
def test_kill_and_resume_is_bit_for_bit(case, tmp_path, seed):
    pop, gen = 8, 4
    rng = np.random.default_rng(seed)
    ref_dir, run_dir = tmp_path / "reference", tmp_path / "killed"
    args = ("optimize", case, "--pop", pop, "--gen", gen, "--seed", seed, "--json")
    ref = subprocess.run(_cli(*args, "--out", ref_dir), cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert ref.returncode == 0, ref.stderr
    reference = json.loads(ref.stdout)
    ref_rows = _rows(ref_dir / "evaluations.sqlite")
    assert len(ref_rows) == pop * gen == reference["evaluations"]

    kills = 0
    first = True
    for _ in range(2):                                    # killed twice at random moments
        before = _rows(run_dir / "evaluations.sqlite")
        target = int(rng.integers(len(before), pop * gen))    # rows stored when the kill comes
        cmd = _cli(*args, "--out", run_dir) if first else _cli(*args, "--resume", run_dir)
        killed = _kill_at(cmd, run_dir, target, float(rng.uniform(0.0, 0.05)))
        first = False
        kills += killed
        after = _rows(run_dir / "evaluations.sqlite")
        assert all(after[k] == v for k, v in before.items())          # nothing completed is lost
        assert all(ref_rows[k] == v for k, v in after.items())        # and nothing differs
    done = subprocess.run(_cli(*args, "--resume", run_dir), cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    final = json.loads(done.stdout)
    assert kills >= 1
    assert final["F"] == reference["F"]                  # bit for bit: JSON floats round-trip exactly
    assert final["X"] == reference["X"]
    assert final["evaluations"] == reference["evaluations"]
    assert _rows(run_dir / "evaluations.sqlite") == ref_rows
