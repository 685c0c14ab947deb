"""solve stage of the tetcontact pipeline: linear solver backends, Dirichlet solves."""

from tetcontact.solve.base import available_backends, choose_backend, make_solver
from tetcontact.solve.dirichlet import DirichletSolver, SolveResult, solve_dirichlet
from tetcontact.solve.hints import Coarsening, SolverHints
from tetcontact.solve.rigid import rigid_mode_rank

__all__ = [
    "available_backends",
    "choose_backend",
    "make_solver",
    "DirichletSolver",
    "SolveResult",
    "solve_dirichlet",
    "SolverHints",
    "Coarsening",
    "rigid_mode_rank",
]
