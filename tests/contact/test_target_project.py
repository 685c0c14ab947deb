"""RigidTarget precomputation and project_to_surface against brute force and the sphere."""

from __future__ import annotations

import numpy as np
import pytest
from contact_meshes import gmsh_ball

from tetcontact.contact.detect import find_collision_nodes
from tetcontact.contact.geometry import closest_point_on_triangles
from tetcontact.contact.project import project_to_surface
from tetcontact.contact.target import RigidTarget
from tetcontact.mesh.tetmesh import TetMesh

R = 0.05


@pytest.fixture(scope="module")
def ball_target(ball_mesh):
    return RigidTarget(ball_mesh)


def test_boundary_triangles_are_closed_and_outward(ball_target):
    t = ball_target
    # Closed surface: every edge is shared by exactly two triangles, in opposite senses.
    e = np.concatenate([t.triangles[:, [0, 1]], t.triangles[:, [1, 2]], t.triangles[:, [2, 0]]])
    directed = {tuple(r) for r in e}
    assert len(directed) == len(e) and all((b, a) in directed for a, b in directed)
    # Outward on a sphere: normal along the radius; the areas add up to about 4 pi R^2.
    radial = t.tri_centroids / np.linalg.norm(t.tri_centroids, axis=1)[:, None]
    assert (np.einsum("ij,ij->i", t.face_normals, radial) > 0.9).all()
    assert np.allclose(np.linalg.norm(t.face_normals, axis=1), 1.0)
    assert abs(t.face_areas.sum() / (4 * np.pi * R**2) - 1.0) < 0.03
    nn = t.node_normals[t.boundary_nodes]
    assert np.allclose(np.linalg.norm(nn, axis=1), 1.0)


def test_layer_thickness(ball_target):
    t = ball_target
    assert t.layer_thickness > 0
    # Brute force: height of each face's owner over that face, 3 V / A.
    tets = t.points[t.tets[t.face_owner]]
    heights = []
    for tet, tri, n in zip(tets, t.points[t.triangles], t.face_normals, strict=True):
        apex = [v for v in tet if not any(np.array_equal(v, w) for w in tri)][0]
        heights.append(abs(np.dot(apex - tri[0], n)))
    assert np.isclose(t.layer_thickness, min(heights), rtol=1e-12)
    # Not larger than the shortest edge of the layer tets that touch the boundary by a
    # face (the height is at most each apex edge).
    c = t.points[t.tets[t.face_owner]]
    edges = np.linalg.norm(c[:, [0, 0, 0, 1, 1, 2]] - c[:, [1, 2, 3, 2, 3, 3]], axis=2)
    assert t.layer_thickness <= edges.max(axis=1).min()
    assert t.layer_thickness <= np.linalg.norm(
        t.points[t.tets[t.layer_tets]].max(1) - t.points[t.tets[t.layer_tets]].min(1), axis=1
    ).min()
    # Layer tets are those with a boundary node, and they include every face owner.
    on_b = np.isin(t.tets, t.boundary_nodes).any(axis=1)
    assert np.array_equal(t.layer_tets, np.flatnonzero(on_b))
    assert np.isin(t.face_owner, t.layer_tets).all()


def test_tet10_target_uses_corner_geometry():
    quad = gmsh_ball(R, 0.02, order=2)
    lin = RigidTarget(TetMesh(quad.points, quad.cells[:, :4]))
    t = RigidTarget(quad)
    key = np.sort(np.sort(t.triangles, axis=1), axis=0)
    assert np.array_equal(key, np.sort(np.sort(lin.triangles, axis=1), axis=0))
    assert t.layer_thickness == lin.layer_thickness and t.tets.shape[1] == 4


def _brute_projection(t: RigidTarget, x: np.ndarray):
    f = t.n_triangles
    tri = t.points[t.triangles]
    q, d2 = closest_point_on_triangles(
        np.repeat(x, f, axis=0), *(np.tile(tri[:, i], (len(x), 1)) for i in range(3))
    )
    d2 = d2.reshape(len(x), f)
    j = d2.argmin(axis=1)
    return q.reshape(len(x), f, 3)[np.arange(len(x)), j], d2.min(axis=1)


