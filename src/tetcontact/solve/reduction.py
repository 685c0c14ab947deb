"""Compiled pieces of ``DirichletSolver``'s reduction to the kept DOFs: the layout of
the reduced BSR system, the gather of K's entries into it, its right-hand side and K's
diagonal. Each gives the arrays of the NumPy / SciPy expression it replaces, bit for
bit (data movement, or sums in SciPy's order); ``HAVE_NUMBA`` false: the callers keep
those expressions. Measurements: docs/performance.md, "R^T K R by node blocks, ...".
"""

from __future__ import annotations

import numpy as np

from tetcontact.solve.parallel import HAVE_NUMBA

__all__ = ["HAVE_NUMBA", "reduced_layout", "gather_entries", "kept_rhs", "diagonal_slots",
           "diagonal_of"]

if HAVE_NUMBA:
    import numba
    from numba import prange

    @numba.njit(cache=True, nogil=True)
    def reduced_layout(bptr, bcol, slots, keep_n, new_node, free_k, all_free):  # pragma: no cover
        """The reduced system's layout from K's node blocks (``rotation.node_blocks``):
        the blocks of kept nodes in K's order, as ``dirichlet._reduced_pattern`` lays
        them out. Returns ``(gather (9b,), mask (9b,) bool, all_true, nj (b,),
        indptr (m + 1,), diagonal (m,))``: positions in K.data (0 where K stores
        nothing), where the entries are kept (stored, and not a coupling of a constrained
        DOF of a partly constrained node), whether all are, each block's column, the
        block rows' pointers and each row's diagonal block (-1: none)."""
        n = bptr.size - 1
        m = 0
        nsel = 0
        for a in range(n):
            if keep_n[a]:
                m += 1
                for k in range(bptr[a], bptr[a + 1]):
                    if keep_n[bcol[k]]:
                        nsel += 1
        gather = np.empty(9 * nsel, dtype=slots.dtype)
        mask = np.empty(9 * nsel, dtype=np.bool_)
        nj = np.empty(nsel, dtype=slots.dtype)
        indptr = np.zeros(m + 1, dtype=slots.dtype)
        diagonal = np.full(m, -1, dtype=np.int64)
        all_true = True
        p = 0
        for a in range(n):
            if not keep_n[a]:
                continue
            ia = new_node[a]
            for k in range(bptr[a], bptr[a + 1]):
                b = bcol[k]
                if not keep_n[b]:
                    continue
                jb = new_node[b]
                nj[p] = jb
                if ia == jb:
                    diagonal[ia] = p
                for e in range(9):
                    s = slots[k, e]
                    gather[9 * p + e] = s if s > 0 else 0
                    keep = s >= 0
                    if keep and not all_free:
                        r = e // 3
                        c = e % 3
                        keep = (free_k[3 * ia + r] and free_k[3 * jb + c]) or (
                            ia == jb and r == c)
                    mask[9 * p + e] = keep
                    all_true = all_true and keep
                p += 1
            indptr[ia + 1] = p
        return gather, mask, all_true, nj, indptr, diagonal

    @numba.njit(parallel=True, cache=True, nogil=True)
    def gather_entries(kdata, gather, mask, masked):  # pragma: no cover - compiled
        """``np.where(mask, kdata[gather], 0.0)`` (``masked`` false: ``kdata[gather]``)."""
        out = np.empty(gather.size)
        for i in prange(gather.size):
            out[i] = kdata[gather[i]] if (not masked or mask[i]) else 0.0
        return out

    @numba.njit(parallel=True, cache=True, nogil=True)
    def kept_rhs(indptr, indices, data, uc, rows, free_k):  # pragma: no cover - compiled
        """``b = -(K @ uc)[rows]; b[~free_k] = 0``: each row's sum in storage order
        from 0, as SciPy's ``csr_matvec``."""
        b = np.empty(rows.size)
        for i in prange(rows.size):
            if free_k[i]:
                r = rows[i]
                s = 0.0
                for jj in range(indptr[r], indptr[r + 1]):
                    s += data[jj] * uc[indices[jj]]
                b[i] = -s
            else:
                b[i] = 0.0
        return b

    @numba.njit(parallel=True, cache=True, nogil=True)
    def diagonal_of(kdata, pos):  # pragma: no cover - compiled
        """K's diagonal from its entries' positions (-1: not stored, 0)."""
        d = np.empty(pos.size)
        for i in prange(pos.size):
            d[i] = kdata[pos[i]] if pos[i] >= 0 else 0.0
        return d


def diagonal_slots(bptr: np.ndarray, bcol: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """The positions in K.data of K's diagonal ``(3n,)`` int64 (-1: not stored), from
    its node blocks (``rotation.node_blocks``)."""
    n = bptr.size - 1
    brow = np.repeat(np.arange(n), np.diff(bptr))
    on = np.flatnonzero(brow == bcol)
    pos = np.full((n, 3), -1, dtype=np.int64)
    pos[brow[on]] = slots[on][:, [0, 4, 8]]
    return pos.ravel()
