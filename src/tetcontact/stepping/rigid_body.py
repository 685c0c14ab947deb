"""A moving or load-controlled rigid body in the node-to-surface steppers.

The rigid surface stays frozen in its body frame (``contact.target.RigidTarget``); the
deformable body's points are taken into that frame by the inverse placement
(``model.rigid.Placement.to_body``) for detection and projection, and closest points and
normals are taken back (``to_world``, ``rotate``). Closest points and normals of the
active nodes are kept in the body frame, so they move with the body.

Load control (docs/method.md, "Rigid bodies"). For a fixed active set A and fixed
normals the problem is linear in the load-controlled components q_l: an active node's
prescribed normal displacement is

    n_j . (p_j - X_j) + n_j . (dd + dtheta x r_j),    r_j = p_j - (c + d),

affine in dq = (dd, dtheta). The generalised contact force on the body,

    R = -sum_j lambda_j (n_j, r_j x n_j)  (+ the tangential forces),

is then R0 + S dq, S's columns from one extra solve per load-controlled component with
unit dq (same matrix, same constrained set: the AMG hierarchy is reused). The body's
balance R_l + F_l(t) = 0 gives dq_l (least squares on the rank of S_ll, so that a
component without contact stiffness and without load keeps its place); the placement is
updated and the active set iterates on (re-projection). Before contact closes (no
active node) S is zero: a load with a force moves the body along it to the first
contact (:func:`first_contact_distance`, a ray search), a zero load keeps the body
where it is, and a moment without contact stops the run.

With Coulomb friction the anchors of the stick and slip nodes are carried by the body
(:meth:`RigidPart.unit_motion`), the balance takes the tangential forces, and S is
inverted on the directions a slip bound holds (:meth:`RigidPart.friction_increment`); a
load the settled bound cannot hold stops the run (:meth:`RigidPart.unheld`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.contact.project import project_to_surface
from tetcontact.contact.rays import ray_triangle_distance
from tetcontact.errors import RunFailure
from tetcontact.model.rigid import COMPONENT_NAMES, Placement, RigidMotion, rotation_vector

__all__ = ["BALANCE_ACCEPT", "RigidBodyStep", "RigidPart", "first_contact_distance"]

#: A load-controlled rigid body's balance residual (``RigidPart.balance_residual``, at the
#: accepted closest points) above which its active set (small strain) or Newton (finite
#: strain) iterates on: 1e-9, well inside the certificate's RESIDUAL_TOL = 1e-6 (a step
#: that iterates to the limit stops).
BALANCE_ACCEPT = 1e-9

# relative size of a singular value of S_ll below which its direction has no stiffness
_RANK_TOL = 1e-10
# a load imbalance that no placement can remove, relative to the larger of |F| and |R0|
_BALANCE_TOL = 1e-8
# with friction: a direction of the body's stiffness below this fraction of the contact's
# own (its nodes' stiffness summed) has none (its nodes slip along it; a stuck contact
# has 1e-2 to 1e-1 of it)
_FRICTION_RANK_TOL = 1e-4


@dataclass(frozen=True)
class RigidBodyStep:
    """The rigid body after a step (history columns NAME_ux ... NAME_mz).

    Attributes:
        q: The generalised coordinates ``(6,)`` (``model.rigid``).
        displacement: Translation d of the reference point [m] ``(3,)``.
        rotation: Rotation vector [rad] ``(3,)``.
        force: Total contact force on the body [N] ``(3,)``.
        moment: Total contact moment on the body about its current reference point
            [N m] ``(3,)``.
    """

    q: np.ndarray
    displacement: np.ndarray
    rotation: np.ndarray
    force: np.ndarray
    moment: np.ndarray

    def values(self) -> tuple[float, ...]:
        """The twelve history values, in column order."""
        return tuple(float(v) for v in (*self.displacement, *self.rotation, *self.force,
                                        *self.moment))


def first_contact_distance(target, x_body: np.ndarray, direction: np.ndarray) -> float:
    """How far the body moves along ``direction`` (body frame, unit ``(3,)``) before its
    surface meets the first of the points ``x_body`` ``(k, 3)`` [m] (body frame): the
    smallest distance along the rays ``x - s direction`` to the target's triangles
    (inf when none is hit ahead)."""
    tri = target.points[target.triangles]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    d = -np.asarray(direction, dtype=float)
    best = np.inf
    # chunks of points so that the point x triangle arrays stay small
    chunk = max(1, 2_000_000 // max(len(tri), 1))
    for i in range(0, len(x_body), chunk):
        o = x_body[i:i + chunk]
        k = len(o)
        oo = np.repeat(o, len(tri), axis=0)
        dd = np.broadcast_to(d, oo.shape)
        s = ray_triangle_distance(oo, dd, np.tile(a, (k, 1)), np.tile(b, (k, 1)),
                                  np.tile(c, (k, 1)))
        s = s[s >= 0.0]
        if s.size:
            best = min(best, float(s.min()))
    return best


class RigidPart:
    """The rigid body of a node-to-surface stepper: its motion, placement and balance.

    Args:
        motion: The body's :class:`~tetcontact.model.rigid.RigidMotion`.
        name: Its name (messages, history columns).
    """

    def __init__(self, motion: RigidMotion, name: str) -> None:
        self.motion = motion
        self.name = name
        self.loaded = motion.loaded

    def q_at(self, t: float, q_now: np.ndarray) -> np.ndarray:
        """The coordinates at time ``t`` [s]: the prescribed ones at t, the load-controlled
        ones from ``q_now`` (the start of the iteration), the others 0 ``(6,)``."""
        q = self.motion.prescribed(t)
        q[self.loaded] = q_now[self.loaded]
        return q

    def placement(self, q: np.ndarray) -> Placement:
        return self.motion.placement(q)

    def resultant(self, f: np.ndarray, p_world: np.ndarray, pl: Placement) -> np.ndarray:
        """The generalised contact force on the body ``(6,)`` [N, N m]: force and moment
        about ``pl.point`` of the nodal forces ``f`` ``(a, 3)`` [N] (on the deformable
        body) acting at ``p_world`` ``(a, 3)`` [m]."""
        r = p_world - pl.point
        return -np.concatenate([f.sum(axis=0), np.cross(r, f).sum(axis=0)])

    def unit_values(self, k: int, n_world: np.ndarray, p_world: np.ndarray,
                    pl: Placement) -> np.ndarray:
        """The active nodes' normal displacements ``(a,)`` [m] of a unit dq_k (1 m, or
        1 rad about the current reference point)."""
        if k < 3:
            return n_world[:, k].copy()
        r = p_world - pl.point
        return np.cross(r, n_world)[:, k - 3]

    def unit_motion(self, k: int, x_world: np.ndarray, pl: Placement) -> np.ndarray:
        """The motion [m] ``(a, 3)`` of the points ``x_world`` ``(a, 3)`` carried by the body
        for a unit dq_k (1 m, or 1 rad about the current reference point), to first
        order: the friction anchors' motion (the normal part of a closest point's is
        :meth:`unit_values`)."""
        if k < 3:
            out = np.zeros_like(x_world)
            out[:, k] = 1.0
            return out
        axis = np.zeros(3)
        axis[k - 3] = 1.0
        return np.cross(axis, x_world - pl.point)

    def increment(self, S: np.ndarray, r: np.ndarray, step: int, t: float) -> np.ndarray:
        """dq_l ``(m,)`` with S_ll dq_l = r (least squares on S's rank).

        Raises:
            RunFailure: a load-controlled component has no contact stiffness but a load
                imbalance (the body would move without limit along it).
        """
        dq, miss = self._least_squares(S, r)
        if miss is not None:
            j = int(np.argmax(np.abs(miss)))
            name = self._key(self.loaded[j])
            raise RunFailure(
                f"step {step} (t = {t:g} s): rigid body '{self.name}' carries a load "
                f"({name}) along which the contact gives it no stiffness (imbalance "
                f"{miss[j]:.4g}); it would move without limit; prescribe that component by "
                f"motion, or add contact that holds it")
        return dq

    def friction_increment(self, S: np.ndarray, r: np.ndarray, step: int, t: float,
                           reach: float, lengths: np.ndarray, stiffness: float
                           ) -> tuple[np.ndarray, int]:
        """dq_l ``(m,)`` as :meth:`increment` at a fixed slip bound of Coulomb friction,
        and the component most out of balance when an imbalance is left along a direction
        without stiffness (-1: none): the
        bound may hold it once it is updated (a node that touches within the step starts
        at bound 0), so the caller decides (:meth:`unheld` once the bound has settled).

        Args:
            reach: The most the body may move in one increment [m]: the size of the
                deformable body (a direction with only a round-off stiffness, every node
                slipping along it, is not taken as a far placement).
            lengths: The length of each component [m] ``(m,)`` (1, or the arm of a
                rotation).
            stiffness: The contact's stiffness scale [N/m] (the active nodes' own
                stiffness summed): a direction of S (components scaled by ``lengths``)
                below :data:`_FRICTION_RANK_TOL` of it has no stiffness (nodes slipping
                along it at a bound that does not hold it; their linearized force leaves
                a stiffness of round-off or of 1e-6 of the scale).

        Raises:
            RunFailure: dq would move the body beyond ``reach``.
        """
        L = np.asarray(lengths, dtype=float)
        dq, miss = self._least_squares(S / np.outer(L, L), r / L,
                                       _FRICTION_RANK_TOL * stiffness)
        dq = dq / L
        moves = np.abs(dq * lengths)
        if moves.size and moves.max() > reach:
            j = int(np.argmax(moves))
            raise self.unheld(step, t, j, f"its balance would move it by {moves[j]:.3g} m, "
                              f"more than the deformable body's size ({reach:.3g} m)")
        return dq, -1 if miss is None else int(np.argmax(np.abs(miss)))

    def unheld(self, step: int, t: float, j: int = 0, why: str = "") -> RunFailure:
        """The failure of a load (component ``j`` of the load-controlled ones) that the
        contact with friction cannot hold."""
        return RunFailure(
            f"step {step} (t = {t:g} s): rigid body '{self.name}' carries a load "
            f"({self._key(self.loaded[j])}) that the contact cannot hold"
            f"{': ' + why if why else ''}; with friction, a load along a sliding direction "
            "above what friction holds (mu F_n once every node slips) has no static "
            "balance; prescribe that component by motion, or lower the load")

    def _least_squares(self, S: np.ndarray, r: np.ndarray, floor: float = 0.0
                       ) -> tuple[np.ndarray, np.ndarray | None]:
        """dq on S's rank (singular values above ``floor`` too) and the imbalance
        r - S dq left (None when within tolerance)."""
        U, s, Vt = np.linalg.svd(S)
        keep = s > _RANK_TOL * max(float(s.max()) if s.size else 0.0, 1e-300)
        if floor > 0.0:
            keep &= s > floor
        dq = Vt[keep].T @ ((U[:, keep].T @ r) / s[keep])
        miss = r - S @ dq
        scale = max(float(np.abs(r).max()) if r.size else 0.0, 1e-300)
        if np.abs(miss).max(initial=0.0) > max(_BALANCE_TOL * scale, 1e-12):
            return dq, miss
        return dq, None

    def _key(self, k: int) -> str:
        return f"load.{'force' if k < 3 else 'moment'}.{'xyz'[k % 3]}"

    def move_to_contact(self, target, q: np.ndarray, loads: np.ndarray, x: np.ndarray,
                        pen_tol: float, step: int, t: float) -> np.ndarray:
        """The coordinates ``q`` ``(6,)`` moved along the load's force until the body
        touches the first of the deformable body's points ``x`` ``(k, 3)`` [m] (by
        ``2 pen_tol`` more, so that the active set takes it); ``q`` unchanged when
        every load is zero, or when a point is already inside the body by more than
        ``pen_tol`` (its prescribed components brought the contact: the active set takes
        it; a sideways load held by friction, e.g.).

        Raises:
            RunFailure: a moment without contact, or a force along which the body meets
                nothing.
        """
        f = np.zeros(6)
        f[self.loaded] = loads
        if not np.any(f):
            return q
        if np.any(f[3:]) and not np.any(f[:3]):
            raise RunFailure(
                f"step {step} (t = {t:g} s): rigid body '{self.name}' carries a moment "
                f"({self._key(3 + int(np.argmax(np.abs(f[3:]))))}) but touches nothing, so "
                "nothing resists it; bring it into contact first (e.g. a force or a "
                "prescribed motion)")
        direction = f[:3] / np.linalg.norm(f[:3])
        pl = self.placement(q)
        if np.any(project_to_surface(target, pl.to_body(x)).signed_distance < -pen_tol):
            return q
        s = first_contact_distance(target, pl.to_body(x),
                                   pl.unrotate(direction[None])[0])
        if not np.isfinite(s):
            raise RunFailure(
                f"step {step} (t = {t:g} s): rigid body '{self.name}' is load-controlled "
                f"and touches nothing, and its force {f[:3].tolist()} N moves it away from "
                "the deformable body (no contact along it): it would move without limit; "
                "give a force towards the deformable body, or prescribe the motion")
        out = q.copy()
        out[:3] += (s + 2.0 * pen_tol) * direction
        return out

    def step_record(self, q: np.ndarray, resultant: np.ndarray) -> RigidBodyStep:
        """The :class:`RigidBodyStep` of coordinates ``q`` and resultant ``(6,)``."""
        Q = self.placement(q).Q
        return RigidBodyStep(np.array(q, dtype=float), np.array(q[:3], dtype=float),
                             rotation_vector(Q),
                             np.array(resultant[:3], dtype=float),
                             np.array(resultant[3:], dtype=float))

    def balance_residual(self, resultant: np.ndarray, loads: np.ndarray,
                         floor: float) -> float:
        """The body's force balance residual [-]: max over the load-controlled
        components of |R + F|, forces relative to max(|F|, |R|, floor) and moments to
        their own (0 without load control)."""
        if not self.loaded.size:
            return 0.0
        out = 0.0
        for group in (self.loaded < 3, self.loaded >= 3):
            if not group.any():
                continue
            R, F = resultant[self.loaded[group]], loads[group]
            ref = max(float(np.abs(F).max()), float(np.abs(R).max()), floor)
            out = max(out, float(np.abs(R + F).max()) / ref if ref > 0 else 0.0)
        return out

    @staticmethod
    def column_names(name: str) -> tuple[str, ...]:
        """History columns of body ``name``."""
        return (*(f"{name}_{c}" for c in COMPONENT_NAMES),
                *(f"{name}_{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz")))
