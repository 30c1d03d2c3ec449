"""A multi-point compressible optimisation interrupted and resumed between two points of a design:
every point's evaluation of every design is stored once, the base designs are solved once, nothing
reached is solved again (the interrupted design's finished point included), only the point being
solved at the interruption.

The OpenFOAM tools run through counting wrappers on PATH: checkMesh runs once per point of every
design that reaches the evaluator (and once per base design), in that point's own case directory,
so its calls name the point solves of each process."""
from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_openfoam import PASSAGE

ROOT = Path(__file__).resolve().parents[1]
needs_rho = pytest.mark.skipif(shutil.which("rhoSimpleFoam") is None or shutil.which("checkMesh") is None,
                               reason="OpenFOAM's rhoSimpleFoam missing")

# the coarse passage of tests/test_openfoam.py (no wall layer: seconds per solve), two operating points
CASE = '[case]\nname = "multipoint_resume"\nmode = "free-all"' + PASSAGE + """[optimization]
algorithm = "nsga2"
pop_size = 4
generations = 2
seed = 5
objectives = ["loss@design", "loss@off_design"]
constraints = []
best = 0                 # the report re-evaluates its best designs for their meshes: none here
[optimization.variables]
outlet_metal_angle = [3.0, 7.0]
max_thickness = [0.09, 0.11]
[evaluator]
name = "openfoam"
inlet_angle = 38.0
mach = 0.5
operating_points = [0.0, 3.0]
objectives = ["loss@design", "loss@off_design"]
"""
POINTS = ("+0", "+3")
DESIGNS = 8


def _wrappers(tmp_path) -> tuple[dict, Path]:
    """PATH with counting checkMesh and rhoSimpleFoam in front; the files they append a line to."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    counts = {}
    for tool in ("checkMesh", "rhoSimpleFoam"):
        real = shutil.which(tool)
        counts[tool] = tmp_path / f"{tool}.calls"
        wrapper = bin_dir / tool
        wrapper.write_text(f'#!/bin/sh\necho "$$ $PWD" >> "{counts[tool]}"\nexec "{real}" "$@"\n')
        wrapper.chmod(0o755)
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}", PYTHONPATH=str(ROOT))
    return env, counts


def _calls(path: Path) -> int:
    return len(path.read_text().splitlines()) if path.is_file() else 0


def _solved_dirs(path: Path) -> list[str]:
    """The case directories the tool ran in, in order (one per point solve)."""
    return [ln.split(" ", 1)[1] for ln in path.read_text().splitlines()] if path.is_file() else []


def _kept(run: Path) -> int:
    """Point answers the run keeps (operating_points/<label>/solved/*.json)."""
    return len(list(run.glob("operating_points/*/solved/*.json")))


def _rows(run: Path) -> dict:
    db = run / "evaluations.sqlite"
    if not db.is_file():
        return {}
    con = sqlite3.connect(db)
    try:
        return {(g, i): (x, f, s) for g, i, x, f, s in con.execute("SELECT generation, idx, x, F, status FROM evaluations")}
    except sqlite3.OperationalError:          # the table not made yet
        return {}
    finally:
        con.close()


@needs_rho
@pytest.mark.slow
def test_an_interrupted_multi_point_run_resumes_without_solving_anything_twice(tmp_path):
    env, counts = _wrappers(tmp_path)
    case = tmp_path / "case.toml"
    case.write_text(CASE)
    run = tmp_path / "run"
    cli = [sys.executable, "-m", "warp_opt.cli", "optimize", str(case)]
    proc = subprocess.Popen([*cli, "--out", str(run), "-q"], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    # interrupt once a design after the third stored one has kept its first point: inside its second
    deadline = time.monotonic() + 600
    seen, kept_at_seen = -1, 0
    while proc.poll() is None and time.monotonic() < deadline:
        n, kept = len(_rows(run)), _kept(run)
        if n != seen:
            seen, kept_at_seen = n, kept
        elif n >= 3 and kept > kept_at_seen:
            break
        time.sleep(0.02)
    assert proc.poll() is None, f"the run ended before the interruption: {proc.stderr.read()}"
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    stored = _rows(run)
    assert 3 <= len(stored) < DESIGNS
    first = _calls(counts["checkMesh"])
    solved_before = _solved_dirs(counts["checkMesh"])
    assert len(solved_before) == len(set(solved_before)), "a point solved twice in one process"
    # the two base designs, then the stored designs' points and the interrupted one's
    assert first >= len(POINTS) * (1 + len(stored))
    time.sleep(0.5)
    alive = [pid for pid in _pids(counts["rhoSimpleFoam"]) if _alive(pid)]
    assert not alive, f"solvers outlived the interrupted run: {alive}"

    done = subprocess.run([*cli, "--resume", str(run), "--json", "-q"], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    rows = _rows(run)
    assert len(rows) == DESIGNS and all(rows[k] == v for k, v in stored.items())   # nothing stored changed
    report = json.loads(done.stdout)
    assert report["evaluations"] == DESIGNS and report["computed"] == DESIGNS - len(stored)
    assert report["base_errors"] is None
    solved_after = _solved_dirs(counts["checkMesh"])[first:]
    reached = [k for k, (_, _, status) in rows.items() if k not in stored and status in ("ok", "evaluation")]
    # the designs not stored before at every point, less the interrupted design's finished point; no
    # base design solved again, and of what the first process solved only the interrupted point
    assert len(solved_after) == len(POINTS) * len(reached) - 1, (solved_before, solved_after)
    again = set(solved_after) & set(solved_before)
    assert len(again) <= 1 and not any("operating_points" in d for d in solved_after), again
    with open(run / "evaluations.csv") as f:
        table = list(csv.DictReader(f))
    ok = [r for r in table if r["status"] == "ok"]
    assert ok, table
    for r in ok:                                # every point's evaluation in the store
        for point in POINTS:
            assert float(r[f"loss_coefficient@{point}"]) > 0 and float(r[f"mach_inlet@{point}"]) > 0.4


def _pids(path: Path) -> list[int]:
    return [int(ln.split()[0]) for ln in path.read_text().splitlines()] if path.is_file() else []


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return b"rhoSimpleFoam" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
