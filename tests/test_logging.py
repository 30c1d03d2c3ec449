"""Logs for batch jobs and the exit codes: one line per generation on stderr and in run.log
without a terminal, -v / --quiet, the Dask dashboard's address, exit 3 (internal error or
out of memory) naming the file with the traceback, 130 when interrupted, and a library that
logs instead of printing."""
import ast
import logging
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_problem import write_case

import warp_opt.io
from warp_opt import plotting
from warp_opt.cli import main
from warp_opt.optimize.problem import CascadeProblem as ProblemClass

ROOT = Path(__file__).resolve().parents[1]
GENERATION = re.compile(r"generation (\d+): (\d+) evaluations, (\d+) feasible, best F \[[^\]]+\], [\d.]+ s")


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return write_case(tmp_path_factory.mktemp("logging"), name="logs")


def _generations(text: str) -> list[int]:
    return [int(m.group(1)) for m in GENERATION.finditer(text)]


@pytest.mark.slow
def test_a_batch_run_logs_one_line_per_generation(case, tmp_path):
    out = tmp_path / "run"
    run = subprocess.run([sys.executable, "-m", "warp_opt.cli", "optimize", str(case), "--pop", "5", "--gen", "3",
                          "--seed", "2", "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300,
                         stdin=subprocess.DEVNULL)
    assert run.returncode == 0, run.stderr
    # stderr is a pipe, not a terminal: no progress bar, one line per generation
    assert _generations(run.stderr) == [1, 2, 3]
    counts = [int(m.group(2)) for m in GENERATION.finditer(run.stderr)]
    assert counts == [5, 10, 15]
    assert "\r" not in run.stderr and "left" not in run.stderr
    log = (out / "run.log").read_text()
    assert _generations(log) == [1, 2, 3]
    assert "starting on logs: nsga2" in log and "finished: 15 evaluations" in log and "best design(s)" in log


def test_json_quiet_and_verbose(case, tmp_path, capsys):
    assert main(["optimize", str(case), "--pop", "4", "--gen", "2", "--out", str(tmp_path / "j"), "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and out.startswith("{")                      # --json: stdout only
    assert _generations((tmp_path / "j" / "run.log").read_text()) == [1, 2]    # run.log all the same
    assert main(["optimize", str(case), "--pop", "4", "--gen", "2", "--out", str(tmp_path / "q"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "evaluations" in out
    assert main(["optimize", str(case), "--pop", "4", "--gen", "2", "--out", str(tmp_path / "v"), "--json", "-v"]) == 0
    out, err = capsys.readouterr()
    assert _generations(err) == [1, 2]
    assert main(["optimize", str(case), "-q", "-v"]) == 2          # one or the other
    assert "not allowed with" in capsys.readouterr().err


def test_the_dask_dashboard_is_logged(caplog):
    pytest.importorskip("distributed")
    from warp_opt.optimize.parallel import make_runner
    with caplog.at_level(logging.INFO, logger="warp_opt"), make_runner(2):
        pass
    assert re.search(r"Dask: 2 local workers, dashboard at http://\S+", caplog.text)


@pytest.mark.parametrize("error, words", [(RuntimeError("boom"), "internal error: RuntimeError: boom"),
                                          (MemoryError(), "internal error: out of memory")])
def test_internal_errors_exit_3_with_the_traceback_in_run_log(case, tmp_path, capsys, monkeypatch, error, words):
    def broken(*args, **kwargs):
        raise error

    monkeypatch.setattr(plotting, "optimization_front", broken)
    out = tmp_path / "run"
    assert main(["optimize", str(case), "--pop", "4", "--gen", "1", "--out", str(out)]) == 3
    err = capsys.readouterr().err.strip().splitlines()     # the generation lines, then the error's one line
    assert [line for line in err if line.startswith("warp-opt:")] == err[-1:]
    assert words in err[-1] and str(out / "run.log") in err[-1] and "Traceback" not in "\n".join(err)
    log = (out / "run.log").read_text()
    assert "Traceback (most recent call last)" in log and "optimization_front" in log
    assert _generations(log) == [1]


def test_an_internal_error_without_a_run_directory_names_a_file_of_its_own(tmp_path, capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise KeyError("lost")

    monkeypatch.setattr(warp_opt.io, "read_mesh", broken)
    assert main(["morph", str(ROOT / "tests" / "data" / "naca0012_inv.su2")]) == 3
    err = capsys.readouterr().err
    m = re.search(r"the traceback is in (\S+?);", err)
    assert m and "KeyError" in err and err.count("\n") == 1
    assert "Traceback (most recent call last)" in Path(m.group(1)).read_text()
    Path(m.group(1)).unlink()


def test_an_interrupted_run_exits_130_and_says_how_to_resume(case, tmp_path, capsys, monkeypatch):
    evaluate, calls = ProblemClass.evaluate_design, [0]

    def interrupted(self, x, keep_mesh=False):
        calls[0] += 1
        if calls[0] == 7:
            raise KeyboardInterrupt
        return evaluate(self, x, keep_mesh)

    monkeypatch.setattr(ProblemClass, "evaluate_design", interrupted)
    out = tmp_path / "run"
    assert main(["optimize", str(case), "--pop", "4", "--gen", "3", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert err.rstrip().endswith("warp-opt: interrupted") and f"--resume {out}" in err
    log = (out / "run.log").read_text()
    assert "interrupted with 6 evaluations stored" in log
    monkeypatch.setattr(ProblemClass, "evaluate_design", evaluate)
    assert main(["optimize", str(case), "--resume", str(out), "--json"]) == 0
    assert '"evaluations": 12' in capsys.readouterr().out


def _prints_outside_main(path: Path) -> list[int]:
    tree = ast.parse(path.read_text(), str(path))
    skip = set()
    for node in ast.walk(tree):      # `if __name__ == "__main__":` blocks are scripts, not the library
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
            skip.update(id(n) for n in ast.walk(node))
    return [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "print"
            and id(n) not in skip]


def test_the_library_logs_and_never_prints():
    library = [p for p in (ROOT / "warp_opt").rglob("*.py") if "cli" not in p.relative_to(ROOT / "warp_opt").parts]
    assert len(library) > 30
    offenders = {str(p.relative_to(ROOT)): lines for p in library if (lines := _prints_outside_main(p))}
    assert offenders == {}
    for name in ("optimize/loop.py", "optimize/callback.py", "optimize/parallel.py", "io/cgns.py"):
        assert "logging.getLogger(__name__)" in (ROOT / "warp_opt" / name).read_text()


@pytest.mark.slow
def test_on_a_terminal_a_progress_bar_with_the_rate_and_the_time_left(case, tmp_path):
    import fcntl
    import os
    import pty
    import struct
    import termios
    primary, secondary = pty.openpty()
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 200, 0, 0))   # wide: every column shown
    proc = subprocess.Popen([sys.executable, "-m", "warp_opt.cli", "optimize", str(case), "--pop", "4", "--gen", "2",
                             "--out", str(tmp_path / "run")], cwd=ROOT, stdin=secondary, stdout=secondary,
                            stderr=secondary, env={**os.environ, "TERM": "xterm"})
    os.close(secondary)
    chunks = []
    while True:
        try:
            data = os.read(primary, 65536)
        except OSError:            # the other side closed
            break
        if not data:
            break
        chunks.append(data)
    os.close(primary)
    assert proc.wait(timeout=300) == 0
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", b"".join(chunks).decode("utf-8", "replace"))
    assert "optimize logs" in text and "100%" in text and "left" in text
    assert re.search(r"generation 2 · 8 evaluations · \d+\.\d\d/s", text)
    assert not GENERATION.search(text)                       # the bar, not the log lines
    assert _generations((tmp_path / "run" / "run.log").read_text()) == [1, 2]
