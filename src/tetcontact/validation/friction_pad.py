"""A Neo-Hookean pad on a rigid floor, pressed, slid into gross sliding, held and lifted
off by one velocity table per component (finite-strain Coulomb friction,
``stepping/finite_friction.py``), with its energy balance.

The pad is L x L x H = 20 x 20 x 10 mm (tet4, 5 mm, E = 50 MPa, nu = 0.3, mu = 0.3) on a
rigid box; its top face is driven (``dt`` = 0.5 s, 13 steps): pressed by 0.5 mm in 2 s,
moved along +x at 1 mm/s for 2 s (gross sliding), held for 1 s, lifted at 0.6 mm/s (off
the floor at 5.83 s). ``pad_context(scale, finite)`` is the problem (every velocity times
``scale``; Neo-Hookean or the small-strain material of the same E, nu), ``cycle_pad`` its
stepper, ``run_pad_cycle`` the whole path as a record.

The energy balance per step (one sub-step each, backward Euler), from the driven
reactions r_d = the driven rows of f_int(u_{k+1}):

    r_d . du_d = dPsi + B - W_n + D,

dPsi the change of the integrated W, B = f_int(u_{k+1}) . du - (the work of f_int along
the step) the backward-Euler excess (at small strain du K du / 2), W_n the normal contact
forces' work and D the stepper's sum g_i |s_i| over its slip nodes.

Acceptance (``pad_checks``): |F_t| / |F_n| = mu to ``SLIDE_TOL`` = 1e-4 at the slide's end,
<= mu (1 + 1e-6) while held and lifted, the balance to ``BALANCE_TOL`` = 1e-6 of the
driven work, the pad off the floor at the end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BALANCE_TOL", "HOLD", "L", "H", "MU", "PadCycle", "SLIDE", "SLIDE_TOL", "STEPS",
           "cycle_pad", "internal_work", "pad_checks", "pad_context", "pad_lines",
           "run_pad_cycle", "stored_energy"]

L, H, MU = 0.02, 0.01, 0.3  # pad side and height [m], Coulomb coefficient
DT, STEPS = 0.5, 13  # [s]
SLIDE = 7  # the step (index) at the slide's end, 4 s: gross sliding
HOLD = (8, 9)  # held, 4.5 and 5 s
LIFT = 10  # lifting, in contact, 5.5 s
SLIDE_TOL = 1e-4
CONE_TOL = 1e-6  # |F_t| <= mu (1 + CONE_TOL) |F_n|: the cone of the semi-smooth solve
BALANCE_TOL = 1e-6


def pad_context(scale: float = 1.0, finite: bool = True):
    """The pad's ``StepperContext`` (module text): every velocity times ``scale``;
    Neo-Hookean (``finite``) or the small-strain material of the same E, nu."""
    from tetcontact.contact.target import RigidTarget
    from tetcontact.fem.material import Material
    from tetcontact.materials import NeoHookean
    from tetcontact.mesh.generate import generate_box
    from tetcontact.model.motion import VelocityProfile
    from tetcontact.stepping.base import StepperContext
    from tetcontact.stepping.common import SourceBody
    from tetcontact.stepping.setup import Driven

    src = generate_box((0.0, 0.0, 0.0), (L, L, H), size=0.005, order=1)
    tgt = generate_box((-0.02, -0.02, -0.03), (L + 0.03, L + 0.02, 0.0), size=0.01)
    top = src.node_groups["zmax"]
    dofs = (3 * top[:, None] + np.arange(3)).ravel()
    comp = dofs % 3
    press = VelocityProfile((0.0, 2.0, 2.0, 5.0, 5.0),
                            tuple(scale * v for v in (-2.5e-4, -2.5e-4, 0.0, 0.0, 6e-4)))
    slide = VelocityProfile((0.0, 2.0, 2.0, 4.0, 4.0),
                            tuple(scale * v for v in (0.0, 0.0, 1e-3, 1e-3, 0.0)))
    drv = Driven(dofs=dofs, velocity=np.zeros(dofs.size), profiles=(press, slide),
                 profile=np.where(comp == 2, 0, np.where(comp == 0, 1, -1)))
    mat = NeoHookean(5e7, 0.3) if finite else Material(5e7, 0.3)
    return StepperContext.rigid_pair(SourceBody(src), mat, RigidTarget(tgt), drv, DT,
                                     solver="superlu")


def cycle_pad(scale: float = 1.0, finite: bool = True, mu: float = MU):
    """The pad's stepper: ``FiniteStrainFrictionalStepper`` (``finite``) or the
    small-strain ``FrictionalStepper``, with the coefficient ``mu``."""
    ctx = pad_context(scale, finite)
    if finite:
        from tetcontact.stepping.finite_friction import FiniteStrainFrictionalStepper
        from tetcontact.stepping.finite_strain import FiniteStrainOptions

        return FiniteStrainFrictionalStepper(ctx, FiniteStrainOptions(friction=mu))
    from tetcontact.stepping.coulomb import FrictionalStepper
    from tetcontact.stepping.frictionless import FrictionlessOptions

    return FrictionalStepper(ctx, FrictionlessOptions(friction=mu))


def stored_energy(st, u: np.ndarray) -> float:
    """The Neo-Hookean W integrated over the reference volume [J] at ``u`` [m] ``(3 n,)``
    (``st`` a finite-strain stepper)."""
    F = st.tl.deformation_gradients(u)
    return float((st.material.energy(F) * st.tl.weights).sum())


def internal_work(st, u0: np.ndarray, du: np.ndarray) -> float:
    """The work [J] of f_int along the straight path u0 + s du, s in [0, 1] (8-point
    Gauss-Legendre; the integrand is smooth along one step)."""
    s, w = np.polynomial.legendre.leggauss(8)
    return float(sum(0.5 * wk * (st.tl.internal_force(u0 + 0.5 * (1 + sk) * du) @ du)
                     for sk, wk in zip(s, w, strict=True)))


@dataclass(frozen=True)
class PadCycle:
    """The pad's whole path (module text); per-step arrays ``(STEPS,)`` unless said.

    Attributes:
        force: The contact force on the pad [N] ``(STEPS, 3)``.
        contact_nodes, stick_nodes: Active nodes, and those of them that stick.
        dissipated: D of each step [J] (the stepper's increase of its dissipation).
        dissipation: The stepper's total dissipation [J].
        work, stored, excess, normal: Sums over the steps [J] of r_d . du_d, dPsi, B and
            W_n (module text).
        substeps: Sub-steps of each step; newton: their Newton iterations, summed per
            step; cutbacks: the cut-backs over the path.
        cone: The largest certificate cone residual over the steps.
    """

    force: np.ndarray
    contact_nodes: np.ndarray
    stick_nodes: np.ndarray
    dissipated: np.ndarray
    dissipation: float
    work: float
    stored: float
    excess: float
    normal: float
    substeps: np.ndarray
    newton: np.ndarray
    cutbacks: int
    cone: float

    @property
    def ratio(self) -> np.ndarray:
        """|F_t| / |F_n| per step (0 out of contact)."""
        f = self.force
        fn = np.abs(f[:, 2])
        return np.divide(np.hypot(f[:, 0], f[:, 1]), fn, out=np.zeros(len(f)), where=fn > 0)

    @property
    def slide_error(self) -> float:
        """| |F_t| / |F_n| / mu - 1 | at the slide's end."""
        return float(abs(self.ratio[SLIDE] / MU - 1.0))

    @property
    def held_ratio(self) -> float:
        """The largest |F_t| / |F_n| while held and lifting (in contact)."""
        return float(self.ratio[[*HOLD, LIFT]].max())

    @property
    def balance_error(self) -> float:
        """|work - (stored + excess - normal + D)| / |work|."""
        rhs = self.stored + self.excess - self.normal + float(self.dissipated.sum())
        return float(abs(self.work - rhs) / max(abs(self.work), 1e-300))


def run_pad_cycle() -> PadCycle:
    """Run the pad's path (module text), the energy terms summed per step."""
    st = cycle_pad()
    d = st.driven.dofs
    rows = []
    work = stored = excess = normal = 0.0
    cone = 0.0
    for _ in range(STEPS):
        u0, d0 = st.state_.u.copy(), st.fric.dissipation
        res = st.advance()
        u1 = st.state_.u
        du = u1 - u0
        f1 = st.tl.internal_force(u1)
        a = st.state_.active
        work += f1[d] @ du[d]
        stored += stored_energy(st, u1) - stored_energy(st, u0)
        excess += f1 @ du - internal_work(st, u0, du)
        normal += float((st.state_.lam[a] * np.einsum(
            "ij,ij->i", st.state_.normal[a], du.reshape(-1, 3)[a])).sum())
        cone = max(cone, float(res.certificate.cone))
        rows.append((res.force.copy(), res.contact_nodes, int((st.fric.stick & a).sum()),
                     st.fric.dissipation - d0, len(st.last_newton), sum(st.last_newton),
                     st.last_cutbacks))
    force, nodes, stick, dis, sub, newton, cut = zip(*rows, strict=True)
    return PadCycle(np.array(force), np.array(nodes), np.array(stick), np.array(dis),
                    float(st.fric.dissipation), float(work), float(stored), float(excess),
                    float(normal), np.array(sub), np.array(newton), int(sum(cut)), cone)


def pad_checks(p: PadCycle):
    """The ``Check`` list of the pad's path (module text)."""
    from tetcontact.validation.checks import Check

    off = p.contact_nodes[-1] == 0 and not p.force[-1].any()
    return [Check("Neo-Hookean pad, friction: sliding, held", bool(
                      p.slide_error <= SLIDE_TOL and p.held_ratio <= MU * (1 + CONE_TOL)
                      and p.stick_nodes[HOLD[0]] == p.contact_nodes[HOLD[0]] > 0),
                  f"|F_t|/|F_n| sliding = mu (1 {p.ratio[SLIDE] / MU - 1:+.1e}) (limit "
                  f"{SLIDE_TOL:g}), held / lifting at most {p.held_ratio:.6f} (mu = {MU:g})"),
            Check("Neo-Hookean pad, friction: dissipation balance", bool(
                      p.balance_error <= BALANCE_TOL and p.dissipation > 0 and off),
                  f"r_d du_d = dPsi + B - W_n + D within {p.balance_error:.1e} of the "
                  f"driven work (limit {BALANCE_TOL:g}), D = {p.dissipation:.4f} J, off the "
                  "floor at the end")]


def pad_lines(p: PadCycle) -> list[str]:
    """The report's lines of the pad's path."""
    L_ = ["**A Neo-Hookean pad on a rigid floor** (`validation/friction_pad.py`): 20 x 20 x "
          "10 mm, tet4 5 mm, E = 50 MPa, nu = 0.3, mu = 0.3, finite-strain Coulomb; the top "
          "face by one velocity table per component (dt = 0.5 s): pressed 0.5 mm in 2 s, "
          "slid along +x at 1 mm/s for 2 s, held 1 s, lifted at 0.6 mm/s.\n",
          "| t [s] | F_x [N] | F_z [N] | \\|F_t\\|/\\|F_n\\| | contact / stick nodes | D [J] |",
          "| --- | --- | --- | --- | --- | --- |"]
    for k in range(len(p.force)):
        L_.append(f"| {(k + 1) * DT:g} | {p.force[k, 0]:.4f} | {p.force[k, 2]:.4f} | "
                  f"{p.ratio[k]:.6f} | {int(p.contact_nodes[k])} / {int(p.stick_nodes[k])} | "
                  f"{p.dissipated[k]:.3e} |")
    L_.append(f"\nEnergy over the path: driven work {p.work:.6f} J = dPsi {p.stored:.2e} + "
              f"backward-Euler excess {p.excess:.6f} - normal work {p.normal:.2e} + "
              f"dissipation {float(p.dissipated.sum()):.6f} J, balance "
              f"{p.balance_error:.1e}; {int(p.substeps.max())} sub-step(s) per step, Newton "
              f"iterations per step {int(p.newton.min())}-{int(p.newton.max())}, "
              f"{p.cutbacks} cut-backs.\n")
    return L_
