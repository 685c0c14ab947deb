"""A stiffness in nodal frames, ``R^T K R``, for a block-diagonal rotation R.

The contact steppers rotate K into each active node's (n, t1, t2) frame before every
solve whose frames changed (``SolverHints.nodal_frames``). SciPy forms ``R.T @ K @ R``
by two general sparse products and format conversions; with R made of 3x3 node blocks
the product is one 3x3 triple product per stored node block of K. :class:`FrameRotation`
computes it block by block in a compiled kernel with SciPy's order of operations, so the
result is the same matrix bit for bit: the same values, the same pattern (SciPy drops the
entries that come out exactly zero; so does the kernel) and sorted column indices (as the
CSR SciPy returns). Measurements: docs/performance.md, "R^T K R by node blocks, ...".

Why the bits agree. SciPy's ``(R.T @ K) @ R`` is evaluated in CSC as
``T^T = K^T R`` then ``C^T = R^T T^T`` (``csr_matmat`` on the CSC arrays), each entry
summed from 0 over the inner index in ascending order; a term SciPy skips (an entry not
stored) adds an exact zero here, which changes no sum (a sum from +0 never becomes -0).
For node blocks a (row) and b (column) of K, with ``D = K_ab`` (3x3, zeros where K stores
nothing), ``Ra``, ``Rb`` the nodes' blocks::

    w[q, r] = sum_p D[p, q] Ra[p, r]            (p = 0, 1, 2 in order)
    C_ab[r, s] = sum_q Rb[q, s] w[q, r]          (q = 0, 1, 2 in order)
"""

from __future__ import annotations

import hashlib

import numpy as np
import scipy.sparse as sp

from tetcontact.solve.parallel import HAVE_NUMBA

__all__ = ["FrameRotation", "PatternKey", "node_blocks", "node_blocks_scipy"]

