"""The consistent surface mass matrix and the traction recovered from nodal forces
(tetcontact.fem.surface), on a flat patch of tri3 and of tri6 facets."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.fem.surface import consistent_traction, surface_mass_matrix, tributary_areas


def _patch(order: int, k: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """A k x k grid of right triangles on [0, 2] x [0, 1] (z = 0), tri3 or tri6 (mid-edge
    nodes at the edge midpoints), a little distorted so that no facet is like another."""
    g = np.linspace(0.0, 1.0, k + 1)
    X, Y = np.meshgrid(2.0 * g, g, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    inner = (pts[:, 0] > 0) & (pts[:, 0] < 2) & (pts[:, 1] > 0) & (pts[:, 1] < 1)
    pts[inner, :2] += 0.05 * np.sin(7.0 * pts[inner, :2])
    idx = np.arange(X.size).reshape(k + 1, k + 1)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    tri = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    if order == 1:
        return pts, tri
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(edges, axis=0, return_inverse=True)
    mids = 0.5 * (pts[uniq[:, 0]] + pts[uniq[:, 1]])
    m = len(tri)
    mid_idx = len(pts) + inv.reshape(3, m).T  # (m, 3): edges 01, 12, 20
    return np.concatenate([pts, mids]), np.concatenate([tri, mid_idx], axis=1)


@pytest.mark.parametrize("order", [1, 2])
def test_mass_matrix_sums_to_the_area_and_its_rows_to_the_tributary_areas(order):
    pts, faces = _patch(order)
    M = surface_mass_matrix(pts, faces)
    assert abs(M - M.T).max() <= 1e-15 * abs(M).max()  # summation order only
    assert M.sum() == pytest.approx(2.0, rel=1e-12)  # the patch's area [m^2]
    np.testing.assert_allclose(np.asarray(M.sum(axis=1)).ravel(), tributary_areas(pts, faces),
                               rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("order", [1, 2])
def test_traction_in_the_facets_span_is_recovered_from_its_consistent_loads(order):
    pts, faces = _patch(order)
    x, y = pts[:, 0], pts[:, 1]
    t = np.stack([1.0 + 2.0 * x - y, 3.0 * y, x * y if order == 2 else x + y], axis=1)
    f = surface_mass_matrix(pts, faces) @ t  # consistent nodal loads [N]
    loaded = np.ones(len(pts), dtype=bool)
    np.testing.assert_allclose(consistent_traction(pts, faces, f, loaded), t, atol=1e-12)


def test_uniform_traction_on_tri6_loads_no_corner_yet_is_recovered_everywhere():
    """A uniform traction's consistent loads on tri6 are zero at the corners (so force over
    tributary area is 0/0 there); the recovery gives the traction at every node."""
    pts, faces = _patch(2)
    t = np.tile([2.0e5, -1.0e5, 3.0e5], (len(pts), 1))
    f = surface_mass_matrix(pts, faces) @ t
    corners = np.unique(faces[:, :3])
    assert np.abs(f[corners]).max() < 1e-9 * np.abs(f).max()
    got = consistent_traction(pts, faces, f, np.ones(len(pts), dtype=bool))
    np.testing.assert_allclose(got, t, rtol=1e-12)


def test_unloaded_facets_stay_zero():
    pts, faces = _patch(1)
    loaded = pts[:, 0] < 0.6
    f = np.where(loaded[:, None], 1.0, 0.0) * np.array([0.0, 0.0, 1.0])
    t = consistent_traction(pts, faces, f, loaded)
    touched = np.unique(faces[loaded[faces].any(axis=1)])
    far = np.setdiff1d(np.arange(len(pts)), touched)
    assert far.size and np.all(t[far] == 0.0)
    assert np.all(t[loaded, 2] > 0.0)
