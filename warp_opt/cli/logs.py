"""The command line's logging: warp-opt's log records on stderr, and where an internal error's
traceback goes.

On stderr: INFO and up when stderr is not a terminal (a batch job: one line per generation
of an optimisation), WARNING and up on a terminal (the progress bar shows the progress) and
with --json; ``-v`` adds INFO (``-vv`` DEBUG) everywhere, ``--quiet`` leaves errors only.
A run directory's ``run.log`` gets INFO and up whatever the console shows (written by
:class:`~warp_opt.optimize.callback.RunStore` and the commands), and the traceback of an
internal error.
"""
from __future__ import annotations

import contextlib
import logging
import sys
import tempfile
import time
import traceback
from pathlib import Path

from warp_opt.optimize.callback import LOG_FILE


def add_flags(parser) -> None:
    """-v / --verbose and -q / --quiet."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument("-v", "--verbose", action="count", default=0,
                   help="more on stderr: -v the run's steps (one line per generation), -vv debugging")
    g.add_argument("-q", "--quiet", action="store_true", help="errors only on stderr")


def console_level(args, stream=None) -> int:
    stream = stream or sys.stderr
    if getattr(args, "quiet", False):
        return logging.ERROR
    verbose = getattr(args, "verbose", 0)
    if verbose:
        return logging.DEBUG if verbose > 1 else logging.INFO
    batch = not (hasattr(stream, "isatty") and stream.isatty())
    return logging.INFO if batch and not getattr(args, "json", False) else logging.WARNING


class ConsoleHandler(logging.Handler):
    """Log lines on stderr; above the progress bar while one is shown (``bar``)."""

    def __init__(self, level: int, stream=None):
        super().__init__(level)
        self.stream = stream or sys.stderr
        self.bar = None

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = record.getMessage()      # never a traceback on the console: run.log has it
            console = getattr(self.bar, "console", None)
            if console is not None:
                console.print(text, markup=False, highlight=False)
            else:
                self.stream.write(text + "\n")
                self.stream.flush()
        except Exception:  # noqa: BLE001 - a broken stderr must not stop the run
            self.handleError(record)


@contextlib.contextmanager
def console_logging(args):
    """warp-opt's log records on stderr for one command (levels: module docstring)."""
    package = logging.getLogger("warp_opt")
    handler = ConsoleHandler(console_level(args))
    previous = package.level
    package.setLevel(min(handler.level, logging.INFO))    # INFO always reaches run.log
    package.addHandler(handler)
    try:
        yield handler
    finally:
        package.removeHandler(handler)
        package.setLevel(previous)


def traceback_file(args) -> str:
    """Write the exception being handled to the run's run.log (a command that has a run
    directory with one sets ``args.run_dir``), else to a new file in the temporary
    directory; returns the file's path."""
    text = traceback.format_exc()
    run_dir = getattr(args, "run_dir", None)
    if run_dir is not None and (Path(run_dir) / LOG_FILE).is_file():
        path = Path(run_dir) / LOG_FILE
        with open(path, "a", encoding="utf-8") as f:
            f.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} ERROR warp_opt.cli: internal error\n{text}")
        return str(path)
    with tempfile.NamedTemporaryFile("w", prefix="warp-opt-error-", suffix=".log", delete=False) as f:
        f.write(text)
    return f.name
