"""Sparsity pattern and slot map: identical to the straightforward construction."""

import numpy as np
import pytest
import scipy.sparse as sp

from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.fem.assembly import node_graph
from tetcontact.mesh.structured import add_midedge_nodes, box_tets

MAT = Material(2.0e9, 0.3)


def _reference_pattern(cells, n):
    """The pattern built by binary search on the node graph's CSR (the previous method):
    (indptr, indices, full_to_upper, scatter)."""
    m, nn = cells.shape
    N = 3 * n
    r, c = np.triu_indices(3 * nn)
    a_loc, b_loc = np.meshgrid(np.arange(nn), np.arange(nn), indexing="ij")
    I = cells[:, a_loc.ravel()].ravel()
    J = cells[:, b_loc.ravel()].ravel()
    g = sp.csr_matrix((np.ones(I.size, dtype=np.int8), (I, J)), shape=(n, n))
    g.sum_duplicates()
    gptr = g.indptr.astype(np.int64)
    gcol = g.indices.astype(np.int64)
    deg = np.diff(gptr)
    grow = np.repeat(np.arange(n, dtype=np.int64), deg)
    gkeys = grow * n + gcol
    q = np.arange(gkeys.size, dtype=np.int64)
    base = 9 * gptr[grow] + 3 * (q - gptr[grow])
    ii = np.arange(3)
    slot = (base[:, None, None] + 3 * ii[:, None] * deg[grow][:, None, None]
            + ii[None, :]).reshape(-1, 3, 3)
    nnz = 9 * gkeys.size
    idx_dtype = np.int32 if max(nnz, N) < 2**31 - 1 else np.int64
    indices = np.empty(nnz, dtype=np.int64)
    indices[slot.ravel()] = np.broadcast_to(3 * gcol[:, None, None] + ii[None, None, :],
                                             slot.shape).ravel()
    indptr = np.zeros(N + 1, dtype=idx_dtype)
    np.cumsum(np.repeat(3 * deg, 3), out=indptr[1:])
    qt = np.searchsorted(gkeys, gcol * n + grow)
    full_to_upper = np.empty(nnz, dtype=idx_dtype)  # int32 maps: the pattern's index type
    full_to_upper[slot.ravel()] = np.where(
        (grow < gcol)[:, None, None] | ((grow == gcol)[:, None, None]
                                      & (ii[:, None] <= ii[None, :])),
        slot, slot[qt].transpose(0, 2, 1)).ravel()
    ra, ri, cb, cj = r // 3, r % 3, c // 3, c % 3
    A, B = cells[:, ra].T, cells[:, cb].T
    qe = np.searchsorted(gkeys, np.minimum(A, B) * n + np.maximum(A, B))
    swap = A > B
    i_e = np.where(swap, cj[:, None], ri[:, None])
    j_e = np.where(swap, ri[:, None], cj[:, None])
    qrow = grow[qe]
    scatter = 9 * gptr[qrow] + 3 * i_e * deg[qrow] + 3 * (qe - gptr[qrow]) + j_e
    if nn == 10:
        scatter = scatter.T
    return (indptr, indices.astype(idx_dtype), full_to_upper,
            np.ascontiguousarray(scatter).ravel().astype(idx_dtype))


def _cases():
    p, c = box_tets(3, jitter=0.2, seed=4)
    p10, c10 = add_midedge_nodes(p, c)
    rng = np.random.default_rng(7)
    # shuffled node numbering and element order, plus two nodes no element uses
    perm = rng.permutation(len(p))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(p))
    shuffled = inv[c][rng.permutation(len(c))]
    p_extra = np.vstack([p[perm], [[2.0, 2.0, 2.0], [3.0, 3.0, 3.0]]])
    return [("tet4", p, c), ("tet10", p10, c10), ("tet4 shuffled + unused", p_extra, shuffled)]


