"""Where each element-matrix entry goes in the stiffness pattern, computed, not stored.

An element upper entry (3a+i, 3b+j) of element el lands in the upper slot

    base + i stride + j          (node a <= node b)
    base + j stride + i          (node a > node b: the transposed slot)

where base is the first upper-pattern entry of the node pair's block and stride its
row's length in DOFs (``fem/assembly.py``, ``StiffnessAssembler``). Per element only the
base and stride of each of its node pairs are kept (10 per tet4, 55 per tet10, int32, a
swapped pair's stride negated), not one slot per entry (78, 465): 80 B per tet4 against
the 312 B of a slot map and the 406 B of a sorted one (docs/scaling.md).

The sums (``SlotMap.__call__``) add the weights of each slot in increasing order of
their position in the weights array, the order of ``np.bincount`` over the slots, so the
result is those bits at any thread count: one thread, or (element-major weights) each
thread owns a contiguous range of slots, reads every weight in order and adds those of
its range (no atomics, no per-thread partial arrays).
"""

from __future__ import annotations

import numpy as np

from tetcontact.fem.kernels import HAVE_NUMBA

__all__ = ["SlotMap", "mirror_lower", "slot_of"]

#: Weights below which the sums of element-major weights (tet10) run on one thread; the
#: entry-major ones (tet4) always do. Each thread reads every weight, so a second one
#: pays only where the writes dominate (docs/performance.md).
PARALLEL_MIN_WEIGHTS = 1_000_000

if HAVE_NUMBA:
    import numba

    @numba.njit(inline="always", nogil=True)
    def slot_of(base, stride, i, j):  # pragma: no cover - compiled
        """The upper slot of entry (i, j) of a node pair's block (module text)."""
        if stride < 0:
            return base - j * stride + i
        return base + i * stride + j

    @numba.njit(cache=True, nogil=True)
    def _sum_sequential(base, stride, pid, ri, cj, entry_major, w,
                        out):  # pragma: no cover - compiled
        ne = pid.size
        m = base.shape[1] if entry_major else base.shape[0]
        out[:] = 0.0
        if entry_major:
            for e in range(ne):
                p = pid[e]
                i = ri[e]
                j = cj[e]
                for el in range(m):
                    out[slot_of(base[p, el], stride[p, el], i, j)] += w[e * m + el]
        else:
            for el in range(m):
                for e in range(ne):
                    p = pid[e]
                    out[slot_of(base[el, p], stride[el, p], ri[e], cj[e])] += w[el * ne + e]

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _sum_split(base, stride, pid, ri, cj, w, bounds, out):  # pragma: no cover
        # element-major weights only (the layout where a second thread pays)
        ne = pid.size
        m = base.shape[0]
        for t in numba.prange(bounds.size - 1):
            lo = bounds[t]
            hi = bounds[t + 1]
            for s in range(lo, hi):
                out[s] = 0.0
            for el in range(m):
                for e in range(ne):
                    p = pid[e]
                    s = slot_of(base[el, p], stride[el, p], ri[e], cj[e])
                    if s >= lo and s < hi:
                        out[s] += w[el * ne + e]
    @numba.njit(parallel=True, cache=True, nogil=True)
    def mirror_lower(data, base, stride, trans):  # pragma: no cover - compiled
        """The lower-triangle entries of a symmetric node-block CSR ``data`` (nnz,)
        copied in place from their transposed upper ones: per graph position q its block
        at ``base[q] + i stride[q] + j``, ``trans[q]`` the position of the transposed
        block (below q: a lower block; q: a diagonal block, whose entries below its
        diagonal are copied)."""
        for q in numba.prange(base.size):
            t = trans[q]
            b = base[q]
            s = stride[q]
            if t < q:
                bt = base[t]
                st = stride[t]
                for i in range(3):
                    for j in range(3):
                        data[b + i * s + j] = data[bt + j * st + i]
            elif t == q:
                for i in range(1, 3):
                    for j in range(i):
                        data[b + i * s + j] = data[b + j * s + i]
else:  # pragma: no cover
    slot_of = mirror_lower = None


