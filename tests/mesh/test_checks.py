import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.mesh.checks import REORIENT_PERMUTATION, orient_and_check, tet_quality, tet_volumes
from tetcontact.mesh.generate import generate_box

MID_EDGES = [(0, 1), (1, 2), (2, 0), (0, 3), (2, 3), (1, 3)]


def test_unit_tet_volume_sign():
    points = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert np.isclose(tet_volumes(points, np.array([[0, 1, 2, 3]]))[0], 1 / 6)
    assert np.isclose(tet_volumes(points, np.array([[0, 2, 1, 3]]))[0], -1 / 6)


def test_flipped_tet4_are_reoriented():
    mesh = generate_box(size=0.4)
    cells = mesh.cells.copy()
    flip = np.arange(len(cells)) % 3 == 0
    cells[flip] = cells[flip][:, [0, 2, 1, 3]]
    fixed = orient_and_check(mesh.points, cells)
    assert (tet_volumes(mesh.points, fixed) > 0).all()
    assert np.array_equal(fixed, mesh.cells)


def test_flipped_tet10_keep_mid_edge_nodes_at_edge_midpoints():
    mesh = generate_box(size=0.4, order=2)
    cells = mesh.cells.copy()
    flip = np.arange(len(cells)) % 2 == 0
    cells[flip] = cells[flip][:, REORIENT_PERMUTATION]
    assert (tet_volumes(mesh.points, cells)[flip] < 0).all()
    fixed = orient_and_check(mesh.points, cells)
    x = mesh.points[fixed]
    assert (tet_volumes(mesh.points, fixed) > 0).all()
    for k, (i, j) in enumerate(MID_EDGES):
        assert np.allclose(x[:, 4 + k], 0.5 * (x[:, i] + x[:, j]))


def test_tet10_swap_of_corners_1_2_without_mid_edge_fix_would_break_midpoints():
    # guards the permutation: swapping only corners misplaces mid-edge nodes
    mesh = generate_box(size=0.6, order=2)
    wrong = mesh.cells[:, [0, 2, 1, 3, 4, 5, 6, 7, 8, 9]]
    x = mesh.points[wrong]
    assert not np.allclose(x[:, 4], 0.5 * (x[:, 0] + x[:, 1]))


def test_zero_volume_element_is_named():
    mesh = generate_box(size=0.4)
    cells = mesh.cells.copy()
    cells[17, 3] = cells[17, 0]
    with pytest.raises(InputError, match=r"^element 17 has zero volume"):
        orient_and_check(mesh.points, cells)


def test_non_finite_coordinates_name_the_element():
    mesh = generate_box(size=0.4)
    points = mesh.points.copy()
    node = mesh.cells[5, 2]
    points[node, 1] = np.nan
    first = int(np.argmax((mesh.cells == node).any(axis=1)))
    with pytest.raises(InputError, match=rf"element {first} has non-finite coordinates"):
        orient_and_check(points, mesh.cells)


def test_out_of_range_node_index_is_rejected():
    mesh = generate_box(size=0.6)
    cells = mesh.cells.copy()
    cells[2, 1] = mesh.n_points
    with pytest.raises(InputError, match="element 2 refers to node"):
        orient_and_check(mesh.points, cells)


def test_quality_regular_tet_is_one_and_sliver_is_small():
    regular = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    sliver = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0.5, 0.5, 1e-3]])
    cells = np.array([[0, 1, 2, 3]])
    assert np.isclose(tet_quality(regular, cells)[0], 1.0)
    assert tet_quality(sliver, cells)[0] < 0.02
    flat = sliver.copy()
    flat[3, 2] = 0.0
    assert tet_quality(flat, cells)[0] == 0.0


def test_generated_mesh_quality_in_unit_interval():
    mesh = generate_box(size=0.3)
    q = tet_quality(mesh.points, mesh.cells)
    assert (q > 0).all() and (q <= 1).all()
    assert q.mean() > 0.5


def test_overlapping_cells_found_by_face_orientation():
    from tetcontact.mesh.checks import find_overlapping_cells, orient_and_check

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, 1], [0.3, 0.1, 0.5],
                    [0.2, 0.2, -1]], dtype=float)
    # apexes 3 and 5 on opposite sides of the face (0, 1, 2): a valid pair
    good = orient_and_check(pts, np.array([[0, 1, 2, 3], [0, 1, 2, 5]]))
    assert find_overlapping_cells(good).shape == (0, 2)
    # apexes 3 and 4 on the same side: folded
    folded = orient_and_check(pts, np.array([[0, 1, 2, 3], [0, 1, 2, 4]]))
    assert find_overlapping_cells(folded).tolist() == [[0, 1]]
    # three tets on one face: flagged although two of them are a valid pair
    three = orient_and_check(pts, np.array([[0, 1, 2, 3], [0, 1, 2, 5], [0, 2, 1, 4]]))
    assert len(find_overlapping_cells(three)) >= 1


@pytest.mark.parametrize("n", [1, 3])
def test_structured_meshes_do_not_overlap(n):
    from tetcontact.mesh.checks import find_overlapping_cells
    from tetcontact.mesh.structured import box_tets

    points, cells = box_tets(n)
    assert find_overlapping_cells(cells).shape == (0, 2)