@pytest.mark.parametrize("name, p, c", _cases(), ids=[x[0] for x in _cases()])
def test_pattern_and_scatter_equal_reference(name, p, c):
    asm = StiffnessAssembler(c, len(p))
    indptr, indices, full_to_upper, scatter = _reference_pattern(c, len(p))
    for got, want in [(asm.indptr, indptr), (asm.indices, indices),
                      (asm.full_to_upper, full_to_upper), (asm.scatter, scatter)]:
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
    K = asm.assemble(p, MAT)
    assert K.has_sorted_indices
    # same values as a plain COO assembly of the element matrices (summation order differs)
    Ke = asm.element_matrices(p, MAT)
    dofs = (3 * c[:, :, None] + np.arange(3)).reshape(len(c), -1)
    rows = np.repeat(dofs, dofs.shape[1], axis=1).ravel()
    cols = np.tile(dofs, (1, dofs.shape[1])).ravel()
    ref = sp.coo_matrix((Ke.ravel(), (rows, cols)), shape=K.shape).tocsr()
    ref.sum_duplicates()
    np.testing.assert_array_equal(K.indptr, ref.indptr)
    np.testing.assert_array_equal(K.indices, ref.indices)
    np.testing.assert_allclose(K.data, ref.data, rtol=1e-12, atol=1e-9 * np.abs(ref.data).max())


def test_node_graph_matches_scipy():
    p, c = _cases()[2][1:]
    n = len(p)
    g = node_graph(c, n)
    nn = c.shape[1]
    a, b = np.meshgrid(np.arange(nn), np.arange(nn), indexing="ij")
    ref = sp.csr_matrix((np.ones(c.size * nn), (c[:, a.ravel()].ravel(), c[:, b.ravel()].ravel())),
                        shape=(n, n))
    ref.sum_duplicates()
    np.testing.assert_array_equal(g.ptr, ref.indptr)
    np.testing.assert_array_equal(g.col, ref.indices)
    np.testing.assert_array_equal(g.row, np.repeat(np.arange(n), np.diff(ref.indptr)))
    # transpose: the entry (col, row)
    np.testing.assert_array_equal(g.row[g.transpose], g.col)
    np.testing.assert_array_equal(g.col[g.transpose], g.row)
    pa, pb = np.triu_indices(nn)
    A, B = c[:, pa].T, c[:, pb].T
    np.testing.assert_array_equal(g.row[g.pair_position], np.minimum(A, B))
    np.testing.assert_array_equal(g.col[g.pair_position], np.maximum(A, B))
    np.testing.assert_array_equal(g.pair_swapped, A > B)


def test_empty_connectivity():
    asm = StiffnessAssembler(np.zeros((0, 4), dtype=np.int64), 3)
    K = asm.assemble(np.zeros((3, 3)), MAT)
    assert K.shape == (9, 9) and K.nnz == 0


def test_slot_map_holds_node_pairs_not_entries():
    """The assembler keeps the block base and row stride of each element node pair
    (int32, a swapped pair's stride negated), not a slot per entry: 80 B per tet4, 440 B
    per tet10 (docs/scaling.md, per-array table)."""
    for k, pairs in enumerate((10, 55)):
        p, c = _cases()[k][1:]
        s = StiffnessAssembler(c, len(p)).slots
        assert s.base.dtype == np.int32 and s.stride.dtype == np.int32
        shape = (pairs, len(c)) if s.entry_major else (len(c), pairs)
        assert s.base.shape == s.stride.shape == shape
        assert s.nbytes == 8 * pairs * len(c)
    asm = StiffnessAssembler(c, len(p))
    assert not hasattr(asm, "_scatter") and not hasattr(asm, "_gather")


