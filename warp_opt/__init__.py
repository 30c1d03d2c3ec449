"""warp-opt: adapt an existing CFD mesh to a new boundary instead of regenerating it.

The morph is the paper's constrained Laplacian smoothing (eqs. 3-4) with the
relaxation-halving check (eq. 8), judged by the mean-ratio quality (eqs. 5-11),
after a predictor that carries large boundary motions into the interior.

The layers, lowest first (each imports only from those below it):
``errors``/``util`` -> ``mesh`` -> ``io``, ``linalg``, ``geometry``, ``plotting`` ->
``morph``, ``meshing`` -> ``evaluate`` -> ``cases`` -> ``optimize`` -> ``bench`` -> ``cli``.
"""
from warp_opt.errors import GeometryError, InputError, MorphError, TangledMeshError, WarpOptError
from warp_opt.io import read_mesh, write_mesh
from warp_opt.mesh import (
                           BoundaryGroup,
                           BoundaryMotion,
                           Displace,
                           Mesh,
                           PeriodicPair,
                           Rotate,
                           Topology,
                           Translate,
                           Treatment,
                           treatment_for_mode,
)
from warp_opt.morph import Morpher, MorphOptions, MorphResult
from warp_opt.optimize.callback import RunStore
from warp_opt.optimize.loop import OptimizationResult, run_optimization
from warp_opt.optimize.problem import CascadeProblem
from warp_opt.version import __version__

__all__ = [
    "BoundaryGroup", "BoundaryMotion", "CascadeProblem", "Displace", "GeometryError", "InputError", "Mesh",
    "MorphError", "MorphOptions", "MorphResult", "Morpher", "OptimizationResult", "PeriodicPair", "Rotate", "RunStore",
    "TangledMeshError", "Topology", "Translate", "Treatment", "WarpOptError", "__version__", "read_mesh",
    "run_optimization", "treatment_for_mode", "write_mesh",
]
