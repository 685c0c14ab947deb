"""Point-in-tet (eq. 11), barycentric coordinates, point-triangle closest points."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.contact.geometry import (
    barycentric,
    closest_point_on_triangles,
    volume_criterion_inside,
)


def _random_tets(rng: np.random.Generator, k: int) -> np.ndarray:
    t = rng.normal(size=(k, 4, 3))
    return t + rng.uniform(-5, 5, (k, 1, 3))


def _convex_combos(rng: np.random.Generator, k: int, n_zero: int) -> np.ndarray:
    w = rng.random((k, 4))
    for row in w:
        row[rng.choice(4, n_zero, replace=False)] = 0.0
    return w / w.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("n_zero", [0, 1, 2, 3])  # interior, face, edge, vertex
def test_points_on_closed_tet_are_inside(n_zero):
    rng = np.random.default_rng(n_zero)
    tets = _random_tets(rng, 2000)
    w = _convex_combos(rng, 2000, n_zero)
    p = np.einsum("ki,kij->kj", w, tets)
    assert volume_criterion_inside(p, tets).all()
    assert np.allclose(barycentric(p, tets), w, atol=1e-9)


def test_volume_criterion_equals_barycentric_sign_test():
    rng = np.random.default_rng(7)
    k = 20000
    tets = _random_tets(rng, k)
    # Barycentric coordinates in [-0.5, 1.5] incl. exact zeros and slightly outside.
    w = rng.uniform(-0.5, 1.5, (k, 4))
    w[::5, 0] = 0.0
    w[1::5, 1] = -1e-6
    w[2::5, :2] = 0.0
    w[:, 3] = 1.0 - w[:, :3].sum(axis=1)
    p = np.einsum("ki,kij->kj", w, tets)
    lam = barycentric(p, tets)
    # Brute-force reference: all coordinates >= 0 up to round-off (|lambda| ~ 1e-13 here,
    # well inside the criterion's rtol and far from the 1e-6 outside offsets).
    expected = (lam >= -1e-11).all(axis=1)
    assert expected.sum() > 1000 and (~expected).sum() > 1000
    got = volume_criterion_inside(p, tets)
    assert np.array_equal(got, expected)


def test_volume_criterion_is_orientation_independent():
    rng = np.random.default_rng(3)
    tets = _random_tets(rng, 500)
    p = rng.normal(size=(500, 3)) + tets.mean(axis=1)
    flipped = tets[:, [0, 2, 1, 3]]
    assert np.array_equal(volume_criterion_inside(p, tets), volume_criterion_inside(p, flipped))


def _brute_closest(p, a, b, c, n=301):
    """Dense sampling of the triangle, then the minimum: an upper bound on the distance."""
    s, t = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    m = s + t <= 1
    s, t = s[m], t[m]
    out = np.empty(len(p))
    for i in range(len(p)):
        q = a[i] + s[:, None] * (b[i] - a[i]) + t[:, None] * (c[i] - a[i])
        out[i] = ((q - p[i]) ** 2).sum(axis=1).min()
    return out


def test_closest_point_on_triangles_is_on_triangle_and_optimal():
    rng = np.random.default_rng(11)
    k = 300
    a, b, c = rng.normal(size=(3, k, 3))
    p = rng.normal(scale=2.0, size=(k, 3))
    q, d2 = closest_point_on_triangles(p, a, b, c)
    assert np.allclose(d2, ((p - q) ** 2).sum(axis=1))
    # q lies on the triangle: barycentric weights in [0, 1], on the plane.
    n = np.cross(b - a, c - a)
    assert np.allclose(np.einsum("ij,ij->i", q - a, n), 0.0, atol=1e-10)
    tet = np.stack([a, b, c, a + n], axis=1)
    lam = barycentric(q, tet)
    assert (lam[:, :3] >= -1e-10).all() and np.allclose(lam[:, 3], 0.0, atol=1e-10)
    # Optimal: no sample of the triangle is closer (sampling only over-estimates).
    assert (d2 <= _brute_closest(p, a, b, c) + 1e-12).all()
    # Optimality condition: p - q is normal to the triangle within the face region, and
    # moving q along the triangle never decreases the distance (checked by sampling).
    assert np.allclose(np.sqrt(d2), np.sqrt(_brute_closest(p, a, b, c)), atol=0.02)


@pytest.mark.parametrize("n_zero", [0, 1, 2])  # face interior, edge, vertex
def test_closest_point_of_offset_surface_point(n_zero):
    rng = np.random.default_rng(20 + n_zero)
    k = 500
    a, b, c = rng.normal(size=(3, k, 3))
    w = rng.random((k, 3)) + 0.05
    for row in w:
        row[rng.choice(3, n_zero, replace=False)] = 0.0
    w /= w.sum(axis=1, keepdims=True)
    s = w[:, :1] * a + w[:, 1:2] * b + w[:, 2:] * c
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    if n_zero == 0:
        p = s + 0.3 * n  # straight above a face point: the foot is that point
        q, d2 = closest_point_on_triangles(p, a, b, c)
        assert np.allclose(q, s, atol=1e-12) and np.allclose(d2, 0.09)
    else:
        q, d2 = closest_point_on_triangles(s, a, b, c)  # points on edges / vertices
        assert np.allclose(q, s, atol=1e-12) and np.allclose(d2, 0.0, atol=1e-24)
