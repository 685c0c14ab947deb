"""What a caller tells the linear solver about its system, as arguments.

A backend needs more than the matrix to solve elasticity well: the near-null space (the
rigid-body modes) for AMG aggregation, a fixed first coarsening for quadratic elements
(p-multigrid to the corner nodes), and, when the DOFs are expressed in nodal frames
(``u = R u'``, the frictionless stepper's normal/tangent DOFs), that transform, so that
the modes and the coarsening are rotated with the system. ``SolverHints`` carries them
into ``DirichletSolver.solve`` and from there, cut to the reduced system, into
``LinearSolver.factor``; backends take what they use (AMG: the near-null space, the
coarsening, rtol) and ignore the rest (direct backends: everything). No caller writes
into a backend's attributes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["Coarsening", "SolverHints", "frames_matrix", "resolve"]


@dataclass(frozen=True)
class Coarsening:
    """A fixed first coarsening: the interpolation from coarse DOFs to all DOFs.

    Attributes:
        interpolation: ``P`` ``shape=(N, Nc)`` (dimensionless weights): the fine field is
            ``P u_c``. For tet10, ``solve.hierarchy.p1_dof_interpolation`` (the linear
            field of the corner nodes).
        near_null_space: The near-null space on the coarse DOFs ``shape=(Nc, k)`` (the
            rigid-body modes of the corner nodes), the start of aggregation below.
        coarse_dofs: The fine DOFs the coarse columns belong to ``shape=(Nc,)`` int, three
            per node (needed to cut the coarsening to a reduced system; ``None`` once cut,
            as handed to a backend).
    """

    interpolation: sp.spmatrix
    near_null_space: np.ndarray
    coarse_dofs: np.ndarray | None = None


@dataclass(frozen=True)
class SolverHints:
    """Optional knowledge of the system, beyond the matrix.

    Given to ``DirichletSolver.solve``, every field is about the full system of ``N = 3n``
    DOFs in the global x, y, z frame; ``DirichletSolver`` rotates the modes and the
    coarsening by ``nodal_frames`` and cuts them to its reduced system before it hands
    them to the backend's ``factor`` (where they are about the rows of the factored
    matrix, and ``nodal_frames`` is None).

    Attributes:
        near_null_space: ``shape=(N, k)``, or a callable returning it (evaluated only when
            an AMG hierarchy is built); None: the rigid-body modes of the solver's points.
        coarsening: A ``Coarsening`` (or a callable returning one, or None); None: the
            solver's own (tet10 corner nodes when it was given ``cells``).
        nodal_frames: The DOFs of the system are ``u = R u'``: ``R`` block-diagonal
            orthogonal, as a sparse ``(N, N)`` matrix or as blocks ``(n, 3, 3)`` whose
            columns are node i's local axes. The caller passes ``R^T K R`` and
            constraints, values and warm start in the rotated DOFs; the solver rotates the
            near-null space (``R^T B``), the coarsening (``R^T P R_c``) and the rigid-body
            check with it.
        rtol: Relative residual of iterative backends for this solve (None: the
            backend's own).
        near_null_rows: A callable ``rows -> near_null_space[rows]`` ``shape=(len(rows),
            k)`` (or None): the rows a backend needs of the near-null space, built
            without the whole (the PETSc backend asks for its rank's rows). Set by
            ``DirichletSolver`` on the hints it hands to a backend.
        parts: ``shape=(N,)`` int, or a callable returning it: the part (body) of each
            DOF; AMG aggregates nodes of one part only, at every level (two bodies tied
            by contact constraints slide relative to each other, which an aggregate
            across them cannot represent). None: no parts. The PETSc backend ignores it.
    """

    near_null_space: np.ndarray | Callable[[], np.ndarray | None] | None = None
    coarsening: Coarsening | Callable[[], Coarsening | None] | None = None
    nodal_frames: sp.spmatrix | np.ndarray | None = None
    rtol: float | None = None
    near_null_rows: Callable[[np.ndarray], np.ndarray | None] | None = None
    parts: np.ndarray | Callable[[], np.ndarray | None] | None = None


def resolve(value):
    """The value of a hint field: a callable's result, else the value itself."""
    return value() if callable(value) else value


def frames_matrix(frames: sp.spmatrix | np.ndarray) -> sp.csr_matrix:
    """The block-diagonal rotation ``R (3n, 3n)`` CSR of nodal frames.

    Args:
        frames: A sparse matrix (returned as CSR), or blocks ``shape=(n, 3, 3)`` whose
            columns are each node's local axes (every block stored, identity ones too).
    """
    if sp.issparse(frames):
        return frames.tocsr()
    blocks = np.asarray(frames, dtype=np.float64)
    n = len(blocks)
    rows = (3 * np.arange(n)[:, None, None] + np.arange(3)[None, :, None]).repeat(3, 2)
    cols = (3 * np.arange(n)[:, None, None] + np.arange(3)[None, None, :]).repeat(3, 1)
    return sp.csr_matrix((blocks.ravel(), (rows.ravel(), cols.ravel())),
                         shape=(3 * n, 3 * n))
