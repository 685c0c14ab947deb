"""Validation cases of the two-body dual mortar formulation (stepping/mortar.py).

- :func:`mortar_patch`: the contact patch test between non-matching meshes (two stacked
  blocks, ``stacked_blocks``) against the closed-form uniaxial stress.
- :func:`mortar_stack`: three pairs in one system: a held rigid plate, two blocks of
  different E and nu on non-matching meshes, a rigid punch moving down; the three pair
  forces against each other and the springs in series ``d / (H1/(E1 A) + H2/(E2 A))``.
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
  not involve the far-field approach, so the finite bodies do not enter them; a and p0
  come from the Hertz profile fitted to the multipliers in their own weak sense
  (:func:`weak_hertz_fit`: a dual multiplier is the weighted mean
  ``int lambda_h L_k / int L_k`` of the discrete traction over node k's triangles, not a
  point value, so the Hertz profile is compared through the same moments). The force at
  the approach d is compared with the finite-body reference
  (:func:`pair_reference_force`: Hertz for the local approach, both hemispheres'
  compliances measured without contact, ``pair_compliance``, and both bodies' coupling
  factor, ``pair_coupling_factor``).

Assumptions of Hertz: small strain, frictionless, contact radius small against R (a/R
= 0.1 at d = 1 mm), half-spaces; those of the finite-body reference in
:func:`pair_reference_force` and docs/validation_mortar.md.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from tetcontact.materials.linear import LinearElastic
from tetcontact.mesh.generate import Refinement, generate_cached
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import DEFORMABLE, RIGID, Body, ContactPair, Driven, Problem, RigidMotion
from tetcontact.stepping.mortar import MortarStepper
from tetcontact.validation.hertz import (
    E_MOD,
    R_SRC,
    HertzCase,
    fit_pressure,
    hertz_source,
    hertz_support,
    reference_compliance,
    run_hertz,
)

__all__ = ["RigidLimit", "TwoSpheres", "rigid_limit", "two_spheres", "sphere_record",
           "weak_hertz_fit", "PATCH_CASES", "MortarPatch", "mortar_patch", "stacked_blocks",
           "block_mesh", "holding", "rollers", "MortarStack", "mortar_stack", "pair_compliance",
           "pair_coupling_factor",
           "pair_reference_force"]

E_LOW = 5.0e7  # [Pa]


def _flat_support(mesh, v: float) -> Driven:
    """Flat face driven in z at ``v`` [m/s] plus the 3 pins of the existing suite
    (statically determinate: they remove the rigid motions left by the frictionless
    contact)."""
    flat, pins = hertz_support(mesh)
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
    src = hertz_source(order, case.fine, case.coarse, case.zone)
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
    """One two-spheres run: the FE numbers and the references they are compared with."""

    order: int
    fine: float  # element size near the contact of the upper body [m]
    d: float  # approach: the upper flat face's displacement, the lower held [m]
    nodes: tuple[int, int]  # (upper, lower)
    slave: str
    force: float  # on the slave, |F_z| [N]
    master_reaction: float  # |F_z| from the master's own nodal reactions [N]
    a_fit: float  # contact radius of the weak Hertz fit (weak_hertz_fit) [m]
    p0_fit: float  # peak pressure of the weak Hertz fit [Pa]
    a_nodal: float  # the Hertz profile fitted to the nodal multipliers (fit_pressure) [m]
    p0_nodal: float  # [Pa]
    materials: tuple[tuple[float, float], tuple[float, float]]  # (E [Pa], nu) upper, lower
    compliance: tuple[float, float]  # body compliance c of (upper, lower) [m/N]; nan: none
    max_penetration: float  # largest -g_j/d_j at the multiplier nodes [m]
    penetration_tol: float  # the stepper's geometric tolerance 1e-6 h (h: mean edge) [m]
    min_pressure: float  # of the active nodes [Pa]
    iterations: int
    seconds: float
    # the slave's surface at the solution: points (n, 3) [m], corner triangles (k, 3) of
    # its candidate facets, the multiplier lambda (n,) [Pa] (zero off the active set)
    surface_points: np.ndarray = field(default=None, repr=False)
    surface_facets: np.ndarray = field(default=None, repr=False)
    multiplier: np.ndarray = field(default=None, repr=False)

    @property
    def E_star(self) -> float:
        """1/E* = sum (1 - nu^2)/E [Pa]."""
        return 1.0 / sum((1 - nu ** 2) / E for E, nu in self.materials)

    @property
    def R(self) -> float:
        """Effective radius 1/R = 1/R1 + 1/R2 [m]."""
        return R_SRC / 2.0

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

    @property
    def f_body(self) -> float:
        """Hertz + both bodies' compliances at approach d [N] (``pair_reference_force``)."""
        return pair_reference_force(self.d, self.R, self.materials, sum(self.compliance),
                                    coupling=False)

    @property
    def f_ref(self) -> float:
        """Hertz + both compliances + the first-order coupling of both bodies [N]."""
        return pair_reference_force(self.d, self.R, self.materials, sum(self.compliance))


