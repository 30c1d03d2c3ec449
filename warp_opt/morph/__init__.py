"""Mesh morphing: smoothers (one per file), the predictor, and the driver."""
from warp_opt.morph.driver import METHODS, Morpher, MorphOptions, MorphReport, MorphResult, warm_up  # noqa: F401
