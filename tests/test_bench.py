"""`warp-opt bench`: its JSON contract and the consistency of what it reports (never its speed:
timings are the benchmark's business, not a test's)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from warp_opt.bench import fit_exponent, measure_one

ROW_KEYS = {"kind", "size", "nodes", "cells", "gmsh_seconds", "morph_seconds", "setup_seconds", "reuse_seconds",
            "reuse_valid", "jit_seconds", "iterations", "valid", "quality", "initial_quality", "laplace_seconds",
            "laplace_sweeps", "peak_rss_mb", "kb_per_cell", "ratio_to_gmsh", "reuse_ratio_to_gmsh", "cli",
            "delaunay"}


def test_fitted_exponent_recovers_a_power_law():
    cells = [1e4, 4e4, 1.6e5, 6.4e5]
    rows = [{"cells": n, "morph_seconds": 2e-6 * n ** 1.1, "reuse_seconds": 3e-7 * n ** 1.02} for n in cells]
    assert fit_exponent(rows) == pytest.approx(1.1, abs=1e-12)
    assert fit_exponent(rows, "reuse_seconds") == pytest.approx(1.02, abs=1e-12)
    assert fit_exponent(rows[:1]) is None


def test_one_3d_measurement_is_consistent_and_has_the_delaunay_reference():
    r = measure_one("3d", 0.8, delaunay=True)
    assert ROW_KEYS <= set(r)
    assert r["valid"] and r["reuse_valid"] and r["iterations"] >= 1
    assert r["ratio_to_gmsh"] == pytest.approx(r["morph_seconds"] / r["gmsh_seconds"])
    assert r["reuse_ratio_to_gmsh"] == pytest.approx(r["reuse_seconds"] / r["gmsh_seconds"])
    assert r["kb_per_cell"] == pytest.approx(r["peak_rss_mb"] * 1024 / r["cells"])
    assert r["setup_seconds"] < r["morph_seconds"]          # the first design includes its set-up
    ref = r["delaunay"]
    assert ref["algorithm"] == "delaunay" and ref["cells"] > 0 and ref["gmsh_seconds"] > 0
    assert ref["ratio"] == pytest.approx(r["morph_seconds"] / ref["gmsh_seconds"])
    assert 0.0 < r["quality"]["min"] <= r["quality"]["mean"] <= 1.0


@pytest.mark.slow
def test_quick_benchmark_cli_json():
    proc = subprocess.run([sys.executable, "-c", "import sys; from warp_opt.cli import main; sys.exit(main())",
                           "bench", "--quick", "--json"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["quick"] is True
    for kind in ("2d", "3d"):
        rows = out[kind]["rows"]
        assert rows and all("error" not in r and r["valid"] for r in rows)
        assert all(r["delaunay"] is None for r in rows)        # the reference is for the full run
        if len(rows) > 1:
            assert np.isfinite(out[kind]["exponent"]) and np.isfinite(out[kind]["exponent_reuse"])
    # the 2D rows time `warp-opt morph --json` on gmsh's own file of the same mesh
    assert all(r["cli"]["valid"] for r in out["2d"]["rows"])
