"""Reaction forces at constrained DOFs."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["compute_reactions"]


def compute_reactions(K: sp.spmatrix, u: np.ndarray, dofs: np.ndarray) -> np.ndarray:
    """Reactions R = (K u)[dofs] [N] ``shape=(len(dofs),)``.

    Args:
        K: Stiffness [N/m] ``(3n, 3n)``, assembled on the same configuration as ``u``.
        u: Displacements [m] ``shape=(3n,)``.
        dofs: Constrained DOF indices ``3 * node + component`` ``shape=(k,)``.

    Only the needed rows of K are multiplied.
    """
    dofs = np.asarray(dofs, dtype=np.int64)
    K = sp.csr_matrix(K)
    return np.asarray(K[dofs] @ np.asarray(u, dtype=np.float64)).ravel()
