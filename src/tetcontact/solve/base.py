"""Linear solver backends behind one small interface, with an explicit registry.

Every backend solves ``A x = b`` for a symmetric positive definite sparse ``A``:
``factor(A, hints=None)`` prepares (factorizes or builds the AMG hierarchy), ``solve(b,
x0)`` returns ``x``; ``iterations`` holds the iteration count of the last solve (0 for
direct ones). ``hints`` (``solve.hints.SolverHints`` about the rows of ``A``) is what a
backend may use beyond the matrix: AMG takes the near-null space, the coarsening and
rtol; the direct backends ignore it.
Nothing registers itself at import: ``_REGISTRY`` below is the whole list.
"""

from __future__ import annotations

import contextlib
import importlib.util
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tetcontact.errors import InputError, MissingDependencyError, RunFailure
from tetcontact.solve.hints import Coarsening, SolverHints, resolve
from tetcontact.solve.interface import LinearSolver, SingularSystemError

__all__ = [
    "single_threaded_blas",
    "LinearSolver",
    "AMGSolver",
    "SuperLUSolver",
    "PardisoSolver",
    "CholmodSolver",
    "SingularSystemError",
    "available_backends",
    "registered_backends",
    "make_solver",
    "choose_backend",
    "rigid_body_modes",
    "AUTO_DIRECT_MAX_DOFS",
]


def single_threaded_blas():
    """Context manager limiting BLAS to one thread (threadpoolctl; a no-op without it).

    The solvers' BLAS work is level-1 vector operations on 10^4-10^6 entries (CG's dot
    products and updates), too small to gain from threads; OpenBLAS's worker threads
    spin-wait between calls and take the other core from everything else. W1 with one
    core busy elsewhere: 82 s with two BLAS threads, 48 s with one
    (docs/performance.md)."""
    global _BLAS_CONTROLLER
    if _BLAS_CONTROLLER is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - threadpoolctl is a dependency
            return contextlib.nullcontext()
        # found once (at the first solve, NumPy's and SciPy's BLAS are loaded): a
        # threadpool_limits call looks for the loaded libraries anew each time
        _BLAS_CONTROLLER = ThreadpoolController()
    return _BLAS_CONTROLLER.limit(limits=1, user_api="blas")


_BLAS_CONTROLLER = None


# Stored entries of the fine-level matrix from which "auto" runs the V-cycle in single
# precision: the same CG iterations and a cheaper cycle from about 4 x 10^5 entries on;
# below, the single-precision copies' set-up is not repaid (docs/performance.md, "Mixed
# precision from 3 x 10^5 entries").
MIXED_PRECISION_MIN_NNZ = 300_000


def rigid_body_modes(points: np.ndarray, nodes: np.ndarray | None = None) -> np.ndarray:
    """The six rigid-body displacement fields ``shape=(3n, 6)`` (3 translations, 3 rotations).

    Coordinates are centred and scaled to unit size first, so the columns are comparable.
    ``nodes`` ``(k,)`` int: only the rows of these nodes ``shape=(3k, 6)``, the same bits
    as those rows of the whole (centred and scaled by all the points).
    """
    x = np.asarray(points, dtype=np.float64)
    centre = x.mean(axis=0)
    if nodes is None:
        x = x - centre
        scale = np.abs(x).max()
    else:
        # |x - centre| is largest at a coordinate's extremes (the subtraction rounds
        # monotonically): the whole's scale without a centred copy of every point
        scale = max(np.abs(x.min(axis=0) - centre).max(),
                    np.abs(x.max(axis=0) - centre).max())
        x = x[np.asarray(nodes, dtype=np.int64)] - centre
    if scale > 0:
        x = x / scale
    n = len(x)
    R = np.zeros((n, 3, 6))
    R[:, 0, 0] = R[:, 1, 1] = R[:, 2, 2] = 1.0
    R[:, 1, 3], R[:, 2, 3] = -x[:, 2], x[:, 1]  # about x
    R[:, 0, 4], R[:, 2, 4] = x[:, 2], -x[:, 0]  # about y
    R[:, 0, 5], R[:, 1, 5] = -x[:, 1], x[:, 0]  # about z
    return R.reshape(3 * n, 6)


