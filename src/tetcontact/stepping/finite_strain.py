"""Finite-strain frictionless contact against a rigid target: Newton's method with a
semi-smooth active set, a backtracking line search and load-step control.

Formulation ``"frictionless"`` with a material that is not linear (``MaterialModel.
is_linear`` false, e.g. ``"neo-hookean"``; ``stepping/registry.py`` picks this stepper).
Total Lagrangian: unknowns are the displacements u [m] ``(3n,)`` from the reference
configuration X; the residual and its Jacobian are (``fem/total_lagrangian.py``)

    R(u) = f_int(u) - f_ext(u, t),    K_T(u) = d f_int / du - d f_ext / du,

f_ext the surface loads (``model.BodyLoad``, ``fem/loads.py``): a traction is a dead load
(its nodal forces on the reference faces, at time t); a pressure follows the deformed
face, f_a = -p integral N_a n da on the current facets, with the load stiffness
K_p = d f_ext / du (``pressure_load_stiffness``), which is not symmetric. The tangent
K_T = K_mat - K_p is then solved as the symmetric part K_mat - sym(K_p), factored by the
backend, preconditioning GMRES on the whole (``DirichletSolver.solve(unsymmetric=...)``).

Constraints at every Newton iterate u^k, on the increment du (``u^{k+1} = u^k + a du``):

- driven DOFs: du_d = t v_d - u^k_d (the step's prescribed values, reached at the first
  full iterate);
- active contact nodes i (candidates: boundary nodes without a driven DOF): in the nodal
  frame (n_i, t1, t2) of the target's outward normal n_i at the closest point p_i of the
  iterate's position x_i = X_i + u^k_i, du_n = -g_i with g_i = (x_i - p_i) . n_i, the
  tangential components free (frictionless). The normal DOF is an ordinary Dirichlet DOF
  of ``DirichletSolver`` (as in ``stepping/frictionless.py``), solved with
  ``K_T' du' = -R'`` (``rhs``); its reaction is the node's contact force lambda_i
  (pushing = positive).

A correction on which CG breaks down (K_T not positive definite: compressive stress, or
an iterate far from equilibrium) is solved by SuperLU instead (``_solve_indefinite``).

One semi-smooth loop: at every iterate the closest points and normals are recomputed, the
active set loses the nodes whose lambda_i < 0 (below -1e-10 of the largest |lambda|) and
gains the inactive nodes deeper than the tolerance (1e-6 h): the contact core's rule
(``active_set.decide_set``; without friction no ping-pong guard), and the Newton step is
taken. A step is converged when, at the
same iterate, the active set did not change, no node penetrates, the constraints hold
(|g_i| and the driven mismatch <= 1e-6 h) and

    ||R_free||_2 <= RESIDUAL_RTOL * max(||f_int||_2, mu h^2)      (RESIDUAL_RTOL = 1e-10)
    ||a du||_inf <= INCREMENT_RTOL * h                              (INCREMENT_RTOL = 1e-8)

(R_free: the residual in the nodal frames at the DOFs that are not constrained; mu h^2 a
force scale for a body without load; h the mean edge length).

Line search: the full step a = 1 first; an iterate with det F <= 0 at any quadrature
point is rejected and a halved; once the constraints are met (zero prescribed increments,
active set unchanged) a is also halved until ||R_free|| decreases (Armijo, 1e-4). At most
``LINE_SEARCH_HALVINGS`` halvings, else the Newton solve fails.

Predictor: a sub-step's first iterate is the current displacement carried on at the last
converged sub-step's rate, u^0 = u_n + h_s (u_n - u_{n-1}) / h_{n-1}, when what the
sub-step prescribes (the driven DOFs, a moving target's prescribed coordinates, the
surface loads) moves at the last sub-step's rate (``PREDICT_RTOL``); else (the first
sub-step, a table's kink, a load-controlled target, whose coordinates are unknowns) and
when u^0 inverts an element, u^0 = u_n (docs/performance.md has what it saves). The
friction extension starts from u_n (its slip bound's outer iterations set its count).

Load-step control: a step from t_k to t_{k+1} = (k + 1) dt is done in sub-steps of
length h_s <= dt (also bounded by the contact step-size rule of the frictionless
formulation on the contact-free motion); a failed sub-step (no convergence in
``max_newton_iterations``, a line search that found no acceptable iterate, det F <= 0,
an inverted element) is undone and retried with h_s / 2, at most ``max_cutbacks``
halvings below dt (then ``RunFailure``: exit 3, the completed steps kept); after a
sub-step that converged in at most ``FAST_ITERATIONS`` iterations h_s doubles (at most
dt). Output times are the scenario's. h_s is part of the saved state (bitwise resume).

A distributed run (``StepperContext.share``, mpirun): the Total-Lagrangian operator is
built on this rank's own cells, so f_int and K_T are its parts; f_int is summed over the
ranks before the residual (the same vector on every rank), K_T's part goes to the
solver (``DirichletSolver(share=...)``: ``factor_sum``) and a whole matrix every rank
holds (friction's slip block) joins rank 0's part only. A det F <= 0 in any rank's cells
is raised on every rank (``common.raise_inverted_anywhere``), and the norms of the
convergence test and the line search are the ranks' largest (exact), so every rank
takes the same Newton, line-search, cut-back and active-set decisions; the per-cell
output is of its own cells (``StepResult.cells``). Two cases stay whole on every rank:
a follower pressure (its unsymmetric tangent is solved by GMRES on one matrix: the
stepper then ignores the share) and the direct fallback (``_solve_indefinite``: the
ranks' tangent parts summed).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tetcontact.errors import RunFailure
from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.loads import pressure_load_stiffness, surface_pressure_forces
from tetcontact.fem.surface import (
    active_facet_area,
    nodal_pressure,
    nodal_traction,
    tributary_areas,
)
from tetcontact.fem.total_lagrangian import InvertedIterate, TotalLagrangian
from tetcontact.model.load import PRESSURE, TRACTION
from tetcontact.solve.base import SingularSystemError, choose_backend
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
    project_displaced,
    raise_inverted_anywhere,
    to_world,
)
from tetcontact.stepping.rigid_body import BALANCE_ACCEPT, RigidPart
from tetcontact.stepping.state_io import Count, Layout, Part, Saved, is_set, restore, save, scalar
from tetcontact.stepping.tangential import FRICTION_STATE

__all__ = ["FiniteStrainOptions", "FiniteStrainStepper", "NewtonFailure", "RESIDUAL_RTOL",
           "INCREMENT_RTOL", "FAST_ITERATIONS", "LINE_SEARCH_HALVINGS", "STATE", "SUB_STEP",
           "cut_back"]

RESIDUAL_RTOL = 1e-10
INCREMENT_RTOL = 1e-8
#: A sub-step converged in at most this many Newton iterations lets h_s double.
FAST_ITERATIONS = 5
LINE_SEARCH_HALVINGS = 12
#: Backends that solve by CG (they need a positive definite tangent).
ITERATIVE_BACKENDS = frozenset({"amg", "petsc"})
#: The loosest relative CG tolerance of a settled Newton correction (inexact Newton).
LINEAR_RTOL_MAX = 1e-3
#: The relative CG tolerance of a correction taken while the contact set, the
#: constraints' values or the stick/slip sets still change (inexact Newton; the loose
#: solves of the active-set searches; docs/performance.md).
UNSETTLED_RTOL = active_set.LOOSE_RTOL
#: The predictor needs the prescribed data's rate equal to the last sub-step's within
#: this (relative to its largest component): a constant-velocity or linear-table segment.
PREDICT_RTOL = 1e-9


class NewtonFailure(ArithmeticError):
    """A sub-step's Newton solve failed (the sub-step is cut back)."""


