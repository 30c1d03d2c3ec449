"""A solver started by the library does not outlive its caller, however the caller ends."""
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from warp_opt.util.children import dies_with_caller

ROOT = Path(__file__).resolve().parents[1]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead: only its parent's wait is missing
    stat = Path(f"/proc/{pid}/stat")
    return stat.is_file() and stat.read_text().split(") ")[-1][:1] != "Z"


def test_without_setpriv_the_command_is_unchanged(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert dies_with_caller(["simpleFoam", "-case", "x"]) == ["simpleFoam", "-case", "x"]


@pytest.mark.skipif(shutil.which("setpriv") is None, reason="util-linux's setpriv is not installed")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_solver_dies_with_a_caller_killed_without_its_clean_up(tmp_path, sig):
    """A library caller (no signal handler) killed while a solver runs in its own process group."""
    pidfile = tmp_path / "pid"
    tool = tmp_path / "fakeFoam"
    tool.write_text(f"#!/bin/sh\necho $$ > {pidfile}\nexec sleep 60\n")
    tool.chmod(0o755)
    code = ("from warp_opt.evaluate.openfoam.run import run_tool\n"
            f"run_tool(['fakeFoam'], {str(tmp_path)!r}, 120.0, 'log.fake')\n")
    env = dict(os.environ, PATH=f"{tmp_path}{os.pathsep}{os.environ['PATH']}", PYTHONPATH=str(ROOT))
    caller = subprocess.Popen([sys.executable, "-c", code], env=env)
    deadline = time.monotonic() + 60
    while not (pidfile.is_file() and pidfile.read_text().strip()) and time.monotonic() < deadline:
        time.sleep(0.05)
    solver = int(pidfile.read_text())
    assert _alive(solver)
    caller.send_signal(sig)
    caller.wait(timeout=30)
    deadline = time.monotonic() + 10
    while _alive(solver) and time.monotonic() < deadline:
        time.sleep(0.05)
    alive = _alive(solver)
    if alive:
        os.kill(solver, signal.SIGKILL)
    assert not alive, "the solver outlived its caller"
