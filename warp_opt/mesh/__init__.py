"""The mesh layer: the Mesh model, element quality, boundary motions and their treatment.

Everything above this layer (morphing, meshing, evaluation, optimisation) works on a
:class:`Mesh`; nothing here knows about any of them.
"""
from warp_opt.mesh.boundary import BoundaryMotion, Displace, Rotate, Translate, Treatment, displacement_motion
from warp_opt.mesh.model import BoundaryGroup, Mesh, PeriodicPair, Topology, signed_volumes
from warp_opt.mesh.modes import MODES, pair_by_translation, treatment_for_mode
from warp_opt.mesh.quality import QualityStats, mean_ratio, quality_stats

__all__ = [
    "BoundaryGroup", "BoundaryMotion", "Displace", "MODES", "Mesh", "PeriodicPair", "QualityStats",
    "Rotate", "Topology", "Translate", "Treatment", "displacement_motion", "mean_ratio",
    "pair_by_translation", "quality_stats", "signed_volumes", "treatment_for_mode",
]
