"""Consistent nodal forces of a uniform pressure and traction on boundary facets and the
follower pressure's load stiffness (fem/loads.py), on tri3 and tri6 facets."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.fem.loads import (
    pressure_load_stiffness,
    surface_pressure_forces,
    surface_traction_forces,
)
from tetcontact.mesh.boundary import extract_boundary
from tetcontact.mesh.structured import add_midedge_nodes, box_tets


def _top(order):
    P, C = box_tets(2, jitter=0.1)
    if order == 2:
        P, C = add_midedge_nodes(P, C)
    F = extract_boundary(C)
    return P, F[np.all(P[F][:, :, 2] > 1 - 1e-9, axis=1)]


@pytest.mark.parametrize("order", [1, 2])
def test_resultants_of_a_pressure_and_a_traction(order):
    P, top = _top(order)  # the unit square z = 1, outward normal +z
    f = surface_pressure_forces(P, top, 3.0).reshape(-1, 3)
    assert f.sum(axis=0) == pytest.approx([0.0, 0.0, -3.0], abs=1e-14)  # inward: -z
    t = surface_traction_forces(P, top, [1.0, -2.0, 0.5]).reshape(-1, 3)
    assert t.sum(axis=0) == pytest.approx([1.0, -2.0, 0.5], abs=1e-14)
    if order == 2:  # a uniform pressure on flat tri6 facets loads the mid-edge nodes only
        corners = np.unique(top[:, :3])
        assert np.abs(f[corners]).max() < 1e-14


@pytest.mark.parametrize("order", [1, 2])
def test_load_stiffness_against_finite_differences(order):
    P, top = _top(order)
    rng = np.random.default_rng(1)
    x = P + 0.1 * rng.standard_normal(P.shape)  # curved, distorted facets
    K = pressure_load_stiffness(x, top, 3.0)
    d = rng.standard_normal(P.shape)
    e = 1e-6
    fd = (surface_pressure_forces(x + e * d, top, 3.0)
          - surface_pressure_forces(x - e * d, top, 3.0)) / (2 * e)
    assert np.abs(fd - K @ d.ravel()).max() <= 1e-8 * np.abs(fd).max()
    assert abs(K - K.T).max() > 0.1 * abs(K).max()  # an open patch: not symmetric