def pair_coupling_factor(dl: float, R: float, materials) -> float:
    """F / F_Hertz from the normal-tangential coupling of both curved bodies [-].

    ``validation.hertz.coupling_factor`` per body against a flat interface: body i of
    radius R_i = 50 mm closes the gap by K_i = (1 - 2 nu_i)(1 + nu_i) p0 a^2 / (3 E_i R_i),
    and with p0 = 2 E* a / (pi R), d_l = a^2 / R: k = sum K_i / d_l =
    sum 2 (1 - 2 nu_i)(1 + nu_i) E* a / (3 pi E_i R_i), F / F_Hertz = (1 + k)^1.5. Exact at
    first order for two equal bodies (the symmetry plane is a frictionless rigid plane
    for each); for dissimilar ones the interface is curved, 1/R_int = ((k2 - k1)/(k1 + k2))
    / R_1 with k_i = (1 - nu_i^2)/E_i (0.27 / R_1 here), which this estimate leaves out.
    ``dl`` the local approach [m], ``R`` the effective radius [m], ``materials`` ((E, nu),
    (E, nu))."""
    E_star = 1.0 / sum((1 - nu ** 2) / E for E, nu in materials)
    a = np.sqrt(R * dl)
    k = sum(2 * (1 - 2 * nu) * (1 + nu) * E_star * a / (3 * np.pi * E * R_SRC)
            for E, nu in materials)
    return float((1.0 + k) ** 1.5)


def pair_reference_force(d: float, R: float, materials, c: float, coupling: bool = True
                         ) -> float:
    """F [N] solving d = d_l - c F, F = kappa(d_l) 4/3 E* sqrt(R) d_l^1.5: Hertz for the
    local approach d_l, the compliance c = c_1 + c_2 [m/N] both finite bodies lack against
    half-spaces (each measured without contact, ``pair_compliance``), kappa the
    ``pair_coupling_factor`` (1 with ``coupling=False``). nan if c is not finite or there
    is no root."""
    from scipy.optimize import brentq

    if not np.isfinite(c) or d <= 0:
        return float("nan")
    E_star = 1.0 / sum((1 - nu ** 2) / E for E, nu in materials)

    def force(dl: float) -> float:
        F = 4.0 / 3.0 * E_star * np.sqrt(R) * dl ** 1.5
        return F * pair_coupling_factor(dl, R, materials) if coupling else F

    def h(dl: float) -> float:
        return dl - c * force(dl) - d

    lo, hi = (0.0, d) if c <= 0 else (d, 2.0 * d)
    while h(hi) < 0:
        hi *= 2.0
        if hi > 1e3 * d:
            return float("nan")
    return force(brentq(h, lo, hi, xtol=1e-16, rtol=1e-14))


def pair_compliance(materials, R: float, d: float) -> tuple[float, float]:
    """(c_upper, c_lower) [m/N]: each hemisphere's compliance missing against a half-space
    under the Hertz pressure of the pair at approach d (radius a = sqrt(R d)),
    ``validation.hertz.body_compliance`` on the suite's reference tet10 mesh (1.5 mm near
    the pole) with the flat face held in z as in the contact run. c depends on the
    pressure's shape, not its amplitude, and scales as 1/E: c_i = c(nu_i; E_MOD) E_MOD / E_i.
    The lower hemisphere is the mirror image of the upper one (same c)."""
    return tuple(float(reference_compliance(nu, R, (d,))[0]) * E_MOD / E
                 for E, nu in materials)


