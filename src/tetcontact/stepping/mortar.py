"""Frictionless dual mortar contact between bodies, step by step: one or more contact
pairs solved as one system. Linear-elastic bodies are small strain (below); Neo-Hookean
bodies are finite strain, each solve of the search a Newton solve
(``stepping/mortar_bodies.py``, last paragraph).

The bodies of a :class:`~tetcontact.model.Problem` (any number, at least one deformable)
are one system: the block-diagonal stiffness of the deformable bodies
(``DofMap.assemble_block_diagonal``, each K assembled once on its initial coordinates X),
the driven DOFs with their cumulative values (``u_d = t v``, or a velocity table's
integral: :meth:`MortarStepper.driven_displacement`). Each pair is a *slave* surface
carrying the multipliers (a deformable body's) and a *master* surface (a rigid master
is a master without DOFs whose nodes move with its translation, ``Body.translation``:
a velocity or a velocity table per component); a body may
be in several pairs, as slave or master. Every pair has its own integrals, active set,
multipliers, gaps and tolerance ``pen_tol`` (below); its constraint rows are stacked
pair after pair into one ``C`` and eliminated together (what the elimination cannot
take stops the run: ``stepping/mortar_system.py``). With one pair every array is the one-pair
stepper's, in the same order (its results are bitwise those of before).

A deformable body whose driven DOFs leave a rigid-body motion free (a block held by
symmetry rollers and its contacts) is held by contact only: at the start of every step
the nodes of its pairs whose gap is within ``pen_tol`` (touching) begin active, as the
first solve of a step would otherwise be singular; the search then releases those that
pull. A body in no pair must be held by its driven DOFs (the run's set-up checks it).

At every active-set iteration the mortar integrals are computed on the current
positions x = X + u (``contact.mortar.mortar_coupling``: d_j, D_jk, M_jk, the slave
nodal normals n_j) and the weighted gap of multiplier node j (a slave corner),

    g_j(u) = n_j . (sum_k M_jk x_k^master - sum_k D_jk x_k^slave)   [m^3],

is linear in u for fixed integrals: ``g = c - C u`` with ``C_j = n_j^T (D_j. on the slave
DOFs, -M_j. on the master DOFs)`` and ``c_j = n_j . (M X^m - D X^s)`` (the rigid master's
positions in c). The Signorini conditions are ``g_j >= 0``, ``lambda_j >= 0``,
``lambda_j g_j = 0`` with lambda_j the contact pressure [Pa]; the equilibrium is
``K u + C^T lambda = 0`` on the free DOFs: the master pushes slave node k with
``-sum_j lambda_j D_jk n_j`` and the slave pushes master node k with
``+sum_j lambda_j M_jk n_j``; as ``sum_k M_jk = d_j = sum_k D_jk`` the two sum to zero.

Primal-dual active set (as the frictionless formulation): solve with ``C_A u = c_A`` on
the active set A, recompute the integrals at the new positions, release active nodes
whose pressure pulls (``lambda_j < -1e-10 max |lambda|``), add inactive nodes whose gap
``g_j / d_j`` is below ``-pen_tol`` (1e-6 of the smaller mean edge length), until A is
unchanged and every active node's gap, re-evaluated with the integrals at the solution
itself, is within ``pen_tol``. The contact core's ping-pong guard
(``stepping/active_set.py``) runs over each (sub-)step, per pair: a multiplier node that
changed state ``MAX_FLIPS`` times stays active (frozen); once no node changes, frozen
nodes that pull are let go (released, the search goes on), so an accepted set has no
pulling node, and a search that cannot resolve it ends as below (exit 3). With
the AMG backend the solves of the search run at ``rtol = 1e-6`` (``_LOOSE_RTOL``) and,
from the first iteration whose set is unchanged on, at the backend's own 1e-10: the
error of a loose solve (measured at step 21 of the two-balls example: successive
solutions 1.7e-6 m apart with the set unchanged, the gaps stuck at 3.7-4.4e-7 m) is far
above ``pen_tol``, so a search that waited for the gaps at the loose tolerance never
ended. Large sliding is a fixed point in the positions (solve
with the integrals of the last solution, recompute them); when, with the set unchanged,
the largest active-node gap falls by less than ``_CYCLE_RATIO`` from one solve to the
next (the iteration alternates between two configurations), the next integrals are
taken at the midpoint of the last two solutions (the fixed point relaxed by 1/2), which
changes the path only: the accepted solution still meets ``pen_tol`` with its own
integrals. Otherwise ``RunFailure`` after ``max_active_set_iterations``. Multiplier nodes
whose overlap weight d_j is not positive enough (``d_j <= 1e-3`` of the mean, a sliver
of the overlap at the edge of the master) and slave nodes with a driven DOF are never
active.

Without friction the search is accelerated, the path again the only change (the
acceptance above is the same). The first integrals of a step are taken at the predicted
positions ``u + (t - t_n) / (t_n - t_{n-1}) (u - u_{n-1})`` (the last search's increment
scaled to this one; ``u`` at the first step), and the search starts from the last set
and the nodes whose gap at the predicted positions is below ``-pen_tol`` (the
primal-dual set of the prediction; a node it adds wrongly pulls and is released as any
other). With the set unchanged and tight solves, the re-projection is a fixed point
``x -> Phi(x)`` (x: the positions of the integrals, Phi(x): the solution with them) on the
pairs' surface DOFs, and the next integrals are taken at its Anderson mixing
(``stepping/fixed_point.py``, ``_ANDERSON_DEPTH`` differences) instead of at the last
solution. A set change or a loose solve starts a new map (no difference across it); the
differences are kept across set changes and from one step to the next (saved in the
state: the resume stays bitwise), as the map's Jacobian changes little, and dropped when
a mixed step grows the largest active-node gap by more than ``_ANDERSON_RESTART``. After
half of ``max_active_set_iterations`` the step goes on with the plain re-projection and
its relaxation (above). Each mixed re-projection counts as a relaxed one
(``relaxations_total``). Measured on the two-balls example at four times its element
sizes: 328 solves in 25 steps before, 132 after (docs/performance.md).

The constrained system of each solve, and the two ways to impose ``C_A u = c_A``
(``eliminate``, the default, and ``saddle``): ``stepping/mortar_system.py``. The pairs'
surfaces, usable nodes and gaps: ``stepping/mortar_pair.py``; the results:
``stepping/mortar_results.py``.

With several pairs the active-node gaps of the search are compared on the first pair's
``pen_tol`` scale (each pair's scaled by its ratio), and the certificate takes the
deepest penetration of all pairs, the tensile ratio of all their multipliers together
and the equilibrium of the whole system (``certificate.certify_mortar``), against the
smallest ``pen_tol``.

Coulomb friction (pairs with ``MortarOptions.friction`` > 0, tet4 slaves, linear or
Neo-Hookean bodies): ``stepping/mortar_friction.py``, called at the solve (stick rows
after the normal ones, eliminated at the rotated tangential DOFs; slip forces with the
loads, their linearized stiffness added to K, or to every Newton tangent K_T(u) of a
finite-strain system), after each solve (stick/slip), at the set changes and at the
commit; the loop then also waits for the slip bound to settle. With every mu = 0 none
of it runs. It reads the stepper through public names only (``hierarchical_bodies``,
``sum_ranks``, ``couplings``, ``pairs``, ``K``, ``u``, ``time``).

Resume is bitwise: the state holds u, every pair's active set and pressures one after the
other (and the friction state; without friction the predictor's previous u and time and
the Anderson differences); the solver is reset at every step (AMG reuses its
hierarchy and warm start only within a step).

The bodies' response is ``MortarBodies`` (``stepping/mortar_bodies.py``): ``K`` above is
its stiffness; the results' internal forces, reactions and certificate use its
``internal_force(u)``, the stresses its ``stresses``. With a finite-strain body, every
solve of the search (``_solve``) is its Newton's method, each correction this module's
constrained solve with the tangent and the residual (the constraints on u + du), and a
step is its sub-steps with cut-backs around ``_solve_at``. A system of linear bodies runs
exactly the arithmetic described above.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from tetcontact.contact.mortar import MortarCoupling, mortar_coupling
from tetcontact.errors import InputError, RunFailure
from tetcontact.fem.stress import von_mises
from tetcontact.model import DEFORMABLE, Problem
from tetcontact.solve.base import choose_backend
from tetcontact.solve.rigid import RIGID_MODES, rigid_mode_rank
from tetcontact.stepping import active_set
from tetcontact.stepping.base import StepperContext, StepperState
from tetcontact.stepping.certificate import (
    CertificateTolerances,
    certify_mortar,
    force_floor,
    tensile_ratio,
)
from tetcontact.stepping.common import Timers, check_inversion
from tetcontact.stepping.fixed_point import Anderson
from tetcontact.stepping.mortar_bodies import STATE as BODIES_STATE
from tetcontact.stepping.mortar_bodies import MortarBodies
from tetcontact.stepping.mortar_friction import MortarFriction
from tetcontact.stepping.mortar_pair import MortarPair
from tetcontact.stepping.mortar_results import BodyResult, MortarStepResult, PairResult
from tetcontact.stepping.mortar_system import METHODS, MortarSystem
from tetcontact.stepping.state_io import Count, Layout, Part, Saved, is_set, restore, save
from tetcontact.stepping.tangential import FRICTION_STATE

__all__ = ["METHODS", "STATE", "MortarOptions", "MortarStepper"]


# CG tolerance of the active-set iterations before the set settles (AMG backend); the
# accepted solution is always one at the backend's own tolerance (the contact core's
# schedule, stepping/active_set.py)
_LOOSE_RTOL = active_set.LOOSE_RTOL

# a settled set whose largest active-node gap falls by less than this factor from one
# tight solve to the next is taken as an alternating re-projection (relaxed, module text)
_CYCLE_RATIO = 0.9

# residual differences kept by the Anderson mixing of the re-projections (module text;
# 5, 8, 10 on the coarse two-balls example: 148, 132, 138 solves in 25 steps)
_ANDERSON_DEPTH = 8
# a mixed re-projection whose largest active-node gap grew by more than this factor over
# the previous one drops the secants (a step taken on stale ones)
_ANDERSON_RESTART = 3.0


def _put_u(m: MortarStepper, u: np.ndarray) -> None:
    if u.shape != m.u.shape:
        raise ValueError("the saved mortar state is of other meshes")
    m.u = u


def _per_pair(name: str) -> Saved:
    """Every pair's ``name`` (active set, multipliers) one after the other ``(n,)``."""
    def put(m: MortarStepper, v: np.ndarray) -> None:
        if v.shape != (sum(p.n for p in m.pairs),):
            raise ValueError("the saved mortar state is of other meshes")
        start = 0
        for p in m.pairs:
            setattr(p, name, v[start:start + p.n].copy())
            start += p.n
    return Saved(name, dtype=bool if name == "active" else np.float64, put=put,
                 get=lambda m: np.concatenate([getattr(p, name) for p in m.pairs]))


