"""Blade geometry: parameterised cascade blades and the polyline checks behind them.

* :mod:`.blade`: the design variables (:class:`BladeParams`, :data:`PARAMETERS`),
  the fixed-size contour (:func:`blade_contour` -> :class:`BladeGeometry`) and
  the design checks (bounds, periodic neighbour, gap profile).
* :mod:`.dca`: a second, classical family (double circular arc) with the same
  output type.
* :mod:`.contour`: polyline utilities (area, arc length, self-intersection,
  segment distances, gap to a curve or to the periodic neighbour).
"""
from warp_opt.geometry.blade import (
    PARAMETERS,
    BladeGeometry,
    BladeParams,
    GapProfile,
    assemble_geometry,
    blade_contour,
    check_bounds,
    check_cascade,
    check_contour,
    check_finite,
    gap_profile,
    parameter_bounds,
)
from warp_opt.geometry.contour import (
    Gap,
    arc_length,
    crossings,
    gap_to_curve,
    is_simple,
    neighbour_gap,
    point_to_polyline,
    polygon_area,
    self_intersections,
)
from warp_opt.geometry.dca import DCA_PARAMETERS, DCAParams, dca_contour  # noqa: F401
