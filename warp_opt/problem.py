"""Alias kept so that scripts importing ``warp_opt.problem`` keep working: the pymoo Problem
(:mod:`warp_opt.optimize.problem`), the ``[optimization]`` spec (:mod:`warp_opt.optimize.spec`)
and the loop (:mod:`warp_opt.optimize.loop`), under their old common name."""
from warp_opt.optimize.context import mesh_digest
from warp_opt.optimize.loop import (
                                    OptimizationResult,
                                    check_resumable,
                                    make_algorithm,
                                    run_description,
                                    run_optimization,
)
from warp_opt.optimize.problem import CascadeProblem, Design, record_out
from warp_opt.optimize.spec import (
                                    ALGORITHMS,
                                    DERIVED,
                                    ERROR,
                                    EVALUATION,
                                    FAIL_G,
                                    GEOMETRY,
                                    MESH,
                                    OK,
                                    PENALTY,
                                    STATUSES,
                                    OptimizationSpec,
                                    Variable,
                                    evaluator_config,
                                    optimization_spec,
)

__all__ = [
    "ALGORITHMS", "DERIVED", "ERROR", "EVALUATION", "FAIL_G", "GEOMETRY", "MESH", "OK", "PENALTY", "STATUSES",
    "CascadeProblem", "Design", "OptimizationResult", "OptimizationSpec", "Variable", "check_resumable",
    "evaluator_config", "make_algorithm", "mesh_digest", "optimization_spec", "record_out", "run_description",
    "run_optimization",
]
