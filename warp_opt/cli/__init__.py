"""The ``warp-opt`` command line: one module per subcommand, ``main(argv=None) -> int``.

Exit status: 0 success, 1 the morph (or design) could not reach a valid mesh (or a sweep
met an invalid mesh), 2 bad input (one line on stderr, no traceback, no output file left
behind; a lost Dask scheduler too, the run's stored evaluations kept), 3 an internal error,
out of memory included (one line naming the file that holds the traceback: the run's
run.log, or a file in the temporary directory), 130 interrupted (SIGINT at any moment,
imports included: one line), 143 terminated (SIGTERM, as a batch scheduler sends at its time
limit: the same clean-up as SIGINT).  docs/reliability.md lists the guarantees and their tests.

This module imports nothing heavy at its top: the console script's entry installs the
SIGINT handler before numpy, scipy or pymoo load.  Nothing imports this package: it is the
top layer.
"""
from __future__ import annotations

import os
import signal
import sys

INTERRUPTED = "warp-opt: interrupted"
TERMINATED = "warp-opt: terminated"
#: the signals a command unwinds on, its exit status and its one line for each
STOPS = {signal.SIGINT: (130, INTERRUPTED), signal.SIGTERM: (143, TERMINATED)}
_received: list[int] = []        # the first stopping signal, once one has come


def _on_stop(signum, frame):
    """The first SIGINT or SIGTERM unwinds the command (its clean-up runs, an OpenFOAM solver in
    its own process group included: stored results stay); another one, during that clean-up,
    ends the process at once."""
    _received.append(signum)
    for s in STOPS:
        signal.signal(s, _again)
    raise KeyboardInterrupt


def _again(signum, frame):
    code, line = STOPS[_received[0] if _received else signum]
    os.write(2, (line + "\n").encode())
    os._exit(code)


def _install_stops() -> None:
    import threading
    if threading.current_thread() is not threading.main_thread():
        return
    _received.clear()
    for s in STOPS:
        # a signal the parent ignores (SIGINT for a background job of a script) stays ignored, as
        # Python does; a handler a host program installed is its own
        if signal.getsignal(s) in (signal.SIG_DFL, signal.default_int_handler):
            signal.signal(s, _on_stop)


def run() -> None:
    """The process's entry (the console script and ``python -m warp_opt.cli``): :func:`main`'s
    status as the exit status.

    A stopped command leaves through ``os._exit(130 or 143)`` once its clean-up has run: a SIGINT
    that lands while a library runs code through the interpreter's own entry points during an
    import marks the interpreter as interrupted, and a normal exit would then end the process by
    the signal (status -2) after the one line was printed."""
    code = main()
    # the command is over: a SIGINT now would find the interpreter's shutdown, which puts back the
    # default action, and end the process by the signal instead of with the command's status
    for s in STOPS:
        signal.signal(s, signal.SIG_IGN)
    if code in (130, 143):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


def build_parser():
    """The argparse parser of every subcommand (their modules' add_command)."""
    from warp_opt.cli import bench, case, evaluate, morph, optimize
    from warp_opt.cli.common import Parser
    from warp_opt.version import __version__

    parser = Parser(prog="warp-opt", description="Adapt an existing CFD mesh to a new shape instead of "
                     "regenerating it: mesh morphing for evolutionary shape optimisation.")
    parser.add_argument("--version", action="version", version=f"warp-opt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in (morph, case, bench, optimize, evaluate):     # the order --help lists them
        command.add_command(sub)
    return parser


def main(argv=None) -> int:
    """Run one command; the exit status (module docstring, docs/user_guide.md per command)."""
    _install_stops()
    try:
        return _main(argv)
    except KeyboardInterrupt:
        for s in STOPS:
            signal.signal(s, _again)
        code, line = STOPS[_received[0] if _received else signal.SIGINT]
        print(line, file=sys.stderr)
        return code


def _main(argv) -> int:
    import warnings

    from warp_opt.cli.outputs import OutputGuard

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:          # usage errors (2) and --help / --version (0)
        return int(e.code or 0)
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = _log_warning     # never raw on stderr: a bad input's message stays one line
        return _run(args, OutputGuard)


def _run(args, OutputGuard) -> int:
    from warp_opt.cli.logs import traceback_file
    from warp_opt.cli.outputs import io_error_message
    from warp_opt.errors import WarpOptError

    guard = None
    try:
        guard = OutputGuard.for_command(args)
        code = args.func(args)
        guard.finish(code)
        return code
    except WarpOptError as e:
        if guard is not None:
            guard.failed(2)
        print(f"warp-opt: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if guard is not None:
            guard.failed(130)
        raise
    except MemoryError:              # not the input's fault: an internal error, with where its traceback is
        if guard is not None:
            guard.failed(3)
        print(f"warp-opt: internal error: out of memory (the traceback is in {traceback_file(args)})",
              file=sys.stderr)
        return 3
    except OSError as e:
        message = io_error_message(e)
        if message is None:           # not the file system refusing: a bug
            return _internal(args, guard, e)
        if guard is not None:
            guard.failed(2)
        print(f"warp-opt: error: {message}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - a bug: one line, the traceback in the run's log
        from warp_opt.errors import interruption
        if (stop := interruption(e)) is not None:   # a stop that a library wrapped
            if guard is not None:
                guard.failed(130)
            raise stop from None
        return _internal(args, guard, e)


def _internal(args, guard, e) -> int:
    from warp_opt.cli.logs import traceback_file

    if os.environ.get("WARP_OPT_DEBUG"):
        raise e
    if guard is not None:
        guard.failed(3)
    message = (str(e).strip().splitlines() or [""])[0]
    print(f"warp-opt: internal error: {type(e).__name__}: {message} (the traceback is in "
          f"{traceback_file(args)}; WARP_OPT_DEBUG=1 prints it here)", file=sys.stderr)
    return 3


def _log_warning(message, category, filename, lineno, file=None, line=None):
    import logging
    logging.getLogger("warp_opt.warnings").debug("%s: %s (%s:%s)", category.__name__, message, filename, lineno)


if __name__ == "__main__":
    run()
