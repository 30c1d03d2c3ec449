"""The progress bar on stderr, drawn by rich: done, elapsed, the time left and a note (the
optimisation's note carries its rate, evaluations per second).  Shown only on a terminal;
silent otherwise and with --json or --quiet (a batch job gets log lines instead: one per
generation of an optimisation)."""
from __future__ import annotations

import sys


class Progress:
    """``with Progress("morph", enabled) as bar: bar(fraction, note)``.

    fraction : in [0, 1], or None to change the note only (the total is not known).
    ``console`` is the rich Console the bar draws on while it is shown (None otherwise): a
    line printed through it appears above the bar.
    """

    def __init__(self, label: str, enabled: bool = True, stream=None, width: int = 30):
        self.stream = stream or sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.label, self.width = label, width
        self.console = None
        self._bar = None
        self._task = None

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, TaskProgressColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
            from rich.progress import Progress as Bar
            self.console = Console(file=self.stream)
            self._bar = Bar(TextColumn("{task.description}"), BarColumn(bar_width=self.width), TaskProgressColumn(),
                            TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
                            TextColumn("{task.fields[note]}"), console=self.console)
            self._task = self._bar.add_task(self.label, total=1.0, note="")
            self._bar.start()
        return self

    def __call__(self, fraction: float | None, note: str = "") -> None:
        if self._bar is None:
            return
        if fraction is None:
            self._bar.update(self._task, note=note)
        else:
            self._bar.update(self._task, completed=min(max(float(fraction), 0.0), 1.0), note=note)

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.stop()
            self._bar, self.console = None, None
        return False