def two_spheres(order: int, fine: float, d: float = 1e-3, coarse: float = 0.015,
                materials=((2 * E_LOW, 0.3), (E_LOW, 0.45)), solver: str = "auto",
                compliance: bool = True) -> TwoSpheres:
    """Two deformable hemispheres pressed by ``d`` [m] in one step (module text);
    ``compliance``: measure both bodies' compliances for the force reference (two tet10
    traction solves, cached per process), else nan."""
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
    seconds = time.perf_counter() - t0
    return sphere_record(order, fine, d, (up.n_points, lo.n_points), slave,
                         abs(float(res.force[2])),
                         abs(float(res.bodies[master].reaction_force[2])),
                         res.bodies[slave].points, st.fs[:, :3].copy(),
                         np.where(st.active, st.lam, 0.0), tuple(materials),
                         res.max_penetration, st.pen_tol, res.iterations, seconds,
                         compliance)


def sphere_record(order, fine, d, nodes, slave, force, reaction, points, facets, lam,
                  materials, max_penetration, penetration_tol, iterations, seconds,
                  compliance=True) -> TwoSpheres:
    """The ``TwoSpheres`` record of a solved pair: both Hertz fits of the slave's
    multipliers ``lam (n,)`` [Pa] on ``points (n, 3)`` [m], ``facets (k, 3)``, and the
    compliances (nan unless ``compliance``)."""
    act = lam > 0
    r = np.linalg.norm(points[:, :2], axis=1)
    an, pn = fit_pressure(r[act], lam[act])
    aw, pw = weak_hertz_fit(points, facets, lam)
    c = (pair_compliance(materials, R_SRC / 2.0, d) if compliance
         else (float("nan"), float("nan")))
    on = np.zeros(len(points), dtype=bool)
    on[np.unique(facets)] = True
    pa = lam[on & (lam != 0)]
    return TwoSpheres(order, fine, d, tuple(nodes), slave, force, reaction, aw, pw, an, pn,
                      tuple(tuple(m) for m in materials), c, max_penetration, penetration_tol,
                      float(pa.min()) if pa.size else 0.0, iterations, seconds, points,
                      facets, lam)


# --------------------------------------------------------------------------- patch test

# (lower cubes per side, upper cubes per side, lower order, upper order, slave, method):
# coarse over fine and fine over coarse, either body slave, tet4, tet10 and mixed
PATCH_CASES = (
    (4, 3, 1, 1, "low", "eliminate"),
    (3, 4, 1, 1, "low", "eliminate"),
    (4, 3, 1, 1, "up", "eliminate"),
    (3, 4, 1, 1, "up", "saddle"),
    (3, 2, 2, 2, "low", "eliminate"),
    (2, 3, 2, 2, "low", "eliminate"),
    (3, 2, 2, 2, "up", "saddle"),
    (2, 3, 2, 1, "up", "eliminate"),
    (2, 3, 1, 2, "up", "eliminate"),
)


def block_mesh(n: int, lower, upper, order: int, seed: int) -> TetMesh:
    """Structured Kuhn tets of n^3 cubes on the box ``lower``-``upper`` [m], interior
    nodes jittered by 20 % (``seed``); tet10 with ``order = 2``."""
    x, c = box_tets(n, lower, upper, jitter=0.2, seed=seed)
    if order == 2:
        x, c = add_midedge_nodes(x, c)
    return TetMesh(x, c)


def holding(mesh: TetMesh, z_face: float, vz: float, corner_z: float) -> Driven:
    """u_z = vz t on the face z = z_face; in-plane rigid motion stopped at two corners
    of that face ((0,0): u_x = u_y = 0; (1,0): u_y = 0), statically determinate."""
    x = mesh.points
    on = np.flatnonzero(np.abs(x[:, 2] - z_face) < 1e-12)
    a = int(np.argmin(np.linalg.norm(x - (0.0, 0.0, corner_z), axis=1)))
    b = int(np.argmin(np.linalg.norm(x - (1.0, 0.0, corner_z), axis=1)))
    dofs = np.concatenate([3 * on + 2, [3 * a, 3 * a + 1, 3 * b + 1]])
    vel = np.concatenate([np.full(on.size, vz), [0.0, 0.0, 0.0]])
    order = np.argsort(dofs)
    return Driven(dofs[order].astype(np.int64), vel[order])


