"""External programs that do not outlive the process that started them."""
from __future__ import annotations

import shutil


def dies_with_caller(argv: list) -> list:
    """``argv`` run through util-linux's ``setpriv --pdeathsig KILL`` where it is installed: the
    program gets SIGKILL when the thread that started it ends.  A solver runs in its own process
    group (so that a kill reaches its children), so a caller killed without running its clean-up
    (SIGKILL, or SIGTERM in a library caller without a handler) would otherwise leave it running
    to its iteration limit.  Without setpriv, ``argv`` unchanged."""
    setpriv = shutil.which("setpriv")
    return [setpriv, "--pdeathsig", "KILL", "--", *argv] if setpriv else list(argv)
