"""Compiled element kernels (Numba): the Jacobian inverse and the element stiffness
entries of any isoparametric element (their slot sums: ``fem/slots.py``).

The stiffness kernel evaluates, per element and quadrature point of the element's
stiffness rule, the Jacobian J = sum_a x_a (x) dN_a/dxi, its inverse (``_inverse3``: the
adjugate over the determinant), the physical gradients scaled by sqrt(w det J) and the
upper entries K_ai,bj += lam g_ai g_bj + mu (g_aj g_bi + delta_ij g_a . g_b) (the weak form
of ``fem/tet4.py``). It is generic over the element: the node count comes from the
reference gradients ``dN (q, nn, 3)``; nothing here knows tet4 from tet10. For tet10 it is
2.9x the batched NumPy path (``fem/stiffness.py``'s fallback); tet4 uses its own NumPy
kernel, measured faster (its cost is the scatter itself: docs/performance.md).

Multithreaded (``prange``) with results independent of the thread count: the element
entries are computed element-parallel into an ``(m, ne)`` array, then summed per slot by
the assembler's slot map (``fem/slots.py``) in increasing order of their position, the
order of ``np.bincount`` and of the sequential ``upper_sum``, so the sums are those bits,
for any thread count.
"""

from __future__ import annotations

import numpy as np

__all__ = ["HAVE_NUMBA", "upper_sum", "element_upper", "jacobian_inverses",
           "linear_tet_upper", "physical_gradients"]

try:  # pragma: no cover - the import itself is what is tested
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False


