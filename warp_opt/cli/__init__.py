"""The ``warp-opt`` command line: one module per subcommand, ``main(argv=None) -> int``.

Exit status: 0 success, 1 the morph (or design) could not reach a valid mesh (or a sweep
met an invalid mesh), 2 bad input (one line on stderr, no traceback, no output file left
behind), 3 an internal error, out of memory included (one line naming the file that holds
the traceback: the run's run.log, or a file in the temporary directory), 130 interrupted.
Nothing imports this package: it is the top layer.
"""
from __future__ import annotations

import argparse
import os
import sys

from warp_opt.cli import bench, case, evaluate, morph, optimize
from warp_opt.cli.common import Parser
from warp_opt.cli.logs import traceback_file
from warp_opt.errors import WarpOptError
from warp_opt.version import __version__

#: the subcommands, in the order ``--help`` lists them; each module's add_command(subparsers)
COMMANDS = (morph, case, bench, optimize, evaluate)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="warp-opt", description="Adapt an existing CFD mesh to a new shape instead of "
                     "regenerating it: mesh morphing for evolutionary shape optimisation.")
    parser.add_argument("--version", action="version", version=f"warp-opt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_command(sub)
    return parser


def main(argv=None) -> int:
    """Run one command; the exit status (module docstring, docs/user_guide.md per command)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:          # usage errors (2) and --help / --version (0)
        return int(e.code or 0)
    try:
        return args.func(args)
    except WarpOptError as e:
        print(f"warp-opt: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("warp-opt: interrupted", file=sys.stderr)
        return 130
    except MemoryError:              # not the input's fault: an internal error, with where its traceback is
        print(f"warp-opt: internal error: out of memory (the traceback is in {traceback_file(args)})",
              file=sys.stderr)
        return 3
    except Exception as e:  # a bug: one line, the traceback in the run's log (or a file of its own)
        if os.environ.get("WARP_OPT_DEBUG"):
            raise
        message = (str(e).strip().splitlines() or [""])[0]
        print(f"warp-opt: internal error: {type(e).__name__}: {message} (the traceback is in "
              f"{traceback_file(args)}; WARP_OPT_DEBUG=1 prints it here)", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
