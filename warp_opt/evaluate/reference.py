"""Reference solutions the potential evaluator is validated against (tests and docs only).

:func:`flat_plate_cascade`: the exact conformal-mapping solution for a cascade of flat plates
with the Kutta condition.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from warp_opt.errors import InputError


@dataclass
class FlatPlateCascade:
    """Exact potential flow through a cascade of flat plates (see :func:`flat_plate_cascade`)."""

    stagger_deg: float
    solidity: float
    inlet_angle_deg: float
    outlet_angle_deg: float
    mean_angle_deg: float
    lift_coefficient: float
    lift_ratio: float               # C_L / (2 pi sin(alpha_m - stagger)): Weinig's K
    surface_x: np.ndarray = field(repr=False)       # (2, k) x/c along the chord, lower and upper side
    surface_cp: np.ndarray = field(repr=False)      # (2, k) Cp = 1 - (W / W1)^2


def flat_plate_cascade(stagger_deg: float, solidity: float, *, inlet_angle: float | None = None,
                       mean_angle: float | None = None, n_surface: int = 400) -> FlatPlateCascade:
    r"""The exact (conformal-mapping) solution for a cascade of flat plates with the Kutta condition.

    The exterior of the unit circle maps onto one period of the cascade (Weinig 1935; Milne-Thomson,
    *Theoretical Hydrodynamics*, ch. on cascades) by

    .. math:: z = \frac{s}{2\pi}\Big[e^{i\lambda}\ln\frac{\zeta + R}{\zeta - R}
                  + e^{-i\lambda}\ln\frac{\zeta + 1/R}{\zeta - 1/R}\Big],

    the plate along the real axis, the pitch vector ``i s e^{i lambda}``, far upstream at
    ``zeta = -R`` and downstream at ``zeta = R``; R > 1 is set by the solidity (root of the
    chord, the distance between the two zeros of dz/dzeta on the circle).  The flow is a
    source-vortex at -R, a sink-vortex at R and their images in the circle; the downstream
    vortex strength follows from the Kutta condition dw/dzeta = 0 at the trailing edge.
    Project conventions: the chord at ``stagger_deg`` from the x axis (lambda = -stagger), the
    pitch along +y, angles counter-clockwise from x.
    """
    from scipy.optimize import brentq

    if (inlet_angle is None) == (mean_angle is None):
        raise InputError("give exactly one of inlet_angle and mean_angle")
    lam = -math.radians(stagger_deg)
    s = 1.0
    e = np.exp(1j * lam)

    def ends(R):
        # zeros of dz/dzeta on the circle: zeta^2 = conj(D) / D, D = R e^{i lam} + e^{-i lam} / R
        D = R * e + 1.0 / (R * e)
        z0 = np.sqrt(np.conj(D) / D)
        return np.array([z0, -z0])

    def along(zeta, R):
        # the coordinate along the plate (real axis) of a circle point, up to a constant
        ratio = (zeta + R) / (R - zeta)
        return (s / math.pi) * (math.cos(lam) * np.log(np.abs(ratio)) - math.sin(lam) * np.angle(ratio))

    def chord(R):
        a, b = along(ends(R), R)
        return abs(a - b)

    target = solidity * s
    R = brentq(lambda r: chord(r) - target, 1.0 + 1e-12, 1e6, xtol=1e-15, rtol=1e-14, maxiter=500)
    zeta_ends = ends(R)
    xs = along(zeta_ends, R)
    # the axial coordinate in the project frame grows along e^{i lam}: TE = the end further along it
    # (the plate is the real axis of the mapped frame, the axial direction is e^{i lam} there)
    axial = xs * math.cos(lam)
    k_te = int(np.argmax(axial)) if abs(math.cos(lam)) > 1e-12 else 1
    zte, zle = zeta_ends[k_te], zeta_ends[1 - k_te]
    x_le = xs[1 - k_te]

    def dw(zeta, m, g1, g2):
        return (m / (2 * math.pi)) * (1 / (zeta + R) - 1 / (zeta - R) + 1 / (zeta + 1 / R) - 1 / (zeta - 1 / R)) \
            - (1j / (2 * math.pi)) * (g1 * (1 / (zeta + R) - 1 / (zeta + 1 / R))
                                      + g2 * (1 / (zeta - R) - 1 / (zeta - 1 / R)))

    # W1 (project frame, unit axial velocity) = (m + i g1) / s with m = s; W2 = (m - i g2) / s
    m = s
    a0 = dw(zte, m, 0.0, 0.0)
    a1 = dw(zte, 0.0, 1.0, 0.0)
    a2 = dw(zte, 0.0, 0.0, 1.0)
    # dw/dzeta(zte) = a0 + g1 a1 + g2 a2 = 0 (complex, but one real condition: the three
    # coefficients are parallel on the circle); solve in least squares
    if inlet_angle is not None:
        g1 = s * math.tan(math.radians(inlet_angle))
        g2 = -np.real((a0 + g1 * a1) * np.conj(a2)) / abs(a2) ** 2
    else:
        tm = math.tan(math.radians(mean_angle))
        # v1 + v2 = (g1 - g2) / s = 2 tm  ->  g2 = g1 - 2 tm s
        b = a1 + a2
        g1 = -np.real((a0 - 2 * tm * s * a2) * np.conj(b)) / abs(b) ** 2
        g2 = g1 - 2 * tm * s
    v1, v2 = g1 / s, -g2 / s
    vm = 0.5 * (v1 + v2)
    wm = math.hypot(1.0, vm)
    cl = 2.0 * s * (v1 - v2) / (wm * solidity * s)
    alpha = math.atan(vm) - math.radians(stagger_deg)
    # surface velocity: |dw/dzeta| / |dz/dzeta| on the two arcs between the ends
    th_le, th_te = np.angle(zle), np.angle(zte)
    out_x, out_cp = [], []
    u = 0.5 * (1 - np.cos(np.linspace(0.0, math.pi, n_surface + 2)[1:-1]))
    for direction in (-1.0, 1.0):
        span = (th_te - th_le) % (2 * math.pi)
        if direction < 0:
            span = span - 2 * math.pi
        th = th_le + u * span
        zeta = np.exp(1j * th)
        dz = (s / (2 * math.pi)) * (e * (1 / (zeta + R) - 1 / (zeta - R))
                                    + (1 / e) * (1 / (zeta + 1 / R) - 1 / (zeta - 1 / R)))
        w = np.abs(dw(zeta, m, g1, g2)) / np.abs(dz)
        x = np.abs(along(zeta, R) - x_le) / (solidity * s)
        out_x.append(x)
        out_cp.append(1.0 - w ** 2 / (1.0 + v1 * v1))
    # which arc is the lower (pressure) side: the one with the higher mean pressure for positive lift
    order = [0, 1] if np.mean(out_cp[0]) >= np.mean(out_cp[1]) else [1, 0]
    if cl < 0:
        order = order[::-1]
    return FlatPlateCascade(
        stagger_deg=float(stagger_deg), solidity=float(solidity),
        inlet_angle_deg=math.degrees(math.atan(v1)), outlet_angle_deg=math.degrees(math.atan(v2)),
        mean_angle_deg=math.degrees(math.atan(vm)), lift_coefficient=cl,
        lift_ratio=cl / (2 * math.pi * math.sin(alpha)) if abs(math.sin(alpha)) > 1e-12 else float("nan"),
        surface_x=np.array([out_x[k] for k in order]), surface_cp=np.array([out_cp[k] for k in order]))
