"""Validation cases of the two-body dual mortar formulation (stepping/mortar.py).

- :func:`rigid_limit`: the Hertz hemisphere of the existing suite (R = 50 mm, pole at the
  origin, flat face driven down by d) pressed on a box that is deformable but 10^6 times
  stiffer (bottom face fixed), against the frictionless formulation's result on the same
  box as a rigid target (``validation.hertz.run_hertz``, the same source mesh).
- :func:`two_spheres`: two deformable hemispheres of R = 50 mm, curved faces touching at
  the origin, with dissimilar materials (E1 = 2 E2, nu1 = 0.3, nu2 = 0.45) and
  independently made meshes (the lower one 1.17 times coarser near the contact); the upper
  flat face is driven down by d, the lower is held. Hertz (REFERENCE.md): 1/E* =
  (1 - nu1^2)/E1 + (1 - nu2^2)/E2, 1/R = 1/R1 + 1/R2, F = 4 E* a^3 / (3 R),
  p0 = 3 F / (2 pi a^2) = (6 F E*^2 / (pi^3 R^2))^(1/3). The relations F(a) and p0(F) do
  not involve the far-field approach, so the finite bodies (hemispheres, not
  half-spaces) do not enter; a and p0 come from the Hertz profile fitted to the slave's
  multipliers (``validation.hertz.fit_pressure``). The approach d is compared with Hertz
  alone (the hemispheres are stiffer than half-spaces: ~7 % at d = 1 mm for one
  hemisphere on a rigid plane in the existing suite; not corrected here).

Assumptions of Hertz: small strain, frictionless, contact radius small against R (a/R
= 0.1 at d = 1 mm), half-spaces. The dual multiplier lambda_j is the pressure in the dual
basis, a weighted mean of the pressure over node j's facets (``int p N_j / int N_j`` by
biorthogonality): it smooths the edge of the contact zone over one element, so the
fitted a (and with it F(a)) is biased upward on coarse meshes (a/h small).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tetcontact.materials.linear import LinearElastic
from tetcontact.mesh.generate import Refinement, generate_cached
from tetcontact.model import DEFORMABLE, Body, ContactPair, Driven, Problem
from tetcontact.stepping.mortar import MortarStepper
from tetcontact.validation.hertz import R_SRC, HertzCase, _source, _support, fit_pressure, run_hertz

__all__ = ["RigidLimit", "TwoSpheres", "rigid_limit", "two_spheres"]

E_LOW = 5.0e7  # [Pa]


def _flat_support(mesh, v: float) -> Driven:
    """Flat face driven in z at ``v`` [m/s] plus the 3 pins of the existing suite
    (statically determinate: they remove the rigid motions left by the frictionless
    contact)."""
    flat, pins = _support(mesh)
    dofs = np.r_[3 * flat + 2, pins]
    vel = np.r_[np.full(flat.size, v), np.zeros(3)]
    o = np.argsort(dofs)
    return Driven(dofs[o], vel[o])


@dataclass(frozen=True)
class RigidLimit:
    order: int
    d: float  # [m]
    force_mortar: float  # [N]
    force_frictionless: float  # [N]
    master_reaction: float  # z force on the box from its own nodal reactions [N]
    iterations: int
    seconds: float

    @property
    def error(self) -> float:
        return self.force_mortar / self.force_frictionless - 1.0


def rigid_limit(order: int, d: float = 0.5e-3, ratio: float = 1e6, nu: float = 0.3,
                solver: str = "auto") -> RigidLimit:
    """The hemisphere (slave) on a box ``ratio`` times stiffer (master) by mortar, and on
    the rigid box by the frictionless formulation, both to approach ``d`` [m] in one step."""
    case = HertzCase("plane", order, nu)
    ref = run_hertz(case, ds=(d,), compliance=False)
    t0 = time.perf_counter()
    src = _source(order, case.fine, case.coarse, case.zone)
    box = generate_cached("box", lower=(-0.03, -0.03, -0.02), upper=(0.03, 0.03, 0.0),
                          size=0.01, order=order)
    bot = np.flatnonzero(np.abs(box.points[:, 2] + 0.02) < 1e-9)
    bd = np.sort(np.r_[3 * bot, 3 * bot + 1, 3 * bot + 2])
    ball = Body("ball", DEFORMABLE, src, src.element, LinearElastic(E_LOW, nu),
                _flat_support(src, -1.0))
    plate = Body("box", DEFORMABLE, box, box.element, LinearElastic(E_LOW * ratio, nu),
                 Driven(bd, np.zeros(bd.size)))
    prob = Problem.from_bodies([ball, plate], [ContactPair("ball", "box", "mortar")])
    st = MortarStepper(prob, "ball", "box", d, solver)
    res = st.advance()
    return RigidLimit(order, d, float(res.force[2]), float(ref.force[0]),
                      float(res.bodies["box"].reaction_force[2]), res.iterations,
                      time.perf_counter() - t0)


@dataclass(frozen=True)
class TwoSpheres:
    order: int
    fine: float  # element size near the contact of the upper body [m]
    d: float  # approach [m]
    nodes: tuple[int, int]
    slave: str
    force: float  # on the slave, |F_z| [N]
    master_reaction: float  # |F_z| from the master's own nodal reactions [N]
    a_fit: float  # [m]
    p0_fit: float  # [Pa]
    E_star: float  # [Pa]
    R: float  # effective radius [m]
    max_penetration: float  # [m]
    min_pressure: float  # of the active nodes [Pa]
    iterations: int
    seconds: float

    @property
    def force_hertz_a(self) -> float:
        """4 E* a^3 / (3 R) at the fitted a [N]."""
        return 4.0 * self.E_star * self.a_fit ** 3 / (3.0 * self.R)

    @property
    def p0_hertz_force(self) -> float:
        """(6 F E*^2 / (pi^3 R^2))^(1/3) at the computed F [Pa]."""
        return (6.0 * self.force * self.E_star ** 2 / (np.pi ** 3 * self.R ** 2)) ** (1 / 3)

    @property
    def force_hertz_d(self) -> float:
        """Hertz's half-space force at approach d [N] (no finite-body correction)."""
        return 4.0 / 3.0 * self.E_star * np.sqrt(self.R) * self.d ** 1.5