if HAVE_NUMBA:
    import numba
    from numba import prange

    @numba.njit(inline="always")
    def _entry(kdata, pos):  # pragma: no cover - compiled
        return kdata[pos] if pos >= 0 else 0.0

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _rotate_blocks(bptr, bcol, slots, kdata, rb):  # pragma: no cover - compiled
        """C_ab = Ra^T K_ab Rb for every stored node block, in SciPy's order (module
        docstring). ``slots`` ``(b, 9)``: positions in ``kdata`` (-1: not stored);
        ``rb`` ``(n, 3, 3)``: the nodes' blocks of R. Returns ``(b, 3, 3)``."""
        nb = bcol.size
        out = np.empty((nb, 3, 3))
        n = bptr.size - 1
        for a in prange(n):
            for k in range(bptr[a], bptr[a + 1]):
                b = bcol[k]
                for r in range(3):
                    # w_q = sum_p K_ab[p, q] Ra[p, r], p in order
                    w0 = 0.0
                    w0 += _entry(kdata, slots[k, 0]) * rb[a, 0, r]
                    w0 += _entry(kdata, slots[k, 3]) * rb[a, 1, r]
                    w0 += _entry(kdata, slots[k, 6]) * rb[a, 2, r]
                    w1 = 0.0
                    w1 += _entry(kdata, slots[k, 1]) * rb[a, 0, r]
                    w1 += _entry(kdata, slots[k, 4]) * rb[a, 1, r]
                    w1 += _entry(kdata, slots[k, 7]) * rb[a, 2, r]
                    w2 = 0.0
                    w2 += _entry(kdata, slots[k, 2]) * rb[a, 0, r]
                    w2 += _entry(kdata, slots[k, 5]) * rb[a, 1, r]
                    w2 += _entry(kdata, slots[k, 8]) * rb[a, 2, r]
                    for s in range(3):
                        c = 0.0
                        c += rb[b, 0, s] * w0
                        c += rb[b, 1, s] * w1
                        c += rb[b, 2, s] * w2
                        out[k, r, s] = c
        return out

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _row_counts(bptr, order, cb):  # pragma: no cover - compiled
        """Entries of each row of C that are not exactly zero ``(3n,)``."""
        n = bptr.size - 1
        counts = np.zeros(3 * n, dtype=np.int64)
        for a in prange(n):
            for r in range(3):
                c = 0
                for k in range(bptr[a], bptr[a + 1]):
                    blk = order[k]
                    for s in range(3):
                        if cb[blk, r, s] != 0.0:
                            c += 1
                counts[3 * a + r] = c
        return counts

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _fill_rows(bptr, bcol, order, cb, indptr, indices, data):  # pragma: no cover
        """C's CSR: per row, the blocks by ascending block column, zeros left out."""
        n = bptr.size - 1
        for a in prange(n):
            for r in range(3):
                pos = indptr[3 * a + r]
                for k in range(bptr[a], bptr[a + 1]):
                    blk = order[k]
                    col = 3 * bcol[blk]
                    for s in range(3):
                        v = cb[blk, r, s]
                        if v != 0.0:
                            indices[pos] = col + s
                            data[pos] = v
                            pos += 1


    @numba.njit(inline="always")
    def _extra_position(cols, n0, m, bj):  # pragma: no cover - compiled
        """Where block column ``bj`` is among ``cols[n0:m]`` (the blocks only a later
        row of the node has), or -1."""
        for k in range(n0, m):
            if cols[k] == bj:
                return k
        return -1

    @numba.njit(inline="always")
    def _row_block_columns(indptr, indices, a, cols):  # pragma: no cover - compiled
        """Block row ``a``'s block columns in ``tobsr``'s order into ``cols``; returns
        (their count, how many come from the first row). The rows' indices are sorted,
        so each later row is merged with the first row's (ascending) columns."""
        m = 0
        last = -1
        for jj in range(indptr[3 * a], indptr[3 * a + 1]):
            bj = indices[jj] // 3
            if bj != last:
                cols[m] = bj
                m += 1
                last = bj
        n0 = m
        for r in range(1, 3):
            last = -1
            k = 0
            for jj in range(indptr[3 * a + r], indptr[3 * a + r + 1]):
                bj = indices[jj] // 3
                if bj == last:
                    continue
                last = bj
                while k < n0 and cols[k] < bj:
                    k += 1
                if (k < n0 and cols[k] == bj) or _extra_position(cols, n0, m, bj) >= 0:
                    continue
                cols[m] = bj
                m += 1
        return m, n0

    # block rows are taken in this many chunks, each with its own scratch of columns
    _CHUNKS = 256

    @numba.njit(inline="always")
    def _chunk(indptr, n, chunks, c):  # pragma: no cover - compiled
        """Chunk ``c``'s block rows ``lo:hi`` and a scratch for the block columns of any
        of them."""
        lo, hi = c * n // chunks, (c + 1) * n // chunks
        width = 0
        for a in range(lo, hi):
            width = max(width, indptr[3 * a + 3] - indptr[3 * a])
        return lo, hi, np.empty(width, dtype=np.int64)

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _block_counts(indptr, indices, n):  # pragma: no cover - compiled
        """The node blocks of each block row ``(n,)``."""
        counts = np.zeros(n, dtype=np.int64)
        chunks = min(n, _CHUNKS)
        for c in prange(chunks):
            lo, hi, cols = _chunk(indptr, n, chunks, c)
            for a in range(lo, hi):
                counts[a] = _row_block_columns(indptr, indices, a, cols)[0]
        return counts

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _block_fill(indptr, indices, bptr, bcol, slots):  # pragma: no cover - compiled
        """Each block's column and the positions of its entries, -1 for fill
        (``node_blocks``)."""
        n = bptr.size - 1
        chunks = min(n, _CHUNKS)
        for c in prange(chunks):
            lo, hi, cols = _chunk(indptr, n, chunks, c)
            for a in range(lo, hi):
                m, n0 = _row_block_columns(indptr, indices, a, cols)
                start = bptr[a]
                for k in range(m):
                    bcol[start + k] = cols[k]
                    for e in range(9):
                        slots[start + k, e] = -1
                for r in range(3):
                    k = 0
                    for jj in range(indptr[3 * a + r], indptr[3 * a + r + 1]):
                        j = indices[jj]
                        bj = j // 3
                        while k < n0 and cols[k] < bj:
                            k += 1
                        pos = k if (k < n0 and cols[k] == bj) else \
                            _extra_position(cols, n0, m, bj)
                        slots[start + pos, 3 * r + j % 3] = jj

