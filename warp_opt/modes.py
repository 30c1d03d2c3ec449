"""Alias of :mod:`warp_opt.mesh.modes`, kept so that scripts importing ``warp_opt.modes`` keep working."""
import sys

import warp_opt.mesh.modes

# The alias is the module itself, so attribute access and monkeypatching behave as on it.
sys.modules[__name__] = warp_opt.mesh.modes
