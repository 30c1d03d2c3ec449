"""An independent exact check of the flat-plate cascade: a bound vortex sheet with the cascade kernel.

The plate of a cascade of flat plates is straight, so a vortex sheet gamma(xi) lying on it, with
the periodic (cascade) kernel, represents the incompressible potential flow EXACTLY: the
zero-normal-velocity condition is imposed on the real surface, not on a linearised one.  This
is a completely different route from the conformal mapping of ``flat_plate_cascade``
(warp_opt/evaluate/potential_solver.py); the two must agree to round-off if both are right.

Plate frame (the project frame rotated by -stagger): the plate on the real axis from the LE at
0 to the TE at c, the pitch vector P = i s e^{-i stagger} (the project's pitch vector (0, s),
stagger = the chord's angle counter-clockwise from the axial x axis), the vector-mean velocity
W_m e^{i alpha}, alpha = (mean-flow angle) - stagger.

Kernel.  A point vortex of counter-clockwise circulation G at z0 has w = u - i v =
-i G / (2 pi (z - z0)); the row z0 + k P (k in Z, summed symmetrically) has, by
sum_k 1 / (u - k) = pi cot(pi u),

    w(z) = -(i G / (2 P)) cot(pi (z - z0) / P)           (= -(i G / 2s) coth(pi (z - z0) / s) at stagger 0),

which induces +-G / (2 P)-type velocities far up/downstream with zero mean, so the free stream
is the vector-mean velocity W_m.  With gamma positive clockwise (positive lift for alpha > 0),
the normal velocity induced on the plate is

    v(x) = -(1/2 pi) int_0^c gamma(xi) k(x - xi) dxi,   k(z) = pi Re[cot(pi z / P) / P] = 1/z + r(z),

with r the regular part (r(0) = 0, analytic on [-c, c] unless the stagger is 90 deg).

Solution (Glauert/Chebyshev): x = (c/2)(1 - cos theta),
gamma = 2 W_m [A0 (1 + cos theta) / sin theta + sum_{n>=1} A_n sin n theta]
(inverse-square-root singularity at the LE only, gamma = 0 at the TE: the Kutta condition).
The singular (isolated-plate) part is Glauert's integral, analytically
(1/2 pi W_m) PV int gamma / (x - xi) dxi = A0 - sum A_n cos n theta; the regular part is
integrated by Gauss-Legendre quadrature in theta (the integrand gamma dxi is smooth there).
Zero normal velocity at the N Chebyshev points theta_j = (j - 1/2) pi / N,

    A0 - sum A_n cos n theta_j + (1/2 pi W_m) int gamma(xi) r(x_j - xi) dxi = sin alpha,

gives N equations for A0 ... A_{N-1}.  Circulation Gamma = pi c W_m (A0 + A1/2), so
C_L = 2 Gamma / (W_m c) = 2 pi (A0 + A1/2) and Weinig's lift ratio K = (A0 + A1/2) / sin alpha.
Outlet angle (project frame, unit |W_m| at angle beta_m): axial velocity cos beta_m, the
tangential velocities sin beta_m +- Gamma / (2 s).

    python docs/scripts/potential_vortex_sheet.py
"""
from __future__ import annotations

import math
import sys

import numpy as np

# cot(u) - 1/u = -u/3 - u^3/45 - 2u^5/945 - u^7/4725 - 2u^9/93555 - 1382u^11/638512875 - ...
_COT_SERIES = (-1.0 / 3.0, -1.0 / 45.0, -2.0 / 945.0, -1.0 / 4725.0, -2.0 / 93555.0, -1382.0 / 638512875.0)


def _cot_minus_inverse(u: np.ndarray) -> np.ndarray:
    """cot(u) - 1/u for complex u, without cancellation near u = 0."""
    u = np.asarray(u, dtype=complex)
    out = np.empty_like(u)
    small = np.abs(u) < 0.1
    us = u[small]
    u2 = us * us
    acc = np.zeros_like(us)
    for coef in reversed(_COT_SERIES):
        acc = acc * u2 + coef
    out[small] = acc * us
    ub = u[~small]
    out[~small] = np.cos(ub) / np.sin(ub) - 1.0 / ub
    return out


