r"""Camber-line and thickness perturbations of a blade, as B-splines along the chord.

Every contour point p of the base blade has a chordwise position xi (in [0, 1],
clipped) and an ordinate v normal to the chord (chord units); the base camber
line ``v_c(xi)`` is the mid-point of the two sides normal to the chord at xi
(:func:`~warp_opt.geometry.profile.chord_normal_camber`), so that a thickness
change leaves it where it is and a camber change leaves the thickness normal to
the chord as it is.  A design moves each point normal to the chord:

.. math::

    v' = v + \delta_c(\xi) + (v - v_c(\xi))\, \delta_t(\xi),

* ``delta_c``: the camber perturbation (chords), a clamped cubic B-spline with
  ``n_camber`` free coefficients ``camber_1 .. camber_N`` between two fixed zero
  end coefficients, so it is zero at the leading and trailing edges (the chord
  and the edge points stay) while its slope there turns the metal angles;
* ``delta_t``: the relative thickness change, a clamped B-spline with
  ``n_thickness`` coefficients ``thickness_1 .. thickness_N`` (cubic when there
  are four or more; one coefficient: a uniform scale).

Why this form: for every xi the map v -> v' is increasing (``1 + delta_t > 0``,
the coefficients being bounded by ``max_thickness_change < 1`` and the B-spline
weights summing to one), so the map of the plane is one to one and a simple
contour stays simple; the same points move, so the contour stays closed with
its point count; and near the leading edge the map is a smooth shear and
stretch normal to the chord, so a round leading edge stays round (its radius
scales with ``(1 + delta_t(0))^2``).

Zero perturbation returns the base geometry itself, bit for bit.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

from warp_opt.errors import InputError
from warp_opt.geometry.blade import BladeGeometry
from warp_opt.geometry.profile import MEASURE_STATIONS, chord_normal_camber, geometry_from_contour

__all__ = ["CamberThickness", "camber_thickness", "camber_thickness_geometry", "camber_thickness_names"]


def camber_thickness_names(n_camber: int, n_thickness: int) -> list[str]:
    """``camber_1 .. camber_N``, then ``thickness_1 .. thickness_M``."""
    return [f"camber_{k}" for k in range(1, n_camber + 1)] + [f"thickness_{k}" for k in range(1, n_thickness + 1)]


def _clamped(coefficients: np.ndarray) -> BSpline:
    """A clamped B-spline on [0, 1] with uniform interior knots, cubic when the coefficients allow."""
    c = np.asarray(coefficients, float)
    k = min(3, c.size - 1)
    inner = np.linspace(0.0, 1.0, c.size - k + 1)[1:-1]
    t = np.r_[np.zeros(k + 1), inner, np.ones(k + 1)]
    return BSpline(t, c, k, extrapolate=False)


@dataclass(frozen=True)
class CamberThickness:
    """The perturbation set-up of a base blade (module docstring).

    n_camber, n_thickness : the numbers of coefficients; max_camber : the camber
    coefficients' bound (chords); max_thickness_change : the thickness coefficients'
    bound (a fraction, < 1); xi, camber : (K,) the base camber line (chord units).
    """

    n_camber: int
    n_thickness: int
    max_camber: float
    max_thickness_change: float
    xi: np.ndarray
    camber: np.ndarray

    @property
    def variable_names(self) -> list[str]:
        return camber_thickness_names(self.n_camber, self.n_thickness)


def camber_thickness(base: BladeGeometry, n_camber: int = 4, n_thickness: int = 4, max_camber: float = 0.02,
                     max_thickness_change: float = 0.2) -> CamberThickness:
    for name, v in (("n_camber", n_camber), ("n_thickness", n_thickness)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise InputError(f"{name} must be an integer >= 1, got {v!r}")
    if not 0.0 < max_thickness_change < 1.0:
        raise InputError(f"max_thickness_change must lie inside (0, 1), got {max_thickness_change!r}")
    xi = 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, MEASURE_STATIONS)))
    camber, _ = chord_normal_camber(base.contour, base.i_te, xi)
    # the edge points are on the chord line: no offset there, so they stay where they are (a
    # family blade's LE circle reaches ahead of its camber-line start, where xi is clipped to 0)
    camber[0] = camber[-1] = 0.0
    return CamberThickness(int(n_camber), int(n_thickness), float(max_camber), float(max_thickness_change),
                           xi, camber)


def camber_thickness_geometry(base: BladeGeometry, spec: CamberThickness,
                              design: Mapping[str, float]) -> BladeGeometry:
    """The base blade with the camber and thickness perturbations `design` (missing: 0).

    Returns `base` itself when every coefficient is zero; otherwise a new checked BladeGeometry."""
    unknown = sorted(set(design) - set(spec.variable_names))
    if unknown:
        raise InputError(f"unknown camber/thickness variable(s) {', '.join(unknown[:4])} "
                         f"(known: camber_1..camber_{spec.n_camber}, thickness_1..thickness_{spec.n_thickness})")
    cc = np.array([float(design.get(f"camber_{k}", 0.0)) for k in range(1, spec.n_camber + 1)])
    tc = np.array([float(design.get(f"thickness_{k}", 0.0)) for k in range(1, spec.n_thickness + 1)])
    if not (np.any(cc) or np.any(tc)):
        return base
    if not (np.all(np.isfinite(cc)) and np.all(np.isfinite(tc))):
        raise InputError("camber and thickness perturbations must be finite")
    contour = np.asarray(base.contour, float)
    chord = float(base.chord)
    e = (np.asarray(base.te) - np.asarray(base.le)) / chord
    normal = np.array([-e[1], e[0]])
    rel = contour - base.le
    xi = np.clip(rel @ e / chord, 0.0, 1.0)
    v = rel @ normal / chord
    delta_c = _clamped(np.r_[0.0, cc, 0.0])(xi)
    delta_t = _clamped(tc)(xi) if tc.size > 1 else np.full_like(xi, tc[0])
    v_c = np.interp(xi, spec.xi, spec.camber)
    dv = delta_c + (v - v_c) * delta_t
    return geometry_from_contour(contour + chord * dv[:, None] * normal, base.i_te)
