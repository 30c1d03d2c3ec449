"""The 2D cascade case (``kind = "cascade2d"``, the default).

It builds the base blade from ``[blade]``, meshes its periodic passage with gmsh
(``[cascade]``, ``[mesh]``), applies the design change of ``[design]`` (blade parameters
that differ from the base, and/or a rigid pitchwise shift of the blade, fixed or found from
a target gap), and morphs the base mesh in the case's mode.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from warp_opt.cases.spec import Case, CaseKind, with_boundary_table
from warp_opt.errors import InputError
from warp_opt.geometry import BladeParams, Gap, blade_contour, check_cascade, gap_to_curve, neighbour_gap
from warp_opt.geometry.cascade import check_inside_fixed_passage
from warp_opt.mesh.boundary import BoundaryMotion, Displace, Treatment
from warp_opt.mesh.model import Mesh
from warp_opt.mesh.modes import treatment_for_mode
from warp_opt.meshing.passage import passage_mesh
from warp_opt.util.schema import REQUIRED, check_table

DESIGN_KEYS = {"pitchwise_shift": (float, 0.0), "target_gap": (float, 0.0),
               "gap_reference": (str, "periodic")}
TABLES = {
    "cascade": {"pitch": (float, REQUIRED), "x_inlet": (float, REQUIRED), "x_outlet": (float, REQUIRED),
                "periodic_shape": (str, "camber"), "blade_le": (list, [0.0, 0.0])},
    "blade": None,    # BladeParams names, checked by BladeParams.from_mapping
    "design": None,   # BladeParams names plus DESIGN_KEYS
}


def _check_table(name: str, values: dict) -> dict:
    if name == "blade":
        BladeParams.from_mapping(values)
        return dict(values)
    extra = {k: v for k, v in values.items() if k in DESIGN_KEYS}
    params = {k: v for k, v in values.items() if k not in DESIGN_KEYS}
    BladeParams.from_mapping(params)
    return {**params, **check_table(f"[{name}]", extra, DESIGN_KEYS)}


def _check(tables: dict) -> None:
    if tables["design"]["gap_reference"] not in ("periodic", "neighbour"):
        raise InputError("[design] gap_reference: 'periodic' or 'neighbour'")
    if tables["cascade"]["pitch"] <= 0:
        raise InputError("[cascade] pitch must be positive")


@dataclass
class Built:
    """Everything a run needs: base geometry and mesh, the new design, the motion, the treatment."""

    case: Case
    base: object            # BladeGeometry
    new: object             # BladeGeometry of the changed design
    mesh: Mesh
    motion: BoundaryMotion
    treatment: Treatment
    shift: float
    periodic_curves: list = field(default_factory=list)   # initial periodic boundaries (ordered polylines)
    contour: np.ndarray = None       # (n, 2) the new blade where it goes (shift included)
    neighbour_gap: Gap = None        # its gap to the periodic neighbour


def contour_size(case: Case) -> int:
    """Contour points at the case's mesh size: the blade refines with the mesh (even, >= 8)."""
    m = case.table("mesh")
    return max(8, 2 * int(round(m["n_points"] / m["size"] / 2)))


def base_geometry(case: Case, params=None):
    c = case.table("cascade")
    p = params or BladeParams.from_mapping(case.table("blade"))
    return blade_contour(p, contour_size(case), le=tuple(c["blade_le"]))


def base_mesh(case: Case, geometry=None, threads: int = 1, write: str | None = None) -> Mesh:
    c, m = case.table("cascade"), case.table("mesh")
    g = geometry if geometry is not None else base_geometry(case)
    return passage_mesh(g.contour, c["pitch"], camber=g.camber, x_inlet=c["x_inlet"], x_outlet=c["x_outlet"],
                        h_far=(m["h_far"] or None), growth=m["growth"], size_factor=m["size"],
                        periodic_shape=c["periodic_shape"], algorithm=m["algorithm"] or "frontal-delaunay",
                        threads=threads, write=write)


def design_params(case: Case, overrides: dict | None = None):
    """The changed design's BladeParams: base values, then [design] overrides, then ``overrides``."""
    values = dict(case.table("blade"))
    values.update({k: v for k, v in case.table("design").items() if k not in DESIGN_KEYS})
    values.update(overrides or {})
    return BladeParams.from_mapping(values)


def narrowest_gap(contour: np.ndarray, case: Case, curves: list):
    """The case's gap (a Gap: distance, where): to the initial periodic boundaries, or to the
    periodic neighbour (the contour shifted by the pitch vector)."""
    if case.table("design")["gap_reference"] == "neighbour":
        return neighbour_gap(contour, case.table("cascade")["pitch"])
    return min((gap_to_curve(contour, c) for c in curves), key=lambda g: g.distance)


def gap(contour: np.ndarray, case: Case, curves: list) -> float:
    return float(narrowest_gap(contour, case, curves).distance)


def _shift_for_gap(contour, case: Case, curves, target: float) -> float:
    """Pitchwise shift (towards +y) that leaves a gap of ``target`` to the periodic boundaries."""
    from scipy.optimize import brentq
    pitch = case.table("cascade")["pitch"]
    g = lambda s: gap(contour + np.array([0.0, s]), case, curves) - target  # noqa: E731
    if g(0.0) <= 0:
        raise InputError(f"{case.path}: the base blade's gap is already below the target gap")
    hi = 0.01 * pitch
    while g(hi) > 0:
        hi *= 1.5
        if hi > pitch:
            raise InputError(f"{case.path}: no pitchwise shift reaches the target gap")
    return brentq(g, hi / 1.5 if hi > 0.01 * pitch else 0.0, hi, xtol=1e-12 * pitch)


def build_case(case: Case, threads: int = 1, overrides: dict | None = None, mesh: Mesh | None = None,
               base=None, curves: list | None = None, treatment: Treatment | None = None) -> Built:
    """Base mesh (or the given one) + the design change -> the motion of the blade nodes.

    base, curves, treatment : the base geometry, the base mesh's periodic polylines and the
    mode's treatment, when the caller already has them (an optimisation builds them once).
    Raises GeometryError / InfeasibleDesign when the design is rejected."""
    base = base if base is not None else base_geometry(case)
    mesh = mesh if mesh is not None else base_mesh(case, base, threads)
    if curves is None:
        curves = [mesh.boundary_polyline("periodic_lower"), mesh.boundary_polyline("periodic_upper")]
    params = design_params(case, overrides)
    new = blade_contour(params, contour_size(case), le=tuple(case.table("cascade")["blade_le"]))
    d = case.table("design")
    contour = new.contour
    shift = d["pitchwise_shift"]
    if d["target_gap"]:
        shift = _shift_for_gap(contour, case, curves, d["target_gap"] * case.table("cascade")["pitch"])
    contour = contour + np.array([0.0, shift])
    neighbour = check_cascade(contour, case.table("cascade")["pitch"])
    if case.mode == "fixed":
        check_inside_fixed_passage(contour, curves)
    blade = mesh.blade_nodes
    motion = BoundaryMotion([Displace(blade, contour - mesh.points[blade])])
    if treatment is None:
        treatment = with_boundary_table(case, treatment_for_mode(mesh, case.mode))
    return Built(case, base, new, mesh, motion, treatment, shift, curves, contour, neighbour)




KIND = CaseKind("cascade2d", TABLES, build_case, check_table=_check_table, check=_check)
