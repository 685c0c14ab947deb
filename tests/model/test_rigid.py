"""model/rigid.py: the placement x = Q (X - c) + c + d, its inverse, the rotation vector,
and the six components (prescribed integrals, loads as values)."""

import numpy as np
import pytest

from tetcontact.model.load import LoadTable
from tetcontact.model.motion import VelocityProfile
from tetcontact.model.rigid import RigidMotion, rotation_matrix, rotation_vector


@pytest.mark.parametrize("theta", [[0.0, 0.0, 0.3], [0.2, -0.5, 0.1], [0.0, 3.0, 0.0],
                                   [1e-10, 0.0, 0.0]])
def test_rotation_vector_inverts_rodrigues(theta):
    Q = rotation_matrix(theta)
    np.testing.assert_allclose(Q @ Q.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(Q) == pytest.approx(1.0)
    np.testing.assert_allclose(rotation_vector(Q), theta, atol=1e-12)


def test_a_quarter_turn_about_z_through_the_center():
    m = RigidMotion((1.0, 0.0, 0.0), motion=(None,) * 5 + (0.5 * np.pi,))
    pl = m.placement(m.prescribed(1.0))
    x = pl.to_world(np.array([[2.0, 0.0, 0.0]]))
    np.testing.assert_allclose(x, [[1.0, 1.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(pl.to_body(x), [[2.0, 0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(pl.rotate(np.array([[1.0, 0.0, 0.0]])), [[0.0, 1.0, 0.0]],
                               atol=1e-15)


def test_components_prescribed_loaded_fixed():
    table = VelocityProfile((0.0, 2.0, 2.0), (-1.0, -1.0, 0.0))
    m = RigidMotion((0.0, 0.0, 0.0), motion=(0.0, None, table, None, None, None),
                    load=(None, LoadTable((0.0, 4.0), (0.0, -8.0)), None, None, None, 3.0))
    np.testing.assert_array_equal(m.loaded, [1, 5])
    np.testing.assert_allclose(m.prescribed(3.0), [0.0, 0.0, -2.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(m.loads(1.0), [-2.0, 3.0])  # values, not integrated
    assert not m.is_fixed
    assert RigidMotion((0.0, 0.0, 0.0), motion=(0.0,) * 6).is_fixed
    with pytest.raises(ValueError, match="both prescribed and loaded"):
        RigidMotion((0.0, 0.0, 0.0), motion=(1.0,) + (None,) * 5, load=(1.0,) + (None,) * 5)
