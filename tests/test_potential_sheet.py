"""The conformal-mapping flat-plate cascade against an independent exact method: a bound vortex
sheet on the straight plate with the periodic cascade kernel (docs/scripts/potential_vortex_sheet.py)."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

from warp_opt.evaluate.reference import flat_plate_cascade

_SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "scripts" / "potential_vortex_sheet.py"
_spec = importlib.util.spec_from_file_location("potential_vortex_sheet", _SCRIPT)
sheet = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sheet)


def test_sheet_matches_weinig_closed_forms():
    # the sheet on its own, at the two edges of Weinig's chart (the published closed forms)
    for solidity in (0.5, 1.0, 1.5):
        x = math.pi * solidity / 2
        assert sheet.sheet_lift_ratio(0.0, solidity) == pytest.approx(math.tanh(x) / x, rel=1e-10)
    x = math.pi * 0.5 / 2
    assert sheet.sheet_lift_ratio(90.0, 0.5) == pytest.approx(math.tan(x) / x, rel=1e-10)
    # and it is not trivially 1 (isolated plate) nor stagger-independent
    assert sheet.sheet_lift_ratio(45.0, 1.0) == pytest.approx(0.8127943917, abs=1e-9)


@pytest.mark.parametrize("stagger, solidity", [(30.0, 1.0), (45.0, 1.0), (60.0, 1.5), (-45.0, 0.5)])
def test_mapping_matches_vortex_sheet_at_intermediate_stagger(stagger, solidity):
    mean = stagger + math.copysign(5.0, stagger)
    exact = flat_plate_cascade(stagger, solidity, mean_angle=mean)
    ref = sheet.sheet_cascade(stagger, solidity, mean)
    assert exact.lift_ratio == pytest.approx(ref["lift_ratio"], rel=1e-5)
    assert exact.lift_coefficient == pytest.approx(ref["lift_coefficient"], rel=1e-5)
    assert exact.outlet_angle_deg == pytest.approx(ref["outlet_angle_deg"], abs=1e-5)
    assert exact.inlet_angle_deg == pytest.approx(ref["inlet_angle_deg"], abs=1e-5)
