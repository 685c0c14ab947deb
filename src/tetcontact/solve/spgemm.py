"""The product of two BSR matrices on every core, the same matrix bit for bit as SciPy's.

The AMG set-up's Galerkin products R A P and its prolongator smoothing D^-1 A T are
SciPy's sequential ``bsr_matmat`` (half of a W1 hierarchy's set-up). :func:`bsr_matmul`
computes ``A @ B`` block row by block row in parallel with SciPy's order of operations,
so the hierarchy, and every result, is unchanged: each block row's blocks in the order
they are first reached (A's blocks in storage order, then B's), every block the sum of
its products in that order, each product accumulated entry by entry as SciPy's ``gemm``
(``c += a_rd b_dc`` over d in order, from the block's running value), no block dropped.
A block row does not depend on any other, so the result does not depend on the number
of threads. Measurements: docs/performance.md, "The AMG set-up's products on two cores".
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tetcontact.solve.parallel import HAVE_NUMBA

__all__ = ["bsr_matmul"]

#: Block rows per task of the parallel loop (each task keeps one marker array).
ROWS_PER_TASK = 256

if HAVE_NUMBA:
    import numba
    from numba import prange

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _count(ap, aj, bp, bj, n_bcol):  # pragma: no cover - compiled
        """Blocks of each block row of A B ``(n_brow,)``."""
        n = ap.size - 1
        counts = np.zeros(n, dtype=np.int64)
        tasks = (n + ROWS_PER_TASK - 1) // ROWS_PER_TASK
        for task in prange(tasks):
            mark = np.full(n_bcol, -1, dtype=np.int64)
            for i in range(task * ROWS_PER_TASK, min(n, (task + 1) * ROWS_PER_TASK)):
                c = 0
                for jj in range(ap[i], ap[i + 1]):
                    j = aj[jj]
                    for kk in range(bp[j], bp[j + 1]):
                        k = bj[kk]
                        if mark[k] != i:
                            mark[k] = i
                            c += 1
                counts[i] = c
        return counts

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _fill(ap, aj, ax, bp, bj, bx, cp, cj, cx, n_bcol):  # pragma: no cover - compiled
        """A B's block columns and blocks, in ``bsr_matmat``'s order (module text)."""
        n = ap.size - 1
        R, N = ax.shape[1], ax.shape[2]
        C = bx.shape[2]
        tasks = (n + ROWS_PER_TASK - 1) // ROWS_PER_TASK
        for task in prange(tasks):
            slot = np.full(n_bcol, -1, dtype=np.int64)
            for i in range(task * ROWS_PER_TASK, min(n, (task + 1) * ROWS_PER_TASK)):
                nxt = cp[i]
                for jj in range(ap[i], ap[i + 1]):
                    j = aj[jj]
                    for kk in range(bp[j], bp[j + 1]):
                        k = bj[kk]
                        p = slot[k]
                        if p < cp[i]:  # first reached in this row
                            p = nxt
                            slot[k] = p
                            cj[p] = k
                            nxt += 1
                        for r in range(R):
                            for c in range(C):
                                dot = cx[p, r, c]
                                for d in range(N):
                                    dot += ax[jj, r, d] * bx[kk, d, c]
                                cx[p, r, c] = dot


def bsr_matmul(A: sp.bsr_matrix, B: sp.bsr_matrix) -> sp.bsr_matrix:
    """``A @ B`` for BSR ``A`` ``(M, K)`` with blocks ``(R, N)`` and ``B`` ``(K, L)``
    with blocks ``(N, C)``: SciPy's product, bit for bit (module docstring), on every
    core; without Numba, for 1x1 blocks or for other operands, SciPy's own."""
    if not (HAVE_NUMBA and sp.issparse(A) and sp.issparse(B) and A.format == "bsr"
            and B.format == "bsr" and A.shape[1] == B.shape[0]
            and A.blocksize[1] == B.blocksize[0]):
        return A @ B
    Rb, Nb = A.blocksize
    Cb = B.blocksize[1]
    if Rb == Nb == Cb == 1:
        return A @ B  # (SciPy takes its CSR product for 1x1 blocks: another order)
    n_brow, n_bcol = A.shape[0] // Rb, B.shape[1] // Cb
    ax = np.ascontiguousarray(A.data.reshape(-1, Rb, Nb))
    bx = np.ascontiguousarray(B.data.reshape(-1, Nb, Cb))
    counts = _count(A.indptr, A.indices, B.indptr, B.indices, n_bcol)
    nnz = int(counts.sum())
    # SciPy's index type for these operands and this many blocks
    itype = np.int32 if max(nnz, n_brow, n_bcol, A.nnz, B.nnz) < np.iinfo(np.int32).max \
        else np.int64
    cp = np.zeros(n_brow + 1, dtype=itype)
    np.cumsum(counts, out=cp[1:])
    cj = np.empty(nnz, dtype=itype)
    cx = np.zeros((nnz, Rb, Cb), dtype=np.result_type(A.dtype, B.dtype))
    _fill(A.indptr, A.indices, ax, B.indptr, B.indices, bx, cp, cj, cx, n_bcol)
    return sp.bsr_matrix((cx, cj, cp), shape=(A.shape[0], B.shape[1]), blocksize=(Rb, Cb))
