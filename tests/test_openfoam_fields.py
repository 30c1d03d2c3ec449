"""Reading a field file's patch values: uniform and nonuniform, scalar and vector, one shape each."""
import numpy as np
import pytest

from warp_opt.evaluate import EvaluationError
from warp_opt.evaluate.openfoam.fields import patch_values

FIELD = """FoamFile
{
    version     2.0;
    format      ascii;
    class       volVectorField;
    object      U;
}
dimensions      [0 1 -1 0 0 0 0];
internalField   uniform (0 0 0);
boundaryField
{
    inlet
    {
        type            fixedValue;
        value           uniform (10 2 0);
    }
    outlet
    {
        type            inletOutlet;
        inletValue      uniform (0 0 0);
        value           nonuniform List<vector> 2((1 2 3) (4 5 6));
    }
    blade
    {
        type            noSlip;
    }
    wall
    {
        type            fixedValue;
        value           uniform 3.5;
    }
    side
    {
        type            calculated;
        value           nonuniform List<scalar> 3(1 2 3);
    }
}
"""


@pytest.fixture
def field(tmp_path):
    path = tmp_path / "U"
    path.write_text(FIELD)
    return path


def test_a_uniform_vector_is_one_row_per_face(field):
    v = patch_values(field, "inlet", 4)
    assert v.shape == (4, 3) and np.all(v == [10.0, 2.0, 0.0])


def test_a_uniform_scalar_is_one_value_per_face(field):
    v = patch_values(field, "wall", 3)
    assert v.shape == (3,) and np.all(v == 3.5)


def test_nonuniform_values_keep_their_shape(field):
    assert patch_values(field, "outlet", 2).tolist() == [[1, 2, 3], [4, 5, 6]]
    assert patch_values(field, "side", 3).tolist() == [1, 2, 3]


def test_a_patch_without_a_value_or_a_missing_patch_is_an_evaluation_error(field):
    with pytest.raises(EvaluationError, match="blade has no value"):
        patch_values(field, "blade", 1)
    with pytest.raises(EvaluationError, match="no patch nowhere"):
        patch_values(field, "nowhere", 1)
