"""Coulomb friction on the frictionless active set: stick and slip by a Tresca fixed point.

:class:`FrictionalStepper` extends :class:`~tetcontact.stepping.frictionless.FrictionlessStepper`
with it when the friction coefficient mu is positive (mu = 0 is the frictionless path
exactly). Rigid, fixed targets; small strain; total displacement u from X.

Incremental (path-dependent) Coulomb law at every active node i, with n_i the target's
outward normal, P_i = I - n_i n_i^T, lambda_i >= 0 the normal nodal force, f_i the
tangential nodal force of the target on the source and

    s_i = P_i (u_i - a_i)        the slip increment since the last converged (sub-)step

(a_i: the displacement at the last converged (sub-)step, or, for a node that comes into
contact within the step, the displacement of its closest point on the target):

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
updated, g_i = mu lambda_i (one outer iteration). Converged, when after an inner loop no
node frozen active by the guard pulls and

    max_i |mu lambda_i - g_i| <= BOUND_TOL max_i mu lambda_i    and
    max_i |d_i^new - d_i| <= DIRECTION_TOL    (slip nodes with g_i > 0):

the stick/slip set is unchanged, |f_i| = mu lambda_i on slip nodes and f_i opposes s_i to
those tolerances. (Iterating the directions to convergence at every bound first took 2-4
times as many solves: the directions and the bound converge together.) Outer iterations
are counted per step (summary.json ``friction.outer_iterations``).
"""

from __future__ import annotations

import numpy as np

from tetcontact.contact.frames import tangent_basis
from tetcontact.contact.project import project_to_surface
from tetcontact.errors import InputError, RunFailure
from tetcontact.stepping import active_set
from tetcontact.stepping.active_set import normal_rotation
from tetcontact.stepping.common import check_inversion, check_passed_through
from tetcontact.stepping.frictionless import FrictionlessOptions, FrictionlessStepper
from tetcontact.stepping.tangential import (
    BOUND_TOL,
    DIRECTION_TOL,
    MAX_OUTER_ITERATIONS,
    SPRING_CAP,
    STICK_BAND,
    FrictionState,
    friction_summary,
    settled_stick,
    slip_block,
    slip_bound,
    tangential_part,
    update_stick_slip,
)

__all__ = ["BOUND_TOL", "DIRECTION_TOL", "MAX_OUTER_ITERATIONS", "STICK_BAND",
           "CoulombStepper", "FrictionState", "FrictionalStepper", "FrictionlessOptions",
           "solve_coulomb_at"]

# BOUND_TOL, DIRECTION_TOL, MAX_OUTER_ITERATIONS, SPRING_CAP, STICK_BAND and the
# tangential law itself: stepping/tangential.py (shared with the finite-strain extension)
#: CG tolerance of the solves of an outer iteration while the slip bound still changes by
#: more than ``LOOSE_UNTIL`` of its largest value (None: every solve at the backend's
#: tolerance). Convergence is only declared after solves at the backend's tolerance.
LOOSE_RTOL: float | None = 1e-6
LOOSE_UNTIL = 1e-4
#: Loose solves per outer iteration at most (then the backend's tolerance for the step).
LOOSE_INNER = 5


