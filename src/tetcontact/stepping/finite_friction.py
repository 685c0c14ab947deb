"""Coulomb friction at finite strain: the finite-strain Newton extended by the tangential
law of stepping/tangential.py, as stepping/coulomb.py extends the small-strain active set.

:class:`FiniteStrainFrictionalStepper` is the registry's stepper of formulation
``"frictionless"`` for a material that is not linear when ``run.friction`` is above 0;
rigid targets, fixed, in prescribed motion or load-controlled (the body's coordinates
condensed out of each Newton correction with the tangential law,
``FiniteStrainStepper._condense``; the anchors follow the body, :meth:`SubstepFriction.
follow`); total Lagrangian (stepping/finite_strain.py).

**Slip measure (frame-indifferent).** The slip increment of an active node i is the
motion of its material point against the target's surface since the start of the
(sub-)step, in the tangent plane of the target at its current closest point:

    s_i = P_i (x_i - a_i),    P_i = I - n_i n_i^T,   x_i = X_i + u_i

with a_i the node's contact point on the target at the start of the (sub-)step (its
closest point p_i there; for a node that touches within the sub-step, the closest point
of the target to where the node was at its start). a_i is a point of the target, not a
displacement from X: s_i is the relative tangential displacement of the two surfaces, so
it does not depend on the body's total (rigid) motion in the global frame, and for a
target that moves it is the point carried by the target (a fixed target: its position;
a moving rigid body's anchors are kept in its body frame and placed with it at each
sub-step, ``SubstepFriction.place_anchors``). (The small-strain extension's
s_i = P_i (u_i - a_i) with a_i the node's displacement is the same quantity to first
order.)

**The sub-step.** One Newton loop (:meth:`FiniteStrainStepper._newton_loop`) in which the
slip bound g_i = mu lambda_i converges with the iterates (the bound of the last
converged (sub-)step first; after each solve the bound of its normal forces): at each
iterate u^k

- the normal set is updated as without friction; then the stick/slip sets after the last
  solve, by the rule of :func:`~tetcontact.stepping.tangential.update_stick_slip` (the
  hysteresis band STICK_BAND; a node's own stiffness is the mean diagonal of K_T(0) at
  its DOFs);
- stick nodes: their two tangential DOFs (in the frame n_i, t1, t2 of their normal) join
  the constrained DOFs, du_t = t . (a_i - x_i^k), so that the node returns to its anchor
  in the tangent plane; their reactions are the tangential forces f_i;
- slip nodes: their tangential DOFs carry the force -g_i d_i and the stiffness
  k_i (I - d_i d_i^T) of :func:`~tetcontact.stepping.tangential.slip_block` (the Newton
  linearization of -g_i s_i / |s_i| in the slip, damped and capped), in the residual
  R = f_int - f_fric and in the tangent K_T + K_s; a slip node at rest on the cone (the
  band: it keeps its direction, so its force is constant) has none (K_s = 0 there);
- the normal set has the ping-pong guard of the small-strain loop (MAX_FLIPS flips in a
  sub-step freeze a node active; a frozen node that pulls after a Newton loop is let go
  and the sub-step is not converged);
- the bound is that of the last solve's normal forces, g_i = mu max(lambda_i, 0);
- Newton has converged when the normal and the stick/slip sets did not change at the
  iterate, the bound by at most BOUND_TOL of its largest value and the directions by at
  most DIRECTION_TOL (the criterion of the small-strain extension), the constraints hold
  to 1e-6 h and the residual and increment tests of the frictionless Newton hold.

The bound then equals mu lambda of the converged iterate. A frozen node that pulls
after the loop is let go and the loop runs again (an outer iteration, counted in the
summary's ``friction.outer_iterations``: 1 per step otherwise). No convergence in
MAX_OUTER_ITERATIONS outer iterations, or a Newton loop that fails, cuts the sub-step
back (load-step control). (The bound held fixed through whole Newton loops, a Tresca
fixed point around Newton, converges to the same answer in more Newton iterations:
docs/performance.md.)
The accepted sub-step's certificate includes the cone and the stick nodes' slip; its
slip and dissipation sum_i g_i |s_i| (slip nodes) are added to the tangential history
(``FrictionState``, saved with the state: resume stays bitwise), whose anchors become
the contact points p_i of the active nodes.
"""

