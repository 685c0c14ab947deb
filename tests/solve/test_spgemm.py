"""The BSR product of the AMG set-up (``solve.spgemm.bsr_matmul``): SciPy's ``A @ B`` bit
for bit (blocks in the order SciPy makes them, values, index type) at any thread count,
on the products of a real hierarchy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.material import Material
from tetcontact.mesh.generate import generate_box
from tetcontact.solve.base import rigid_body_modes
from tetcontact.solve.parallel import HAVE_NUMBA
from tetcontact.solve.spgemm import bsr_matmul

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled product needs Numba")


def _same(X: sp.bsr_matrix, Y: sp.bsr_matrix) -> bool:
    return (X.format == Y.format == "bsr" and X.blocksize == Y.blocksize
            and X.shape == Y.shape and X.indices.dtype == Y.indices.dtype
            and np.array_equal(X.indptr, Y.indptr) and np.array_equal(X.indices, Y.indices)
            and np.array_equal(X.data.view(np.int64), Y.data.view(np.int64)))


def _products():
    """A box's stiffness (3x3 blocks) and the operands of its first AMG level: the
    tentative prolongator T (3x6), D^-1 A, P and R = P^T (6x3)."""
    from pyamg.aggregation import fit_candidates, standard_aggregation
    from pyamg.strength import symmetric_strength_of_connection

    m = generate_box((0.0, 0.0, 0.0), (0.03, 0.02, 0.02), size=0.004, order=1)
    K = StiffnessAssembler(m.cells, m.n_points).assemble(m.points, Material(5e7, 0.45))
    A = sp.csr_matrix(K).tobsr(blocksize=(3, 3))
    B = rigid_body_modes(m.points)
    T, _ = fit_candidates(standard_aggregation(symmetric_strength_of_connection(A, 0.0))[0], B)
    d = A.diagonal()
    DinvA = (sp.diags(1.0 / d) @ A).tobsr(blocksize=(3, 3))
    P = (T - 0.7 * (DinvA @ T)).tobsr(blocksize=T.blocksize)
    R = P.T.tobsr(blocksize=(P.blocksize[1], P.blocksize[0]))
    return A, T, DinvA, P, R


def test_the_products_of_a_hierarchy_are_scipys_bit_for_bit():
    import numba

    A, T, DinvA, P, R = _products()
    RA = R @ A
    pairs = [(DinvA, T), (R, A), (RA, P), (A, A)]
    threads = numba.get_num_threads()
    try:
        for n in sorted({1, threads}):
            numba.set_num_threads(n)
            for X, Y in pairs:
                assert _same(bsr_matmul(X, Y), X @ Y)
    finally:
        numba.set_num_threads(threads)


def test_other_operands_are_scipys_own():
    """1x1 blocks (SciPy's CSR product orders them otherwise) and CSR operands."""
    A, T, DinvA, P, R = _products()
    A1 = A.tobsr(blocksize=(1, 1))
    assert _same(bsr_matmul(A1, A1), A1 @ A1)
    C = A.tocsr()
    assert (bsr_matmul(C, C) != C @ C).nnz == 0
