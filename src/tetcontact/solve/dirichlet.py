"""K u = B with prescribed displacements (paper eq. 10), reusable across steps.

The constrained DOFs are eliminated by extracting the free block: the backend solves
``K_ff u_f = -K_fc u_c`` (fully constrained nodes leave the system: identity rows for
them only add work and distort AMG aggregation; docs/performance.md). A partly
constrained node keeps its constrained DOFs as decoupled diagonal rows, so the system
keeps its 3x3 node blocks (BSR): AMG aggregates nodes and the compiled smoother applies.
An AMG hierarchy is reused only while the constrained set is unchanged (and until
``reset``), so a result depends only on the matrices of the current step when the
caller resets at each step (what the steppers do, for bitwise-reproducible resumes).

What the backend needs beyond the matrix comes from ``solve.hints.SolverHints``: by
default the rigid-body modes of ``points`` and, with tet10 ``cells``, the corner-node
coarsening; a caller whose DOFs are in nodal frames passes ``nodal_frames`` and the
solver rotates both (and its rigid-body check) with the system.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from tetcontact.elements import element_for_cells
from tetcontact.errors import InputError
from tetcontact.solve.base import (
    LinearSolver,
    SingularSystemError,
    choose_backend,
    make_solver,
    rigid_body_modes,
)
from tetcontact.solve.hints import Coarsening, SolverHints, frames_matrix, resolve
from tetcontact.solve.reduction import (
    HAVE_NUMBA,
    diagonal_of,
    diagonal_slots,
    gather_entries,
    kept_rhs,
    reduced_layout,
)
from tetcontact.solve.rigid import RIGID_MODES, RigidMotionFree, rigid_mode_rank
from tetcontact.solve.rotation import PatternKey, node_blocks

__all__ = ["SolveResult", "DirichletSolver", "solve_dirichlet", "check_rigid_body_constraints",
           "padded_dofs", "restrict_coarsening", "gmres_on", "GMRES_RESTART",
           "GMRES_MAX_RESTARTS"]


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


def check_rigid_body_constraints(points: np.ndarray, fixed_dofs: np.ndarray,
                                 frames: sp.spmatrix | np.ndarray | None = None) -> None:
    """Raise ``RigidMotionFree`` (an ``InputError``) unless the constrained DOFs remove
    all six rigid-body modes (``solve.rigid.rigid_mode_rank``; ``frames``: the DOFs are
    in nodal frames, as ``SolverHints.nodal_frames``)."""
    fixed = np.asarray(fixed_dofs, dtype=np.int64).ravel()
    rank = rigid_mode_rank(points, fixed, frames)
    if rank < RIGID_MODES:
        raise RigidMotionFree(rank, fixed.size)


class DirichletSolver:
    """Solver state kept between the steps and contact iterations of a run.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)`` (for the rigid-body check and the
            AMG near-null space; update with ``set_points`` as the body moves). Optional.
        solver: Backend name or ``"auto"`` (``choose_backend``).
        reuse_hierarchy: AMG only: keep the hierarchy across ``solve`` calls (CG runs on
            each new matrix; rebuilt automatically when iterations double).
        warm_start: Use the previous solution as CG start when no ``x0`` is given.
        cells: Element connectivity ``(m, 10)`` of a tet10 mesh (optional): AMG then
            coarsens first to the linear field of the corner nodes (p-multigrid,
            ``solve.hierarchy.with_p_coarsening``).
        hints: ``SolverHints`` for every solve that is given none.
        share: A distributed run's element share (``solve.distributed.ElementShare``):
            the K given to ``solve`` is then this rank's part (the sum over its own
            elements); the diagonal, the right-hand side and the reactions are summed
            over the ranks and the reduced system goes to the backend's ``factor_sum``
            (the petsc backend) in parts: no rank forms the whole system. None: K is
            the whole stiffness.
        **opts: Backend options (e.g. ``rtol``, ``maxiter`` for AMG).
    """

    def __init__(
        self,
        points: np.ndarray | None = None,
        solver: str = "auto",
        reuse_hierarchy: bool = True,
        warm_start: bool = True,
        cells: np.ndarray | None = None,
        hints: SolverHints | None = None,
        share=None,
        **opts: object,
    ) -> None:
        self.share = share
        self.points = None if points is None else np.asarray(points, dtype=np.float64)
        self.requested = solver
        self.reuse_hierarchy = reuse_hierarchy
        self.warm_start = warm_start
        self.opts = opts
        self.hints = hints
        self._modes: tuple[np.ndarray, np.ndarray] | None = None  # (points, their modes)
        self.backend: LinearSolver | None = None
        self._last_u: np.ndarray | None = None
        self._free: np.ndarray | None = None
        # (free, K's pattern (PatternKey: a digest in a distributed run), _ReducedPattern,
        # K's node blocks, its diagonal's positions) of the last solve (in a distributed
        # run without the two index maps: rebuilt for each solve)
        self._pattern = None
        self._p1 = None
        element = None if cells is None else element_for_cells(cells)
        if element is not None and element.n_nodes > element.n_corners:
            # nodes beyond the corners: AMG coarsens first to the corners' linear field
            from tetcontact.solve.hierarchy import p1_dof_interpolation

            n = int(np.asarray(cells).max()) + 1 if self.points is None else len(self.points)
            self._p1 = p1_dof_interpolation(cells, n)

    def set_points(self, points: np.ndarray) -> None:
        """New coordinates [m] ``(n, 3)`` (after a step); the hierarchy may still be reused."""
        self.points = np.asarray(points, dtype=np.float64)
        self._modes = None  # the same array may hold new coordinates

    def reset(self, backend: bool = False) -> None:
        """Drop the AMG hierarchy (and the warm start): the next solve starts afresh.

        The steppers call this at the start of every step, so that what a step computes
        depends only on the state saved at step boundaries (bitwise-identical resumes).
        ``backend=True`` drops the backend itself: the next solve makes a new one (direct
        backends forget their symbolic analysis too).
        """
        if self.backend is not None and hasattr(self.backend, "reset"):
            self.backend.reset()
        if backend:
            self.backend = None
        self._free = None
        self._pattern = None
        self._last_u = None

    def _backend(self, n_dofs: int, same_free: bool) -> LinearSolver:
        name = choose_backend(n_dofs) if self.requested == "auto" else self.requested
        if self.backend is not None and self.backend.name == name:
            if not same_free and hasattr(self.backend, "reset"):
                self.backend.reset()  # an AMG hierarchy only serves one constrained set
            return self.backend
        opts = dict(self.opts)
        if name == "amg":
            opts.update(reuse_hierarchy=self.reuse_hierarchy)
        self.backend = make_solver(name, **opts)
        return self.backend

    def _backend_hints(self, free: np.ndarray, hints: SolverHints | None,
                       frames: sp.csr_matrix | None) -> SolverHints:
        """The hints on the reduced system (``padded_dofs`` rows), computed only when a
        backend asks (an AMG build): the near-null space and the coarsening, each the
        caller's or the default of ``points`` / ``cells``, rotated by ``frames``."""
        hints = hints or SolverHints()

        def near_null_space() -> np.ndarray | None:
            B = resolve(hints.near_null_space)
            if B is None and self.points is not None:
                B = self._rigid_modes()
            if B is None:
                return None
            if frames is not None:
                B = np.asarray(frames.T @ B)
            return _modes_on_kept(B, free)

        def coarsening() -> Coarsening | None:
            c = resolve(hints.coarsening)
            if c is None:
                c = self._p1_coarsening()
            if c is None:
                return None
            P, cdofs, Bc = c.interpolation, c.coarse_dofs, c.near_null_space
            if frames is not None:  # P' = R^T P R_c, B_c' = R_c^T B_c
                Rc = frames[cdofs][:, cdofs]
                P, Bc = frames.T @ P @ Rc, np.asarray(Rc.T @ Bc)
            cut = restrict_coarsening(P, cdofs, free, Bc)
            return None if cut is None else Coarsening(*cut)

        def near_null_rows(rows: np.ndarray) -> np.ndarray | None:
            # a backend's rows only (a rank's), when the modes are the points' own: the
            # whole (3n, 6) modes are never built (docs/scaling.md)
            if hints.near_null_space is not None or self.points is None:
                B = near_null_space()
                return None if B is None else B[rows]
            kept, free_k = padded_dofs(free)
            dofs = np.flatnonzero(kept)[rows]
            return _mode_rows(self.points, dofs, frames) * free_k[rows][:, None]

        def parts() -> np.ndarray | None:
            p = resolve(hints.parts)
            return None if p is None else np.asarray(p)[padded_dofs(free)[0]]

        return SolverHints(near_null_space=near_null_space, coarsening=coarsening,
                           rtol=hints.rtol, near_null_rows=near_null_rows, parts=parts)

    def _p1_coarsening(self) -> Coarsening | None:
        """The corner-node interpolation of tet10 ``cells`` with the corner nodes' modes,
        or None."""
        if self._p1 is None or self.points is None:
            return None
        Pd, cdofs = self._p1
        return Coarsening(Pd, self._rigid_modes()[cdofs], cdofs)

    def _rigid_modes(self) -> np.ndarray:
        """``rigid_body_modes(self.points)`` ``(3n, 6)``, kept while the points are."""
        if self._modes is None or self._modes[0] is not self.points:
            self._modes = (self.points, rigid_body_modes(self.points))
        return self._modes[1]

    def solve(
        self,
        K: sp.spmatrix,
        fixed_dofs: np.ndarray,
        fixed_values: np.ndarray,
        x0: np.ndarray | None = None,
        hints: SolverHints | None = None,
        forces: np.ndarray | None = None,
        unsymmetric: sp.spmatrix | None = None,
        extra: sp.spmatrix | None = None,
    ) -> SolveResult:
        """Solve K u = B with ``u[fixed_dofs] = fixed_values``.

        B is zero on the free DOFs, or ``forces`` there when given (nodal loads, the
        friction forces of slip nodes, or -R of a Newton step K_T du = -R); the
        reactions are then ``(K u - forces)[fixed_dofs]``.

        Args:
            K: Stiffness [N/m] ``(3n, 3n)`` CSR, symmetric.
            fixed_dofs: Constrained DOFs ``3 * node + component`` ``shape=(k,)``, unique.
            fixed_values: Prescribed displacements [m] ``shape=(k,)``.
            x0: Warm start [m] ``shape=(3n,)`` (iterative backends).
            hints: ``SolverHints`` of this solve (default: the constructor's). With
                ``nodal_frames`` R, K, the DOFs, values, x0 and the result are in the
                rotated DOFs ``u = R u'`` (K is ``R^T K_xyz R``).
            forces: Nodal forces f [N] ``shape=(3n,)`` (in the rotated DOFs with
                ``nodal_frames``): solves K u = f on the free DOFs; the reactions are
                ``(K u - f)[fixed_dofs]``. None: f = 0 (the same arithmetic as before).
            unsymmetric: A part W [N/m] ``(3n, 3n)`` (same DOFs as K) that makes the
                system (K + W) u = f unsymmetric (a follower load's stiffness): the
                backend factors the symmetric K, which preconditions GMRES on K + W
                (:func:`gmres_on`; to ``hints.rtol``, else 1e-10); the reactions are
                ``((K + W) u - f)[fixed_dofs]``. Serial runs only. None: K u = f.
            extra: A symmetric stiffness E [N/m] ``(3n, 3n)`` whose entries lie in the
                nodes' diagonal 3x3 blocks (friction's slip block): the system is K + E.
                Added to the reduced system's entries: the same bits as passing K + E,
                without forming that sum (a distributed run, whose K is a rank's part,
                forms it: give E on one rank).

        Raises:
            InputError: singular system ("rigid-body motion possible ...": a
                ``RigidMotionFree`` when the constraints leave a rigid-body mode), bad
                shapes.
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
        hints = self.hints if hints is None else hints
        frames = None if hints is None or hints.nodal_frames is None \
            else frames_matrix(hints.nodal_frames)
        if self.points is not None:
            if self.points.shape != (N // 3, 3):
                raise InputError(f"points shape {self.points.shape} does not match K {K.shape}")
            check_rigid_body_constraints(self.points, fixed, frames)
        free = np.ones(N, dtype=bool)
        free[fixed] = False
        share = self.share
        E = None
        if extra is not None and share is not None:
            # a rank's part of K lacks the blocks of the nodes of other ranks' elements:
            # the sum is formed there
            K = (K + extra).tocsr()
        elif extra is not None:
            E = sp.csr_matrix(extra)  # (duplicates summed, as K + E would)
            E = E.tocoo()
            if np.any(E.row // 3 != E.col // 3):
                raise ValueError("extra stiffness outside the nodes' diagonal blocks")
        same_free = self._free is not None and np.array_equal(self._free, free)
        self._free = free
        kept, free_k = padded_dofs(free)
        pattern = self._pattern
        # (a distributed run remembers K's pattern by a digest: PatternKey)
        same_k = pattern is not None and pattern[1].matches(K)
        if not (same_k and np.array_equal(pattern[0], free) and pattern[2] is not None):
            # the index work of the reduction, kept while K's pattern and the constrained
            # set are (a series of solves in one contact iteration); K's node blocks while
            # its pattern is (a new active set: only the selection is redone), but in a
            # distributed run, where memory is what limits: both rebuilt for each solve
            # instead of being alive through the factor, whose set-up costs far more
            # (docs/scaling.md, "The distributed matrix by rows"); K's pattern key is
            # kept while it matches (a digest is a pass over K's indices)
            blocks = pattern[3] if same_k and pattern[3] is not None else node_blocks(K)
            dpos = pattern[4] if same_k else diagonal_slots(*blocks)
            key = pattern[1] if same_k else PatternKey(K, digest=share is not None)
            pattern = (free, key, _reduced_pattern(K, free, blocks),
                       None if share is not None else blocks, dpos)
            del blocks
            self._pattern = pattern
        kd = diagonal_of(K.data, pattern[4]) if HAVE_NUMBA else K.diagonal()
        diag = kd if E is None else kd + E.diagonal()
        if share is not None:
            diag = share.sum(diag)
        if np.any(diag[free] <= 0.0):
            d = int(np.flatnonzero(free & (diag <= 0.0))[0])
            # (a SingularSystemError, as a breakdown: a Newton caller may have a tangent
            # that is not positive definite, and cuts its step back)
            raise SingularSystemError(
                f"the system is singular: rigid-body motion possible (DOF {d}, node {d // 3}, "
                "has no stiffness: a node outside every element?)"
            )
        uc = np.zeros(N)
        uc[fixed] = vals
        A, b = _reduce(K, free, uc, pattern[2], E)
        if share is not None:
            self._pattern = pattern = pattern[:2] + (None,) + pattern[3:]
            b = share.sum(b)
        if forces is not None:
            f = np.asarray(forces, dtype=np.float64).ravel()
            b = b + np.where(free_k, f[kept], 0.0)
        W = None
        if unsymmetric is not None:
            if share is not None:
                raise ValueError("an unsymmetric system is solved in serial runs only")
            W = sp.csr_matrix(unsymmetric)
            b = b - np.where(free_k, (W @ uc)[kept], 0.0)
            mask = sp.diags(free_k.astype(np.float64))
            Wk = (mask @ W[kept][:, kept] @ mask).tocsr()  # the free block, as A's
        if x0 is None and self.warm_start and self._last_u is not None:
            x0 = self._last_u if self._last_u.shape == (N,) else None
        x0f = None
        if x0 is not None:
            x0f = np.asarray(x0, dtype=np.float64).ravel()[kept]
            x0f[~free_k] = 0.0
        backend = self._backend(N, same_free)
        u = uc.copy()
        if A.shape[0]:
            if share is None:
                backend.factor(A, self._backend_hints(free, hints, frames))
            elif hasattr(backend, "factor_sum"):  # A is this rank's part
                handed = [A]  # handed over: freed once PETSc has its entries
                A = None
                backend.factor_sum(handed, self._backend_hints(free, hints, frames),
                                   share.node_part[kept[::3]])
            else:
                raise InputError(f"a distributed run needs the petsc backend, not "
                                 f"{backend.name!r}")
            if W is None:
                A = None
                uf = backend.solve(b, x0f)
            else:
                uf = gmres_on(A, Wk, b, backend, x0f,
                              1e-10 if hints is None or hints.rtol is None else hints.rtol)
            if not np.all(np.isfinite(uf)):
                raise SingularSystemError(
                    f"the system is singular: rigid-body motion possible ({backend.name} "
                    "returned non-finite values)"
                )
            u[free] = uf[free_k]
        self._last_u = u
        reactions = np.asarray(K[fixed] @ u).ravel() if fixed.size else np.zeros(0)
        if E is not None and fixed.size and np.isin(E.row, fixed).any():
            reactions = reactions + np.asarray(E.tocsr()[fixed] @ u).ravel()
        if W is not None and fixed.size:
            reactions = reactions + np.asarray(W[fixed] @ u).ravel()
        if share is not None and fixed.size:
            reactions = share.sum(reactions)
        if forces is not None and fixed.size:
            reactions = reactions - f[fixed]
        return SolveResult(
            u=u,
            reactions=reactions,
            iterations=int(backend.iterations),
            seconds=time.perf_counter() - t0,
            backend=backend.name,
        )


def gmres_on(A: sp.spmatrix, W: sp.spmatrix, b: np.ndarray, backend, x0: np.ndarray | None,
             rtol: float) -> np.ndarray:
    """Solve (A + W) x = b by restarted GMRES preconditioned by ``backend`` (which has
    factored the symmetric A: a direct solve, or AMG-preconditioned CG).

    With W small against A (a load stiffness against the material's) the preconditioned
    operator I + A^-1 W has its eigenvalues near 1 and GMRES converges in a few
    iterations.

    Raises:
        SingularSystemError: GMRES did not reach ``rtol`` (a Newton caller cuts back).
    """
    import scipy.sparse.linalg as spla

    op = spla.LinearOperator(A.shape, matvec=lambda x: A @ x + W @ x, dtype=np.float64)
    M = spla.LinearOperator(A.shape, matvec=lambda r: backend.solve(r, None),
                            dtype=np.float64)
    x, info = spla.gmres(op, b, x0=x0, rtol=rtol, atol=0.0, restart=GMRES_RESTART,
                         maxiter=GMRES_MAX_RESTARTS, M=M)
    bn = float(np.linalg.norm(b))
    rel = float(np.linalg.norm(b - op @ x)) / max(bn, 1e-300)
    # (the true residual, with a factor 10 for the round-off of the products)
    if info != 0 or not rel <= 10.0 * max(rtol, 1e-15):
        raise SingularSystemError(f"GMRES on the unsymmetric system did not converge "
                                  f"(relative residual {rel:.3g}, tolerance {rtol:.3g})")
    return x


#: GMRES's Krylov space per restart, and restarts (``gmres_on``).
GMRES_RESTART = 60
GMRES_MAX_RESTARTS = 20


def _mode_rows(points: np.ndarray, dofs: np.ndarray,
               frames: sp.csr_matrix | None) -> np.ndarray:
    """Rows ``dofs`` ``(k,)`` of ``rigid_body_modes(points)`` ``(3n, 6)``, rotated by
    ``frames`` (``frames.T @ modes``) when given: ``(k, 6)``, the same bits as those rows
    of the whole, from the modes of the nodes the rows need only."""
    dofs = np.asarray(dofs, dtype=np.int64)
    if frames is None:
        nodes, at = np.unique(dofs // 3, return_inverse=True)
        return rigid_body_modes(points, nodes)[3 * at.ravel() + dofs % 3]
    if not frames.has_canonical_format:  # (duplicates: summed in SciPy's own order)
        return np.asarray(frames.T @ rigid_body_modes(points))[dofs]
    # (R^T M)[d] = R[J, d]^T M[J], J the rows of R with an entry in the columns d: each
    # entry summed over the same J in the same ascending order as the whole product
    F = frames[:, dofs]
    J = np.flatnonzero(np.diff(F.indptr))
    return np.asarray(F[J].T @ _mode_rows(points, J, None))


def _modes_on_kept(modes: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Near-null space rows of the reduced system: the kept DOFs, constrained ones 0."""
    kept, free_k = padded_dofs(free)
    return modes[kept] * free_k[:, None]


def restrict_coarsening(P: sp.spmatrix, cdofs: np.ndarray, free: np.ndarray,
                        modes_c: np.ndarray) -> tuple[sp.bsr_matrix, np.ndarray] | None:
    """A fixed first coarsening restricted to the reduced system, or None.

    Args:
        P: Interpolation ``(N, len(cdofs))`` from the coarse (corner) DOFs to all DOFs,
            in the frame of the system (rotated by the caller if its DOFs are).
        cdofs: The DOFs the coarse columns belong to ``(3 k,)``, three per node.
        free: Free DOFs ``(N,)`` bool.
        modes_c: Near-null space at ``cdofs`` ``(3 k, m)``, in the same frame.

    Returns ``(P_kk, B_coarse)``: the rows of the kept DOFs (``padded_dofs``) and the
    columns of kept corner nodes, as BSR with 3x3 blocks, rows and columns of
    constrained DOFs zeroed but for a 1 from each constrained corner DOF's column to its
    own row; the modes of those columns, constrained rows zeroed.

    That 1 maps the decoupled row of a constrained corner DOF to a decoupled coarse DOF
    with the same diagonal, so every diagonal block of P^T A P stays invertible and the
    compiled smoother applies to that level (a zero column left a singular block, for
    pyamg's pseudo-inverse smoother). The coarse DOF is inert: its residual is zero and
    the next coarsening's smoothed prolongator has a zero row there.
    """
    kept, free_k = padded_dofs(free)
    ck = kept[cdofs]
    if not ck.any():
        return None
    cf = free[cdofs][ck].astype(np.float64)
    Pk = sp.csr_matrix(P)[kept][:, ck]
    Pk = sp.diags(free_k.astype(np.float64)) @ Pk @ sp.diags(cf)
    fixed_c = np.flatnonzero(cf == 0.0)
    if fixed_c.size:
        row = (np.cumsum(kept) - 1)[cdofs[ck][fixed_c]]  # their rows in the kept DOFs
        Pk = Pk + sp.csr_matrix((np.ones(fixed_c.size), (row, fixed_c)), shape=Pk.shape)
    return Pk.tobsr(blocksize=(3, 3)), np.asarray(modes_c)[ck] * cf[:, None]


def padded_dofs(free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The DOFs of the reduced system and which of them are free.

    ``kept`` ``(N,)`` bool: every DOF of a node with at least one free DOF (so the
    reduced matrix keeps 3x3 node blocks); ``free_in_kept`` ``(kept.sum(),)`` bool: the
    free ones among them. The constrained DOFs of a partly constrained node stay in the
    system as decoupled identity-like rows (their diagonal only, right-hand side 0).
    """
    kept = np.repeat(free.reshape(-1, 3).any(axis=1), 3)
    return kept, free[kept]


def _reduce(K: sp.csr_matrix, free: np.ndarray, uc: np.ndarray,
            pattern: _ReducedPattern | None = None,
            extra: sp.coo_matrix | None = None) -> tuple[sp.spmatrix, np.ndarray]:
    """``(K_kk, b)`` on the ``padded_dofs``: the free block of K, plus, for the constrained
    DOFs of partly constrained nodes, rows and columns holding only their diagonal
    (decoupled: the system stays symmetric positive definite and its free part is
    exactly ``K_ff u_f = -K_fc u_c``). BSR with 3x3 node blocks (nodes are whole by
    construction); aggregation and the compiled smoother work on nodes.

    O(nnz): one gather of K's entries into the BSR layout; ``pattern``
    (``_reduced_pattern`` of the same K pattern and ``free``) skips the index work (the
    same matrix, bit for bit). ``extra``: E in the nodes' diagonal blocks (COO without
    duplicates), added entry by entry where K + E would have it.
    """
    kept, free_k = padded_dofs(free)
    if HAVE_NUMBA:
        b = kept_rhs(K.indptr, K.indices, K.data, uc, np.flatnonzero(kept), free_k)
    else:
        b = -(K @ uc)[kept]
        b[~free_k] = 0.0
    if pattern is None:
        pattern = _reduced_pattern(K, free)
    m = pattern.size
    if not m:
        return sp.csr_matrix((0, 0)), b
    if HAVE_NUMBA:  # (block fill, and the decoupled constrained DOFs: zeros)
        data = gather_entries(K.data, pattern.gather, pattern.mask
                              if pattern.mask is not None else np.ones(1, dtype=bool),
                              pattern.mask is not None)
    else:
        data = K.data[pattern.gather]
        if pattern.mask is not None:
            data = np.where(pattern.mask, data, 0.0)
    if extra is not None and extra.nnz:
        r, c = extra.row, extra.col
        node = np.cumsum(kept[::3]) - 1  # each kept node's number in the reduced system
        kr = 3 * node[r // 3] + r % 3  # the entries' DOFs in the reduced system
        kc = 3 * node[c // 3] + c % 3
        on = kept[r] & ((free_k[kr] & free_k[kc]) | (r == c))  # as the mask decouples
        block = pattern.diagonal[node[r[on] // 3]]
        if np.any(block < 0):
            raise ValueError("extra stiffness at a node without a diagonal block in K")
        pos = 9 * block + 3 * (r[on] % 3) + c[on] % 3
        data[pos] += extra.data[on]
    # (a block row's blocks are in K's column order, but a fill block that only a lower
    # row of the node has comes last, as in tobsr: sortedness is left to SciPy to find)
    return sp.bsr_matrix((data.reshape(-1, 3, 3), pattern.indices, pattern.indptr),
                         shape=(m, m)), b


@dataclass(frozen=True)
class _ReducedPattern:
    """Where ``_reduce`` takes the entries of K from: ``K.data[gather]`` (zeroed where
    ``mask`` is False: a block's fill, and the couplings of the constrained DOFs of partly
    constrained nodes; None: nowhere) in the BSR (3x3 blocks) layout ``(indices,
    indptr)`` of ``size`` rows: the layout SciPy's ``tobsr`` gives the reduced CSR."""

    gather: np.ndarray
    mask: np.ndarray | None
    indices: np.ndarray
    indptr: np.ndarray
    size: int
    diagonal: np.ndarray  # each kept node's diagonal block (its index among the blocks)


def _reduced_pattern(K: sp.csr_matrix, free: np.ndarray,
                     blocks: tuple[np.ndarray, ...] | None = None,
                     compiled: bool = HAVE_NUMBA) -> _ReducedPattern:
    """Where ``_reduce`` takes its entries from (``_ReducedPattern``); ``blocks``:
    ``node_blocks(K)`` if known; ``compiled``: by ``reduction.reduced_layout`` (the
    same arrays), else by NumPy."""
    kept, free_k = padded_dofs(free)
    bptr, bcol, slots = node_blocks(K) if blocks is None else blocks
    keep_n = kept[::3]
    m_n = int(keep_n.sum())
    itype = K.indices.dtype
    if not m_n:
        z = np.zeros(0, itype)
        return _ReducedPattern(z, None, z, np.zeros(1, itype), 0, z)
    new_node = np.full(keep_n.size, -1, dtype=np.int64)
    new_node[keep_n] = np.arange(m_n)
    if compiled:
        gather, mask, all_true, nj, indptr, diagonal = reduced_layout(
            bptr, bcol, slots, keep_n, new_node, free_k, bool(free_k.all()))
        return _ReducedPattern(gather, None if all_true else mask, nj, indptr, 3 * m_n,
                               diagonal)
    brow = np.repeat(np.arange(bptr.size - 1), np.diff(bptr))
    # the kept nodes' blocks: the reduced CSR's tobsr layout is K's restricted to them
    # (a kept block row loses whole block columns; its blocks keep their order)
    sel = keep_n[brow] & keep_n[bcol]
    ni, nj, slots = new_node[brow[sel]], new_node[bcol[sel]], slots[sel]
    present = slots >= 0  # (b, 9): False where a block has fill
    mask = present
    if not free_k.all():  # decouple the constrained DOFs of partly constrained nodes
        a3 = np.repeat(np.arange(3), 3)
        c3 = np.tile(np.arange(3), 3)
        coupled = (free_k[3 * ni[:, None] + a3] & free_k[3 * nj[:, None] + c3]) | (
            (ni == nj)[:, None] & (a3 == c3))
        mask = present & coupled
    indptr = np.zeros(m_n + 1, dtype=np.int64)
    np.cumsum(np.bincount(ni, minlength=m_n), out=indptr[1:])
    diagonal = np.full(m_n, -1, dtype=np.int64)
    on_diag = np.flatnonzero(ni == nj)
    diagonal[ni[on_diag]] = on_diag
    # positions in K.data < K.nnz: K's index type holds them (int32: half the bytes)
    return _ReducedPattern(np.maximum(slots, 0).astype(itype).ravel(),
                           None if mask.all() else mask.ravel(),
                           nj.astype(itype), indptr.astype(itype), 3 * m_n, diagonal)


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
