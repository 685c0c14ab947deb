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
import scipy.sparse as sp

from tetcontact.contact.frames import tangent_basis
from tetcontact.contact.project import project_to_surface
from tetcontact.errors import InputError, RunFailure
from tetcontact.stepping import active_set
from tetcontact.stepping.active_set import normal_rotation
from tetcontact.stepping.common import check_inversion, check_passed_through
from tetcontact.stepping.frictionless import FrictionlessOptions, FrictionlessStepper

__all__ = ["BOUND_TOL", "DIRECTION_TOL", "MAX_OUTER_ITERATIONS", "STICK_BAND",
           "CoulombStepper", "FrictionState", "FrictionalStepper", "FrictionlessOptions",
           "solve_coulomb_at"]

#: Outer (Tresca) convergence: the largest change of the slip bound mu lambda_i between two
#: outer iterates, relative to the largest bound.
BOUND_TOL = 1e-8
#: Inner convergence of the slip directions: largest change of a unit direction.
DIRECTION_TOL = 1e-8
#: Outer iterations per (sub-)step before ``RunFailure``.
MAX_OUTER_ITERATIONS = 200
#: Cap of the damped perpendicular stiffness c g/|s| of slip nodes, in units of the node's
#: own stiffness (the mean diagonal of K at its DOFs); never below the undamped g/|s|
#: (a softer tangent than Newton's made the directions diverge). Only the rate of the
#: iteration depends on it, not its fixed point.
SPRING_CAP = 1e3
#: CG tolerance of the solves of an outer iteration while the slip bound still changes by
#: more than ``LOOSE_UNTIL`` of its largest value (None: every solve at the backend's
#: tolerance). Convergence is only declared after solves at the backend's tolerance.
LOOSE_RTOL: float | None = 1e-6
LOOSE_UNTIL = 1e-4
#: Loose solves per outer iteration at most (then the backend's tolerance for the step).
LOOSE_INNER = 5
#: Hysteresis of stick -> slip: a stick node slips when its tangential force exceeds its
#: bound by more than this fraction of the largest bound (certificate.CONE_TOL is 1e-6 of
#: the largest normal force: this leaves it 1e-6 / (STICK_BAND mu) >= 2 for mu <= 10).
#: With the band at round-off (1e-10) a held slide never settled: its nodes sit on the
#: cone, and round-off flipped them between stick and slip (26-56 nodes cycling).
STICK_BAND = 5e-8


class FrictionState:
    """Tangential history of every source node (saved with the stepper's state).

    Attributes:
        anchor: Displacement at the last converged (sub-)step of each active node, the
            origin of its slip increment [m] ``shape=(n, 3)``.
        stick: Active nodes that stick ``shape=(n,)`` bool (False off contact).
        direction: Unit slip direction of slipping nodes ``shape=(n, 3)`` (zero elsewhere).
        tangential: Tangential nodal force of the target on the source [N] ``shape=(n, 3)``.
        slip: Accumulated tangential slip [m] ``shape=(n,)`` (sum of |s_i| over the steps).
        dissipation: Accumulated frictional dissipation sum mu lambda_i |s_i| [J].
        outer: Outer iterations of each completed step ``shape=(steps,)`` int64.
    """

    ARRAYS = ("anchor", "stick", "direction", "tangential", "slip", "outer")

    def __init__(self, n: int) -> None:
        self.anchor = np.zeros((n, 3))
        self.stick = np.zeros(n, dtype=bool)
        self.direction = np.zeros((n, 3))
        self.tangential = np.zeros((n, 3))
        self.slip = np.zeros(n)
        self.dissipation = 0.0
        self.outer = np.zeros(0, dtype=np.int64)

    def arrays(self) -> dict[str, np.ndarray]:
        return {"friction_" + k: getattr(self, k) for k in self.ARRAYS} | {
            "friction_dissipation": np.array([self.dissipation])}

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        self.anchor = np.array(arrays["friction_anchor"], dtype=np.float64)
        self.stick = np.array(arrays["friction_stick"], dtype=bool)
        self.direction = np.array(arrays["friction_direction"], dtype=np.float64)
        self.tangential = np.array(arrays["friction_tangential"], dtype=np.float64)
        self.slip = np.array(arrays["friction_slip"], dtype=np.float64)
        self.outer = np.array(arrays["friction_outer"], dtype=np.int64)
        self.dissipation = float(np.asarray(arrays["friction_dissipation"])[0])

    @classmethod
    def array_names(cls) -> tuple[str, ...]:
        return tuple("friction_" + k for k in cls.ARRAYS) + ("friction_dissipation",)


