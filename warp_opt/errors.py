"""Exceptions raised by warp-opt.  The CLI turns each into one line on stderr.

Every error a user can cause derives from :class:`WarpOptError`; its message names
the problem in words a user can act on.
"""


class WarpOptError(Exception):
    """Base class of all warp-opt errors a user can cause."""


class InputError(WarpOptError, ValueError):
    """Bad input: unreadable or malformed file, unknown group, wrong shape, non-finite values."""


class TangledMeshError(InputError):
    """The input mesh already has inverted, overlapping or degenerate elements."""


class GeometryError(WarpOptError, ValueError):
    """A design is geometrically invalid (negative thickness, self-intersection, overlap)."""


class MorphError(WarpOptError):
    """The morph could not reach a valid mesh."""


class InfeasibleDesign(MorphError):
    """A design that looks feasible but cannot get a valid mesh in this mode (e.g. a blade that
    would cross a fixed periodic boundary).  Reported as infeasible, exit status 1."""


def interruption(error: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt (a SIGINT's or SIGTERM's, see :mod:`warp_opt.cli`) that ``error``
    wraps, if any.  Numba's dispatcher turns one raised while it runs Python code of its own (a
    compiled function loaded from its cache) into ``SystemError: ... returned a result with an
    exception set``, the interrupt as its cause: a stop, not a failed design or a bug."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, KeyboardInterrupt):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None
