"""Compiled tet10 re-assembly (Numba): element matrices computed and scattered in one pass.

For tet10, ``StiffnessAssembler.assemble`` otherwise builds all (m, 30, 30) element
matrices with batched NumPy products (1.9 s at 66 500 tets), gathers their 465 upper
entries and sums them with ``np.bincount`` over 31 million weights (3 s). The kernel does
the same arithmetic per element and quadrature point (Jacobian, its inverse, physical
gradients scaled by sqrt(w det J), K_ai,bj += lam g_ai g_bj + mu (g_aj g_bi +
delta_ij g_a . g_b)) and adds the element's entries straight into their slots, element by
element (deterministic). Tet4 keeps the NumPy path: measured, a compiled version was no
faster (its cost is the scatter itself).

Multithreaded (``prange``) with results independent of the thread count: the element
entries are computed element-parallel into an ``(m, 465)`` array (each element's
arithmetic as in the sequential kernel), then summed per slot by ``SlotGather``: every
slot of the pattern sums its contributions in increasing order of their position in the
scatter map (a stable sort of the map, once per mesh), which is the order of
``np.bincount`` and of the sequential kernel, so the sums are those bits, for any
thread count. No atomics, no per-thread partial arrays.
"""

from __future__ import annotations

import numpy as np

__all__ = ["HAVE_NUMBA", "tet10_upper_sum", "tet10_element_upper", "SlotGather"]

try:  # pragma: no cover - the import itself is what is tested
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

if HAVE_NUMBA:

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _gather_kernel(order, starts, weights, out):  # pragma: no cover - compiled
        for s in numba.prange(out.size):
            acc = 0.0
            for k in range(starts[s], starts[s + 1]):
                acc += weights[order[k]]
            out[s] = acc

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _tet10_elements(points, cells, dN, w, lam, mu, rows, cols,
                        loc):  # pragma: no cover - compiled
        # the arithmetic of _tet10_kernel, element-parallel, into loc (m, ne); an
        # element with a non-positive Jacobian gets det in bad_det (else 1.0)
        m = cells.shape[0]
        nq = dN.shape[0]
        ne = rows.shape[0]
        bad_det = np.ones(m)
        for e in numba.prange(m):
            g = np.empty(30)
            J = np.empty((3, 3))
            Ji = np.empty((3, 3))
            for k in range(ne):
                loc[e, k] = 0.0
            for q in range(nq):
                for i in range(3):
                    for r in range(3):
                        s = 0.0
                        for a in range(10):
                            s += points[cells[e, a], i] * dN[q, a, r]
                        J[i, r] = s
                det = (J[0, 0] * (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1])
                       - J[0, 1] * (J[1, 0] * J[2, 2] - J[1, 2] * J[2, 0])
                       + J[0, 2] * (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]))
                if not det > 0.0:
                    if bad_det[e] == 1.0:
                        bad_det[e] = det  # <= 0 or NaN: never 1.0
                    continue
                inv = 1.0 / det
                Ji[0, 0] = (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]) * inv
                Ji[0, 1] = (J[0, 2] * J[2, 1] - J[0, 1] * J[2, 2]) * inv
                Ji[0, 2] = (J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]) * inv
                Ji[1, 0] = (J[1, 2] * J[2, 0] - J[1, 0] * J[2, 2]) * inv
                Ji[1, 1] = (J[0, 0] * J[2, 2] - J[0, 2] * J[2, 0]) * inv
                Ji[1, 2] = (J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]) * inv
                Ji[2, 0] = (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]) * inv
                Ji[2, 1] = (J[0, 1] * J[2, 0] - J[0, 0] * J[2, 1]) * inv
                Ji[2, 2] = (J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) * inv
                sc = np.sqrt(w[q] * det)
                for a in range(10):
                    for i in range(3):
                        g[3 * a + i] = sc * (dN[q, a, 0] * Ji[0, i] + dN[q, a, 1] * Ji[1, i]
                                             + dN[q, a, 2] * Ji[2, i])
                for k in range(ne):
                    r = rows[k]
                    c = cols[k]
                    a, i = r // 3, r % 3
                    b, j = c // 3, c % 3
                    v = lam * g[r] * g[c] + mu * g[3 * a + j] * g[3 * b + i]
                    if i == j:
                        v += mu * (g[3 * a] * g[3 * b] + g[3 * a + 1] * g[3 * b + 1]
                                   + g[3 * a + 2] * g[3 * b + 2])
                    loc[e, k] += v
            if bad_det[e] != 1.0:
                for k in range(ne):
                    loc[e, k] = 0.0
        return bad_det

    @numba.njit(cache=True, nogil=True)
    def _tet10_kernel(points, cells, dN, w, lam, mu, rows, cols, scatter,
                      n_upper):  # pragma: no cover - compiled
        m = cells.shape[0]
        nq = dN.shape[0]
        ne = rows.shape[0]
        half = np.zeros(n_upper)
        loc = np.empty(ne)
        g = np.empty(30)
        J = np.empty((3, 3))
        Ji = np.empty((3, 3))
        bad = -1
        n_bad = 0
        worst = 0.0
        for e in range(m):
            loc[:] = 0.0
            ok = True
            for q in range(nq):
                for i in range(3):
                    for r in range(3):
                        s = 0.0
                        for a in range(10):
                            s += points[cells[e, a], i] * dN[q, a, r]
                        J[i, r] = s
                det = (J[0, 0] * (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1])
                       - J[0, 1] * (J[1, 0] * J[2, 2] - J[1, 2] * J[2, 0])
                       + J[0, 2] * (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]))
                if not det > 0.0:
                    if ok:
                        if bad < 0:
                            bad = e
                            worst = det
                        n_bad += 1
                    ok = False
                    continue
                inv = 1.0 / det
                Ji[0, 0] = (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]) * inv
                Ji[0, 1] = (J[0, 2] * J[2, 1] - J[0, 1] * J[2, 2]) * inv
                Ji[0, 2] = (J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]) * inv
                Ji[1, 0] = (J[1, 2] * J[2, 0] - J[1, 0] * J[2, 2]) * inv
                Ji[1, 1] = (J[0, 0] * J[2, 2] - J[0, 2] * J[2, 0]) * inv
                Ji[1, 2] = (J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]) * inv
                Ji[2, 0] = (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]) * inv
                Ji[2, 1] = (J[0, 1] * J[2, 0] - J[0, 0] * J[2, 1]) * inv
                Ji[2, 2] = (J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) * inv
                sc = np.sqrt(w[q] * det)
                for a in range(10):
                    for i in range(3):
                        g[3 * a + i] = sc * (dN[q, a, 0] * Ji[0, i] + dN[q, a, 1] * Ji[1, i]
                                             + dN[q, a, 2] * Ji[2, i])
                for k in range(ne):
                    r = rows[k]
                    c = cols[k]
                    a, i = r // 3, r % 3
                    b, j = c // 3, c % 3
                    v = lam * g[r] * g[c] + mu * g[3 * a + j] * g[3 * b + i]
                    if i == j:
                        v += mu * (g[3 * a] * g[3 * b] + g[3 * a + 1] * g[3 * b + 1]
                                   + g[3 * a + 2] * g[3 * b + 2])
                    loc[k] += v
            if ok:
                for k in range(ne):
                    half[scatter[e, k]] += loc[k]
        return half, bad, n_bad, worst