def solve_coulomb_at(st: FrictionlessStepper, t: float) -> tuple[float, int, int]:
    """The contact problem with Coulomb friction at time ``t`` [s] from the stepper's
    current state, which it replaces (``st.u``, ``st.active``, ... and ``st.fric``).

    Returns:
        (solve seconds, inner solves, outer iterations).

    Raises:
        RunFailure: the inner or the outer loop did not converge (the message gives the
            counts and the last residuals), or the checks of the frictionless step fail.
    """
    fr: FrictionState = st.fric
    mu = st.mu
    st._new_backend()
    X, n = st.X, st.n
    x_start = X + st.u.reshape(-1, 3)
    d_dofs = st.driven.dofs
    d_vals = st.driven.displacement(t)
    active = st.active.copy()
    p, normal = st.p.copy(), st.normal.copy()
    anchor = fr.anchor.copy()
    rb = st.rigid
    if rb is not None:
        # the anchors move with the target: a node that sticks follows its surface
        pl_start = rb.placement(st.q)
        q = rb.q_at(t, st.q)
        st._pl = rb.placement(q)
        x_start_b = pl_start.to_body(x_start)
        held = np.flatnonzero(active)
        anchor[held] = st._pl.to_world(pl_start.to_body(X[held] + anchor[held])) - X[held]
    stick = fr.stick & active
    direction = fr.direction.copy()
    bound = slip_bound(active, st.lam, mu)
    # previously active nodes without a state (none: the arrays start at zero) stick
    flips = np.zeros(n, dtype=np.int64)
    frozen = np.zeros(n, dtype=bool)
    u = st.u
    cand = st.candidates
    f_ext = st.external_force(t)
    seeded = st.seed_touching(active, p, normal, u)
    if seeded.size:  # they stick where they touch (as the nodes the set adds below)
        anchor[seeded] = p[seeded] - X[seeded]
        stick[seeded] = True
    k_node = st.stiffness_diagonal().reshape(-1, 3).mean(axis=1)  # [N/m]
    k_cap = SPRING_CAP * k_node
    spring = k_cap.copy()  # perpendicular stiffness g/|s| of each slip node [N/m]
    # damping of that Newton step per node: doubled where the direction's change grew
    damp = np.ones(n)
    last_dd = np.full(n, np.inf)
    solve_s = 0.0
    solves = 0
    geo_res = 0.0
    relaxed = False
    outer = 0
    tight = LOOSE_RTOL is None  # the solves of this outer iteration at the backend's rtol
    pulling = 0
    for outer in range(1, MAX_OUTER_ITERATIONS + 1):
        last_dd[:] = np.inf  # a new bound: the directions' changes start afresh
        for _inner in range(1, st.max_iter + 1):
            solves += 1
            nodes = np.flatnonzero(active)
            pw, nw = st._world(p[nodes], normal[nodes])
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
            tight = tight or _inner > LOOSE_INNER
            if f_ext is not None:
                f = f + R.T @ f_ext
            res = st._solve(R, fixed, vals, R.T @ u, forces=f, extra=blk.K.tocsr(),
                            rtol=None if tight else LOOSE_RTOL)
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
            slip_inc = np.zeros((n, 3))
            slip_inc[nodes] = tangential_part(u.reshape(-1, 3)[nodes] - anchor[nodes], nw)
            # ---- normal set (as without friction)
            proj = st._project(cand, u)
            gap = proj.signed_distance
            set_change = active_set.update_normal_set(cand, active, lam, frozen, proj, p, normal,
                                                  st.pen_tol, st.h, solves)
            release, add, geo_res = set_change.release, set_change.add, set_change.geo_res
            strict, relaxed = set_change.strict, set_change.relaxed
            # ---- stick / slip at the fixed bound (the hysteresis band: tangential.py)
            ss = update_stick_slip(sn, sl, ft, bound, lam, slip_inc, k_node, k_cap, stick,
                                   direction, spring, damp, last_dd)
            to_slip, to_stick, d_change, ftol = ss.to_slip, ss.to_stick, ss.d_change, ss.ftol
            same = (release.size == 0 and add.size == 0 and to_slip.size == 0
                    and to_stick.size == 0)
            if same and (strict or relaxed):  # the directions: checked with the bound
                break
            active_set.apply_set_change(set_change, cand, proj, active, p, normal, flips, frozen,
                                        x_start if rb is None else x_start_b,
                                        st._body(X + u.reshape(-1, 3)), st.target, st.step + 1)
            stick[release] = False
            direction[release] = 0.0
            # a node that touches within the step sticks at the closest point of the target
            # to where it was at the start of the step: independent of the iterate in which
            # it was added (exact for a node approaching along the normal)
            stick[add] = True
            direction[add] = 0.0
            if rb is None:
                anchor[add] = project_to_surface(st.target, x_start[add]).points - X[add]
            else:
                anchor[add] = st._pl.to_world(
                    project_to_surface(st.target, x_start_b[add]).points) - X[add]
            bound[add] = 0.0
        else:
            raise RunFailure(
                f"Coulomb friction: the inner active set did not converge at step "
                f"{st.step + 1} (t = {t:g} s, outer iteration {outer}) after {st.max_iter} "
                f"iterations: {add.size} node(s) penetrating, {release.size} pulling, "
                f"{to_slip.size + to_stick.size} changing between stick and slip; raise "
                "run.max_active_set_iterations or use smaller steps")
        new_bound = slip_bound(active, lam, mu)
        scale = float(new_bound.max())
        change = float(np.abs(new_bound - bound).max())
        # the ping-pong guard counts over the step, so it may freeze a node active that
        # pulls under a later bound (23 of 114 on a sliding tet10 hemisphere, and the step
        # was accepted): such nodes are unfrozen, and the step is not converged
        pull = frozen & active & (lam < -set_change.release_tol)
        pulling = int(pull.sum())
        if (change <= BOUND_TOL * scale and d_change <= DIRECTION_TOL and tight
                and pulling == 0):
            break
        frozen[pull] = False
        flips[pull] = 0
        # once the bound has nearly settled, every solve at the backend's tolerance
        tight = tight or change <= LOOSE_UNTIL * scale
        # a bound that stopped converging (no gain over two outer iterations: the sets
        # alternate between two states, a node joining and leaving the contact in every
        # other one) is relaxed for the rest of the step; converging ones are untouched
        bound = new_bound
    else:
        raise RunFailure(
            f"Coulomb friction: the Tresca fixed point did not converge at step {st.step + 1} "
            f"(t = {t:g} s) in {MAX_OUTER_ITERATIONS} outer iterations: the slip bound still "
            f"changes by {change:.3g} N ({change / max(scale, 1e-300):.3g} of its largest "
            f"value), {pulling} node(s) pulling; use smaller steps")
    free = cand[~active[cand]]
    x_end = X[free] + u.reshape(-1, 3)[free]
    if rb is None:
        check_passed_through(st.target, x_start[free], x_end, free, st.step + 1, st.pen_tol)
    else:
        check_passed_through(st.target, x_start_b[free], st._body(x_end), free, st.step + 1,
                             st.pen_tol)
    check_inversion(X + u.reshape(-1, 3), st.source.mesh.cells, st.step + 1, st.share)
    # slip nodes at rest on the cone (the band above) stuck in this step
    stick = settled_stick(stick, active, slip_inc, k_node, ftol)
    # the normals the last solve enforced (in the current frame)
    solved = normal if rb is None else st._pl.rotate(normal)
    st.certify(u, active, lam, solved, gap, external=f_ext, tangential=ft, mu=mu,
               slip_increment=slip_inc, stick=stick)
    if rb is not None:
        st._certify_body(q, lam[:, None] * solved + ft, active, st._pl.to_world(p), st._pl,
                         rb.motion.loads(t), u)
    fr.commit(active, stick, slip_inc, bound, direction, ft, u.reshape(-1, 3))
    st.u, st.active, st.p, st.normal, st.lam = u, active, p, normal, lam
    st.time = t
    st.frozen = int(frozen.sum())
    st.relaxed = bool(relaxed)
    st.last_geometric_residual = geo_res
    return solve_s, solves, outer


