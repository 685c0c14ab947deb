"""The certificate of a completed step: how far its solution is from the contact
conditions and from equilibrium, measured on the stepper's own arrays.

Every formulation computes one :class:`StepCertificate` at the point where it accepts a
(sub-)step, from its nodal normal forces, active set, tangential forces, slip increments
and internal forces (the functions below); the run writes the values into history.csv
(:data:`CERTIFICATE_COLUMNS`) and the worst of the run, with the tolerances, into
summary.json (``certificate``). A step whose certificate fails :meth:`StepCertificate.check`
is not accepted: the finite-strain stepper cuts it back, the other steppers stop the run
with :class:`~tetcontact.errors.RunFailure` (exit 3) naming the condition
(:func:`enforce`). docs/scenario.md, "The step certificate", states the quantities and
the tolerances.

Conditions (lambda_i the normal nodal force of the target on the source, pushing
positive; A the active set; t_i the tangential nodal force; mu the friction coefficient):

- ``penetration`` [m]: the deepest contact-candidate node inside the target (mortar: the
  most negative weighted gap ``g_j / d_j``), against the stepper's ``pen_tol`` (1e-6 of
  the element size). Nodes with a prescribed component are left out: their prescribed
  motion wins (warned, summary.json ``driven_penetration``).
- ``tensile`` [-]: ``max(0, -min_A lambda) / max_A lambda`` (0 when none pulls; 1 when
  every active node pulls), against :data:`TENSILE_TOL`.
- ``cone`` [-]: ``max(0, max_A (|t_i| - mu lambda_i)) / max_A |lambda|``, against
  :data:`CONE_TOL` (0 without friction: no tangential force).
- ``stick_slip`` [m]: the largest tangential slip increment of a node classified stick,
  against ``pen_tol`` (0 without friction).
- ``residual`` [-]: ``||r_free||_inf / max(max |reaction|, max |f_contact|)``, r the
  internal minus the contact force at every DOF that is not prescribed, against
  :data:`RESIDUAL_TOL`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from tetcontact.errors import RunFailure
from tetcontact.io.history import CERTIFICATE_COLUMNS

__all__ = ["CERTIFICATE_COLUMNS", "CONE_TOL", "CONDITIONS", "FORCE_FLOOR", "RESIDUAL_TOL",
           "TENSILE_TOL", "CertificateTolerances", "StepCertificate", "certify_mortar",
           "certify_nodal",
           "cone_violation", "enforce", "equilibrium_residual", "force_floor", "penetration",
           "stick_slip", "summary_entry", "tensile_ratio"]

#: Most tensile active normal force relative to the largest compressive one. The active
#: sets release a node below -1e-10 of the largest |lambda|; this leaves 100 times that.
TENSILE_TOL = 1e-8
#: Largest cone violation (|t| - mu lambda) relative to the largest |lambda|. Coulomb's
#: fixed point stops when the slip bound changes by at most 1e-8 of its largest value
#: (``coulomb.BOUND_TOL``): the cone holds to mu 1e-8; this leaves 100 times that.
CONE_TOL = 1e-6
#: Largest out-of-balance force at a free DOF relative to the largest force. The solves
#: stop at a relative residual of 1e-10 of their right-hand side (AMG-CG; Newton: 1e-10
#: of ||f_int||), whose norm exceeds the largest force by the square root of the number
#: of loaded DOFs and, in total displacements, by the rigid part of the motion.
RESIDUAL_TOL = 1e-6
#: The force [N] below which the residual's reference is round-off: this fraction of the
#: largest stiffness term |K_ii| max|u|. A step without contact and without a reaction
#: (a free rigid motion) is judged against it, not against forces of round-off size.
FORCE_FLOOR = 1e-4

# CERTIFICATE_COLUMNS (io/history.py): history.csv's certificate columns, in the order of
# StepCertificate's fields (one-body runs; a mortar run writes PAIR_tensile_ratio and
# residual_ratio, its penetration is PAIR_max_penetration)
#: The conditions by name, in the order of the fields, with their units.
CONDITIONS = {"penetration": "m", "tensile": "", "cone": "", "stick_slip": "m",
              "residual": ""}


@dataclass(frozen=True)
class CertificateTolerances:
    """What a step's certificate is checked against.

    Attributes:
        penetration: Depth [m] (the stepper's ``pen_tol``).
        stick_slip: Slip of a stick node [m] (the stepper's ``pen_tol``).
        tensile, cone, residual: Dimensionless (module constants by default).
        unchecked: Conditions recorded but not checked (formulation ``"paper"``: its
            scheme keeps pulling nodes, so ``("tensile",)``; its single pass leaves
            penetration).
    """

    penetration: float
    stick_slip: float
    tensile: float = TENSILE_TOL
    cone: float = CONE_TOL
    residual: float = RESIDUAL_TOL
    unchecked: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, float]:
        return {name: float(getattr(self, name)) for name in CONDITIONS}


@dataclass(frozen=True)
class StepCertificate:
    """The certificate of one step (module text; fields in :data:`CONDITIONS` order).

    Attributes:
        penetration: Deepest contact-candidate node inside the target [m].
        tensile: Most tensile active normal force / largest compressive one [-].
        cone: Largest Coulomb cone violation / largest |normal force| [-].
        stick_slip: Largest tangential slip increment of a stick node [m].
        residual: Largest free-DOF residual / largest force [-].
    """

    penetration: float = 0.0
    tensile: float = 0.0
    cone: float = 0.0
    stick_slip: float = 0.0
    residual: float = 0.0

    def values(self) -> tuple[float, ...]:
        """The values in :data:`CERTIFICATE_COLUMNS` order."""
        return tuple(float(getattr(self, f.name)) for f in fields(self))

    def check(self, tolerances: CertificateTolerances) -> tuple[str, ...]:
        """Names of the conditions that exceed their tolerance (NaN fails), in field
        order; conditions in ``tolerances.unchecked`` are not checked."""
        return tuple(name for name in CONDITIONS if name not in tolerances.unchecked
                     and not getattr(self, name) <= getattr(tolerances, name))

    def worst(self, other: StepCertificate | None) -> StepCertificate:
        """The larger value of each condition (the certificate over sub-steps)."""
        if other is None:
            return self
        return replace(self, **{name: _larger(getattr(self, name), getattr(other, name))
                                for name in CONDITIONS})

    def describe(self, failed: tuple[str, ...], tolerances: CertificateTolerances) -> str:
        """``"tensile 0.3 > tolerance 1e-08, residual ..."`` for the ``failed`` names."""
        return ", ".join(f"{_label(n)} {getattr(self, n):.3g}{_unit(n)} > tolerance "
                         f"{getattr(tolerances, n):.3g}{_unit(n)}" for n in failed)


def _larger(a: float, b: float) -> float:
    return a if (a > b or math.isnan(a)) else b


def _label(name: str) -> str:
    return {"penetration": "penetration", "tensile": "tensile normal force ratio",
            "cone": "Coulomb cone violation", "stick_slip": "stick-node slip",
            "residual": "equilibrium residual ratio"}[name]


def _unit(name: str) -> str:
    return " m" if CONDITIONS[name] == "m" else ""


# --------------------------------------------------------------------------- measures


def penetration(gap: np.ndarray) -> float:
    """Deepest node inside [m]: ``max(0, -min gap)`` over the signed gaps ``gap (k,)``
    [m] (outside positive; NaN entries ignored); 0 for none."""
    g = np.asarray(gap, dtype=np.float64)
    g = g[~np.isnan(g)]
    return float(max(0.0, -g.min())) if g.size else 0.0


def tensile_ratio(force_n: np.ndarray, active: np.ndarray) -> float:
    """Most tensile active normal force relative to the largest compressive one [-].

    Args:
        force_n: Normal nodal force of the target on each node [N] ``shape=(n,)``
            (pushing positive; mortar: pressure times the weight d_j).
        active: Active set ``shape=(n,)`` bool.

    Returns:
        ``max(0, -min_A f) / max_A f``; 0 when none pulls, 1 when none pushes.
    """
    f = np.asarray(force_n, dtype=np.float64)[np.asarray(active, dtype=bool)]
    if not f.size or f.min() >= 0.0:
        return 0.0
    push = float(f.max())
    return float(-f.min() / push) if push > 0.0 else 1.0


def cone_violation(tangential: np.ndarray, force_n: np.ndarray, mu: float,
                   active: np.ndarray, floor: float = 0.0) -> float:
    """Largest Coulomb cone violation relative to the largest |normal force| [-], or to
    ``floor`` [N] when that is larger (a contact unloaded to round-off: forces of 1e-15 N
    whose cone "violation" means nothing).

    Args:
        tangential: Tangential nodal force of the target on each node [N] ``shape=(n, 3)``.
        force_n: Normal nodal force [N] ``shape=(n,)`` (pushing positive).
        mu: Friction coefficient [-].
        active: Active set ``shape=(n,)`` bool.
        floor: Force [N] below which forces are round-off (:func:`force_floor`).

    Returns:
        ``max(0, max_A (|t_i| - mu lambda_i)) / max(max_A |lambda_i|, floor)`` (0 for an
        empty set;
        a tangential force without a normal one divides by the largest |t_i|).
    """
    a = np.asarray(active, dtype=bool)
    if not a.any():
        return 0.0
    t = np.linalg.norm(np.asarray(tangential, dtype=np.float64)[a], axis=1)
    lam = np.asarray(force_n, dtype=np.float64)[a]
    excess = float((t - mu * lam).max())
    if excess <= 0.0:
        return 0.0
    ref = max(float(np.abs(lam).max()), float(floor)) or float(t.max())
    return excess / ref


def stick_slip(slip_increment: np.ndarray, stick: np.ndarray) -> float:
    """Largest tangential slip increment [m] of the nodes classified stick.

    Args:
        slip_increment: Tangential slip of each node since the last accepted (sub-)step
            [m] ``shape=(n, 3)``.
        stick: Active nodes that stick ``shape=(n,)`` bool.
    """
    s = np.asarray(slip_increment, dtype=np.float64)[np.asarray(stick, dtype=bool)]
    return float(np.linalg.norm(s, axis=1).max()) if s.size else 0.0


def equilibrium_residual(internal: np.ndarray, contact: np.ndarray, fixed: np.ndarray,
                         floor: float = 0.0) -> float:
    """The equilibrium residual relative to the largest force [-].

    With r = internal - contact (DOF index 3 node + component), the reactions are
    ``r[fixed]`` and the residual is r at the other DOFs:

        ||r_free||_inf / max(max |r_fixed|, max |contact|, floor)

    Args:
        internal: Internal force at every DOF [N] ``shape=(N,)`` (K u; f_int(u)).
        contact: Contact force of the other body at every DOF [N] ``shape=(N,)``.
        fixed: Prescribed DOFs ``shape=(k,)`` int.
        floor: Force [N] below which the reference is round-off (:func:`force_floor`).
    """
    r = np.asarray(internal, dtype=np.float64) - np.asarray(contact, dtype=np.float64)
    fixed = np.asarray(fixed, dtype=np.int64)
    reaction = float(np.abs(r[fixed]).max()) if fixed.size else 0.0
    r[fixed] = 0.0
    res = float(np.abs(r).max()) if r.size else 0.0
    if res == 0.0:
        return 0.0
    fc = float(np.abs(contact).max()) if np.size(contact) else 0.0
    ref = max(reaction, fc, float(floor))
    return res / ref if ref > 0.0 else math.inf


def force_floor(stiffness_diagonal: np.ndarray, u: np.ndarray) -> float:
    """:data:`FORCE_FLOOR` times the largest stiffness term ``max |K_ii| max |u|`` [N]
    (``stiffness_diagonal (N,)`` [N/m], ``u (N,)`` [m])."""
    d = np.abs(np.asarray(stiffness_diagonal, dtype=np.float64))
    uu = np.abs(np.asarray(u, dtype=np.float64))
    if not d.size or not uu.size:
        return 0.0
    return FORCE_FLOOR * float(d.max()) * float(uu.max())


def certify_nodal(internal: np.ndarray, fixed: np.ndarray, force_n: np.ndarray,
                  normal: np.ndarray, active: np.ndarray, gap: np.ndarray, floor: float,
                  tangential: np.ndarray | None = None, mu: float = 0.0,
                  slip_increment: np.ndarray | None = None,
                  stick: np.ndarray | None = None) -> StepCertificate:
    """The certificate of a one-body step whose contact forces are nodal.

    The contact force on node i is ``lambda_i n_i + t_i`` on the active set, zero
    elsewhere.

    Args:
        internal: Internal force at every DOF [N] ``shape=(3n,)`` (K u; f_int(u)).
        fixed: Prescribed (driven) DOFs ``shape=(k,)``.
        force_n: Normal nodal force lambda [N] ``shape=(n,)`` (pushing positive).
        normal: The target's outward normal at each node ``shape=(n, 3)``.
        active: Active set ``shape=(n,)`` bool.
        gap: Signed gaps [m] of the contact candidates ``shape=(c,)``.
        floor: :func:`force_floor` [N].
        tangential: Tangential nodal force [N] ``shape=(n, 3)`` (None: frictionless).
        mu: Friction coefficient [-].
        slip_increment: Tangential slip increments [m] ``shape=(n, 3)`` (friction).
        stick: Nodes classified stick ``shape=(n,)`` bool (friction).
    """
    a = np.asarray(active, dtype=bool)
    lam = np.where(a, np.asarray(force_n, dtype=np.float64), 0.0)
    f = lam[:, None] * np.asarray(normal, dtype=np.float64)
    cone = slip = 0.0
    if tangential is not None:
        t = np.where(a[:, None], np.asarray(tangential, dtype=np.float64), 0.0)
        f = f + t
        cone = cone_violation(t, lam, mu, a, floor)
        slip = stick_slip(slip_increment, np.asarray(stick, dtype=bool) & a)
    return StepCertificate(
        penetration=penetration(gap), tensile=tensile_ratio(lam, a), cone=cone,
        stick_slip=slip, residual=equilibrium_residual(internal, f.ravel(), fixed, floor))


def certify_mortar(penetrations: list[float], force_n: list[np.ndarray],
                   active: list[np.ndarray], internal: np.ndarray, contact: np.ndarray,
                   fixed: np.ndarray, floor: float,
                   friction: list[dict] | None = None) -> StepCertificate:
    """The certificate of a step of one or more dual mortar pairs, solved as one system.

    Args:
        penetrations: Each pair's deepest weighted gap ``max(0, -g_j / d_j)`` [m].
        force_n: Each pair's normal forces ``lambda_j d_j`` [N] over its multiplier nodes.
        active: Each pair's active set over the same nodes (bool).
        internal: The internal force at every DOF of the system [N] ``shape=(N,)``
            (``K u``; a finite-strain body's ``f_int(u)``), less the external loads.
        contact: Every pair's contact forces summed at every DOF [N] ``shape=(N,)``.
        fixed: Prescribed DOFs ``shape=(k,)``.
        floor: :func:`force_floor` [N].
        friction: Each frictional pair's arrays over its multiplier nodes (None or
            empty: frictionless): ``tangential`` nodal forces ``d_j lambda_t,j`` [N]
            ``(s, 3)``, ``force_n`` ``lambda_j d_j`` [N], ``mu``, ``active``, nodal
            ``slip`` increments ``s_j / d_j`` [m] ``(s, 3)`` and ``stick`` (bool).

    Returns:
        The deepest penetration of all pairs, the tensile ratio of all pairs' active
        multipliers together (the worst pull over the largest push of any pair), the
        worst frictional pair's cone violation and stick-node slip, the residual of the
        whole system.
    """
    cone = max((cone_violation(f["tangential"], f["force_n"], f["mu"], f["active"], floor)
                for f in friction or ()), default=0.0)
    slip = max((stick_slip(f["slip"], f["stick"]) for f in friction or ()), default=0.0)
    return StepCertificate(
        penetration=max(penetrations, default=0.0),
        tensile=tensile_ratio(np.concatenate(force_n), np.concatenate(active)),
        cone=cone, stick_slip=slip,
        residual=equilibrium_residual(internal, contact, fixed, floor))


# --------------------------------------------------------------------------- the run


def enforce(certificate: StepCertificate | None, tolerances: CertificateTolerances,
            step: int, what: str = "") -> None:
    """Refuse step ``step`` when its certificate fails.

    Raises:
        RunFailure: one line naming each failed condition, its value and tolerance.
    """
    if certificate is None:
        return
    failed = certificate.check(tolerances)
    if failed:
        raise RunFailure(
            f"step {step}{what} is not certified: {certificate.describe(failed, tolerances)}; "
            "the solution does not meet the contact conditions or equilibrium to the "
            "tolerances of docs/scenario.md (\"The step certificate\"); use smaller steps")


def summary_entry(values: list[tuple[int, tuple[float, ...]]],
                  tolerances: CertificateTolerances) -> dict[str, dict]:
    """summary.json's ``certificate``: per condition the worst value of the run, its
    step, the tolerance and whether it is checked.

    Args:
        values: ``(step, StepCertificate.values())`` of every committed step.
        tolerances: The run's tolerances.
    """
    out: dict[str, dict] = {}
    for i, name in enumerate(CONDITIONS):
        worst, at = 0.0, 0
        for step, v in values:
            if v[i] > worst or math.isnan(v[i]):
                worst, at = float(v[i]), int(step)
                if math.isnan(worst):
                    break
        out[name] = {"worst": None if math.isnan(worst) else worst, "step": at,
                     "tolerance": float(getattr(tolerances, name)),
                     "checked": name not in tolerances.unchecked}
    return out