@dataclass(frozen=True)
class FiniteStrainOptions:
    """Options of the finite-strain stepper (``run`` keys of the same names).

    Attributes:
        max_newton_iterations: Newton iterations per sub-step before it is cut back.
        max_cutbacks: Halvings of dt allowed within one step (h_s >= dt / 2^N).
        friction: Coulomb coefficient mu >= 0 (``run.friction``); the registry runs a
            coefficient above 0 with :class:`~tetcontact.stepping.finite_friction.
            FiniteStrainFrictionalStepper`, which extends this one (this one refuses it).
    """

    max_newton_iterations: int = 30
    max_cutbacks: int = 6
    friction: float = 0.0


@dataclass
class _Iterate:
    u: np.ndarray
    active: np.ndarray
    p: np.ndarray  # closest points and normals: a moving target's in its body frame
    normal: np.ndarray
    lam: np.ndarray
    q: np.ndarray | None = None  # the rigid body's coordinates (None: held fixed)


#: The saved sub-step h_s [s] of a finite-strain body (this stepper's, a mortar system's).
SUB_STEP = scalar("h_sub")

#: The saved state (``stepping/state_io.py``): the iterate, the sub-step, the run
#: totals, a moving target's coordinates and resultant, the friction state.
STATE = Layout(
    (Saved("u", "state_.u"), Saved("active", "state_.active", bool),
     Saved("p", "state_.p"), Saved("normal", "state_.normal"), Saved("lam", "state_.lam"),
     SUB_STEP,
     # marks a finite-strain state (read by nothing)
     Saved("finite_strain", get=lambda _: np.array([1]), put=lambda *_: None),
     # the predictor's rate (an older state lacks it: no prediction at its first sub-step)
     Saved("u_rate", required=False), Saved("drive_rate", required=False)),
    (Count("substeps_total"), Count("contact_iterations_total"), Count("cutbacks_total")),
    (Part(is_set("rigid"), Layout((Saved("rigid_q", "state_.q"),
                                   Saved("rigid_resultant", "resultant")))),
     Part(is_set("fric"), FRICTION_STATE, attr="fric")))


def cut_back(exc: Exception, what: str, h: float, h_min: float, t_try: float,
             max_cutbacks: int, dt: float) -> float:
    """The cut-back rule of a sub-step of ``h`` [s] to ``t_try`` [s] that failed with
    ``exc`` (``NewtonFailure``, ``InvertedIterate`` or an inversion's ``RunFailure``): the
    next sub-step, h / 2 [s].

    Raises:
        RunFailure: ``exc`` itself when it is another ``RunFailure`` (no cut-back helps);
            h / 2 below ``h_min`` [s] (``max_cutbacks`` halvings of ``dt`` [s]), naming
            ``what`` (the step and its time).
    """
    if isinstance(exc, RunFailure) and "inverted" not in str(exc):
        raise exc
    if 0.5 * h < h_min * (1.0 - 1e-12):
        raise RunFailure(
            f"{what} could not be completed: at t = {t_try:g} s with a sub-step of "
            f"{h:.4g} s ({max_cutbacks} halvings of dt = {dt:g} s) {exc}; raise "
            "run.max_cutbacks or run.max_newton_iterations, or use a smaller run.dt"
        ) from None
    return 0.5 * h


