import numpy as np
import pytest

from tetcontact.mesh.boundary import (
    boundary_nodes,
    compute_boundary,
    extract_boundary,
    face_normals,
    orient_like_boundary,
)
from tetcontact.mesh.checks import tet_volumes
from tetcontact.mesh.generate import generate_box, generate_sphere

UNIT_TET = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])


def test_single_tet_has_four_outward_faces():
    faces = extract_boundary(np.array([[0, 1, 2, 3]]))
    normals, areas = face_normals(UNIT_TET, faces)
    centroid = UNIT_TET.mean(axis=0)
    face_centres = UNIT_TET[faces].mean(axis=1)
    assert faces.shape == (4, 3)
    assert (np.einsum("ij,ij->i", normals, face_centres - centroid) > 0).all()
    assert np.allclose(np.sort(areas), [0.5, 0.5, 0.5, np.sqrt(3) / 2])


def test_shared_face_of_two_tets_is_interior():
    points = np.vstack([UNIT_TET, [[1.0, 1.0, 1.0]]])
    cells = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    cells[1] = cells[1][[0, 2, 1, 3]] if tet_volumes(points, cells[1:])[0] < 0 else cells[1]
    faces = extract_boundary(cells)
    keys = {tuple(sorted(f)) for f in faces.tolist()}
    assert len(faces) == 6
    assert (1, 2, 3) not in keys


@pytest.mark.parametrize("order", [1, 2])
def test_box_boundary_area_closure_and_divergence(order):
    length = 2.0
    mesh = generate_box(lower=(-1, -1, -1), upper=(1, 1, 1), size=0.7, order=order)
    b = compute_boundary(mesh)
    face_centres = mesh.points[b.faces[:, :3]].mean(axis=1)
    volume = tet_volumes(mesh.points, mesh.cells).sum()
    assert b.faces.shape[1] == (3 if order == 1 else 6)
    assert np.isclose(b.areas.sum(), 6 * length**2, rtol=1e-12)
    # closed surface: sum of n dA vanishes
    assert np.allclose((b.normals * b.areas[:, None]).sum(axis=0), 0.0, atol=1e-12)
    # divergence theorem with div x = 3: sum (x . n) A = 3 V (exact on flat faces)
    flux = np.einsum("ij,ij->i", face_centres, b.normals) @ b.areas
    assert np.isclose(flux, 3 * volume, rtol=1e-12)


def test_sphere_normals_point_outward():
    centre = np.array([0.1, -0.2, 0.3])
    mesh = generate_sphere(center=centre, radius=1.0, size=0.4)
    b = compute_boundary(mesh)
    face_centres = mesh.points[b.faces].mean(axis=1)
    assert (np.einsum("ij,ij->i", b.normals, face_centres - centre) > 0).all()
    assert np.allclose(np.linalg.norm(b.normals, axis=1), 1.0)


def test_tet10_boundary_nodes_include_mid_edge_nodes():
    mesh = generate_box(size=0.5, order=2)
    b = compute_boundary(mesh)
    on_surface = np.isclose(mesh.points, 0.0) | np.isclose(mesh.points, 1.0)
    assert np.array_equal(b.nodes, np.flatnonzero(on_surface.any(axis=1)))
    assert np.array_equal(boundary_nodes(b.faces), b.nodes)
    # mid-edge nodes of each face sit at the midpoints of its corner edges
    x = mesh.points[b.faces]
    assert np.allclose(x[:, 3], 0.5 * (x[:, 0] + x[:, 1]))
    assert np.allclose(x[:, 4], 0.5 * (x[:, 1] + x[:, 2]))
    assert np.allclose(x[:, 5], 0.5 * (x[:, 2] + x[:, 0]))


def test_orient_like_boundary_restores_outward_order():
    mesh = generate_box(size=0.5)
    faces = mesh.face_groups["xmax"]
    flipped = faces[:, [0, 2, 1]]
    restored = orient_like_boundary(mesh.cells, flipped)
    normals, _ = face_normals(mesh.points, restored)
    assert np.allclose(normals, [1.0, 0.0, 0.0])


def _reference_boundary(cells):
    """The boundary by ``np.unique`` on sorted corner rows (the straightforward method)."""
    from tetcontact.mesh.boundary import _all_faces

    faces = _all_faces(cells)
    keys = np.sort(faces[:, :3], axis=1)
    _, first, counts = np.unique(keys, axis=0, return_index=True, return_counts=True)
    return faces[np.sort(first[counts == 1])]


@pytest.mark.parametrize("packed", [True, False])
@pytest.mark.parametrize("order", [1, 2])
def test_extract_boundary_equals_reference(monkeypatch, packed, order):
    from tetcontact.mesh.structured import add_midedge_nodes, box_tets

    p, c = box_tets(3, jitter=0.2, seed=3)
    if order == 2:
        p, c = add_midedge_nodes(p, c)
    rng = np.random.default_rng(5)
    c = c[rng.permutation(len(c))]
    # a non-manifold face: a third tet on the interior face of two others
    c = np.vstack([c, c[:1]])
    if not packed:
        monkeypatch.setattr("tetcontact.mesh.boundary._PACKED_KEY_MAX_NODES", 0)
    got = extract_boundary(c)
    np.testing.assert_array_equal(got, _reference_boundary(c))
    assert got.dtype == np.int64


def test_extract_boundary_of_no_cells():
    assert extract_boundary(np.zeros((0, 4), dtype=np.int64)).shape == (0, 3)


@pytest.mark.parametrize("packed", [True, False])
def test_orient_like_boundary_with_given_boundary_and_fallback(monkeypatch, packed):
    mesh = generate_box(size=0.5)
    if not packed:
        monkeypatch.setattr("tetcontact.mesh.boundary._PACKED_KEY_MAX_NODES", 0)
    bnd = extract_boundary(mesh.cells)
    rng = np.random.default_rng(0)
    groups = np.vstack([mesh.face_groups["xmax"], mesh.face_groups["ymin"]])
    scrambled = np.array([row[rng.permutation(3)] for row in groups])
    interior = np.array([[0, 1, 2]])  # not a boundary face (kept as given)
    faces = np.vstack([scrambled, interior, scrambled[:2]])
    want = np.vstack([groups, interior, groups[:2]])
    np.testing.assert_array_equal(orient_like_boundary(mesh.cells, faces, boundary=bnd), want)
    np.testing.assert_array_equal(orient_like_boundary(mesh.cells, faces), want)


def test_compute_boundary_is_cached_on_the_mesh():
    from tetcontact.mesh.boundary import boundary_faces
    from tetcontact.mesh.transform import translate

    mesh = generate_box(size=0.5)
    b = compute_boundary(mesh)
    assert compute_boundary(mesh) is b
    assert boundary_faces(mesh) is b.faces
    np.testing.assert_array_equal(b.faces, extract_boundary(mesh.cells))
    for a in b:
        assert not a.flags.writeable
    # new coordinates: same faces, new normals
    mesh.points = mesh.points * 2.0
    b2 = compute_boundary(mesh)
    assert b2 is not b and b2.faces is b.faces
    np.testing.assert_allclose(b2.areas, 4.0 * b.areas)
    # new cells: recomputed
    mesh.cells = mesh.cells.copy()
    assert boundary_faces(mesh) is not b.faces
    np.testing.assert_array_equal(boundary_faces(mesh), b.faces)
    # a moved copy shares the faces and gets its own normals
    moved = translate(mesh, [1.0, 0.0, 0.0])
    assert boundary_faces(moved) is boundary_faces(mesh)
    np.testing.assert_array_equal(compute_boundary(moved).normals, compute_boundary(mesh).normals)
