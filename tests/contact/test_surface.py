"""ContactSurface: update(points) equals a fresh build, projection weights, frozen target."""

from __future__ import annotations

import numpy as np
import pytest
from contact_meshes import gmsh_ball
from scipy.spatial.transform import Rotation

from tetcontact.contact.detect import find_collision_nodes
from tetcontact.contact.geometry import closest_point_on_triangles
from tetcontact.contact.project import project_to_surface
from tetcontact.contact.rays import thickness_up_to
from tetcontact.contact.surface import ContactSurface, FrozenSurfaceError
from tetcontact.contact.target import RigidTarget
from tetcontact.errors import RunFailure
from tetcontact.mesh.tetmesh import TetMesh

R = 0.05
# every geometric attribute update() must refresh
GEOMETRY = ("points", "tet_centroids", "tet_radius", "tet_lower", "tet_upper", "bbox",
            "face_normals", "face_areas", "node_normals", "vertex_pseudonormals",
            "edge_pseudonormals", "tri_centroids", "tri_radii", "tri_radius",
            "layer_radius", "layer_thickness")
TOPOLOGY = ("tets", "triangles", "face_owner", "boundary_nodes", "layer_tets")


def _queries(surface: ContactSurface, rng: np.random.Generator, k: int = 1500) -> np.ndarray:
    lo, hi = surface.bbox
    d = hi - lo
    return np.concatenate([
        rng.uniform(lo - 0.5 * d, hi + 0.5 * d, (k, 3)),            # far, near, inside
        surface.points[surface.boundary_nodes[:200]],                # on vertices
        surface.tri_centroids[:200] - 1e-7 * surface.face_normals[:200],  # just inside
    ])


def _assert_same_surface(a: ContactSurface, b: ContactSurface, x: np.ndarray) -> None:
    """``a`` and ``b`` equal bitwise: attributes, trees (by query) and every query."""
    for name in TOPOLOGY + GEOMETRY:
        va, vb = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert va.dtype == vb.dtype and va.tobytes() == vb.tobytes(), name
    for tree in ("tet_tree", "tri_tree", "layer_tree"):
        assert getattr(a, tree).data.tobytes() == getattr(b, tree).data.tobytes(), tree
    pa, pb = project_to_surface(a, x), project_to_surface(b, x)
    for field in pa._fields:
        assert getattr(pa, field).tobytes() == getattr(pb, field).tobytes(), field
    ca, cb = find_collision_nodes(a, x), find_collision_nodes(b, x)
    assert np.array_equal(ca.index, cb.index) and np.array_equal(ca.tet, cb.tet)
    assert thickness_up_to(a, 1.0) == thickness_up_to(b, 1.0)
    assert [ids.tolist() for ids, _, _ in a.triangle_size_classes()] == [
        ids.tolist() for ids, _, _ in b.triangle_size_classes()]


@pytest.fixture(scope="module")
def ball() -> TetMesh:
    return gmsh_ball(R, 0.015)


def test_rigid_target_is_a_frozen_surface(ball):
    t = RigidTarget(ball)
    assert isinstance(t, ContactSurface) and t.frozen and t.name == "target"
    with pytest.raises(FrozenSurfaceError, match="target surface is frozen"):
        t.update(ball.points + 1.0)
    assert np.array_equal(t.points, ball.points)  # untouched
    _assert_same_surface(t, ContactSurface(ball), _queries(t, np.random.default_rng(0)))