class FrictionalStepper(FrictionlessStepper):
    """The frictionless active set extended by Coulomb's tangential law: the registry's
    stepper of formulation ``"frictionless"`` with a friction coefficient above 0 (its
    state says ``"frictionless"``). Each (sub-)step iterates the slip bound around the
    normal active set (:func:`solve_coulomb_at`); with mu = 0 it is the frictionless
    stepper exactly."""

    takes_friction = True

    def __init__(self, context, options=None):
        super().__init__(context, options)
        if self.mu > 0.0:
            if self.rigid is not None and self.rigid.loaded.size:
                # the scenario refuses it first, naming the key
                raise InputError(f"a load-controlled rigid body ('{self.rigid.name}') with "
                                 "Coulomb friction is not available yet; prescribe its motion")
            self.fric = FrictionState(self.n)

    def _solve_substep(self, t: float) -> tuple[float, int, int]:
        if self.fric is None:
            return super()._solve_substep(t)
        return solve_coulomb_at(self, t)

    def friction_summary(self) -> dict | None:
        """summary.json's ``friction`` entry (``tangential.friction_summary``)."""
        return friction_summary(self.fric, self.mu, self.active)


class CoulombStepper(FrictionalStepper):
    """Formulation ``"coulomb"``: the same arithmetic under the name that says it takes
    ``run.friction`` (its state says ``"coulomb"``)."""

    name = "coulomb"
