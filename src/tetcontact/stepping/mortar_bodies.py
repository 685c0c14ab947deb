"""The bodies' response in a dual mortar system (``stepping/mortar.py``): linear bodies
with their constant stiffness, Neo-Hookean (finite-strain) bodies by Newton's method.

Design: one :class:`MortarBodies` for all bodies of the system. A linear body's K is
assembled once on X (``StiffnessAssembler``) and its internal force is ``K u``; a body
whose material is not linear (``MaterialModel.is_linear`` false: ``"neo-hookean"``) has a
``fem.total_lagrangian.TotalLagrangian`` (Total Lagrangian, u from X) whose internal
force ``f_int(u)`` and tangent ``K_T(u)`` are evaluated at the current u; its block of
the stepper's ``K`` is ``K_T(0)`` (the small-strain stiffness: the force floor of the
certificate). A system of linear bodies only runs exactly today's arithmetic: one solve
per active-set iteration, ``internal_force = K @ u`` (:attr:`MortarBodies.linear`).

With a finite-strain body, each solve of the active-set search (fixed active set A,
fixed mortar integrals, so fixed constraints ``C_A u = c_A``, linear in u) is Newton's
method (:meth:`MortarBodies.newton`): at iterate u^k the stepper's own constrained
solve (``eliminate`` or ``saddle``) is called with the tangent and the residual,

    K_T(u^k) du = f_ext - f_int(u^k),   C_A du = c_A - C_A u^k,   du_d = t v_d - u^k_d,

so u^k + du meets the constraints exactly; the multipliers lambda of that solve (the
eliminated DOFs' reactions) are the contact pressures. An increment that makes det F <= 0
at a quadrature point is halved (at most ``LINE_SEARCH_HALVINGS`` times, then
``NewtonFailure``). Converged when, after a full step,

    ||r||_2 <= RESIDUAL_RTOL * max(||f_int||_2, mu h^2),  r = f_int - f_ext + C_A^T lambda
    ||du||_inf <= INCREMENT_RTOL * h

at every DOF that is not driven (``stepping/finite_strain.py``'s tolerances, 1e-10 and
1e-8; mu the largest shear modulus of the finite-strain bodies, h the smallest pair's
mean edge length), or, when the increment is at the round-off of u itself
(``||du||_inf <= ROUNDOFF_INCREMENT eps ||u||_inf``: Newton cannot move u any further),
with ``||r||_2`` within ``ROUNDOFF_RESIDUAL`` times the residual tolerance: a linear body
far stiffer than the others computes its internal force with a round-off of about eps
times the stiffness ratio times the force (measured: 1.1e-10 of ||f_int|| with a plate
1e6 times stiffer than the ball it presses), above 1e-10 from a ratio of ~5e5 on.
As the constraints are linear in u for fixed integrals and lambda
enters linearly, r is quadratic in the increment: Newton converges quadratically
(tested). The search then recomputes the integrals and updates the set as before.

Load-step control (:meth:`MortarBodies.advance`, the finite-strain stepper's rule): a
step to t_{k+1} is done in sub-steps h_s <= dt; a sub-step whose Newton solve fails (no
convergence in ``max_newton_iterations``, det F <= 0 along a whole correction, an
inverted element) is undone and retried with h_s / 2, at most ``max_cutbacks`` halvings
below dt, then ``RunFailure`` (exit 3); after a sub-step whose largest Newton count was
at most ``FAST_ITERATIONS`` h_s doubles (at most dt). h_s is saved state (bitwise
resume). The search runs its solves at the backend's own tolerance (no loose AMG
solves: an inexact correction would stall Newton).

Stresses of a finite-strain body are Cauchy's (``TotalLagrangian.measures``: von Mises,
the largest over the element's quadrature points, as the node-to-surface finite-strain
path reports it; the Voigt stress the volume-weighted mean over the points), both of the
elastic part F_e = F / theta of F = F_e F_th when a thermal stretch theta is set
(``TotalLagrangian.set_thermal_stretch``; the Cauchy stress of F itself would count the
free expansion as strain).

Coulomb friction (``stepping/mortar_friction.py``) enters Newton as data of the solve:
its stick rows are rows of C, its slip forces part of f_ext and their linearized
stiffness E the ``spring`` of :meth:`MortarBodies.newton` (force ``-E u``, in the
residual and the tangent).

A distributed run (``share``, mpirun): every rank builds each finite-strain body's
``TotalLagrangian`` on its own cells (``ElementShare.elements_between``, the cells of
its linear K), so :meth:`internal_force` and :meth:`tangent` are this rank's parts
(``f_int = sum_r f_int,r``, as ``K u`` of the linear path) and its stresses its own
cells' rows. Newton sums the internal force over the ranks (``ElementShare.sum``: the
same vector on every rank) before it forms the residual, hands the tangent's part to
the stepper's correction (``DirichletSolver(share=...)`` sums it: ``factor_sum``) and
adds friction's spring to rank 0's part only (counted once in the sum). A det F <= 0 in
one rank's cells is raised on every rank (a sum of the counts: the line search halves
alike), and the norms that decide convergence (``||r||``, ``||f_int||``, ``||du||``)
are taken as the largest over the ranks (``ElementShare.max``: exact), so every rank
takes the same Newton, line-search and cut-back decisions. Thermal expansion of a
finite-strain material is refused by the scenario (``scenario/thermal_checks.py``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from tetcontact.errors import RunFailure
from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.stress import element_strains, element_stresses, von_mises
from tetcontact.fem.total_lagrangian import InvertedIterate, TotalLagrangian
from tetcontact.model import DEFORMABLE, Problem
from tetcontact.stepping.common import Timers, raise_inverted_anywhere
from tetcontact.stepping.finite_strain import (
    FAST_ITERATIONS,
    INCREMENT_RTOL,
    LINE_SEARCH_HALVINGS,
    RESIDUAL_RTOL,
    SUB_STEP,
    NewtonFailure,
    cut_back,
)
from tetcontact.stepping.state_io import Count, Layout

__all__ = ["STATE", "MortarBodies", "NewtonFailure"]

#: Machine epsilon of the iterates.
EPS = float(np.finfo(np.float64).eps)
#: Newton's increment at the round-off of u: at most this many eps of ||u||_inf.
ROUNDOFF_INCREMENT = 64.0
#: With such an increment, the residual accepted up to this factor of its tolerance.
ROUNDOFF_RESIDUAL = 100.0

#: The saved state of a system with a finite-strain body (``stepping/state_io.py``,
#: part of the mortar stepper's): its sub-step and cut-backs (older states: none).
STATE = Layout((SUB_STEP,), (Count("cutbacks_total", default=0),))

#: A correction ``(K_T (N, N), u (N,), f (N,)) -> (du (N,), lambda (a,))``: the
#: stepper's constrained solve of ``K_T du = f`` with the constraints on ``u + du``.
Correction = Callable[[sp.csr_matrix, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


class MortarBodies:
    """Internal forces, tangents, stresses and load-step control of a mortar system's
    bodies (module text).

    Args:
        problem: The bodies.
        share: A distributed run's body share (``solve.distributed.share_bodies``: K,
            the internal forces and tangents are this rank's elements') or None.
        timers: Phase timers (``assembly``).
        max_newton_iterations: Newton iterations per solve before the sub-step is cut back.
        max_cutbacks: Halvings of dt allowed within one step.
    """

    def __init__(self, problem: Problem, share=None, timers: Timers | None = None,
                 max_newton_iterations: int = 30, max_cutbacks: int = 6):
        self.problem = problem
        self.timers = timers or Timers()
        self.max_newton = int(max_newton_iterations)
        self.max_cutbacks = int(max_cutbacks)
        self.share = share
        dm = problem.dofmap
        self.tl: dict[str, TotalLagrangian] = {}  # the finite-strain bodies
        # a distributed run: each deformable body's own cells (indices (m_r,)), whose
        # stiffness and stresses this rank computes
        self._own: dict[str, np.ndarray] = {}
        with self.timers.phase("assembly"):
            blocks, first = [], 0
            for b in problem.bodies:
                cells = b.mesh.cells
                if b.kind == DEFORMABLE and share is not None:
                    self._own[b.name] = share.elements_between(first, first + len(cells))
                    cells = cells[self._own[b.name]]
                    first += len(b.mesh.cells)
                if b.kind != DEFORMABLE:
                    blocks.append(None)
                elif b.material.is_linear:
                    blocks.append(StiffnessAssembler(cells, b.mesh.n_points).assemble(
                        b.mesh.points, b.material))
                else:  # (a distributed run: this rank's own cells, module text)
                    tl = TotalLagrangian(b.mesh.points, cells, b.material,
                                         StiffnessAssembler(cells, b.mesh.n_points))
                    self.tl[b.name] = tl
                    blocks.append(tl.tangent(np.zeros(3 * b.mesh.n_points)))
            #: The system's stiffness ``(N, N)`` [N/m] (finite-strain bodies: K_T(0)).
            self.K = dm.assemble_block_diagonal(blocks)
            # the linear bodies' blocks, for the block diagonal of a finite-strain tangent;
            # with every body linear none is needed (kept, they were a second copy of K)
            self._linear_blocks = [None if b.name in self.tl else k
                                   for b, k in zip(problem.bodies, blocks, strict=True)
                                   ] if self.tl else None
            self._K_lin = (dm.assemble_block_diagonal(self._linear_blocks) if self.tl
                           else self.K)
            del blocks
        self.shear_modulus = max((float(tl.material.lame()[1]) for tl in self.tl.values()),
                                 default=0.0)
        self.h_sub = np.inf  # the sub-step [s] (set to dt at the first step)
        self.last_residuals: list[float] = []  # ||r|| of the last Newton solve's iterates
        self.last_newton: list[int] = []  # the last step's Newton counts, solve by solve
        self.last_cutbacks = 0
        self.cutbacks_total = 0

    @property
    def linear(self) -> bool:
        """Whether every body is linear (today's single solve per search iteration)."""
        return not self.tl

    # ------------------------------------------------------------------ response
    def internal_force(self, u: np.ndarray) -> np.ndarray:
        """f_int(u) [N] ``(N,)``: ``K u`` of the linear bodies, the Total-Lagrangian
        internal force of the finite-strain ones. A distributed run: this rank's part
        (its own cells; the whole is the sum over the ranks), and collective when a
        body is finite-strain.

        Raises:
            InvertedIterate: det F <= 0 at a quadrature point of a finite-strain body
                (a distributed run: of any rank's cells, on every rank).
        """
        if not self.tl:
            return self.K @ u
        f = self._K_lin @ self._less_translation(u)
        inverted = None
        with self.timers.phase("assembly"):
            for name, tl in self.tl.items():
                r = self.problem.body(name).dofs
                try:
                    f[r.start:r.stop] += tl.internal_force(u[r.start:r.stop])
                except InvertedIterate as exc:
                    if self.share is None:
                        raise
                    # the element in the body's numbering (exc's: of this rank's cells)
                    inverted = InvertedIterate(int(self._own[name][exc.element]),
                                               exc.count, exc.min_J)
                    break
        if self.share is not None:
            raise_inverted_anywhere(self.share, inverted)
        return f

    def _less_translation(self, u: np.ndarray) -> np.ndarray:
        """``u`` ``(N,)`` [m] with each linear deformable body's mean translation taken
        out: K t = 0, so ``K u`` is unchanged, but its round-off is that of the body's
        deformation, not of its whole motion (a stiff body moved by millimetres had a
        residual floor of eps ||K|| ||u||, above Newton's tolerance: 3.5e-9 N against
        2.6e-9 N for a plate 1e5 times stiffer than the ball it presses,
        docs/validation_mortar.md)."""
        out = u.copy()
        for b in self.problem.bodies:
            if b.kind == DEFORMABLE and b.name not in self.tl:
                r = b.dofs
                ub = u[r.start:r.stop].reshape(-1, 3)
                out[r.start:r.stop] = (ub - ub.mean(axis=0)).ravel()
        return out

    def _agree(self, x: float) -> float:
        """The largest of the ranks' ``x`` (``x`` itself on one process): a value every
        rank decides by alike; collective in a distributed run."""
        return x if self.share is None else self.share.max(x)

    def tangent(self, u: np.ndarray) -> sp.csr_matrix:
        """K_T(u) = d f_int / du [N/m] ``(N, N)`` (the linear bodies' K unchanged; a
        distributed run: this rank's part, its own cells).

        Raises:
            InvertedIterate: det F <= 0 at a quadrature point of a finite-strain body.
        """
        if not self.tl:
            return self.K
        blocks = list(self._linear_blocks)
        with self.timers.phase("assembly"):
            for i, b in enumerate(self.problem.bodies):
                if b.name in self.tl:
                    r = b.dofs
                    blocks[i] = self.tl[b.name].tangent(u[r.start:r.stop])
            return self.problem.dofmap.assemble_block_diagonal(blocks)

    def own_cells(self, name: str, cells: np.ndarray) -> np.ndarray:
        """Body ``name``'s cells this rank computes per-cell values of (its own in a
        distributed run, else ``cells``, every one)."""
        own = self._own.get(name)
        return cells if own is None else cells[own]

    def stresses(self, body, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body ``body``'s Voigt stresses ``(m, 6)`` [Pa] (xx, yy, zz, yz, xz, xy) and von
        Mises ``(m,)`` [Pa] at its displacements ``u (3n,)`` [m]: small strain for a linear
        body; Cauchy for a finite-strain one (module text). A distributed run: the rows
        of this rank's own cells only ``(m_r, ...)`` (``own_cells``). With a thermal
        stretch theta (F = F_e F_th, F_th = theta I) both are the stresses of F_e."""
        tl = self.tl.get(body.name)
        if tl is None:
            cells = self.own_cells(body.name, body.mesh.cells)
            stress = element_stresses(element_strains(body.mesh.points, cells, u),
                                      body.material)
            return stress, von_mises(stress)
        cauchy = body.material.cauchy_stress
        vm = tl.measures(u, cauchy).von_mises
        # the stress of the elastic part F_e = F F_th^-1 (a thermal stretch), as measures
        sig = cauchy(tl.elastic_part(tl.deformation_gradients(u)))  # (m, q, 3, 3)
        w = tl.weights / tl.weights.sum(axis=1, keepdims=True)
        s = np.einsum("mq,mqij->mij", w, sig)
        return np.stack([s[:, 0, 0], s[:, 1, 1], s[:, 2, 2], s[:, 1, 2], s[:, 0, 2],
                         s[:, 0, 1]], axis=1), vm

    # ------------------------------------------------------------------ Newton
    def newton(self, correct: Correction, u0: np.ndarray, f_ext: np.ndarray | None,
               C: sp.csr_matrix, driven: np.ndarray, h: float,
               spring: sp.csr_matrix | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Newton's method for a fixed active set and fixed integrals (module text).

        Args:
            correct: The stepper's constrained solve (:data:`Correction`).
            u0: The start ``(N,)`` [m] (the last solution of the search, or of the step).
            f_ext: External nodal forces ``(N,)`` [N] or None.
            C: The active constraint rows in the physical DOFs ``(a, N)`` [m^2].
            driven: The driven DOFs ``(k,)``.
            h: The length scale [m] of the tolerances (the smallest pair's element size).
            spring: A constant stiffness E ``(N, N)`` [N/m] whose force ``-E u`` acts
                beside ``f_ext`` (friction's linearized slip block,
                ``stepping/mortar_friction.py``): ``E u`` joins f_int and E the tangent;
                None: none (the arithmetic without it).

        Returns:
            ``(u (N,), lambda (a,))`` at the converged iterate.

        Raises:
            NewtonFailure: no convergence in ``max_newton_iterations``, or det F <= 0 all
                along a correction (the sub-step is cut back).
            InvertedIterate: the start itself has det F <= 0 (likewise).
        """
        u = np.array(u0, dtype=np.float64)
        fe = np.zeros(u.size) if f_ext is None else f_ext
        share = self.share
        # a distributed run: f_int summed over the ranks (the same on every rank), the
        # tangent this rank's part (summed by the correction's solver), the spring
        # (a whole matrix on every rank) in rank 0's part only
        whole = self.internal_force if share is None else \
            (lambda v: share.sum(self.internal_force(v)))
        if spring is None:
            internal, tangent = whole, self.tangent
        else:
            def internal(v):
                return whole(v) + spring @ v

            if share is None or share.rank == 0:
                def tangent(v):
                    return (self.tangent(v) + spring).tocsr()
            else:
                tangent = self.tangent
        f_int = internal(u)
        free = np.ones(u.size, dtype=bool)
        free[driven] = False
        floor = self.shear_modulus * h * h
        residuals: list[float] = []
        step_norm, full, lam = np.inf, False, np.zeros(C.shape[0])
        res = scale = np.inf
        for it in range(1, self.max_newton + 2):
            if it > 1:
                r = f_int - fe + C.T @ lam
                res = self._agree(float(np.linalg.norm(r[free])))
                residuals.append(res)
                scale = self._agree(max(float(np.linalg.norm(f_int)), floor))
                if full and step_norm <= INCREMENT_RTOL * h and (
                        res <= RESIDUAL_RTOL * scale
                        or (res <= ROUNDOFF_RESIDUAL * RESIDUAL_RTOL * scale and step_norm
                            <= ROUNDOFF_INCREMENT * EPS * float(np.abs(u).max()))):
                    break
            if it > self.max_newton:
                raise NewtonFailure(
                    f"Newton did not converge in {self.max_newton} iterations (residual "
                    f"{res:.3g} N against {RESIDUAL_RTOL * scale:.3g} N, increment "
                    f"{step_norm:.3g} m)")
            du, lam = correct(tangent(u), u, fe - f_int)
            alpha = 1.0
            for _ in range(LINE_SEARCH_HALVINGS + 1):
                try:
                    f_try = internal(u + alpha * du)
                    break
                except InvertedIterate:
                    alpha *= 0.5
            else:
                raise NewtonFailure(f"det F <= 0 all along a Newton correction "
                                    f"({LINE_SEARCH_HALVINGS} halvings)")
            u, f_int, full = u + alpha * du, f_try, alpha == 1.0
            step_norm = self._agree(alpha * float(np.abs(du).max()) if du.size else 0.0)
        self.last_residuals = residuals
        self.last_newton.append(it - 1)
        return u, lam

    # ------------------------------------------------------------------ load steps
    def advance(self, solve_at: Callable[[float], tuple[float, int]], t0: float,
                t_end: float, dt: float, step: int) -> tuple[float, int, int]:
        """Reach ``t_end`` [s] from ``t0`` by ``solve_at(t) -> (solve seconds, search
        iterations)`` (the stepper's search at time t, which keeps its state unchanged
        when it raises): one call for a linear system; sub-steps with cut-backs otherwise
        (module text). Returns the seconds, the search iterations and the sub-steps.

        Raises:
            RunFailure: the sub-step fell below ``dt / 2^max_cutbacks``.
        """
        self.last_newton, self.last_cutbacks = [], 0
        if not self.tl:
            return (*solve_at(t_end), 1)
        if not np.isfinite(self.h_sub):
            self.h_sub = dt
        h_min = dt / 2.0 ** self.max_cutbacks
        t, secs, iters, subs = t0, 0.0, 0, 0
        while t < t_end:
            h = min(self.h_sub, t_end - t)
            t_try = t_end if t_end - (t + h) <= 1e-9 * dt else t + h
            mark = len(self.last_newton)
            try:
                s, it = solve_at(t_try)
            except (NewtonFailure, InvertedIterate, RunFailure) as exc:
                self.last_cutbacks += 1
                self.cutbacks_total += 1
                self.h_sub = cut_back(exc, f"mortar step {step} (t = {t_end:g} s) with a "
                                      "finite-strain body", h, h_min, t_try,
                                      self.max_cutbacks, dt)
                del self.last_newton[mark:]
                continue
            secs, iters, subs, t = secs + s, iters + it, subs + 1, t_try
            if max(self.last_newton[mark:], default=0) <= FAST_ITERATIONS:
                self.h_sub = min(2.0 * self.h_sub, dt)
        return secs, iters, subs