def regular_kernel(z: np.ndarray, pitch_vector: complex) -> np.ndarray:
    """r(z) = pi Re[cot(pi z / P) / P] - 1/z for real z: the cascade kernel minus the isolated one.

    pi cot(pi z / P) / P - 1/z = (pi / P) [cot(u) - 1/u] with u = pi z / P (exactly, since
    (pi / P)(1/u) = 1/z), and Re(1/z) = 1/z for real z."""
    u = math.pi * np.asarray(z, dtype=float) / pitch_vector
    return np.real((math.pi / pitch_vector) * _cot_minus_inverse(u))


def sheet_coefficients(stagger_deg: float, solidity: float, n_terms: int = 24, n_quad: int = 256) -> np.ndarray:
    """Glauert coefficients A_0 ... A_{n-1} of the bound vortex sheet per unit sin(alpha).

    Chord 1, pitch 1/solidity, |W_m| = 1; the solution is linear in sin(alpha), so the
    coefficients for sin(alpha) = 1 are returned."""
    c = 1.0
    s = c / solidity
    P = 1j * s * np.exp(-1j * math.radians(stagger_deg))     # pitch vector in the plate frame
    n = np.arange(1, n_terms)
    th = (np.arange(1, n_terms + 1) - 0.5) * math.pi / n_terms  # collocation (Chebyshev) points
    xj = 0.5 * c * (1 - np.cos(th))
    # Gauss-Legendre in phi on (0, pi) for the regular part; gamma dxi in phi:
    # gamma dxi = 2 [A0 (1 + cos phi) + sum A_n sin n phi sin phi] (c/2) dphi
    g, wq = np.polynomial.legendre.leggauss(n_quad)
    phi = 0.5 * math.pi * (g + 1.0)
    wq = 0.5 * math.pi * wq
    xi = 0.5 * c * (1 - np.cos(phi))
    R = regular_kernel(xj[:, None] - xi[None, :], P)        # (N, M)
    basis = np.empty((n_terms, n_quad))
    basis[0] = c * (1 + np.cos(phi))
    basis[1:] = c * np.sin(n[:, None] * phi[None, :]) * np.sin(phi)[None, :]
    reg = (R * wq[None, :]) @ basis.T / (2 * math.pi)         # (N, n_terms)
    sing = np.empty((n_terms, n_terms))
    sing[:, 0] = 1.0
    sing[:, 1:] = -np.cos(th[:, None] * n[None, :])
    return np.linalg.solve(sing + reg, np.ones(n_terms))


def sheet_lift_ratio(stagger_deg: float, solidity: float, n_terms: int = 24, n_quad: int = 256) -> float:
    """Weinig's K = C_L / (2 pi sin alpha), C_L on the vector-mean velocity, from the vortex sheet."""
    a = sheet_coefficients(stagger_deg, solidity, n_terms, n_quad)
    return float(a[0] + 0.5 * a[1])


def sheet_cascade(stagger_deg: float, solidity: float, mean_angle: float,
                  n_terms: int = 24, n_quad: int = 256) -> dict:
    """C_L, K and the inlet/outlet angles (deg, project frame) at a given vector-mean angle."""
    k = sheet_lift_ratio(stagger_deg, solidity, n_terms, n_quad)
    bm = math.radians(mean_angle)
    alpha = bm - math.radians(stagger_deg)
    cl = 2 * math.pi * k * math.sin(alpha)
    s = 1.0 / solidity
    gamma = 0.5 * cl                 # Gamma = C_L W_m c / 2 with c = W_m = 1 (clockwise positive)
    ax, vm = math.cos(bm), math.sin(bm)
    return {"lift_ratio": k, "lift_coefficient": cl,
            "inlet_angle_deg": math.degrees(math.atan2(vm + gamma / (2 * s), ax)),
            "outlet_angle_deg": math.degrees(math.atan2(vm - gamma / (2 * s), ax))}