def node_blocks(K: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K's 3x3 node blocks as SciPy's ``tobsr`` lays them out: ``(bptr, bcol, slots)``,
    the block rows' pointers ``(n + 1,)``, per block ``(b,)`` its block column and
    ``(b, 9)`` the positions in K.data of its entries, row-major (-1: fill, an entry K
    does not store); in K's index type (int32 up to 2^31 entries). ``tobsr``'s order:
    in each block row, its blocks as first met scanning its three rows in turn, each
    row's entries in order (with sorted indices: the first row's blocks ascending, then
    those only the later rows have). A square K with sorted indices and no duplicates
    (a canonical CSR) is laid out by a compiled pass over the block rows in parallel
    (``_block_layout``); any other K by SciPy (``node_blocks_scipy``): the same arrays."""
    if not (HAVE_NUMBA and K.format == "csr" and K.shape[0] == K.shape[1]
            and K.shape[0] % 3 == 0 and K.has_canonical_format):
        return node_blocks_scipy(K)
    n = K.shape[0] // 3
    itype = K.indices.dtype
    counts = _block_counts(K.indptr, K.indices, n)
    bptr = np.zeros(n + 1, dtype=itype)
    np.cumsum(counts, out=bptr[1:])
    bcol = np.empty(int(bptr[-1]), dtype=itype)
    slots = np.empty((bcol.size, 9), dtype=itype)
    _block_fill(K.indptr, K.indices, bptr, bcol, slots)
    return bptr, bcol, slots


def node_blocks_scipy(K: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``node_blocks`` by SciPy's ``tobsr``: K converted once with each entry's number
    (1-based, exact in float64) as its value."""
    numbered = sp.csr_matrix((np.arange(1, K.nnz + 1, dtype=np.float64), K.indices,
                              K.indptr), shape=K.shape)
    numbered.has_sorted_indices = K.has_sorted_indices
    layout = numbered.tobsr(blocksize=(3, 3))
    itype = K.indices.dtype
    slots = (layout.data.reshape(-1, 9) - 1.0).astype(itype)
    return layout.indptr.astype(itype), layout.indices.astype(itype), slots


class PatternKey:
    """What a kept layout remembers of the sparsity pattern of a CSR ``K`` ``(N, N)``:
    copies of its ``indptr`` and ``indices`` (compared in well under a millisecond), or,
    with ``digest`` (a distributed run, where the copies would be as large as the rank's
    K.indices), its shape, index types, sizes and a 256-bit BLAKE2b hash of the two
    arrays (~5 ns per entry at every comparison; a collision has probability about
    2^-128). Either way a pattern changed in place in the same arrays is seen."""

    def __init__(self, K: sp.csr_matrix, digest: bool = False) -> None:
        self._digest = _digest(K) if digest else None
        self._copies = None if digest else (K.indptr.copy(), K.indices.copy())

    def matches(self, K: sp.csr_matrix) -> bool:
        """Whether ``K`` has the remembered pattern."""
        if self._digest is not None:
            return self._digest == _digest(K)
        indptr, indices = self._copies
        return np.array_equal(indptr, K.indptr) and np.array_equal(indices, K.indices)


def _digest(K: sp.csr_matrix) -> tuple:
    h = hashlib.blake2b(digest_size=32)
    for a in (K.indptr, K.indices):
        h.update(memoryview(np.ascontiguousarray(a)).cast("B"))
    return (K.shape, K.indices.dtype.str, K.indptr.dtype.str, K.indptr.size,
            K.indices.size, h.digest())