@pytest.mark.parametrize("name, p, c", _cases(), ids=[x[0] for x in _cases()])
def test_slot_sums_are_bincount_bit_for_bit_at_any_thread_count(name, p, c, monkeypatch):
    """The slot sums add each slot's weights in increasing position (np.bincount's bits)
    on one thread and split over two (each thread a range of slots)."""
    import numba

    from tetcontact.fem import slots

    asm = StiffnessAssembler(c, len(p))
    w = np.random.default_rng(3).standard_normal(asm.slots.n_weights)
    ref = np.bincount(asm.scatter, weights=w, minlength=asm.n_upper)
    monkeypatch.setattr(slots, "PARALLEL_MIN_WEIGHTS", 100)
    before = numba.get_num_threads()
    got = []
    try:
        for n in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(n)
            got.append(asm.slots(w))
    finally:
        numba.set_num_threads(before)
    assert got[0].tobytes() == got[1].tobytes() == ref.tobytes()
    with pytest.raises(ValueError, match="weights for"):
        asm.slots(w[:-1])


@pytest.mark.parametrize("name, p, c", _cases(), ids=[x[0] for x in _cases()])
def test_scatter_made_on_request_and_reassembly_bitwise(name, p, c):
    """``scatter`` is made from the slot map on request (not kept); re-assembly is the
    same matrix bit for bit as a new assembler's."""
    asm = StiffnessAssembler(c, len(p))
    before = asm.scatter.copy()
    K1 = asm.assemble(p, MAT)
    assert asm.scatter is not asm.scatter
    np.testing.assert_array_equal(asm.scatter, before)
    K2 = asm.assemble(p * 1.01, MAT)
    K2b = StiffnessAssembler(c, len(p)).assemble(p * 1.01, MAT)
    assert K2.data.tobytes() == K2b.data.tobytes() and K1.nnz == K2.nnz


def test_matrices_share_the_pattern_read_only():
    p, c = box_tets(3, jitter=0.1, seed=2)
    a = StiffnessAssembler(c, len(p))
    K1 = a.assemble(p, MAT)
    K2 = a.assemble(p * 1.01, MAT)
    for K in (K1, K2):  # no copy of the pattern per matrix
        assert np.shares_memory(K.indices, a.indices)
        assert np.shares_memory(K.indptr, a.indptr)
        assert not K.indices.flags.writeable and not K.indptr.flags.writeable
        assert K.data.flags.writeable and not np.shares_memory(K1.data, K2.data)
    ref = sp.csr_matrix((K1.data.copy(), K1.indices.copy(), K1.indptr.copy()), shape=K1.shape)
    # a change of the pattern in place fails loudly instead of changing every matrix
    K1.data[:5] = 0.0
    with pytest.raises(ValueError):
        K1.eliminate_zeros()
    with pytest.raises(ValueError):
        K1.indices[0] = 1
    assert np.array_equal(K2.indices, ref.indices) and np.array_equal(K2.indptr, ref.indptr)
    # what leaves the pattern as it is still works on the shared arrays
    K2.sort_indices()
    K2.sum_duplicates()
    K2.setdiag(1.0)
    assert np.array_equal((K2 + K2).toarray(), 2.0 * K2.toarray())


@pytest.mark.parametrize("order", [1, 2])
def test_int32_cells_are_kept_and_assemble_the_same_bits(order):
    p, c = box_tets(3, jitter=0.1, seed=5)
    if order == 2:
        p, c = add_midedge_nodes(p, c)
    c32 = c.astype(np.int32)
    a64, a32 = StiffnessAssembler(c, len(p)), StiffnessAssembler(c32, len(p))
    assert a32.cells is c32 and a64.cells.dtype == np.int64
    K64, K32 = a64.assemble(p, MAT), a32.assemble(p, MAT)
    assert K32.data.tobytes() == K64.data.tobytes()
    assert np.array_equal(K32.indices, K64.indices) and np.array_equal(K32.indptr, K64.indptr)
    Ke = a64.element_matrices(p, MAT)
    assert a32.element_matrices(p, MAT).tobytes() == Ke.tobytes()
    assert a32.assemble_elements(Ke).data.tobytes() == a64.assemble_elements(Ke).data.tobytes()
