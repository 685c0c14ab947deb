"""Cattaneo-Mindlin between two deformable bodies by mortar Coulomb friction.

Two identical hemispheres (R = 50 mm, tet4, the same E and nu, meshed alike), curved
faces touching at the origin; the upper flat face is pressed down by d (step 1), then
moved along +x with the approach held, one step per tangential load; the lower flat face
is held. For identical materials the Dundurs constant beta vanishes, so the normal and
the tangential problems decouple exactly and Mindlin's solution holds (Johnson 1985,
sec. 7.1; REFERENCE.md) with the pair's Hertz radius, which for identical spheres is the
one sphere's on a rigid plane (R_eff / E*_eff = (R / 2) / (E* / 2) = R / E*):

    a^3 = 3 P R (1 - nu^2) / (4 E),   c = a (1 - Q / (mu P))^(1/3).

Compared at the FE's own Q / (mu P) (P, Q the pair's normal and tangential force):

- the stick radius c_FE (the largest radius of a stick slave node) against c;
- the tangential force Q against the one the closed form gives at the prescribed
  relative motion of the two flat faces, "Mindlin + body": each hemisphere's flat face
  moves relative to its pole by ``mindlin.body_tangential_compliance`` (Mindlin's
  traction as a load on that mesh, no contact), and the poles stick to each other, so
  the flat faces move apart by the sum of the two; the ratio Q_ref / (mu P) is the one at
  which that sum is the prescribed motion (interpolated on a grid of ratios).

During the press the bodies deform alike on both sides (no relative slip by symmetry), so
it runs with friction; the stick/slip sets start from the press.

Acceptance (``mindlin_checks``, ``tetcontact validate``): at every tangential load a stick
zone and a slipping rim, the stick radius within one element size of c
(``STICK_TOL`` = 1 h) and the tangential compliance, the prescribed motion over Q, within
``COMPLIANCE_TOL`` = 5 % of Mindlin + body's (shift / Q against shift / Q_ref).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from tetcontact.fem.material import Material
from tetcontact.materials.linear import LinearElastic
from tetcontact.mesh.generate import Refinement, generate_cached
from tetcontact.model import DEFORMABLE, Body, ContactPair, Driven, Problem
from tetcontact.stepping.mortar import MortarOptions, MortarStepper
from tetcontact.validation.hertz import E_MOD, R_SRC
from tetcontact.validation.mindlin import body_tangential_compliance, hertz_radius

__all__ = ["COMPLIANCE_TOL", "STICK_TOL", "MortarMindlinRow", "MortarMindlinResult",
           "mindlin_checks", "mindlin_lines", "run_mortar_mindlin"]

STICK_TOL = 1.0  # |c_FE - c| in element sizes
COMPLIANCE_TOL = 0.05  # |(shift / Q) / (shift / Q_ref) - 1|


@dataclass(frozen=True)
class MortarMindlinRow:
    """One tangential load (FE against the closed forms).

    Attributes:
        ratio: Q / (mu P) of the FE solution; ratio_ref: the closed form's at the
            prescribed motion (module text).
        P, Q: The pair's normal and tangential force [N]; Q_ref = ratio_ref mu P [N].
        c_fe, c_ref: Stick radius [m] (module text).
        shift: Prescribed relative motion of the flat faces along x [m].
        stick_nodes, slip_nodes: Active slave nodes that stick / slip.
        outer, solves: Outer iterations and solves of the step.
    """

    ratio: float
    ratio_ref: float
    P: float
    Q: float
    Q_ref: float
    c_fe: float
    c_ref: float
    shift: float
    stick_nodes: int
    slip_nodes: int
    outer: int
    solves: int

    @property
    def compliance_error(self) -> float:
        """(shift / Q) / (shift / Q_ref) - 1 = Q_ref / Q - 1."""
        return float(self.Q_ref / self.Q - 1.0)


@dataclass
class MortarMindlinResult:
    fine: float  # element size in the contact zone [m]
    mu: float
    nu: float
    d: float  # approach [m]
    a: float  # Hertz radius of the pressed P [m]
    nodes: tuple[int, int] = (0, 0)
    rows: list[MortarMindlinRow] = field(default_factory=list)
    seconds: float = 0.0


def _hemisphere(z_center: float, axis_z: float, fine: float, coarse: float):
    return generate_cached("hemisphere", center=(0.0, 0.0, z_center), radius=R_SRC,
                           axis=(0.0, 0.0, axis_z), size=coarse, order=1,
                           refine=Refinement((0.0, 0.0, 0.0), 0.014, fine))


def _flat(mesh) -> np.ndarray:
    """Every DOF of the flat face ``(3 f,)`` int64, sorted."""
    flat = mesh.node_groups["flat"]
    return np.sort((3 * flat[:, None] + np.arange(3)).ravel()).astype(np.int64)


def run_mortar_mindlin(fine: float = 0.0015, ratios=(0.25, 0.5, 0.75), mu: float = 0.3,
                       nu: float = 0.3, d: float = 1e-3, coarse: float = 0.015,
                       solver: str = "superlu") -> MortarMindlinResult:
    """Press the pair by d [m] (step 1), then shear it to the motions that give
    Q / (mu P) = ``ratios`` by the reference (module text), one step each."""
    t0 = time.perf_counter()
    up = _hemisphere(R_SRC, -1.0, fine, coarse)
    lo = _hemisphere(-R_SRC, 1.0, fine, coarse)
    du, dl = _flat(up), _flat(lo)
    bu = Body("upper", DEFORMABLE, up, up.element, LinearElastic(E_MOD, nu),
              Driven(du, np.tile([0.0, 0.0, -d], du.size // 3)))
    bl = Body("lower", DEFORMABLE, lo, lo.element, LinearElastic(E_MOD, nu),
              Driven(dl, np.zeros(dl.size)))
    prob = Problem.from_bodies([bu, bl], [ContactPair("upper", "lower", "mortar")])
    st = MortarStepper(prob, "upper", "lower", 1.0, solver, MortarOptions(friction=(mu,)))
    res = st.advance()
    P = res.pairs[0].friction.normal_force
    a = hertz_radius(P, R_SRC, E_MOD, nu)
    mat = Material(E_MOD, nu)
    comp_up = body_tangential_compliance(up, mat, mu)
    comp_lo = body_tangential_compliance(lo, mat, mu)

    def reference(r, P):  # the flat faces' relative motion [m] at the ratios r
        return comp_up(r, P) + comp_lo(r, P)

    targets = reference(ratios, P)
    out = MortarMindlinResult(fine, mu, nu, d, a, (up.n_points, lo.n_points))
    comp = st.d_dofs % 3
    on_up = np.isin(st.d_dofs, prob.dofmap.to_global("upper", du))
    X = up.points
    r_node = np.linalg.norm(X[:, :2], axis=1)
    grid = np.linspace(0.0, 0.995, 200)
    for k, shift in enumerate(targets):
        t = k + 2.0
        # the mortar stepper prescribes t * d_vel (constant velocities): the motion at t
        st.d_vel = np.where(on_up, np.where(comp == 0, shift, np.where(comp == 2, -d, 0.0))
                            / t, 0.0)
        res = st.advance()
        f = res.pairs[0].friction
        P, Q = f.normal_force, f.tangential_force
        ratio = Q / (mu * P)
        a_k = hertz_radius(P, R_SRC, E_MOD, nu)
        c_ref = a_k * (1.0 - ratio) ** (1.0 / 3.0) if ratio < 1.0 else 0.0
        stick = st.friction.state.stick & st.active
        c_fe = float(r_node[stick].max()) if stick.any() else 0.0
        ratio_ref = float(np.interp(shift, reference(grid, P), grid))
        out.rows.append(MortarMindlinRow(
            ratio=ratio, ratio_ref=ratio_ref, P=P, Q=Q, Q_ref=ratio_ref * mu * P,
            c_fe=c_fe, c_ref=c_ref, shift=float(shift), stick_nodes=f.stick_nodes,
            slip_nodes=f.slip_nodes, outer=int(st.friction.outer), solves=res.iterations))
    out.seconds = time.perf_counter() - t0
    return out


def mindlin_checks(r: MortarMindlinResult):
    """The ``Check`` of the two hemispheres (module text): every row judged."""
    from tetcontact.validation.checks import Check

    stick = max(abs(w.c_fe - w.c_ref) for w in r.rows) / r.fine
    comp = max(abs(w.compliance_error) for w in r.rows)
    partial = all(w.stick_nodes > 0 and w.slip_nodes > 0 for w in r.rows)
    return [Check(f"two deformable spheres with friction (Cattaneo-Mindlin, mortar), "
                  f"h = {r.fine * 1e3:g} mm",
                  bool(r.rows and partial and stick <= STICK_TOL and comp <= COMPLIANCE_TOL),
                  f"stick radius within {stick:.2f} h of Mindlin's (limit {STICK_TOL:g} h), "
                  f"tangential compliance within {comp:.1%} of Mindlin + body (limit "
                  f"{COMPLIANCE_TOL:.0%}), Q/(mu P) = "
                  + ", ".join(f"{w.ratio:.2f}" for w in r.rows)
                  + ("" if partial else "; not every load in partial slip"))]


def mindlin_lines(r: MortarMindlinResult) -> list[str]:
    """The report's lines of the two hemispheres."""
    L = ["**Two deformable spheres with friction** (`validation/mortar_mindlin.py`): two "
         f"identical hemispheres (R = 50 mm, tet4, E = {E_MOD / 1e6:g} MPa, nu = {r.nu:g}, "
         f"{r.fine * 1e3:g} mm within 14 mm of the contact, {r.nodes[0]} nodes each), mortar "
         f"Coulomb friction mu = {r.mu:g}, pressed by d = {r.d * 1e3:g} mm (a = "
         f"{r.a * 1e3:.2f} mm), then sheared with the approach held. Equal materials: "
         "the normal and tangential problems uncouple and Mindlin's solution holds; c = "
         "a (1 - Q/(mu P))^(1/3); Q_ref the tangential force of Mindlin + body at the "
         "prescribed motion (the bodies' own shear compliance added); the compliance is "
         "the motion over the force.\n",
         "| Q/(mu P) | Q_ref/(mu P) | Q [N] | Q_ref [N] | compliance / reference - 1 | "
         "c_FE [mm] | c [mm] | (c_FE - c) / h | stick / slip nodes |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for w in r.rows:
        L.append(f"| {w.ratio:.3f} | {w.ratio_ref:.3f} | {w.Q:.3f} | {w.Q_ref:.3f} | "
                 f"{w.compliance_error:+.2%} | {w.c_fe * 1e3:.2f} | {w.c_ref * 1e3:.2f} | "
                 f"{(w.c_fe - w.c_ref) / r.fine:+.2f} | {w.stick_nodes} / {w.slip_nodes} |")
    L.append("")
    return L