def _frame_blocks(R: sp.spmatrix, n: int) -> np.ndarray | None:
    """R's node blocks ``(n, 3, 3)`` (zeros where R stores nothing), or None when R has
    an entry outside the nodes' diagonal blocks."""
    if (R.format == "csr" and R.nnz == 9 * n and R.has_canonical_format
            and np.array_equal(R.indptr, np.arange(0, 9 * n + 1, 3))
            and np.all(R.indices.reshape(n, 9) // 3 == np.arange(n)[:, None])):
        return R.data.reshape(n, 3, 3)  # every block stored (``frames_matrix``)
    Rc = R.tocoo()
    if np.any(Rc.row // 3 != Rc.col // 3):
        return None
    blocks = np.zeros((n, 3, 3))
    # (a block-diagonal R from a product may hold duplicates: summed, as SciPy would)
    np.add.at(blocks, (Rc.row // 3, Rc.row % 3, Rc.col % 3), Rc.data)
    return blocks


class FrameRotation:
    """``R^T K R`` with K's node-block layout kept while K's pattern is (one instance
    per stepper: K's pattern is fixed for a run or a step).

    ``rotation(K, R)`` returns the same CSR matrix, bit for bit, as SciPy's
    ``(R.T @ K @ R).tocsr()`` (module docstring), for K ``(3n, 3n)`` CSR with sorted
    indices and no duplicates and R ``(3n, 3n)`` with entries in the nodes' diagonal 3x3
    blocks only; any other input (or no Numba) is handed to SciPy. ``digest``: K's
    pattern is remembered by a digest (``PatternKey``; a distributed run).
    """

    def __init__(self, digest: bool = False) -> None:
        self._digest = digest
        self._layout: tuple | None = None

    def __call__(self, K: sp.spmatrix, R: sp.spmatrix) -> sp.csr_matrix:
        if not (HAVE_NUMBA and sp.issparse(K) and K.format == "csr"
                and K.shape[0] == K.shape[1] and K.shape[0] % 3 == 0
                and R.shape == K.shape and K.has_canonical_format):
            return (R.T @ K @ R).tocsr()
        n = K.shape[0] // 3
        rb = _frame_blocks(R, n)
        if rb is None:
            return (R.T @ K @ R).tocsr()
        bptr, bcol, slots, order = self._blocks(K)
        cb = _rotate_blocks(bptr, bcol, slots, K.data, rb)
        counts = _row_counts(bptr, order, cb)
        nnz = int(counts.sum())
        # SciPy's index type for a result of this size
        itype = np.int32 if max(nnz, K.shape[0]) <= np.iinfo(np.int32).max else np.int64
        indptr = np.zeros(K.shape[0] + 1, dtype=itype)
        np.cumsum(counts, out=indptr[1:])
        indices = np.empty(nnz, dtype=itype)
        data = np.empty(nnz)
        _fill_rows(bptr, bcol, order, cb, indptr, indices, data)
        C = sp.csr_matrix((data, indices, indptr), shape=K.shape)
        C.has_sorted_indices = True
        return C

    def _blocks(self, K: sp.csr_matrix) -> tuple[np.ndarray, ...]:
        """K's node blocks (``node_blocks``) and, per block row, its blocks in
        ascending block column (``tobsr`` puts a block first met in a lower row of a
        node last), kept while K's pattern is (``PatternKey``: K's arrays may be the same
        read-only arrays for every K of an assembler, or new ones)."""
        cached = self._layout
        if cached is not None and cached[0].matches(K):
            return cached[1]
        bptr, bcol, slots = node_blocks(K)
        brow = np.repeat(np.arange(bptr.size - 1), np.diff(bptr))
        order = np.lexsort((bcol, brow)).astype(bptr.dtype)
        self._layout = (PatternKey(K, self._digest), (bptr, bcol, slots, order))
        return self._layout[1]