def _put_previous(m: MortarStepper, a: dict[str, np.ndarray]) -> None:
    m.previous = (a["u_previous"], float(a["t_previous"][0]))


#: The saved state (``stepping/state_io.py``): u, every pair's active set and
#: multipliers, the run totals, a finite-strain body's sub-step, the predictor's
#: previous u and time, the Anderson secants, the friction state. States saved before
#: the relaxed re-projection, the predictor or the secants existed have none of them.
STATE = Layout(
    (Saved("u", put=_put_u), _per_pair("active"), _per_pair("lam")),
    (Count("substeps_total"), Count("contact_iterations_total"),
     Count("relaxations_total", default=0)),
    (Part(lambda m: not m.bodies.linear, BODIES_STATE, attr="bodies"),
     Part(is_set("previous"),
          Layout((Saved("u_previous", get=lambda m: m.previous[0]),
                  Saved("t_previous", get=lambda m: np.array([m.previous[1]])))),
          optional=True, absent=lambda m: setattr(m, "previous", None),
          load=_put_previous),
     Part(lambda m: m.accel is not None and m.accel.size,
          Layout((Saved("anderson_df", get=lambda m: m.accel.secants()[0]),
                  Saved("anderson_dg", get=lambda m: m.accel.secants()[1]))),
          optional=True,
          load=lambda m, a: m.accel.load_secants(a["anderson_df"], a["anderson_dg"])),
     Part(is_set("friction"), FRICTION_STATE, attr="friction.state")))