def stacked_blocks(n_low, n_up, order_low=1, order_up=1, E=(1e7, 2e7), nu=(0.3, 0.45),
                   H=(0.5, 0.5), v=1e-3, rigid_low=False, overlap=0.0):
    """Lower block [0,1]^2 x [0, H0] (bottom: u_z = 0), upper block on it, [0,1]^2 x
    [H0, H0 + H1] (top: u_z = -v t), meshed independently (``block_mesh``, seeds 1, 2).
    Both have in-plane rigid motion stopped at two corners of their outer faces; the
    interface z = H0 is free to slide. ``overlap`` [m]: the upper block starts that far
    inside the lower one (a bad input).

    Returns the Problem (bodies "low", "up") and the closed-form sigma_zz per unit time
    [Pa/s]: -v / (H0/E0 + H1/E1) (uniaxial stress in both, laterally free; -v E1/H1
    on a rigid lower block).
    """
    H0, H1 = H
    low = block_mesh(n_low, (0, 0, 0), (1, 1, H0), order_low, 1)
    up = block_mesh(n_up, (0, 0, H0 - overlap), (1, 1, H0 + H1), order_up, 2)
    if rigid_low:
        bl = Body("low", RIGID, low, low.element)
    else:
        bl = Body("low", DEFORMABLE, low, low.element, LinearElastic(E[0], nu[0]),
                  holding(low, 0.0, 0.0, 0.0))
    bu = Body("up", DEFORMABLE, up, up.element, LinearElastic(E[1], nu[1]),
              holding(up, H0 + H1, -v, H0 + H1))
    prob = Problem.from_bodies([bl, bu], [ContactPair("up", "low", "mortar")])
    sigma = -v * E[1] / H1 if rigid_low else -v / (H0 / E[0] + H1 / E[1])
    return prob, sigma


@dataclass(frozen=True)
class MortarPatch:
    """The contact patch test between non-matching meshes (``stacked_blocks``, one step):
    largest relative deviations from the closed form [-]."""

    n_low: int
    n_up: int
    order_low: int
    order_up: int
    slave: str
    method: str
    szz: float  # max |sigma_zz / sigma - 1| over both blocks' elements
    others: float  # max |other stress| / |sigma|
    pressure: float  # max |lambda / -sigma - 1| over the active nodes
    balance: float  # |F_slave + F_master| / |F_slave| (master's own nodal reactions)
    all_active: bool  # every interface corner of the slave is active

    @property
    def worst(self) -> float:
        return max(self.szz, self.others, self.pressure, self.balance)


def mortar_patch(n_low: int, n_up: int, order_low: int, order_up: int, slave: str,
                 method: str) -> MortarPatch:
    """One row of ``PATCH_CASES`` (SuperLU: round-off only)."""
    from tetcontact.stepping.mortar import MortarOptions

    prob, sig = stacked_blocks(n_low, n_up, order_low, order_up)
    master = "up" if slave == "low" else "low"
    st = MortarStepper(prob, slave, master, 1.0, "superlu", MortarOptions(method=method))
    res = st.advance()
    s = np.vstack([b.stress for b in res.bodies.values()])
    p = res.bodies[slave].contact_pressure[st.active]
    fs, fm = res.force, res.bodies[master].reaction_force
    return MortarPatch(
        n_low, n_up, order_low, order_up, slave, method,
        szz=float(np.abs(s[:, 2] / sig - 1.0).max()),
        others=float(np.abs(s[:, [0, 1, 3, 4, 5]]).max() / abs(sig)),
        pressure=float(np.abs(p / -sig - 1.0).max()) if p.size else float("inf"),
        balance=float(np.abs(fs + fm).max() / np.abs(fs).max()),
        all_active=bool(st.active.sum() == st.last_coupling.nodes.size))


# --------------------------------------------------------------------------- a stack


def rollers(mesh: TetMesh, z0: float, z1: float) -> Driven:
    """Symmetry rollers on the side faces x = 0 (u_x = 0) and y = 0 (u_y = 0) of a block
    between z0 and z1 [m], the nodes of its top and bottom faces left out (those carry the
    contact; a node with a driven DOF carries no multiplier). They stop the in-plane rigid
    motion and the rotations but leave u_z free, and are consistent with uniaxial stress
    in z (u_x = -nu eps x vanishes at x = 0, u_y at y = 0): the contact holds the block."""
    x = mesh.points
    inside = (x[:, 2] > z0 + 1e-12) & (x[:, 2] < z1 - 1e-12)
    dofs = np.concatenate([3 * np.flatnonzero(inside & (np.abs(x[:, 0]) < 1e-12)),
                           3 * np.flatnonzero(inside & (np.abs(x[:, 1]) < 1e-12)) + 1])
    dofs = np.sort(dofs).astype(np.int64)
    return Driven(dofs, np.zeros(dofs.size))


