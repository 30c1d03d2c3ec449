"""What a process builds once per case and reuses for every design: the base geometry and
mesh, the Morpher (topology, units, weights and the predictor's factorisation cached in it)
and the evaluator; a few per process, keyed by the case's settings."""
from __future__ import annotations

import time
from collections import OrderedDict

from warp_opt.cases import Case, base_geometry, base_mesh
from warp_opt.evaluate import get_evaluator
from warp_opt.mesh.modes import treatment_for_mode
from warp_opt.morph import Morpher
from warp_opt.util.hashing import array_digest


def mesh_digest(mesh) -> str:
    """sha256 of the base mesh's points and cells: equal meshes give equal morphs."""
    return array_digest(mesh.points, mesh.cells)


class Context:
    """What a process builds once per case: base geometry and mesh, Morpher, evaluator."""

    def __init__(self, case: Case, evaluator_name: str, evaluator_options: dict, evaluator=None):

        t0 = time.perf_counter()
        self.base = base_geometry(case)
        self.mesh = base_mesh(case, self.base)
        self.treatment = treatment_for_mode(self.mesh, case.mode)
        morph = case.table("morph")
        self.morpher = Morpher(self.mesh, self.treatment, min_quality=case.min_quality,
                               min_relative_quality=case.table("case")["min_relative_quality"],
                               method=morph["method"],
                               predictor_steps=morph["predictor_steps"])
        self.evaluator = evaluator if evaluator is not None else get_evaluator(evaluator_name, **evaluator_options)
        self.curves = [self.mesh.boundary_polyline("periodic_lower"), self.mesh.boundary_polyline("periodic_upper")]
        self.digest = mesh_digest(self.mesh)
        self.seconds = time.perf_counter() - t0


_CONTEXTS: OrderedDict = OrderedDict()   # key -> Context, a few per process (tests build several)
_MAX_CONTEXTS = 4


def context_for(key: str, build) -> Context:
    ctx = _CONTEXTS.get(key)
    if ctx is None:
        ctx = build()
        _CONTEXTS[key] = ctx
        while len(_CONTEXTS) > _MAX_CONTEXTS:
            _CONTEXTS.popitem(last=False)
    _CONTEXTS.move_to_end(key)
    return ctx