def tet10_upper_sum(points, cells, dN, w, lam, mu, rows, cols, scatter, n_upper):
    """Summed upper-triangle stiffness entries ``(n_upper,)`` [N/m] of tet10 elements,
    the first element with a non-positive Jacobian (-1 if none), their count and that
    Jacobian. ``dN (q, 10, 3)``, ``w (q,)``: reference gradients and weights of the
    quadrature; ``rows, cols (465,)`` the element's upper entries; ``scatter (m, 465)``
    their slots."""
    return _tet10_kernel(np.ascontiguousarray(points, dtype=np.float64),
                         np.ascontiguousarray(cells), np.ascontiguousarray(dN),
                         np.ascontiguousarray(w, dtype=np.float64), float(lam), float(mu),
                         np.ascontiguousarray(rows), np.ascontiguousarray(cols),
                         scatter, int(n_upper))


class SlotGather:
    """Sums of weights by slot, ``np.bincount(scatter, weights, minlength=n_slots)``'s
    bits, computed slot-parallel.

    Args:
        scatter: Slot of every weight ``(k,)`` int, in ``[0, n_slots)``.
        n_slots: Number of slots (the pattern's upper entries).

    Memory: one index per weight (int32 below 2^31 weights), besides ``scatter``.
    """

    def __init__(self, scatter: np.ndarray, n_slots: int) -> None:
        scatter = np.asarray(scatter).ravel()
        idx = np.int32 if scatter.size < 2**31 - 1 else np.int64
        self.order = np.argsort(scatter, kind="stable").astype(idx)
        counts = np.bincount(scatter, minlength=n_slots)
        self.starts = np.zeros(n_slots + 1, dtype=np.int64)
        np.cumsum(counts, out=self.starts[1:])
        self.n_slots = int(n_slots)

    def __call__(self, weights: np.ndarray) -> np.ndarray:
        """``(n_slots,)`` float64: the sum of the weights ``(k,)`` of each slot, in
        increasing order of their position."""
        w = np.ascontiguousarray(weights, dtype=np.float64).ravel()
        out = np.empty(self.n_slots)
        _gather_kernel(self.order, self.starts, w, out)
        return out


def tet10_element_upper(points, cells, dN, w, lam, mu, rows, cols):
    """Upper-triangle entries of every tet10 element matrix ``(m, 465)`` [N/m] (zero rows
    for elements with a non-positive Jacobian) and the first such element (-1 if none),
    their count and its Jacobian determinant; the arithmetic of ``tet10_upper_sum``,
    element-parallel."""
    cells = np.ascontiguousarray(cells)
    loc = np.empty((cells.shape[0], len(rows)))
    bad_det = _tet10_elements(np.ascontiguousarray(points, dtype=np.float64), cells,
                              np.ascontiguousarray(dN),
                              np.ascontiguousarray(w, dtype=np.float64), float(lam),
                              float(mu), np.ascontiguousarray(rows),
                              np.ascontiguousarray(cols), loc)
    bad = np.flatnonzero(bad_det != 1.0)
    if bad.size:
        return loc, int(bad[0]), int(bad.size), float(bad_det[bad[0]])
    return loc, -1, 0, 0.0
