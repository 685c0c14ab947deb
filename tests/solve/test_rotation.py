"""R^T K R by node blocks (``solve.rotation.FrameRotation``): the same CSR matrix, bit for
bit, as SciPy's ``(R.T @ K @ R).tocsr()`` (values, pattern with its dropped zeros, index
type, sorted columns)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.material import Material
from tetcontact.mesh.generate import generate_box
from tetcontact.solve.parallel import HAVE_NUMBA
from tetcontact.solve.rotation import FrameRotation
from tetcontact.stepping.active_set import normal_rotation


def _same_csr(A: sp.csr_matrix, B: sp.csr_matrix) -> bool:
    return (A.shape == B.shape and A.indptr.dtype == B.indptr.dtype
            and A.indices.dtype == B.indices.dtype
            and np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)
            and np.array_equal(A.data.view(np.int64), B.data.view(np.int64)))


def _stiffness(order: int) -> tuple[sp.csr_matrix, int]:
    """A box's stiffness with its x-y couplings stored as exact zeros (as a mesh with
    axis-aligned faces has some): they stay zero at unrotated nodes, where SciPy drops
    them from R^T K R."""
    m = generate_box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02), size=0.008, order=order)
    K = sp.csr_matrix(StiffnessAssembler(m.cells, m.n_points).assemble(m.points,
                                                                       Material(5e7, 0.3)))
    rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
    xy = ((rows % 3 == 0) & (K.indices % 3 == 1)) | ((rows % 3 == 1) & (K.indices % 3 == 0))
    K.data[xy] = 0.0
    return K, m.n_points


def _frames(n: int, rng: np.random.Generator) -> sp.csr_matrix:
    """Frames at a third of the nodes: random normals, axis-aligned ones (exact zeros in
    R, and so in R^T K R) and ones with a zero component."""
    nodes = rng.choice(n, n // 3, replace=False)
    normals = rng.normal(size=(nodes.size, 3))
    normals[: nodes.size // 4] = [0.0, 0.0, 1.0]
    normals[nodes.size // 4: nodes.size // 2, 1] = 0.0
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return normal_rotation(n, nodes, normals)


@pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled rotation needs Numba")
@pytest.mark.parametrize("order", [1, 2])
def test_the_rotated_stiffness_is_scipys_bit_for_bit(order):
    rng = np.random.default_rng(7)
    K, n = _stiffness(order)
    rotate = FrameRotation()
    for _ in range(2):  # a new frame with the kept layout
        R = _frames(n, rng)
        ref = (R.T @ K @ R).tocsr()
        assert (ref.nnz < K.nnz)  # exact zeros dropped: the case the pattern must follow
        assert _same_csr(rotate(K, R), ref)
    # R from a product (its exact zeros dropped), as the mortar path's H R
    R = (sp.identity(3 * n, format="csr") @ _frames(n, rng)).tocsr()
    assert _same_csr(rotate(K, R), (R.T @ K @ R).tocsr())


@pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled rotation needs Numba")
def test_a_pattern_with_fill_and_a_new_pattern():
    """K with entries missing from its node blocks, then another K with a new pattern:
    the kept layout is not reused for it."""
    rng = np.random.default_rng(11)
    K, n = _stiffness(1)
    R = _frames(n, rng)
    rotate = FrameRotation()
    assert _same_csr(rotate(K, R), (R.T @ K @ R).tocsr())
    K2 = K.copy()
    K2.data[::7] = 0.0
    K2.eliminate_zeros()
    assert _same_csr(rotate(K2, R), (R.T @ K2 @ R).tocsr())


def test_other_inputs_are_left_to_scipy():
    """An R coupling two nodes, or K with unsorted indices: SciPy's product itself."""
    rng = np.random.default_rng(5)
    K, n = _stiffness(1)
    R = _frames(n, rng).tolil()
    R[0, 3] = 0.25  # node 0's row in node 1's column
    R = R.tocsr()
    rotate = FrameRotation()
    assert _same_csr(rotate(K, R), (R.T @ K @ R).tocsr())
    # K with each row's entries in reverse order (not canonical)
    rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
    rev = np.lexsort((-K.indices, rows))
    Ku = sp.csr_matrix((K.data[rev], K.indices[rev], K.indptr), shape=K.shape)
    assert not Ku.has_canonical_format
    R2 = _frames(n, rng)
    assert _same_csr(rotate(Ku, R2), (R2.T @ Ku @ R2).tocsr())
