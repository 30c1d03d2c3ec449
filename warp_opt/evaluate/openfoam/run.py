"""Running OpenFOAM utilities and simpleFoam: environment, timeouts, the live convergence monitor.

simpleFoam runs as one process in its own process group, its threads bounded
(``OMP_NUM_THREADS=1``).  Its log is read line by line as it runs: per SIMPLE iteration the
initial residual of every solved field and the flux-weighted inlet and outlet averages the
controlDict's function objects print.  When :class:`Convergence` holds, the monitor creates
the case's ``stop`` file, which the ``abort`` function object turns into "write now and
end"; when the run diverges the process group is killed.
"""
from __future__ import annotations

import functools
import math
import os
import re
import shutil
import signal
import subprocess
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from warp_opt.errors import InputError
from warp_opt.evaluate import EvaluationError
from warp_opt.util.children import dies_with_caller

INSTALL_HINT = ("OpenFOAM is not installed (no simpleFoam on PATH): install it with "
                "'apt-get install openfoam' (Debian/Ubuntu, OpenFOAM v1912)")
DEFAULT_PROJECT_DIR = "/usr/share/openfoam"


class OpenFOAMMissing(InputError):
    """OpenFOAM's executables are not found: bad input for this machine, exit status 2."""


def openfoam_env() -> dict:
    """The environment OpenFOAM's tools need; threads bounded to one."""
    env = dict(os.environ)
    if "WM_PROJECT_DIR" not in env and os.path.isdir(DEFAULT_PROJECT_DIR):
        env["WM_PROJECT_DIR"] = DEFAULT_PROJECT_DIR
    if "FOAM_ETC" not in env and "WM_PROJECT_DIR" in env:
        env["FOAM_ETC"] = os.path.join(env["WM_PROJECT_DIR"], "etc")
    env["OMP_NUM_THREADS"] = "1"
    env["FOAM_SIGFPE"] = "true"          # a NaN stops the run at once (a crash, not garbage)
    env.pop("FOAM_SETNAN", None)
    return env


def find_tool(name: str) -> str:
    """Path of an OpenFOAM executable, or OpenFOAMMissing with the install hint."""
    path = shutil.which(name)
    if path is None:
        raise OpenFOAMMissing(INSTALL_HINT if name == "simpleFoam" else
                              f"OpenFOAM's {name} is not on PATH: {INSTALL_HINT.split(': ', 1)[1]}")
    return path


def available() -> bool:
    """Whether simpleFoam and checkMesh are installed."""
    return shutil.which("simpleFoam") is not None and shutil.which("checkMesh") is not None


def run_tool(args: list, case_dir, timeout: float, log_name: str) -> str:
    """Run a utility to completion (own process group, killed on timeout); its output."""
    log = Path(case_dir) / log_name
    with open(log, "w") as out:
        proc = subprocess.Popen(dies_with_caller([find_tool(args[0]), *args[1:]]), cwd=case_dir, stdout=out,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=openfoam_env(), process_group=0)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill(proc)
            raise EvaluationError(f"{args[0]} timed out after {timeout:g} s (case {case_dir})") from None
    text = log.read_text(errors="replace")
    if proc.returncode != 0:
        raise EvaluationError(f"{args[0]} failed (exit status {proc.returncode}): {_fatal(text)} (case {case_dir})")
    return text


