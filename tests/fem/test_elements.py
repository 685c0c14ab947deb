"""Element kernels and assembly: patch tests, uniaxial block, moved-coordinate re-assembly."""

import numpy as np
import pytest
import scipy.sparse as sp

from tetcontact.errors import InputError, RunFailure
from tetcontact.fem import (
    Material,
    StiffnessAssembler,
    element_strains,
    element_stresses,
    von_mises,
)
from tetcontact.fem.tet4 import tet4_stiffness, tet4_volumes
from tetcontact.fem.tet10 import tet10_stiffness
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.solve import solve_dirichlet

MAT = Material(2.0e9, 0.3)


def _mesh(order, n=4, jitter=0.2, curved=False):
    p, c = box_tets(n, jitter=jitter, seed=1)
    if order == 2:
        p, c = add_midedge_nodes(p, c)
    if curved:
        # Curve the mid-edge nodes a little (isoparametric): interior ones only.
        rng = np.random.default_rng(2)
        interior = np.all((p > 1e-12) & (p < 1 - 1e-12), axis=1)
        interior[: (n + 1) ** 3] = False
        p[interior] += rng.uniform(-0.02, 0.02, (interior.sum(), 3)) / n
    return p, c


def _boundary_nodes(p):
    return np.flatnonzero(np.any((p < 1e-12) | (p > 1 - 1e-12), axis=1))


@pytest.mark.parametrize(
    "order, curved, tol", [(1, False, 1e-9), (2, False, 1e-9), (2, True, 1e-4)]
)
def test_patch_test_linear_field_is_exact(order, curved, tol):
    """Straight-sided: exact to round-off. Curved tet10: the 4-point degree-2 rule does not
    integrate the degree-3 cofactor terms exactly, so only ~1e-5 (tolerance 1e-4)."""
    p, c = _mesh(order, curved=curved)
    G = np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.25, 0.05, 0.7]]) * 1e-3
    u_exact = (p @ G.T + np.array([1e-3, -2e-3, 5e-4])).ravel()
    K = StiffnessAssembler(c, len(p)).assemble(p, MAT)
    bn = _boundary_nodes(p)
    fixed = (3 * bn[:, None] + np.arange(3)).ravel()
    res = solve_dirichlet(K, fixed, u_exact[fixed], points=p, solver="superlu")
    assert np.abs(res.u - u_exact).max() <= tol * np.abs(u_exact).max()
    stress = element_stresses(element_strains(p, c, res.u), MAT)
    eps = 0.5 * (G + G.T)
    s_exact = element_stresses(
        np.array([[eps[0, 0], eps[1, 1], eps[2, 2], 2 * eps[1, 2], 2 * eps[0, 2], 2 * eps[0, 1]]]),
        MAT,
    )[0]
    assert np.abs(stress - s_exact).max() <= max(tol, 1e-9) * 100**curved * np.abs(s_exact).max()


@pytest.mark.parametrize("order", [1, 2])
def test_uniaxial_block_with_rollers(order):
    mat = Material(5e7, 0.49)
    p, c = _mesh(order, n=3)
    eps = 1e-3
    dofs, vals = [], []
    for comp in range(3):
        lo = np.flatnonzero(p[:, comp] < 1e-12)
        dofs.append(3 * lo + comp)
        vals.append(np.zeros(len(lo)))
    top = np.flatnonzero(p[:, 2] > 1 - 1e-12)
    dofs.append(3 * top + 2)
    vals.append(np.full(len(top), eps))
    K = StiffnessAssembler(c, len(p)).assemble(p, mat)
    res = solve_dirichlet(K, np.concatenate(dofs), np.concatenate(vals), points=p)
    s = element_stresses(element_strains(p, c, res.u), mat)
    strain = element_strains(p, c, res.u)
    np.testing.assert_allclose(s[:, 2], mat.E * eps, rtol=1e-8)
    np.testing.assert_allclose(strain[:, 0], -mat.nu * eps, rtol=1e-8)
    np.testing.assert_allclose(strain[:, 1], -mat.nu * eps, rtol=1e-8)
    np.testing.assert_allclose(von_mises(s), mat.E * eps, rtol=1e-8)
    # Total reaction on the top equals sigma_zz times the area 1 m^2.
    assert res.reactions[-len(top) :].sum() == pytest.approx(mat.E * eps, rel=1e-8)


@pytest.mark.parametrize("order", [1, 2])
def test_reassembly_on_moved_coordinates_equals_fresh_assembly(order):
    p, c = _mesh(order, n=3)
    asm = StiffnessAssembler(c, len(p))
    asm.assemble(p, MAT)
    moved = p + 0.01 * np.random.default_rng(0).standard_normal(p.shape) / 3
    K1 = asm.assemble(moved, MAT)
    K2 = StiffnessAssembler(c, len(p)).assemble(moved, MAT)
    # Reference: direct COO assembly of the full element matrices.
    Ke = (tet4_stiffness if order == 1 else tet10_stiffness)(moved, c, MAT)
    d = (3 * c[:, :, None] + np.arange(3)).reshape(len(c), -1)
    nd = d.shape[1]
    K3 = sp.coo_matrix(
        (Ke.ravel(), (np.repeat(d, nd, axis=1).ravel(), np.tile(d, (1, nd)).ravel())),
        shape=K1.shape,
    ).tocsr()
    scale = abs(K3).max()
    assert abs(K1 - K2).max() <= 1e-14 * scale
    assert abs(K1 - K3).max() <= 1e-13 * scale
    assert abs(K1 - K1.T).max() <= 1e-13 * scale


def test_element_stiffness_has_six_rigid_body_modes():
    p, c = _mesh(2, n=1)
    K = tet10_stiffness(p, c, MAT)[0]
    ev = np.linalg.eigvalsh(K)
    assert np.sum(np.abs(ev) < 1e-9 * ev.max()) == 6
    p, c = _mesh(1, n=1)
    ev = np.linalg.eigvalsh(tet4_stiffness(p, c, MAT)[0])
    assert np.sum(np.abs(ev) < 1e-9 * ev.max()) == 6


def test_material_validation_and_constants():
    m = Material(1.0, 0.25)
    lam, mu = m.lame()
    assert m.f1 == pytest.approx(lam + 2 * mu) and m.f2 == lam and m.f3 == mu
    D = m.elasticity_matrix()
    assert D[3, 3] == mu and D[0, 1] == lam and D[0, 0] == m.f1
    for E, nu in [(0.0, 0.3), (-1.0, 0.3), (1.0, 0.5), (1.0, -1.0), (float("nan"), 0.3)]:
        with pytest.raises(InputError):
            Material(E, nu)


def test_inverted_element_raises_run_failure():
    p, c = _mesh(1, n=2)
    c = c.copy()
    c[3] = c[3][[0, 2, 1, 3]]
    assert tet4_volumes(p, c)[3] < 0
    with pytest.raises(RunFailure, match="element 3"):
        StiffnessAssembler(c, len(p)).assemble(p, MAT)
