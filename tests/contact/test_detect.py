"""find_collision_nodes and penetration_depth against brute force over all target tets."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.contact.detect import find_collision_nodes, penetration_depth
from tetcontact.contact.geometry import volume_criterion_inside
from tetcontact.contact.project import project_to_surface
from tetcontact.contact.target import RigidTarget


def brute_inside(target: RigidTarget, x: np.ndarray) -> np.ndarray:
    """For each point: is it inside any target tet? Every (point, tet) pair is tested.

    Barycentric coordinates of all pairs (one matrix product per chunk) keep the pairs
    with all coordinates > -1e-6, a much looser test than eq. (11) with rtol 1e-9; eq. (11)
    then decides on those, so the answer is the brute-force eq. (11) answer.
    """
    corners = target.points[target.tets]
    d = corners[:, 3]
    mat = np.stack([corners[:, i] - d for i in range(3)], axis=2)  # (m, 3, 3)
    inv = np.linalg.inv(mat)
    out = np.zeros(len(x), dtype=bool)
    chunk = max(1, 4_000_000 // target.n_tets)
    for s in range(0, len(x), chunk):
        p = x[s : s + chunk]
        lam = np.einsum("mij,kmj->kmi", inv, p[:, None, :] - d[None])
        lam_min = np.minimum(lam.min(axis=2), 1.0 - lam.sum(axis=2))
        ki, mi = np.nonzero(lam_min > -1e-6)
        ok = volume_criterion_inside(p[ki], corners[mi])
        out[s + ki[ok]] = True
    return out


def _clouds(target: RigidTarget, rng: np.random.Generator) -> np.ndarray:
    lo, hi = target.bbox
    span = hi - lo
    pts = target.points[target.tets]
    tri = target.points[target.triangles]
    n = target.face_normals
    h = target.layer_thickness
    clouds = [
        rng.uniform(lo - 0.2 * span, hi + 0.2 * span, (1500, 3)),  # random, around
        target.points[np.unique(target.tets)],  # on vertices
        tri.mean(axis=1),  # on boundary faces
        0.5 * (tri[:, 0] + tri[:, 1]),  # on boundary edges
        pts.mean(axis=1)[:400],  # tet centroids
        0.5 * (pts[:400, 0] + pts[:400, 2]),  # interior edges
        tri.mean(axis=1) + 1e-7 * h * n,  # just outside
        tri.mean(axis=1) - 1e-7 * h * n,  # just inside
        tri.mean(axis=1) - 0.5 * h * n,  # within the layer
    ]
    g = np.linspace(0.0, 1.0, 14)
    grid = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    clouds.append(lo - 0.1 * span + grid * 1.2 * span)  # structured grid
    return np.concatenate(clouds)


@pytest.mark.parametrize("mesh_name", ["ball_mesh", "box_mesh"])
def test_find_collision_nodes_equals_brute_force(mesh_name, request):
    target = RigidTarget(request.getfixturevalue(mesh_name))
    x = _clouds(target, np.random.default_rng(5))
    expected = np.flatnonzero(brute_inside(target, x))
    hits = find_collision_nodes(target, x)
    assert np.array_equal(hits.index, expected)
    # The reported tet contains its node.
    assert volume_criterion_inside(x[hits.index], target.points[target.tets[hits.tet]]).all()
    # Cost grows with candidates: far fewer pair tests than nodes x elements.
    assert hits.n_tested < 0.05 * hits.n_candidates * target.n_tets
    nodes, tets = hits  # architecture contract: unpacks as (nodes, tets)
    assert nodes is hits.index and tets is hits.tet


def test_margin_and_candidates_do_not_change_the_result(ball_mesh):
    target = RigidTarget(ball_mesh)
    x = np.random.default_rng(2).uniform(-0.07, 0.07, (3000, 3))
    base = find_collision_nodes(target, x)
    wide = find_collision_nodes(target, x, margin=0.01)
    assert np.array_equal(base.index, wide.index) and wide.n_candidates >= base.n_candidates
    sub = np.arange(0, 3000, 3)
    part = find_collision_nodes(target, x, candidates=sub)
    assert np.array_equal(part.index, np.intersect1d(base.index, sub))


def test_points_outside_bbox_are_not_tested(ball_mesh):
    target = RigidTarget(ball_mesh)
    far = np.random.default_rng(0).uniform(0.2, 0.3, (500, 3))
    hits = find_collision_nodes(target, far)
    assert hits.index.size == 0 and hits.n_candidates == 0 and hits.n_tested == 0


def test_layer_only_finds_the_nodes_inside_layer_tets(ball_mesh):
    target = RigidTarget(ball_mesh)
    x = _clouds(target, np.random.default_rng(9))
    full = find_collision_nodes(target, x)
    layer = find_collision_nodes(target, x, layer_only=True)
    assert np.isin(layer.tet, target.layer_tets).all()
    assert set(layer.index) <= set(full.index)
    # Every node inside some layer tet is found (brute force over the layer tets).
    corners = target.points[target.tets[target.layer_tets]]
    m = len(corners)
    inside_layer = np.array(
        [volume_criterion_inside(np.repeat(p[None], m, 0), corners).any() for p in x[full.index]]
    )
    assert np.array_equal(layer.index, full.index[inside_layer])


def test_penetration_depth(ball_mesh):
    target = RigidTarget(ball_mesh)
    x = np.random.default_rng(4).uniform(-0.06, 0.06, (2000, 3))
    depth = penetration_depth(target, x)
    inside = brute_inside(target, x)
    assert (depth >= 0).all() and (depth[~inside] == 0).all()
    proj = project_to_surface(target, x)
    assert np.allclose(depth[inside], -proj.signed_distance[inside], rtol=0, atol=1e-15)
    # Depth below a faceted sphere of radius R: within the facet error of R - |x|.
    r = np.linalg.norm(x[inside], axis=1)
    assert np.all(np.abs(depth[inside] - (0.05 - r)) <= 1e-3)