def _tangential_part(v: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """P v = v - (n . v) n, row by row ``(k, 3)``."""
    return v - np.einsum("ij,ij->i", v, normal)[:, None] * normal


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
    bound = np.where(active, mu * np.maximum(st.lam, 0.0), 0.0)
    # previously active nodes without a state (none: the arrays start at zero) stick
    flips = np.zeros(n, dtype=np.int64)
    frozen = np.zeros(n, dtype=bool)
    u = st.u
    cand = st.candidates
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
            d1 = np.einsum("ij,ij->i", t1[sl], direction[sl])
            d2 = np.einsum("ij,ij->i", t2[sl], direction[sl])
            a1 = np.einsum("ij,ij->i", t1[sl], anchor[sl])
            a2 = np.einsum("ij,ij->i", t2[sl], anchor[sl])
            k = spring[sl]
            m11, m12, m22 = k * (1.0 - d1 * d1), -k * d1 * d2, k * (1.0 - d2 * d2)
            i1, i2 = 3 * sl + 1, 3 * sl + 2
            Ks = sp.coo_matrix((np.concatenate([m11, m12, m12, m22]),
                                (np.concatenate([i1, i1, i2, i2]),
                                 np.concatenate([i1, i2, i1, i2]))), shape=(3 * n, 3 * n))
            f = np.zeros(3 * n)
            f[i1] = -bound[sl] * d1 + m11 * a1 + m12 * a2
            f[i2] = -bound[sl] * d2 + m12 * a1 + m22 * a2
            # a loose solve's round-off may flip a node at the edge of the cone back and
            # forth: after LOOSE_INNER loose solves in one outer iteration, tight ones
            tight = tight or _inner > LOOSE_INNER
            res = st._solve(R, fixed, vals, R.T @ u, forces=f, extra=Ks.tocsr(),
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
            slip_inc[nodes] = _tangential_part(u.reshape(-1, 3)[nodes] - anchor[nodes], nw)
            # ---- normal set (as without friction)
            proj = st._project(cand, u)
            gap = proj.signed_distance
            set_change = active_set.update_normal_set(cand, active, lam, frozen, proj, p, normal,
                                                  st.pen_tol, st.h, solves)
            release, add, geo_res = set_change.release, set_change.add, set_change.geo_res
            strict, relaxed = set_change.strict, set_change.relaxed
            # ---- stick / slip at the fixed bound
            # hysteresis (STICK_BAND): a stick node slips only beyond the band above its
            # bound; a slip node whose increment would change its force by less than the
            # band at its own stiffness is at rest on the cone: it keeps its direction,
            # which round-off would otherwise set
            fmag = np.linalg.norm(ft[sn], axis=1)
            ftol = max(STICK_BAND * float(bound.max()),
                       1e-10 * max(float(np.abs(lam).max()), 1e-300))
            over = fmag > bound[sn] + ftol
            to_slip = sn[over]
            smag = np.linalg.norm(slip_inc[sl], axis=1)
            still = smag * k_node[sl] <= ftol
            back = ~still & (np.einsum("ij,ij->i", slip_inc[sl], direction[sl]) <= 0.0)
            move = ~still & ~back
            to_stick = sl[back]
            keep = sl[move]
            new_dir = slip_inc[keep] / smag[move, None]
            # (a node with a zero bound carries no force: its direction does not matter)
            dd = np.where(bound[keep] > 0.0, np.abs(new_dir - direction[keep]).max(axis=1), 0.0)
            d_change = float(dd.max()) if keep.size else 0.0
            direction[keep] = new_dir
            grew = dd > last_dd[keep]
            damp[keep] = np.where(grew, np.minimum(2.0 * damp[keep], 1e6),
                                  np.maximum(0.5 * damp[keep], 1.0))
            last_dd[keep] = dd
            spring[keep] = np.minimum(damp[keep] * bound[keep] / smag[move],
                                      np.maximum(k_cap[keep], bound[keep] / smag[move]))
            direction[to_slip] = -ft[to_slip] / fmag[over, None]
            spring[to_slip] = k_cap[to_slip]
            last_dd[to_slip] = np.inf
            stick[to_slip] = False
            direction[to_stick] = 0.0
            stick[to_stick] = True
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
        new_bound = np.where(active, mu * np.maximum(lam, 0.0), 0.0)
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
    check_inversion(X + u.reshape(-1, 3), st.source.mesh.cells, st.step + 1)
    mag = np.linalg.norm(slip_inc, axis=1)
    # slip nodes at rest on the cone (the band above) stuck in this step
    stick = stick | (active & (mag * k_node <= ftol))
    # the normals the last solve enforced (in the current frame)
    solved = normal if rb is None else st._pl.rotate(normal)
    st.certify(u, active, lam, solved, gap, tangential=ft, mu=mu, slip_increment=slip_inc,
               stick=stick)
    if rb is not None:
        st._certify_body(q, lam[:, None] * solved + ft, active, st._pl.to_world(p), st._pl,
                         rb.motion.loads(t), u)
    U = u.reshape(-1, 3)
    slipping = active & ~stick
    fr.slip = fr.slip + np.where(slipping, mag, 0.0)
    fr.dissipation += float((bound * mag)[slipping].sum())
    fr.anchor = np.where(active[:, None], U, 0.0)
    fr.stick = stick & active
    fr.direction = np.where(slipping[:, None], direction, 0.0)
    fr.tangential = np.where(active[:, None], ft, 0.0)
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
        """summary.json's ``friction`` entry (None without friction): mu, the stick and
        slip nodes of the last step, the outer iterations of every step, the accumulated
        dissipation [J], the largest accumulated slip [m] and the bound tolerance."""
        fr = self.fric
        if fr is None:
            return None
        return {"mu": self.mu,
                "stick_nodes": int((fr.stick & self.active).sum()),
                "slip_nodes": int((~fr.stick & self.active).sum()),
                "outer_iterations": [int(k) for k in fr.outer],
                "dissipation": float(fr.dissipation),
                "max_slip": float(fr.slip.max()) if fr.slip.size else 0.0,
                "bound_tol": BOUND_TOL}


class CoulombStepper(FrictionalStepper):
    """Formulation ``"coulomb"``: the same arithmetic under the name that says it takes
    ``run.friction`` (its state says ``"coulomb"``)."""

    name = "coulomb"
