"""Nothing lost, nothing crashes: one writer per run directory, resumes that refuse a damaged
store, bad input as exit 2 in one line with nothing left behind, SIGINT as exit 130, and an
output directory that holds only the current run's results (docs/reliability.md)."""
from __future__ import annotations

import json
import os
import re
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers.store import stored_rows
from test_problem import write_case

from warp_opt.cli import main
from warp_opt.errors import InputError
from warp_opt.optimize.loop import run_optimization
from warp_opt.optimize.problem import CascadeProblem
from warp_opt.optimize.store import DuplicateEvaluation, ResultStore, holds_evaluations
from warp_opt.util.lock import LOCK_FILE, DirectoryLocked, RunLock, holder_of
from warp_opt.util.outputs import MANIFEST

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, err, *words):
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("warp-opt: error:"), err
    for w in words:
        assert w in err, err


def files_under(path: Path) -> list[str]:
    return sorted(str(p.relative_to(path)) for p in path.rglob("*")) if path.exists() else []


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return write_case(tmp_path_factory.mktemp("rel"), name="rel")


class Holder:
    """Another process holding a directory's lock (as a running optimisation would)."""

    def __init__(self, directory):
        code = ("import sys; from warp_opt.util.lock import RunLock; RunLock(sys.argv[1]).acquire(); "
                "print('held', flush=True); sys.stdin.read()")
        self.proc = subprocess.Popen([sys.executable, "-c", code, str(directory)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=ENV)
        assert self.proc.stdout.readline().strip() == "held"

    def kill(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()

    def close(self):
        if self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(timeout=30)


# -- one writer per run directory ----------------------------------------------------------------
def test_a_locked_directory_refuses_optimize_sweep_and_resume_naming_the_holder(capsys, tmp_path, case):
    done = tmp_path / "done"
    assert run(capsys, "optimize", case, "--pop", 4, "--gen", 1, "--out", done)[0] == 0
    holder = Holder(done)
    try:
        for argv in (("optimize", case, "--resume", done), ("optimize", case, "--resume", done, "--rebuild"),
                     ("sweep", case, "--samples", 2, "--out", done)):
            code, out, err = run(capsys, *argv)
            if argv[0] == "sweep":       # a directory that holds a run is refused before its lock is asked
                assert_one_line_error(code, err, "already holds a run")
            else:
                assert_one_line_error(code, err, f"process {holder.proc.pid}", f"host {socket.gethostname()}")
        fresh = tmp_path / "fresh"
        held = Holder(fresh)
        try:
            for argv in (("optimize", case, "--pop", 4, "--gen", 1, "--out", fresh),
                         ("sweep", case, "--samples", 2, "--out", fresh)):
                code, out, err = run(capsys, *argv)
                assert_one_line_error(code, err, f"process {held.proc.pid}", "in use")
                assert files_under(fresh) == [LOCK_FILE]        # the refused run wrote nothing
        finally:
            held.close()
    finally:
        holder.close()
    with ResultStore(done) as store:
        assert store.count() == 4


def test_a_stale_lock_is_recognised_and_taken_over(capsys, tmp_path, case, caplog):
    out = tmp_path / "run"
    holder = Holder(out)
    pid = holder.proc.pid
    assert holder_of(out)["pid"] == pid
    holder.kill()                                   # SIGKILL: its run.lock stays, naming it
    assert json.loads((out / LOCK_FILE).read_text())["pid"] == pid
    assert holder_of(out) is None                    # ... but nobody holds it
    with caplog.at_level("INFO", logger="warp_opt.util.lock"):
        code, _, err = run(capsys, "optimize", case, "--pop", 4, "--gen", 1, "--out", out)
    assert code == 0, err
    assert f"taking over the lock of process {pid}" in caplog.text
    assert not (out / LOCK_FILE).exists()            # released at the end


def test_the_lock_is_reentrant_in_one_process_and_exclusive_across_processes(tmp_path):
    with RunLock(tmp_path / "d") as a, RunLock(tmp_path / "d"):
        assert holder_of(tmp_path / "d")["pid"] == os.getpid()
        assert a.path.is_file()
    assert not (tmp_path / "d").exists()             # made by the lock, empty: removed with it
    holder = Holder(tmp_path / "e")
    try:
        with pytest.raises(DirectoryLocked, match=f"process {holder.proc.pid}"):
            RunLock(tmp_path / "e").acquire()
    finally:
        holder.close()


def test_two_optimizations_started_together_into_one_directory(tmp_path, case):
    out = tmp_path / "shared"
    procs = {seed: subprocess.Popen([sys.executable, "-m", "warp_opt.cli", "optimize", str(case), "--pop", "6",
                                     "--gen", "2", "--seed", str(seed), "--out", str(out), "--json", "-q"],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
             for seed in (3, 4)}
    results = {seed: (p.wait(timeout=600), *p.communicate()) for seed, p in procs.items()}
    codes = sorted(code for code, _, _ in results.values())
    assert codes == [0, 2], results
    winner = next(seed for seed, (code, _, _) in results.items() if code == 0)
    loser = 7 - winner
    err = results[loser][2]
    assert err.count("\n") == 1 and ("in use by process" in err or "already holds a run" in err), err
    report = json.loads(results[winner][1])
    assert report["settings"]["seed"] == winner
    assert json.loads((out / "run.json").read_text())["settings"]["seed"] == winner
    with ResultStore(out) as store:
        records = store.records()
    assert len(records) == 12 and len({(r["generation"], r["index"]) for r in records}) == 12


def test_the_store_never_replaces_a_row(tmp_path):
    rec = {"x": [1.0], "F": [2.0], "G": [], "status": "ok", "valid": True, "reason": "", "feasible": True}
    with ResultStore(tmp_path) as store:
        store.add(1, 0, rec)
        with pytest.raises(DuplicateEvaluation, match="evaluation 0 of generation 1"):
            store.add(1, 0, {**rec, "F": [3.0]})
        assert store.count() == 1 and store.records()[0]["F"] == [2.0]


def test_the_store_takes_a_new_column_on_an_older_database(tmp_path, monkeypatch):
    import warp_opt.optimize.store as store_module
    rec = {"x": [1.0], "F": [2.0], "G": [], "status": "ok", "valid": True, "reason": "", "feasible": True}
    with ResultStore(tmp_path) as store:
        store.add(1, 0, rec)
    columns = store_module.row_columns
    monkeypatch.setattr(store_module, "row_columns", lambda r: {**columns(r), "cost": r.get("cost")})
    with ResultStore(tmp_path) as store:
        store.add(1, 1, {**rec, "cost": 2})
        assert store.count() == 2
    con = sqlite3.connect(tmp_path / "evaluations.sqlite")
    assert con.execute("SELECT idx, cost FROM evaluations ORDER BY idx").fetchall() == [(0, None), (1, 2)]
    con.close()


# -- resume -----------------------------------------------------------------------------------
def test_a_resume_with_a_missing_or_short_store_is_refused_unless_rebuild(capsys, tmp_path, case):
    out = tmp_path / "run"
    code, first, err = run(capsys, "optimize", case, "--pop", 4, "--gen", 2, "--seed", 2, "--out", out, "--json")
    assert code == 0, err
    F = json.loads(first)["F"]
    con = sqlite3.connect(out / "evaluations.sqlite")
    con.execute("DELETE FROM evaluations WHERE generation = 1 AND idx >= 2")
    con.commit()
    con.close()
    code, _, err = run(capsys, "optimize", case, "--resume", out)
    assert_one_line_error(code, err, "holds 6 evaluations", "counts 8", "--rebuild")
    for p in out.glob("evaluations.sqlite*"):
        p.unlink()
    code, _, err = run(capsys, "optimize", case, "--resume", out)
    assert_one_line_error(code, err, "is missing", "--rebuild")
    code, again, err = run(capsys, "optimize", case, "--resume", out, "--rebuild", "--json")
    assert code == 0, err
    report = json.loads(again)
    assert report["F"] == F and report["evaluations"] == 8 and report["computed"] == 8    # bit for bit
    code, _, err = run(capsys, "optimize", case, "--pop", 4, "--rebuild", "--out", tmp_path / "new")
    assert_one_line_error(code, err, "--rebuild goes with --resume")


def test_a_damaged_store_or_checkpoint_is_refused_and_rebuilt(capsys, tmp_path, case):
    out = tmp_path / "run"
    code, first, err = run(capsys, "optimize", case, "--pop", 4, "--gen", 2, "--seed", 5, "--out", out, "--json")
    assert code == 0, err
    F = json.loads(first)["F"]
    (out / "checkpoint.pkl").write_bytes(b"\x80\x05 truncated")
    code, _, err = run(capsys, "optimize", case, "--resume", out)
    assert_one_line_error(code, err, "checkpoint")
    (out / "evaluations.sqlite").write_bytes(b"SQLite format 3\x00" + bytes(range(256)) * 8)
    code, _, err = run(capsys, "optimize", case, "--resume", out)
    assert_one_line_error(code, err, "checkpoint")
    (out / "checkpoint.pkl").unlink()
    code, _, err = run(capsys, "optimize", case, "--resume", out)
    assert_one_line_error(code, err, "cannot be read", "--rebuild")
    code, again, err = run(capsys, "optimize", case, "--resume", out, "--rebuild", "--json")
    assert code == 0, err
    assert json.loads(again)["F"] == F and json.loads(again)["evaluations"] == 8
    aside = [p for p in out.glob("evaluations.sqlite.damaged-*") if not p.name.endswith(("-wal", "-shm"))]
    assert len(aside) == 1 and aside[0].read_bytes().startswith(b"SQLite format 3")   # kept aside, not deleted


# -- bad input: exit 2, one line, nothing left behind -----------------------------------------------
def test_bad_settings_through_the_api_write_nothing(tmp_path, case):
    problem = CascadeProblem(case)
    for kwargs, words in ((dict(pop_size=0), "pop_size"), (dict(generations=0), "generations"),
                          (dict(seed=-1), "seed"), (dict(seed=1.5), "seed"), (dict(algorithm="nosuch"), "algorithm"),
                          (dict(termination="n_gen:0"), "termination"), (dict(rebuild=True), "rebuild")):
        with pytest.raises(InputError, match=words):
            run_optimization(problem, tmp_path / "api", **kwargs)
        assert not (tmp_path / "api").exists()


def test_bad_api_arguments_of_the_run_layer_are_input_errors(tmp_path, case):
    from warp_opt.optimize.callback import RunStore
    from warp_opt.optimize.parallel import make_runner
    from warp_opt.optimize.sweep import run_sweep, sample_designs

    a_file = tmp_path / "a_file"
    a_file.write_text("mine")
    problem = CascadeProblem(case)
    calls = [(lambda: make_runner(workers="x").__enter__(), "--workers"),
             (lambda: sample_designs([0.0], [1.0], 2.5), "--samples"),
             (lambda: sample_designs([0.0], [1.0], 3, seed=-1), "--seed"),
             (lambda: run_sweep(problem, "3"), "--samples"),
             (lambda: ResultStore(a_file), "not a directory"),
             (lambda: ResultStore(a_file / "below"), "is a file"),
             (lambda: RunStore(a_file).attach(problem, None), "not a directory"),
             (lambda: run_optimization(problem, a_file, pop_size=2, generations=1), "not a directory")]
    for call, words in calls:
        with pytest.raises(InputError, match=words):
            call()
    assert a_file.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


@pytest.mark.parametrize("options, algorithm", [("n_partitions = -1", "nsga3"), ("eliminate_duplicates = 3", "nsga2")])
def test_pymoo_errors_are_reraised_naming_the_settings(tmp_path, options, algorithm):
    case = write_case(tmp_path, name="opts", extra=f"\n[optimization.options]\n{options}\n")
    with pytest.raises(InputError, match=f"pymoo refused the settings \\(algorithm = '{algorithm}'.*options"):
        run_optimization(CascadeProblem(case), tmp_path / "api", algorithm=algorithm, pop_size=4, generations=1)
    assert not (tmp_path / "api").exists() or holds_evaluations(tmp_path / "api")   # files stay only with results


def test_seed_minus_one_on_the_command_line_and_in_the_case(capsys, tmp_path, case):
    code, _, err = run(capsys, "optimize", case, "--seed", -1, "--out", tmp_path / "a")
    assert_one_line_error(code, err, "--seed", ">= 0")
    negative = tmp_path / "neg.toml"
    text = case.read_text()
    assert "\nseed = " in text
    negative.write_text(re.sub(r"^seed = .*$", "seed = -1", text, flags=re.M))
    code, _, err = run(capsys, "optimize", negative, "--out", tmp_path / "b")
    assert_one_line_error(code, err, "seed", "at least 0")
    code, _, err = run(capsys, "sweep", case, "--samples", 2, "--seed", -1, "--out", tmp_path / "c")
    assert_one_line_error(code, err, "--seed")
    assert files_under(tmp_path) == sorted(["neg.toml"])


def _read_only_dir(tmp_path) -> Path:
    """A directory no file can be made in: chmod 555, or for root (whom that does not stop) /proc."""
    if os.geteuid() == 0:
        return Path("/proc")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    return d


@pytest.mark.parametrize("command", ["case", "optimize", "sweep", "evaluate", "bench", "morph"])
def test_output_paths_are_checked_before_any_work(capsys, tmp_path, case, command, monkeypatch):
    import warp_opt.cases
    from conftest import NACA

    def no_work(*a, **k):
        raise AssertionError("the command started its work before checking --out")

    monkeypatch.setattr(warp_opt.cases, "load_case", no_work)
    target = {"morph": NACA}.get(command, case)
    extra = {"sweep": ("--samples", 2), "bench": ()}.get(command, ())
    head = ("bench",) if command == "bench" else (command, target)
    a_file = tmp_path / "a_file.txt"
    a_file.write_text("mine")
    ro = _read_only_dir(tmp_path)
    targets = [ro / "sub" / ("out.msh" if command == "morph" else "out"), a_file / "below"]
    if command != "morph":
        targets.append(a_file)
    else:
        targets.append(tmp_path)                        # a directory where a file is wanted
    for out in targets:
        code, _, err = run(capsys, *head, *extra, "--out", out)
        assert_one_line_error(code, err, "--out")
    assert a_file.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["a_file.txt"] + (["ro"] if ro.parent == tmp_path else []))


def test_case_files_that_are_not_text_or_not_files(capsys, tmp_path):
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(b'[case]\nname = "caf\xe9"\n')
    code, _, err = run(capsys, "case", latin1)
    assert_one_line_error(code, err, "latin1.toml", "not UTF-8")
    code, _, err = run(capsys, "case", tmp_path)
    assert_one_line_error(code, err, "is a directory")
    code, _, err = run(capsys, "optimize", tmp_path / "nothere.toml")
    assert_one_line_error(code, err, "no such file")


@pytest.mark.parametrize("edit, words", [
    ({"n_points = 300": "n_points = -5"}, "[mesh] n_points"),
    ({"n_points = 300": "n_points = 12"}, "n_points / size"),
    ({"min_quality = 0.01": "min_quality = 2.0"}, "[case] min_quality: must be in (0, 1]"),
    ({"min_quality = 0.01": "min_quality = 0.0"}, "[case] min_quality"),
    ({"min_quality = 0.01": "min_quality = 0.01\nmin_relative_quality = 1.5"}, "min_relative_quality"),
    ({"growth = 1.15": "growth = 0.5"}, "[mesh] growth"),
])
def test_keys_with_a_range_are_checked_not_clamped(capsys, tmp_path, case, edit, words):
    text = case.read_text()
    for old, new in edit.items():
        assert old in text
        text = text.replace(old, new, 1)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    code, _, err = run(capsys, "case", bad, "--out", tmp_path / "out")
    assert_one_line_error(code, err, words)
    assert not (tmp_path / "out").exists()


def test_min_quality_on_the_command_line_is_checked(capsys, tmp_path):
    from conftest import NACA
    for flag, value in (("--min-quality", 2), ("--min-quality", 0), ("--min-relative-quality", -1)):
        code, _, err = run(capsys, "morph", NACA, "--translate", "airfoil", 0.0, 0.0, flag, value)
        assert_one_line_error(code, err, flag, "(0, 1]")


def test_warnings_are_never_printed_raw(capsys, tmp_path):
    from conftest import NACA
    text = NACA.read_text().splitlines()
    for i, line in enumerate(text):              # the first point's coordinates overflow float64
        if line.startswith("NPOIN"):
            parts = text[i + 1].split()
            text[i + 1] = " ".join(["1e309", "-1e309", *parts[2:]])
            break
    bad = tmp_path / "overflow.su2"
    bad.write_text("\n".join(text) + "\n")
    code, _, err = run(capsys, "morph", bad, "--out", tmp_path / "o.su2")
    assert_one_line_error(code, err)
    empty = tmp_path / "empty.dat"
    empty.write_text("")
    code, _, err = run(capsys, "morph", NACA, "--boundary-file", "airfoil", empty, "--out", tmp_path / "o.su2")
    assert_one_line_error(code, err)
    assert "Warning" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.dat", "overflow.su2"]


# -- an output directory holds only the current run's results ----------------------------------------
def test_a_new_run_removes_only_the_previous_runs_files(capsys, tmp_path):
    good = write_case(tmp_path, name="good", mode="fixed")
    out = tmp_path / "out"
    code, _, err = run(capsys, "case", ROOT / "cases" / "paper_fixed.toml", "--size", 3, "--out", out)
    assert code == 0, err
    assert (out / "final.msh").is_file() and (out / MANIFEST).is_file()
    (out / "mine.txt").write_text("the user's")
    (out / "initial.msh.bak").write_text("the user's too")
    failing = tmp_path / "failing.toml"
    failing.write_text((ROOT / "cases" / "paper_fixed.toml").read_text().replace("target_gap = 0.10",
                                                                                 "target_gap = 0.0005"))
    code, _, err = run(capsys, "case", failing, "--size", 3, "--out", out)
    assert code == 1, err
    names = sorted(p.name for p in out.iterdir())
    assert "final.msh" not in names                       # the stale mesh of the run before is gone
    assert {"initial.msh", "mine.txt", "initial.msh.bak", MANIFEST} <= set(names)
    assert "final.msh" not in json.loads((out / MANIFEST).read_text())["files"]
    # a bad input into the same directory changes nothing there
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("n_points = 300", "n_points = -5"))
    code, _, err = run(capsys, "case", bad, "--out", out)
    assert_one_line_error(code, err, "n_points")
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before


def test_run_case_through_the_api_leaves_only_its_run(tmp_path):
    from warp_opt.cases import load_case
    from warp_opt.cases.run import run_case

    out = tmp_path / "out"
    good = load_case(ROOT / "cases" / "paper_fixed.toml")
    good.tables["mesh"]["size"] = 3.0
    assert run_case(good, out, figures=False)["valid"]
    (out / "mine.txt").write_text("the user's")
    failing = tmp_path / "failing.toml"
    failing.write_text((ROOT / "cases" / "paper_fixed.toml").read_text().replace("target_gap = 0.10",
                                                                                 "target_gap = 0.0005"))
    bad = load_case(failing)
    bad.tables["mesh"]["size"] = 3.0
    assert not run_case(bad, out, figures=False)["valid"]
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "initial.msh", "mine.txt"]
    with pytest.raises(InputError, match="not a directory"):
        run_case(good, out / "mine.txt")


