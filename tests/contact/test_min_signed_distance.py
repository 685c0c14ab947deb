"""min_signed_distance: the smallest signed distance of a point set, computed from the
points that can hold it, equals the minimum over every point's projection bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.contact import project
from tetcontact.contact.project import min_signed_distance, project_to_surface
from tetcontact.contact.target import RigidTarget


@pytest.mark.parametrize("mesh_name", ["ball_mesh", "box_mesh"])
def test_equals_the_minimum_of_every_projection(request, mesh_name):
    target = RigidTarget(request.getfixturevalue(mesh_name))
    rng = np.random.default_rng(3)
    lo, hi = target.points.min(axis=0), target.points.max(axis=0)
    span = hi - lo
    centre = 0.5 * (lo + hi)
    for case in range(12):
        # a cloud beside the target (most points far off), some cases reaching inside
        shift = np.array([1.0 + 0.1 * (case - 6), 0.0, 0.0]) * span
        x = centre + shift + rng.uniform(-0.6, 0.6, size=(400, 3)) * span
        full = project_to_surface(target, x).signed_distance.min()
        assert min_signed_distance(target, x) == full
    # points deep inside (the minimum is far from the surface), on the surface, none
    inside = centre + rng.uniform(-0.1, 0.1, size=(50, 3)) * span
    far = centre + np.array([3.0, 0.0, 0.0]) * span + rng.uniform(-0.1, 0.1, (50, 3)) * span
    x = np.vstack([far, inside])
    assert min_signed_distance(target, x) == project_to_surface(target, x).signed_distance.min()
    x = target.points[target.boundary_nodes]
    assert min_signed_distance(target, x) == project_to_surface(target, x).signed_distance.min()
    assert min_signed_distance(target, np.empty((0, 3))) == np.inf


def test_the_far_points_are_left_out(ball_mesh, monkeypatch):
    target = RigidTarget(ball_mesh)
    seen = []
    real = project.project_to_surface
    monkeypatch.setattr(project, "project_to_surface",
                        lambda t, x, *a: seen.append(len(x)) or real(t, x, *a))
    rng = np.random.default_rng(0)
    r = np.linalg.norm(target.points, axis=1).max()
    # a ball of points touching the target: only the near cap is projected
    d = rng.normal(size=(2000, 3))
    x = np.array([2.0 * r, 0.0, 0.0]) + r * d / np.linalg.norm(d, axis=1)[:, None]
    min_signed_distance(target, x)
    assert seen and seen[0] < 0.25 * len(x)


@pytest.mark.parametrize("mesh_name", ["ball_mesh", "box_mesh"])
def test_project_near_is_exact_where_a_search_reads_it(request, mesh_name):
    """project_near: the points inside, near or marked exact get project_to_surface's
    projection bit for bit; the others a positive lower bound of their distance."""
    target = RigidTarget(request.getfixturevalue(mesh_name))
    rng = np.random.default_rng(5)
    lo, hi = target.points.min(axis=0), target.points.max(axis=0)
    span = hi - lo
    centre = 0.5 * (lo + hi)
    x = centre + np.array([0.6, 0.0, 0.0]) * span + rng.uniform(-0.8, 0.8, (600, 3)) * span
    exact = rng.random(600) < 0.1
    beyond = 0.01 * float(np.linalg.norm(span))
    full = project_to_surface(target, x)
    got = project.project_near(target, x, exact, beyond)
    bounded = got.triangle < 0
    assert bounded.any() and (~bounded).any()
    assert not (bounded & exact).any()
    # every point within `beyond` of the surface, or inside, is exact
    assert not (bounded & (full.signed_distance <= beyond)).any()
    for a, b in zip(got, full, strict=True):
        assert np.array_equal(np.asarray(a)[~bounded], np.asarray(b)[~bounded])
    d = got.signed_distance[bounded]
    assert (d > beyond).all() and (d <= full.signed_distance[bounded]).all()
    assert np.array_equal(got.points[bounded], x[bounded])
    # nothing far: the plain projection
    near = project.project_near(target, x[~bounded], exact[~bounded], beyond)
    assert np.array_equal(near.signed_distance, full.signed_distance[~bounded])
