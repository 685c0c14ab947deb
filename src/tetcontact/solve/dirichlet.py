"""K u = B with prescribed displacements (paper eq. 10), reusable across steps.

The constrained DOFs are eliminated symmetrically: the system keeps its size 3n, rows and
columns of constrained DOFs are replaced by their diagonal entries, and the right-hand
side is ``-K_fc u_c`` on the free rows. The free block is exactly ``K_ff u_f = -K_fc u_c``;
keeping the size fixed lets an AMG hierarchy be reused when the constrained set changes
a little between contact iterations.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from tetcontact.errors import InputError
from tetcontact.solve.base import (
    LinearSolver,
    SingularSystemError,
    choose_backend,
    make_solver,
    rigid_body_modes,
)

__all__ = ["SolveResult", "DirichletSolver", "solve_dirichlet", "check_rigid_body_constraints"]


@dataclass(frozen=True)
class SolveResult:
    """Result of one solve.

    Attributes:
        u: Displacements [m] ``shape=(3n,)`` (prescribed values at constrained DOFs).
        reactions: ``(K u)[fixed_dofs]`` [N] ``shape=(len(fixed_dofs),)``.
        iterations: Krylov iterations (0 for direct backends).
        seconds: Wall time of factor + solve [s].
        backend: Name of the backend used.
    """

    u: np.ndarray
    reactions: np.ndarray
    iterations: int
    seconds: float
    backend: str


def check_rigid_body_constraints(points: np.ndarray, fixed_dofs: np.ndarray) -> None:
    """Raise ``InputError`` unless the constrained DOFs remove all six rigid-body modes.

    The rigid-body modes restricted to the constrained DOFs must have rank 6 (relative
    singular-value tolerance 1e-9 on centred, unit-scaled coordinates).
    """
    R = rigid_body_modes(points)[np.asarray(fixed_dofs, dtype=np.int64)]
    s = np.linalg.svd(R, compute_uv=False) if len(R) else np.zeros(0)
    rank = int(np.sum(s > 1e-9 * max(s[0] if s.size else 0.0, 1.0)))
    if rank < 6:
        raise InputError(
            f"the system is singular: rigid-body motion possible ({len(fixed_dofs)} "
            f"constrained DOFs remove only {rank} of the 6 rigid-body modes)"
        )


class DirichletSolver:
    """Solver state kept between the steps and contact iterations of a run.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)`` (for the rigid-body check and the
            AMG near-null space; update with ``set_points`` as the body moves). Optional.
        solver: Backend name or ``"auto"`` (``choose_backend``).
        reuse_hierarchy: AMG only: keep the hierarchy across ``solve`` calls (CG runs on
            each new matrix; rebuilt automatically when iterations double).
        warm_start: Use the previous solution as CG start when no ``x0`` is given.
        **opts: Backend options (e.g. ``rtol``, ``maxiter`` for AMG).
    """

    def __init__(
        self,
        points: np.ndarray | None = None,
        solver: str = "auto",
        reuse_hierarchy: bool = True,
        warm_start: bool = True,
        **opts: object,
    ) -> None:
        self.points = None if points is None else np.asarray(points, dtype=np.float64)
        self.requested = solver
        self.reuse_hierarchy = reuse_hierarchy
        self.warm_start = warm_start
        self.opts = opts
        self.backend: LinearSolver | None = None
        self._last_u: np.ndarray | None = None

    def set_points(self, points: np.ndarray) -> None:
        """New coordinates [m] ``(n, 3)`` (after a step); the hierarchy may still be reused."""
        self.points = np.asarray(points, dtype=np.float64)

    def _backend(self, n_dofs: int, free: np.ndarray) -> LinearSolver:
        name = choose_backend(n_dofs) if self.requested == "auto" else self.requested
        if self.backend is not None and self.backend.name == name:
            if name == "amg" and self.points is not None:
                self.backend.B = rigid_body_modes(self.points) * free[:, None]
            return self.backend
        opts = dict(self.opts)
        if name == "amg":
            B = None if self.points is None else rigid_body_modes(self.points) * free[:, None]
            opts.update(near_null_space=B, reuse_hierarchy=self.reuse_hierarchy)
        self.backend = make_solver(name, **opts)
        return self.backend

    def solve(
        self,
        K: sp.spmatrix,
        fixed_dofs: np.ndarray,
        fixed_values: np.ndarray,
        x0: np.ndarray | None = None,
    ) -> SolveResult:
        """Solve K u = B with ``u[fixed_dofs] = fixed_values``.

        Args:
            K: Stiffness [N/m] ``(3n, 3n)`` CSR, symmetric.
            fixed_dofs: Constrained DOFs ``3 * node + component`` ``shape=(k,)``, unique.
            fixed_values: Prescribed displacements [m] ``shape=(k,)``.
            x0: Warm start [m] ``shape=(3n,)`` (iterative backends).

        Raises:
            InputError: singular system ("rigid-body motion possible ..."), bad shapes.
            RunFailure: the iterative solver did not converge.
        """
        t0 = time.perf_counter()
        K = sp.csr_matrix(K)
        N = K.shape[0]
        fixed = np.asarray(fixed_dofs, dtype=np.int64).ravel()
        vals = np.broadcast_to(np.asarray(fixed_values, dtype=np.float64), fixed.shape)
        if fixed.size and (fixed.min() < 0 or fixed.max() >= N):
            raise InputError(f"fixed DOF index outside 0..{N - 1}")
        if np.unique(fixed).size != fixed.size:
            raise InputError("fixed_dofs contains repeated DOFs")
        if self.points is not None:
            if self.points.shape != (N // 3, 3):
                raise InputError(f"points shape {self.points.shape} does not match K {K.shape}")
            check_rigid_body_constraints(self.points, fixed)
        free = np.ones(N, dtype=bool)
        free[fixed] = False
        diag = K.diagonal()
        if np.any(diag[free] <= 0.0):
            d = int(np.flatnonzero(free & (diag <= 0.0))[0])
            raise InputError(
                f"the system is singular: rigid-body motion possible (DOF {d}, node {d // 3}, "
                "has no stiffness: a node outside every element?)"
            )
        uc = np.zeros(N)
        uc[fixed] = vals
        A = _eliminate(K, free, diag)
        b = -(K @ uc)
        b[~free] = diag[~free] * vals
        if x0 is None and self.warm_start and self._last_u is not None:
            x0 = self._last_u if self._last_u.shape == (N,) else None
        if x0 is not None:
            x0 = np.array(x0, dtype=np.float64).ravel()
            x0[fixed] = vals
        backend = self._backend(N, free)
        backend.factor(A)
        u = backend.solve(b, x0)
        if not np.all(np.isfinite(u)):
            raise SingularSystemError(
                f"the system is singular: rigid-body motion possible ({backend.name} "
                "returned non-finite values)"
            )
        u[fixed] = vals
        self._last_u = u
        reactions = np.asarray(K[fixed] @ u).ravel() if fixed.size else np.zeros(0)
        return SolveResult(
            u=u,
            reactions=reactions,
            iterations=int(backend.iterations),
            seconds=time.perf_counter() - t0,
            backend=backend.name,
        )


def _eliminate(K: sp.csr_matrix, free: np.ndarray, diag: np.ndarray) -> sp.csr_matrix:
    """K with constrained rows/columns zeroed and their diagonal kept (O(nnz))."""
    rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
    keep = free[rows] & free[K.indices]
    is_diag = rows == K.indices
    data = np.where(keep, K.data, 0.0)
    data[is_diag & ~free[rows]] = diag[rows[is_diag & ~free[rows]]]
    A = sp.csr_matrix((data, K.indices.copy(), K.indptr.copy()), shape=K.shape)
    A.eliminate_zeros()
    return A


def solve_dirichlet(
    K: sp.spmatrix,
    fixed_dofs: np.ndarray,
    fixed_values: np.ndarray,
    points: np.ndarray | None = None,
    solver: str = "auto",
    x0: np.ndarray | None = None,
    **opts: object,
) -> SolveResult:
    """One-off solve of K u = B with prescribed displacements (see ``DirichletSolver``).

    ``points`` [m] ``(n, 3)`` enables the rigid-body check and the AMG near-null space
    (strongly recommended). Use ``DirichletSolver`` in a step loop to keep solver state.
    """
    return DirichletSolver(points, solver=solver, reuse_hierarchy=False, **opts).solve(
        K, fixed_dofs, fixed_values, x0=x0
    )
