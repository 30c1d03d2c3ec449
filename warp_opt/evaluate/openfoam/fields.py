"""Reading the ASCII fields and post-processing files simpleFoam writes."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from warp_opt.evaluate import EvaluationError

_PATCH = re.compile(r"^    (\w+)\s*\n    \{(.*?)\n    \}", re.S | re.M)
_VALUE = re.compile(r"\bvalue\s+(uniform\s+([^;]+)|nonuniform\s+List<(\w+)>\s*(\d+)\s*\((.*?)\)\s*);", re.S)


def _values(kind: str, count: int, body: str) -> np.ndarray:
    text = body.replace("(", " ").replace(")", " ")
    a = np.array(text.split(), dtype=float)
    width = 3 if kind == "vector" else 1
    if a.size != count * width:
        raise EvaluationError(f"unexpected field data: {a.size} numbers for {count} {kind}s")
    return a.reshape(count, width) if width > 1 else a


def patch_values(path, patch: str, n_faces: int) -> np.ndarray:
    """The face values of ``patch`` in an ASCII volField file ((F,) or (F, 3))."""
    text = Path(path).read_text()
    boundary = text[text.index("boundaryField"):]
    for m in _PATCH.finditer(boundary):
        if m.group(1) != patch:
            continue
        v = _VALUE.search(m.group(2))
        if v is None:
            raise EvaluationError(f"{Path(path).name}: patch {patch} has no value")
        if v.group(2) is not None:
            one = _values("vector" if v.group(2).strip().startswith("(") else "scalar", 1, v.group(2))
            return np.repeat(one, n_faces, axis=0)     # (1,) or (1, 3) -> (F,) or (F, 3)
        return _values(v.group(3), int(v.group(4)), v.group(5))
    raise EvaluationError(f"{Path(path).name}: no patch {patch}")


def latest_time(case_dir) -> Path | None:
    """The case's latest time directory other than 0, or None."""
    times = [(float(p.name), p) for p in Path(case_dir).iterdir() if p.is_dir() and _is_number(p.name)
             and float(p.name) > 0]
    return max(times)[1] if times else None


def _is_number(name: str) -> bool:
    try:
        float(name)
    except ValueError:
        return False
    return True


def y_plus(case_dir, patch: str = "blade") -> dict:
    """{min, max, mean} of y+ on the patch at the last write (the yPlus function object's file)."""
    files = sorted(Path(case_dir, "postProcessing", "yPlus").glob("*/yPlus.dat"))
    for f in reversed(files):
        rows = [ln.split() for ln in f.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
        rows = [r for r in rows if len(r) >= 5 and r[1] == patch]
        if rows:
            r = rows[-1]
            return {"min": float(r[2]), "max": float(r[3]), "mean": float(r[4])}
    return {"min": float("nan"), "max": float("nan"), "mean": float("nan")}


def chordwise(points: np.ndarray, le, te) -> tuple[np.ndarray, np.ndarray]:
    """(x/c along the chord line LE -> TE, signed distance from it: > 0 on the left side)."""
    le, te = np.asarray(le, float), np.asarray(te, float)
    d = te - le
    c2 = float(d @ d)
    rel = np.asarray(points) - le
    return rel @ d / c2, (d[0] * rel[:, 1] - d[1] * rel[:, 0]) / np.sqrt(c2)


def cp_sides(x_c: np.ndarray, first: np.ndarray, cp: np.ndarray) -> list:
    """The blade's two sides for :func:`warp_opt.plotting.surface_pressure`: ``first`` marks the side
    counter-clockwise from the LE to the TE; the side of the lower mean Cp is the suction side."""
    suction_first = cp[first].mean() < cp[~first].mean()
    out = []
    for mask, label in ((first, "suction side" if suction_first else "pressure side"),
                        (~first, "pressure side" if suction_first else "suction side")):
        order = np.argsort(x_c[mask])
        out.append((label, x_c[mask][order], cp[mask][order]))
    return out


_INTERNAL = re.compile(r"internalField\s+nonuniform\s+List<(\w+)>\s*(\d+)\s*\((.*?)\)\s*;", re.S)


def internal_field(path) -> np.ndarray:
    """The cell values of an ASCII volField file with a nonuniform internalField ((M,) or (M, 3))."""
    m = _INTERNAL.search(Path(path).read_text())
    if m is None:
        raise EvaluationError(f"{Path(path).name}: no nonuniform internalField")
    return _values(m.group(1), int(m.group(2)), m.group(3))


def replace_internal_field(path, values: np.ndarray) -> None:
    """Rewrite the nonuniform internalField of a field file with ``values`` ((M,) or (M, 3))."""
    text = Path(path).read_text()
    m = _INTERNAL.search(text)
    if m is None or int(m.group(2)) != len(values):
        raise EvaluationError(f"{Path(path).name}: no nonuniform internalField of {len(values)} values")
    values = np.asarray(values, dtype=float)
    body = "\n".join(f"{v:.10g}" for v in values) if values.ndim == 1 else \
        "\n".join(f"({a:.10g} {b:.10g} {c:.10g})" for a, b, c in values)
    new = f"internalField   nonuniform List<{m.group(1)}> \n{len(values)}\n(\n{body}\n)\n;"
    Path(path).write_text(text[:m.start()] + new + text[m.end():])
