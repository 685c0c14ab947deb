"""The reduced system of ``DirichletSolver``: gathered straight into its BSR layout, the
same bits as selecting the kept rows and columns and converting with SciPy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.material import Material
from tetcontact.mesh.generate import generate_box
from tetcontact.solve import dirichlet
from tetcontact.solve.dirichlet import padded_dofs
from tetcontact.solve.parallel import HAVE_NUMBA
from tetcontact.solve.rotation import node_blocks, node_blocks_scipy


def _reference(K: sp.csr_matrix, free: np.ndarray) -> sp.bsr_matrix:
    """The reduced matrix by SciPy's indexing: the kept block, the constrained DOFs of
    partly constrained nodes decoupled (their diagonal only), as 3x3 BSR."""
    kept, free_k = padded_dofs(free)
    A = K[kept][:, kept].tocoo()
    keep = (free_k[A.row] & free_k[A.col]) | (A.row == A.col)
    data = np.where(keep, A.data, 0.0)
    A = sp.csr_matrix((data, (A.row, A.col)), shape=A.shape)
    return A.tobsr(blocksize=(3, 3))


def _same(A: sp.bsr_matrix, B: sp.bsr_matrix) -> bool:
    return (np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)
            and np.array_equal(A.data.view(np.int64), B.data.view(np.int64)))


def _stiffness(order: int) -> tuple[sp.csr_matrix, int]:
    m = generate_box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02), size=0.01, order=order)
    K = StiffnessAssembler(m.cells, m.n_points).assemble(m.points, Material(5e7, 0.3))
    return sp.csr_matrix(K), m.n_points


def test_the_reduced_matrix_is_gathered_straight_into_the_bsr_layout():
    rng = np.random.default_rng(3)
    for order in (1, 2):
        K, n = _stiffness(order)
        for frac in (0.0, 0.2):
            free = rng.random(3 * n) >= frac
            free[:6] = False  # a wholly constrained node, and one more
            A, _ = dirichlet._reduce(K, free, np.zeros(3 * n))
            assert _same(A, _reference(K, free))


def test_a_pattern_without_whole_blocks_keeps_the_fill():
    """Exact zeros dropped from a rotated K (SciPy's product drops them): some node
    blocks lose entries, and the reduced matrix is still the reference's, fill included."""
    K, n = _stiffness(1)
    K = K.copy()
    K.data[::11] = 0.0
    K.eliminate_zeros()
    assert (node_blocks(K)[2] < 0).any()  # blocks with fill
    free = np.ones(3 * n, dtype=bool)
    free[[0, 1, 2, 5, 7]] = False
    A, _ = dirichlet._reduce(K, free, np.zeros(3 * n))
    assert _same(A, _reference(K, free))


def test_an_extra_stiffness_in_the_diagonal_blocks_is_k_plus_e_bit_for_bit():
    """``extra`` (friction's slip block) added to the reduced entries gives the bits of
    solving with K + E formed; also at a node with a constrained DOF, and off K's pattern."""
    from tetcontact.solve.dirichlet import DirichletSolver

    K, n = _stiffness(1)
    rng = np.random.default_rng(5)
    nodes = rng.choice(np.arange(4, n), size=6, replace=False)
    i1, i2 = 3 * nodes + 1, 3 * nodes + 2
    k = rng.random(nodes.size) * 1e6
    E = sp.coo_matrix((np.r_[k, 0.3 * k, 0.3 * k, 2 * k],
                       (np.r_[i1, i1, i2, i2], np.r_[i1, i2, i1, i2])), shape=K.shape)
    fixed = np.r_[np.arange(12), 3 * nodes[:2]]  # four held nodes, two normal DOFs
    vals = rng.random(fixed.size) * 1e-4
    f = rng.random(3 * n)
    a = DirichletSolver(None, "amg").solve((K + E).tocsr(), fixed, vals, forces=f)
    b = DirichletSolver(None, "amg").solve(K, fixed, vals, forces=f, extra=E)
    assert np.array_equal(a.u, b.u) and np.array_equal(a.reactions, b.reactions)


@pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled reduction needs Numba")
def test_the_compiled_reduction_is_the_numpy_one_bit_for_bit():
    """The compiled layout, gather, right-hand side and diagonal (``solve.reduction``)
    against the NumPy expressions they replace: whole, partly and not constrained
    nodes, a pattern with fill."""
    from tetcontact.solve.reduction import diagonal_of, diagonal_slots, gather_entries, kept_rhs

    rng = np.random.default_rng(9)
    for order in (1, 2):
        K, n = _stiffness(order)
        Kf = K.copy()
        Kf.data[::11] = 0.0
        Kf.eliminate_zeros()
        for M in (K, Kf):
            blocks = node_blocks(M)
            assert np.array_equal(diagonal_of(M.data, diagonal_slots(*blocks)).view(np.int64),
                                  M.diagonal().view(np.int64))
            for frac in (0.0, 0.3):
                free = rng.random(3 * n) >= frac
                free[:6] = False
                fast = dirichlet._reduced_pattern(M, free, blocks)
                slow = dirichlet._reduced_pattern(M, free, blocks, compiled=False)
                for name in ("gather", "indices", "indptr", "diagonal"):
                    a, b = getattr(fast, name), getattr(slow, name)
                    assert a.dtype == b.dtype and np.array_equal(a, b), name
                assert (fast.mask is None) == (slow.mask is None)
                if fast.mask is not None:
                    assert np.array_equal(fast.mask, slow.mask)
                    data = gather_entries(M.data, fast.gather, fast.mask, True)
                    ref = np.where(slow.mask, M.data[slow.gather], 0.0)
                    assert np.array_equal(data.view(np.int64), ref.view(np.int64))
                kept, free_k = padded_dofs(free)
                uc = np.where(free, 0.0, rng.random(3 * n) * 1e-3)
                ref = -(M @ uc)[kept]
                ref[~free_k] = 0.0
                b = kept_rhs(M.indptr, M.indices, M.data, uc, np.flatnonzero(kept), free_k)
                assert np.array_equal(b.view(np.int64), ref.view(np.int64))


@pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled layout needs Numba")
def test_the_compiled_node_blocks_are_scipys_layout():
    """``node_blocks`` (compiled, by block rows in parallel) against SciPy's ``tobsr``
    layout: stiffness matrices (tet4, tet10, with fill), random patterns whose three rows
    of a node differ (blocks first met in a later row), int32 and int64 indices, an empty
    matrix; a matrix with unsorted indices goes to SciPy's path."""
    rng = np.random.default_rng(11)
    cases = []
    for order in (1, 2):
        K, _ = _stiffness(order)
        Kf = K.copy()
        Kf.data[::11] = 0.0
        Kf.eliminate_zeros()
        cases += [K, Kf]
    for _trial in range(12):
        n = int(rng.integers(1, 40))
        M = sp.random(3 * n, 3 * n, density=float(rng.uniform(0.02, 0.5)), format="csr",
                      random_state=int(rng.integers(2**31)))
        M.sum_duplicates()
        M.sort_indices()
        cases.append(M)
    wide = sp.csr_matrix((cases[0].data, cases[0].indices.astype(np.int64),
                          cases[0].indptr.astype(np.int64)), shape=cases[0].shape)
    cases += [wide, sp.csr_matrix((6, 6))]
    for M in cases:
        assert M.has_canonical_format
        for a, b in zip(node_blocks(M), node_blocks_scipy(M), strict=True):
            assert a.dtype == b.dtype and np.array_equal(a, b)
    unsorted = cases[0].copy()
    unsorted.indices[:2] = unsorted.indices[1::-1].copy()
    unsorted.has_sorted_indices = False
    for a, b in zip(node_blocks(unsorted), node_blocks_scipy(unsorted), strict=True):
        assert np.array_equal(a, b)