@dataclass(frozen=True)
class MortarOptions:
    """Options of the mortar stepper.

    Attributes:
        max_active_set_iterations: Active-set iterations per step before ``RunFailure``.
        method: How the constraints are imposed (:data:`METHODS`, module text).
        max_newton_iterations, max_cutbacks: A finite-strain body's Newton iterations
            per solve and halvings of dt per step (``stepping/mortar_bodies.py``).
    """

    max_active_set_iterations: int = 50
    method: str = "auto"
    max_newton_iterations: int = 30
    max_cutbacks: int = 6
    #: Coulomb coefficient of each pair, in the pairs' order (empty or all 0:
    #: frictionless; stepping/mortar_friction.py)
    friction: tuple[float, ...] = ()


class MortarStepper:
    """Bodies in frictionless dual mortar contact, one or more pairs (module text).

    Args:
        problem: The bodies (``Problem.from_bodies``): at least one deformable; driven
            DOFs per body (``Body.driven``, ``u_d(t) = t v``), a rigid body's constant
            velocity (``Body.velocity``).
        slave: Name of the slave body (deformable). master: Name of the master body.
            Both ignored when ``pairs`` is given.
        dt: Step [s].
        solver: Backend for the ``eliminate`` method (``"auto"``: by system size).
        options: :class:`MortarOptions`.
        timers: Phase timers to add to (None: its own).
        pairs: ``(slave, master)`` of every pair, in the order of the results (None: the
            one pair ``(slave, master)``).
    """

    formulation = "mortar"

    @classmethod
    def from_context(cls, context: StepperContext, options: MortarOptions | None = None
                     ) -> MortarStepper:
        """The stepper of the context's pairs (the registry's constructor): each
        ``ContactPair``'s ``source`` is its slave, its ``target`` its master, its
        ``friction`` the pair's Coulomb coefficient."""
        pairs = [(c.source, c.target) for c in context.pairs]
        options = dataclasses.replace(options or MortarOptions(),
                                      friction=tuple(float(c.friction) for c in context.pairs))
        return cls(context.problem, *pairs[0], context.dt, context.solver, options,
                   timers=context.timers, pairs=pairs, share=context.share)

    def __init__(self, problem: Problem, slave: str | None, master: str | None, dt: float,
                 solver: str = "auto", options: MortarOptions | None = None,
                 timers: Timers | None = None,
                 pairs: Sequence[tuple[str, str]] | None = None, share=None):
        options = options or MortarOptions()
        if options.method not in METHODS:
            raise InputError(f"mortar method must be one of {', '.join(METHODS)}, not "
                             f"{options.method!r}")
        if share is not None and options.method == "saddle":
            raise InputError("mortar method 'saddle' runs on one process only (SuperLU on "
                             "the whole system); use 'eliminate' under mpirun")
        # a distributed run (solve.distributed.share_bodies): K is this rank's part (its
        # own elements of every deformable body); what needs all of K is summed
        self.share = share
        self._sum = (lambda a: a) if share is None else share.sum
        self.problem = problem
        pairs = [(slave, master)] if pairs is None else [tuple(p) for p in pairs]
        if not pairs:
            raise InputError("the mortar stepper needs at least one contact pair")
        self.dt = float(dt)
        self.max_iter = int(options.max_active_set_iterations)
        self.timers = timers or Timers()
        dm = problem.dofmap
        self.N = dm.n_dofs
        method = options.method
        self.method = "eliminate" if method == "auto" else method
        # the bodies' response: linear K, finite-strain Newton (stepping/mortar_bodies.py)
        self.bodies = MortarBodies(problem, share, self.timers,
                                   options.max_newton_iterations, options.max_cutbacks)
        self.K = self.bodies.K
        # driven DOFs (global), sorted, their constant velocities (0 on a DOF that follows
        # a velocity table) and the tables' DOFs among them
        dofs, vel, tables = [], [], []
        start = 0
        for b in problem.bodies:
            if b.kind == DEFORMABLE and b.driven is not None and b.driven.dofs.size:
                dofs.append(dm.to_global(b.name, b.driven.dofs))
                vel.append(np.asarray(b.driven.velocity, dtype=np.float64))
                for k, prof in enumerate(b.driven.profiles):
                    tables.append((start + np.flatnonzero(b.driven.profile == k), prof))
                start += b.driven.dofs.size
        self.d_dofs = np.concatenate(dofs) if dofs else np.zeros(0, np.int64)
        self.d_vel = np.concatenate(vel) if vel else np.zeros(0)
        order = np.argsort(self.d_dofs)
        self.d_dofs, self.d_vel = self.d_dofs[order], self.d_vel[order]
        where = np.argsort(order)  # a DOF's place in the sorted arrays
        self._d_tables = [(where[i], prof) for i, prof in tables]
        speed = max((b.driven.max_speed() for b in problem.bodies
                     if b.kind == DEFORMABLE and b.driven is not None and b.driven.dofs.size),
                    default=0.0)
        held = {b.name for b in problem.of_kind(DEFORMABLE)
                if rigid_mode_rank(b.mesh.points, b.driven.dofs if b.driven is not None
                                   else np.zeros(0, np.int64)) < RIGID_MODES}
        self.pairs = [MortarPair(problem, s, m, speed, self.dt, held) for s, m in pairs]
        self.pen_tol = min(p.pen_tol for p in self.pairs)
        self.certificate_tolerances = CertificateTolerances(self.pen_tol, self.pen_tol)
        self.requested = solver
        self.backend_name = choose_backend(self.N) if solver == "auto" else solver
        # the constrained solves (stepping/mortar_system.py), over every deformable body
        self.system = MortarSystem(problem, self.pairs, self.d_dofs, self.method,
                                   self.backend_name, share, held,
                                   carried_frames=not any(m > 0.0 for m in options.friction))
        # state
        self.u = np.zeros(self.N)
        self.step = 0
        self.time = 0.0
        self.substeps_total = 0
        self.contact_iterations_total = 0
        self.relaxations_total = 0  # relaxed re-projections (module text), all steps
        # the state before the last search (u (N,), its time [s]): the predictor's
        # increment (module text); None before the first step
        self.previous: tuple[np.ndarray, float] | None = None
        self.last_relaxations = 0  # relaxed re-projections in the last step
        X0 = self._body_positions(self.u, 0.0)
        for p in self.pairs:
            p.check_initial_gap(X0)
        # Coulomb friction (stepping/mortar_friction.py); None: every pair frictionless
        self.friction = (MortarFriction(self, options.friction)
                         if any(m > 0.0 for m in options.friction) else None)
        # frictionless: the Anderson mixing of the re-projections on the pairs' surface
        # DOFs (module text), its secants carried from step to step
        self._face_dofs = self._surface_dofs()
        self.accel = Anderson(_ANDERSON_DEPTH) if self.friction is None else None

    @property
    def hierarchical_bodies(self) -> frozenset[str]:
        """Names of the bodies whose DOFs the ``eliminate`` method takes in the
        hierarchical basis ``u = H u_hat`` (a tri6 slave of some pair; empty for tri3
        slaves only)."""
        return frozenset(self.system.h_bodies)

    def sum_ranks(self, a: np.ndarray) -> np.ndarray:
        """``a`` summed over the ranks of a distributed run (each holds its own elements'
        part of K and of the internal forces), ``a`` itself on one process; collective
        under mpirun."""
        return self._sum(a)

    # the first pair's set-up and state (the only pair of a one-pair problem)
    @property
    def sb(self):
        return self.pairs[0].sb

    @property
    def mb(self):
        return self.pairs[0].mb

    @property
    def fs(self) -> np.ndarray:
        return self.pairs[0].fs

    @property
    def h(self) -> float:
        return self.pairs[0].h

    @property
    def active(self) -> np.ndarray:
        """The first pair's active set over its slave nodes ``(n_slave,)``."""
        return self.pairs[0].active

    @property
    def lam(self) -> np.ndarray:
        """The first pair's multipliers over its slave nodes ``(n_slave,)`` [Pa]."""
        return self.pairs[0].lam

    @property
    def last_coupling(self) -> MortarCoupling | None:
        return self.pairs[0].last_coupling

    @property
    def final_coupling(self) -> MortarCoupling | None:
        return self.pairs[0].final_coupling

    # ------------------------------------------------------------------ state (resume)
    def state(self) -> StepperState:
        """u, and every pair's active set and multipliers one after the other
        (:data:`STATE`)."""
        return save(self, "mortar", STATE)

    def load_state(self, s: StepperState) -> None:
        if self.accel is not None:
            self.accel.reset()
        restore(self, s, "mortar", STATE)
        if self.friction is not None:
            self.friction.activate(np.concatenate([p.active for p in self.pairs]))

    def friction_summary(self) -> dict | None:
        """summary.json's ``friction`` entry: None (frictionless), else
        ``MortarFriction.summary``."""
        if self.friction is None:
            return None
        return self.friction.summary([p.label for p in self.pairs])

    def reset_solver_state(self) -> None:
        """Drop the backend (its AMG hierarchy, warm start); every step also starts with
        a new one, so a step depends only on the saved state."""
        self.system.reset()

    # ------------------------------------------------------------------ geometry
    def _body_positions(self, u: np.ndarray, t: float) -> dict[str, np.ndarray]:
        """Every body's current coordinates ``(n, 3)`` [m] by name at ``u``, time ``t``."""
        parts = self.problem.dofmap.split(u)
        out = {}
        for b in self.problem.bodies:
            if b.kind == DEFORMABLE:
                out[b.name] = b.mesh.points + parts[b.name].reshape(-1, 3)
            else:
                out[b.name] = b.mesh.points + b.translation(t)
        return out

    def _positions(self, u: np.ndarray, t: float, k: int = 0
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Pair ``k``'s slave and master coordinates at ``u``, time ``t``."""
        X = self._body_positions(u, t)
        return X[self.pairs[k].sb.name], X[self.pairs[k].mb.name]

    def couplings(self, u: np.ndarray, t: float) -> list[MortarCoupling]:
        """Every pair's mortar integrals at the positions of ``u`` ``(N,)`` [m], time ``t``."""
        X = self._body_positions(u, t)
        with self.timers.phase("mortar"):
            return [mortar_coupling(X[p.sb.name], p.fs, X[p.mb.name], p.fm, p.search)
                    for p in self.pairs]

    def coupling(self, u: np.ndarray, t: float, k: int = 0) -> MortarCoupling:
        """Pair ``k``'s mortar integrals at the positions of ``u`` ``(N,)`` [m], time ``t``."""
        p = self.pairs[k]
        xs, xm = self._positions(u, t, k)
        with self.timers.phase("mortar"):
            return mortar_coupling(xs, p.fs, xm, p.fm, p.search)

    # ------------------------------------------------------------------ solves
    #: bodies' thermal strains, set by ``stepping/thermomechanics.py`` before each step);
    #: None: nothing added.
    thermal_force: np.ndarray | None = None

    def driven_displacement(self, t: float) -> np.ndarray:
        """The driven DOFs' prescribed displacements at ``t`` [s] ``(n_d,)`` [m] (in the
        order of ``d_dofs``): ``t`` times the constant velocities ``d_vel``, each velocity
        table's integral on its DOFs."""
        ud = t * self.d_vel
        for i, prof in self._d_tables:
            ud[i] = prof.displacement(t)
        return ud

    def external_force(self, t: float) -> np.ndarray | None:
        """The bodies' surface loads at ``t`` [s] as nodal forces [N] ``(N,)`` in the
        global DOFs (reference faces, small strain) plus :attr:`thermal_force`; None when
        no body has a load and there is no thermal force."""
        loaded = [b for b in self.problem.bodies if b.load is not None]
        if not loaded:
            return self.thermal_force
        f = np.zeros(self.N)
        for b in loaded:
            f[self.problem.dofmap.to_global(b.name, np.arange(b.n_dofs))] = b.load.forces(t)
        return f if self.thermal_force is None else f + self.thermal_force

    def _solve(self, cs: list[MortarCoupling], rows: list[np.ndarray], t: float,
               rtol: float | None = None, start: np.ndarray | None = None
               ) -> tuple[np.ndarray, list[np.ndarray], float]:
        """One solve with the rows ``rows[k]`` of each pair active; returns u ``(N,)``,
        each pair's multipliers of its rows and the seconds. A finite-strain body: Newton
        from ``start`` (``stepping/mortar_bodies.py``), every correction by this solve."""
        system = self.system
        C, cv = system.constraints(cs, rows, t, hierarchical=self.method == "eliminate")
        ud = self.driven_displacement(t)
        f_ext = self.external_force(t)
        tangential = K_lin = None
        if self.friction is not None:  # the stick rows after the normal ones, slip forces
            Ct, ct, te, td, f_slip, K_slip = self.friction.terms(self, cs, rows, t)
            C, cv = sp.vstack([C, Ct], format="csr"), np.concatenate([cv, ct])
            f_ext = f_slip if f_ext is None else f_ext + f_slip
            tangential = (te, td)
            # the slip nodes' linearized friction; a distributed run: K is this rank's
            # part, summed over the ranks, so the block is counted once (rank 0), as
            # the node-to-surface one (FrictionlessStepper._solve)
            K_lin = (self.K + K_slip).tocsr() if self.share is None or \
                self.share.rank == 0 else self.K
        if system.held_modes is not None:
            system.check_held(C, self.step + 1, self.friction is not None)
        t0 = time.perf_counter()
        if self.method == "eliminate":
            dm = self.problem.dofmap
            gnodes = np.concatenate([dm.to_global(p.sb.name, 3 * c.nodes[r]) // 3
                                     for p, c, r in zip(self.pairs, cs, rows, strict=True)])
            normals = np.concatenate([c.normals[r] for c, r in zip(cs, rows, strict=True)])
            d = np.concatenate([c.d[r] for c, r in zip(cs, rows, strict=True)])

        def solve(cv, ud, f, K=None, rtol=rtol):
            with self.timers.phase("solve"):
                if self.method == "eliminate":
                    return system.eliminate(self.K if K is None else K, C, cv, gnodes,
                                            normals, d, ud, self.step + 1, rtol, f, tangential)
                return system.saddle(self.K if K is None else K, C, cv, ud, self.step + 1, f)

        if self.bodies.linear:
            u, lam = solve(cv, ud, f_ext, K_lin)
        else:
            # Newton: each correction du at u solves K_T du = f with C (u + du) = c and
            # the driven DOFs at ud; C in the physical DOFs (C H^-1 u = C_phys u); with
            # friction C holds the stick rows and the slip nodes' linearized force
            # (f_slip - K_slip u) joins the residual and K_slip the tangent
            Cp = C if not system.h_bodies or self.method != "eliminate" else \
                system.constraints(cs, rows, t)[0]
            u, lam = self.bodies.newton(
                lambda K, u, f: solve(cv - Cp @ u, ud - u[self.d_dofs], f, K, None),
                self.u if start is None else start, f_ext, Cp, self.d_dofs,
                min(p.h for p in self.pairs),
                spring=None if self.friction is None else K_slip)
        split = np.cumsum([r.size for r in rows])
        if tangential is not None:  # the stick multipliers [Pa]
            self.lam_t = lam[split[-1]:]
        return u, np.split(lam[:split[-1]], split[:-1]), time.perf_counter() - t0

    # ------------------------------------------------------------------ the step
    def advance(self) -> MortarStepResult:
        """Solve the contact problem at t = (step + 1) dt."""
        t = (self.step + 1) * self.dt
        # one search at t; sub-steps with cut-backs for a finite-strain body
        solve_s, it, subs = self.bodies.advance(self._solve_at, self.time, t, self.dt,
                                                self.step + 1)
        self.step += 1
        self.time = t
        self.substeps_total += subs
        self.contact_iterations_total += it
        self.relaxations_total += self.last_relaxations
        return self._result(solve_s, it)

    def _solve_at(self, t: float) -> tuple[float, int]:
        self.system.reset()
        P = self.pairs
        active = [p.active.copy() for p in P]
        u = self.u
        fr = self.friction
        # frictionless: the first integrals at the predicted positions (module text)
        x_geo = self._predicted(t) if fr is None else u
        cs = self.couplings(u, t)
        if any(p.held for p in P):
            # a body held by contact only: its pairs' touching nodes (gap <= pen_tol at
            # the step's start) begin active; the search releases the pulling ones
            X = self._body_positions(u, t)
            for k, p in enumerate(P):
                if p.held:
                    active[k] |= p.gaps(cs[k], X) <= p.pen_tol
        if x_geo is not u:
            cs = self.couplings(x_geo, t)
            # the search starts from the set the prediction gives: the last set and the
            # nodes that penetrate at the predicted positions (module text)
            Xp = self._body_positions(x_geo, t)
            for k, p in enumerate(P):
                active[k] |= p.gaps(cs[k], Xp) < -p.pen_tol
        limit = self.max_iter
        if fr is not None:
            fr.begin(self, t, active)
            limit = fr.limit(self.max_iter)
        solve_s = 0.0
        # iterative backends: the active-set search at a loose tolerance; once the set is
        # unchanged, solves at the backend's own tolerance (1e-10) until the gaps at the
        # solution's own integrals are within pen_tol; once tight, tight
        schedule = active_set.SolveSchedule(_LOOSE_RTOL, tight=self.backend_name != "amg")
        geo_prev, u_prev = np.inf, None
        # frictionless: Anderson mixing of the re-projections with the set unchanged
        # (module text), over the pairs (x_geo, u): the integrals' positions, the solution,
        # on the surface DOFs fd; the last step's secants kept (a copy: a failed search
        # leaves the stepper's unchanged)
        accel, fd = None if self.accel is None else self.accel.copy(), self._face_dofs
        if accel is not None:
            accel.reset(keep_secants=True)
        self.last_relaxations = 0
        # the ping-pong guard's state per pair: flips of each multiplier node in this
        # (sub-)step, and the nodes it keeps active
        flips = [np.zeros(p.n, np.int64) for p in P]
        frozen = [np.zeros(p.n, dtype=bool) for p in P]
        # the active-node gaps are compared on the first pair's scale
        scale = [P[0].pen_tol / p.pen_tol for p in P]
        for it in range(1, limit + 1):  # noqa: B007 - returned after the loop
            rows = []
            for k, c in enumerate(cs):
                r = np.flatnonzero(P[k].usable(c) & active[k][c.nodes])
                # active nodes that lost their overlap are released
                keep = np.zeros_like(active[k])
                keep[c.nodes[r]] = True
                active[k] &= keep
                rows.append(r)
            u, lam_rows, s = self._solve(cs, rows, t, schedule.rtol, u)
            c_solved, x_geo_used = cs, x_geo
            solve_s += s
            lam = []
            for k, p in enumerate(P):
                lk = np.zeros(p.n)
                lk[cs[k].nodes[rows[k]]] = lam_rows[k]
                lam.append(lk)
            # the new configuration: integrals, gaps, the set's changes
            cs = self.couplings(u, t)
            X = self._body_positions(u, t)
            release, add, geo = [], [], 0.0
            for k, p in enumerate(P):
                g = p.gaps(cs[k], X)
                d = active_set.decide_set(active[k], lam[k], g, p.pen_tol, frozen[k])
                add.append(np.flatnonzero(d.add))
                # the contact core's ping-pong guard over the (sub-)step (module text)
                release.append(active_set.guard_flips(np.flatnonzero(d.release), add[k],
                                                      flips[k], frozen[k]))
                on = active[k] & np.isfinite(g)
                geo = max(geo, (float(np.abs(g[on]).max()) if on.any() else 0.0) * scale[k])
            settled = not any(r.size for r in release) and not any(a.size for a in add)
            if settled and any(f.any() for f in frozen):
                # a set held by the guard is accepted only if no frozen node pulls: those
                # are let go (released, their flips reset) and the search goes on
                for k in range(len(P)):
                    held = frozen[k].copy()
                    if active_set.unfreeze_pulling(active[k], lam[k], flips[k], frozen[k]):
                        release[k] = np.flatnonzero(held & ~frozen[k])
                        settled = False
            if fr is not None:
                # stick/slip after the solve, and the bound of its pressures for the next
                # (it converges with the sets and the gaps)
                changed = fr.after_solve(self, c_solved, rows, u, lam, self.lam_t)
                rest = not changed and settled and schedule.tight and geo <= P[0].pen_tol
                if fr.bound_settled(self, active, lam, outer=rest) and rest:
                    break
            elif settled and schedule.tight and geo <= P[0].pen_tol:
                break
            # the loose solves cannot bring the gaps below pen_tol (their error is above
            # it): once the set is unchanged, every solve is at the full tolerance
            was_tight = schedule.tight
            tightened = schedule.tighten(settled)
            if accel is not None and it >= limit // 2:
                # the mixing has not converged in half the iterations: the plain
                # re-projection with its relaxation from here on, the secants dropped
                accel = None
            if accel is not None:
                x_geo = u
                if settled and was_tight and geo > P[0].pen_tol:
                    if geo > _ANDERSON_RESTART * geo_prev:
                        accel.reset()
                    y = accel.step(x_geo_used[fd], u[fd])
                    if accel.size:  # else y is u's, whose integrals cs are
                        x_geo = u.copy()
                        x_geo[fd] = y
                        cs = self.couplings(x_geo, t)
                        self.last_relaxations += 1
                else:
                    # a set change or a loose solve: another map; no difference is taken
                    # across it (the secants stay: the map changed little)
                    accel.reset(keep_secants=True)
            elif (not tightened and settled and geo > P[0].pen_tol
                    and geo > _CYCLE_RATIO * geo_prev):
                # the re-projection does not contract (it alternates between two
                # configurations): the next integrals at the midpoint of the last two
                # solutions (a fixed-point iteration relaxed by 1/2); the accepted
                # solution is still one whose own integrals give gaps within pen_tol
                cs = self.couplings(0.5 * (u + u_prev), t)
                self.last_relaxations += 1
            geo_prev = geo if settled and schedule.tight else np.inf
            u_prev = u
            for k in range(len(P)):
                if fr is not None:
                    fr.set_change(k, release[k], add[k])
                active[k][release[k]] = False
                active[k][add[k]] = True
        else:
            if fr is not None and settled:
                raise fr.failure(self.step + 1, t, limit)
            gaps = [p.gaps(c, X) for p, c in zip(P, cs, strict=True)]
            gaps = np.concatenate([g[np.isfinite(g)] for g in gaps])
            pen = float(max(0.0, -gaps.min())) if gaps.size else 0.0
            raise RunFailure(
                f"mortar active set did not converge at step {self.step + 1} (t = {t:g} s) "
                f"after {limit} iterations"
                f"{'' if fr is None else fr.limit_note(self.max_iter)}: "
                f"{sum(a.size for a in add)} node(s) "
                f"penetrating (max {pen:.3g} m), {sum(r.size for r in release)} pulling, "
                f"active-node gap {geo:.3g} m; raise run.max_active_set_iterations or use "
                "smaller steps")
        X = self._body_positions(u, t)
        for b in self._bodies_in_pairs():
            if b.kind == DEFORMABLE:
                check_inversion(X[b.name], b.mesh.cells, self.step + 1)
        self.previous = (self.u, self.time)
        self.u = u
        if self.accel is not None:
            self.accel = accel if accel is not None else Anderson(_ANDERSON_DEPTH)
        # forces and pressures from the integrals of the solve (its equilibrium), gaps
        # from those at the final positions
        for k, p in enumerate(P):
            p.active, p.lam = active[k], lam[k]
            p.last_coupling, p.final_coupling = c_solved[k], cs[k]
        if fr is not None:
            fr.commit(self, active)
        self.time = t
        return solve_s, it

    def _surface_dofs(self) -> np.ndarray:
        """The global DOFs of the nodes of the pairs' deformable surfaces (slave and
        master faces), sorted ``(s,)``: the positions the mortar integrals read."""
        dm = self.problem.dofmap
        out = [np.zeros(0, np.int64)]
        for p in self.pairs:
            for b, f in ((p.sb, p.fs), (p.mb, p.fm)):
                if b.kind == DEFORMABLE:
                    nodes = np.unique(f)
                    out.append(dm.to_global(b.name, (3 * nodes[:, None] + np.arange(3)).ravel()))
        return np.unique(np.concatenate(out))

    def _predicted(self, t: float) -> np.ndarray:
        """The positions of the first integrals of the search at ``t`` [s] ``(N,)`` [m]:
        ``u`` plus the last search's increment scaled to the time step ``t - time``
        (``u`` itself before the first step, or when a resumed state has no previous
        one)."""
        if self.previous is None or not self.previous[1] < self.time:
            return self.u
        u0, t0 = self.previous
        return self.u + (t - self.time) / (self.time - t0) * (self.u - u0)

    def _bodies_in_pairs(self) -> list:
        """The bodies of the pairs (slave, master, pair after pair), then the others."""
        names = list(dict.fromkeys(n for p in self.pairs for n in (p.sb.name, p.mb.name)))
        names += [b.name for b in self.problem.bodies if b.name not in names]
        return [self.problem.body(n) for n in names]

    # ------------------------------------------------------------------ results
    def _result(self, solve_s: float, iters: int) -> MortarStepResult:
        t = self.time
        X = self._body_positions(self.u, t)
        dm = self.problem.dofmap
        parts = dm.split(self.u)
        r = self._sum(self.bodies.internal_force(self.u))  # every rank's elements
        f_ext = self.external_force(t)
        if f_ext is not None:  # the driven DOFs' reactions: what the load does not carry
            r = r - f_ext
        rparts = dm.split(r)
        force: dict[str, np.ndarray] = {}
        pressure: dict[str, np.ndarray] = {}
        gap: dict[str, np.ndarray] = {}

        def add(d: dict, name: str, v: np.ndarray) -> None:
            d[name] = v if name not in d else d[name] + v

        f_c = np.zeros(self.N)
        results, normal_forces, actives = [], [], []
        fr = self.friction
        floor = force_floor(self._sum(self.K.diagonal()), self.u)
        cone = []  # the frictional pairs' certificate arrays
        for k, p in enumerate(self.pairs):
            c, cf = p.last_coupling, p.final_coupling
            xs, xm = X[p.sb.name], X[p.mb.name]
            ns, nm = len(xs), len(xm)
            pos = np.searchsorted(c.nodes, np.flatnonzero(p.active))
            lam_c = np.zeros(c.nodes.size)
            lam_c[pos] = p.lam[p.active]
            # contact forces from the multipliers: slave -D^T (lam n), master +M^T (lam n)
            ln = lam_c[:, None] * c.normals
            rec = None
            if fr is not None and fr.multipliers(k, c) is not None:
                ln = ln + fr.multipliers(k, c)  # the tangential multipliers
                rec, arrays = fr.record(k, c, lam_c, p.active, floor)
                cone.append(arrays)
            f_s = -(c.D_full.T @ ln)
            f_m = c.M.T @ ln
            g = np.full(ns, np.nan)
            if cf.nodes.size:
                gj = np.einsum("ij,ij->i", cf.normals, cf.M @ xm - cf.D_full @ xs)
                ok = cf.d > 0
                g[cf.nodes[ok]] = gj[ok] / cf.d[ok]
            usable = np.zeros(ns, dtype=bool)
            usable[cf.nodes[p.usable(cf)]] = True
            pen = np.where(usable, -np.nan_to_num(g, nan=np.inf), -np.inf)
            max_pen = float(max(0.0, pen.max())) if ns else 0.0
            add(force, p.sb.name, f_s)
            add(force, p.mb.name, f_m)
            add(pressure, p.sb.name, np.where(p.active, p.lam, 0.0))
            if p.sb.name in gap:  # a body slave in two pairs: each pair's nodes
                gap[p.sb.name] = np.where(np.isnan(g), gap[p.sb.name], g)
            else:
                gap[p.sb.name] = g
            f_c[dm.to_global(p.sb.name, np.arange(3 * ns))] += f_s.ravel()
            if p.mb.kind == DEFORMABLE:
                f_c[dm.to_global(p.mb.name, np.arange(3 * nm))] += f_m.ravel()
            normal_forces.append(lam_c * c.d)
            actives.append(p.active[c.nodes])
            results.append(PairResult(
                slave=p.sb.name, master=p.mb.name, force=f_s.sum(axis=0),
                contact_nodes=int(p.active.sum()), max_penetration=max_pen,
                contact_area=p.contact_area(xs),
                tensile=tensile_ratio(normal_forces[-1], actives[-1]), friction=rec))
        bodies = {}
        friction_data = {} if fr is None else fr.point_data(self)
        for b in self._bodies_in_pairs():
            x, n = X[b.name], b.mesh.n_points
            if b.kind == DEFORMABLE:
                stress, vm = self.bodies.stresses(b, parts[b.name])
                rb = rparts[b.name].reshape(-1, 3).copy()
                if b.driven is not None:
                    rb[b.driven.nodes] = 0.0
                reaction = rb.sum(axis=0)
            else:
                stress = np.zeros((len(b.mesh.cells), 6))
                vm = von_mises(stress)
                reaction = np.full(3, np.nan)
            bodies[b.name] = BodyResult(
                points=x, displacement=x - b.mesh.points, von_mises=vm,
                stress=stress, contact_force=force.get(b.name, np.zeros((n, 3))),
                contact_pressure=pressure.get(b.name, np.zeros(n)),
                gap=gap.get(b.name, np.full(n, np.nan)), reaction_force=reaction,
                point_data=friction_data.get(b.name, {}))
        # the certificate: every pair's normal forces lambda_j d_j; equilibrium K u =
        # contact forces of all pairs
        cert = certify_mortar([q.max_penetration for q in results], normal_forces, actives,
                              r, f_c, self.d_dofs, floor, friction=cone)
        first = results[0]
        return MortarStepResult(
            step=self.step, time=t, bodies=bodies, force=first.force,
            contact_nodes=first.contact_nodes, max_penetration=first.max_penetration,
            contact_area=first.contact_area, solve_seconds=solve_s, iterations=iters,
            certificate=cert, pairs=tuple(results),
            contact=np.concatenate([p.active for p in self.pairs]))