class SlotMap:
    """The upper slot of every element upper entry of a pattern (module text).

    Args:
        pair_position: Node-graph position of every element node pair
            ``(n_pairs, m)`` int (``assembly.node_graph``'s ``pair_position``).
        pair_swapped: Where the pair's first local node has the larger global index
            ``(n_pairs, m)`` bool.
        base, stride: Each graph position's first upper-pattern entry and its row's
            length in DOFs ``(nq,)`` int.
        pid, ri, cj: Each local upper entry's node pair and its DOF components
            ``(ne,)`` int.
        entry_major: Layout of the weights: ``(ne, m)`` (True) or ``(m, ne)``
            (``Element.scatter_layout``).
        n_slots: Upper entries of the pattern.

    Attributes:
        base, stride: Each element node pair's block base and row stride (negated where
            swapped), ``(n_pairs, m)`` when ``entry_major`` else ``(m, n_pairs)``, int32
            below 2^31 slots.
    """

    def __init__(self, pair_position: np.ndarray, pair_swapped: np.ndarray,
                 base: np.ndarray, stride: np.ndarray, pid: np.ndarray, ri: np.ndarray,
                 cj: np.ndarray, entry_major: bool, n_slots: int) -> None:
        idx = np.int32 if n_slots < 2**31 - 1 else np.int64
        self.entry_major = bool(entry_major)
        pos = np.asarray(pair_position)
        if not self.entry_major:  # each element's pairs together, as its weights
            pos, pair_swapped = pos.T, np.asarray(pair_swapped).T
        self.base = np.ascontiguousarray(np.asarray(base)[pos], dtype=idx)
        st = np.asarray(stride)[pos].astype(idx)
        self.stride = np.ascontiguousarray(np.where(pair_swapped, -st, st))
        del pos, st
        self.pid = np.asarray(pid, dtype=np.int64)
        self.ri = np.asarray(ri, dtype=np.int64)
        self.cj = np.asarray(cj, dtype=np.int64)
        self.n_slots = int(n_slots)
        self.n_elements = int(pair_position.shape[1])

    @property
    def n_weights(self) -> int:
        """Element upper entries in all (``ne m``)."""
        return self.pid.size * self.n_elements

    @property
    def nbytes(self) -> int:
        """Bytes held."""
        return self.base.nbytes + self.stride.nbytes

    def full(self) -> np.ndarray:
        """The slot of every weight ``(ne m,)`` in the weights' layout (NumPy)."""
        if self.entry_major:
            b, st = self.base[self.pid], self.stride[self.pid]  # (ne, m)
            i, j = self.ri[:, None], self.cj[:, None]
        else:
            b, st = self.base[:, self.pid], self.stride[:, self.pid]  # (m, ne)
            i, j = self.ri[None, :], self.cj[None, :]
        slots = np.where(st < 0, b - j * st + i, b + i * st + j)
        return slots.astype(self.base.dtype, copy=False).ravel()

    def __call__(self, weights: np.ndarray) -> np.ndarray:
        """``(n_slots,)`` float64: each slot's weights ``(ne m,)`` in the weights' layout
        summed in increasing order of position (``np.bincount(self.full(), weights)``'s
        bits)."""
        w = np.ascontiguousarray(weights, dtype=np.float64).ravel()
        if w.size != self.n_weights:
            raise ValueError(f"{w.size} weights for {self.n_weights} element entries")
        if not HAVE_NUMBA:  # pragma: no cover
            return np.bincount(self.full(), weights=w, minlength=self.n_slots)
        out = np.empty(self.n_slots)
        threads = 1 if self.entry_major else numba.get_num_threads()
        if threads == 1 or w.size < PARALLEL_MIN_WEIGHTS:
            _sum_sequential(self.base, self.stride, self.pid, self.ri, self.cj,
                            self.entry_major, w, out)
        else:
            bounds = np.linspace(0, self.n_slots, threads + 1).astype(np.int64)
            _sum_split(self.base, self.stride, self.pid, self.ri, self.cj, w, bounds, out)
        return out
