"""Validation cases with closed-form answers: the contact patch test and Hertz contact.

Hertz (REFERENCE.md): 1/E* = (1 - nu^2)/E (rigid partner), 1/R = 1/R1 + 1/R2,
a^2 = R d, F = (4/3) E* sqrt(R) d^1.5, p(r) = p0 sqrt(1 - r^2/a^2), p0 = 3F/(2 pi a^2).

Hertz's d is the approach of points far from the contact. The hemisphere's flat face,
driven by d, is only R away, and it is held in z, so the body is stiffer than the
half-space: at d = 1 mm the measured force is ~8 % above Hertz on every mesh (the
convergence study shows it is not discretization error). ``body_compliance`` measures
that global compliance on the same mesh by one linear solve: the Hertz pressure of force
F applied as a traction (no contact), pole displacement u_pole(F) against the half-space
value d_H(F) = a^2/R; c = (d_H - u_pole)/F. The corrected reference solves
d = d_H(F) - c F for F ("Hertz + body compliance").
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from tetcontact.contact.target import RigidTarget
from tetcontact.fem.material import Material
from tetcontact.mesh.generate import Refinement, generate_box, generate_hemisphere, generate_sphere
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.solve.dirichlet import DirichletSolver
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.frictionless import FrictionlessStepper, _T6_P, _T6_W, _tri6_shape
from tetcontact.stepping.setup import Driven

__all__ = ["HertzCase", "HertzResult", "run_hertz", "hertz_force", "corrected_force",
           "patch_test"]

R_SRC = 0.05
E_MOD = 5.0e7


def hertz_force(d, R, E, nu):
    """Hertz force [N] for approach d [m] (rigid partner, effective radius R [m])."""
    Es = E / (1.0 - nu ** 2)
    return 4.0 / 3.0 * Es * np.sqrt(R) * np.asarray(d) ** 1.5


def corrected_force(d: float, R: float, E: float, nu: float, c: float) -> float:
    """F solving d = (3 F / (4 E* sqrt R))^(2/3) - c F (Hertz + body compliance c [m/N])."""
    F = float(hertz_force(d, R, E, nu))
    for _ in range(200):
        dh = d + c * F
        F_new = float(hertz_force(dh, R, E, nu))
        if abs(F_new - F) <= 1e-12 * F:
            break
        F = F_new
    return F


@dataclass(frozen=True)
class HertzCase:
    target: str  # "plane" or "sphere"
    order: int  # 1 tet4, 2 tet10
    nu: float
    fine: float = 0.0015  # element size near the contact [m]
    coarse: float = 0.01  # element size away from it [m]

    @property
    def R(self) -> float:
        return R_SRC if self.target == "plane" else R_SRC / 2.0

    @property
    def label(self) -> str:
        return f"{self.target}, tet{4 if self.order == 1 else 10}, nu={self.nu:g}, h={self.fine * 1e3:g} mm"


@dataclass
class HertzResult:
    case: HertzCase
    d: np.ndarray
    force: np.ndarray
    radius: np.ndarray  # contact radius: sqrt(area / pi) [m]
    rmax: np.ndarray  # largest radius of an active node [m]
    pressure_r: list = field(default_factory=list)  # per d: (r, p) of active surface nodes
    compliance: float = 0.0
    penetration: float = 0.0
    max_pull: float = 0.0  # most negative active-node pressure [Pa]
    h: float = 0.0
    nodes: int = 0
    seconds: float = 0.0
    iterations: int = 0
    frozen: int = 0


def _hemisphere(case: HertzCase):
    R = R_SRC
    ref = Refinement((0.0, 0.0, 0.0), 0.012, case.fine)
    src = generate_hemisphere((0.0, 0.0, R), R, (0.0, 0.0, -1.0), size=case.coarse,
                              order=case.order, refine=ref)
    if case.target == "plane":
        tmesh = generate_box((-0.03, -0.03, -0.02), (0.03, 0.03, 0.0), size=0.01, refine=ref)
    else:
        tref = Refinement((0.0, 0.0, 0.0), 0.012, case.fine / 2.0)
        tmesh = generate_sphere((0.0, 0.0, -R), R, size=0.01, refine=tref)
    return src, RigidTarget(tmesh)


def _support(src) -> tuple[np.ndarray, np.ndarray]:
    """Flat face driven in z only, plus 3 pins (node A near the centre in x, y; node B at
    r ~ R/2 on the x axis in y) that remove exactly the x, y translations and the
    rotation about z left free by the frictionless contact: statically determinate, so
    they carry no force."""
    X = src.points
    flat = src.node_groups["flat"]
    a = flat[np.argmin(np.linalg.norm(X[flat, :2], axis=1))]
    b = flat[np.argmin(np.linalg.norm(X[flat, :2] - [R_SRC / 2, 0.0], axis=1))]
    return flat, np.array([3 * a, 3 * a + 1, 3 * b + 1])


def body_compliance(src, material: Material, d: float, R: float) -> float:
    """c [m/N] = (d_H - u_pole) / F for the Hertz traction of approach d (see module doc)."""
    from tetcontact.fem.assembly import assemble_stiffness

    E_s = material.E / (1 - material.nu ** 2)
    a = np.sqrt(R * d)
    F = float(hertz_force(d, R, material.E, material.nu))
    p0 = 3 * F / (2 * np.pi * a ** 2)
    faces = compute_boundary(src).faces
    X = src.points
    order = 1 if faces.shape[1] == 3 else 2
    if order == 2:
        N, dN = _tri6_shape(_T6_P)
    else:
        s, t = _T6_P[:, 0], _T6_P[:, 1]
        N = np.column_stack([1 - s - t, s, t])
        dN = np.tile(np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]]), (len(s), 1, 1))
    x = X[faces]
    xq = np.einsum("qa,kai->kqi", N, x)
    J = np.einsum("kai,qad->kqid", x, dN)
    nA = np.cross(J[..., 0], J[..., 1])  # outward normal * jacobian
    r = np.linalg.norm(xq[..., :2], axis=2)
    pq = np.where((r < a) & (xq[..., 2] < 0.5 * R_SRC), p0 * np.sqrt(np.clip(1 - r ** 2 / a ** 2, 0, None)), 0.0)
    fq = -pq[..., None] * nA * _T6_W[None, :, None]  # traction -p n
    f = np.zeros((len(X), 3))
    np.add.at(f, faces.ravel(), np.einsum("qa,kqi->kai", N, fq).reshape(-1, 3))
    K = assemble_stiffness(X, src.cells, material)
    flat, pins = _support(src)
    fixed = np.unique(np.r_[3 * flat + 2, pins])
    # K u = f with prescribed zeros: shift the load into the solve through x = K^-1 f
    import scipy.sparse.linalg as spla
    free = np.setdiff1d(np.arange(3 * len(X)), fixed)
    Kf = K[free][:, free].tocsc()
    u = np.zeros(3 * len(X))
    from tetcontact.solve.base import make_solver, rigid_body_modes
    try:
        sol = make_solver("amg", near_null_space=rigid_body_modes(X)[free])
        sol.factor(Kf)
        u[free] = sol.solve(f.ravel()[free])
    except Exception:  # small systems: direct
        u[free] = spla.spsolve(Kf, f.ravel()[free])
    pole = int(np.argmin(np.linalg.norm(X, axis=1)))
    u_pole = -u[3 * pole + 2]
    fz = -f[:, 2].sum()
    d_H = a ** 2 / R * fz / F  # same force as the traction actually applied (faceting)
    return (d_H - u_pole) / fz


def run_hertz(case: HertzCase, ds=(0.25e-3, 0.5e-3, 1e-3, 2e-3), compliance: bool = True
              ) -> HertzResult:
    """Press the hemisphere by each d (total formulation: one contact solve per d)."""
    t0 = time.perf_counter()
    src, target = _hemisphere(case)
    mat = Material(E_MOD, case.nu)
    flat, pins = _support(src)
    dofs = np.r_[3 * flat + 2, pins]
    o = np.argsort(dofs)
    vel = np.r_[np.full(flat.size, -1.0), np.zeros(3)][o]  # u = -t on the flat face
    body = SourceBody(src)
    st = FrictionlessStepper(body, mat, target, Driven(dofs[o], vel), 1.0)
    out = HertzResult(case, np.array(ds), np.zeros(len(ds)), np.zeros(len(ds)), np.zeros(len(ds)))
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
        pull = min(pull, float(p[act].min()) if act.any() else 0.0)
        out.penetration = max(out.penetration, res.max_penetration)
        out.iterations += res.iterations
    out.max_pull = pull
    out.frozen = st.frozen_total
    out.h = body.h
    out.nodes = src.n_points
    if compliance:
        out.compliance = body_compliance(src, mat, 1e-3, case.R)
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
    st = FrictionlessStepper(SourceBody(src), mat, tgt, Driven(dofs[o], vel[o]), 1.0)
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
