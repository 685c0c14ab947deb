"""Validation cases with closed-form answers: the contact patch test and Hertz contact.

Hertz (REFERENCE.md): 1/E* = (1 - nu^2)/E (rigid partner), 1/R = 1/R1 + 1/R2,
a^2 = R d, F = (4/3) E* sqrt(R) d^1.5, p(r) = p0 sqrt(1 - r^2/a^2), p0 = 3F/(2 pi a^2).

Hertz's d is the approach of points far from the contact of a half-space. The
hemisphere's flat face, driven by d, is only R away, so the body misses the half-space
compliance beyond that depth and is stiffer: at d = 1 mm the force is ~7 % above Hertz.
``body_compliance`` measures that missing compliance without any contact: the Hertz
pressure of approach d applied as a traction on a fine tet10 mesh of the hemisphere
(independent of, and finer than, the contact meshes), pole displacement u_pole against
the half-space value d_H = a^2/R: c = (d_H - u_pole)/F. The corrected reference solves
d = d_H(F) - c F for F ("Hertz + body compliance"; c < 0 would be a body more
compliant than the half-space, as the hemisphere is at nu = 0).

Hertz also decouples normal and tangential surface displacements; on curved surfaces
they couple (the radial slide of compressible material along the slopes, and the shear
component of a contact force along the target normal): ``coupling_factor``, +2.6-3.7 %
at nu = 0.3 and d = 1 mm, zero at nu = 0.5. The acceptance reference
(``reference_force``, ``HertzResult.f_ref``) has both corrections; the tables keep the
raw Hertz and the Hertz + body errors beside it.
Quantities that do not involve the far-field approach (F against the contact radius a,
p0 against a) are compared with Hertz directly (``fit_pressure``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from tetcontact.contact.target import RigidTarget
from tetcontact.elements import TRI_DEGREE4, element_for_faces, element_of_order
from tetcontact.fem.material import Material
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.mesh.generate import Refinement, generate_box, generate_cached
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.frictionless import FrictionlessStepper
from tetcontact.stepping.setup import Driven

__all__ = ["HertzCase", "HertzResult", "run_hertz", "hertz_force", "corrected_force",
           "coupling_closure", "coupling_factor", "reference_force", "patch_test",
           "hertz_hemisphere", "hertz_source", "hertz_support"]

R_SRC = 0.05
E_MOD = 5.0e7


def hertz_force(d, R, E, nu):
    """Hertz force [N] for approach d [m] (rigid partner, effective radius R [m])."""
    Es = E / (1.0 - nu ** 2)
    return 4.0 / 3.0 * Es * np.sqrt(R) * np.asarray(d) ** 1.5


def coupling_closure(d, R, nu, E=E_MOD):
    """Uniform closure K [m] of the gap over the contact from the normal-tangential coupling
    of curved surfaces, at first order (``coupling_factor``):
    K = (1 - 2 nu)(1 + nu) p0 a^2 / (3 E R), with a, p0 those of Hertz at approach d."""
    d = np.asarray(d, dtype=np.float64)
    a = np.sqrt(R * d)
    p0 = 2.0 * E / (1.0 - nu ** 2) * a / (np.pi * R)
    return (1.0 - 2.0 * nu) * (1.0 + nu) * p0 * a ** 2 / (3.0 * E * R)


def coupling_factor(d, R, nu):
    """F / F_Hertz from the normal-tangential coupling of curved surfaces [-].

    Hertz's half-space theory decouples normal and tangential surface displacements. On
    curved surfaces (curvature 1/R = 1/R_s + 1/R_t) they couple at first order in a/R
    for compressible material (nu < 0.5), in two ways that the FE model contains:

    1. the Hertz pressure moves surface points inwards by u_r(r) = -(1-2nu)(1+nu)/(3E)
       (a^2/r) p0 [1 - (1 - r^2/a^2)^1.5] (Johnson, Contact Mechanics, eq. 3.41b; beyond
       a the bracket is 1); sliding along surfaces of slope r/R_s and r/R_t closes the gap
       by -u_r r / R = K [1 - (1 - r^2/a^2)^1.5];
    2. the contact force acts along the target normal, tilted by r/R from the source's own
       surface normal: on the source surface that is an outward radial shear
       q(r) = p(r) r / R, and a radial shear moves the surface inside its outer edge
       towards the target by (1-2nu)(1+nu)/E int_r^a q ds (Cerruti, Johnson eq. 2.19c
       integrated over the circle) = K (1 - r^2/a^2)^1.5.

    With K = (1-2nu)(1+nu) p0 a^2 / (3 E R) the two sum to a uniform closure K over
    the whole contact: the approach grows from d to d + K with the Hertz profile
    unchanged, so

        F / F_Hertz = (1 + k)^1.5,    k = K / d = 2 (1 - 2 nu) a / (3 pi (1 - nu) R).

    Zero at nu = 0.5: +2.6 % for the hemisphere on the plane at d = 1 mm and nu = 0.3,
    +3.7 % on the rigid sphere (R = 25 mm), +0.2 % at nu = 0.49.
    ``tests/validation/test_hertz.py`` integrates both closures numerically."""
    d = np.asarray(d, dtype=np.float64)
    k = 2.0 * (1.0 - 2.0 * nu) * np.sqrt(R * d) / (3.0 * np.pi * (1.0 - nu) * R)
    return (1.0 + k) ** 1.5


def reference_force(d: float, R: float, E: float, nu: float, c: float,
                    coupling: bool = True) -> float:
    """The force reference at a driven approach d [m]: F [N] solving

        d = d_l - c F,    F = kappa(d_l) F_Hertz(d_l),

    d_l the local (half-space) approach, c [m/N] the body compliance the half-space has
    and the hemisphere lacks (``body_compliance``; c < 0: a body more compliant than the
    half-space), kappa the ``coupling_factor`` (1 with ``coupling=False``: "Hertz + body
    compliance"). Bisection on d_l; ``nan`` if there is no root (c > 0 and d beyond the
    maximum of d_l - c F(d_l))."""
    if not (np.isfinite(c) and np.isfinite(d)) or d < 0:
        return float("nan")

    def force(dl: float) -> float:
        F = float(hertz_force(dl, R, E, nu))
        return F * float(coupling_factor(dl, R, nu)) if coupling else F

    def h(dl: float) -> float:
        return dl - c * force(dl) - d

    if c <= 0.0:
        lo, hi = 0.0, d  # h(0) = -d, h(d) = -c F(d) >= 0; h increases
    else:
        lo, hi = d, 2.0 * d  # h(d) = -c F(d) < 0
        while h(hi) <= 0.0:
            if h(hi) < h(0.5 * (lo + hi)) or hi > 1e3 * max(d, 1e-300):
                return float("nan")  # past the maximum of h without a root
            lo, hi = hi, 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if h(mid) < 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-14 * hi:
            break
    return force(0.5 * (lo + hi))


def corrected_force(d: float, R: float, E: float, nu: float, c: float) -> float:
    """F solving d = (3 F / (4 E* sqrt R))^(2/3) - c F: Hertz + body compliance c [m/N]
    (``reference_force`` without the coupling factor)."""
    return reference_force(d, R, E, nu, c, coupling=False)


def fit_pressure(r: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """(a, p0) of the Hertz profile p = p0 sqrt(1 - r^2/a^2) fitted to nodal pressures.

    p^2 = p0^2 - (p0/a)^2 r^2 is linear in r^2: least squares over the active nodes with
    r below 0.8 of the outermost one (the edge nodes carry a partial tributary area)."""
    r, p = np.asarray(r), np.asarray(p)
    if r.size < 3:
        return float("nan"), float("nan")
    use = (r <= 0.8 * r.max()) & (p > 0)
    if use.sum() < 3:
        return float("nan"), float("nan")
    A = np.column_stack([np.ones(use.sum()), r[use] ** 2])
    (c0, c1), *_ = np.linalg.lstsq(A, p[use] ** 2, rcond=None)
    if c0 <= 0 or c1 >= 0:
        return float("nan"), float("nan")
    p0 = np.sqrt(c0)
    return float(np.sqrt(-c0 / c1)), float(p0)


@dataclass(frozen=True)
class HertzCase:
    target: str  # "plane" or "sphere"
    order: int  # 1 tet4, 2 tet10
    nu: float
    fine: float = 0.003  # element size near the contact [m]
    coarse: float = 0.015  # element size away from it [m]
    zone: float = 0.014  # radius of the refined zone around the pole [m]
    target_fine: float = 0.0006  # facet size of the rigid sphere near its contact point [m]

    @property
    def R(self) -> float:
        return R_SRC if self.target == "plane" else R_SRC / 2.0

    @property
    def label(self) -> str:
        element = element_of_order(self.order).name
        return f"{self.target}, {element}, nu={self.nu:g}, h={self.fine * 1e3:g} mm"


@dataclass
class HertzResult:
    case: HertzCase
    d: np.ndarray
    force: np.ndarray
    radius: np.ndarray  # contact radius: sqrt(area / pi) [m]
    rmax: np.ndarray  # largest radius of an active node [m]
    pressure_r: list = field(default_factory=list)  # per d: (r, p) of active surface nodes
    compliance: np.ndarray | None = None  # body compliance c per d [m/N] (reference mesh)
    penetration: float = 0.0
    max_pull: float = 0.0  # most negative active-node pressure [Pa]
    h: float = 0.0
    nodes: int = 0
    seconds: float = 0.0
    iterations: int = 0
    frozen: int = 0  # nodes frozen active by the ping-pong guard, summed over the d
    relaxed: int = 0  # solves accepted by the relaxed faceted-target criterion
    a_fit: np.ndarray | None = None  # contact radius of the fitted Hertz profile [m]
    p0_fit: np.ndarray | None = None  # peak of the fitted Hertz profile [Pa]

    def f_ref(self, k: int) -> float:
        """The reference force at d[k] [N]: Hertz + body compliance + coupling."""
        c = self.case
        return reference_force(float(self.d[k]), c.R, E_MOD, c.nu, float(self.compliance[k]))

    def f_body(self, k: int) -> float:
        """Hertz + body compliance (no coupling factor) at d[k] [N]."""
        c = self.case
        return corrected_force(float(self.d[k]), c.R, E_MOD, c.nu, float(self.compliance[k]))


def hertz_source(order: int, fine: float, coarse: float, zone: float):
    return generate_cached("hemisphere", center=(0.0, 0.0, R_SRC), radius=R_SRC,
                           axis=(0.0, 0.0, -1.0), size=coarse, order=order,
                           refine=Refinement((0.0, 0.0, 0.0), zone, fine))


def hertz_hemisphere(case: HertzCase):
    """Source hemisphere (pole at the origin, flat face at z = R) and the rigid target.

    The rigid sphere is a faceted surface: a chord of length s on radius R lies
    s^2 / (8 R) inside the sphere (22 um for 3 mm facets, 2 % of d = 1 mm), which would
    bias the gap; it is refined to ``target_fine`` (0.9 um for 0.6 mm) within 10 mm of
    its contact point. The plane target is exact with any facets."""
    R = R_SRC
    src = hertz_source(case.order, case.fine, case.coarse, case.zone)
    if case.target == "plane":
        tmesh = generate_cached("box", lower=(-0.03, -0.03, -0.02), upper=(0.03, 0.03, 0.0),
                                size=0.01)
    else:
        tmesh = generate_cached("sphere", center=(0.0, 0.0, -R), radius=R, size=0.012,
                                refine=Refinement((0.0, 0.0, 0.0), 0.01, case.target_fine))
    return src, RigidTarget(tmesh)


def hertz_support(src) -> tuple[np.ndarray, np.ndarray]:
    """Flat face driven in z only, plus 3 pins (node A near the centre in x, y; node B at
    r ~ R/2 on the x axis in y) that remove exactly the x, y translations and the
    rotation about z left free by the frictionless contact: statically determinate, so
    they carry no force."""
    X = src.points
    flat = src.node_groups["flat"]
    a = flat[np.argmin(np.linalg.norm(X[flat, :2], axis=1))]
    b = flat[np.argmin(np.linalg.norm(X[flat, :2] - [R_SRC / 2, 0.0], axis=1))]
    return flat, np.array([3 * a, 3 * a + 1, 3 * b + 1])


# Reference mesh of the body-compliance solve: tet10, 1.5 mm within 14 mm of the pole,
# finer than every contact mesh of the suite (convergence in docs/validation.md).
COMPLIANCE_MESH = (2, 0.0015, 0.01, 0.014)  # order, fine, coarse, zone


def _hertz_traction(src, d: float, R: float, E: float, nu: float) -> np.ndarray:
    """Consistent nodal loads (n, 3) [N] of the Hertz pressure of approach d on the pole."""
    a = np.sqrt(R * d)
    F = float(hertz_force(d, R, E, nu))
    p0 = 3 * F / (2 * np.pi * a ** 2)
    faces = compute_boundary(src).faces
    X = src.points
    facet = element_for_faces(faces)
    rule = TRI_DEGREE4  # for tri3 and tri6 faces alike
    N, dN = facet.shape(rule.points), facet.shape_gradients(rule.points)
    x = X[faces]
    xq = np.einsum("qa,kai->kqi", N, x)
    J = np.einsum("kai,qad->kqid", x, dN)
    nA = np.cross(J[..., 0], J[..., 1])  # outward normal * jacobian
    r = np.linalg.norm(xq[..., :2], axis=2)
    pq = np.where((r < a) & (xq[..., 2] < 0.5 * R_SRC),
                  p0 * np.sqrt(np.clip(1 - r ** 2 / a ** 2, 0, None)), 0.0)
    fq = -pq[..., None] * nA * rule.weights[None, :, None]  # traction -p n
    f = np.zeros((len(X), 3))
    np.add.at(f, faces.ravel(), np.einsum("qa,kqi->kai", N, fq).reshape(-1, 3))
    return f


def body_compliance(src, material: Material, ds, R: float) -> np.ndarray:
    """c [m/N] per d = (d_H - u_pole) / F for the Hertz traction of approach d.

    No contact: the Hertz pressure of approach d is applied as a traction, the flat face
    held in z as in the contact runs; u_pole is the pole's displacement towards the
    target and d_H = a^2 / R the half-space approach of that same force. One AMG
    hierarchy serves all d."""
    import scipy.sparse.linalg as spla

    from tetcontact.fem.assembly import assemble_stiffness
    from tetcontact.solve.base import make_solver, rigid_body_modes

    X = src.points
    K = assemble_stiffness(X, src.cells, material)
    flat, pins = hertz_support(src)
    fixed = np.unique(np.r_[3 * flat + 2, pins])
    free = np.setdiff1d(np.arange(3 * len(X)), fixed)
    Kf = K[free][:, free].tocsc()
    pole = int(np.argmin(np.linalg.norm(X, axis=1)))
    if free.size > 3000:
        sol = make_solver("amg", near_null_space=rigid_body_modes(X)[free])
        sol.factor(Kf)
        solve = sol.solve
    else:
        solve = spla.factorized(Kf)
    out = []
    for d in np.atleast_1d(ds):
        f = _hertz_traction(src, float(d), R, material.E, material.nu)
        u = np.zeros(3 * len(X))
        u[free] = solve(f.ravel()[free])
        u_pole = u[3 * pole + 2]  # the load pushes the pole up (+z), into the body
        fz = f[:, 2].sum()  # the applied (faceted) load; d_H of that same pressure shape
        d_H = float(d) * fz / float(hertz_force(d, R, material.E, material.nu))
        out.append((d_H - u_pole) / fz)
    return np.array(out)


_COMPLIANCE_CACHE: dict = {}


def reference_compliance(nu: float, R: float, ds, mesh=COMPLIANCE_MESH) -> np.ndarray:
    """``body_compliance`` on the reference tet10 mesh (cached per nu, R, d, mesh)."""
    ds = tuple(float(d) for d in np.atleast_1d(ds))
    key = (float(nu), float(R), ds, tuple(mesh))
    if key not in _COMPLIANCE_CACHE:
        src = hertz_source(*mesh)
        _COMPLIANCE_CACHE[key] = body_compliance(src, Material(E_MOD, nu), ds, R)
    return _COMPLIANCE_CACHE[key]


def boussinesq_compliance(nu: float, depth: float = R_SRC, E: float = E_MOD) -> float:
    """Half-space compliance below depth z of a point load on the axis [m/N]:
    u_z(z) / F = (1 + nu)(3 - 2 nu) / (2 pi E z) (Boussinesq). An order-of-magnitude
    check on c: the hemisphere is not a half-space cut at z = R."""
    return (1 + nu) * (3 - 2 * nu) / (2 * np.pi * E * depth)


def run_hertz(case: HertzCase, ds=(0.25e-3, 0.5e-3, 1e-3, 2e-3), compliance: bool = True,
              compliance_mesh=COMPLIANCE_MESH) -> HertzResult:
    """Press the hemisphere by each d (total formulation: one contact solve per d)."""
    t0 = time.perf_counter()
    src, target = hertz_hemisphere(case)
    mat = Material(E_MOD, case.nu)
    flat, pins = hertz_support(src)
    dofs = np.r_[3 * flat + 2, pins]
    o = np.argsort(dofs)
    vel = np.r_[np.full(flat.size, -1.0), np.zeros(3)][o]  # u = -t on the flat face
    body = SourceBody(src)
    st = FrictionlessStepper(StepperContext.rigid_pair(body, mat, target, Driven(dofs[o], vel),
                                                       1.0))
    n = len(ds)
    out = HertzResult(case, np.array(ds), np.zeros(n), np.zeros(n), np.zeros(n),
                      a_fit=np.zeros(n), p0_fit=np.zeros(n))
    pull = 0.0
    for k, d in enumerate(ds):
        st.dt = d  # t = (step + 1) dt: one step to u = -d from the last state
        st.step = 0
        res = st.advance()
        out.force[k] = res.force[2]
        out.radius[k] = np.sqrt(res.contact_area / np.pi)
        act = res.contact
        rr = np.linalg.norm(res.points[act][:, :2], axis=1)
        out.rmax[k] = rr.max() if rr.size else 0.0
        p = res.extra_point_data["contact_pressure"]
        out.pressure_r.append((rr, p[act]))
        out.a_fit[k], out.p0_fit[k] = fit_pressure(rr, p[act])
        pull = min(pull, float(p[act].min()) if act.any() else 0.0)
        out.penetration = max(out.penetration, res.max_penetration)
        out.iterations += res.iterations
        out.relaxed += int(st.relaxed)
    out.max_pull = pull
    out.frozen = st.frozen_total
    out.h = body.h
    out.nodes = src.n_points
    out.compliance = (reference_compliance(case.nu, case.R, ds, compliance_mesh)
                      if compliance else np.zeros(n))
    out.seconds = time.perf_counter() - t0
    return out


def patch_test(order: int, size: float = 0.007) -> dict[str, float]:
    """Block L x L x H on a rigid box pressed by delta: max relative stress errors."""
    from tetcontact.fem.stress import element_strains, element_stresses

    L, H, delta, E, nu = 0.03, 0.02, 1e-4, E_MOD, 0.3
    src = generate_box((0.0, 0.0, 0.0), (L, L, H), size=size, order=order)
    tgt = RigidTarget(generate_box((-0.01, -0.01, -0.01), (L + 0.01, L + 0.01, 0.0), size=0.01))
    X = src.points
    top = src.node_groups["zmax"]
    a = int(np.argmin(np.linalg.norm(X - [0.0, 0.0, H], axis=1)))
    b = int(np.argmin(np.linalg.norm(X - [L, 0.0, H], axis=1)))
    dofs = np.r_[3 * top + 2, 3 * a, 3 * a + 1, 3 * b + 1]
    vel = np.r_[np.full(top.size, -delta), 0.0, 0.0, 0.0]
    o = np.argsort(dofs)
    mat = Material(E, nu)
    st = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), mat, tgt,
                                                       Driven(dofs[o], vel[o]), 1.0))
    res = st.advance()
    s = element_stresses(element_strains(X, src.cells, st.u), mat)
    ref = E * delta / H
    bottom = src.node_groups["zmin"]
    p = res.extra_point_data["contact_pressure"][bottom]
    return {"nodes": src.n_points, "elements": src.n_cells,
            "szz": float(np.abs(s[:, 2] + ref).max() / ref),
            "sxx_syy": float(np.abs(s[:, :2]).max() / ref),
            "shear": float(np.abs(s[:, 3:]).max() / ref),
            "force": float(abs(res.force[2] / (ref * L * L) - 1)),
            "pressure": float(np.abs(p / ref - 1).max()),
            "penetration": res.max_penetration}