def test_a_manifest_never_reaches_outside_its_directory(capsys, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    (out / MANIFEST).write_text(json.dumps({"files": ["../victim.txt", str(victim)]}))
    code, _, err = run(capsys, "case", ROOT / "cases" / "paper_fixed.toml", "--size", 3, "--out", out)
    assert code == 0, err
    assert victim.read_text() == "keep"


# -- SIGINT ---------------------------------------------------------------------------------------
def _interrupt_after(seconds: float, case, out, signum=signal.SIGINT) -> tuple[int, str]:
    p = subprocess.Popen([sys.executable, "-m", "warp_opt.cli", "optimize", str(case), "--pop", "4", "--gen", "2",
                          "--out", str(out), "-q"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         env=ENV)
    time.sleep(seconds)
    p.send_signal(signum)
    return p.wait(timeout=120), p.communicate()[1]


def _wrapped_interrupt():
    """What numba's dispatcher raises when the stop handler's KeyboardInterrupt lands in Python code it
    runs (a compiled function loaded from its cache): a SystemError caused by the interrupt."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as stop:
        raise SystemError("CPUDispatcher(<function calibrate>) returned a result with an exception set") from stop


def test_a_stop_that_numba_wrapped_is_found_in_the_chain():
    from warp_opt.errors import interruption
    with pytest.raises(SystemError) as e:
        _wrapped_interrupt()
    assert isinstance(interruption(e.value), KeyboardInterrupt)
    try:
        try:
            _wrapped_interrupt()
        except SystemError:
            raise RuntimeError("a clean-up that failed on the way out")   # the stop two links down
    except RuntimeError as outer:
        assert isinstance(interruption(outer), KeyboardInterrupt)
    assert interruption(SystemError("a bug")) is None and interruption(ValueError()) is None


def test_a_wrapped_stop_inside_a_design_stops_the_run_instead_of_recording_an_error(tmp_path, monkeypatch):
    p = CascadeProblem(write_case(tmp_path))
    p.prepare()
    monkeypatch.setattr(type(p.context.morpher), "morph", lambda *a, **k: _wrapped_interrupt())
    with pytest.raises(KeyboardInterrupt):
        p.evaluate_design(0.5 * (p.xl + p.xu))


def test_a_wrapped_stop_in_a_command_is_exit_130_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("warp_opt.cases.run.run_case", lambda *a, **k: _wrapped_interrupt())
    code = main(["case", str(write_case(tmp_path)), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 130 and err.strip().splitlines() == ["warp-opt: interrupted"], err
    assert not (tmp_path / "out").exists()


def test_sigint_during_the_imports_is_exit_130_in_one_line(tmp_path, case):
    # 0.4 s: past the interpreter's own start, inside warp-opt's imports on any machine this runs on
    code, err = _interrupt_after(0.4, case, tmp_path / "run")
    if code == 0:
        pytest.skip("the run ended before the signal")
    assert code == 130 and err.strip().splitlines()[-1] == "warp-opt: interrupted", err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "run").exists()


@pytest.fixture(scope="module")
def run_seconds(case, tmp_path_factory) -> float:
    """The wall time of the uninterrupted run that _interrupt_after starts, on this machine."""
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "warp_opt.cli", "optimize", str(case), "--pop", "4", "--gen", "2",
                        "--out", str(tmp_path_factory.mktemp("whole") / "run"), "-q"], capture_output=True, text=True,
                       env=ENV, timeout=300)
    assert p.returncode == 0, p.stderr
    return time.perf_counter() - t


@pytest.mark.slow
@pytest.mark.parametrize("fraction", [0.15, 0.25, 0.35, 0.45, 0.55, 0.62, 0.7])
def test_sigint_at_any_time_is_exit_130(tmp_path, case, run_seconds, fraction):
    # moments through the run as this machine runs it, from the imports to the report (its last
    # quarter is mostly the interpreter's exit)
    code, err = _interrupt_after(fraction * run_seconds, case, tmp_path / "run")
    if code == 0:
        pytest.skip("the run ended before the signal")
    assert code == 130 and err.strip().splitlines()[-1] == "warp-opt: interrupted", err
    assert "Traceback" not in err
    out = tmp_path / "run"
    if out.exists() and (out / "run.json").exists():            # interrupted mid-run: it resumes
        p = subprocess.run([sys.executable, "-m", "warp_opt.cli", "optimize", str(case), "--resume", str(out),
                            "--json", "-q"], capture_output=True, text=True, env=ENV, timeout=300)
        assert p.returncode == 0, p.stderr
        assert json.loads(p.stdout)["evaluations"] == 8


# -- SIGTERM (a batch scheduler's time limit) ----------------------------------------------------
@pytest.mark.parametrize("seconds", [0.4])      # during the imports; mid-run: the test below
def test_sigterm_unwinds_like_sigint_with_exit_143_and_the_run_resumes(tmp_path, case, seconds):
    out = tmp_path / "run"
    code, err = _interrupt_after(seconds, case, out, signal.SIGTERM)
    if code == 0:
        pytest.skip("the run ended before the signal")
    assert code == 143 and err.strip().splitlines()[-1] == "warp-opt: terminated", err
    assert "Traceback" not in err
    if (out / "run.json").exists():            # terminated mid-run: what was stored stays, and it resumes
        p = subprocess.run([sys.executable, "-m", "warp_opt.cli", "optimize", str(case), "--resume", str(out),
                            "--json", "-q"], capture_output=True, text=True, env=ENV, timeout=300)
        assert p.returncode == 0, p.stderr
        assert json.loads(p.stdout)["evaluations"] == 8


SLOW_SOLVER = ROOT / "tests" / "helpers" / "slow_solver.py"


@pytest.mark.parametrize("signum, code, line", [(signal.SIGTERM, 143, "warp-opt: terminated"),
                                                (signal.SIGINT, 130, "warp-opt: interrupted")])
def test_a_stop_mid_run_kills_the_users_solver_keeps_what_was_stored_and_resumes(tmp_path, signum, code, line):
    evaluator = (f'[evaluator]\nname = "command"\ncommand = "{sys.executable} {SLOW_SOLVER} {{design}} {{out}} 1.0"\n'
                 f'objectives = ["a", "b"]\n')
    path = write_case(tmp_path, name="stopped", objectives='["a", "b"]', evaluator=evaluator)
    path.write_text(re.sub(r"^constraints = .*$", "", path.read_text(), flags=re.M))    # the solver has none
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "warp_opt.cli", "optimize", str(path), "--pop", "4", "--gen", "2",
                          "--seed", "3", "--out", str(out), "-q"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True, env=ENV)
    deadline = time.monotonic() + 120
    while stored_rows(out / "evaluations.sqlite") < 2 and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert p.poll() is None, "the run ended before the signal"
    p.send_signal(signum)
    assert p.wait(timeout=60) == code
    err = p.communicate()[1]
    assert err.strip().splitlines()[-1] == line and "Traceback" not in err, err
    kept = stored_rows(out / "evaluations.sqlite")
    assert 2 <= kept < 8
    time.sleep(0.3)
    running = subprocess.run(["pgrep", "-f", str(SLOW_SOLVER)], capture_output=True, text=True).stdout.split()
    assert not running, f"the user's solver outlived the run: {running}"
    r = subprocess.run([sys.executable, "-m", "warp_opt.cli", "optimize", str(path), "--resume", str(out),
                        "--json", "-q"], capture_output=True, text=True, env=ENV, timeout=300)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["evaluations"] == 8 and report["computed"] == 8 - kept, report
