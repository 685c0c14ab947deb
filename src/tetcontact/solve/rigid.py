"""The one check that constraints remove the six rigid-body modes of a body.

K of a free body is singular on its rigid-body motions (3 translations, 3 rotations);
prescribing DOFs makes the reduced K positive definite exactly when the modes restricted
to the prescribed DOFs have rank 6. The scenario check (``stepping/setup.py``), the
Dirichlet solve (``solve/dirichlet.py``) and the frictionless stepper's contact
constraints in nodal frames all call ``rigid_mode_rank``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tetcontact.solve.base import SingularSystemError, rigid_body_modes
from tetcontact.solve.hints import frames_matrix

__all__ = ["MODE_NAMES", "RIGID_MODES", "RigidMotionFree", "free_rigid_motion",
           "rigid_mode_rank"]

RIGID_MODES = 6
"""Rigid-body modes of a 3-D body."""

#: the modes of ``solve.base.rigid_body_modes``, in its column order
MODE_NAMES = ("translation along x", "translation along y", "translation along z",
              "rotation about x", "rotation about y", "rotation about z")


class RigidMotionFree(SingularSystemError):
    """The constrained DOFs leave a rigid-body motion free (``rank`` < 6).

    Attributes:
        rank: How many of the 6 modes the constraints remove.
        n_fixed: Number of constrained DOFs.
    """

    def __init__(self, rank: int, n_fixed: int) -> None:
        self.rank, self.n_fixed = int(rank), int(n_fixed)
        super().__init__(
            f"the system is singular: rigid-body motion possible ({n_fixed} constrained "
            f"DOFs remove only {rank} of the {RIGID_MODES} rigid-body modes)")


def rigid_mode_rank(points: np.ndarray, dofs: np.ndarray,
                    frames: sp.spmatrix | np.ndarray | None = None,
                    rtol: float = 1e-9) -> int:
    """How many of the six rigid-body modes the DOFs ``dofs`` remove (0..6).

    The rank of the modes' rows at ``dofs``: singular values above ``rtol`` times the
    largest. The modes are built on the constrained nodes only, centred on them and scaled
    to unit size (the rank does not depend on the centre; the conditioning does), so a
    small part far from the origin or a body of 1e-6 m is judged as one of 1 m.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        dofs: Constrained DOFs ``3 * node + component`` ``shape=(k,)`` int.
        frames: The DOFs are in nodal frames ``u = R u'`` (``SolverHints.nodal_frames``:
            sparse block-diagonal ``(3n, 3n)`` or blocks ``(n, 3, 3)``); None: x, y, z.
        rtol: Relative singular-value tolerance.
    """
    dofs = np.asarray(dofs, dtype=np.int64).ravel()
    if dofs.size == 0:
        return 0
    nodes, local = np.unique(dofs // 3, return_inverse=True)
    modes = rigid_body_modes(np.asarray(points, dtype=np.float64)[nodes])  # (3m, 6)
    if frames is not None:
        idx = (3 * nodes[:, None] + np.arange(3)).ravel()
        R = frames_matrix(frames)[idx][:, idx]  # these nodes' blocks
        modes = np.asarray(R.T @ modes)
    s = np.linalg.svd(modes[3 * local.ravel() + dofs % 3], compute_uv=False)
    return int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0


def free_rigid_motion(modes: np.ndarray, rows: sp.spmatrix | np.ndarray,
                      rtol: float = 1e-8) -> np.ndarray | None:
    """A combination of rigid-body modes that the constraint rows leave free, or None.

    The constraints ``rows @ u = 0`` hold the motions ``u = modes @ c`` when ``rows @ modes``
    has full column rank. Rows and columns are scaled to unit length first (neither changes
    the null space), so a constraint weighted by an area [m^2] counts as one by a DOF.

    Args:
        modes: Rigid-body modes ``(N, k)`` (e.g. 6 per body, zero off the body).
        rows: Constraint rows ``(r, N)`` (driven DOFs as unit rows, contact rows).
        rtol: Singular values below ``rtol`` times the largest (or 1) count as zero.

    Returns:
        The coefficients ``(k,)`` of a free motion (unit norm), or None when all are held.
    """
    A = np.asarray(rows @ modes)
    if A.shape[0] == 0:
        return np.eye(modes.shape[1])[0]
    A = A / np.maximum(np.linalg.norm(modes, axis=0), 1e-300)
    norms = np.linalg.norm(A, axis=1)
    A = A[norms > 0] / norms[norms > 0, None]
    if A.shape[0] < A.shape[1]:
        return np.linalg.svd(np.vstack([A, np.zeros((A.shape[1] - A.shape[0], A.shape[1]))]))[2][-1]
    _, s, vt = np.linalg.svd(A, full_matrices=False)
    return vt[-1] if s[-1] <= rtol * max(s[0], 1.0) else None
