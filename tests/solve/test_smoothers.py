"""The compiled block Gauss-Seidel sweeps equal pyamg's."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from tetcontact.solve import smoothers
from tetcontact.solve.smoothers import BlockGaussSeidel, block_diagonal_inverse

pytestmark = pytest.mark.skipif(not smoothers.HAVE_NUMBA,
                                reason="numba is not installed (pyamg's smoothers are used)")


def _spd_bsr(n_blocks: int, bs: int, seed: int = 0) -> sp.bsr_matrix:
    rng = np.random.default_rng(seed)
    N = n_blocks * bs
    M = sp.random(N, N, density=0.02, random_state=seed, format="csr")
    A = (M @ M.T + sp.identity(N) * (1.0 + rng.random())).tocsr()
    return A.tobsr(blocksize=(bs, bs))


@pytest.mark.parametrize("bs", [3, 6])
@pytest.mark.parametrize("sweep", ["symmetric", "forward", "backward"])
def test_sweeps_equal_pyamg(bs, sweep):
    from pyamg.relaxation.relaxation import block_gauss_seidel

    A = _spd_bsr(40, bs)
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    x_ref = np.random.default_rng(2).standard_normal(A.shape[0])
    x = x_ref.copy()
    block_gauss_seidel(A, x_ref, b, iterations=1, sweep=sweep, blocksize=bs)
    gs = BlockGaussSeidel(A, sweep)
    assert gs.usable
    gs(x, b)
    np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-12 * np.abs(x_ref).max())


def test_missing_diagonal_block_falls_back():
    A = _spd_bsr(10, 3).tocsr().tolil()
    A[0:3, 0:3] = 0.0
    A = A.tocsr()
    A.eliminate_zeros()
    A = A.tobsr(blocksize=(3, 3))
    assert block_diagonal_inverse(A) is None
    assert not BlockGaussSeidel(A).usable
    assert not BlockGaussSeidel(A.tocsr()).usable  # CSR: pyamg's smoother is kept
    assert not BlockGaussSeidel(_spd_bsr(10, 2)).usable  # block size without a kernel


def test_amg_solution_does_not_depend_on_the_smoother_kernel(monkeypatch):
    from tetcontact.fem import Material, StiffnessAssembler
    from tetcontact.mesh.structured import box_tets
    from tetcontact.solve.dirichlet import DirichletSolver

    points, cells = box_tets(8, upper=(0.1, 0.1, 0.1), jitter=0.2)
    K = StiffnessAssembler(cells, len(points)).assemble(points, Material(5e7, 0.49))
    bottom = np.flatnonzero(points[:, 2] < 1e-9)
    top = np.flatnonzero(points[:, 2] > points[:, 2].max() - 1e-9)
    # whole nodes constrained: K_ff is BSR with 3x3 blocks, the compiled sweeps apply
    dofs = np.r_[(3 * bottom[:, None] + np.arange(3)).ravel(),
                 (3 * top[:, None] + np.arange(3)).ravel()]
    vals = np.r_[np.zeros(3 * bottom.size), np.tile([1e-4, 0.0, -1e-3], top.size)]
    o = np.argsort(dofs)
    calls = []
    sweep = smoothers._sweep3
    monkeypatch.setattr(smoothers, "_sweep3", lambda *a: (calls.append(1), sweep(*a)))
    u_fast = DirichletSolver(points, "amg").solve(K, dofs[o], vals[o]).u
    assert calls
    monkeypatch.setattr(smoothers, "HAVE_NUMBA", False)
    u_slow = DirichletSolver(points, "amg").solve(K, dofs[o], vals[o]).u
    np.testing.assert_allclose(u_fast, u_slow, rtol=0, atol=1e-8 * np.abs(u_slow).max())
