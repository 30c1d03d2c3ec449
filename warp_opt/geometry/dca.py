r"""Double-circular-arc (DCA) compressor blade, the classical second family.

Same conventions, output type (:class:`~warp_opt.geometry.blade.BladeGeometry`)
and contour ordering contract as :mod:`warp_opt.geometry.blade`; only the
shape differs.  Both surfaces are circular arcs, the camber line is a circular
arc, and the edges are circles of one radius tangent to both surfaces.

Design variables (:data:`DCA_PARAMETERS`)
=========================================

====================  =============  =======  ===============================================
name                  range          default  meaning
====================  =============  =======  ===============================================
inlet_metal_angle     [-70, 70] deg  45       camber-line tangent at the LE, from the x axis
outlet_metal_angle    [-70, 70] deg  15       camber-line tangent at the TE, from the x axis
max_thickness         [0.01, 0.5]    0.06     thickness at mid-chord / chord
edge_radius           [0.0, 0.05]    0.005    LE and TE circle radius / chord (0: sharp edges)
chord                 [0.001, 1000]  1.0      LE-to-TE distance (length unit)
====================  =============  =======  ===============================================

The stagger is not free: the chord of a circular arc bisects its end tangents,
so ``stagger = (beta_1 + beta_2) / 2``.  ``edge_radius < max_thickness / 2``.

Construction (chord frame, chord 1)
===================================
* Camber line: the arc of curvature ``kappa = 2 sin chi`` with ``chi = (beta_1 -
  beta_2) / 2``, tangent at angle ``chi - kappa s`` to the chord at arc length
  s in [0, L], ``L = chi / sin chi``:
  ``x = s cos(chi - kappa s / 2) sinc(kappa s / 2)``,
  ``y = s sin(chi - kappa s / 2) sinc(kappa s / 2)`` (exact, and regular at
  chi = 0, the uncambered blade).
* Edge circles of radius r on the end tangents, through the LE and TE points:
  centres ``r (cos chi, sin chi)`` and ``(1 - r cos chi, r sin chi)``.
* Each surface is the circle through ``M = (1/2, tan(chi/2) / 2 +- T/2)`` (the
  mid-chord camber point +- half the thickness along its normal, the y axis)
  that is tangent to both edge circles, with curvature (signed, > 0 convex)
  ``k = 2 (e.(M - C) - r) / (|M - C|^2 - r^2)``, e = +-(0, 1) the outward
  normal at M and C the LE circle centre; tangency at ``C + r n`` with
  ``n = (e + k (C - M)) / |e + k (C - M)|``.  The TE tangency is the mirror
  image, the configuration being symmetric about mid-chord.
* Sampling: ``m = n_points // 2 + 1`` stations, cosine-spaced in camber arc
  length; on each camber normal the two sides are where it leaves the union
  of the edge disks and the lens between the surface arcs.  Distances along the
  normal come from closed-form line-circle intersections, written so that a
  surface arc of zero curvature (a flat surface) is no special case.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from warp_opt.errors import GeometryError
from warp_opt.geometry.blade import (
    BladeGeometry,
    assemble_geometry,
    check_bounds,
    check_finite,
    check_n_points,
    chord_stations,
)

__all__ = ["DCA_PARAMETERS", "DCAParams", "dca_contour"]

#: name -> (lower, upper, default, description)
DCA_PARAMETERS: dict[str, tuple[float, float, float, str]] = {
    "inlet_metal_angle": (-70.0, 70.0, 45.0, "camber-line angle at the LE from the x axis, deg"),
    "outlet_metal_angle": (-70.0, 70.0, 15.0, "camber-line angle at the TE from the x axis, deg"),
    "max_thickness": (0.01, 0.5, 0.06, "thickness at mid-chord / chord"),
    "edge_radius": (0.0, 0.05, 0.005, "LE and TE circle radius / chord, 0 for sharp edges"),
    "chord": (0.001, 1000.0, 1.0, "chord length (LE to TE), case length unit"),
}


def _default(name: str) -> float:
    return DCA_PARAMETERS[name][2]


@dataclass(frozen=True)
class DCAParams:
    """Design variables of a double-circular-arc blade (module table for ranges)."""

    inlet_metal_angle: float = _default("inlet_metal_angle")
    outlet_metal_angle: float = _default("outlet_metal_angle")
    max_thickness: float = _default("max_thickness")
    edge_radius: float = _default("edge_radius")
    chord: float = _default("chord")

    @property
    def stagger(self) -> float:
        """Chord angle from the x axis, degrees: the mean metal angle."""
        return 0.5 * (self.inlet_metal_angle + self.outlet_metal_angle)


def _sinc(z):
    return np.sinc(z / np.pi)


def _ray_circle(p, n, centre, r):
    """Parameters t-, t+ where p + t n (unit n) meets a circle; NaN where it misses.

    p, n : (m, 2); centre : (2,); r >= 0.
    """
    d = p - centre
    b = np.einsum("ij,ij->i", n, d)
    disc = b * b - (np.einsum("ij,ij->i", d, d) - r * r)
    # A ray through the circle's extreme point is tangent: allow rounding.
    disc = np.where(disc > -1e-14, np.maximum(disc, 0.0), np.nan)
    root = np.sqrt(disc)
    return -b - root, -b + root


def _ray_surface(p, n, mid, e, k):
    """Parameter t of the crossing of p + t n with the circle through `mid`
    with outward normal `e` and curvature `k` (k = 0: a straight line)
    nearest to p; NaN where it misses.  Circle: k |X - M|^2 + 2 e.(X - M) = 0.
    """
    d = p - mid
    b = k * np.einsum("ij,ij->i", n, d) + n @ e
    c = k * np.einsum("ij,ij->i", d, d) + 2.0 * (d @ e)
    disc = b * b - k * c
    ok = disc >= 0.0
    root = np.sqrt(np.where(ok, disc, 0.0))
    # The root of smaller magnitude, without cancellation when k -> 0.
    den = b + np.where(b >= 0.0, root, -root)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -c / den
    return np.where(ok & (den != 0.0), t, np.nan)


def dca_contour(params: DCAParams, n_points: int = 300, *, le=(0.0, 0.0),
                bounds: Mapping | None = DCA_PARAMETERS) -> BladeGeometry:
    """Closed DCA blade contour with a fixed point count.

    params : DCAParams; n_points : even int >= 8; le : (2,) LE position;
    bounds : checked with :func:`~warp_opt.geometry.blade.check_bounds` unless None.

    Returns a :class:`~warp_opt.geometry.blade.BladeGeometry` (contour (n_points, 2),
    ordering as in :mod:`warp_opt.geometry.blade`).  Raises GeometryError for
    invalid designs, InputError for an invalid `n_points`.
    """
    n = check_n_points(n_points)
    check_finite(params)
    if bounds is not None:
        check_bounds(params, bounds)
    p = params
    T, r = p.max_thickness, p.edge_radius
    if p.chord <= 0.0 or T <= 0.0 or r < 0.0:
        raise GeometryError(
            f"chord and max_thickness must be positive and edge_radius non-negative, got "
            f"{p.chord:g}, {T:g}, {r:g}")
    if 2.0 * r >= T:
        raise GeometryError(
            f"edge_radius = {r:g} must be smaller than max_thickness / 2 = {T / 2:g}: the edge circles "
            f"would be thicker than the blade")
    chi = 0.5 * np.radians(p.inlet_metal_angle - p.outlet_metal_angle)
    kappa = 2.0 * np.sin(chi)
    length = 1.0 / _sinc(chi)

    s = length * chord_stations(n // 2 + 1)
    half_turn = 0.5 * kappa * s
    phi = chi - kappa * s
    x = s * np.cos(chi - half_turn) * _sinc(half_turn)
    y = s * np.sin(chi - half_turn) * _sinc(half_turn)
    x[-1], y[-1] = 1.0, 0.0  # exact TE
    cam = np.stack([x, y], axis=1)
    nrm = np.stack([-np.sin(phi), np.cos(phi)], axis=1)

    c_le = r * np.array([np.cos(chi), np.sin(chi)])
    c_te = np.array([1.0 - c_le[0], c_le[1]])
    y_mid = 0.5 * np.tan(0.5 * chi)
    t_le = _ray_circle(cam, nrm, c_le, r)
    t_te = _ray_circle(cam, nrm, c_te, r)
    sides = []
    for sign in (1.0, -1.0):  # upper, lower
        e = np.array([0.0, sign])
        mid = np.array([0.5, y_mid + 0.5 * sign * T])
        dm = mid - c_le
        k = 2.0 * (e @ dm - r) / (dm @ dm - r * r)
        nq = e - k * dm
        q = c_le + r * nq / np.linalg.norm(nq)
        if not q[0] < 0.5 - 1e-9:
            raise GeometryError(
                f"the {'upper' if sign > 0 else 'lower'} surface arc cannot reach the edge circles "
                f"(edge_radius = {r:g}, max_thickness = {T:g}, camber {np.degrees(2 * chi):.1f} deg)")
        # The arc from the LE tangency through M to the TE one must be
        # monotone in x, i.e. no more than a half circle.
        if k * (e @ (q - mid)) <= -1.0 + 1e-9:
            raise GeometryError("a surface arc would span more than a half circle: reduce max_thickness")
        t_arc = _ray_surface(cam, nrm, mid, e, k)
        xa = cam[:, 0] + t_arc * nrm[:, 0]
        t_arc = np.where((xa >= q[0]) & (xa <= 1.0 - q[0]), t_arc, np.nan)
        cands = np.stack([t_le[1 if sign > 0 else 0], t_te[1 if sign > 0 else 0], t_arc])
        if np.any(np.all(np.isnan(cands), axis=0)):
            raise GeometryError("the DCA surfaces do not close around the camber line for this design")
        sides.append(np.nanmax(cands, axis=0) if sign > 0 else -np.nanmin(cands, axis=0))
    h_up, h_low = sides
    h_up[[0, -1]] = h_low[[0, -1]] = 0.0  # the LE and TE points are on the camber line
    if not np.all(h_up[1:-1] + h_low[1:-1] > 0.0):
        raise GeometryError("the DCA thickness is not positive along the whole chord for this design")
    return assemble_geometry(x, y, phi, (h_low, h_up), chord=p.chord, stagger=p.stagger, le=le, params=params)
