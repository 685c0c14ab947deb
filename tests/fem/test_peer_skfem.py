"""Peer check: the stiffness matrix equals scikit-fem's on the same mesh (tet4 and tet10)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.mesh.structured import add_midedge_nodes, box_tets

skfem = pytest.importorskip("skfem", reason="scikit-fem (test extra) not installed")
from skfem.models.elasticity import lame_parameters, linear_elasticity  # noqa: E402


@pytest.mark.parametrize("order", [1, 2])
def test_stiffness_matches_scikit_fem(order):
    mat = Material(3.0e7, 0.35)
    p4, c4 = box_tets(3, jitter=0.2, seed=3)
    mesh = skfem.MeshTet(p4.T.copy(), c4.T.copy())
    elem = skfem.ElementTetP1() if order == 1 else skfem.ElementTetP2()
    basis = skfem.Basis(mesh, skfem.ElementVector(elem), intorder=2)
    Ks = skfem.asm(linear_elasticity(*lame_parameters(mat.E, mat.nu)), basis).tocsr()
    if order == 1:
        p, c = p4, c4
    else:
        p, c = add_midedge_nodes(p4, c4)
    K = StiffnessAssembler(c, len(p)).assemble(p, mat)
    # skfem DOF of (our node, component): vertices via nodal_dofs, edges via edge_dofs
    # matched by edge midpoint coordinates.
    perm = np.empty(3 * len(p), dtype=np.int64)
    nv = len(p4)
    perm[: 3 * nv] = basis.nodal_dofs.T.ravel()
    if order == 2:
        mids = mesh.p[:, mesh.edges].mean(axis=1).T
        dist, e = cKDTree(mids).query(p[nv:])
        assert dist.max() < 1e-12
        perm[3 * nv :] = basis.edge_dofs[:, e].T.ravel()
    Kp = Ks[perm][:, perm]
    assert abs(K - Kp).max() <= 1e-10 * abs(Kp).max()
