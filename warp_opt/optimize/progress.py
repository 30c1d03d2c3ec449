"""A small progress bar on stderr: shown only on a terminal, silent otherwise (and with --json)."""
from __future__ import annotations

import sys
import time


class Progress:
    """``with Progress("morph", enabled) as bar: bar(fraction)``."""

    def __init__(self, label: str, enabled: bool = True, stream=None, width: int = 30):
        self.stream = stream or sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.label, self.width = label, width
        self.t0 = time.perf_counter()
        self._last = -1.0

    def __call__(self, fraction: float, note: str = "") -> None:
        if not self.enabled:
            return
        fraction = min(max(fraction, 0.0), 1.0)
        now = time.perf_counter()
        if fraction < 1.0 and now - self._last < 0.1:
            return
        self._last = now
        done = int(round(self.width * fraction))
        bar = "#" * done + "-" * (self.width - done)
        self.stream.write(f"\r{self.label} [{bar}] {100 * fraction:5.1f}% {now - self.t0:6.1f}s {note}")
        self.stream.flush()

    def __enter__(self):
        self(0.0)
        return self

    def __exit__(self, *exc):
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
        return False
