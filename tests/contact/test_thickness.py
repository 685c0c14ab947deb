"""The target's thickness along its facets' inward normals, against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.contact.rays import ray_triangle_distance, segments_through, thickness_up_to
from tetcontact.contact.target import RigidTarget
from tetcontact.mesh.generate import generate_cached


def _brute_thickness(t: RigidTarget) -> float:
    """Every facet's inward ray against every boundary triangle."""
    f = t.n_triangles
    i, j = np.meshgrid(np.arange(f), np.arange(f), indexing="ij")
    i, j = i.ravel(), j.ravel()
    keep = i != j
    i, j = i[keep], j[keep]
    tri = t.points[t.triangles]
    d = ray_triangle_distance(t.tri_centroids[i], -t.face_normals[i], tri[j, 0], tri[j, 1],
                               tri[j, 2])
    d = np.where(d > 1e-9 * t.tri_radius, d, np.inf)
    return float(d.min())


@pytest.mark.parametrize("thickness", [0.002, 0.02])
def test_plate_thickness(thickness):
    t = RigidTarget(generate_cached("box", lower=(-0.03, -0.03, -thickness),
                                    upper=(0.03, 0.03, 0.0), size=0.006,
                                    surface_only=True))
    assert thickness_up_to(t, 1.0) == pytest.approx(thickness, rel=1e-12)
    assert thickness_up_to(t, 0.5 * thickness) == 0.5 * thickness  # capped
    assert thickness_up_to(t, 1.0) == pytest.approx(_brute_thickness(t), rel=1e-12)


def test_ball_thickness_equals_brute_force(ball_mesh):
    t = RigidTarget(ball_mesh)
    # caps below, at and above the answer: the result never depends on the order asked
    small = thickness_up_to(t, 0.01)
    full = thickness_up_to(t, 10.0)
    assert small == 0.01
    assert full == pytest.approx(_brute_thickness(t), rel=1e-12)
    assert 0.09 < full <= 0.1  # the diameter, less the facets' sag
    assert thickness_up_to(RigidTarget(ball_mesh), 10.0) == full


def test_convex_polytope_thickness_equals_brute_force(box_mesh):
    t = RigidTarget(box_mesh)
    assert thickness_up_to(t, 10.0) == pytest.approx(_brute_thickness(t), rel=1e-12)


def test_segments_through_a_plate_and_chords_of_a_ball(ball_mesh):
    plate = RigidTarget(generate_cached("box", lower=(-0.03, -0.03, -0.002),
                                        upper=(0.03, 0.03, 0.0), size=0.006,
                                        surface_only=True))
    start = np.array([[0, 0, 0.001], [0, 0, 0.001], [0.01, 0, 0.0005], [0, 0, 0.001]])
    end = np.array([[0, 0, -0.003], [0, 0, -0.001], [0.02, 0, 0.0005], [0.004, 0, -0.003]])
    # through; ends inside (a plain penetration); above it; obliquely through
    assert segments_through(plate, start, end).tolist() == [True, False, False, True]
    ball = RigidTarget(ball_mesh)
    # chords between points just outside the faceted surface dip in by their sag only
    a = np.linspace(0.0, 1.0, 20)
    p = 1.0001 * np.c_[0.05 * np.cos(a), 0.05 * np.sin(a), 0.0 * a]
    assert not segments_through(ball, p[:-1], p[1:]).any()
    assert segments_through(ball, np.array([[0.06, 0.0, 0.0]]), np.array([[-0.06, 0.0, 0.0]]))[0]