def test_update_after_a_rigid_motion_equals_a_fresh_surface(ball):
    rng = np.random.default_rng(1)
    rot = Rotation.from_rotvec([0.3, -1.1, 0.7])
    shift = np.array([0.02, -0.01, 0.005])
    moved = rot.apply(ball.points) + shift
    s = ContactSurface(ball)
    x0 = _queries(s, rng)
    before = project_to_surface(s, x0)
    assert s.tri_tree.n and s.tet_tree.n  # built on the old coordinates: not kept
    thickness_up_to(s, 0.01)
    s.update(moved)
    assert not s.frozen
    fresh = ContactSurface(TetMesh(moved, ball.cells))
    _assert_same_surface(s, fresh, rot.apply(x0) + shift)
    # The moved query points project onto the moved closest points, same facets.
    after = project_to_surface(s, rot.apply(x0) + shift)
    # (a point closest to a shared vertex or edge may name another of its facets)
    same = before.triangle == after.triangle
    assert same.mean() > 0.9
    assert np.allclose(before.weights[same], after.weights[same], rtol=0, atol=1e-9)
    assert np.allclose(rot.apply(before.points) + shift, after.points, rtol=0, atol=1e-15)
    assert np.allclose(before.signed_distance, after.signed_distance, rtol=0, atol=1e-15)
    assert np.allclose(rot.apply(before.normals), after.normals, rtol=0, atol=1e-9)


def test_update_after_a_deformation_equals_a_fresh_surface(ball):
    p = ball.points
    # a smooth, orientation-keeping deformation: squash in z, shear, bulge in x
    deformed = np.column_stack([p[:, 0] * (1.0 + 4.0 * p[:, 2] ** 2 / R**2 * 0.1),
                                p[:, 1] + 0.3 * p[:, 2],
                                0.6 * p[:, 2] + 2.0 * p[:, 0] ** 2])
    s = ContactSurface(ball)
    s.update(deformed)
    fresh = ContactSurface(TetMesh(deformed, ball.cells))
    _assert_same_surface(s, fresh, _queries(fresh, np.random.default_rng(2)))
    assert s.layer_thickness != ContactSurface(ball).layer_thickness
    # and back: the original surface again, bitwise
    s.update(p)
    _assert_same_surface(s, ContactSurface(ball), _queries(s, np.random.default_rng(3)))


def test_update_refuses_inverted_tets_non_finite_points_and_wrong_shapes(ball):
    s = ContactSurface(ball, name="body B")
    mirrored = ball.points * np.array([1.0, 1.0, -1.0])  # every tet inverted
    with pytest.raises(RunFailure, match=r"body B surface: \d+ tet\(s\) flat or inverted"):
        s.update(mirrored)
    bad = ball.points.copy()
    bad[s.tets[5, 2]] = np.nan
    with pytest.raises(RunFailure, match=f"node {s.tets[5, 2]} has non-finite"):
        s.update(bad)
    with pytest.raises(ValueError, match=r"shape \(\d+, 3\)"):
        s.update(ball.points[:-1])
    assert s.points is not bad and np.array_equal(s.points, ball.points)


def test_update_of_a_tet10_surface_uses_the_corner_geometry():
    quad = gmsh_ball(R, 0.025, order=2)
    s = ContactSurface(quad)
    moved = quad.points * 1.1 + 0.01
    s.update(moved)
    lin = ContactSurface(TetMesh(moved, quad.cells[:, :4]))
    x = _queries(lin, np.random.default_rng(4))
    pa, pb = project_to_surface(s, x), project_to_surface(lin, x)
    assert pa.points.tobytes() == pb.points.tobytes()
    assert pa.weights.tobytes() == pb.weights.tobytes()


def _brute_force(surface: ContactSurface, x: np.ndarray):
    """Closest triangle of each point over all triangles, and the squared distance."""
    f = surface.n_triangles
    tri = surface.points[surface.triangles]
    _, d2 = closest_point_on_triangles(
        np.repeat(x, f, axis=0), *(np.tile(tri[:, i], (len(x), 1)) for i in range(3)))
    d2 = d2.reshape(len(x), f)
    return d2.argmin(axis=1), d2.min(axis=1)