def two_spheres(order: int, fine: float, d: float = 1e-3, coarse: float = 0.015,
                materials=((2 * E_LOW, 0.3), (E_LOW, 0.45)), solver: str = "auto"
                ) -> TwoSpheres:
    """Two deformable hemispheres pressed by ``d`` [m] in one step (module text)."""
    t0 = time.perf_counter()
    R = R_SRC
    up = generate_cached("hemisphere", center=(0.0, 0.0, R), radius=R, axis=(0.0, 0.0, -1.0),
                         size=coarse, order=order, refine=Refinement((0, 0, 0), 0.014, fine))
    lo = generate_cached("hemisphere", center=(0.0, 0.0, -R), radius=R, axis=(0.0, 0.0, 1.0),
                         size=coarse, order=order,
                         refine=Refinement((0, 0, 0), 0.014, 1.17 * fine))
    (E1, n1), (E2, n2) = materials
    bu = Body("upper", DEFORMABLE, up, up.element, LinearElastic(E1, n1), _flat_support(up, -1.0))
    bl = Body("lower", DEFORMABLE, lo, lo.element, LinearElastic(E2, n2), _flat_support(lo, 0.0))
    slave, master = ("upper", "lower") if up.n_points >= lo.n_points else ("lower", "upper")
    prob = Problem.from_bodies([bu, bl], [ContactPair(slave, master, "mortar")])
    st = MortarStepper(prob, slave, master, d, solver)
    res = st.advance()
    x = res.bodies[slave].points[st.active]
    p = st.lam[st.active]
    a, p0 = fit_pressure(np.linalg.norm(x[:, :2], axis=1), p)
    E_star = 1.0 / ((1 - n1 ** 2) / E1 + (1 - n2 ** 2) / E2)
    return TwoSpheres(order, fine, d, (up.n_points, lo.n_points), slave,
                      abs(float(res.force[2])), abs(float(res.bodies[master].reaction_force[2])),
                      a, p0, E_star, R / 2.0, res.max_penetration,
                      float(p.min()) if p.size else 0.0, res.iterations,
                      time.perf_counter() - t0)
