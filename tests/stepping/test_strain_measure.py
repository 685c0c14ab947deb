"""The per-step largest principal strain (stepping/strain.py): the cheap path (reference
gradients kept per mesh, eigenvalues only where the Gershgorin bound can reach the
maximum) gives the bits of the full computation, and the closed form of a uniform
strain."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.fem.stress import element_strains
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.stepping.strain import max_principal_strain


def _full(points, cells, u) -> float:
    """The former computation: every cell's 3x3 eigenvalues."""
    e = element_strains(points, cells, np.asarray(u).ravel())
    T = np.empty((len(e), 3, 3))
    T[:, 0, 0], T[:, 1, 1], T[:, 2, 2] = e[:, 0], e[:, 1], e[:, 2]
    T[:, 1, 2] = T[:, 2, 1] = 0.5 * e[:, 3]
    T[:, 0, 2] = T[:, 2, 0] = 0.5 * e[:, 4]
    T[:, 0, 1] = T[:, 1, 0] = 0.5 * e[:, 5]
    return float(np.abs(np.linalg.eigvalsh(T)).max())


def _fields(points):
    """Displacement fields [m]: a local dent (strain concentrated, mostly shear), a
    random one, a compression along x, zero."""
    rng = np.random.default_rng(3)
    c = points.mean(axis=0)
    r2 = ((points - c) ** 2).sum(axis=1)
    dent = np.zeros_like(points)
    dent[:, 2] = -0.02 * np.exp(-r2 / 0.02)
    dent[:, 0] = 0.01 * (points[:, 1] - c[1]) * np.exp(-r2 / 0.05)
    comp = np.zeros_like(points)
    comp[:, 0] = -0.03 * points[:, 0]
    return [dent, 1e-3 * rng.standard_normal(points.shape), comp, np.zeros_like(points)]


@pytest.mark.parametrize("order", [1, 2])
def test_equals_every_cell_eigenvalues_bitwise(order):
    points, cells = box_tets(5, jitter=0.2, seed=1)
    if order == 2:
        points, cells = add_midedge_nodes(points, cells)
    for u in _fields(points):
        assert max_principal_strain(points, cells, u) == _full(points, cells, u)
        assert max_principal_strain(points, cells, u.ravel()) == _full(points, cells, u)


def test_uniform_strain_closed_form():
    """u = E x with a symmetric E: every cell's strain is E, the answer max |eig(E)|."""
    points, cells = box_tets(3, jitter=0.15, seed=2)
    E = np.array([[0.01, 0.004, -0.002], [0.004, -0.03, 0.001], [-0.002, 0.001, 0.02]])
    got = max_principal_strain(points, cells, points @ E.T)
    assert got == pytest.approx(np.abs(np.linalg.eigvalsh(E)).max(), rel=1e-12)


def test_new_mesh_or_moved_points_are_not_served_stale_gradients():
    points, cells = box_tets(3, jitter=0.1, seed=4)
    u = _fields(points)[0]
    first = max_principal_strain(points, cells, u)
    scaled = points * 2.0  # the same cells on a mesh twice the size: strains halve
    assert max_principal_strain(scaled, cells, u) == pytest.approx(first / 2, rel=1e-12)
    points[:] *= 2.0  # changed in place: the kept gradients must not be reused
    assert max_principal_strain(points, cells, u) == pytest.approx(first / 2, rel=1e-12)
