"""What a dual mortar step gives: each body's and each pair's results and the step's
(``stepping/mortar.py``; written by ``MortarStepper``, read by ``stepping/mortar_problem.py``
and the validation)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tetcontact.stepping.certificate import StepCertificate
from tetcontact.stepping.mortar_friction import PairFriction

__all__ = ["BodyResult", "MortarStepResult", "PairResult"]

@dataclass(frozen=True)
class BodyResult:
    """One body after a step (deformable: its nodes; rigid: moved nodes only).

    Attributes:
        points: Current coordinates ``(n, 3)`` [m].
        displacement: ``(n, 3)`` [m] from the initial configuration.
        von_mises: ``(m,)`` [Pa] (zeros for a rigid body; finite strain: Cauchy's).
        stress: Voigt stresses ``(m, 6)`` [Pa] (xx, yy, zz, yz, xz, xy; finite strain:
            Cauchy, the volume mean over the element's quadrature points).
        contact_force: Contact force on each node ``(n, 3)`` [N] (the slave: from the
            multipliers; the master: from the multipliers through M).
        contact_pressure: ``(n,)`` [Pa]: the multiplier at the slave's active nodes, zero
            elsewhere (master: zero).
        gap: ``(n,)`` [m]: ``g_j / d_j`` at the slave's multiplier nodes, NaN elsewhere.
        reaction_force: Sum over the body's non-driven nodes of its own internal force
            ``K u`` (finite strain: ``f_int(u)``) ``(3,)`` [N] (the contact force it
            receives, from its own stiffness).
        point_data: More VTU point data: a frictional pair's slave's ``contact_traction``,
            ``stick``, ``slip`` (``MortarFriction.point_data``); empty otherwise.
    """

    points: np.ndarray
    displacement: np.ndarray
    von_mises: np.ndarray
    stress: np.ndarray
    contact_force: np.ndarray
    contact_pressure: np.ndarray
    gap: np.ndarray
    reaction_force: np.ndarray
    point_data: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class PairResult:
    """One contact pair after a step.

    Attributes:
        slave, master: The pair's body names.
        force: Contact force on the slave ``(3,)`` [N] (the master gets ``-force``).
        contact_nodes: Active slave multiplier nodes.
        max_penetration: Largest ``-g_j / d_j`` over the multiplier nodes, 0 if none [m].
        contact_area: Area [m^2] of the slave facets whose corners are all active.
        tensile: The pair's tensile ratio (``certificate.tensile_ratio`` of its
            ``lambda_j d_j`` on its active set) [-].
        friction: A frictional pair's stick/slip record (``mortar_friction.PairFriction``),
            None for a frictionless one.
    """

    slave: str
    master: str
    force: np.ndarray
    contact_nodes: int
    max_penetration: float
    contact_area: float
    tensile: float
    friction: PairFriction | None = None


@dataclass(frozen=True)
class MortarStepResult:
    """One completed step.

    Attributes:
        step, time: Completed steps and time [s].
        bodies: :class:`BodyResult` by body name (every body of the problem; a body in
            several pairs: the sum of its pairs' contact forces).
        force, contact_nodes, max_penetration, contact_area: The first pair's
            (:class:`PairResult`; the only pair of a one-pair problem).
        solve_seconds: Linear solves [s]. iterations: active-set iterations.
        certificate: The step certificate of all pairs together
            (``certificate.certify_mortar``; frictionless: no cone, no stick slip).
        pairs: Every pair's :class:`PairResult`, in the stepper's order.
        contact: Every pair's slave active multiplier nodes, pair after pair
            ``(sum n_slave,)`` bool.
    """

    step: int
    time: float
    bodies: dict[str, BodyResult]
    force: np.ndarray
    contact_nodes: int
    max_penetration: float
    contact_area: float
    solve_seconds: float
    iterations: int
    certificate: StepCertificate | None = None
    pairs: tuple[PairResult, ...] = ()
    contact: np.ndarray | None = None

    @property
    def points(self) -> np.ndarray:
        """Every body's current coordinates, body after body ``(sum n, 3)`` [m] (what a
        distributed run's ranks compare after the step, with ``contact``)."""
        return np.vstack([b.points for b in self.bodies.values()])