def _kill(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def _fatal(text: str) -> str:
    """The first line of OpenFOAM's FATAL ERROR message, or the log's last line."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for i, ln in enumerate(lines):
        if "FATAL" in ln or "Floating point exception" in ln or "sigFpe" in ln:
            nxt = lines[i + 1] if i + 1 < len(lines) and "FATAL" in ln else ""
            return (ln + (" " + nxt if nxt else ""))[:240]
    return (lines[-1] if lines else "no output")[:240]


@dataclass
class CheckMesh:
    ok: bool
    non_orthogonality_max: float
    non_orthogonality_mean: float
    skewness_max: float
    failed: str = ""

    def as_dict(self) -> dict:
        return {"ok": self.ok, "non_orthogonality_max": self.non_orthogonality_max,
                "non_orthogonality_mean": self.non_orthogonality_mean, "skewness_max": self.skewness_max}


_FLOAT = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"   # a number, not what follows it ("20.48,")
_NON_ORTHO = re.compile(r"non-orthogonality\s+Max:\s*" + _FLOAT + r"\s+average:\s*" + _FLOAT)
_SKEW = re.compile(r"Max skewness\s*=\s*" + _FLOAT)
_FAILED = re.compile(r"^\s*Failed\s+(\d+)\s+mesh checks", re.M)


def parse_check_mesh(text: str) -> CheckMesh:
    """checkMesh's verdict from its output: ``Mesh OK.`` or ``Failed N mesh checks.``, the ``***``
    lines as the reason; non-orthogonality and skewness where printed (NaN where not: other
    versions and a cut-off output lose lines, not the verdict)."""
    m = _NON_ORTHO.search(text)
    s = _SKEW.search(text)
    reasons = [ln.strip().lstrip("*").strip() for ln in text.splitlines() if ln.strip().startswith("***")]
    failed = _FAILED.search(text)
    ok = re.search(r"^\s*Mesh OK\.", text, re.M) is not None and failed is None and not reasons
    reason = "; ".join(reasons)
    if not ok and not reason:
        reason = failed.group(0).strip() if failed else "checkMesh printed no verdict (neither 'Mesh OK.' nor " \
                                                        "'Failed N mesh checks.')"
    return CheckMesh(ok, float(m.group(1)) if m else math.nan, float(m.group(2)) if m else math.nan,
                     float(s.group(1)) if s else math.nan, reason[:400])


def check_mesh(case_dir, timeout: float = 120.0) -> CheckMesh:
    """Run checkMesh on the case's polyMesh; its verdict, non-orthogonality and skewness."""
    text = run_tool(["checkMesh", "-case", str(Path(case_dir).resolve()), "-constant", "-noFunctionObjects"], case_dir, timeout,
                    "log.checkMesh")
    return parse_check_mesh(text)


@functools.lru_cache(maxsize=1)
def openfoam_version() -> str:
    """The installed OpenFOAM's version and build (``simpleFoam -help``'s ``Using:`` and ``Build:``
    lines), or "" when it cannot be read."""
    try:
        out = subprocess.run([find_tool("simpleFoam"), "-help"], capture_output=True, text=True, timeout=60,
                             env=openfoam_env(), stdin=subprocess.DEVNULL).stdout
    except (OSError, subprocess.SubprocessError, InputError):
        return ""
    return " ".join(ln.strip() for ln in out.splitlines() if ln.startswith(("Using:", "Build:")))


# -- the live monitor --------------------------------------------------------------------------
_TIME = re.compile(r"^Time = (\d+)\s*$")
_RESIDUAL = re.compile(r"Solving for (\w+), Initial residual = ([^,]+), Final residual = ([^,]+), No Iterations (\d+)")
_AVERAGE = re.compile(r"^\s*(weightedAverage|areaAverage)\((\w+)\) of (\w+) = (.+?)\s*$")
_BUILD = re.compile(r"^Build\s*:\s*OPENFOAM=(\d+)")


def _number(text: str):
    text = text.strip()
    if text.startswith("("):
        return tuple(float(v) for v in text.strip("()").split())
    return float(text)


@dataclass
class Convergence:
    """Converged = every solved field's initial residual below ``residual`` at the last iteration
    AND, over the last ``window`` iterations, the loss within ``loss_rel`` of itself (relative, with
    the floor ``loss_abs``), the outlet angle within ``angle`` deg and the pressure rise within
    ``pressure_rise`` (max - min over the window)."""

    residual: float = 3.0e-4
    window: int = 20
    loss_rel: float = 5.0e-3
    loss_abs: float = 2.0e-5
    angle: float = 0.05
    pressure_rise: float = 2.0e-3
    diverged_residual: float = 10.0   # any initial residual above this after ``min_iterations``
    min_iterations: int = 20
    #: > 0: also, over this many iterations, each objective's projected remaining change within its
    #: tolerance (:meth:`Monitor.projected`); 0: the spread over ``window`` alone
    drift_window: int = 0
    #: the longest convergence time the projection assumes, in multiples of ``drift_window`` (a
    #: residual that no longer falls)
    drift_cap: float = 10.0
    #: the shortest convergence time the projection assumes (iterations): the base design's, whose
    #: long strict run measures the slowest mode that a design's short, noisy residuals understate
    drift_tau_min: float = 0.0

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        if not self.drift_window:      # the criterion without the projection keeps its signature
            d.pop("drift_window")
            d.pop("drift_cap")
        d.pop("drift_tau_min")         # a measured property of the base design, not a setting
        return d


@dataclass
class Iteration:
    number: int
    residuals: dict
    loss: float
    outlet_angle: float
    pressure_rise: float


def objectives_of(averages: dict, dynamic_head: float) -> tuple[float, float, float]:
    """(loss, outlet angle deg, pressure-rise coefficient) from one iteration's patch averages."""
    u = averages.get(("weightedAverage", "outlet", "U"))
    p0i, p0o = averages.get(("weightedAverage", "inlet", "p0")), averages.get(("weightedAverage", "outlet", "p0"))
    pi, po = averages.get(("areaAverage", "inlet", "p")), averages.get(("areaAverage", "outlet", "p"))
    if None in (u, p0i, p0o, pi, po):
        return math.nan, math.nan, math.nan
    return ((p0i - p0o) / dynamic_head, math.degrees(math.atan2(u[1], u[0])), (po - pi) / dynamic_head)


@dataclass
class History:
    """What the monitor read from the log."""

    iterations: list = field(default_factory=list)     # Iteration per completed SIMPLE iteration
    version: str = ""
    lines: deque = field(default_factory=lambda: deque(maxlen=40))

    @property
    def last(self) -> Iteration | None:
        return self.iterations[-1] if self.iterations else None


class Monitor:
    """Feeds on the log's lines; decides converged / diverged after every iteration."""

    def __init__(self, criterion: Convergence, fields: tuple, dynamic_head: float = 0.5):
        self.criterion = criterion
        self.fields = fields
        self.dynamic_head = dynamic_head
        self.history = History()
        self._time = None
        self._residuals: dict = {}
        self._averages: dict = {}
        self.converged = False
        self.diverged = ""

    def feed(self, line: str) -> None:
        self.history.lines.append(line.rstrip())
        m = _TIME.match(line)
        if m:
            self._close()
            self._time = int(m.group(1))
            return
        if line.startswith("End"):
            self._close()
            return
        m = _RESIDUAL.search(line)
        if m and self._time is not None:
            name = m.group(1)
            self._residuals.setdefault(name, float(m.group(2)))  # the first solve of the iteration
            return
        m = _AVERAGE.match(line)
        if m and self._time is not None:
            try:
                self._averages[(m.group(1), m.group(2), m.group(3))] = _number(m.group(4))
            except ValueError:
                self._averages[(m.group(1), m.group(2), m.group(3))] = math.nan
            return
        m = _BUILD.match(line)
        if m:
            self.history.version = "v" + m.group(1)

    def _close(self) -> None:
        if self._time is None or not self._residuals:
            return
        loss, angle, rise = objectives_of(self._averages, self.dynamic_head)
        it = Iteration(self._time, dict(self._residuals), loss, angle, rise)
        self.history.iterations.append(it)
        self._time, self._residuals, self._averages = None, {}, {}
        self._judge(it)

    def _judge(self, it: Iteration) -> None:
        c = self.criterion
        values = [*it.residuals.values(), it.loss, it.outlet_angle, it.pressure_rise]
        if not all(math.isfinite(v) for v in values):
            self.diverged = f"non-finite residual or objective at iteration {it.number}"
            return
        if it.number >= c.min_iterations and max(it.residuals.values()) > c.diverged_residual:
            worst = max(it.residuals, key=it.residuals.get)
            self.diverged = f"the {worst} residual reached {it.residuals[worst]:.3g} at iteration {it.number}"
            return
        if not self.converged:         # once converged, the run's last (stopping) iterations do not undo it
            self.converged = self.settled()

    def residuals_met(self) -> bool:
        last = self.history.last
        return last is not None and all(last.residuals.get(f, math.inf) <= self.criterion.residual
                                        for f in self.fields)

    def spread(self) -> dict | None:
        """max - min of each objective over the window (None until the window is full)."""
        c = self.criterion
        its = self.history.iterations
        if len(its) < c.window:
            return None
        w = its[-c.window:]
        span = lambda vals: max(vals) - min(vals)  # noqa: E731
        return {"loss": span([i.loss for i in w]), "outlet_angle": span([i.outlet_angle for i in w]),
                "pressure_rise": span([i.pressure_rise for i in w])}

    def projected(self) -> dict | None:
        """Each objective's projected remaining change, ``tau |d objective / d iteration|``, over the
        last ``drift_window`` iterations (least-squares slopes), with ``tau`` the iterations in which
        the largest initial residual falls by e (its logarithm's slope, capped at ``drift_cap``
        windows, at least ``drift_tau_min``).  SIMPLE's slowest mode sets both: where it decays by a few per cent per iteration
        the objectives drift by far more than their spread over a short window.  None until the
        window is full or when the projection is off."""
        c = self.criterion
        its = self.history.iterations
        if not c.drift_window or len(its) < c.drift_window:
            return None
        w = its[-c.drift_window:]
        n = np.array([i.number for i in w], float)
        n -= n.mean()
        slope = lambda vals: float(np.dot(n, np.asarray(vals, float)) / np.dot(n, n))  # noqa: E731
        worst = [max(i.residuals.get(f, 0.0) for f in self.fields) for i in w]
        rate = -slope(np.log(np.maximum(worst, 1e-300)))
        cap = c.drift_cap * c.drift_window
        tau = max(cap if rate <= 1.0 / cap else 1.0 / rate, min(c.drift_tau_min, cap))
        return {"tau": tau, "loss": tau * abs(slope([i.loss for i in w])),
                "outlet_angle": tau * abs(slope([i.outlet_angle for i in w])),
                "pressure_rise": tau * abs(slope([i.pressure_rise for i in w]))}

    def settled(self) -> bool:
        c = self.criterion
        s = self.spread()
        if s is None or not self.residuals_met():
            return False
        loss = abs(self.history.last.loss)
        if not (s["loss"] <= max(c.loss_rel * loss, c.loss_abs) and s["outlet_angle"] <= c.angle
                and s["pressure_rise"] <= c.pressure_rise):
            return False
        if not c.drift_window:
            return True
        d = self.projected()
        return d is not None and d["loss"] <= max(c.loss_rel * loss, c.loss_abs) and \
            d["outlet_angle"] <= c.angle and d["pressure_rise"] <= c.pressure_rise

    def why_not(self) -> str:
        """Why the run has not converged, in words."""
        last = self.history.last
        if last is None:
            return "no iteration completed"
        bad = {f: last.residuals.get(f, math.inf) for f in self.fields
               if last.residuals.get(f, math.inf) > self.criterion.residual}
        parts = []
        if bad:
            parts.append("residuals above " + f"{self.criterion.residual:g}: "
                         + ", ".join(f"{k} {v:.2g}" for k, v in bad.items()))
        s = self.spread()
        if s is not None:
            parts.append(f"over the last {self.criterion.window} iterations the loss moved by {s['loss']:.3g}, "
                         f"the outlet angle by {s['outlet_angle']:.3g} deg")
        d = self.projected()
        if d is not None:
            parts.append(f"projected remaining change (convergence time {d['tau']:.0f} iterations): loss "
                         f"{d['loss']:.3g}, outlet angle {d['outlet_angle']:.3g} deg")
        return "; ".join(parts) or "the objectives have not settled"


@dataclass
class RunResult:
    iterations: int
    converged: bool
    history: History
    seconds: float
    reason: str = ""


def run_solver(case_dir, criterion: Convergence, fields: tuple, max_iterations: int, timeout: float,
               dynamic_head: float = 0.5, application: str = "simpleFoam") -> RunResult:
    """Run the solver on ``case_dir`` until converged (stop file), diverged (killed), crashed,
    the iteration limit or the timeout.  Never raises for a failed run: see ``RunResult.reason``
    (empty when converged); raises OpenFOAMMissing when the solver is not installed."""
    # absolute: the solver runs in the case directory, where a relative -case would not resolve
    case_dir = Path(case_dir).resolve()
    exe = find_tool(application)
    stop = case_dir / "stop"
    stop.unlink(missing_ok=True)
    monitor = Monitor(criterion, fields, dynamic_head)
    t0 = time.perf_counter()
    log = open(case_dir / f"log.{application}", "w")
    proc = subprocess.Popen(dies_with_caller([exe, "-case", str(case_dir)]), cwd=case_dir, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=openfoam_env(),
                            process_group=0, text=True, bufsize=1)
    timed_out = []
    timer = threading.Timer(timeout, lambda: (timed_out.append(True), _kill_quietly(proc)))
    timer.daemon = True
    timer.start()
    reason = ""
    try:
        for line in proc.stdout:
            log.write(line)
            monitor.feed(line)
            if monitor.diverged:
                _kill(proc)
                reason = f"diverged: {monitor.diverged}"
                break
            if monitor.converged and not stop.exists():
                stop.touch()
        proc.wait()
    except BaseException:
        # interrupted (SIGINT, a worker's cancellation): the solver is in its own process group and
        # would run on to its iteration limit
        _kill(proc)
        raise
    finally:
        timer.cancel()
        log.close()
        stop.unlink(missing_ok=True)
    seconds = time.perf_counter() - t0
    history = monitor.history
    n = history.last.number if history.last else 0
    if reason:
        return RunResult(n, False, history, seconds, reason)
    if timed_out:
        return RunResult(n, False, history, seconds, f"timed out after {timeout:g} s at iteration {n}")
    if proc.returncode != 0:
        text = "\n".join(history.lines)
        # a SIGFPE's stack trace outgrows the kept lines: the signal itself says it too
        fpe = proc.returncode == -signal.SIGFPE or "sigFpe" in text or "Floating point" in text
        what = "crashed (floating point exception: diverged)" if fpe else f"failed (exit status {proc.returncode})"
        return RunResult(n, False, history, seconds, f"{application} {what} at iteration {n}: {_fatal(text)}")
    if not monitor.converged:
        monitor.converged = monitor.settled()
    if not monitor.converged:
        return RunResult(n, False, history, seconds,
                         f"not converged after {n} iterations (limit {max_iterations}): {monitor.why_not()}")
    return RunResult(n, True, history, seconds)


def _kill_quietly(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
