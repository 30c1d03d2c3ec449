"""Cascade checks of a blade against its passage, decided from the geometry alone."""
from __future__ import annotations

import numpy as np

from warp_opt.errors import InfeasibleDesign
from warp_opt.geometry.contour import crossings


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test, (K,) bool."""
    x, y = points[:, 0:1], points[:, 1:2]
    a, b = polygon, np.roll(polygon, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (np.count_nonzero(crosses & (x < xint), axis=1) % 2) == 1


def check_inside_fixed_passage(contour: np.ndarray, curves: list) -> None:
    """In fixed mode the blade must stay strictly inside the initial passage."""
    lower, upper = (c if c[0, 0] <= c[-1, 0] else c[::-1] for c in curves)
    passage = np.vstack([lower, upper[::-1]])
    if any(len(crossings(contour, c, True, False)) for c in curves) or not _inside(contour, passage).all():
        raise InfeasibleDesign("infeasible in fixed mode: the blade would cross the fixed periodic boundary")