@dataclass(frozen=True)
class MortarStack:
    """The stack (:func:`mortar_stack`) after each step.

    Attributes:
        d: The punch's travel [m] per step ``(k,)``.
        forces: ``(k, 3)`` [N]: the compressive force of each pair (plate-low, low-up,
            up-punch), the z force on its slave signed so that compression is positive.
        closed_form: ``d / (H1/(E1 A) + H2/(E2 A))`` [N] per step ``(k,)``.
        spread: Largest ``|F_i - F_j| / F`` over the pairs and steps [-].
        error: Largest ``|F / closed_form - 1|`` over the pairs and steps [-].
        contact_nodes: Active slave nodes per pair at the last step.
    """

    d: np.ndarray
    forces: np.ndarray
    closed_form: np.ndarray
    spread: float
    error: float
    contact_nodes: tuple[int, ...]


def mortar_stack(n_low: int = 4, n_up: int = 3, E=(1e7, 3e7), nu=(0.3, 0.4),
                 H=(0.8, 0.6), v=1e-3, steps: int = 2, solver: str = "superlu"
                 ) -> MortarStack:
    """A held rigid plate (z <= 0), the block "low" [0,1]^2 x [0, H0] (E0, nu0; n_low
    cubes a side), the block "up" [0,1]^2 x [H0, H0 + H1] (E1, nu1; n_up cubes, an
    independent jittered mesh) and a rigid punch above, moving down at ``v`` [m/s] (dt =
    1 s), every surface touching at t = 0. Each block is held by :func:`rollers` and the
    contact; three mortar pairs in one system: (low, plate), (up, low) and (up, punch)
    as (slave, master).

    Closed form (springs in series): uniaxial stress sigma = -F / A in both blocks, A =
    1 m^2, so F = d / (H0/(E0 A) + H1/(E1 A)). Assumptions: small strain (the mortar
    integrals are taken at the current positions; the blocks' different lateral
    expansion, nu eps, shrinks the loaded footprint by O(nu eps) at the rims, which is not
    in the closed form), frictionless contact, sides free but for the rollers (which carry
    no force in the uniaxial state), tet4 (exact for a homogeneous strain).
    """
    from tetcontact.stepping.mortar import MortarOptions

    H0, H1 = H
    low = block_mesh(n_low, (0, 0, 0), (1, 1, H0), 1, 1)
    up = block_mesh(n_up, (0, 0, H0), (1, 1, H0 + H1), 1, 2)
    # each body thicker than the contact search (2 element sizes and the step's travel)
    plate = TetMesh(*box_tets(2, (-0.25, -0.25, -0.5), (1.25, 1.25, 0.0)))
    punch = TetMesh(*box_tets(2, (-0.25, -0.25, H0 + H1), (1.25, 1.25, H0 + H1 + 0.5)))
    bodies = [Body("plate", RIGID, plate, plate.element),
              Body("low", DEFORMABLE, low, low.element, LinearElastic(E[0], nu[0]),
                   rollers(low, 0.0, H0)),
              Body("up", DEFORMABLE, up, up.element, LinearElastic(E[1], nu[1]),
                   rollers(up, H0, H0 + H1)),
              Body("punch", RIGID, punch, punch.element,
                   motion=RigidMotion.translating((0.0, 0.0, -v)))]
    pairs = [("low", "plate"), ("up", "low"), ("up", "punch")]
    prob = Problem.from_bodies(bodies, [ContactPair(s, m, "mortar") for s, m in pairs])
    st = MortarStepper(prob, None, None, 1.0, solver, MortarOptions(), pairs=pairs)
    sign = np.array([1.0, 1.0, -1.0])  # the punch pushes its slave (up) down
    d, forces = [], []
    for _ in range(steps):
        res = st.advance()
        d.append(v * res.time)
        forces.append(sign * np.array([p.force[2] for p in res.pairs]))
    d, forces = np.array(d), np.array(forces)
    closed = d / (H0 / E[0] + H1 / E[1])
    spread = float(((forces.max(axis=1) - forces.min(axis=1)) / np.abs(forces).max(axis=1)
                    ).max())
    error = float(np.abs(forces / closed[:, None] - 1.0).max())
    return MortarStack(d, forces, closed, spread, error,
                       tuple(int(p.contact_nodes) for p in res.pairs))


# --------------------------------------------------------------------------- pressure


