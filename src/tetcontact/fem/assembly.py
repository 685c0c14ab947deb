"""Global stiffness assembly with a pattern and scatter map built once per mesh.

K u = B (paper eq. 10) is re-assembled on moved coordinates at every step; the
connectivity does not change, so the CSR pattern and the map from each element-matrix
entry to its CSR data slot are computed once, and ``assemble`` only evaluates the element
matrices and sums them into the data array with one ``np.bincount``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tetcontact.errors import InputError
from tetcontact.fem.material import Material
from tetcontact.fem.tet4 import tet4_stiffness, tet4_stiffness_upper
from tetcontact.fem.tet10 import tet10_stiffness

__all__ = ["StiffnessAssembler", "assemble_stiffness", "element_dofs"]


def element_dofs(cells: np.ndarray) -> np.ndarray:
    """Global DOFs of each element ``shape=(m, 3 nn)``, ``3 * node + component``."""
    return (3 * cells[:, :, None] + np.arange(3)).reshape(len(cells), -1)


class StiffnessAssembler:
    """Assembles the linear-elastic stiffness K ``(3n, 3n)`` of a fixed connectivity.

    Args:
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int (Gmsh tet10 order).
        n_points: Number of mesh nodes n (nodes unused by cells get empty rows).

    Memory: the scatter map holds one intp per upper-triangle element entry (78 per tet4,
    465 per tet10), e.g. 44 MB for 70 000 tet4.
    """

    def __init__(self, cells: np.ndarray, n_points: int) -> None:
        cells = np.asarray(cells)
        if cells.ndim != 2 or cells.shape[1] not in (4, 10):
            raise InputError(f"cells must have shape (m, 4) or (m, 10), got {cells.shape}")
        cells = cells.astype(np.int64, copy=False)
        if cells.size and (cells.min() < 0 or cells.max() >= n_points):
            raise InputError(
                f"cells reference node {int(cells.max())} or {int(cells.min())} "
                f"outside 0..{n_points - 1}"
            )
        self.cells = cells
        self.n_points = n = int(n_points)
        self.n_dofs = N = 3 * n
        self.order = 1 if cells.shape[1] == 4 else 2
        m, nn = cells.shape
        r, c = np.triu_indices(3 * nn)
        self._upper_flat = r * 3 * nn + c
        # Node graph: K has a dense 3x3 block for every pair of nodes sharing an element.
        # Building the pattern on nodes (nn^2 pairs per element) instead of DOFs (9x more)
        # and deriving the DOF layout arithmetically is what keeps this step cheap.
        a_loc, b_loc = np.meshgrid(np.arange(nn), np.arange(nn), indexing="ij")
        I = cells[:, a_loc.ravel()].ravel()
        J = cells[:, b_loc.ravel()].ravel()
        g = sp.csr_matrix((np.ones(I.size, dtype=np.int8), (I, J)), shape=(n, n))
        del I, J
        g.sum_duplicates()  # canonical: sorted column indices in every row
        gptr = g.indptr.astype(np.int64)
        gcol = g.indices.astype(np.int64)
        deg = np.diff(gptr)
        grow = np.repeat(np.arange(n, dtype=np.int64), deg)
        gkeys = grow * n + gcol  # sorted (row-major, columns sorted)
        # DOF CSR: row 3I+i holds [3J+0, 3J+1, 3J+2 for J in nbrs(I)]; the entry
        # (3I+i, 3J+j) of graph position q sits at 9 ptr[I] + 3 i deg[I] + 3 (q - ptr[I]) + j.
        q = np.arange(gkeys.size, dtype=np.int64)
        base = 9 * gptr[grow] + 3 * (q - gptr[grow])  # (nq,)
        ii = np.arange(3)
        slot = (base[:, None, None] + 3 * ii[:, None] * deg[grow][:, None, None]
                + ii[None, :]).reshape(-1, 3, 3)  # slot[q, i, j]
        self.nnz = nnz = 9 * gkeys.size
        idx_dtype = np.int32 if max(nnz, N) < 2**31 - 1 else np.int64
        indices = np.empty(nnz, dtype=np.int64)
        indices[slot.ravel()] = np.broadcast_to(3 * gcol[:, None, None] + ii[None, None, :],
                                                 slot.shape).ravel()
        self.indices = indices.astype(idx_dtype)
        self.indptr = np.zeros(N + 1, dtype=idx_dtype)
        np.cumsum(np.repeat(3 * deg, 3), out=self.indptr[1:])
        # Lower-triangle entries are gathered from their transposed upper slot.
        qt = np.searchsorted(gkeys, gcol * n + grow)
        full_to_upper = np.empty(nnz, dtype=np.intp)
        full_to_upper[slot.ravel()] = np.where(
            (grow < gcol)[:, None, None] | ((grow == gcol)[:, None, None]
                                          & (ii[:, None] <= ii[None, :])),
            slot, slot[qt].transpose(0, 2, 1)).ravel()
        self.full_to_upper = full_to_upper
        del slot, base, indices, qt
        # Scatter map: element upper entry (r, c) = (3a+i, 3b+j) -> its upper slot.
        # Entry-major (n_upper_local, m) for tet4 (the kernel's layout), element-major
        # for tet10.
        ra, ri, cb, cj = r // 3, r % 3, c // 3, c % 3
        # The graph position depends only on the element's node pair (a, b), a <= b:
        # 10 pairs per tet4 (55 per tet10) instead of 78 (465) DOF entries, so the
        # binary search runs on 7.8x (8.5x) fewer keys (at 10^6 tets it was 49 s).
        pa, pb = np.triu_indices(nn)
        pair_of = np.full((nn, nn), -1, dtype=np.int64)
        pair_of[pa, pb] = np.arange(pa.size)
        pid = pair_of[ra, cb]  # ra <= cb for upper-triangle entries
        Pa, Pb = cells[:, pa].T, cells[:, pb].T  # (n_pairs, m)
        qe_pair = np.searchsorted(gkeys, np.minimum(Pa, Pb) * n + np.maximum(Pa, Pb))
        swap_pair = Pa > Pb
        del Pa, Pb
        qe = qe_pair[pid]  # (nu, m)
        swap = swap_pair[pid]
        del qe_pair, swap_pair
        i_e = np.where(swap, cj[:, None], ri[:, None])
        j_e = np.where(swap, ri[:, None], cj[:, None])
        del swap
        qrow = grow[qe]
        scatter = (9 * gptr[qrow] + 3 * i_e * deg[qrow] + 3 * (qe - gptr[qrow]) + j_e)
        del qe, qrow, i_e, j_e
        if self.order == 2:
            scatter = scatter.T
        self.scatter = np.ascontiguousarray(scatter).ravel().astype(np.intp, copy=False)
        self.n_upper = nnz

    def element_matrices(self, points: np.ndarray, material: Material) -> np.ndarray:
        """Element stiffness matrices [N/m] ``shape=(m, 3 nn, 3 nn)`` on ``points``."""
        points = np.asarray(points, dtype=np.float64)
        if self.order == 1:
            return tet4_stiffness(points, self.cells, material)
        return tet10_stiffness(points, self.cells, material)

    def assemble(self, points: np.ndarray, material: Material) -> sp.csr_matrix:
        """Stiffness K [N/m] on the coordinates ``points`` [m] ``shape=(n, 3)``.

        Returns a canonical (sorted, duplicate-free) ``csr_matrix (3n, 3n)`` holding the
        full symmetric matrix. Raises ``RunFailure`` for an inverted element.
        """
        points = np.asarray(points, dtype=np.float64)
        if points.shape != (self.n_points, 3):
            raise InputError(f"points must have shape ({self.n_points}, 3), got {points.shape}")
        if self.order == 1:
            upper = tet4_stiffness_upper(points, self.cells, material)
        else:
            Ke = tet10_stiffness(points, self.cells, material)
            upper = Ke.reshape(len(Ke), -1)[:, self._upper_flat]
        half = np.bincount(self.scatter, weights=upper.reshape(-1), minlength=self.n_upper)
        data = half[self.full_to_upper]
        K = sp.csr_matrix(
            (data, self.indices.copy(), self.indptr.copy()), shape=(self.n_dofs, self.n_dofs)
        )
        K.has_canonical_format = True
        return K


def assemble_stiffness(points: np.ndarray, cells: np.ndarray, material: Material) -> sp.csr_matrix:
    """One-off assembly of K [N/m] ``(3n, 3n)``; use ``StiffnessAssembler`` in loops."""
    return StiffnessAssembler(cells, len(points)).assemble(points, material)