class FiniteStrainStepper(active_set.NodeToSurface):
    """Finite-strain frictionless contact step by step (the ``Stepper`` protocol).

    Args:
        context: Source, material (not linear), target, driven DOFs and velocities
            [m/s] (``u_d(t) = t v``), dt [s], solver backend, timers.
        options: :class:`FiniteStrainOptions`.
    """

    formulation = "frictionless"
    #: Whether the class has a tangential law (the Coulomb extension).
    takes_friction = False

    def __init__(self, context: StepperContext, options: FiniteStrainOptions | None = None):
        options = options or FiniteStrainOptions()
        self._set_up_contact(context)
        self.material = context.material
        self.max_newton = int(options.max_newton_iterations)
        self.max_cutbacks = int(options.max_cutbacks)
        self.mu = float(options.friction)
        if self.mu > 0.0 and not self.takes_friction:
            raise ValueError("FiniteStrainStepper has no tangential law: a friction "
                             "coefficient runs with stepping.finite_friction."
                             "FiniteStrainFrictionalStepper (the registry picks it)")
        mesh = self.source.mesh
        lame = getattr(self.material, "lame", None)
        self.shear_modulus = float(lame()[1]) if lame is not None else float(
            self.material.tangent(np.eye(3))[0, 1, 0, 1])
        # a distributed run: this rank's own cells (module text); follower pressures'
        # unsymmetric tangent is solved whole (GMRES on one matrix): every cell then
        self.share = context.share
        if self.share is not None and self.load is not None and any(
                e.kind == PRESSURE for e in self.load.entries):
            self.share = None
        cells = own_cells(self.share, mesh.cells)
        with self.timers.phase("assembly"):
            self.tl = TotalLagrangian(self.X, cells, self.material,
                                      StiffnessAssembler(cells, self.n))
        self.backend_name = (choose_backend(3 * self.n) if context.solver == "auto"
                             else context.solver)
        self.solver = DirichletSolver(
            self.X, self.backend_name,
            cells=mesh.cells if self.backend_name == "amg" else None, share=self.share)
        self._lu: DirichletSolver | None = None  # direct fallback (_solve_indefinite)
        self._rotate = FrameRotation(digest=self.share is not None)  # R^T K R
        self.indefinite_solves = 0  # Newton corrections solved by it (not saved state)
        self._free: ContactFreeMotion | None = None  # the step-size rule's trial motion
        self._K0 = None  # the tangent at u = 0 (contact-free motions, friction's k_node)
        # the tangential history, set by the Coulomb extension (stepping/finite_friction.py)
        self.fric = None
        # a moving or load-controlled target (stepping/rigid_body.py): the iterates' closest
        # points and normals are then in its body frame, placed at ``_pl``. None: fixed
        self.rigid = None if context.rigid is None else RigidPart(context.rigid,
                                                                  context.rigid_name)
        self._pl = None
        self.resultant = np.zeros(6)  # contact force and moment on the rigid body
        # the load-controlled component the last condensation's slip bound cannot hold
        # (-1: none; _condense with friction)
        self.unheld_load = -1
        # state
        self.state_ = _Iterate(np.zeros(3 * self.n), np.zeros(self.n, bool),
                               np.zeros((self.n, 3)), np.zeros((self.n, 3)), np.zeros(self.n),
                               None if self.rigid is None else np.zeros(6))
        self.h_sub = self.dt
        self.sub_start = 0.0  # the time [s] the sub-step being solved starts from
        # the last converged sub-step's rates: du/dt [m/s] (3n,) and that of what it
        # prescribed (``_drive``): the next sub-step's predictor (module text)
        self.u_rate = np.zeros(3 * self.n)
        self.drive_rate = np.zeros(0)
        self.step = 0
        self.time = 0.0
        self.substeps_total = 0
        self.contact_iterations_total = 0  # Newton iterations
        self.cutbacks_total = 0
        self.last_residuals: list[float] = []  # ||R_free|| of the last sub-step's iterates
        # contact nodes that changed set at each of those iterates (added or released)
        self.last_set_changes: list[int] = []
        self.last_newton: list[int] = []  # Newton iterations of each sub-step of the step
        self.last_cutbacks = 0

    # ------------------------------------------------------------------ state (resume)
    def state(self) -> StepperState:
        return save(self, self.formulation, STATE)

    def load_state(self, st: StepperState) -> None:
        # a new iterate (its fields are put back one by one; the old may be held)
        self.state_ = dataclasses.replace(self.state_)
        restore(self, st, self.formulation, STATE)

    def reset_solver_state(self) -> None:
        """A fresh backend before every step: a step depends only on the saved state."""
        self.solver.reset(backend=True)

    # ------------------------------------------------------------------ pieces
    def _project(self, nodes: np.ndarray, u: np.ndarray, exact: np.ndarray | None = None):
        """The closest points of ``nodes`` displaced by ``u`` on the target (each rank
        its own nodes under mpirun, ``common.project_nodes``); ``exact`` (``(k,)`` bool,
        the active ones): a search's projection, the nodes certainly farther out than
        ``pen_tol`` bounded."""
        return project_displaced(self.share, self.target, self.X, nodes, u, self._pl,
                                 self.timers, exact,
                                 None if exact is None else self.pen_tol)

    def _world(self, p: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``common.to_world`` at ``_pl``."""
        return to_world(self._pl, p, normal)

    def _solve(self, K, R, fixed, vals, rhs, rtol=None, extra=None, forces=None, skew=None):
        """K_T' du' = rhs' with du'[fixed] = vals in the nodal frames R (u = R u');
        ``rtol`` the iterative backend's relative tolerance (None: its own, 1e-10);
        ``extra`` a stiffness [N/m] and ``forces`` nodal forces [N], both in the rotated
        DOFs, added to K_T' and rhs' (friction's slip nodes; None: none); ``skew``: the
        tangent's unsymmetric part (K_T = K + skew; None: K_T = K)."""
        Kr = self._rotate(K, R)
        # (a distributed solver sums the ranks' parts: the whole extra in rank 0's only)
        if self.solver.share is not None and self.share.rank != 0:
            extra = None
        Wr = None if skew is None else (R.T @ skew @ R).tocsr()
        rhs_r = R.T @ rhs if forces is None else R.T @ rhs + forces
        try:
            with self.timers.phase("solve"):
                return self.solver.solve(Kr, fixed, vals, forces=rhs_r,
                                         hints=SolverHints(nodal_frames=R, rtol=rtol),
                                         unsymmetric=Wr, extra=extra)
        except RigidMotionFree as exc:
            raise active_set.rigid_motion_error(self.step + 1, exc.rank) from None

    def _solve_indefinite(self, K, R, fixed, vals, rhs, it: int, exc: Exception,
                          extra=None, forces=None, skew=None):
        """The Newton correction by a direct LU solve after the iterative backend broke
        down (``_solve``'s arguments; ``it`` the Newton iteration, ``exc`` the breakdown).

        The rigid-body check has passed, so CG met a tangent that is not positive
        definite: compressive stress (near la = 0.5 a homogeneously compressed tet10
        block is a saddle point) or out-of-balance forces far from equilibrium soften the
        near-rigid modes that a few pinned DOFs hold. Newton needs only a non-singular
        K_T, which LU (SuperLU, pivoting) solves; a direct backend that fails as well
        cuts the sub-step back (NewtonFailure).
        """
        if self.backend_name not in ITERATIVE_BACKENDS:
            raise NewtonFailure(f"the tangent is singular at Newton iteration {it} ({exc})")
        if self._lu is None:
            self._lu = DirichletSolver(self.X, "superlu")
        if self.share is not None:
            # a distributed run's rare fallback: the whole tangent on every rank, solved
            # alike on each (the ranks' parts summed)
            K = self._summed(K)
        solver, self.solver = self.solver, self._lu
        try:
            self._lu.reset(backend=True)
            return self._solve(K, R, fixed, vals, rhs, extra=extra, forces=forces, skew=skew)
        except SingularSystemError as exc2:
            raise NewtonFailure(f"the tangent is singular at Newton iteration {it} "
                                f"({exc2})") from None
        finally:
            self.solver = solver
            self.indefinite_solves += 1

    def _summed(self, K):
        """The whole matrix ``(3n, 3n)`` from every rank's part ``K`` (a distributed
        run; collective), summed in rank order on every rank."""
        share = self.share
        if share.checkpoint is not None:
            share.checkpoint()
        total = None
        for part in share.comm.allgather(K.tocsr()):
            total = part if total is None else total + part
        return total.tocsr()

    def _agree(self, x: float) -> float:
        """The largest of the ranks' ``x`` (``x`` itself serially): a norm every rank
        decides by alike (exact; collective in a distributed run)."""
        return x if self.share is None else self.share.max(x)

    def _internal_force(self, u: np.ndarray) -> np.ndarray:
        """f_int(u) [N] ``(3n,)``; a distributed run: the ranks' own cells' parts summed
        (the same vector on every rank; collective).

        Raises:
            InvertedIterate: det F <= 0 at a quadrature point (of any rank's cells, on
                every rank)."""
        if self.share is None:
            return self.tl.internal_force(u)
        inverted, f = None, None
        try:
            f = self.tl.internal_force(u)
        except InvertedIterate as exc:
            inverted = InvertedIterate(int(self.share.elements[exc.element]), exc.count,
                                       exc.min_J)
        raise_inverted_anywhere(self.share, inverted)
        return self.share.sum(f)

    def set_thermal_stretch(self, nodal: np.ndarray | None) -> None:
        """The thermal expansion of the next solves: theta = 1 + alpha (T - T0) [-] at the
        nodes ``(n,)``, F = F_e theta I (``fem.total_lagrangian``; set by
        ``stepping/thermomechanics.py`` before each pass), or None: none. (This stepper's
        residual does not read ``thermal_force``: a linear body's thermal load.)"""
        self.tl.set_thermal_stretch(nodal)

    def tangent_at_rest(self):
        """K_T at u = 0 [N/m] ``(3n, 3n)`` (the small-strain stiffness without thermal
        expansion; computed once; a distributed run: this rank's part)."""
        if self._K0 is None:
            with self.timers.phase("assembly"):
                # isothermal: the same matrix whenever it is first needed (a resume)
                self._K0 = self.tl.tangent(np.zeros(3 * self.n), isothermal=True)
        return self._K0

    def _contact_free(self, vals: np.ndarray) -> np.ndarray:
        """Displacement ``(n, 3)`` [m] of the linearized body at X without contact, with
        the driven DOFs at ``vals`` [m] (for the contact step-size rule only)."""
        # solved with its own seed and the global generator restored after, so that the
        # steps' solves see the same random stream either way (pyamg draws from it;
        # bitwise resume)
        rng = np.random.get_state()  # noqa: NPY002
        np.random.seed(0)  # noqa: NPY002
        try:
            K0 = self.tangent_at_rest()
            R = normal_rotation(self.n, np.zeros(0, np.int64), np.zeros((0, 3)))
            self.solver.reset(backend=True)
            res = self._solve(K0, R, self.driven.dofs, vals, np.zeros(3 * self.n))
            self.solver.reset(backend=True)
        finally:
            np.random.set_state(rng)  # noqa: NPY002
        return res.u.reshape(-1, 3)

    def _residual(self, u: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(R, f_int)`` [N] ``(3n,)`` at ``u`` [m] and time ``t`` [s]: R = f_int - f_ext
        with the traction's dead forces and the pressures on the current facets (R is
        f_int itself without a load, the same arithmetic as before loads existed).

        Raises:
            InvertedIterate: det F <= 0 at a quadrature point."""
        with self.timers.phase("assembly"):
            f_int = self._internal_force(u)
        if self.load is None:
            return f_int, f_int
        r = f_int - self.load.forces(t, (TRACTION,))
        x = self.X + u.reshape(-1, 3)
        for faces, p in self.load.pressures(t):
            r = r - surface_pressure_forces(x, faces, p)
        return r, f_int

    def _load_tangent(self, u: np.ndarray, t: float):
        """The follower pressures' part of K_T, -d f_ext / du [N/m], split into its
        symmetric and skew parts ``(S, W)`` (csr ``(3n, 3n)``); None without pressures."""
        pressures = [] if self.load is None else self.load.pressures(t)
        if not pressures:
            return None
        x = self.X + u.reshape(-1, 3)
        Kp = sum(pressure_load_stiffness(x, faces, p) for faces, p in pressures)
        Kt = (-Kp).tocsr()
        return ((Kt + Kt.T) * 0.5).tocsr(), ((Kt - Kt.T) * 0.5).tocsr()

    def _free_motion(self) -> ContactFreeMotion:
        """The contact-free motion of the driven increments of the linearized body at X
        (``common.ContactFreeMotion``; for the contact step-size rule only; its solves
        made at the first step of a run or of a resume)."""
        if self._free is None or self._free.driven is not self.driven:
            self._free = ContactFreeMotion(self.driven, self._contact_free)
        return self._free

    def _geometric_substeps(self, t: float) -> int:
        if not self.has_free_motion:  # held by the contact alone: no contact-free trial
            return 1
        surf = self.source.surface_nodes
        x = self.X[surf] + self.state_.u.reshape(-1, 3)[surf]
        motion = self._free_motion().increment(self.time, t)[surf]
        rb = self.rigid
        if rb is not None:
            # the motion relative to the target, in its frame: the start at the current
            # placement, the end at the placement of t (load-controlled components as now)
            q = self.state_.q
            start = rb.placement(q).to_body(x)
            x, motion = start, rb.placement(rb.q_at(t, q)).to_body(x + motion) - start
        return count_substeps(x, motion, self.target, False, self.step + 1)

    # ------------------------------------------------------------------ the step
    def advance(self) -> StepResult:
        """Reach t = (step + 1) dt through sub-steps with cut-backs (module docstring)."""
        t_end = (self.step + 1) * self.dt
        h_geo = (t_end - self.time) / self._geometric_substeps(t_end)
        h_min = self.dt / 2.0 ** self.max_cutbacks
        newton: list[int] = []
        cutbacks, solve_s = 0, 0.0
        t = self.time
        self.certificate = None
        while t < t_end:
            h = min(self.h_sub, h_geo, t_end - t)
            t_try = t_end if t_end - (t + h) <= 1e-9 * self.dt else t + h
            self.sub_start = t
            try:
                new, its, secs = self._newton(t_try)
            except (NewtonFailure, InvertedIterate, RunFailure) as exc:
                cutbacks += 1
                self.h_sub = cut_back(exc, f"finite-strain step {self.step + 1} (t = "
                                      f"{t_end:g} s)", h, h_min, t_try, self.max_cutbacks,
                                      self.dt)
                continue
            solve_s += secs
            self.u_rate = (new.u - self.state_.u) / (t_try - t)
            self.drive_rate = (self._drive(t_try) - self._drive(t)) / (t_try - t)
            self.state_ = new
            t = t_try
            newton.append(its)
            if its <= FAST_ITERATIONS:
                self.h_sub = min(2.0 * self.h_sub, self.dt)
        self.step += 1
        self.time = t_end
        self.substeps_total += len(newton)
        self.contact_iterations_total += sum(newton)
        self.cutbacks_total += cutbacks
        self.last_newton, self.last_cutbacks = newton, cutbacks
        return self._result(solve_s, sum(newton), len(newton))

    def _newton(self, t: float) -> tuple[_Iterate, int, float]:
        """One sub-step to time ``t`` [s] from the current state: the new state, the
        Newton iterations and the solve seconds.

        Raises:
            NewtonFailure, InvertedIterate: the sub-step failed (to be cut back).
        """
        new, its, solve_s, f, gap = self._newton_loop(t, self.state_,
                                                      guess=self._predicted(t))
        self._accept(new, f, gap, t)
        return new, its, solve_s

    def _drive(self, t: float) -> np.ndarray:
        """What a sub-step prescribes at time ``t`` [s], flat: the driven DOFs' values [m],
        a moving target's prescribed coordinates [m, rad] and the surface loads [N]."""
        parts = [self.driven.displacement(t)]
        if self.rigid is not None:
            parts.append(self.rigid.motion.prescribed(t))
        if self.load is not None:
            parts.append(self.load.forces(t, (TRACTION,)))
            parts += [np.atleast_1d(np.asarray(p, float)) for _, p in self.load.pressures(t)]
        return np.concatenate(parts)

    def _predicted(self, t: float) -> np.ndarray | None:
        """The first iterate of a sub-step to ``t`` [s] (module text): the current
        displacement carried on at the last sub-step's rate ``u_rate`` when what the
        sub-step prescribes moves at the last one's rate; else (the first sub-step, a
        table's kink, a load-controlled target) None."""
        rb = self.rigid
        if (not self.u_rate.any() or self.drive_rate.size == 0
                or (rb is not None and rb.loaded.size > 0)):
            return None
        rate = (self._drive(t) - self._drive(self.sub_start)) / (t - self.sub_start)
        if np.abs(rate - self.drive_rate).max() > PREDICT_RTOL * max(
                float(np.abs(self.drive_rate).max()), 1e-300):
            return None
        return self.state_.u + (t - self.sub_start) * self.u_rate

    def _newton_loop(self, t: float, start: _Iterate, law=None, guess=None):
        """Newton's iterates from ``start`` to the converged iterate at time ``t`` [s].

        Args:
            law: A tangential law at a fixed slip bound (``stepping/finite_friction.py``:
                its stick nodes' tangential DOFs join the constrained ones, its slip
                nodes' forces and stiffness the system, its ping-pong guard filters the
                releases) or None (frictionless).

        Returns:
            (the converged iterate, Newton iterations, solve seconds, f_int there [N]
            ``(3n,)``, the candidates' gaps there [m]).

        Raises:
            NewtonFailure, InvertedIterate: no convergence (to be cut back).
        """
        u, active = start.u.copy(), start.active.copy()
        p, normal, lam = start.p.copy(), start.normal.copy(), start.lam.copy()
        d_dofs, d_target = self.driven.dofs, self.driven.displacement(t)
        cand = self.candidates
        rb = self.rigid
        q = loads = None
        if rb is not None:
            # the body at the sub-step's time (load-controlled components from the start)
            q = rb.q_at(t, start.q)
            loads = rb.motion.loads(t)
            self._pl = rb.placement(q)
        controlled = rb is not None and rb.loaded.size > 0
        self.unheld_load = -1
        balance = 0.0
        self.solver.reset(backend=True)
        step_norm = np.inf
        solve_s = 0.0
        residuals: list[float] = []
        changes: list[int] = []
        f = None
        if guess is not None:
            try:
                f, f_int = self._residual(guess, t)
                u = guess.copy()
            except InvertedIterate:
                f = None  # the predictor inverts an element: from the state instead
        if f is None:
            f, f_int = self._residual(u, t)  # f: the residual f_int - f_ext
        self.seed_touching(active, p, normal, u)
        for it in range(1, self.max_newton + 2):
            if controlled and not active.any():
                # no contact: nothing holds the body; its force moves it to the first one
                q = rb.move_to_contact(self.target, q, loads,
                                       self.X[cand] + u.reshape(-1, 3)[cand], self.pen_tol,
                                       self.step + 1, t)
                self._place(q, law)
            proj = self._project(cand, u, exact=active[cand])
            gap = proj.signed_distance
            # the contact core's rule (stepping/active_set.py); without friction no guard
            d = active_set.decide_set(active[cand], lam[cand], gap, self.pen_tol,
                                      release_tol=active_set.release_tolerance(lam))
            release, add = cand[d.release], cand[d.add]
            if law is not None:
                # friction's ping-pong guard keeps a node that flipped too often active
                release = law.guard(release, add)
            active[release] = False
            active[add] = True
            sel = active[cand]
            p[cand[sel]] = proj.points[sel]
            normal[cand[sel]] = proj.normals[sel]
            nodes = np.flatnonzero(active)
            pw, nw = self._world(p, normal)  # at their place (a fixed target: p, normal)
            g = np.einsum("ij,ij->i", nw[nodes],
                          self.X[nodes] + u.reshape(-1, 3)[nodes] - pw[nodes])
            R = normal_rotation(self.n, nodes, nw[nodes])
            fixed = np.concatenate([d_dofs, 3 * nodes])
            vals = np.concatenate([d_target - u[d_dofs], -g])
            extra = fr_now = None
            if law is not None:
                # the stick/slip sets after the last solve, then this iterate's system
                law.update(release, add, nodes, pw, nw, u, lam)
                t_fixed, t_vals, extra, fr_now = law.system(nodes, nw, u)
                fixed = np.concatenate([fixed, t_fixed])
                vals = np.concatenate([vals, t_vals])
            free = np.ones(3 * self.n, bool)
            free[fixed] = False
            r_free = (R.T @ f)[free] if fr_now is None else (R.T @ f - fr_now)[free]
            res_norm = self._agree(float(np.linalg.norm(r_free)))
            residuals.append(res_norm)
            changes.append(int(release.size + add.size))
            scale = self._agree(max(float(np.linalg.norm(f_int)),
                                    self.shear_modulus * self.h ** 2))
            violation = float(np.abs(vals).max()) if vals.size else 0.0
            settled = release.size == 0 and add.size == 0 and violation <= self.pen_tol
            if law is not None:
                settled = settled and law.settled
            if controlled and (it > 1 or law is not None):
                # the body's balance with the last solve's forces at this iterate's
                # closest points (the solve's moment arms were those of the last ones);
                # with friction at the first iterate too: a new tangential load leaves
                # every constraint met there, and the line search must not ask the
                # correction that moves the body for descent
                balance = self._balance_residual(lam, nodes, nw, pw, loads, u,
                                                 None if law is None else law.ft)
                # (a load the friction bound cannot hold: as near as it holds)
                settled = settled and (balance <= BALANCE_ACCEPT or self.unheld_load >= 0)
            if (it > 1 and settled and res_norm <= RESIDUAL_RTOL * scale
                    and step_norm <= INCREMENT_RTOL * self.h):
                break
            if it > self.max_newton:
                raise NewtonFailure(
                    f"Newton did not converge in {self.max_newton} iterations (residual "
                    f"{res_norm:.3g} N against {RESIDUAL_RTOL * scale:.3g} N, increment "
                    f"{step_norm:.3g} m, {release.size + add.size} contact change(s))")
            with self.timers.phase("assembly"):
                K = self.tl.tangent(u)
                split = self._load_tangent(u, t)
            skew = None
            if split is not None:
                K, skew = (K + split[0]).tocsr(), split[1]
            # once settled, a correction need only bring the residual below a tenth of
            # the tolerance: a looser CG tolerance than 1e-10 when the residual is small;
            # before, another correction follows whatever this one's accuracy, so
            # UNSETTLED_RTOL (the convergence test is always on the true residual)
            rtol = (min(LINEAR_RTOL_MAX, max(1e-10, 0.1 * RESIDUAL_RTOL * scale / res_norm))
                    if settled and res_norm > 0.0 else UNSETTLED_RTOL)
            try:
                sol = self._solve(K, R, fixed, vals, -f, rtol, extra=extra, forces=fr_now,
                                  skew=skew)
            except SingularSystemError as exc:
                sol = self._solve_indefinite(K, R, fixed, vals, -f, it, exc, extra=extra,
                                             forces=fr_now, skew=skew)
            solve_s += sol.seconds
            du = R @ sol.u
            lam = np.zeros(self.n)
            na = d_dofs.size + nodes.size
            lam[nodes] = sol.reactions[d_dofs.size:na]
            if law is not None:
                law.solved(sol.reactions[na:])
            dq = None
            shift = sol.u  # the slip nodes' motion against their anchors (rotated DOFs)
            if controlled and nodes.size:
                s_, du, dq, shifted = self._condense(K, R, fixed, d_dofs.size, nodes,
                                                     nw[nodes], pw[nodes], du, lam, loads, t,
                                                     skew, law, extra, sol.u)
                solve_s += s_
                if shifted is not None:
                    shift = shifted
            # backtracking: reject det F <= 0; once the constraints hold, ask for descent
            alpha = 1.0
            descent = settled
            for _ in range(LINE_SEARCH_HALVINGS + 1):
                u_try = u + alpha * du
                try:
                    f_try, fi_try = self._residual(u_try, t)
                except InvertedIterate:
                    alpha *= 0.5
                    continue
                # (friction: its slip nodes' linearized force at the trial iterate)
                r_try = (R.T @ f_try if fr_now is None
                         else R.T @ f_try - (fr_now - extra @ (alpha * shift)))
                if not descent or res_norm == 0.0 or self._agree(float(np.linalg.norm(
                        r_try[free]))) <= (1.0 - 1e-4 * alpha) * res_norm \
                        or res_norm <= RESIDUAL_RTOL * scale:
                    break
                alpha *= 0.5
            else:
                raise NewtonFailure(f"the line search found no acceptable iterate in "
                                    f"{LINE_SEARCH_HALVINGS} halvings (det F <= 0 or no "
                                    "descent)")
            u, f, f_int = u_try, f_try, fi_try
            step_norm = self._agree(alpha * float(np.abs(du).max()))
            if dq is not None:
                # the body moves with the iterate (its active nodes' closest points and
                # normals with it, being in its frame); a rotation at the farthest node
                q = q.copy()
                q[rb.loaded] += alpha * dq
                arm = float(np.linalg.norm(pw[nodes] - self._pl.point, axis=1).max())
                lengths = np.where(rb.loaded < 3, 1.0, arm)
                step_norm = max(step_norm, alpha * float(np.abs(dq * lengths).max()))
                self._place(q, law)
        self.last_residuals = residuals
        self.last_set_changes = changes
        return _Iterate(u, active, p, normal, lam, q), it - 1, solve_s, f, gap

    def _place(self, q: np.ndarray, law) -> None:
        """The body at the coordinates ``q`` (``_pl``); a tangential law's anchors, points
        of the target, go with it (``SubstepFriction.follow``)."""
        pl, self._pl = self._pl, self.rigid.placement(q)
        if law is not None:
            law.follow(pl, self._pl)

    def _condense(self, K, R, fixed: np.ndarray, nd: int, nodes: np.ndarray,
                  nw: np.ndarray, pw: np.ndarray, du: np.ndarray, lam: np.ndarray,
                  loads: np.ndarray, t: float, skew, law=None, extra=None, du_r=None):
        """The load-controlled components of a Newton correction by condensation
        (stepping/rigid_body.py): the correction is affine in dq (the active nodes'
        prescribed normal increments move by ``RigidPart.unit_values``; with friction the
        anchors move too, ``RigidPart.unit_motion``: the stick nodes' tangential
        increments and the slip nodes' linearized force, ``SubstepFriction.carry``), one
        solve per component with a unit increment and no force, and dq from the body's
        balance with the linearized contact forces (normal and tangential).

        Args:
            K, R, fixed, skew: This iterate's tangent, frames, constrained DOFs and skew
                part (``_solve``); nd: the number of driven DOFs (first in ``fixed``,
                then the normal DOFs of ``nodes``, then the law's stick DOFs).
            nodes: Active nodes ``(a,)``; nw, pw: their normals and closest points [m]
                ``(a, 3)`` at the placement ``_pl``.
            du: The correction at dq = 0 [m] ``(3n,)``; lam: its normal forces [N]
                ``(n,)``, updated in place; loads: the applied loads ``(m,)``.
            law, extra, du_r: The tangential law (None: frictionless), its slip block
                [N/m] ``(3n, 3n)`` and the correction in the rotated DOFs [m] ``(3n,)``;
                the law's tangential forces are updated with dq.

        Returns:
            (solve seconds, the correction [m] ``(3n,)``, dq ``(m,)`` [m, rad], and with
            a law the slip nodes' motion against their anchors in the rotated DOFs [m]
            ``(3n,)``, else None).
        """
        rb, pl = self.rigid, self._pl
        seconds = 0.0
        na = nodes.size
        f0 = lam[nodes, None] * nw
        if law is not None:
            # -g d and the stick reactions, and the slip nodes' linearized part
            f0 = f0 + (law.ft + law.tangential(None, du_r))[nodes]
        R0 = rb.resultant(f0, pw, pl)[rb.loaded]
        S = np.zeros((rb.loaded.size, rb.loaded.size))
        dus, dlams, dfts, shifts = [], [], [], []
        for j, k in enumerate(rb.loaded):
            vals = np.zeros(fixed.size)
            vals[nd:nd + na] = rb.unit_values(k, nw, pw, pl)
            forces = None
            if law is not None:
                da = np.zeros((self.n, 3))
                da[nodes] = rb.unit_motion(k, law.anchor[nodes], pl)
                vals[nd + na:], forces, da_r = law.carry(da)
            try:
                res = self._solve(K, R, fixed, vals, np.zeros(3 * self.n), skew=skew,
                                  extra=extra, forces=forces)
            except SingularSystemError as exc:
                res = self._solve_indefinite(K, R, fixed, vals, np.zeros(3 * self.n), 0, exc,
                                             skew=skew, extra=extra, forces=forces)
            seconds += res.seconds
            lk = res.reactions[nd:nd + na]
            fk = lk[:, None] * nw
            if law is not None:
                ftk = law.tangential(res.reactions[nd + na:], res.u - da_r)
                fk = fk + ftk[nodes]
                dfts.append(ftk)
                shifts.append(res.u - da_r)
            S[:, j] = rb.resultant(fk, pw, pl)[rb.loaded]
            dus.append(R @ res.u)
            dlams.append(lk)
        self.unheld_load = -1
        if law is None:
            dq = rb.increment(S, -(loads + R0), self.step + 1, t)
        else:  # the bound may not hold the load yet (the outer iteration decides)
            arm = float(np.linalg.norm(pw - pl.point, axis=1).max())
            dq, self.unheld_load = rb.friction_increment(
                S, -(loads + R0), self.step + 1, t, self.reach(),
                np.where(rb.loaded < 3, 1.0, arm), float(law.k_node[nodes].sum()))
        lam[nodes] += np.column_stack(dlams) @ dq
        shift = None
        if law is not None:
            law.carried(np.tensordot(dq, np.stack(dfts), axes=1))
            shift = du_r + np.column_stack(shifts) @ dq
        return seconds, du + np.column_stack(dus) @ dq, dq, shift

    def _balance_residual(self, lam: np.ndarray, nodes: np.ndarray, nw: np.ndarray,
                          pw: np.ndarray, loads: np.ndarray, u: np.ndarray,
                          ft: np.ndarray | None = None) -> float:
        """The load-controlled body's balance residual (``RigidPart.balance_residual``) of
        the normal forces ``lam`` [N] ``(n,)`` and the tangential forces ``ft`` [N] ``(n,
        3)`` (None: none) at the active ``nodes``, normals ``nw`` and closest points
        ``pw`` ``(n, 3)`` at the placement ``_pl``."""
        rb = self.rigid
        f = lam[nodes, None] * nw[nodes]
        if ft is not None:
            f = f + ft[nodes]
        res = rb.resultant(f, pw[nodes], self._pl)
        floor = force_floor(np.array([self.shear_modulus * self.h]), u)
        return rb.balance_residual(res, loads, floor)

    def _accept(self, new: _Iterate, f: np.ndarray, gap: np.ndarray, t: float,
                **friction) -> None:
        """The checks of a converged sub-step from the current state to ``new`` at time
        ``t`` [s] (f_int [N] and the candidates' gaps [m] at it): no free node passed
        through the target, no element inverted, and its certificate (``friction``:
        ``certify_nodal``'s friction arguments; a rigid body's balance in its residual)
        into ``self.certificate``, the rigid body's contact resultant into
        ``resultant``.

        Raises:
            NewtonFailure: the certificate failed (to be cut back).
        """
        u, active, normal, lam = new.u, new.active, new.normal, new.lam
        x_start = self.X + self.state_.u.reshape(-1, 3)
        cand = self.candidates
        free_nodes = cand[~active[cand]]
        x_end = self.X[free_nodes] + u.reshape(-1, 3)[free_nodes]
        x_from = x_start[free_nodes]
        rb = self.rigid
        if rb is not None:
            # relative to the target: where the sub-step starts and ends, in its frame
            pl = rb.placement(new.q)
            x_from = rb.placement(self.state_.q).to_body(x_from)
            x_end = pl.to_body(x_end)
            normal = pl.rotate(normal)
        check_passed_through(self.target, x_from, x_end, free_nodes, self.step + 1,
                             self.pen_tol)
        check_inversion(self.X + u.reshape(-1, 3), self.source.mesh.cells, self.step + 1,
                        self.share)
        # the certificate at the converged iterate (the shear modulus times h stands for
        # the stiffness in the force floor); a failed one cuts the sub-step back
        floor = force_floor(np.array([self.shear_modulus * self.h]), u)
        cert = certify_nodal(f, self.driven.dofs, lam, normal, active, gap, floor, **friction)
        resultant = None
        if rb is not None:
            # the contact resultant on the body where it ends, about its reference point
            # there; its balance joins the certificate's equilibrium residual
            a = np.flatnonzero(active)
            fa = lam[a, None] * normal[a]
            if self.fric is not None and "tangential" in friction:
                fa = fa + friction["tangential"][a]
            resultant = rb.resultant(fa, pl.to_world(new.p[a]), pl)
            res = rb.balance_residual(resultant, rb.motion.loads(t), floor)
            if res > cert.residual:
                cert = dataclasses.replace(cert, residual=res)
        failed = cert.check(self.certificate_tolerances)
        if failed:
            raise NewtonFailure("its step certificate failed: "
                                + cert.describe(failed, self.certificate_tolerances))
        self.certificate = cert.worst(self.certificate)
        if resultant is not None:
            self.resultant = resultant

    def _result(self, solve_s: float, iters: int, nsub: int) -> StepResult:
        s = self.state_
        U = s.u.reshape(-1, 3)
        x = self.X + U
        normal, rigid = s.normal, None
        if self.rigid is not None:
            self._pl = self.rigid.placement(s.q)
            normal = self._pl.rotate(s.normal)
            rigid = self.rigid.step_record(s.q, self.resultant)
        cf = s.lam[:, None] * normal
        if self.fric is not None:
            cf = cf + self.fric.tangential
        cf[~s.active] = 0.0
        m = self.tl.measures(s.u, self.material.cauchy_stress)
        gap, fixed, depth = active_set.surface_gaps(self.body, self._project, s.u, self.step)
        # tributary areas on the deformed surface (finite strain)
        areas = tributary_areas(x, self.faces, normal)
        pressure = nodal_pressure(np.where(s.active, s.lam, 0.0), areas, self.faces)
        area = active_facet_area(x, self.faces, s.active)
        extra = {"contact_pressure": pressure, "gap": gap}
        if self.fric is not None:
            extra |= {"contact_traction": nodal_traction(cf, areas, self.faces),
                      "stick": (self.fric.stick & s.active).astype(np.int8),
                      "slip": self.fric.slip.copy()}
        return StepResult(
            step=self.step, time=self.time, points=x, displacement=U.copy(),
            contact=s.active.copy(), contact_force=cf, von_mises=m.von_mises,
            force=cf.sum(axis=0),
            max_penetration=depth, contact_area=area, solve_seconds=solve_s, substeps=nsub,
            iterations=iters,
            driven_penetration=float(fixed.max()) if fixed.size else 0.0,
            driven_penetrating=int((fixed > self.pen_tol).sum()),
            extra_point_data=extra,
            extra_cell_data={"J": m.J, "log_strain": m.log_strain},
            cells=None if self.share is None else self.share.elements,
            max_strain=self._agree(float(m.log_strain.max()) if m.log_strain.size else 0.0),
            step_control={"newton_iterations": list(self.last_newton),
                          "cutbacks": self.last_cutbacks},
            certificate=self.certificate, rigid=rigid)
