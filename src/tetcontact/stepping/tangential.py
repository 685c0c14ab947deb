"""Coulomb's tangential law at the active nodes, written once: the slip bound, the slip
nodes' linearized force, the stick/slip update with its hysteresis band, the settled
nodes, the tangential history and the friction summary.

Used by the small-strain Coulomb extension of the frictionless active set
(stepping/coulomb.py) and by the finite-strain one (stepping/finite_friction.py); each
measures its own slip increment s_i (the tangential motion of the node against the
target since the start of the (sub-)step) and solves its own systems, and both iterate
the slip bound g_i = mu lambda_i as a Tresca fixed point around their solves (the
module text of stepping/coulomb.py; docs/method.md, "Coulomb friction").

Per active node i (n_i the target's outward normal, lambda_i >= 0 the normal nodal force,
f_i the tangential nodal force of the target on the source):

    |f_i| <= mu lambda_i;   stick: s_i = 0;   slip: f_i = -mu lambda_i s_i / |s_i|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from tetcontact.stepping.state_io import Layout, Saved, scalar

__all__ = ["BOUND_TOL", "DIRECTION_TOL", "FRICTION_STATE", "MAX_OUTER_ITERATIONS", "SPRING_CAP",
           "STICK_BAND", "FrictionState", "SlipBlock", "StickSlipChange", "carried_anchors",
           "friction_summary", "settled_stick", "slip_block", "slip_bound",
           "tangential_forces", "tangential_part", "update_stick_slip"]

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
#: Hysteresis of stick -> slip: a stick node slips when its tangential force exceeds its
#: bound by more than this fraction of the largest bound (certificate.CONE_TOL is 1e-6 of
#: the largest normal force: this leaves it 1e-6 / (STICK_BAND mu) >= 2 for mu <= 10).
#: With the band at round-off (1e-10) a held slide never settled: its nodes sit on the
#: cone, and round-off flipped them between stick and slip (26-56 nodes cycling).
STICK_BAND = 5e-8


class FrictionState:
    """Tangential history of every source node (saved with the stepper's state).

    Attributes:
        anchor: The origin of each active node's slip increment at the last converged
            (sub-)step [m] ``shape=(n, 3)``: its displacement (small strain) or its
            contact point on the target (finite strain).
        stick: Active nodes that stick ``shape=(n,)`` bool (False off contact).
        direction: Unit slip direction of slipping nodes ``shape=(n, 3)`` (zero elsewhere).
        tangential: Tangential nodal force of the target on the source [N] ``shape=(n, 3)``.
        slip: Accumulated tangential slip [m] ``shape=(n,)`` (sum of |s_i| over the steps).
        dissipation: Accumulated frictional dissipation sum mu lambda_i |s_i| [J].
        outer: Outer iterations of each completed step ``shape=(steps,)`` int64.
        spring: Each slipping node's perpendicular stiffness g_i / |s_i| at the last
            converged (sub-)step [N/m] ``shape=(n,)`` (0: not slipping, or no bound): the
            next step's first linearization of its slip (:meth:`initial_springs`).
    """

    def __init__(self, n: int) -> None:
        self.anchor = np.zeros((n, 3))
        self.stick = np.zeros(n, dtype=bool)
        self.direction = np.zeros((n, 3))
        self.tangential = np.zeros((n, 3))
        self.slip = np.zeros(n)
        self.dissipation = 0.0
        self.outer = np.zeros(0, dtype=np.int64)
        self.spring = np.zeros(n)

    def initial_springs(self, k_cap: np.ndarray, part: slice = slice(None),
                        loaded: bool = False) -> np.ndarray:
        """The perpendicular stiffness [N/m] ``(k,)`` of the nodes ``part`` (``k_cap``
        of that size) at the start of a (sub-)step: g / |s| of the last converged one
        where the node slipped (a steady slide repeats it; at the cap, the first solve
        nearly fixes the perpendicular slip and the next starts far from it: docs/
        performance.md), else ``k_cap``. ``loaded``: a load-controlled rigid body is in
        contact, whose motion is condensed through these springs: every node starts at
        the cap (a soft first spring lets a load beyond the cone push the body through
        the source before the bound is known).
        """
        if loaded:
            return np.array(k_cap, dtype=np.float64)
        spring = self.spring[part]
        return np.where(spring > 0.0, spring, k_cap)

    def commit(self, active: np.ndarray, stick: np.ndarray, slip_inc: np.ndarray,
               bound: np.ndarray, direction: np.ndarray, tangential: np.ndarray,
               anchor: np.ndarray) -> None:
        """An accepted (sub-)step: the slip and dissipation of its slipping nodes added,
        and its anchors ``(n, 3)`` [m] (rows of the active nodes), stick set, directions
        and tangential forces [N] kept (``stick`` from :func:`settled_stick`; ``bound``
        [N] the slip bound the last solves held)."""
        mag = np.linalg.norm(slip_inc, axis=1)
        slipping = active & ~stick
        self.slip = self.slip + np.where(slipping, mag, 0.0)
        self.dissipation += float((bound * mag)[slipping].sum())
        self.anchor = np.where(active[:, None], anchor, 0.0)
        self.stick = stick & active
        self.direction = np.where(slipping[:, None], direction, 0.0)
        self.tangential = np.where(active[:, None], tangential, 0.0)
        moving = slipping & (mag > 0.0) & (bound > 0.0)
        self.spring = np.where(moving, bound / np.where(moving, mag, 1.0), 0.0)


#: The saved state of a :class:`FrictionState` (``stepping/state_io.py``): its arrays
#: as ``friction_NAME``, the dissipation as a one-element array.
FRICTION_STATE = Layout(tuple(
    Saved("friction_" + k, k, dtype) for k, dtype in (
        ("anchor", np.float64), ("stick", bool), ("direction", np.float64),
        ("tangential", np.float64), ("slip", np.float64), ("outer", np.int64))) + (
    scalar("friction_dissipation", "dissipation"),
    # (states saved before it: every slip node starts its next step at the cap)
    Saved("friction_spring", "spring", required=False)))


def tangential_part(v: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """P v = v - (n . v) n, row by row ``(k, 3)``."""
    return v - np.einsum("ij,ij->i", v, normal)[:, None] * normal


def slip_bound(active: np.ndarray, lam: np.ndarray, mu: float) -> np.ndarray:
    """The slip bound g_i = mu max(lambda_i, 0) of the active nodes, 0 elsewhere [N]
    ``(n,)``."""
    return np.where(active, mu * np.maximum(lam, 0.0), 0.0)


@dataclass(frozen=True)
class SlipBlock:
    """The slip nodes' friction force -g d linearized in their slip s at the last slip
    s0 along d: -g d - k (I - d d^T)(s - s0), in the rotated (t1, t2) DOFs.

    Attributes:
        i1, i2: The rotated DOFs 3 i + 1, 3 i + 2 of the slip nodes ``(m,)`` int.
        d1, d2: The direction's components along t1, t2 ``(m,)``.
        m11, m12, m22: k (I - d d^T) in (t1, t2) [N/m] ``(m,)`` each.
        K: That block as a matrix ``(3n, 3n)`` (COO; symmetric positive semi-definite).
    """

    i1: np.ndarray
    i2: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    m11: np.ndarray
    m12: np.ndarray
    m22: np.ndarray
    K: sp.coo_matrix


def slip_block(sl: np.ndarray, t1: np.ndarray, t2: np.ndarray, direction: np.ndarray,
               spring: np.ndarray, n: int) -> SlipBlock:
    """The :class:`SlipBlock` of the slip nodes ``sl`` ``(m,)`` with the tangent bases
    ``t1``, ``t2`` and directions ``(n, 3)`` and the perpendicular stiffness ``spring``
    [N/m] ``(n,)`` (k = g/|s0|, damped and capped by :func:`update_stick_slip`); it keeps
    the system symmetric positive definite and carries no force at the fixed point (s
    parallel to d)."""
    d1 = np.einsum("ij,ij->i", t1[sl], direction[sl])
    d2 = np.einsum("ij,ij->i", t2[sl], direction[sl])
    k = spring[sl]
    m11, m12, m22 = k * (1.0 - d1 * d1), -k * d1 * d2, k * (1.0 - d2 * d2)
    i1, i2 = 3 * sl + 1, 3 * sl + 2
    K = sp.coo_matrix((np.concatenate([m11, m12, m12, m22]),
                       (np.concatenate([i1, i1, i2, i2]),
                        np.concatenate([i1, i2, i1, i2]))), shape=(3 * n, 3 * n))
    return SlipBlock(i1, i2, d1, d2, m11, m12, m22, K)


def carried_anchors(sn: np.ndarray, sl: np.ndarray, t1: np.ndarray, t2: np.ndarray,
                    spring: sp.spmatrix, da: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """What a motion ``da`` [m] ``(n, 3)`` of the anchors (a load-controlled rigid body
    carrying them, stepping/rigid_body.py) does to one solve of the tangential law: the
    stick nodes' tangential DOFs ``(2s,)`` [m] move with it (t1, then t2), and the slip
    nodes' linearized force -k (I - d d^T)(s - s0) gains ``spring @ da'`` (s = P(x - a)
    shrinks by P da).

    Args:
        sn, sl: The stick and slip nodes of the solve; t1, t2: tangent bases ``(n, 3)``.
        spring: The slip block's matrix ``(3n, 3n)`` [N/m] (rotated DOFs, ``SlipBlock.K``).

    Returns:
        (the stick DOFs' increments ``(2s,)`` [m], the slip nodes' forces ``(3n,)`` [N]
        and ``da'``, the slip nodes' anchor motion in their rotated DOFs ``(3n,)`` [m]).
    """
    vals = np.concatenate([np.einsum("ij,ij->i", t1[sn], da[sn]),
                           np.einsum("ij,ij->i", t2[sn], da[sn])])
    da_r = np.zeros(spring.shape[0])
    da_r[3 * sl + 1] = np.einsum("ij,ij->i", t1[sl], da[sl])
    da_r[3 * sl + 2] = np.einsum("ij,ij->i", t2[sl], da[sl])
    return vals, spring @ da_r, da_r


def tangential_forces(sn: np.ndarray, sl: np.ndarray, t1: np.ndarray, t2: np.ndarray,
                      reactions: np.ndarray, slip_force: np.ndarray) -> np.ndarray:
    """The tangential nodal forces [N] ``(n, 3)`` of a solve in the global frame: the
    stick nodes' ``reactions`` ``(2s,)`` (t1, then t2) and the slip nodes' forces
    ``slip_force`` ``(3n,)`` in their rotated (t1, t2) DOFs."""
    ns = sn.size
    out = np.zeros_like(t1)
    out[sn] = reactions[:ns, None] * t1[sn] + reactions[ns:, None] * t2[sn]
    out[sl] = (slip_force[3 * sl + 1, None] * t1[sl] + slip_force[3 * sl + 2, None] * t2[sl])
    return out


@dataclass(frozen=True)
class StickSlipChange:
    """What one stick/slip update found.

    Attributes:
        to_slip: Stick nodes beyond the band that slip now ``(a,)`` int.
        to_stick: Slip nodes whose increment turned back ``(b,)`` int.
        resting: Slip nodes at rest on the cone (|s_i| k_node_i <= eta): they keep their
            direction, so their force -g_i d_i does not depend on the iterate ``(c,)``
            int.
        d_change: Largest change of a unit slip direction (nodes with a bound > 0).
        ftol: The band eta [N] (:data:`STICK_BAND` of the largest bound, at least 1e-10
            of the largest |lambda|).
    """

    to_slip: np.ndarray
    to_stick: np.ndarray
    resting: np.ndarray
    d_change: float
    ftol: float

    @property
    def changed(self) -> bool:
        return self.to_slip.size > 0 or self.to_stick.size > 0


def update_stick_slip(sn: np.ndarray, sl: np.ndarray, ft: np.ndarray, bound: np.ndarray,
                      lam: np.ndarray, slip_inc: np.ndarray, k_node: np.ndarray,
                      k_cap: np.ndarray, stick: np.ndarray, direction: np.ndarray,
                      spring: np.ndarray, damp: np.ndarray,
                      last_dd: np.ndarray) -> StickSlipChange:
    """The stick/slip decision after a solve at the fixed bound (in place on ``stick``,
    ``direction``, ``spring``, ``damp``, ``last_dd``, all ``(n, ...)``).

    Hysteresis (:data:`STICK_BAND`): a stick node of ``sn`` slips along -f_i only when
    |f_i| > g_i + eta; a slip node of ``sl`` whose increment would change its force by at
    most eta at its own stiffness (|s_i| k_node_i <= eta) is at rest on the cone and keeps
    its direction (round-off would otherwise set it); a slip node with a positive bound
    whose increment turned against its direction (s_i . d_i <= 0) sticks (one with a zero
    bound carries no force and slips freely); the other slip nodes take
    d_i = s_i / |s_i|, and their perpendicular stiffness k_i = c_i g_i / |s_i| with the
    damping c_i doubled where the direction's change grew, halved (down to 1) otherwise,
    capped at ``k_cap`` unless g_i / |s_i| is larger.

    Args:
        sn, sl: The active stick and slip nodes of the solve ``(., )`` int.
        ft: Tangential nodal forces [N] ``(n, 3)`` (stick: reactions; slip: -g d).
        bound: Slip bound g [N] ``(n,)``; lam: normal forces [N] ``(n,)``.
        slip_inc: Slip increments [m] ``(n, 3)``.
        k_node: Each node's own stiffness [N/m] ``(n,)``; k_cap: the cap [N/m] ``(n,)``.
    """
    fmag = np.linalg.norm(ft[sn], axis=1)
    ftol = max(STICK_BAND * float(bound.max()),
               1e-10 * max(float(np.abs(lam).max()), 1e-300))
    over = fmag > bound[sn] + ftol
    to_slip = sn[over]
    smag = np.linalg.norm(slip_inc[sl], axis=1)
    still = smag * k_node[sl] <= ftol
    # (a node with a zero bound carries no force: it slips freely, never back to stick)
    back = ~still & (bound[sl] > 0.0) & (
        np.einsum("ij,ij->i", slip_inc[sl], direction[sl]) <= 0.0)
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
    return StickSlipChange(to_slip, to_stick, sl[still], d_change, ftol)


def settled_stick(stick: np.ndarray, active: np.ndarray, slip_inc: np.ndarray,
                  k_node: np.ndarray, ftol: float) -> np.ndarray:
    """The stick set of an accepted (sub-)step: the stick nodes and the slip nodes at
    rest on the cone (the band of :func:`update_stick_slip`) ``(n,)`` bool."""
    mag = np.linalg.norm(slip_inc, axis=1)
    return stick | (active & (mag * k_node <= ftol))


def friction_summary(fr: FrictionState | None, mu: float, active: np.ndarray) -> dict | None:
    """summary.json's ``friction`` entry (None without friction): mu, the stick and slip
    nodes of the last step, the outer iterations of every step, the accumulated
    dissipation [J], the largest accumulated slip [m] and the bound tolerance."""
    if fr is None:
        return None
    return {"mu": mu,
            "stick_nodes": int((fr.stick & active).sum()),
            "slip_nodes": int((~fr.stick & active).sum()),
            "outer_iterations": [int(k) for k in fr.outer],
            "dissipation": float(fr.dissipation),
            "max_slip": float(fr.slip.max()) if fr.slip.size else 0.0,
            "bound_tol": BOUND_TOL}
