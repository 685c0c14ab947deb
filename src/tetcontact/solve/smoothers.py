"""Block Gauss-Seidel sweeps on BSR matrices, compiled with Numba.

pyamg's ``block_gauss_seidel`` was half of the CG time of every AMG solve (pyinstrument,
docs/performance.md): each call converts the matrix with ``make_system``/``tobsr`` and its
kernel loops over generic block sizes, ~4x the cost of a BSR matrix-vector product per
sweep on the two-balls source. The kernel below does the same arithmetic as pyamg's
(x_i = D_i^-1 (b_i - sum_{j != i} A_ij x_j), rows in order, then in reverse for the
backward sweep) in one compiled loop, ~3x faster at block sizes 3 and 6 (the block
loops of the 6x6 kernel have a constant trip count, which the compiler unrolls; other
block sizes keep pyamg's smoother).

Without Numba (``HAVE_NUMBA`` false) the AMG V-cycle keeps pyamg's smoothers.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["HAVE_NUMBA", "BlockGaussSeidel", "block_diagonal_inverse", "colouring",
           "MULTICOLOUR_MIN_ROWS"]

try:  # pragma: no cover - the import itself is what is tested
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False


def block_diagonal_inverse(A: sp.bsr_matrix) -> np.ndarray | None:
    """Inverses of the diagonal blocks ``(n_block_rows, bs, bs)``, None if one is missing."""
    bs = A.blocksize[0]
    n = A.shape[0] // bs
    rows = np.repeat(np.arange(n), np.diff(A.indptr))
    diag = A.indices == rows
    if np.count_nonzero(diag) != n or np.unique(rows[diag]).size != n:
        return None
    D = np.empty((n, bs, bs))
    D[rows[diag]] = A.data[diag]
    try:
        return np.linalg.inv(D)
    except np.linalg.LinAlgError:
        return None


if HAVE_NUMBA:

    @numba.njit(cache=True, nogil=True)
    def _sweep6(indptr, indices, data, dinv, x, b, reverse):  # pragma: no cover - compiled
        # 6x6 blocks (coarse levels of elasticity: 6 rigid-body modes per aggregate)
        n = indptr.size - 1
        bs = 6  # a constant: the compiler unrolls the block loops
        r = np.empty(bs)
        for k in range(n):
            i = n - 1 - k if reverse else k
            for a in range(bs):
                r[a] = b[i * bs + a]
            for jj in range(indptr[i], indptr[i + 1]):
                j = indices[jj]
                if j == i:
                    continue
                for a in range(bs):
                    s = 0.0
                    for c in range(bs):
                        s += data[jj, a, c] * x[j * bs + c]
                    r[a] -= s
            for a in range(bs):
                s = 0.0
                for c in range(bs):
                    s += dinv[i, a, c] * r[c]
                x[i * bs + a] = s

    @numba.njit(cache=True, nogil=True)
    def _sweep3(indptr, indices, data, dinv, x, b, reverse):  # pragma: no cover - compiled
        # the same as _sweep6, unrolled by hand for 3x3 blocks (the fine level of
        # elasticity)
        n = indptr.size - 1
        for k in range(n):
            i = n - 1 - k if reverse else k
            r0 = b[3 * i]
            r1 = b[3 * i + 1]
            r2 = b[3 * i + 2]
            for jj in range(indptr[i], indptr[i + 1]):
                j = indices[jj]
                if j == i:
                    continue
                x0 = x[3 * j]
                x1 = x[3 * j + 1]
                x2 = x[3 * j + 2]
                r0 -= data[jj, 0, 0] * x0 + data[jj, 0, 1] * x1 + data[jj, 0, 2] * x2
                r1 -= data[jj, 1, 0] * x0 + data[jj, 1, 1] * x1 + data[jj, 1, 2] * x2
                r2 -= data[jj, 2, 0] * x0 + data[jj, 2, 1] * x1 + data[jj, 2, 2] * x2
            x[3 * i] = dinv[i, 0, 0] * r0 + dinv[i, 0, 1] * r1 + dinv[i, 0, 2] * r2
            x[3 * i + 1] = dinv[i, 1, 0] * r0 + dinv[i, 1, 1] * r1 + dinv[i, 1, 2] * r2
            x[3 * i + 2] = dinv[i, 2, 0] * r0 + dinv[i, 2, 1] * r1 + dinv[i, 2, 2] * r2


    @numba.njit(cache=True, nogil=True)
    def _greedy_colours(indptr, indices):  # pragma: no cover - compiled
        # block row i takes the smallest colour none of its neighbours j < i has (rows
        # in order): a function of the pattern alone
        n = indptr.size - 1
        colour = np.full(n, -1, dtype=np.int64)
        mark = np.full(n + 1, -1, dtype=np.int64)  # mark[c] == i: colour c is taken at row i
        for i in range(n):
            for jj in range(indptr[i], indptr[i + 1]):
                j = indices[jj]
                if j != i and colour[j] >= 0:
                    mark[colour[j]] = i
            c = 0
            while mark[c] == i:
                c += 1
            colour[i] = c
        return colour

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _colour_sweep3(indptr, indices, data, dinv, x, b, rows, offsets,
                       reverse):  # pragma: no cover - compiled
        # the update of _sweep3, colour by colour; the rows of one colour share no entry,
        # so they are updated in parallel and the result does not depend on their order
        nc = offsets.size - 1
        for kc in range(nc):
            c = nc - 1 - kc if reverse else kc
            for k in numba.prange(offsets[c], offsets[c + 1]):
                i = rows[k]
                r0 = b[3 * i]
                r1 = b[3 * i + 1]
                r2 = b[3 * i + 2]
                for jj in range(indptr[i], indptr[i + 1]):
                    j = indices[jj]
                    if j == i:
                        continue
                    x0 = x[3 * j]
                    x1 = x[3 * j + 1]
                    x2 = x[3 * j + 2]
                    r0 -= data[jj, 0, 0] * x0 + data[jj, 0, 1] * x1 + data[jj, 0, 2] * x2
                    r1 -= data[jj, 1, 0] * x0 + data[jj, 1, 1] * x1 + data[jj, 1, 2] * x2
                    r2 -= data[jj, 2, 0] * x0 + data[jj, 2, 1] * x1 + data[jj, 2, 2] * x2
                x[3 * i] = dinv[i, 0, 0] * r0 + dinv[i, 0, 1] * r1 + dinv[i, 0, 2] * r2
                x[3 * i + 1] = dinv[i, 1, 0] * r0 + dinv[i, 1, 1] * r1 + dinv[i, 1, 2] * r2
                x[3 * i + 2] = dinv[i, 2, 0] * r0 + dinv[i, 2, 1] * r1 + dinv[i, 2, 2] * r2

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _colour_sweep(indptr, indices, data, dinv, x, b, rows, offsets,
                      reverse):  # pragma: no cover - compiled
        # any square block size (6x6 on the coarse levels), colour by colour
        nc = offsets.size - 1
        bs = data.shape[1]
        for kc in range(nc):
            c = nc - 1 - kc if reverse else kc
            for k in numba.prange(offsets[c], offsets[c + 1]):
                i = rows[k]
                r = np.empty(bs)
                for a in range(bs):
                    r[a] = b[i * bs + a]
                for jj in range(indptr[i], indptr[i + 1]):
                    j = indices[jj]
                    if j == i:
                        continue
                    for a in range(bs):
                        s = 0.0
                        for cc in range(bs):
                            s += data[jj, a, cc] * x[j * bs + cc]
                        r[a] -= s
                for a in range(bs):
                    s = 0.0
                    for cc in range(bs):
                        s += dinv[i, a, cc] * r[cc]
                    x[i * bs + a] = s


def colouring(A: sp.bsr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """Greedy colouring of the block rows of ``A`` in row order (a function of the
    pattern alone): ``(rows, offsets)``, the block rows sorted by colour (in row order
    within one) and where each colour starts, ``(n_colours + 1,)``."""
    colour = _greedy_colours(A.indptr, A.indices)
    rows = np.argsort(colour, kind="stable")
    offsets = np.searchsorted(colour[rows], np.arange(colour.max() + 2))
    return rows.astype(np.int64), offsets.astype(np.int64)


# Block rows from which ``ordering="auto"`` sweeps colour by colour in parallel; smaller
# levels (few rows per colour) keep the sequential sweep (a function of the size only)
MULTICOLOUR_MIN_ROWS = 2000


class BlockGaussSeidel:
    """A compiled block Gauss-Seidel smoother for one BSR matrix.

    Args:
        A: Square BSR matrix with 3x3 or 6x6 blocks (the block sizes of elasticity with
            rigid-body modes), every diagonal block present and invertible (``usable``
            says whether it is; otherwise pyamg's smoother is used).
        sweep: ``"symmetric"`` (forward then backward), ``"forward"`` or ``"backward"``.
        dtype: Precision of the stored blocks and of ``x``, ``b`` in ``__call__``
            (float32 halves the memory traffic; the diagonal blocks are inverted in
            float64 first).
    """

    def __init__(self, A: sp.bsr_matrix, sweep: str = "symmetric",
                 dtype: type = np.float64, ordering: str = "natural") -> None:
        if sweep not in ("symmetric", "forward", "backward"):
            raise ValueError(f"unknown sweep {sweep!r}")
        if ordering not in ("natural", "multicolour", "auto"):
            raise ValueError(f"unknown ordering {ordering!r}")
        self.sweep = sweep
        self.dinv = None
        self.colours = None  # (rows, offsets) of the multicolour sweep, None: natural
        if HAVE_NUMBA and sp.issparse(A) and A.format == "bsr" and \
                A.blocksize in ((3, 3), (6, 6)):
            A = A if A.has_sorted_indices else A.sorted_indices()
            self.indptr, self.indices = A.indptr, A.indices
            self.data = A.data if A.data.dtype == dtype else A.data.astype(dtype)
            dinv = block_diagonal_inverse(A.astype(np.float64))
            self.dinv = None if dinv is None else np.ascontiguousarray(dinv, dtype=dtype)
            n_rows = A.shape[0] // A.blocksize[0]
            if ordering == "multicolour" or (ordering == "auto"
                                             and n_rows >= MULTICOLOUR_MIN_ROWS):
                self.colours = colouring(A)

    @property
    def usable(self) -> bool:
        return self.dinv is not None

    def __call__(self, x: np.ndarray, b: np.ndarray) -> None:
        """One application in place on ``x`` (C-contiguous, length N, of ``dtype``)."""
        args = (self.indptr, self.indices, self.data, self.dinv, x, b)
        if self.colours is not None:
            args = args + self.colours
            kernel = _colour_sweep3 if self.data.shape[1] == 3 else _colour_sweep
        else:
            kernel = _sweep3 if self.data.shape[1] == 3 else _sweep6
        if self.sweep in ("symmetric", "forward"):
            kernel(*args, False)
        if self.sweep in ("symmetric", "backward"):
            kernel(*args, True)
