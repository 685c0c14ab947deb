"""What every linear solver backend offers (:class:`LinearSolver`) and the error of a
singular system: the interface that the backends of :mod:`tetcontact.solve.base` and
:mod:`tetcontact.solve.petsc` implement, apart from the registry that lists them."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import scipy.sparse as sp

from tetcontact.errors import InputError
from tetcontact.solve.hints import SolverHints

__all__ = ["LinearSolver", "SingularSystemError"]


class SingularSystemError(InputError):
    """The reduced stiffness is singular (a factorization or CG broke down)."""


class LinearSolver(Protocol):
    """What every backend offers."""

    name: str
    iterations: int

    def factor(self, A: sp.spmatrix, hints: SolverHints | None = None) -> None:
        """Prepare to solve with the SPD matrix ``A`` (N, N); ``hints`` about its rows
        (near-null space ``(N, k)``, coarsening ``(N, Nc)``, rtol), used or ignored."""

    def solve(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """Solution ``x (N,)`` of ``A x = b``; ``x0`` is a warm start (iterative only)."""
