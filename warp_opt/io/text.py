"""Line-by-line reading of text mesh files, so that every error names the file and line."""
from __future__ import annotations

import numpy as np

from warp_opt.errors import InputError


def read_lines(path: str, comment: str | None = None) -> Lines:
    """The non-blank lines of a text file, stripped, with everything after ``comment`` cut."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file") from None
    lines, numbers = [], []
    for no, line in enumerate(text.splitlines(), 1):
        if comment:
            line = line.split(comment, 1)[0]
        line = line.strip()
        if line:
            lines.append(line)
            numbers.append(no)
    return Lines(path, lines, numbers)


class Lines:
    """A cursor over the lines of one file.  ``what`` arguments name the expected content."""

    def __init__(self, path: str, lines: list[str], numbers: list[int]):
        self.path, self.lines, self.numbers, self.pos = path, lines, numbers, 0

    def done(self) -> bool:
        return self.pos >= len(self.lines)

    def error(self, message: str, at: int | None = None) -> InputError:
        """An InputError about line ``at`` (default: the line read last)."""
        at = self.pos - 1 if at is None else at
        where = f"line {self.numbers[at]}: " if 0 <= at < len(self.lines) else ""
        return InputError(f"{self.path}: {where}{message}")

    def peek(self) -> str:
        return "" if self.done() else self.lines[self.pos]

    def next(self, what: str) -> str:
        if self.done():
            raise InputError(f"{self.path}: the file ends where {what} should be")
        self.pos += 1
        return self.lines[self.pos - 1]

    def rows(self, n: int, what: str, conv=int, widths=None) -> list[list]:
        """The next n lines split into numbers; each must have a length in ``widths``."""
        if n < 0 or self.pos + n > len(self.lines):
            need = what if n == 1 else f"the {n} lines of {what}"
            raise InputError(f"{self.path}: the file ends before {need} "
                             f"({len(self.lines) - self.pos} lines left)")
        out = []
        for at in range(self.pos, self.pos + n):
            try:
                row = [conv(t) for t in self.lines[at].split()]
            except ValueError:
                row = None
            if row is None or (widths is not None and len(row) not in widths):
                raise self.error(f"expected {what}, got '{self.lines[at][:80]}'", at)
            out.append(row)
        self.pos += n
        return out

    def row(self, what: str, conv=int, widths=None) -> list:
        return self.rows(1, what, conv, widths)[0]

    def table(self, n: int, what: str, dtype=float, width: int | None = None) -> np.ndarray:
        """The next n lines as an (n, width) array; width defaults to the first line's."""
        if width is None:
            width = len(self.peek().split())
        rows = self.rows(n, what, float if dtype is float else int, {width})
        return np.array(rows, dtype=dtype).reshape(n, width)
