"""warp-opt morph: the command-line contract, and one clear line for every bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import NACA, structured_square
from warp_opt.cli import main
from warp_opt.io import read_mesh, write_mesh
from warp_opt.mesh.quality import mean_ratio


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_clean_error(code, out, err, *words):
    assert code == 2
    assert err.startswith("warp-opt: error:") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w in err, err


@pytest.fixture()
def square_msh(tmp_path):
    path = tmp_path / "square.msh"
    write_mesh(path, structured_square(8, jitter=0.2))
    return path


def test_morph_json_contract(capsys, tmp_path):
    out_file = tmp_path / "out.su2"
    code, out, err = run(capsys, "morph", NACA, "--rotate", "airfoil", -15, 0.25, 0, "--json", "--out", out_file)
    assert code == 0, err
    report = json.loads(out)          # exactly one JSON object on stdout
    for key in ("nodes", "cells", "inverted", "valid", "quality", "initial_quality", "iterations",
                "seconds", "setup_seconds"):
        assert key in report
    assert report["nodes"] == 5233 and report["cells"] == 10216 and report["inverted"] == 0
    assert report["quality"]["min"] >= 0.35 and report["quality"]["mean"] >= 0.93
    again = read_mesh(out_file)
    assert sorted(again.groups) == ["airfoil", "farfield"]          # marker names kept
    q = mean_ratio(again.points, again.cells)
    assert q.min() == pytest.approx(report["quality"]["min"], rel=1e-9)
    assert q.mean() == pytest.approx(report["quality"]["mean"], rel=1e-9)


def test_motions_compose_in_command_line_order(capsys, tmp_path):
    a, b = tmp_path / "a.vtu", tmp_path / "b.vtu"
    assert run(capsys, "morph", NACA, "--rotate", "airfoil", 30, 0.25, 0, "--translate", "airfoil", 0.5, 0,
               "--out", a)[0] == 0
    assert run(capsys, "morph", NACA, "--translate", "airfoil", 0.5, 0, "--rotate", "airfoil", 30, 0.25, 0,
               "--out", b)[0] == 0
    pa, pb = read_mesh(a).points, read_mesh(b).points
    assert not np.allclose(pa[:200], pb[:200])   # rotation about (0.25, 0) does not commute with a shift


def test_vtu_output_has_fields(capsys, tmp_path):
    import meshio
    out_file = tmp_path / "o.vtu"
    assert run(capsys, "morph", NACA, "--translate", "airfoil", 0, 0.1, "--out", out_file)[0] == 0
    m = meshio.read(out_file)
    assert "quality" in m.cell_data and m.point_data["displacement"].shape == (5233, 3)


def test_displace_file(capsys, tmp_path, square_msh):
    mesh = read_mesh(square_msh)
    disp = np.zeros_like(mesh.points)
    top = mesh.group("top").nodes
    disp[top, 1] = -0.3 * np.sin(np.pi * mesh.points[top, 0])
    np.save(tmp_path / "d.npy", disp)
    code, out, err = run(capsys, "morph", square_msh, "--displace", tmp_path / "d.npy", "--json",
                         "--out", tmp_path / "o.msh")
    assert code == 0, err
    moved = read_mesh(tmp_path / "o.msh")
    np.testing.assert_allclose(moved.points[top], mesh.points[top] + disp[top], atol=1e-12)


def test_invalid_morph_exits_1_and_writes_nothing(capsys, tmp_path, square_msh):
    out_file = tmp_path / "o.msh"
    code, out, err = run(capsys, "morph", square_msh, "--translate", "top", 0, -1.5, "--json", "--out", out_file)
    assert code == 1
    report = json.loads(out)
    assert report["valid"] is False and report["reason"]
    assert not out_file.exists()
    code, out, err = run(capsys, "morph", square_msh, "--translate", "top", 0, -1.5, "--force", "--out", out_file)
    assert code == 1 and out_file.exists()


@pytest.mark.parametrize("content,words", [
    ("NDIME= 2\nNELEM= 1\n5 0 1 x 0\n", ["malformed"]),
    ("NDIME= 2\nNELEM= 1\n5 0 1 2 0\nNPOIN= 3\n0 0\n1 0\n", []),
    ("NDIME= 2\nNELEM= 1\n5 0 1 2 0\nNPOIN= 3\n0 0\n1 nan\n0 1\nNMARK= 0\n", ["non-finite"]),
])
def test_malformed_files(capsys, tmp_path, content, words):
    path = tmp_path / "bad.su2"
    path.write_text(content)
    assert_clean_error(*run(capsys, "morph", path, "--json"), "bad.su2", *words)


def test_missing_file_and_unknown_extension(capsys, tmp_path):
    assert_clean_error(*run(capsys, "morph", tmp_path / "nope.su2"), "no such file")
    (tmp_path / "m.xyz").write_text("1 2 3\n")
    assert_clean_error(*run(capsys, "morph", tmp_path / "m.xyz"), "m.xyz")


def test_unknown_group(capsys):
    assert_clean_error(*run(capsys, "morph", NACA, "--translate", "wing", 0, 1), "wing", "airfoil")


def test_bad_numbers_and_shapes(capsys, tmp_path):
    assert_clean_error(*run(capsys, "morph", NACA, "--translate", "airfoil", "nan", 0), "finite")
    assert_clean_error(*run(capsys, "morph", NACA, "--translate", "airfoil", 1, 2, 3), "expected 2")
    assert_clean_error(*run(capsys, "morph", NACA, "--rotate", "airfoil", 10, 0), "DEG CX CY")
    np.save(tmp_path / "short.npy", np.zeros((10, 2)))
    assert_clean_error(*run(capsys, "morph", NACA, "--displace", tmp_path / "short.npy"), "shape")
    bad = np.zeros((5233, 2))
    bad[0, 0] = np.inf
    np.save(tmp_path / "inf.npy", bad)
    assert_clean_error(*run(capsys, "morph", NACA, "--displace", tmp_path / "inf.npy"), "non-finite")
    (tmp_path / "junk.npy").write_bytes(b"not an array")
    assert_clean_error(*run(capsys, "morph", NACA, "--displace", tmp_path / "junk.npy"), "junk.npy")
    assert run(capsys, "morph", NACA, "--min-quality", "abc")[0] == 2


def test_tangled_input(capsys, tmp_path):
    path = tmp_path / "tangled.su2"
    path.write_text("NDIME= 2\nNELEM= 2\n5 0 1 2 0\n5 0 1 3 1\nNPOIN= 4\n0 0\n1 0\n0 1\n0.5 0.2\nNMARK= 0\n")
    assert_clean_error(*run(capsys, "morph", path), "tangled")


def test_mixed_dimensions(capsys, tmp_path):
    # triangles and quads mix (tests/test_mixed.py); a tetrahedron among 2D cells does not
    path = tmp_path / "mixed.su2"
    path.write_text("NDIME= 2\nNELEM= 2\n5 0 1 2 0\n10 1 3 4 2 1\nNPOIN= 5\n0 0\n1 0\n0 1\n2 0\n2 1\nNMARK= 0\n")
    assert_clean_error(*run(capsys, "morph", path), "mixed.su2", "dimensions")


def test_mode_needs_periodic_groups(capsys):
    assert_clean_error(*run(capsys, "morph", NACA, "--mode", "free-periodic"), "periodic")


def test_console_script_runs_without_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "warp_opt.cli", "morph", str(tmp_path / "x.msh")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "no such file" in proc.stderr
