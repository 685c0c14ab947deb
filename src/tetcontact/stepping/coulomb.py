"""Coulomb friction on the frictionless active set: stick and slip by a Tresca fixed point.

:class:`FrictionalStepper` extends :class:`~tetcontact.stepping.frictionless.FrictionlessStepper`
with it when the friction coefficient mu is positive (mu = 0 is the frictionless path
exactly). Rigid, fixed targets; small strain; total displacement u from X.

Incremental (path-dependent) Coulomb law at every active node i, with n_i the target's
outward normal, P_i = I - n_i n_i^T, lambda_i >= 0 the normal nodal force, f_i the
tangential nodal force of the target on the source and

    s_i = P_i (u_i - a_i)        the slip increment since the last converged (sub-)step

(a_i: the displacement at the last converged (sub-)step, or, for a node that comes into
contact within the step, the displacement of its closest point on the target; such a
node's bound is zero until the next outer iteration, so it enters as a slip node carrying
no force, or sticking where the contact is what holds the body, i.e. the driven DOFs do
not remove every rigid-body mode or the target is load-controlled):

    |f_i| <= mu lambda_i;   stick: s_i = 0;   slip: f_i = -mu lambda_i s_i / |s_i|.

Tresca fixed point (outer loop k): the slip bound g_i = mu lambda_i is taken from the
previous outer iterate (from the last converged step in the first one) and held fixed in
the inner problem, the frictionless active set extended to the tangential DOFs (the node's
DOFs rotated to (n, t1, t2) as for the normal constraint):

- stick nodes: all three rotated DOFs are Dirichlet DOFs, the tangential ones holding
  a_i (no slip increment); their tangential reactions are f_i;
- slip nodes: the normal DOF is a Dirichlet DOF, the tangential ones carry the nodal
  force -g_i d_i (d_i the slip direction of the previous inner iterate) plus its
  linearization in the slip, -k_i (I - d_i d_i^T)(s_i - s_i^0), k_i = c_i g_i / |s_i^0|
  (g_i / |s_i^0| is the Hessian of the convex dissipation g_i |s_i|: a symmetric,
  positive semi-definite 2x2 block in the node's (t1, t2) DOFs); it vanishes at the fixed
  point (s_i parallel to d_i). c_i >= 1 damps that Newton step: doubled at a node whose
  direction changed more than in the previous iteration, halved (down to 1) otherwise;
  k_i is capped at ``SPRING_CAP`` times the node's own stiffness (the mean diagonal of K
  at its DOFs) unless g_i / |s_i^0| is larger. Without the block the direction fixed
  point diverged or crawled (factor 0.9 per iteration) near the stick zone of a pressed
  block; undamped, it diverged at a reversal of the tangential load;

so every inner solve is one symmetric positive definite system for ``DirichletSolver``
(AMG-CG with the nodal frames). After each inner solve the sets are updated: a stick node
whose tangential reaction exceeds its bound by a hysteresis band (|f_i| > g_i + eta,
eta = ``STICK_BAND`` max_j g_j, at least 1e-10 max_j |lambda_j|) slips along -f_i; a slip
node whose slip increment changes its force by at most eta at the node's own stiffness
(|s_i| k_i <= eta, k_i the mean diagonal of K at its DOFs) rests on the cone (keeps d_i
and its force; recorded as sticking when the step is accepted); a slip node whose slip
increment turned against its direction (s_i . d_i <= 0) sticks; the other slip nodes take
d_i = s_i / |s_i|; the normal set is updated as without friction (a node its ping-pong
guard froze active and that pulls after the inner loop is unfrozen, and the step is not
converged).
The inner loop ends as soon as no set changed (normal, stick, slip); the bound is then
updated, g_i = mu lambda_i (one outer iteration). A solve that changed a set updates the
bound as well before the next (a node just added: zero), so the bound converges with
the sets (docs/method.md). Converged, when after an inner loop no node frozen active by
the guard pulls and

    max_i |mu lambda_i - g_i| <= BOUND_TOL max_i mu lambda_i    and
    max_i |d_i^new - d_i| <= DIRECTION_TOL    (slip nodes with g_i > 0):

the stick/slip set is unchanged, |f_i| = mu lambda_i on slip nodes and f_i opposes s_i to
those tolerances. (Iterating the directions to convergence at every bound first took 2-4
times as many solves: the directions and the bound converge together.) Outer iterations
are counted per step (summary.json ``friction.outer_iterations``).

A load-controlled rigid target (stepping/rigid_body.py): after each inner solve its
load-controlled coordinates are condensed at the fixed sets and bound
(:meth:`FrictionalStepper._balance_friction`: a unit dq moves the closest points and the
anchors the body carries, so the stick nodes' tangential values and the slip nodes'
linearized force; the balance takes the tangential forces), and the inner loop ends only
when, besides the sets, the body is balanced and did not move by more than ``pen_tol``.
A load a settled bound cannot hold stops the step (``RigidPart.unheld``, RunFailure).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.contact.frames import tangent_basis
from tetcontact.contact.project import project_to_surface
from tetcontact.errors import RunFailure
from tetcontact.stepping import active_set
from tetcontact.stepping.active_set import normal_rotation
from tetcontact.stepping.frictionless import FrictionlessOptions, FrictionlessStepper
from tetcontact.stepping.tangential import (
    BOUND_TOL,
    DIRECTION_TOL,
    MAX_OUTER_ITERATIONS,
    SPRING_CAP,
    STICK_BAND,
    FrictionState,
    carried_anchors,
    friction_summary,
    settled_stick,
    slip_block,
    slip_bound,
    tangential_forces,
    tangential_part,
    update_stick_slip,
)

__all__ = ["BOUND_TOL", "DIRECTION_TOL", "MAX_OUTER_ITERATIONS", "STICK_BAND",
           "CoulombStepper", "FrictionState", "FrictionalStepper", "FrictionlessOptions"]

# BOUND_TOL, DIRECTION_TOL, MAX_OUTER_ITERATIONS, SPRING_CAP, STICK_BAND and the
# tangential law itself: stepping/tangential.py (shared with the finite-strain extension)
#: CG tolerance of the solves of an outer iteration while the slip bound still changes by
#: more than ``LOOSE_UNTIL`` of its largest value (None: every solve at the backend's
#: tolerance; the schedule is ``active_set.SolveSchedule``). Convergence is only declared
#: after solves at the backend's tolerance.
LOOSE_RTOL: float | None = active_set.LOOSE_RTOL
LOOSE_UNTIL = 1e-4
#: Loose solves per outer iteration at most (then the backend's tolerance for the step).
LOOSE_INNER = 5


class FrictionalStepper(FrictionlessStepper):
    """The frictionless active set extended by Coulomb's tangential law: the registry's
    stepper of formulation ``"frictionless"`` with a friction coefficient above 0 (its
    state says ``"frictionless"``). Each (sub-)step iterates the slip bound around the
    normal active set (:meth:`_solve_coulomb_at`); with mu = 0 it is the frictionless
    stepper exactly."""

    takes_friction = True

    def __init__(self, context, options=None):
        super().__init__(context, options)
        if self.mu > 0.0:
            self.fric = FrictionState(self.n)
        # whether the driven DOFs alone hold the body (no load-controlled target): then a
        # node that comes into contact need not stick to keep the solve regular
        self.held_without_contact = self.held_by_driven and (
            self.rigid is None or self.rigid.loaded.size == 0)

    def _solve_substep(self, t: float) -> tuple[float, int, int]:
        if self.fric is None:
            return super()._solve_substep(t)
        return self._solve_coulomb_at(t)

    def _solve_coulomb_at(self, t: float) -> tuple[float, int, int]:
        """The contact problem with Coulomb friction at time ``t`` [s] from the stepper's
        current state, which it replaces (``self.u``, ``self.active``, ... and ``self.fric``).

        Returns:
            (solve seconds, inner solves, outer iterations).

        Raises:
            RunFailure: the inner or the outer loop did not converge (the message gives the
                counts and the last residuals), or the checks of the frictionless step fail.
        """
        fr: FrictionState = self.fric
        mu = self.mu
        self._new_backend()
        X, n = self.X, self.n
        x_start = X + self.u.reshape(-1, 3)
        d_dofs = self.driven.dofs
        d_vals = self.driven.displacement(t)
        active = self.active.copy()
        p, normal = self.p.copy(), self.normal.copy()
        anchor = fr.anchor.copy()
        rb = self.rigid
        # a load-controlled body: its coordinates converge with the sets (_balance_friction)
        controlled = rb is not None and rb.loaded.size > 0
        loads = rb.motion.loads(t) if controlled else None
        if rb is not None:
            # the anchors move with the target: a node that sticks follows its surface
            pl_start = rb.placement(self.q)
            q = rb.q_at(t, self.q)
            self._pl = rb.placement(q)
            x_start_b = pl_start.to_body(x_start)
            held = np.flatnonzero(active)
            anchor[held] = self._pl.to_world(pl_start.to_body(X[held] + anchor[held])) - X[held]
        stick = fr.stick & active
        direction = fr.direction.copy()
        bound = slip_bound(active, self.lam, mu)
        # previously active nodes without a state (none: the arrays start at zero) stick
        flips = np.zeros(n, dtype=np.int64)
        frozen = np.zeros(n, dtype=bool)
        u = self.u
        cand = self.candidates
        f_ext = self.external_force(t)
        seeded = self.seed_touching(active, p, normal, u)
        if seeded.size:  # they stick where they touch (as the nodes the set adds below)
            anchor[seeded] = p[seeded] - X[seeded]
            stick[seeded] = True
        k_node = self.stiffness_diagonal().reshape(-1, 3).mean(axis=1)  # [N/m]
        k_cap = SPRING_CAP * k_node
        # perpendicular stiffness g/|s| of each slip node [N/m]
        spring = fr.initial_springs(k_cap, loaded=controlled)
        # damping of that Newton step per node: doubled where the direction's change grew
        damp = np.ones(n)
        last_dd = np.full(n, np.inf)
        solve_s = 0.0
        solves = 0
        geo_res = 0.0
        relaxed = False
        outer = 0
        schedule = active_set.SolveSchedule(LOOSE_RTOL)  # tight: at the backend's rtol
        pulling = 0
        for outer in range(1, MAX_OUTER_ITERATIONS + 1):
            last_dd[:] = np.inf  # a new bound: the directions' changes start afresh
            for _inner in range(1, self.max_iter + 1):
                solves += 1
                nodes = np.flatnonzero(active)
                if controlled and not nodes.size:
                    # no contact: nothing holds the body; its force moves it to the first one
                    q = rb.move_to_contact(self.target, q, loads,
                                           X[cand] + u.reshape(-1, 3)[cand], self.pen_tol,
                                           self.step + 1, t)
                    self._pl = rb.placement(q)
                pw, nw = self._world(p[nodes], normal[nodes])
                R = normal_rotation(n, nodes, nw)
                t1 = np.zeros((n, 3))
                t2 = np.zeros((n, 3))
                if nodes.size:
                    t1[nodes], t2[nodes] = tangent_basis(nw)
                sn = nodes[stick[nodes]]
                sl = nodes[~stick[nodes]]
                c_vals = np.einsum("ij,ij->i", nw, pw - X[nodes])
                fixed = np.concatenate([d_dofs, 3 * nodes, 3 * sn + 1, 3 * sn + 2])
                vals = np.concatenate([
                    d_vals, c_vals, np.einsum("ij,ij->i", t1[sn], anchor[sn]),
                    np.einsum("ij,ij->i", t2[sn], anchor[sn])])
                # slip nodes: the friction force -g s/|s| linearized at the last slip s0 along
                # d = s0/|s0|: -g d - k (I - d d^T)(s - s0), k = g/|s0| (capped), s = P(u - a);
                # k (I - d d^T) in the (t1, t2) DOFs keeps the system symmetric positive
                # definite, and at the fixed point (s parallel to d) it carries no force
                blk = slip_block(sl, t1, t2, direction, spring, n)
                a1 = np.einsum("ij,ij->i", t1[sl], anchor[sl])
                a2 = np.einsum("ij,ij->i", t2[sl], anchor[sl])
                i1, i2, m11, m12, m22 = blk.i1, blk.i2, blk.m11, blk.m12, blk.m22
                f = np.zeros(3 * n)
                f[i1] = -bound[sl] * blk.d1 + m11 * a1 + m12 * a2
                f[i2] = -bound[sl] * blk.d2 + m12 * a1 + m22 * a2
                # a loose solve's round-off may flip a node at the edge of the cone back and
                # forth: after LOOSE_INNER loose solves in one outer iteration, tight ones
                schedule.tighten(_inner > LOOSE_INNER)
                if f_ext is not None:
                    f = f + R.T @ f_ext
                res = self._solve(R, fixed, vals, R.T @ u, forces=f, extra=blk.K.tocsr(),
                                rtol=schedule.rtol)
                solve_s += res.seconds
                u = R @ res.u
                nd, na, ns = d_dofs.size, nodes.size, sn.size
                lam = np.zeros(n)
                lam[nodes] = res.reactions[nd:nd + na]
                ft = np.zeros((n, 3))
                r1 = res.reactions[nd + na:nd + na + ns]
                r2 = res.reactions[nd + na + ns:]
                ft[sn] = r1[:, None] * t1[sn] + r2[:, None] * t2[sn]
                ft[sl] = -bound[sl, None] * direction[sl]
                moved = False
                ft_solved = ft
                short = -1
                if controlled and nodes.size:
                    bal = self._balance_friction(R, fixed, d_vals.size, nodes, sn, sl, t1, t2,
                                                 blk.K.tocsr(), nw, pw, u, lam, ft, anchor,
                                                 q, loads, t, k_node)
                    solve_s += bal.seconds
                    u, lam, ft, ft_solved, q, moved, short = (
                        bal.u, bal.lam, bal.ft, bal.ft_solved, bal.q, bal.moved, bal.short)
                    nw = self._pl.rotate(normal[nodes])  # carried by the body
                slip_inc = np.zeros((n, 3))
                slip_inc[nodes] = tangential_part(u.reshape(-1, 3)[nodes] - anchor[nodes], nw)
                # ---- normal set (as without friction)
                proj = self._project(cand, u, exact=active[cand])
                gap = proj.signed_distance
                set_change = active_set.update_normal_set(cand, active, lam, frozen, proj, p,
                                                          normal, self.pen_tol, self.h, solves)
                release, add, geo_res = set_change.release, set_change.add, set_change.geo_res
                strict, relaxed = set_change.strict, set_change.relaxed
                # ---- stick / slip at the fixed bound (the hysteresis band: tangential.py)
                ss = update_stick_slip(sn, sl, ft, bound, lam, slip_inc, k_node, k_cap, stick,
                                       direction, spring, damp, last_dd)
                to_slip, to_stick, d_change, ftol = ss.to_slip, ss.to_stick, ss.d_change, ss.ftol
                same = (release.size == 0 and add.size == 0 and to_slip.size == 0
                        and to_stick.size == 0)
                if controlled and same and (strict or relaxed) and not moved and short < 0:
                    # the body's balance with the forces the solve applied (the slip nodes'
                    # linearized part included), at the re-projected closest points (a
                    # load this bound cannot hold: as near as it holds, the bound decides)
                    moved = not self._balanced(
                        q, lam[:, None] * self._pl.rotate(normal) + ft_solved, active, p,
                        loads, u)
                if same and (strict or relaxed) and not moved:
                    # the directions: checked with the bound
                    break
                active_set.apply_set_change(set_change, cand, proj, active, p, normal, flips,
                                            frozen, x_start if rb is None else x_start_b,
                                            self._body(X + u.reshape(-1, 3)), self.target,
                                            self.step + 1)
                stick[release] = False
                direction[release] = 0.0
                # a node that touches within the step is anchored at the closest point of
                # the target to where it was at the start of the step: independent of the
                # iterate in which it was added (exact for a node approaching along the
                # normal). Its bound is zero in the next solve, so it slips freely there
                # (stuck at a zero bound it slipped at the next solve,
                # pulled and was added again: 21 solves in one outer iteration of a sliding
                # hemisphere); it sticks only where the contact is what holds the body
                stick[add] = not self.held_without_contact
                direction[add] = 0.0
                if rb is None:
                    anchor[add] = project_to_surface(self.target, x_start[add]).points - X[add]
                else:
                    anchor[add] = self._pl.to_world(
                        project_to_surface(self.target, x_start_b[add]).points) - X[add]
                # the bound of this solve's normal forces for the next: it converges with
                # the sets
                bound = slip_bound(active, lam, mu)
                bound[add] = 0.0
            else:
                raise RunFailure(
                    f"Coulomb friction: the inner active set did not converge at step "
                    f"{self.step + 1} (t = {t:g} s, outer iteration {outer}) after {self.max_iter} "
                    f"iterations: {add.size} node(s) penetrating, {release.size} pulling, "
                    f"{to_slip.size + to_stick.size} changing between stick and slip; raise "
                    "run.max_active_set_iterations or use smaller steps")
            new_bound = slip_bound(active, lam, mu)
            scale = float(new_bound.max())
            change = float(np.abs(new_bound - bound).max())
            # the ping-pong guard counts over the step, so it may freeze a node active that
            # pulls under a later bound (23 of 114 on a sliding tet10 hemisphere, and the step
            # was accepted): such nodes are unfrozen, and the step is not converged
            pulling = active_set.unfreeze_pulling(active, lam, flips, frozen)
            if (change <= BOUND_TOL * scale and d_change <= DIRECTION_TOL and schedule.tight
                    and pulling == 0):
                if controlled and short >= 0:  # the settled bound does not hold the load
                    raise rb.unheld(self.step + 1, t, short)
                break
            # once the bound has nearly settled, every solve at the backend's tolerance
            schedule.tighten(change <= LOOSE_UNTIL * scale)
            bound = new_bound
        else:
            raise RunFailure(
                f"Coulomb friction: the Tresca fixed point did not converge at step "
                f"{self.step + 1} (t = {t:g} s) in {MAX_OUTER_ITERATIONS} outer iterations: "
                f"the slip bound still changes by {change:.3g} N "
                f"({change / max(scale, 1e-300):.3g} of its largest value), {pulling} node(s) "
                "pulling; use smaller steps")
        self._check_path(active, u, x_start if rb is None else x_start_b)
        # slip nodes at rest on the cone (the band above) stuck in this step
        stick = settled_stick(stick, active, slip_inc, k_node, ftol)
        # the normals the last solve enforced (in the current frame)
        solved = normal if rb is None else self._pl.rotate(normal)
        self.certify(u, active, lam, solved, gap, external=f_ext, tangential=ft, mu=mu,
                   slip_increment=slip_inc, stick=stick)
        if rb is not None:
            self._certify_body(q, lam[:, None] * solved + ft, active, self._pl.to_world(p),
                               self._pl, rb.motion.loads(t), u)
        fr.commit(active, stick, slip_inc, bound, direction, ft, u.reshape(-1, 3))
        self.u, self.active, self.p, self.normal, self.lam = u, active, p, normal, lam
        self.time = t
        self.frozen = int(frozen.sum())
        self.relaxed = bool(relaxed)
        self.last_geometric_residual = geo_res
        return solve_s, solves, outer

    def _balance_friction(self, R, fixed: np.ndarray, nd: int, nodes: np.ndarray,
                          sn: np.ndarray, sl: np.ndarray, t1: np.ndarray, t2: np.ndarray,
                          spring, nw: np.ndarray, pw: np.ndarray, u: np.ndarray,
                          lam: np.ndarray, ft: np.ndarray, anchor: np.ndarray, q: np.ndarray,
                          loads: np.ndarray, t: float, k_node: np.ndarray) -> _Balanced:
        """The load-controlled components at the fixed stick/slip sets and slip bound by
        condensation (stepping/rigid_body.py, the frictionless ``_balance`` with the
        tangential law): a unit dq_k moves the active nodes' closest points (normal
        constraints) and their anchors (``RigidPart.unit_motion``: the stick nodes'
        tangential DOFs and the slip nodes' linearized force, ``tangential.
        carried_anchors``); the body's balance takes the normal and tangential forces.
        The placement ``_pl`` and the active nodes' ``anchor`` (displacements [m] ``(n,
        3)``, in place) follow dq.

        Args:
            R, fixed: The solve's frames and constrained DOFs (nd driven ones first, the
                normal DOFs of ``nodes``, the stick nodes' t1 then t2 DOFs).
            sn, sl: Stick and slip nodes; t1, t2: tangent bases ``(n, 3)``; spring: the
                slip block ``(3n, 3n)`` [N/m] CSR; nw, pw: the active nodes' normals and
                closest points [m] ``(a, 3)``.
            u, lam, ft: The solve's displacement [m] ``(3n,)``, normal forces [N]
                ``(n,)`` and tangential forces [N] ``(n, 3)`` (slip nodes: -g d).
            q: The body's coordinates; loads: its loads ``(m,)`` [N, N m].
            k_node: Each node's own stiffness [N/m] ``(n,)``.
        """
        rb, pl, X, n = self.rigid, self._pl, self.X, self.n
        seconds = 0.0
        a_r = np.zeros(3 * n)
        a_r[3 * sl + 1] = np.einsum("ij,ij->i", t1[sl], anchor[sl])
        a_r[3 * sl + 2] = np.einsum("ij,ij->i", t2[sl], anchor[sl])
        # the slip nodes' linearized force -k (I - d d^T)(s - s0) beyond -g d: the solve's
        # equilibrium has it (zero at the fixed point, s parallel to d)
        no_stick = np.zeros(0, np.int64)
        ft_solved = ft + tangential_forces(no_stick, sl, t1, t2, np.zeros(0),
                                           -(spring @ (R.T @ u - a_r)))
        R0 = rb.resultant(lam[nodes, None] * nw + ft_solved[nodes], pw, pl)[rb.loaded]
        S = np.zeros((rb.loaded.size, rb.loaded.size))
        carried = X[nodes] + anchor[nodes]
        du, dlam, dft = [], [], []
        for j, k in enumerate(rb.loaded):
            da = np.zeros((n, 3))
            da[nodes] = rb.unit_motion(k, carried, pl)
            t_vals, f_k, da_r = carried_anchors(sn, sl, t1, t2, spring, da)
            vals = np.zeros(fixed.size)
            vals[nd:nd + nodes.size] = rb.unit_values(k, nw, pw, pl)
            vals[nd + nodes.size:] = t_vals
            res = self._solve(R, fixed, vals, np.zeros(3 * n), forces=f_k, extra=spring)
            seconds += res.seconds
            lk = res.reactions[nd:nd + nodes.size]
            fk = tangential_forces(sn, sl, t1, t2, res.reactions[nd + nodes.size:],
                                   -(spring @ (res.u - da_r)))
            S[:, j] = rb.resultant(lk[:, None] * nw + fk[nodes], pw, pl)[rb.loaded]
            du.append(R @ res.u)
            dlam.append(lk)
            dft.append(fk)
        arm = float(np.linalg.norm(pw - pl.point, axis=1).max())
        lengths = np.where(rb.loaded < 3, 1.0, arm)
        dq, short = rb.friction_increment(S, -(loads + R0), self.step + 1, t, self.reach(),
                                          lengths, float(k_node[nodes].sum()))
        u = u + np.column_stack(du) @ dq
        lam = lam.copy()
        lam[nodes] += np.column_stack(dlam) @ dq
        dft_q = np.tensordot(dq, np.stack(dft), axes=1)
        ft_solved = ft_solved + dft_q
        ft = ft.copy()
        ft[sn] += dft_q[sn]  # (the slip nodes' force stays -g d)
        q = q.copy()
        q[rb.loaded] += dq
        self._pl = rb.placement(q)
        anchor[nodes] = self._pl.to_world(pl.to_body(carried)) - X[nodes]
        return _Balanced(seconds, u, lam, ft, ft_solved, q,
                         bool(np.abs(dq * lengths).max() > self.pen_tol), short)

    def friction_summary(self) -> dict | None:
        """summary.json's ``friction`` entry (``tangential.friction_summary``)."""
        return friction_summary(self.fric, self.mu, self.active)


@dataclass(frozen=True)
class _Balanced:
    """:meth:`FrictionalStepper._balance_friction`'s result: solve seconds, u [m]
    ``(3n,)``, lambda [N] ``(n,)``, the tangential forces [N] ``(n, 3)`` (slip nodes: -g
    d) and those the solve applied (their linearized part too), q ``(6,)``, whether
    the body moved by more than ``pen_tol`` (a rotation at the farthest active node), and
    the load-controlled component that this bound cannot hold (-1: none;
    ``RigidPart.friction_increment``)."""

    seconds: float
    u: np.ndarray
    lam: np.ndarray
    ft: np.ndarray
    ft_solved: np.ndarray
    q: np.ndarray
    moved: bool
    short: int


class CoulombStepper(FrictionalStepper):
    """Formulation ``"coulomb"``: the same arithmetic under the name that says it takes
    ``run.friction`` (its state says ``"coulomb"``)."""

    name = "coulomb"