from __future__ import annotations

import numpy as np

from tetcontact.contact.frames import tangent_basis
from tetcontact.contact.project import project_to_surface
from tetcontact.stepping.active_set import guard_flips, unfreeze_pulling
from tetcontact.stepping.finite_strain import (
    FiniteStrainOptions,
    FiniteStrainStepper,
    NewtonFailure,
)
from tetcontact.stepping.tangential import (
    BOUND_TOL,
    DIRECTION_TOL,
    MAX_OUTER_ITERATIONS,
    SPRING_CAP,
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

__all__ = ["FiniteStrainFrictionalStepper", "FiniteStrainOptions", "SubstepFriction"]


class SubstepFriction:
    """The tangential law of one sub-step as the Newton loop sees it (its state carries
    over the outer iterations of the sub-step).

    Args:
        st: The stepper (its ``fric``, ``mu``, ``X``, ``n``, ``target``, ``state_``).
        k_node: Each node's own stiffness [N/m] ``(n,)``.

    Attributes:
        bound: The slip bound g [N] ``(n,)``: mu max(lambda, 0) of the last solve (the
            last converged (sub-)step's before the first).
        bound_change, bound_scale: Its largest change at the last update and its largest
            value then [N].
        stick, direction, anchor: The stick set ``(n,)``, slip directions and anchors
            (target points) [m] ``(n, 3)``.
        ft: Tangential forces of the last solve [N] ``(n, 3)``.
        slip_inc: Slip increments at the last update [m] ``(n, 3)``.
        changed: Whether the last update changed the stick/slip sets.
        d_change: Its largest change of a slip direction; ftol: its band [N].
    """

    def __init__(self, st: FiniteStrainFrictionalStepper, k_node: np.ndarray) -> None:
        fr, s0, n = st.fric, st.state_, st.n
        self.st, self.n, self.X = st, n, st.X
        self.was_active = s0.active.copy()
        self.start_anchor = fr.anchor.copy()
        self.start_stick = fr.stick & s0.active
        self.start_direction = fr.direction.copy()
        self.start_bound = slip_bound(s0.active, s0.lam, st.mu)
        self.bound = slip_bound(s0.active, s0.lam, st.mu)
        self.stick = fr.stick & s0.active
        self.direction = fr.direction.copy()
        self.anchor = fr.anchor.copy()
        self.ft = fr.tangential.copy()
        self.slip_inc = np.zeros((n, 3))
        self.k_node = k_node
        self.k_cap = SPRING_CAP * k_node
        self.spring = fr.initial_springs(
            self.k_cap, loaded=st.rigid is not None and st.rigid.loaded.size > 0)
        self.damp = np.ones(n)
        self.last_dd = np.full(n, np.inf)
        self.changed = False
        self.d_change = 0.0
        self.ftol = 0.0
        self.bound_change = self.bound_scale = 0.0  # the bound's last change, its largest [N]
        # the ping-pong guard over the sub-step (stepping/active_set.py's MAX_FLIPS)
        self.flips = np.zeros(n, dtype=np.int64)
        self.frozen = np.zeros(n, dtype=bool)
        self._fresh = False  # a solve since the last update
        # where the nodes are at the start of the sub-step, and the target's placement
        # there and now (None: a fixed target): the anchors of nodes that touch within it
        self.x_start = st.X + s0.u.reshape(-1, 3)
        self._pl_start = None if st.rigid is None else st.rigid.placement(s0.q)
        self._pl = None
        self._sets = (np.zeros(0, np.int64), np.zeros(0, np.int64))  # (sn, sl) solved
        self._K = None  # their slip block (system)

    def place_anchors(self, pl) -> None:
        """The anchors of a moving target, kept in its body frame, at their place at the
        sub-step's placement ``pl`` (``model.rigid.Placement``): a point carried by the
        target, so that the slip is measured against its surface as it moves."""
        self.start_anchor = pl.to_world(self.start_anchor)
        self.anchor = self.start_anchor.copy()
        self._pl = pl

    def follow(self, pl_from, pl_to) -> None:
        """The anchors, points carried by a load-controlled target, from its placement
        ``pl_from`` to ``pl_to`` (``model.rigid.Placement``): the body moved within the
        sub-step (its coordinates converge with Newton, ``FiniteStrainStepper.
        _condense``)."""
        self.start_anchor = pl_to.to_world(pl_from.to_body(self.start_anchor))
        self.anchor = pl_to.to_world(pl_from.to_body(self.anchor))
        self._pl = pl_to

    def carry(self, da: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A motion ``da`` [m] ``(n, 3)`` of the anchors in the last :meth:`system`: its
        stick DOFs' increments, the slip nodes' forces and their anchor motion in the
        rotated DOFs (``tangential.carried_anchors``)."""
        sn, sl = self._sets
        t1, t2 = self._t
        return carried_anchors(sn, sl, t1, t2, self._K, da)

    def tangential(self, reactions: np.ndarray | None, shift: np.ndarray) -> np.ndarray:
        """Tangential forces [N] ``(n, 3)`` of a solve of the last :meth:`system` beyond
        -g d: the stick DOFs' ``reactions`` ``(2s,)`` (None: zero) and the slip nodes'
        linearized part -k (I - d d^T) of their motion ``shift`` [m] ``(3n,)`` (rotated
        DOFs) against their anchors."""
        sn, sl = self._sets
        t1, t2 = self._t
        if reactions is None:
            sn, reactions = sn[:0], np.zeros(0)
        return tangential_forces(sn, sl, t1, t2, reactions, -(self._K @ shift))

    def carried(self, dft: np.ndarray) -> None:
        """The stick nodes' tangential forces of the last solve moved by ``dft`` [N]
        ``(n, 3)`` (the condensed body's dq; the slip nodes keep -g d)."""
        sn = self._sets[0]
        self.ft[sn] += dft[sn]

    def begin_outer(self) -> None:
        """A new bound: the directions' changes start afresh."""
        self.last_dd[:] = np.inf

    def guard(self, release: np.ndarray, add: np.ndarray) -> np.ndarray:
        """The ping-pong guard of the normal set: ``release`` ``(r,)`` int without the
        frozen nodes. Every release and add counts a flip of its node; a node at
        MAX_FLIPS flips in the sub-step is frozen active for the rest of it (unless
        :meth:`unfreeze_pulling` lets it go). At a fixed slip bound a node near lift-off
        may have no consistent state: active, its start bound's friction force pulls it
        off; released, that force is gone and it penetrates. Frozen active, the next
        bound mu max(lambda, 0) takes its friction away (``active_set.guard_flips``)."""
        return guard_flips(release, add, self.flips, self.frozen)

    def unfreeze_pulling(self, active: np.ndarray, lam: np.ndarray) -> int:
        """Frozen active nodes whose normal force ``lam`` [N] ``(n,)`` pulls (below -1e-10
        of the largest |lambda|, the release rule) after a Newton loop are let go, their
        flips reset; returns how many (the sub-step is not converged while any do)."""
        return unfreeze_pulling(active, lam, self.flips, self.frozen)

    def update(self, release: np.ndarray, add: np.ndarray, nodes: np.ndarray,
               p: np.ndarray, normal: np.ndarray, u: np.ndarray, lam: np.ndarray) -> None:
        """The stick/slip sets and the slip bound at the iterate ``u`` [m] ``(3n,)``
        after the last solve (none since the last update: unchanged), then the normal
        set's ``release`` and ``add`` (``nodes``: the active nodes with them, ``p``,
        ``normal`` ``(n, 3)`` their closest points [m] and normals, ``lam`` [N] the last
        solve's normal forces)."""
        self.slip_inc = np.zeros((self.n, 3))
        x = self.X[nodes] + u.reshape(-1, 3)[nodes]
        self.slip_inc[nodes] = tangential_part(x - self.anchor[nodes], normal[nodes])
        self.changed = False
        if self._fresh:
            sn, sl = self._sets
            ss = update_stick_slip(sn, sl, self.ft, self.bound, lam, self.slip_inc,
                                   self.k_node, self.k_cap, self.stick, self.direction,
                                   self.spring, self.damp, self.last_dd)
            self.changed, self.d_change, self.ftol = ss.changed, ss.d_change, ss.ftol
            self._fresh = False
            # a node at rest on the cone keeps its direction: its force -g d is constant,
            # so its tangent is zero (the capped spring k_cap (I - d d^T) of a tangent
            # that the residual does not have made Newton converge at 1 - k/k_cap per
            # iteration: a held pad stalled above the residual tolerance); a node this
            # iterate released has no slip measured (zero) and is not at rest
            rest = ss.resting
            self.spring[rest[np.isin(rest, nodes)]] = 0.0
            # Newton: the undamped tangent g/|s| of -g s/|s| (the line search globalizes)
            self.damp[:] = 1.0
            # the slip bound from the solve's normal forces: it converges with Newton's
            # iterates instead of in a fixed point around whole Newton solves (module text)
            on = np.zeros(self.n, dtype=bool)
            on[nodes] = True
            bound = slip_bound(on, lam, self.st.mu)
            self.bound_change = float(np.abs(bound - self.bound).max())
            self.bound_scale = float(bound.max())
            self.bound = bound
        self.stick[release] = False
        self.direction[release] = 0.0
        if add.size:
            # a node back in contact that was in contact at the start of the sub-step
            # (released by an iterate) gets its state of the start back: anchor, stick or
            # slip, direction and bound (re-added as sticking, lifting-off nodes that had
            # been slipping ping-ponged: held back, they pulled); a node that touches
            # within the sub-step sticks, anchored at the closest point of the target to
            # where it was at the start of the sub-step (_touch_points: not at the
            # iterate that found it inside, so that the answer does not depend on the
            # iterates; docs/method.md)
            back = add[self.was_active[add]]
            new = add[~self.was_active[add]]
            self.stick[back] = self.start_stick[back]
            self.direction[back] = self.start_direction[back]
            self.anchor[back] = self.start_anchor[back]
            self.bound[back] = self.start_bound[back]
            self.stick[new] = True
            self.direction[new] = 0.0
            self.anchor[new] = self._touch_points(new)
            self.bound[new] = 0.0
            x_add = self.X[add] + u.reshape(-1, 3)[add]
            self.slip_inc[add] = tangential_part(x_add - self.anchor[add], normal[add])

    def _touch_points(self, nodes: np.ndarray) -> np.ndarray:
        """The anchors [m] ``(k, 3)`` of ``nodes`` that touch within the sub-step: the
        closest points of the target to where they were at its start, placed with the
        target (the same points whichever iterate finds them inside)."""
        x0 = self.x_start[nodes]
        if self._pl_start is None:
            return project_to_surface(self.st.target, x0).points
        return self._pl.to_world(
            project_to_surface(self.st.target, self._pl_start.to_body(x0)).points)

    @property
    def settled(self) -> bool:
        """Whether the last :meth:`update` changed no stick/slip set and moved the bound
        by at most BOUND_TOL of its largest value and the slip directions by at most
        DIRECTION_TOL."""
        return (not self.changed and self.bound_change <= BOUND_TOL * self.bound_scale
                and self.d_change <= DIRECTION_TOL)

    def system(self, nodes: np.ndarray, normal: np.ndarray, u: np.ndarray):
        """This iterate's tangential constraints and forces, in the rotated DOFs.

        Returns:
            (the stick nodes' tangential DOFs ``(2s,)`` int, their increments [m] ``(2s,)``,
            the slip nodes' stiffness [N/m] ``(3n, 3n)`` CSR, their forces [N] ``(3n,)``).
        """
        n = self.n
        t1 = np.zeros((n, 3))
        t2 = np.zeros((n, 3))
        if nodes.size:
            t1[nodes], t2[nodes] = tangent_basis(normal[nodes])
        sn = nodes[self.stick[nodes]]
        sl = nodes[~self.stick[nodes]]
        back = self.anchor[sn] - self.X[sn] - u.reshape(-1, 3)[sn]  # a_i - x_i
        fixed = np.concatenate([3 * sn + 1, 3 * sn + 2])
        vals = np.concatenate([np.einsum("ij,ij->i", t1[sn], back),
                               np.einsum("ij,ij->i", t2[sn], back)])
        blk = slip_block(sl, t1, t2, self.direction, self.spring, n)
        f = np.zeros(3 * n)
        f[blk.i1] = -self.bound[sl] * blk.d1
        f[blk.i2] = -self.bound[sl] * blk.d2
        self._sets, self._t, self._K = (sn, sl), (t1, t2), blk.K.tocsr()
        return fixed, vals, self._K, f

    def solved(self, reactions: np.ndarray) -> None:
        """The tangential forces of a solve: ``reactions`` [N] at the stick nodes' (t1,
        then t2) DOFs, -g d at the slip nodes."""
        sn, sl = self._sets
        t1, t2 = self._t
        ns = sn.size
        ft = np.zeros((self.n, 3))
        ft[sn] = reactions[:ns, None] * t1[sn] + reactions[ns:, None] * t2[sn]
        ft[sl] = -self.bound[sl, None] * self.direction[sl]
        self.ft = ft
        self._fresh = True


class FiniteStrainFrictionalStepper(FiniteStrainStepper):
    """The finite-strain Newton extended by Coulomb's tangential law (module text); with
    mu = 0 it is the finite-strain stepper exactly. Its state says ``"frictionless"``."""

    takes_friction = True

    def __init__(self, context, options: FiniteStrainOptions | None = None):
        super().__init__(context, options)
        if self.mu > 0.0:
            self.fric = FrictionState(self.n)
        self._k_node: np.ndarray | None = None
        self.outer = 0  # outer (Tresca) iterations of the last step
        self._outer_step = 0

    def k_node(self) -> np.ndarray:
        """Each node's own stiffness [N/m] ``(n,)``: the mean diagonal of K_T(0) at its
        DOFs (the small-strain one; the band's and the spring cap's scale)."""
        if self._k_node is None:
            d = self.tangent_at_rest().diagonal()  # (a distributed run: summed)
            self._k_node = (d if self.share is None else self.share.sum(d)
                            ).reshape(-1, 3).mean(axis=1)
        return self._k_node

    def advance(self):
        self._outer_step = 0
        res = super().advance()
        if self.fric is not None:
            self.outer = self._outer_step
            self.fric.outer = np.append(self.fric.outer, self._outer_step)
        return res

    def _newton(self, t: float):
        """One sub-step with friction: the Tresca fixed point around Newton (module
        text); returns (the new state, Newton iterations, solve seconds).

        Raises:
            NewtonFailure, InvertedIterate: the sub-step failed (to be cut back).
        """
        if self.fric is None:
            return super()._newton(t)
        law = SubstepFriction(self, self.k_node())
        if self.rigid is not None:  # anchors in its frame (committed as the frame's p)
            law.place_anchors(self.rigid.placement(self.rigid.q_at(t, self.state_.q)))
        cur, its, solve_s = self.state_, 0, 0.0
        change = scale = 0.0
        pulling = 0
        for outer in range(1, MAX_OUTER_ITERATIONS + 1):  # noqa: B007 - counted after the loop
            law.begin_outer()
            cur, k, s, f, gap = self._newton_loop(t, cur, law)
            its += k
            solve_s += s
            new_bound = slip_bound(cur.active, cur.lam, self.mu)
            scale = float(new_bound.max())
            change = float(np.abs(new_bound - law.bound).max())
            pulling = law.unfreeze_pulling(cur.active, cur.lam)
            if (change <= BOUND_TOL * scale and law.d_change <= DIRECTION_TOL
                    and pulling == 0):
                if self.rigid is not None and self.unheld_load >= 0:
                    # the settled bound does not hold the load (no cut-back helps)
                    raise self.rigid.unheld(self.step + 1, t, self.unheld_load)
                break
            law.bound = new_bound
        else:
            raise NewtonFailure(
                f"the Coulomb slip bound did not converge in {MAX_OUTER_ITERATIONS} outer "
                f"iterations (it still changes by {change:.3g} N, "
                f"{change / max(scale, 1e-300):.3g} of its largest value, {pulling} "
                "node(s) frozen by the ping-pong guard pulling)")
        # slip nodes at rest on the cone (the band) stuck in this sub-step
        stick = settled_stick(law.stick, cur.active, law.slip_inc, law.k_node, law.ftol)
        self._accept(cur, f, gap, t, tangential=law.ft, mu=self.mu,
                     slip_increment=law.slip_inc, stick=stick)
        self.fric.commit(cur.active, stick, law.slip_inc, law.bound, law.direction, law.ft,
                         cur.p)
        self._outer_step += outer
        return cur, its, solve_s

    def friction_summary(self) -> dict | None:
        """summary.json's ``friction`` entry (``tangential.friction_summary``)."""
        return friction_summary(self.fric, self.mu, self.state_.active)
