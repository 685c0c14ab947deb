"""Compiled total-Lagrangian tangent assembly (Numba, deterministic, no fastmath).

For every element and every quadrature point q the kernel forms

    K_e[a i, b k] += w_q det J_q sum_{J, L} dN_a/dX_J A_iJkL(F_q) dN_b/dX_L

for the element's upper-triangle entries only (``rows``, ``cols``: 78 for tet4, 465 for
tet10) and adds them to their slots of the CSR pattern's upper half (the
``StiffnessAssembler``'s slot map, ``fem/slots.py``). A is the material's tangent at the
quadrature points, so any ``MaterialModel`` goes through the same kernel. The elements'
entries and slots are formed in parallel, chunk by chunk, and summed into their slots in
element order: the sums run in one fixed order, the same bits on every call with the
same input and for any number of threads.
"""

from __future__ import annotations

import numpy as np

from tetcontact.fem.kernels import HAVE_NUMBA
from tetcontact.fem.slots import SlotMap, slot_of

__all__ = ["HAVE_NUMBA", "tangent_upper_sum", "deformation_gradients", "element_forces"]

#: Elements whose entries are formed in parallel before they are summed in element order
#: (bounds the entries held: 8192 x 78 doubles for tet4, x 465 for tet10).
CHUNK = 8192

if HAVE_NUMBA:
    import numba
    from numba import prange

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _tangent_kernel(grads, w, A, t_row, t_col, base, stride, pid, ri, cj,
                        entry_major, n_upper):  # pragma: no cover - compiled
        m, nq, nn, _ = grads.shape
        ne = t_row.shape[0]
        half = np.zeros(n_upper)
        loc = np.zeros((min(m, CHUNK), ne))
        slots = np.empty((min(m, CHUNK), ne), dtype=base.dtype)
        for e0 in range(0, m, CHUNK):
            e1 = min(m, e0 + CHUNK)
            # the element entries in parallel (each element's own sums, in one order)
            for e in prange(e0, e1):
                le = loc[e - e0]
                le[:] = 0.0
                # the slots of its entries (fem/slots.py), for the sums below
                sl = slots[e - e0]
                for t in range(ne):
                    p = pid[t]
                    if entry_major:
                        sl[t] = slot_of(base[p, e], stride[p, e], ri[t], cj[t])
                    else:
                        sl[t] = slot_of(base[e, p], stride[e, p], ri[t], cj[t])
                # T[a, i, k, L] = w sum_J g[a, J] A[i, J, k, L], flat
                T = np.empty(nn * 27)
                for q in range(nq):
                    wq = w[e, q]
                    g = grads[e, q]
                    Aq = A[e, q]
                    for a in range(nn):
                        for i in range(3):
                            for k in range(3):
                                for L in range(3):
                                    s = 0.0
                                    for J in range(3):
                                        s += g[a, J] * Aq[i, J, k, L]
                                    T[((a * 3 + i) * 3 + k) * 3 + L] = wq * s
                    for t in range(ne):
                        o = t_row[t]
                        b = t_col[t]
                        le[t] += T[o] * g[b, 0] + T[o + 1] * g[b, 1] + T[o + 2] * g[b, 2]
            # their sums into the slots in element order (the bits of one sequential pass)
            for e in range(e0, e1):
                le = loc[e - e0]
                sl = slots[e - e0]
                for t in range(ne):
                    half[sl[t]] += le[t]
        return half


    @numba.njit(parallel=True, cache=True, nogil=True)
    def _deformation_gradients(u, cells, grads):  # pragma: no cover - compiled
        m, nq, nn, _ = grads.shape
        F = np.empty((m, nq, 3, 3))
        for e in prange(m):
            for q in range(nq):
                for i in range(3):
                    for j in range(3):
                        s = 0.0
                        for a in range(nn):
                            s += u[3 * cells[e, a] + i] * grads[e, q, a, j]
                        F[e, q, i, j] = s + (1.0 if i == j else 0.0)
        return F


    @numba.njit(parallel=True, cache=True, nogil=True)
    def _element_forces(P, w, grads):  # pragma: no cover - compiled
        m, nq, nn, _ = grads.shape
        fe = np.empty((m, nn, 3))
        for e in prange(m):
            for a in range(nn):
                for i in range(3):
                    s = 0.0
                    for q in range(nq):
                        t = 0.0
                        for j in range(3):
                            t += P[e, q, i, j] * grads[e, q, a, j]
                        s += w[e, q] * t
                    fe[e, a, i] = s
        return fe


def element_forces(P: np.ndarray, w: np.ndarray, grads: np.ndarray) -> np.ndarray:
    """Element internal forces f_e[a, i] = sum_q w_q sum_J P_iJ dN_a/dX_J [N] ``(m, nn, 3)``
    from first Piola-Kirchhoff stresses ``P`` [Pa] ``(m, q, 3, 3)``, weights ``w`` (det J
    times the rule's) [m^3] ``(m, q)`` and reference gradients [1/m] ``(m, q, nn, 3)``;
    element-parallel, each entry's sums in one order (the same bits for any thread count)."""
    return _element_forces(np.ascontiguousarray(P, dtype=np.float64),
                           np.ascontiguousarray(w, dtype=np.float64),
                           np.ascontiguousarray(grads, dtype=np.float64))


def deformation_gradients(u: np.ndarray, cells: np.ndarray, grads: np.ndarray) -> np.ndarray:
    """F = I + grad_X u [-] ``(m, q, 3, 3)`` from displacements ``u`` [m] ``(3n,)``,
    ``cells`` ``(m, nn)`` and reference gradients ``grads`` [1/m] ``(m, q, nn, 3)``:
    each entry the sum over the element's nodes in order from 0, then + I (the order in
    which ``np.einsum("mai,mqaj->mqij", U, grads) + I`` sums here)."""
    return _deformation_gradients(np.ascontiguousarray(u, dtype=np.float64),
                                  np.ascontiguousarray(cells, dtype=np.int64),
                                  np.ascontiguousarray(grads, dtype=np.float64))


def tangent_upper_sum(grads: np.ndarray, w: np.ndarray, A: np.ndarray, rows: np.ndarray,
                      cols: np.ndarray, slots: SlotMap) -> np.ndarray:
    """Summed upper-triangle tangent entries ``(n_upper,)`` [N/m].

    Args:
        grads: dN_a/dX_J on the reference configuration [1/m] ``shape=(m, q, nn, 3)``.
        w: Quadrature weights times det J [m^3] ``shape=(m, q)``.
        A: Material tangent dP/dF [Pa] ``shape=(m, q, 3, 3, 3, 3)``.
        rows, cols: The element's upper entries (DOF ``3 a + i``) ``shape=(ne,)``.
        slots: Where each of them goes (the assembler's ``fem/slots.py`` map, in
            ``Element.scatter_layout``).
    """
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    # each entry's offset of T[a, i, k, :] (row DOF 3 a + i, column DOF 3 b + k) and its
    # column node b: the kernel's inner loop reads them instead of dividing per entry
    t_row = np.ascontiguousarray(9 * rows + 3 * (cols % 3))
    t_col = np.ascontiguousarray(cols // 3)
    return _tangent_kernel(np.ascontiguousarray(grads, dtype=np.float64),
                           np.ascontiguousarray(w, dtype=np.float64),
                           np.ascontiguousarray(A, dtype=np.float64),
                           t_row, t_col, slots.base, slots.stride, slots.pid,
                           slots.ri, slots.cj, slots.entry_major, slots.n_slots)
