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
        self.n_points = int(n_points)
        self.n_dofs = 3 * self.n_points
        self.order = 1 if cells.shape[1] == 4 else 2
        dofs = element_dofs(cells)
        nd = dofs.shape[1]
        r, c = np.triu_indices(nd)
        self._upper_flat = r * nd + c
        # K is symmetric: only the upper triangle of each element matrix is summed, into
        # the slots of the global upper triangle; the full CSR data is then one gather.
        # tet4 entries come entry-major (78, m) from the fast kernel, tet10 element-major.
        if self.order == 1:
            R, C = dofs.T[r], dofs.T[c]
        else:
            R, C = dofs[:, r], dofs[:, c]
        N = self.n_dofs
        hkeys = np.minimum(R, C) * N + np.maximum(R, C)
        del R, C
        ukeys, inverse = np.unique(hkeys.ravel(), return_inverse=True)
        del hkeys
        self.scatter = inverse.ravel().astype(np.intp, copy=False)
        self.n_upper = int(ukeys.size)
        lo, hi = ukeys // N, ukeys % N
        fkeys = np.union1d(ukeys, hi * N + lo)
        frow, fcol = fkeys // N, fkeys % N
        self.full_to_upper = np.searchsorted(
            ukeys, np.minimum(frow, fcol) * N + np.maximum(frow, fcol)
        ).astype(np.intp)
        idx_dtype = np.int32 if max(fkeys.size, N) < 2**31 - 1 else np.int64
        self.indices = fcol.astype(idx_dtype)
        self.indptr = np.zeros(N + 1, dtype=idx_dtype)
        np.cumsum(np.bincount(frow, minlength=N), out=self.indptr[1:])
        self.nnz = int(fkeys.size)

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