class AMGSolver:
    """pyamg smoothed aggregation as a preconditioner of CG.

    Settings (benchmarks/run.py, docs/performance.md): the matrix is passed as BSR with
    3x3 node blocks by the caller when whole nodes are free (aggregation on nodes, not on
    single DOFs); Jacobi prolongation smoothing by default (``smooth="energy"`` needs ~20 %
    fewer CG iterations at nu = 0.49 but its setup costs three times as much: 1.0 s vs
    0.35 s CPU on the two-balls source, a net loss when the hierarchy is rebuilt every
    step); no candidate improvement (it cost setup time and bought no iterations);
    symmetric Gauss-Seidel smoothing (``smoother="forward-backward"``: one forward sweep
    before, one backward after; cheaper cycles, more iterations, a wash); coarse grid of
    at most ``max_coarse`` unknowns solved by ``splu``.

    ``factor(A, hints)``: the hierarchy is built with ``hints.near_null_space`` (an array
    or a callable, evaluated only when a hierarchy is built) and, for a BSR ``A`` and a
    ``hints.coarsening`` of as many rows, that fixed first coarsening then aggregation
    (``solve.hierarchy.with_p_coarsening``); ``hints.rtol`` replaces ``rtol`` for the
    solves until the next ``factor``. ``coarsening`` and ``built_near_null_space`` record
    what the last hierarchy was built with (read only).

    Args:
        near_null_space: ``shape=(N, k)``, normally the rigid-body modes of the DOFs
            (``rigid_body_modes``); ``None`` uses pyamg's constant vector (poor for
            elasticity). The default of ``factor(A, hints)`` when ``hints`` has none.
        rtol: Relative residual ``||b - A x|| / ||b||`` at which CG stops (relative to
            the right-hand side, not to the initial residual of a warm start).
        maxiter: CG iteration limit; beyond it ``RunFailure``.
        reuse_hierarchy: If set, ``factor(A)`` on a matrix of the same size keeps the old
            hierarchy as preconditioner (CG always runs on the new ``A``, so the answer is
            that of the new system; only the iteration count may grow). The hierarchy is
            rebuilt when a solve needed more than ``rebuild_factor`` times the CG
            iterations per decade of residual reduction (from the warm start's residual
            to the end) of the first solve after the last build, or after ``reset()``.
        max_coarse: Coarsest-grid size; the coarse grid is solved by ``splu`` (pyamg's
            default ``pinv`` builds a dense pseudo-inverse lazily: seconds at 10^4 DOFs).
        precision: ``"mixed"``: the V-cycle in single precision (CG, residuals and the
            answer in double; with the compiled sweeps only): the same iterations, half
            the cycle's memory traffic. ``"double"``: all in double. ``"auto"``: mixed
            from ``MIXED_PRECISION_MIN_NNZ`` stored entries on.
        ordering: Order of the block Gauss-Seidel sweeps (``solve/smoothers.py``):
            ``"natural"`` (rows in order, sequential), ``"multicolour"`` (greedy colouring
            of the block rows, the rows of one colour in parallel), ``"auto"``
            (multicolour on levels of at least ``MULTICOLOUR_MIN_ROWS`` block rows).
            Neither depends on the thread count. Measured on the W1 system
            (docs/performance.md, "Threads"): the same 46 CG iterations; multicolour
            ~13 % slower at 1 thread (the rows of a colour are scattered in memory), as
            fast or faster at 2, and the only part of the cycle that scales beyond.
    """

    name = "amg"

    def __init__(
        self,
        near_null_space: np.ndarray | None = None,
        rtol: float = 1e-10,
        maxiter: int = 2000,
        reuse_hierarchy: bool = False,
        rebuild_factor: float = 2.0,
        max_coarse: int = 300,
        smooth: str = "jacobi",
        smoother: str = "symmetric",
        precision: str = "auto",
        ordering: str = "auto",
    ) -> None:
        if precision not in ("auto", "mixed", "double"):
            raise InputError(
                f"AMG precision must be 'auto', 'mixed' or 'double', not {precision!r}")
        if ordering not in ("natural", "multicolour", "auto"):
            raise InputError(f"AMG smoother ordering must be 'natural', 'multicolour' or "
                             f"'auto', not {ordering!r}")
        self.ordering = ordering
        self.precision = precision
        self.smooth = smooth
        self.smoother = smoother
        self.B = near_null_space
        self.rtol = float(rtol)
        self.maxiter = int(maxiter)
        self.reuse_hierarchy = reuse_hierarchy
        self.rebuild_factor = float(rebuild_factor)
        self.max_coarse = int(max_coarse)
        self.ml = None
        self._M: _VCycle | None = None
        # what the last hierarchy was built with: the fixed first coarsening (tet10 ->
        # corner nodes; None for plain smoothed aggregation) and the near-null space
        self.coarsening: Coarsening | None = None
        self.built_near_null_space: np.ndarray | None = None
        self._rtol = self.rtol  # of the solves since the last factor (hints.rtol)
        self.A: sp.csr_matrix | None = None
        self._A_par = None
        self.iterations = 0
        self.residual = np.nan
        self.builds = 0
        self._fresh_iterations: int | None = None
        self._stale = False

    def reset(self) -> None:
        """Forget the hierarchy: the next ``factor`` builds a new one."""
        self.ml = None
        self._M = None
        self.A = None
        self._A_par = None

    def factor(self, A: sp.spmatrix, hints: SolverHints | None = None) -> None:
        with single_threaded_blas():
            self._factor(A, hints or SolverHints())

    def _factor(self, A: sp.spmatrix, hints: SolverHints) -> None:
        import pyamg

        self._rtol = self.rtol if hints.rtol is None else float(hints.rtol)
        if not (sp.issparse(A) and A.format in ("csr", "bsr")):
            A = sp.csr_matrix(A)
        keep = (
            self.reuse_hierarchy
            and self.ml is not None
            and not self._stale
            and self.A is not None
            and self.A.shape == A.shape
        )
        self.A = A
        self._A_par = None  # its multithreaded products, made at the first solve
        if keep:
            return
        B = resolve(hints.near_null_space)
        if B is None:
            B = self.B
        coarsening = resolve(hints.coarsening)
        parts = resolve(hints.parts)  # (pyamg's own solver below does not take them)
        if B is not None and B.shape[0] != A.shape[0]:
            raise InputError(f"AMG near-null space has {B.shape[0]} rows, matrix has {A.shape[0]}")
        kw = {}
        if self.smoother == "forward-backward":
            # a forward Gauss-Seidel sweep before and a backward one after: the V-cycle
            # stays symmetric (a valid CG preconditioner) at half the cost of symmetric
            # sweeps on both sides
            kw = {"presmoother": ("gauss_seidel", {"sweep": "forward"}),
                  "postsmoother": ("gauss_seidel", {"sweep": "backward"})}
        used = None  # the fixed first coarsening of this hierarchy
        # (with the compiled sweeps, pyamg's smoothers are set up only for a level the
        # compiled one cannot take: _VCycle)
        from tetcontact.solve.smoothers import HAVE_NUMBA as COMPILED_SWEEPS

        if self.smooth == "jacobi" and coarsening is not None and \
                A.format == "bsr" and coarsening.interpolation.shape[0] == A.shape[0]:
            # quadratic elements: p-multigrid to the corner nodes, then aggregation
            from tetcontact.solve.hierarchy import with_p_coarsening

            P, Bc = coarsening.interpolation, coarsening.near_null_space
            used = coarsening
            self.ml = with_p_coarsening(A, P, Bc, self.max_coarse, parts=parts,
                                        presmoother=kw.get("presmoother"),
                                        postsmoother=kw.get("postsmoother"),
                                        smoothers=not COMPILED_SWEEPS)
        elif self.smooth == "jacobi":
            # pyamg's components with a deterministic spectral-radius estimate
            # (tetcontact.solve.hierarchy): the same method, a cheaper setup
            from tetcontact.solve.hierarchy import smoothed_aggregation

            if B is None:
                bs = A.blocksize[0] if A.format == "bsr" else 1
                B = np.kron(np.ones((A.shape[0] // bs, 1)), np.eye(bs))
            self.ml = smoothed_aggregation(A, B, self.max_coarse, parts=parts,
                                           presmoother=kw.get("presmoother"),
                                           postsmoother=kw.get("postsmoother"),
                                           smoothers=not COMPILED_SWEEPS)
        else:
            # pyamg estimates spectral radii from vectors of the legacy global generator:
            # seed it for the build (and restore the caller's state) so that the same
            # matrix always gives the same hierarchy, bit for bit
            from tetcontact.solve.hierarchy import COARSE_SOLVER

            saved = np.random.get_state()  # noqa: NPY002
            np.random.seed(0)  # noqa: NPY002
            try:
                self.ml = pyamg.smoothed_aggregation_solver(
                    A,
                    B=B,
                    strength=("symmetric", {"theta": 0.0}),
                    smooth=self.smooth,
                    improve_candidates=None,
                    max_coarse=self.max_coarse,
                    coarse_solver=COARSE_SOLVER,
                    **kw,
                )
            finally:
                np.random.set_state(saved)  # noqa: NPY002
        self._M = None
        self.coarsening = used
        self.built_near_null_space = B
        self.builds += 1
        self._fresh_iterations = None
        self._stale = False

    def solve(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        with single_threaded_blas():
            return self._solve(b, x0)

    def _solve(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        if self.A is None or self.ml is None:
            raise RuntimeError("AMGSolver.solve called before factor")
        A = self.A
        b = np.asarray(b, dtype=np.float64)
        bnorm = np.linalg.norm(b)
        if bnorm == 0.0:
            self.iterations, self.residual = 0, 0.0
            return np.zeros_like(b)
        count = [0]
        start_res = None  # ||b - A x0||: the warm start's residual

        def callback(_xk: np.ndarray) -> None:
            count[0] += 1

        if self._M is None:
            mixed = self.precision == "mixed" or (
                self.precision == "auto" and self.A.nnz >= MIXED_PRECISION_MIN_NNZ)
            self._M = _VCycle(self.ml, self.smoother, np.float32 if mixed else np.float64,
                              self.ordering)
        M = self._M
        from tetcontact.solve.parallel import HAVE_NUMBA, ParallelMatrix, dot, pcg

        if HAVE_NUMBA:
            # multithreaded CG (solve/parallel.py): the same bits for any thread count
            if self._A_par is None:
                self._A_par = ParallelMatrix(A)
            if x0 is not None:
                r0 = self._A_par.residual(b, np.ascontiguousarray(x0, dtype=np.float64))
                start_res = float(np.sqrt(dot(r0, r0)))
            x, info, count[0] = pcg(self._A_par, b, x0, M.apply, self._rtol, self.maxiter)
            r = self._A_par.residual(b, x)
            res = np.sqrt(dot(r, r)) / bnorm
        else:  # pragma: no cover - without Numba
            from tetcontact.solve.parallel import warm_start_helps

            if x0 is not None and not warm_start_helps(b, b - A @ x0):
                x0 = None
            x, info = spla.cg(A, b, x0=x0, rtol=self._rtol, atol=0.0, maxiter=self.maxiter,
                              M=M, callback=callback)
            res = np.linalg.norm(b - A @ x) / bnorm
        self.iterations = count[0]
        self.residual = float(res)
        if info < 0 or not np.all(np.isfinite(x)):
            raise SingularSystemError(
                "the system is singular: rigid-body motion possible (CG broke down after "
                f"{self.iterations} iterations)"
            )
        if info != 0 and self.residual > 10 * self._rtol:
            raise RunFailure(
                f"AMG-preconditioned CG did not converge: {self.iterations} iterations, "
                f"relative residual {self.residual:.3e} > rtol {self._rtol:.1e}"
            )
        # a kept hierarchy is stale when it needs rebuild_factor times the CG iterations
        # per decade of residual reduction of the first solve after its build (per
        # decade: a tighter tolerance, or a warm start further off, needs more
        # iterations of the same hierarchy)
        start = 1.0 if start_res is None else min(1.0, start_res / bnorm)
        per_decade = max(self.iterations, 1) / max(np.log10(start / max(res, 1e-300)), 0.5)
        if self._fresh_iterations is None:
            self._fresh_iterations = per_decade
        elif per_decade > self.rebuild_factor * self._fresh_iterations:
            self._stale = True  # the next factor() builds a new hierarchy
        return x


class _VCycle(spla.LinearOperator):
    """One V-cycle of a pyamg hierarchy from a zero guess, as a CG preconditioner.

    ``ml.aspreconditioner`` goes through ``MultilevelSolver.solve``, which also computes
    residual norms before and after the cycle: two extra fine-grid matvecs per CG
    iteration (about a third of the preconditioner's cost, docs/performance.md).
    The block Gauss-Seidel sweeps run in the compiled kernel of
    :mod:`tetcontact.solve.smoothers` where Numba is installed (same arithmetic as
    pyamg's, ~3x faster), else through pyamg.

    ``dtype=np.float32`` (mixed precision, only with the compiled sweeps): the cycle runs
    on single-precision copies of the level matrices and transfers, the coarsest solve in
    double; CG itself stays in double, so the answer is that of the double system (the
    preconditioner only needs to be a good approximation of its inverse). Half the memory
    traffic of the cycle.
    """

    def __init__(self, ml, smoother: str = "symmetric", dtype: type = np.float64,
                 ordering: str = "natural") -> None:
        from tetcontact.solve.hierarchy import install_smoothers
        from tetcontact.solve.parallel import ParallelMatrix
        from tetcontact.solve.smoothers import BlockGaussSeidel

        self.coarse = ml.coarse_solver
        self.coarse_A = ml.levels[-1].A
        pre, post = (("forward", "backward") if smoother == "forward-backward"
                     else ("symmetric", "symmetric"))
        compiled = []
        for L in ml.levels[:-1]:
            a = BlockGaussSeidel(L.A, pre, dtype, ordering)
            b = a if post == pre else BlockGaussSeidel(L.A, post, dtype, ordering)
            compiled.append((a, b))
        self.dtype_cycle = dtype if all(a.usable and b.usable for a, b in compiled) \
            else np.float64
        self.ops = []  # per level: (A, R, P, presmooth(x, b), postsmooth(x, b))
        for L, (a, b) in zip(ml.levels[:-1], compiled, strict=True):
            if self.dtype_cycle == np.float64 and not (a.usable and b.usable):
                install_smoothers(ml)  # (pyamg's, set up only when a level needs them)
                a, b = ((lambda x, r, L=L: L.presmoother(L.A, x, r)),
                        (lambda x, r, L=L: L.postsmoother(L.A, x, r)))
            # row-parallel products (solve/parallel.py), in the cycle's precision
            A, R, P = (ParallelMatrix(M, self.dtype_cycle) for M in (L.A, L.R, L.P))
            self.ops.append((A, R, P, a, b))
        n = ml.levels[0].A.shape[0]
        super().__init__(dtype=np.float64, shape=(n, n))

    def _cycle(self, lvl: int, b: np.ndarray) -> np.ndarray:
        if lvl == len(self.ops):
            x = self.coarse(self.coarse_A, np.asarray(b, dtype=np.float64))
            return np.asarray(x, dtype=self.dtype_cycle).reshape(b.shape)
        A, R, P, pre, post = self.ops[lvl]
        b = np.ascontiguousarray(b, dtype=self.dtype_cycle)
        x = np.zeros_like(b)
        pre(x, b)
        e = self._cycle(lvl + 1, R.matvec(A.residual(b, x)))
        P.add_matvec(x, np.ascontiguousarray(e, dtype=self.dtype_cycle))
        post(x, b)
        return x

    def apply(self, b: np.ndarray) -> np.ndarray:
        """One V-cycle on ``b (n,)`` float64 from a zero guess: a new float64 array."""
        x = self._cycle(0, np.asarray(b).ravel())
        return np.asarray(x, dtype=np.float64)

    def _matvec(self, b: np.ndarray) -> np.ndarray:
        return self.apply(b)


class SuperLUSolver:
    """SciPy SuperLU (``splu``) with the symmetric MMD(A^T + A) ordering.

    For small systems: at ~4 x 10^4 DOFs a solve takes tens of seconds (REFERENCE.md:
    47 s with the default ordering); ``auto`` never picks it above
    ``AUTO_DIRECT_MAX_DOFS``. Asked for by name it runs on any size.
    """

    name = "superlu"

    def __init__(self, permc_spec: str = "MMD_AT_PLUS_A") -> None:
        self.permc_spec = permc_spec
        self.lu = None
        self.iterations = 0

    def factor(self, A: sp.spmatrix, hints: SolverHints | None = None) -> None:
        try:
            self.lu = spla.splu(sp.csc_matrix(A), permc_spec=self.permc_spec)
        except RuntimeError as exc:
            raise SingularSystemError(
                f"the system is singular: rigid-body motion possible (SuperLU: {exc})"
            ) from exc

    def solve(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        return self.lu.solve(np.asarray(b, dtype=np.float64))


class PardisoSolver:
    """Intel MKL PARDISO through pypardiso (optional extra ``direct``), real SPD mode."""

    name = "pardiso"

    def __init__(self) -> None:
        try:
            import pypardiso
        except ImportError as exc:
            raise MissingDependencyError(
                "solver 'pardiso' needs pypardiso: pip install 'tetcontact[direct]'"
            ) from exc
        self._ps = pypardiso.PyPardisoSolver(mtype=2)  # real symmetric positive definite
        self._ps.set_iparm(1, 1)  # take the iparm values below
        self._ps.set_iparm(2, 2)  # nested dissection ordering (METIS)
        self.A = None
        self.iterations = 0

    def factor(self, A: sp.spmatrix, hints: SolverHints | None = None) -> None:
        # mtype 2 reads the upper triangle only.
        self.A = sp.triu(sp.csr_matrix(A), format="csr")
        self.A.sort_indices()
        self._ps.free_memory(everything=True)
        try:
            self._ps.factorize(self.A)
        except Exception as exc:  # pypardiso raises PyPardisoError for a singular matrix
            raise SingularSystemError(
                f"the system is singular: rigid-body motion possible (PARDISO: {exc})"
            ) from exc

    def solve(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        return np.asarray(self._ps.solve(self.A, np.asarray(b, dtype=np.float64))).ravel()


class CholmodSolver:
    """SuiteSparse CHOLMOD through scikit-sparse (optional extra ``cholmod``).

    The symbolic analysis is kept and reused while the sparsity pattern is unchanged.
    """

    name = "cholmod"

    def __init__(self) -> None:
        try:
            from sksparse import cholmod
        except ImportError as exc:
            raise MissingDependencyError(
                "solver 'cholmod' needs scikit-sparse < 0.5 (apt libsuitesparse-dev): "
                "pip install 'tetcontact[cholmod]'"
            ) from exc
        self._cholmod = cholmod
        self.factorization = None
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None  # (indptr, indices)
        self.iterations = 0

    def _same_pattern(self, A: sp.csc_matrix) -> bool:
        """The analysed pattern is exactly ``A``'s: CHOLMOD's numeric refactorization
        keeps the fill of the analysed matrix, so a different pattern of the same size
        and entry count must not reuse it."""
        if self.factorization is None or self._pattern is None:
            return False
        indptr, indices = self._pattern
        return (np.array_equal(indptr, A.indptr) and np.array_equal(indices, A.indices))

    def factor(self, A: sp.spmatrix, hints: SolverHints | None = None) -> None:
        A = sp.csc_matrix(A)
        A.sort_indices()
        try:
            if self._same_pattern(A):
                self.factorization.cholesky_inplace(A)
            else:
                self.factorization = self._cholmod.cholesky(A)
                self._pattern = (A.indptr.copy(), A.indices.copy())
        except self._cholmod.CholmodError as exc:
            raise SingularSystemError(
                f"the system is singular: rigid-body motion possible (CHOLMOD: {exc})"
            ) from exc

    def solve(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        return self.factorization(np.asarray(b, dtype=np.float64))


def _has(module: str) -> Callable[[], bool]:
    return lambda: importlib.util.find_spec(module) is not None


def _petsc_solver(**opts: object) -> LinearSolver:
    """``solve.petsc.PetscSolver`` (imported on use: petsc4py is an optional extra)."""
    from tetcontact.solve.petsc import PetscSolver

    return PetscSolver(**opts)


# name -> (factory, is-available test). The explicit list of backends.
_REGISTRY: dict[str, tuple[Callable[..., LinearSolver], Callable[[], bool]]] = {
    "amg": (AMGSolver, _has("pyamg")),
    "cholmod": (CholmodSolver, _has("sksparse")),
    "pardiso": (PardisoSolver, _has("pypardiso")),
    "petsc": (_petsc_solver, _has("petsc4py")),  # CG + GAMG over MPI, never "auto"
    "superlu": (SuperLUSolver, lambda: True),
}

AUTO_DIRECT_MAX_DOFS = 30_000
"""Above this many DOFs ``auto`` never picks SuperLU (its fill grows too fast)."""

# Order of preference of "auto", from benchmarks/bench_fem.py on the 2-core development
# machine (ball r = 0.05 m, 66 517 tet4, 37 278 DOFs, 32 043 free, nu = 0.49, right half
# of the surface prescribed): amg first solve 2.4 s (setup 0.5 s + 35 CG iterations to
# rtol 1e-10), next step on a re-assembled K with the hierarchy kept 1.3 s; pardiso
# 1.75 s and 1.8-3.7 s per step (refactorizes every step, ~1.2 GB of MKL). AMG is a hard
# dependency, lighter in memory and the fastest in a step loop, so it goes first;
# CHOLMOD was not measured here (REFERENCE.md: 1.8 s, 0.9 s refactorization).
_AUTO_ORDER = ("amg", "pardiso", "cholmod")


def registered_backends() -> tuple[str, ...]:
    """Names of every registered backend, installed or not (the scenario's choices)."""
    return tuple(_REGISTRY)


def available_backends() -> list[str]:
    """Names of the backends whose Python packages are importable."""
    return [name for name, (_, ok) in _REGISTRY.items() if ok()]


def choose_backend(n_dofs: int) -> str:
    """The backend ``auto`` uses for a system of ``n_dofs`` unknowns."""
    avail = available_backends()
    if n_dofs <= 3000:
        return "superlu"  # below ~10^3 nodes a direct solve is milliseconds
    for name in _AUTO_ORDER:
        if name in avail:
            return name
    return "superlu"


def make_solver(name: str, **opts: object) -> LinearSolver:
    """A backend by name (``"auto"`` is resolved by the caller via ``choose_backend``).

    Raises ``InputError`` for an unknown name, ``MissingDependencyError`` when the
    backend's package is not installed.
    """
    if name not in _REGISTRY:
        raise InputError(f"unknown solver {name!r}; choose one of {sorted(_REGISTRY)} or 'auto'")
    factory, ok = _REGISTRY[name]
    if not ok():
        factory()  # raises the MissingDependencyError naming the package
    return factory(**opts)