def test_projection_weights_against_brute_force(ball):
    s = ContactSurface(ball)
    rng = np.random.default_rng(5)
    x = _queries(s, rng, 800)
    n_vertex = min(200, s.boundary_nodes.size)
    proj = project_to_surface(s, x)
    w = proj.weights
    assert w.shape == (len(x), 3)
    assert np.abs(w.sum(axis=1) - 1.0).max() <= 1e-15
    assert w.min() >= -1e-15 and w.max() <= 1.0 + 1e-15
    corners = s.points[s.triangles[proj.triangle]]
    rebuilt = np.einsum("ki,kij->kj", w, corners)
    # a few ulps of the coordinates
    assert np.abs(rebuilt - proj.points).max() <= 8 * np.finfo(float).eps * R
    # The facet and distance are those of a brute-force search over every triangle.
    j, d2 = _brute_force(s, x)
    assert np.allclose(np.abs(proj.signed_distance), np.sqrt(d2), rtol=1e-12, atol=0)
    same = proj.triangle == j
    assert same.mean() > 0.95  # the rest are ties at shared edges and vertices
    # On a shared vertex or edge the weights name the same point from either facet.
    other = s.points[s.triangles[j[~same]]]
    q, _ = closest_point_on_triangles(x[~same], other[:, 0], other[:, 1], other[:, 2])
    assert np.allclose(q, proj.points[~same], rtol=0, atol=1e-15)
    # At a vertex the weights are exactly one corner.
    at_vertex = np.arange(800, 800 + n_vertex)
    assert (np.sort(w[at_vertex], axis=1) == [0.0, 0.0, 1.0]).all()


def test_empty_projection_has_weights(ball):
    p = project_to_surface(ContactSurface(ball), np.empty((0, 3)))
    assert p.weights.shape == (0, 3) and p.triangle.shape == (0,)


def test_projection_is_bitwise_the_brute_force_minimum(ball):
    """The pruned search returns exactly what testing every triangle returns: the same
    closest point, facet (lowest index among equal distances), weights and distance."""
    from tetcontact.contact.geometry import closest_point_parts

    s = ContactSurface(ball)
    rng = np.random.default_rng(6)
    x = np.concatenate([_queries(s, rng, 600),
                        rng.normal(size=(300, 3)) * 10 * R])  # far from the surface
    proj = project_to_surface(s, x)
    pts, tri = s.points, s.triangles
    f = s.n_triangles
    for lo in range(0, len(x), 100):
        xs = x[lo:lo + 100]
        k = len(xs)
        q, d2, region, ub, uc = closest_point_parts(
            np.repeat(xs, f, axis=0), *(np.tile(pts[tri[:, i]], (k, 1)) for i in range(3)))
        d2 = d2.reshape(k, f)
        j = d2.argmin(axis=1)  # the first (lowest index) of equal minima
        rows = np.arange(k) * f + j
        w = np.stack([1.0 - ub[rows] - uc[rows], ub[rows], uc[rows]], axis=1)
        w[region[rows] == 5, 0] = 0.0
        sl = slice(lo, lo + k)
        assert np.array_equal(proj.triangle[sl], j)
        assert proj.points[sl].tobytes() == q[rows].tobytes()
        assert proj.weights[sl].tobytes() == w.tobytes()
        assert np.abs(proj.signed_distance[sl]).tobytes() == np.sqrt(d2[np.arange(k), j]).tobytes()


def test_compiled_pair_filter_gives_the_numpy_result(ball, monkeypatch):
    from tetcontact.contact import kernels

    s = ContactSurface(ball)
    rng = np.random.default_rng(8)
    x = np.concatenate([_queries(s, rng, 1000), rng.normal(size=(300, 3)) * 10 * R])
    compiled = project_to_surface(s, x)
    monkeypatch.setattr(kernels, "HAVE_NUMBA", False)
    plain = project_to_surface(s, x)
    for field in compiled._fields:
        assert getattr(compiled, field).tobytes() == getattr(plain, field).tobytes(), field