def _inverse3_numpy(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``_inverse3`` vectorized over ``J (k, 3, 3)``: the same operations, the same bits."""
    a00 = J[:, 1, 1] * J[:, 2, 2] - J[:, 1, 2] * J[:, 2, 1]
    a01 = J[:, 0, 2] * J[:, 2, 1] - J[:, 0, 1] * J[:, 2, 2]
    a02 = J[:, 0, 1] * J[:, 1, 2] - J[:, 0, 2] * J[:, 1, 1]
    det = J[:, 0, 0] * a00 + J[:, 1, 0] * a01 + J[:, 2, 0] * a02
    Ji = np.empty_like(J)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        Ji[:, 0, 0] = a00 * inv
        Ji[:, 0, 1] = a01 * inv
        Ji[:, 0, 2] = a02 * inv
        Ji[:, 1, 0] = (J[:, 1, 2] * J[:, 2, 0] - J[:, 1, 0] * J[:, 2, 2]) * inv
        Ji[:, 1, 1] = (J[:, 0, 0] * J[:, 2, 2] - J[:, 0, 2] * J[:, 2, 0]) * inv
        Ji[:, 1, 2] = (J[:, 0, 2] * J[:, 1, 0] - J[:, 0, 0] * J[:, 1, 2]) * inv
        Ji[:, 2, 0] = (J[:, 1, 0] * J[:, 2, 1] - J[:, 1, 1] * J[:, 2, 0]) * inv
        Ji[:, 2, 1] = (J[:, 0, 1] * J[:, 2, 0] - J[:, 0, 0] * J[:, 2, 1]) * inv
        Ji[:, 2, 2] = (J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]) * inv
    return Ji, det


# elements per block of the compiled tet4 kernel (its scratch arrays are per block)
LINEAR_TET_BLOCK = 128

if HAVE_NUMBA:

    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def _inverse3(J, Ji):  # pragma: no cover - compiled
        # J^-1 = adj(J) / det J; det expanded along J's first column, which for a tet4
        # (J's columns the edges 01, 02, 03) is e1 . (e2 x e3), the cross-product formula
        a00 = J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]
        a01 = J[0, 2] * J[2, 1] - J[0, 1] * J[2, 2]
        a02 = J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]
        det = J[0, 0] * a00 + J[1, 0] * a01 + J[2, 0] * a02
        inv = 1.0 / det
        Ji[0, 0] = a00 * inv
        Ji[0, 1] = a01 * inv
        Ji[0, 2] = a02 * inv
        Ji[1, 0] = (J[1, 2] * J[2, 0] - J[1, 0] * J[2, 2]) * inv
        Ji[1, 1] = (J[0, 0] * J[2, 2] - J[0, 2] * J[2, 0]) * inv
        Ji[1, 2] = (J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]) * inv
        Ji[2, 0] = (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]) * inv
        Ji[2, 1] = (J[0, 1] * J[2, 0] - J[0, 0] * J[2, 1]) * inv
        Ji[2, 2] = (J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) * inv
        return det

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _inverses_kernel(J, Ji, det):  # pragma: no cover - compiled
        for k in numba.prange(J.shape[0]):
            det[k] = _inverse3(J[k], Ji[k])

    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def _jacobian(points, cell, dNq, J):  # pragma: no cover - compiled
        # J[i, r] = sum_a x_a,i dN_a/dxi_r at one quadrature point
        for i in range(3):
            for r in range(3):
                s = 0.0
                for a in range(dNq.shape[0]):
                    s += points[cell[a], i] * dNq[a, r]
                J[i, r] = s

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _gradients_kernel(points, cells, dN, affine, grads, det):  # pragma: no cover
        # grads[e, q, a, i] = dN_a/dxi_r (J^-1)_ri; one Jacobian per element if affine
        m = cells.shape[0]
        p, nn = dN.shape[0], dN.shape[1]
        for e in numba.prange(m):
            J = np.empty((3, 3))
            Ji = np.empty((3, 3))
            d = 0.0
            for q in range(p):
                if q == 0 or not affine:
                    _jacobian(points, cells[e], dN[q], J)
                    d = _inverse3(J, Ji)
                det[e, q] = d
                for a in range(nn):
                    for i in range(3):
                        grads[e, q, a, i] = (dN[q, a, 0] * Ji[0, i] + dN[q, a, 1] * Ji[1, i]
                                             + dN[q, a, 2] * Ji[2, i])

    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def _add_entries(g, lam, mu, rows, cols, loc):  # pragma: no cover - compiled
        # loc[k] += the weak form's entry (rows[k], cols[k]) of one quadrature point
        for k in range(rows.shape[0]):
            r = rows[k]
            c = cols[k]
            a, i = r // 3, r % 3
            b, j = c // 3, c % 3
            v = lam * g[r] * g[c] + mu * g[3 * a + j] * g[3 * b + i]
            if i == j:
                v += mu * (g[3 * a] * g[3 * b] + g[3 * a + 1] * g[3 * b + 1]
                           + g[3 * a + 2] * g[3 * b + 2])
            loc[k] += v

    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def _element_entries(points, cell, dN, w, lam, mu, rows, cols, J, Ji, g,
                         loc):  # pragma: no cover - compiled
        # one element's upper entries into loc (ne,); returns 1.0, or the first
        # non-positive (or NaN) Jacobian determinant, the element's entries then zero
        nq, nn = dN.shape[0], dN.shape[1]
        loc[:] = 0.0
        bad = 1.0
        for q in range(nq):
            _jacobian(points, cell, dN[q], J)
            det = _inverse3(J, Ji)
            if not det > 0.0:
                if bad == 1.0:
                    bad = det  # <= 0 or NaN: never 1.0
                continue
            sc = np.sqrt(w[q] * det)
            for a in range(nn):
                for i in range(3):
                    g[3 * a + i] = sc * (dN[q, a, 0] * Ji[0, i] + dN[q, a, 1] * Ji[1, i]
                                         + dN[q, a, 2] * Ji[2, i])
            _add_entries(g, lam, mu, rows, cols, loc)
        if bad != 1.0:
            loc[:] = 0.0
        return bad

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _elements_kernel(points, cells, dN, w, lam, mu, rows, cols,
                         loc):  # pragma: no cover - compiled
        m = cells.shape[0]
        nn = dN.shape[1]
        bad_det = np.ones(m)
        for e in numba.prange(m):
            J = np.empty((3, 3))
            Ji = np.empty((3, 3))
            g = np.empty(3 * nn)
            bad_det[e] = _element_entries(points, cells[e], dN, w, lam, mu, rows, cols,
                                          J, Ji, g, loc[e])
        return bad_det

    @numba.njit(cache=True, nogil=True)
    def _sum_kernel(points, cells, dN, w, lam, mu, rows, cols, scatter,
                    n_upper):  # pragma: no cover - compiled
        m = cells.shape[0]
        nn = dN.shape[1]
        ne = rows.shape[0]
        half = np.zeros(n_upper)
        loc = np.empty(ne)
        J = np.empty((3, 3))
        Ji = np.empty((3, 3))
        g = np.empty(3 * nn)
        bad = -1
        n_bad = 0
        worst = 0.0
        for e in range(m):
            det = _element_entries(points, cells[e], dN, w, lam, mu, rows, cols, J, Ji, g,
                                   loc)
            if det != 1.0:
                if bad < 0:
                    bad = e
                    worst = det
                n_bad += 1
                continue
            for k in range(ne):
                half[scatter[e, k]] += loc[k]
        return half, bad, n_bad, worst

    @numba.njit(parallel=True, cache=True, nogil=True, error_model="numpy")
    def _linear_tet_kernel(points, cells, lam, mu, rows, cols, swap, dots, K,
                           det):  # pragma: no cover - compiled
        # fem/tet4.tet4_stiffness_upper per element, operation for operation (the same
        # bits): edges, cross products (np.cross's order), det = e1 . (e2 x e3) in the
        # order of tet4_stiffness_upper, gradients scaled by 1/sqrt(6 |det|), P = g_r g_c,
        # then K = lam P + mu P[swap] (+ mu ((P[d0] + P[d1]) + P[d2]) on the diagonal
        # blocks). Blocks of LINEAR_TET_BLOCK elements: the scratch arrays are allocated
        # once per block, and a block's entries are copied into K row by row (78
        # contiguous runs instead of 78 strided writes per element, which cost 30 % more
        # than NumPy at 384 000 tets).
        m = cells.shape[0]
        ne = rows.size
        nb = (m + LINEAR_TET_BLOCK - 1) // LINEAR_TET_BLOCK
        for blk in numba.prange(nb):
            G = np.empty(12)
            P = np.empty(ne)
            lo = blk * LINEAR_TET_BLOCK
            hi = min(m, lo + LINEAR_TET_BLOCK)
            Kb = np.empty((ne, hi - lo))
            for e in range(lo, hi):
                c0, c1, c2, c3 = cells[e, 0], cells[e, 1], cells[e, 2], cells[e, 3]
                a0 = points[c1, 0] - points[c0, 0]
                a1 = points[c1, 1] - points[c0, 1]
                a2 = points[c1, 2] - points[c0, 2]
                b0 = points[c2, 0] - points[c0, 0]
                b1 = points[c2, 1] - points[c0, 1]
                b2 = points[c2, 2] - points[c0, 2]
                d0 = points[c3, 0] - points[c0, 0]
                d1 = points[c3, 1] - points[c0, 1]
                d2 = points[c3, 2] - points[c0, 2]
                x0 = b1 * d2 - b2 * d1  # e2 x e3
                x1 = b2 * d0 - b0 * d2
                x2 = b0 * d1 - b1 * d0
                dt = (a0 * x0 + a2 * x2) + a1 * x1
                det[e] = dt
                s = 1.0 / np.sqrt(6.0 * abs(dt))
                G[3] = x0 * s
                G[4] = x1 * s
                G[5] = x2 * s
                G[6] = (d1 * a2 - d2 * a1) * s  # e3 x e1
                G[7] = (d2 * a0 - d0 * a2) * s
                G[8] = (d0 * a1 - d1 * a0) * s
                G[9] = (a1 * b2 - a2 * b1) * s  # e1 x e2
                G[10] = (a2 * b0 - a0 * b2) * s
                G[11] = (a0 * b1 - a1 * b0) * s
                for i in range(3):
                    G[i] = -((G[3 + i] + G[6 + i]) + G[9 + i])
                for k in range(ne):
                    P[k] = G[rows[k]] * G[cols[k]]
                for k in range(ne):
                    v = P[k] * lam + P[swap[k]] * mu
                    if dots[k, 0] >= 0:
                        v += ((P[dots[k, 0]] + P[dots[k, 1]]) + P[dots[k, 2]]) * mu
                    Kb[k, e - lo] = v
            for k in range(ne):
                K[k, lo:hi] = Kb[k]


def jacobian_inverses(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses and determinants of 3 x 3 Jacobians ``J (..., 3, 3)`` [m per reference
    length]: ``(Jinv (..., 3, 3), det (...,))``, adjugate over determinant (compiled when
    Numba is there, the same operations in NumPy otherwise). A singular J gives inf/NaN
    entries and det 0 (the callers check det), never an exception."""
    shape = J.shape[:-2]
    Jf = np.ascontiguousarray(J, dtype=np.float64).reshape(-1, 3, 3)
    if not HAVE_NUMBA:  # pragma: no cover
        Ji, det = _inverse3_numpy(Jf)
    else:
        Ji = np.empty_like(Jf)
        det = np.empty(len(Jf))
        _inverses_kernel(Jf, Ji, det)
    return Ji.reshape(J.shape), det.reshape(shape)


def physical_gradients(points: np.ndarray, cells: np.ndarray, dN: np.ndarray,
                       affine: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """Physical gradients ``(m, p, nn, 3)`` [1/m] and Jacobian determinants ``(m, p)``
    of cells ``(m, nn)`` on ``points (n, 3)`` [m] from the reference gradients ``dN (p,
    nn, 3)``, compiled (one Jacobian per element when ``affine``); None without Numba
    (the caller's NumPy path). A singular Jacobian gives det 0 and non-finite gradients."""
    if not HAVE_NUMBA:  # pragma: no cover
        return None
    cells = np.ascontiguousarray(cells)
    dN = np.ascontiguousarray(dN, dtype=np.float64)
    grads = np.empty((len(cells), dN.shape[0], dN.shape[1], 3))
    det = np.empty((len(cells), dN.shape[0]))
    _gradients_kernel(np.ascontiguousarray(points, dtype=np.float64), cells, dN,
                      bool(affine), grads, det)
    return grads, det


def _args(points, cells, dN, w, lam, mu, rows, cols):
    return (np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(cells),
            np.ascontiguousarray(dN, dtype=np.float64),
            np.ascontiguousarray(w, dtype=np.float64), float(lam), float(mu),
            np.ascontiguousarray(rows), np.ascontiguousarray(cols))


def upper_sum(points, cells, dN, w, lam, mu, rows, cols, scatter, n_upper):
    """Summed upper-triangle stiffness entries ``(n_upper,)`` [N/m] of any isoparametric
    element, sequentially in element order (the reference of the parallel path), the
    first element with a non-positive Jacobian (-1 if none), their count and that
    Jacobian. ``points (n, 3)`` [m], ``cells (m, nn)``; ``dN (q, nn, 3)``, ``w (q,)``:
    reference gradients and weights of the quadrature; ``lam, mu`` [Pa]; ``rows, cols
    (ne,)`` the element's upper entries; ``scatter (m, ne)`` their slots."""
    return _sum_kernel(*_args(points, cells, dN, w, lam, mu, rows, cols), scatter,
                       int(n_upper))


def linear_tet_upper(points, cells, lam, mu, rows, cols, swap, dots):
    """Upper entries of linear-tet element matrices, entry-major ``(ne, m)`` [N/m], and
    the determinants ``e1 . (e2 x e3)`` ``(m,)`` [m^3] (6 x the signed volume), compiled
    and element-parallel; None without Numba. ``points (n, 3)`` [m], ``cells (m, >= 4)``,
    ``lam, mu`` [Pa]; ``rows, cols (ne,)`` the local upper entries, ``swap (ne,)`` the
    entry of ``g_aj g_bi`` for each, ``dots (ne, 3)`` the three entries of ``g_a . g_b``
    on the diagonal blocks (-1 elsewhere): ``fem/tet4.py``'s tables."""
    if not HAVE_NUMBA:  # pragma: no cover
        return None
    cells = np.ascontiguousarray(cells)
    K = np.empty((len(rows), len(cells)))
    det = np.empty(len(cells))
    _linear_tet_kernel(np.ascontiguousarray(points, dtype=np.float64), cells, float(lam),
                       float(mu), np.ascontiguousarray(rows, dtype=np.int64),
                       np.ascontiguousarray(cols, dtype=np.int64),
                       np.ascontiguousarray(swap, dtype=np.int64),
                       np.ascontiguousarray(dots, dtype=np.int64), K, det)
    return K, det


def element_upper(points, cells, dN, w, lam, mu, rows, cols):
    """Upper-triangle entries of every element matrix ``(m, ne)`` [N/m] (zero rows for
    elements with a non-positive Jacobian) and the first such element (-1 if none),
    their count and its Jacobian determinant; the arithmetic of ``upper_sum``,
    element-parallel. Arguments as ``upper_sum``'s."""
    args = _args(points, cells, dN, w, lam, mu, rows, cols)
    loc = np.empty((args[1].shape[0], len(rows)))
    bad_det = _elements_kernel(*args, loc)
    bad = np.flatnonzero(bad_det != 1.0)
    if bad.size:
        return loc, int(bad[0]), int(bad.size), float(bad_det[bad[0]])
    return loc, -1, 0, 0.0