def _shell_points(rng, k, r_lo, r_hi):
    v = rng.normal(size=(k, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return v * rng.uniform(r_lo, r_hi, (k, 1))


def test_projection_equals_brute_force(ball_target):
    rng = np.random.default_rng(1)
    x = np.concatenate(
        [
            _shell_points(rng, 400, 0.9 * R, 1.1 * R),
            rng.uniform(-2 * R, 2 * R, (200, 3)),  # incl. deep inside and far outside
            ball_target.points[ball_target.boundary_nodes[:50]],  # on vertices
        ]
    )
    proj = project_to_surface(ball_target, x)
    q, d2 = _brute_projection(ball_target, x)
    assert np.allclose(np.abs(proj.signed_distance), np.sqrt(d2), rtol=1e-12, atol=1e-15)
    # The closest point is unique for almost every point; where it is, it is the same.
    assert np.mean(np.linalg.norm(proj.points - q, axis=1) < 1e-12) > 0.99


def test_projection_lies_on_its_triangle_and_near_the_sphere(ball_target):
    t = ball_target
    rng = np.random.default_rng(2)
    x = _shell_points(rng, 3000, R - 0.5 * t.layer_thickness, R + t.layer_thickness)
    proj = project_to_surface(t, x)
    tri = t.points[t.triangles[proj.triangle]]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = t.face_normals[proj.triangle]
    assert np.allclose(np.einsum("ij,ij->i", proj.points - a, n), 0.0, atol=1e-15)
    _, on_tri = closest_point_on_triangles(proj.points, a, b, c)
    assert (on_tri <= (1e-12 * R) ** 2).all()
    # Facet error: the faceted surface lies between radii R - s and R, with s the
    # largest distance of facet points from the sphere (at the closest point to the
    # centre). With |x| = R + delta and |x - p| <= |delta| + s one gets
    # |p - R x/|x||^2 <= s^2 + (R/|x|) ((|delta| + s)^2 - m^2), m the distance of |x| from
    # the shell [R - s, R].
    corners = t.points[t.triangles]
    _, d2_centre = closest_point_on_triangles(
        np.zeros((t.n_triangles, 3)), corners[:, 0], corners[:, 1], corners[:, 2]
    )
    s = R - np.sqrt(d2_centre.min())
    assert 0 < s < 0.012**2 / (2 * R)  # about the sagitta h^2 / (8 R) of the facets
    rx = np.linalg.norm(x, axis=1)
    delta = rx - R
    m = np.maximum(0.0, np.maximum(rx - R, (R - s) - rx))
    bound = np.sqrt(s**2 + (R / rx) * ((np.abs(delta) + s) ** 2 - m**2))
    err = np.linalg.norm(proj.points - R * x / rx[:, None], axis=1)
    assert (err <= bound * (1 + 1e-9)).all()
    # Normals: unit, outward (close to radial on a sphere).
    assert np.allclose(np.linalg.norm(proj.normals, axis=1), 1.0)
    assert (np.einsum("ij,ij->i", proj.normals, x / rx[:, None]) > 0.9).all()
    # The move to the surface is along the normal: x - p = signed_distance * n.
    assert np.allclose(x - proj.points, proj.signed_distance[:, None] * proj.normals, atol=1e-12)


def test_signed_distance_sign_agrees_with_volume_criterion(ball_target):
    t = ball_target
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            _shell_points(rng, 3000, 0.8 * R, 1.1 * R),
            t.tri_centroids - 1e-6 * t.face_normals,
            t.tri_centroids + 1e-6 * t.face_normals,
            t.points[t.triangles[:, [0, 1]]].mean(1) + 1e-6 * t.node_normals[t.triangles[:, 0]],
        ]
    )
    proj = project_to_surface(t, x)
    inside = np.zeros(len(x), dtype=bool)
    inside[find_collision_nodes(t, x).index] = True
    assert np.array_equal(proj.signed_distance < 0, inside)
    given = project_to_surface(t, x, inside=inside)
    assert np.array_equal(given.signed_distance, proj.signed_distance)


def test_normal_on_a_flat_face_is_its_own_at_every_edge_and_vertex():
    # A floor's top face, triangulated: points on its inner edges and vertices (zero
    # distance), and a hair above them, get the face normal. The node normals of a
    # triangle that reaches the floor's border took in its side faces (a tilt of 2e-2
    # of a contact node's frame once), and the edge direction x - p a hair above an edge
    # is the round-off of the point.
    from tetcontact.mesh.generate import generate_box

    t = RigidTarget(generate_box((-0.01, -0.01, -0.02), (0.04, 0.04, 0.0), size=0.01))
    top = np.flatnonzero(np.all(np.abs(t.points[t.triangles][:, :, 2]) < 1e-12, axis=1))
    tri = t.triangles[top]
    inner = (np.abs(t.points[:, :2] - 0.015).max(axis=1) < 0.025 - 1e-9)  # off the border
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    edges = edges[inner[edges].any(axis=1)]  # an edge with an end off the border
    on_edge = t.points[edges].mean(axis=1)
    vertices = t.points[np.unique(tri[inner[tri]])]
    x = np.concatenate([on_edge, vertices, on_edge + [3e-18, -2e-18, 4e-14]])
    proj = project_to_surface(t, x)
    assert np.abs(proj.signed_distance).max() <= 1e-13
    assert np.abs(proj.normals - [0.0, 0.0, 1.0]).max() <= 1e-12, \
        np.abs(proj.normals - [0.0, 0.0, 1.0]).max(axis=1).max()