def main() -> int:
    from warp_opt.evaluate.reference import flat_plate_cascade

    print("Convergence of K with the number of Glauert terms N (Gauss points 256; last column:")
    print("N = 48 with 512 Gauss points), |K_N - K_ref| with K_ref = N 64, 1024 points:")
    cases = [(0.0, 1.0), (45.0, 1.0), (60.0, 1.0), (75.0, 1.5)]
    ns = (2, 4, 6, 8, 12, 16, 24)
    print("stagger solidity " + " ".join(f"{'N=' + str(m):>9s}" for m in ns) + "   N=48/512   K_ref")
    for st, so in cases:
        ref = sheet_lift_ratio(st, so, 64, 1024)
        errs = [abs(sheet_lift_ratio(st, so, m, 256) - ref) for m in ns]
        e32 = abs(sheet_lift_ratio(st, so, 48, 512) - ref)
        print(f"{st:7.0f} {so:8.2f} " + " ".join(f"{e:9.1e}" for e in errs) + f" {e32:9.1e}  {ref:.12f}")

    print("\nWeinig's K = C_L / (2 pi sin alpha) (on W_m), vortex sheet (N = 48, 512 Gauss points)")
    print("against the conformal mapping flat_plate_cascade (mean angle = stagger + 5 deg):")
    print("| stagger (deg) | solidity | K, vortex sheet | K, conformal mapping | relative difference |")
    print("|---|---|---|---|---|")
    worst = 0.0
    for st in (0.0, 15.0, 30.0, 45.0, 60.0, 75.0):
        for so in (0.5, 1.0, 1.5):
            ks = sheet_lift_ratio(st, so, 48, 512)
            km = flat_plate_cascade(st, so, mean_angle=st + 5.0).lift_ratio
            worst = max(worst, abs(ks / km - 1))
            print(f"| {st:.0f} | {so:.1f} | {ks:.9f} | {km:.9f} | {ks / km - 1:+.1e} |")
    x = math.pi / 2
    print(f"\nstagger 0, solidity 1: closed form tanh(pi/2)/(pi/2) = {math.tanh(x) / x:.12f}, "
          f"sheet {sheet_lift_ratio(0.0, 1.0, 32, 512):.12f}")
    for so in (0.2, 0.5, 0.8):
        x = math.pi * so / 2
        print(f"stagger 90, solidity {so}: closed form tan(x)/x = {math.tan(x) / x:.12f}, "
              f"sheet {sheet_lift_ratio(90.0, so, 48, 512):.12f}")
    # sign of the stagger: mirror symmetry K(-stagger) = K(stagger)
    print(f"mirror check: K(-45, 1) = {sheet_lift_ratio(-45.0, 1.0, 32, 512):.12f}")

    print("\nOutlet angle, solidity 1, incidence 5 deg to the vector-mean flow (docs table: 0.415, 30.467, 45.529):")
    print("| stagger | outlet, vortex sheet | outlet, conformal mapping | difference (deg) | C_L sheet | C_L mapping |")
    print("|---|---|---|---|---|---|")
    for st in (0.0, 30.0, 45.0):
        a = sheet_cascade(st, 1.0, st + 5.0, 48, 512)
        b = flat_plate_cascade(st, 1.0, mean_angle=st + 5.0)
        print(f"| {st:.0f} | {a['outlet_angle_deg']:.6f} | {b.outlet_angle_deg:.6f} | "
              f"{a['outlet_angle_deg'] - b.outlet_angle_deg:+.1e} | {a['lift_coefficient']:.6f} | "
              f"{b.lift_coefficient:.6f} |")
    print(f"\nlargest relative difference in K: {worst:.1e}")
    return 0 if worst < 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
