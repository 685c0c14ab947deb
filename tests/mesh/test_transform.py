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
