r"""Free-form deformation (FFD) of a blade: a Bernstein lattice of control points around it.

The lattice is a box in the base blade's chord frame (u along the chord from the
leading edge, v to its left), ``margin`` chords larger than the blade on every
side, with ``nx`` control points along the chord (index I, from the LE side) and
``ny`` across it (index J, from the pressure side).  A design moves control
point (I, J) by ``(ffd_x_I_J, ffd_y_I_J)`` chords in the case's x and y; a
blade point with box coordinates (s, t) in [0, 1]^2 moves by

.. math::

    d(s, t) = c \sum_{I, J} B_I^{n_x - 1}(s)\, B_J^{n_y - 1}(t)\, (\Delta x_{IJ}, \Delta y_{IJ}),
    \qquad B_i^n(s) = \binom{n}{i} s^i (1 - s)^{n - i},

(Sederberg & Parry 1986; the Bernstein form SU2 uses for its FFD boxes), c the
base chord.  The Bernstein weights are positive and sum to one, so no point moves
farther than the largest control displacement, and the map is smooth: a
displacement of a few per cent of the chord cannot fold the contour (larger
ones may: the result is then checked and rejected with the reason).

``fix_le_te = true`` keeps the leading- and trailing-edge points where they are:
the displacement field minus the linear blend ``(1 - xi) d(LE) + xi d(TE)``
along the chord (xi the chordwise position, clipped to [0, 1]), which is zero
at both edges and leaves the lattice's bending otherwise as it is.

Zero displacement returns the base geometry itself, bit for bit.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from math import comb

import numpy as np

from warp_opt.errors import InputError
from warp_opt.geometry.blade import BladeGeometry
from warp_opt.geometry.profile import geometry_from_contour

__all__ = ["FFDLattice", "ffd_geometry", "ffd_lattice", "ffd_variable_names"]


def ffd_variable_names(nx: int, ny: int) -> list[str]:
    """``ffd_x_I_J``, ``ffd_y_I_J`` for I < nx, J < ny, in that order (I slowest, x before y)."""
    return [f"ffd_{axis}_{i}_{j}" for i in range(nx) for j in range(ny) for axis in ("x", "y")]


def _bernstein(n: int, s: np.ndarray) -> np.ndarray:
    """(len(s), n + 1) Bernstein polynomials of degree n at s."""
    i = np.arange(n + 1)
    coef = np.array([comb(n, k) for k in i], float)
    s = np.asarray(s, float)[:, None]
    return coef * s ** i * (1.0 - s) ** (n - i)


@dataclass(frozen=True)
class FFDLattice:
    """The lattice of a base blade (module docstring).

    nx, ny : control points along and across the chord; margin : box margin / chord;
    max_displacement : the variables' bound / chord; fix_le_te : keep the edges fixed;
    origin : (2,) the box corner (u, v minimal) in the case frame; axes : (2, 2) the
    chord direction and its left normal (rows); size : (2,) the box's lengths;
    chord : the base chord.
    """

    nx: int
    ny: int
    margin: float
    max_displacement: float
    fix_le_te: bool
    origin: np.ndarray
    axes: np.ndarray
    size: np.ndarray
    chord: float

    @property
    def variable_names(self) -> list[str]:
        return ffd_variable_names(self.nx, self.ny)

    def box_coordinates(self, points) -> np.ndarray:
        """(N, 2) coordinates (s, t) of points in the box, [0, 1]^2 inside it."""
        return ((np.asarray(points, float) - self.origin) @ self.axes.T) / self.size

    def control_points(self, dx=None, dy=None) -> np.ndarray:
        """(nx, ny, 2) control point positions in the case frame, displaced by (dx, dy) chords."""
        s, t = np.linspace(0.0, 1.0, self.nx), np.linspace(0.0, 1.0, self.ny)
        local = np.stack(np.meshgrid(s, t, indexing="ij"), axis=-1) * self.size
        pts = self.origin + local @ self.axes
        if dx is not None:
            pts = pts + self.chord * np.stack([dx, dy], axis=-1)
        return pts

    def displacement(self, points, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """(N, 2) displacement of points for control displacements dx, dy ((nx, ny), chords)."""
        st = self.box_coordinates(points)
        bs, bt = _bernstein(self.nx - 1, st[:, 0]), _bernstein(self.ny - 1, st[:, 1])
        d = np.stack([np.einsum("pi,ij,pj->p", bs, dx, bt), np.einsum("pi,ij,pj->p", bs, dy, bt)], axis=1)
        return self.chord * d


def ffd_lattice(base: BladeGeometry, nx: int = 4, ny: int = 3, margin: float = 0.1,
                max_displacement: float = 0.02, fix_le_te: bool = False) -> FFDLattice:
    """The lattice around `base`: nx, ny >= 2 control points, `margin` > 0 chords around the blade."""
    for name, v in (("nx", nx), ("ny", ny)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 2:
            raise InputError(f"FFD {name} must be an integer >= 2, got {v!r}")
    if not (np.isfinite(margin) and margin > 0.0):
        raise InputError(f"FFD margin must be a positive fraction of the chord, got {margin!r}")
    chord = float(base.chord)
    e = (np.asarray(base.te, float) - np.asarray(base.le, float)) / chord
    axes = np.array([e, [-e[1], e[0]]])
    uv = (np.asarray(base.contour, float) - base.le) @ axes.T
    lo = uv.min(0) - margin * chord
    hi = uv.max(0) + margin * chord
    origin = np.asarray(base.le, float) + lo @ axes
    return FFDLattice(int(nx), int(ny), float(margin), float(max_displacement), bool(fix_le_te), origin, axes,
                      hi - lo, chord)


def _displacements(lattice: FFDLattice, design: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    dx = np.zeros((lattice.nx, lattice.ny))
    dy = np.zeros((lattice.nx, lattice.ny))
    known = set(lattice.variable_names)
    unknown = sorted(set(design) - known)
    if unknown:
        raise InputError(f"unknown FFD variable(s) {', '.join(unknown[:4])} (a {lattice.nx} x {lattice.ny} "
                         f"lattice has ffd_x_I_J and ffd_y_I_J with I < {lattice.nx}, J < {lattice.ny})")
    for name, value in design.items():
        _, axis, i, j = name.split("_")
        (dx if axis == "x" else dy)[int(i), int(j)] = float(value)
    return dx, dy


def ffd_geometry(base: BladeGeometry, lattice: FFDLattice, design: Mapping[str, float]) -> BladeGeometry:
    """The base blade deformed by the lattice's control displacements `design` (missing: 0).

    Returns `base` itself when every displacement is zero; otherwise a new checked
    BladeGeometry (GeometryError when the deformed contour is not simple)."""
    dx, dy = _displacements(lattice, design)
    if not (np.any(dx) or np.any(dy)):
        return base
    if not (np.all(np.isfinite(dx)) and np.all(np.isfinite(dy))):
        raise InputError("FFD displacements must be finite")
    contour = np.asarray(base.contour, float)
    d = lattice.displacement(contour, dx, dy)
    if lattice.fix_le_te:
        ends = lattice.displacement(np.array([base.le, base.te]), dx, dy)
        xi = np.clip((contour - base.le) @ lattice.axes[0] / lattice.chord, 0.0, 1.0)[:, None]
        d = d - (1.0 - xi) * ends[0] - xi * ends[1]
        d[base.i_le] = 0.0
        d[base.i_te] = 0.0
    return geometry_from_contour(contour + d, base.i_te)
