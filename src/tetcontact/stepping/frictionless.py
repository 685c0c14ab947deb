"""Frictionless Signorini contact with a primal-dual active set (formulation ``"frictionless"``).

Small-strain linear elasticity in total displacements u from the initial configuration X:
K is assembled once on X (eqs. 7-10 of the paper, never re-assembled), the driven DOFs get
their cumulative values ``u_d = t v``. At every candidate surface node i (all boundary
nodes, corner and mid-edge for tet10, that have no driven DOF) the Signorini conditions
hold with p_i, n_i the closest point and outward normal of the target surface at the
node's current position x_i = X_i + u_i:

    g_i = (x_i - p_i) . n_i >= 0,    lambda_i >= 0,    lambda_i g_i = 0,

lambda_i the normal nodal force the target exerts on the source (pushing = positive).

Primal-dual active set (as deal.II step-41/42): for the active set A solve

    K u = f    with    n_i . u_i = n_i . (p_i - X_i)  (i in A),  u_d = t v,

tangential components free (frictionless sliding). Then release the active nodes whose
reaction pulls (lambda_i < 0, adhesion), add the inactive nodes that penetrate
(g_i < -tol), re-project the active nodes (p_i, n_i change on curved targets), and repeat
until A is unchanged, no node penetrates (tol = 1e-6 of the element size) and the active
nodes sit on the target surface.

Normal-only constraints by nodal rotation: the three DOFs of every active node are
expressed in the local basis (n, t1, t2), ``u = R u'`` with R block-diagonal and
orthogonal, so ``K' = R^T K R`` stays symmetric positive definite and the n-DOF becomes
an ordinary Dirichlet DOF for :class:`DirichletSolver` (every backend applies). Its
reaction is lambda_i. The solver is told the frames (``SolverHints(nodal_frames=R)``):
it rotates the AMG near-null space (``R^T B``), the tet10 p-multigrid interpolation
(``R^T P R_c``) and its rigid-body check with the DOFs.

Resume is bitwise: the state holds u, A, p, n, and the AMG hierarchy is rebuilt at the
start of every step (reused only within a step's active-set iterations).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from tetcontact.errors import RunFailure
from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.stress import element_strains, element_stresses, von_mises
from tetcontact.fem.surface import (
    active_facet_area,
    nodal_pressure,
    nodal_traction,
    tributary_areas,
)
from tetcontact.solve.base import choose_backend
from tetcontact.solve.dirichlet import DirichletSolver
from tetcontact.solve.hints import SolverHints
from tetcontact.solve.rigid import RigidMotionFree
from tetcontact.solve.rotation import FrameRotation
from tetcontact.stepping import active_set
from tetcontact.stepping.active_set import normal_rotation
from tetcontact.stepping.base import StepperContext, StepperState
from tetcontact.stepping.certificate import certify_nodal, force_floor
from tetcontact.stepping.common import (
    ContactFreeMotion,
    StepResult,
    check_inversion,
    check_passed_through,
    count_substeps,
    own_cells,
    own_max_strain,
    project_displaced,
    to_world,
)
from tetcontact.stepping.rigid_body import BALANCE_ACCEPT, RigidPart
from tetcontact.stepping.state_io import Count, Layout, Part, Saved, is_set, restore, save
from tetcontact.stepping.tangential import FRICTION_STATE

__all__ = ["BALANCE_ACCEPT", "STATE", "FrictionlessOptions", "FrictionlessStepper"]

#: The saved state (``stepping/state_io.py``): the iterate, the run totals, a moving
#: target's coordinates and resultant, the friction state (the Coulomb extension).
STATE = Layout(
    (Saved("u"), Saved("active", dtype=bool), Saved("p"), Saved("normal"), Saved("lam")),
    (Count("substeps_total"), Count("contact_iterations_total"), Count("frozen_total")),
    (Part(is_set("rigid"), Layout((Saved("rigid_q", "q"),
                                   Saved("rigid_resultant", "resultant")))),
     Part(is_set("fric"), FRICTION_STATE, attr="fric")))

@dataclass(frozen=True)
class FrictionlessOptions:
    """Options of formulation ``"frictionless"``.

    Attributes:
        max_active_set_iterations: Active-set iterations per step before ``RunFailure``
            (with friction: per outer iteration of the Tresca fixed point).
        friction: Coulomb coefficient mu >= 0 (``run.friction``); 0 is the frictionless
            path exactly (the registry runs a friction coefficient above 0 with
            :class:`~tetcontact.stepping.coulomb.FrictionalStepper`, which extends
            this one).
    """

    max_active_set_iterations: int = 50
    friction: float = 0.0


class FrictionlessStepper(active_set.NodeToSurface):
    """Frictionless contact step by step (the :class:`~tetcontact.stepping.base.Stepper`
    protocol, as ``PaperStepper``).

    Args:
        context: Source, material, target, driven DOFs and velocities [m/s]
            (``u_d(t) = t v``), dt [s], solver backend name (``"auto"``), timers; its
            ``translation`` is not used (the trial motion is the contact-free solve).
        options: :class:`FrictionlessOptions`.
    """

    def __init__(self, context: StepperContext, options: FrictionlessOptions | None = None):
        options = options or FrictionlessOptions()
        material, solver = context.material, context.solver
        self._set_up_contact(context)
        self.material = material
        self.max_iter = int(options.max_active_set_iterations)
        self.mu = float(options.friction)
        if self.mu > 0.0 and not self.takes_friction:
            raise ValueError("FrictionlessStepper has no tangential law: a friction "
                             "coefficient runs with stepping.coulomb.FrictionalStepper "
                             "(the registry picks it)")
        mesh = self.source.mesh
        # a distributed run: K of this rank's elements only (its part of the sum)
        self.share = context.share
        cells = mesh.cells if self.share is None else mesh.cells[self.share.elements]
        with self.timers.phase("assembly"):
            self.K = StiffnessAssembler(cells, self.n).assemble(self.X, material)
        del cells
        self._diag: np.ndarray | None = None
        self.requested = solver
        self.backend_name = choose_backend(3 * self.n) if solver == "auto" else solver
        # the rigid-body modes of X and (tet10) the corner-node interpolation of the AMG
        # p-multigrid level, which the solver rotates into the nodal frames of each solve
        self.solver = DirichletSolver(
            self.X, self.backend_name,
            cells=mesh.cells if self.backend_name == "amg" else None, share=self.share)
        self._free: ContactFreeMotion | None = None  # the step-size rule's trial motion
        self._kr: tuple[np.ndarray, sp.csr_matrix] | None = None  # (R.data, R^T K R), _solve
        self._rotate = FrameRotation(digest=self.share is not None)  # R^T K R
        # state
        self.u = np.zeros(3 * self.n)
        self.active = np.zeros(self.n, dtype=bool)
        self.p = np.zeros((self.n, 3))
        self.normal = np.zeros((self.n, 3))
        self.lam = np.zeros(self.n)
        self.step = 0
        self.time = 0.0
        self.substeps_total = 0
        self.contact_iterations_total = 0
        self.frozen_total = 0
        self.frozen = 0  # nodes frozen active by the ping-pong guard in the last step
        self.relaxed = False  # last step accepted by the relaxed faceted-target criterion
        self.relaxed_total = 0  # steps so accepted
        self.last_geometric_residual = 0.0
        # the tangential history, set by the Coulomb extension (stepping/coulomb.py)
        self.fric = None
        self.outer = 0  # outer (Tresca) iterations of the last step
        # a moving or load-controlled target (stepping/rigid_body.py): its coordinates q
        # and placement; p and normal are then in its body frame. None: held fixed
        self.rigid = None if context.rigid is None else RigidPart(context.rigid,
                                                                  context.rigid_name)
        self.q = np.zeros(6)
        self.resultant = np.zeros(6)  # contact force and moment on the rigid body
        self._pl = None  # the placement the projections are made at (None: fixed)

    #: The registry name written into the saved state.
    name = "frictionless"
    #: Whether the class has a tangential law (the Coulomb extension).
    takes_friction = False

    # ------------------------------------------------------------------ state (resume)
    def state(self) -> StepperState:
        return save(self, self.name, STATE)

    def load_state(self, s: StepperState) -> None:
        restore(self, s, self.name, STATE)

    def reset_solver_state(self) -> None:
        """Drop the backend (its AMG hierarchy) before a step; every sub-step also starts
        from a fresh one (``_solve_at``), and the cached contact-free motion depends only
        on K and the driven velocities, so a step depends only on the saved state."""
        self._new_backend()

    # ------------------------------------------------------------------ pieces
    def stiffness_diagonal(self) -> np.ndarray:
        """The diagonal of the whole K [N/m] ``(3n,)`` (summed over the ranks of a
        distributed run, whose K is this rank's part)."""
        if self._diag is None:
            d = self.K.diagonal()
            self._diag = d if self.share is None else self.share.sum(d)
        return self._diag

    def _project(self, nodes: np.ndarray, u: np.ndarray, exact: np.ndarray | None = None):
        """The closest points of ``nodes`` displaced by ``u`` on the target; ``exact``
        (``(k,)`` bool, the active ones): a search's projection, the nodes certainly
        farther out than ``pen_tol`` bounded (``common.project_nodes``)."""
        return project_displaced(self.share, self.target, self.X, nodes, u, self._pl,
                                 self.timers, exact,
                                 None if exact is None else self.pen_tol)

    def _body(self, x: np.ndarray, pl=None) -> np.ndarray:
        """Positions ``(k, 3)`` [m] in the target's frame at placement ``pl`` (default
        ``_pl``; a fixed target: ``x`` itself)."""
        pl = self._pl if pl is None else pl
        return x if pl is None else pl.to_body(x)

    def _world(self, p: np.ndarray, normal: np.ndarray, pl=None
               ) -> tuple[np.ndarray, np.ndarray]:
        """``common.to_world`` at placement ``pl`` (default ``_pl``)."""
        return to_world(self._pl if pl is None else pl, p, normal)

    def _solve(self, R: sp.csr_matrix, fixed: np.ndarray, vals: np.ndarray, x0: np.ndarray,
               forces: np.ndarray | None = None, extra: sp.spmatrix | None = None,
               rtol: float | None = None, solver: DirichletSolver | None = None):
        """Solve in the nodal frames R (``u = R u'``); ``fixed``, ``vals``, ``x0``, the
        nodal ``forces`` [N] and the stiffness ``extra`` [N/m] added to R^T K R
        (friction's slip nodes, in the nodes' diagonal blocks; None: none) and the result
        are in the rotated DOFs; ``rtol``: the CG tolerance of this solve (None: the
        backend's); ``solver``: another than the contact solves' (the contact-free solves')."""
        cached = self._kr
        if cached is not None and np.array_equal(cached[0], R.data):
            Kr = cached[1]  # the same frames as the last solve: the same R^T K R
        else:
            Kr = self._rotate(self.K, R)
            self._kr = (R.data.copy(), Kr)
        if self.share is not None and self.share.rank != 0:
            extra = None  # a distributed run: counted once in the sum
        try:
            with self.timers.phase("solve"):
                return (solver or self.solver).solve(
                    Kr, fixed, vals, x0=x0, hints=SolverHints(nodal_frames=R, rtol=rtol),
                    forces=forces, extra=extra)
        except RigidMotionFree as exc:
            raise active_set.rigid_motion_error(self.step + 1, exc.rank) from None

    def _new_backend(self) -> None:
        """A fresh backend each step, so that a resumed run repeats the same arithmetic."""
        self.solver.reset(backend=True)

    # ------------------------------------------------------------------ the step
    def _free_motion(self) -> ContactFreeMotion:
        """The contact-free motion of the driven increments (``common.ContactFreeMotion``):
        K w = 0 on the free DOFs with the driven DOFs at their increment; K never
        changes, so each motion pattern is solved once (free nodes included)."""
        if self._free is None or self._free.driven is not self.driven:

            def solve(vals: np.ndarray) -> np.ndarray:
                self._new_backend()
                res = self._solve(normal_rotation(self.n, np.zeros(0, np.int64),
                                                  np.zeros((0, 3))),
                                  self.driven.dofs, vals, np.zeros(3 * self.n))
                return res.u.reshape(-1, 3)

            self._free = ContactFreeMotion(self.driven, solve)
        return self._free

    def n_substeps(self, t: float) -> int:
        """Sub-steps from the current state to time ``t`` [s] by the step-size rule: no
        surface node that can reach the target moves more than half the target's
        thickness per sub-step in the contact-free trial (docs/method.md); one
        sub-step for a loaded body that only the contact holds (no such trial)."""
        if not self.has_free_motion:
            return 1
        surf = self.source.surface_nodes
        x = self.X[surf] + self.u.reshape(-1, 3)[surf]
        motion = self._free_motion().increment(self.time, t)[surf]
        if self.rigid is not None:
            # the motion relative to the target, in its frame: the start at the current
            # placement, the end at the placement of t (load-controlled components as now)
            start = self.rigid.placement(self.q).to_body(x)
            end = self.rigid.placement(self.rigid.q_at(t, self.q)).to_body(x + motion)
            x, motion = start, end - start
        return count_substeps(x, motion, self.target, False, self.step + 1)

    def _solve_substep(self, t: float) -> tuple[float, int, int]:
        """Solve the (sub-)step ending at time ``t`` [s]: (solve seconds, active-set
        iterations, outer iterations: 0 here; the Coulomb extension iterates its slip
        bound around this active set)."""
        s, it = self._solve_at(t)
        return s, it, 0

    def advance(self) -> StepResult:
        """Solve the contact problem at t = (step + 1) dt.

        When the step-size rule asks, through sub-steps at equally spaced times from the
        current state's time; only the last is reported."""
        t = (self.step + 1) * self.dt
        t0 = self.time
        nsub = self.n_substeps(t)
        solve_s, iters, frozen, relaxed, outer = 0.0, 0, 0, False, 0
        self.certificate = None
        for k in range(1, nsub + 1):
            tk = t if k == nsub else t0 + (t - t0) * k / nsub
            s, it, o = self._solve_substep(tk)
            outer += o
            solve_s += s
            iters += it
            frozen += self.frozen
            relaxed = relaxed or self.relaxed
        if self.fric is not None:
            self.outer = outer
            self.fric.outer = np.append(self.fric.outer, outer)
        self.step += 1
        self.time = t
        self.substeps_total += nsub
        self.contact_iterations_total += iters
        self.frozen = frozen
        self.frozen_total += frozen
        self.relaxed = relaxed
        self.relaxed_total += int(relaxed)
        return self._result(solve_s, iters, nsub)

    def _check_path(self, active: np.ndarray, u: np.ndarray, x_start: np.ndarray) -> None:
        """The end of a (sub-)step at ``u`` [m] ``(3n,)`` with the active set ``active``
        ``(n,)``: no free candidate passed through the target on its way from ``x_start``
        [m] ``(n, 3)`` (in a moving target's body frame), and no element inverted.

        Raises:
            RunFailure: one did (``common.check_passed_through``, ``check_inversion``).
        """
        free = self.candidates[~active[self.candidates]]
        x_end = self.X[free] + u.reshape(-1, 3)[free]
        check_passed_through(self.target, x_start[free], self._body(x_end), free,
                             self.step + 1, self.pen_tol)
        check_inversion(self.X + u.reshape(-1, 3), self.source.mesh.cells, self.step + 1,
                        self.share)

    def _solve_at(self, t: float) -> tuple[float, int]:
        """Active-set solve at time ``t`` [s] from the current state, which it replaces;
        returns (solve seconds, iterations)."""
        self._new_backend()
        x_start = self.X + self.u.reshape(-1, 3)
        d_dofs = self.driven.dofs
        d_vals = self.driven.displacement(t)
        active = self.active.copy()
        p, normal = self.p.copy(), self.normal.copy()
        flips = np.zeros(self.n, dtype=np.int64)
        frozen = np.zeros(self.n, dtype=bool)
        u = self.u
        solve_s = 0.0
        geo_res = 0.0
        cand = self.candidates
        f_ext = self.external_force(t)
        self.seed_touching(active, p, normal, u)
        rb = self.rigid
        if rb is not None:
            pl_start = rb.placement(self.q)
            q = rb.q_at(t, self.q)
            loads = rb.motion.loads(t)
            self._pl = rb.placement(q)
            x_start_b = pl_start.to_body(x_start)  # where the step starts, relative to it
        for it in range(1, self.max_iter + 1):
            nodes = np.flatnonzero(active)
            if rb is not None and rb.loaded.size and not nodes.size:
                # no contact: nothing holds the body; its force moves it to the first one
                q = rb.move_to_contact(self.target, q, loads,
                                       self.X[cand] + u.reshape(-1, 3)[cand], self.pen_tol,
                                       self.step + 1, t)
                self._pl = rb.placement(q)
            pw, nw = self._world(p[nodes], normal[nodes])
            R = normal_rotation(self.n, nodes, nw)
            c_vals = np.einsum("ij,ij->i", nw, pw - self.X[nodes])
            fixed = np.concatenate([d_dofs, 3 * nodes])
            vals = np.concatenate([d_vals, c_vals])
            res = self._solve(R, fixed, vals, R.T @ u,
                              forces=None if f_ext is None else R.T @ f_ext)
            solve_s += res.seconds
            u = R @ res.u
            lam = np.zeros(self.n)
            lam[nodes] = res.reactions[d_dofs.size:]
            moved = False
            solved_pl = self._pl  # the placement whose normals this solve enforced
            if rb is not None and rb.loaded.size and nodes.size:
                s_, u, lam, q, moved = self._balance(R, fixed, d_vals, nodes, nw, pw, u, lam, q,
                                                     loads, t)
                solve_s += s_
            # state of every candidate at the new position
            proj = self._project(cand, u, exact=active[cand])
            gap = proj.signed_distance
            # the normals this solve enforced: its equilibrium, which the certificate
            # checks, is theirs (a node re-projected onto the next facet gets another)
            solved = normal.copy()
            change = active_set.update_normal_set(cand, active, lam, frozen, proj, p, normal,
                                                  self.pen_tol, self.h, it)
            release, add, geo_res = change.release, change.add, change.geo_res
            # a load-controlled body that moved in this solve is placed again: its active
            # nodes' closest points and normals are those of the new placement; and its
            # balance is checked with the moment arms of the new closest points (the
            # solve took those of the last projection, and the nodes slid since)
            if rb is not None and rb.loaded.size and change.settled and not moved:
                moved = not self._balanced(q, lam[:, None] * solved_pl.rotate(solved), active,
                                           p, loads, u)
            if change.settled and not moved:
                break
            active_set.apply_set_change(change, cand, proj, active, p, normal, flips, frozen,
                                        x_start if rb is None else x_start_b,
                                        self._body(self.X + u.reshape(-1, 3)), self.target,
                                        self.step + 1)
        else:
            pen = float(max(0.0, -gap.min())) if gap.size else 0.0
            raise RunFailure(
                f"frictionless active set did not converge at step {self.step + 1} "
                f"(t = {t:g} s) after {self.max_iter} iterations: {add.size} node(s) still "
                f"penetrating (max {pen:.3g} m), {release.size} pulling, active-node gap "
                f"{geo_res:.3g} m; raise run.max_active_set_iterations or use smaller steps")
        if self.share is not None:  # PETSc's matrix and hierarchy freed before the checks
            self.solver.reset()
        self._check_path(active, u, x_start if rb is None else x_start_b)
        if rb is None:
            self.certify(u, active, lam, solved, gap, external=f_ext)
        else:
            nw = solved_pl.rotate(solved)
            self.certify(u, active, lam, nw, gap, external=f_ext)
            # the resultant on the body where it ends, about its reference point there
            self._certify_body(q, lam[:, None] * nw, active, self._pl.to_world(p), self._pl,
                               loads, u)
        self.u, self.active, self.p, self.normal, self.lam = u, active, p, normal, lam
        self.time = t
        self.frozen = int(frozen.sum())
        self.relaxed = bool(change.relaxed)
        self.last_geometric_residual = geo_res
        return solve_s, it

    def _balance(self, R: sp.csr_matrix, fixed: np.ndarray, d_vals: np.ndarray,
                 nodes: np.ndarray, nw: np.ndarray, pw: np.ndarray, u: np.ndarray,
                 lam: np.ndarray, q: np.ndarray, loads: np.ndarray, t: float):
        """The load-controlled components by condensation (stepping/rigid_body.py): one
        solve per component with a unit increment, dq from the body's balance, and the
        solve's u and lambda moved by it; the placement ``_pl`` follows. Returns (solve
        seconds, u, lambda, q, whether the body moved by more than ``pen_tol``; a rotation
        at the distance of the farthest active node)."""
        rb = self.rigid
        pl = self._pl
        seconds = 0.0
        f0 = lam[nodes, None] * nw
        R0 = rb.resultant(f0, pw, pl)[rb.loaded]
        S = np.zeros((rb.loaded.size, rb.loaded.size))
        du = []
        dlam = []
        for j, k in enumerate(rb.loaded):
            vals = np.concatenate([np.zeros_like(d_vals), rb.unit_values(k, nw, pw, pl)])
            res = self._solve(R, fixed, vals, np.zeros(3 * self.n))
            seconds += res.seconds
            lk = res.reactions[d_vals.size:]
            S[:, j] = rb.resultant(lk[:, None] * nw, pw, pl)[rb.loaded]
            du.append(R @ res.u)
            dlam.append(lk)
        dq = rb.increment(S, -(loads + R0), self.step + 1, t)
        u = u + np.column_stack(du) @ dq
        lam = lam.copy()
        lam[nodes] += np.column_stack(dlam) @ dq
        q = q.copy()
        q[rb.loaded] += dq
        self._pl = rb.placement(q)
        arm = float(np.linalg.norm(pw - pl.point, axis=1).max())
        lengths = np.where(rb.loaded < 3, 1.0, arm)
        return seconds, u, lam, q, bool(np.abs(dq * lengths).max() > self.pen_tol)

    def _balanced(self, q: np.ndarray, f: np.ndarray, active: np.ndarray, p: np.ndarray,
                  loads: np.ndarray, u: np.ndarray) -> bool:
        """Whether the nodal forces ``f`` ``(n, 3)`` [N] at the active nodes' closest
        points ``p`` (body frame) balance the load at the placement of ``q`` to
        :data:`BALANCE_ACCEPT` (``RigidPart.balance_residual``)."""
        rb = self.rigid
        pl = rb.placement(q)
        a = np.flatnonzero(active)
        resultant = rb.resultant(f[a], pl.to_world(p[a]), pl)
        floor = force_floor(self.stiffness_diagonal(), u)
        return rb.balance_residual(resultant, loads, floor) <= BALANCE_ACCEPT

    def _certify_body(self, q: np.ndarray, f: np.ndarray, active: np.ndarray,
                      pw: np.ndarray, pl, loads: np.ndarray, u: np.ndarray) -> None:
        """The rigid body's coordinates and contact resultant (on the body) after the
        sub-step; its balance residual joins the certificate's equilibrium residual."""
        rb = self.rigid
        a = np.flatnonzero(active)
        self.q = q
        self.resultant = rb.resultant(f[a], pw[a], pl)
        floor = force_floor(self.stiffness_diagonal(), u)
        res = rb.balance_residual(self.resultant, loads, floor)
        if res > self.certificate.residual:
            self.certificate = dataclasses.replace(self.certificate, residual=res)

    def certify(self, u: np.ndarray, active: np.ndarray, lam: np.ndarray,
                normal: np.ndarray, gap: np.ndarray, external: np.ndarray | None = None,
                **friction) -> None:
        """The accepted sub-step's certificate (``stepping/certificate.py``) into
        ``self.certificate`` (the worst of the step); ``gap`` ``(c,)`` [m] of the
        candidates at ``u``; ``external``: the surface loads' nodal forces [N] ``(3n,)``
        (None: none); ``friction``: ``certify_nodal``'s friction arguments."""
        f_int = self.K @ u if self.share is None else self.share.sum(self.K @ u)
        if external is not None:
            f_int = f_int - external
        cert = certify_nodal(f_int, self.driven.dofs, lam, normal, active, gap,
                             force_floor(self.stiffness_diagonal(), u), **friction)
        self.certificate = cert.worst(self.certificate)

    def _contact_area(self, x: np.ndarray) -> float:
        """Area [m^2] of the source surface triangles in contact (:func:`active_facet_area`)."""
        return active_facet_area(x, self.faces, self.active)

    def _result(self, solve_s: float, iters: int, nsub: int = 1) -> StepResult:
        U = self.u.reshape(-1, 3)
        x = self.X + U
        normal = self.normal
        rigid = None
        if self.rigid is not None:
            self._pl = self.rigid.placement(self.q)
            normal = self._pl.rotate(self.normal)
            rigid = self.rigid.step_record(self.q, self.resultant)
        cf = self.lam[:, None] * normal
        if self.fric is not None:
            cf = cf + self.fric.tangential
        cf[~self.active] = 0.0
        # a distributed run: the stresses of this rank's own elements only
        cells = own_cells(self.share, self.source.mesh.cells)
        stress = element_stresses(element_strains(self.X, cells, self.u), self.material)
        gap, fixed, depth = active_set.surface_gaps(self.body, self._project, self.u, self.step,
                                                     ", or use formulation 'paper'")
        areas = tributary_areas(self.X, self.faces, normal)
        pressure = nodal_pressure(np.where(self.active, self.lam, 0.0), areas, self.faces)
        extra = {"contact_pressure": pressure, "gap": gap}
        if self.fric is not None:
            extra |= {"contact_traction": nodal_traction(cf, areas, self.faces),
                      "stick": (self.fric.stick & self.active).astype(np.int8),
                      "slip": self.fric.slip.copy()}
        return StepResult(
            step=self.step,
            time=self.time,
            points=x,
            displacement=U.copy(),
            contact=self.active.copy(),
            contact_force=cf,
            von_mises=von_mises(stress),
            force=cf.sum(axis=0),
            max_penetration=depth,
            contact_area=self._contact_area(x),
            solve_seconds=solve_s,
            substeps=nsub,
            iterations=iters,
            driven_penetration=float(fixed.max()) if fixed.size else 0.0,
            driven_penetrating=int((fixed > self.pen_tol).sum()),
            extra_point_data=extra,
            certificate=self.certificate,
            rigid=rigid,
            cells=None if self.share is None else self.share.elements,
            max_strain=own_max_strain(self.share, self.X, self.source.mesh.cells, U),
        )
