import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.mesh.checks import tet_volumes
from tetcontact.mesh.generate import generate_box
from tetcontact.mesh.transform import rotate, scale, translate


@pytest.fixture(scope="module")
def box():
    return generate_box(lower=(0, 0, 0), upper=(1, 2, 3), size=0.8)


def test_translate_moves_points_and_keeps_volumes(box):
    moved = translate(box, (1.0, -2.0, 0.5))
    assert np.allclose(moved.points - box.points, [1.0, -2.0, 0.5])
    assert np.allclose(tet_volumes(moved.points, moved.cells), tet_volumes(box.points, box.cells))


def test_rotate_quarter_turn_about_z(box):
    turned = rotate(box, axis=(0, 0, 2), angle_deg=90.0, center=(1.0, 0.0, 0.0))
    expected = np.column_stack([1.0 - box.points[:, 1], box.points[:, 0] - 1.0, box.points[:, 2]])
    assert np.allclose(turned.points, expected)
    assert np.allclose(tet_volumes(turned.points, turned.cells), tet_volumes(box.points, box.cells))


def test_scale_multiplies_volumes_by_cube(box):
    big = scale(box, 2.0, center=(0.5, 1.0, 1.5))
    assert np.allclose(tet_volumes(big.points, big.cells), 8 * tet_volumes(box.points, box.cells))
    assert np.allclose(
        big.points.mean(axis=0) - (0.5, 1, 1.5), 2 * (box.points.mean(axis=0) - (0.5, 1, 1.5))
    )


def test_transform_copies_groups(box):
    moved = translate(box, (0, 0, 1))
    moved.node_groups["xmin"][0] = -1
    moved.face_groups["xmin"][0, 0] = -1
    assert box.node_groups["xmin"][0] >= 0 and box.face_groups["xmin"][0, 0] >= 0
    assert sorted(moved.node_groups) == sorted(box.node_groups)


def test_bad_transform_arguments_raise_input_error(box):
    with pytest.raises(InputError):
        scale(box, -1.0)
    with pytest.raises(InputError):
        rotate(box, (0, 0, 0), 10.0)
    with pytest.raises(InputError):
        translate(box, (1.0, 2.0))


# --- directions that underflow or overflow a plain norm, and overflowing transforms


def test_unit_vector_of_tiny_and_huge_vectors():
    from tetcontact.mesh.transform import unit_vector

    assert np.array_equal(unit_vector((1e-300, 0, 0)), [1.0, 0.0, 0.0])
    assert np.allclose(unit_vector((1e308, 1e308, 0)), [2**-0.5, 2**-0.5, 0.0], rtol=1e-15)
    assert np.allclose(unit_vector((0, -3e-305, 4e-305)), [0.0, -0.6, 0.8], rtol=1e-15)
    for bad in [(0, 0, 0), (1e-310, 0, 0), (np.inf, 0, 0)]:
        with pytest.raises(InputError):
            unit_vector(bad)


@pytest.mark.parametrize(("axis", "same_as"), [((1e-300, 0, 0), (1, 0, 0)),
                                                ((1e308, 1e308, 0), (1, 1, 0)),
                                                ((0, -1.7e308, 0), (0, -1, 0))])
def test_rotation_about_a_tiny_or_huge_axis_is_not_dropped(box, axis, same_as):
    # a norm of 1e308 components overflowed: the unit axis became 0 and the rotation the
    # identity; a 1e-300 axis underflowed to "rotation axis must be non-zero"
    from tetcontact.mesh.transform import rotation_matrix

    r = rotation_matrix(axis, 30.0)
    assert np.allclose(r, rotation_matrix(same_as, 30.0), rtol=0, atol=1e-15)
    assert not np.allclose(r, np.eye(3))
    turned = rotate(box, axis, 30.0)
    assert np.allclose(turned.points, rotate(box, same_as, 30.0).points, rtol=0, atol=1e-14)


def test_huge_angle_is_reduced_exactly():
    import math

    from tetcontact.mesh.transform import rotation_matrix

    # deg2rad(1e308) loses the angle modulo 360 entirely; fmod is exact
    reduced = math.fmod(1e308, 360.0)
    assert np.allclose(rotation_matrix((1, 0, 0), 1e308), rotation_matrix((1, 0, 0), reduced),
                       rtol=0, atol=1e-15)
    assert np.array_equal(rotation_matrix((0, 0, 1), 90.0), rotation_matrix((0, 0, 1), 450.0))
    with pytest.raises(InputError, match="angle must be finite"):
        rotation_matrix((1, 0, 0), np.inf)


@pytest.mark.parametrize("transform", ["scale", "translate"])
def test_transform_that_overflows_is_refused(box, transform, recwarn):
    with pytest.raises(InputError, match="not finite"):
        if transform == "scale":
            scale(box, 1e308)  # the box reaches 3 m: 3e308 overflows
        else:
            translate(scale(box, 1e306), (0.0, 0.0, 1.79e308))  # 1.79e308 + 3e306
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
