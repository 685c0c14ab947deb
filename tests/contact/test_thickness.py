"""The target's thickness along its facets' inward normals, against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.contact.target import RigidTarget, _ray_triangle_distance
from tetcontact.mesh.generate import generate_cached


def _brute_thickness(t: RigidTarget) -> float:
    """Every facet's inward ray against every boundary triangle."""
    f = t.n_triangles
    i, j = np.meshgrid(np.arange(f), np.arange(f), indexing="ij")
    i, j = i.ravel(), j.ravel()
    keep = i != j
    i, j = i[keep], j[keep]
    tri = t.points[t.triangles]
    d = _ray_triangle_distance(t.tri_centroids[i], -t.face_normals[i], tri[j, 0], tri[j, 1],
                               tri[j, 2])
    d = np.where(d > 1e-9 * t.tri_radius, d, np.inf)
    return float(d.min())


@pytest.mark.parametrize("thickness", [0.002, 0.02])
def test_plate_thickness(thickness):
    t = RigidTarget(generate_cached("box", lower=(-0.03, -0.03, -thickness),
                                    upper=(0.03, 0.03, 0.0), size=0.006))
    assert t.thickness_up_to(1.0) == pytest.approx(thickness, rel=1e-12)
    assert t.thickness_up_to(0.5 * thickness) == 0.5 * thickness  # capped
    assert t.thickness_up_to(1.0) == pytest.approx(_brute_thickness(t), rel=1e-12)


def test_ball_thickness_equals_brute_force(ball_mesh):
    t = RigidTarget(ball_mesh)
    # caps below, at and above the answer: the result never depends on the order asked
    small = t.thickness_up_to(0.01)
    full = t.thickness_up_to(10.0)
    assert small == 0.01
    assert full == pytest.approx(_brute_thickness(t), rel=1e-12)
    assert 0.09 < full <= 0.1  # the diameter, less the facets' sag
    assert RigidTarget(ball_mesh).thickness_up_to(10.0) == full


def test_convex_polytope_thickness_equals_brute_force(box_mesh):
    t = RigidTarget(box_mesh)
    assert t.thickness_up_to(10.0) == pytest.approx(_brute_thickness(t), rel=1e-12)