def _subdivided_rule(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The degree-4 triangle rule on each of the n^2 congruent sub-triangles of the
    reference triangle: points ``(q, 2)``, weights ``(q,)`` (sum 1/2). For integrands
    with a kink inside the facet (the Hertz profile at r = a), where one rule on the
    whole facet would be inaccurate."""
    from tetcontact.elements import TRI_DEGREE4

    P, W = TRI_DEGREE4.points, TRI_DEGREE4.weights
    pts, wts = [], []
    for i in range(n):
        for j in range(n - i):
            o = np.array([i, j], dtype=np.float64) / n
            pts.append(o + P / n)  # upward sub-triangle
            wts.append(W / n ** 2)
            if i + j < n - 1:  # downward: vertices (i+1, j), (i, j+1), (i+1, j+1)
                q = np.array([i + 1, j + 1], dtype=np.float64) / n - P / n
                pts.append(q)
                wts.append(W / n ** 2)
    return np.vstack(pts), np.concatenate(wts)


def _hertz_moments(x: np.ndarray, tri: np.ndarray, a: float, n_sub: int = 8
                   ) -> np.ndarray:
    """``int sqrt(1 - r^2/a^2)_+ L_k dA`` per node ``(n,)`` [m^2] over the triangles
    ``tri (k, 3)`` of points ``x (n, 3)`` [m] (L_k the linear hat of node k, r the distance
    from the z axis): the moments of the unit Hertz profile of radius a [m]."""
    P, W = _subdivided_rule(n_sub)
    L = np.column_stack([1.0 - P[:, 0] - P[:, 1], P[:, 0], P[:, 1]])  # (q, 3)
    p = x[tri]  # (k, 3, 3)
    area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)  # 2 A
    xq = np.einsum("qa,kai->kqi", L, p)
    r2 = xq[..., 0] ** 2 + xq[..., 1] ** 2
    prof = np.sqrt(np.clip(1.0 - r2 / a ** 2, 0.0, None))  # (k, q)
    mk = np.einsum("kq,q,qa,k->ka", prof, W, L, area2)  # (k, 3)
    out = np.zeros(len(x))
    np.add.at(out, tri.ravel(), mk.ravel())
    return out


def weak_hertz_fit(x: np.ndarray, tri: np.ndarray, lam: np.ndarray
                   ) -> tuple[float, float]:
    """(a [m], p0 [Pa]) of the Hertz profile fitted to the dual multipliers in their own,
    weak sense.

    The multiplier field is ``lambda_h = sum_j lambda_j psi_j`` on the slave's corner
    triangles, and by biorthogonality its moment against the linear hat of node k is
    ``m_k = int lambda_h L_k = lambda_k A_k`` (A_k = a third of the area of k's triangles):
    a nodal multiplier is a weighted mean of the pressure over k's triangles, not a
    point value. The fit compares like with like: the same moments of the Hertz profile,
    ``p0 int sqrt(1 - r^2/a^2)_+ L_k`` (each triangle integrated with the degree-4 rule on
    64 sub-triangles, for the kink at r = a), least squares over every node of the
    triangles within 1.5 times the outermost active node's radius (active or not: the
    nodes just outside the zone, m_k = 0, bound a from above). p0 is linear (closed form
    at each a); a minimises the residual on [0.5, 1.5] times the outermost active radius.
    Returns ``(nan, nan)`` with fewer than 3 active nodes."""
    from scipy.optimize import minimize_scalar

    x, tri, lam = np.asarray(x), np.asarray(tri), np.asarray(lam)
    act = lam > 0
    if act.sum() < 3:
        return float("nan"), float("nan")
    r = np.linalg.norm(x[:, :2], axis=1)
    rmax = float(r[act].max())
    tri = tri[(r[tri] <= 1.5 * rmax).all(axis=1)]
    nodes = np.unique(tri)
    p = x[tri]
    A3 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) / 6.0
    Ak = np.zeros(len(x))
    np.add.at(Ak, tri.ravel(), np.repeat(A3, 3))
    m = (lam * Ak)[nodes]

    def best(a: float) -> tuple[float, float]:
        phi = _hertz_moments(x, tri, a)[nodes]
        p0 = float(phi @ m / (phi @ phi))
        return float(np.sum((m - p0 * phi) ** 2)), p0

    res = minimize_scalar(lambda a: best(a)[0], bounds=(0.5 * rmax, 1.5 * rmax),
                          method="bounded", options={"xatol": 1e-6 * rmax})
    return float(res.x), best(float(res.x))[1]
