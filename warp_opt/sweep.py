"""Alias of :mod:`warp_opt.optimize.sweep`, kept so that scripts importing ``warp_opt.sweep`` keep working."""
import sys

import warp_opt.optimize.sweep

# The alias is the module itself, so attribute access and monkeypatching behave as on it.
sys.modules[__name__] = warp_opt.optimize.sweep
