"""Cattaneo-Mindlin: the Hertz hemisphere pressed by P, then loaded tangentially by Q < mu P.

Closed forms (Mindlin 1949; Johnson 1985, sec. 7.1; REFERENCE.md), for an elastic sphere
(E, nu, G = E / (2 (1 + nu))) on a rigid plane, the normal pressure unaffected by the
tangential load (exact when the Dundurs constant beta = (1 - 2 nu) / (2 (1 - nu))
vanishes: 0.0196 at nu = 0.49):

    c = a (1 - Q / (mu P))^(1/3)                       stick radius
    q(r) = mu p0 sqrt(1 - r^2/a^2) - (c/a) mu p0 sqrt(1 - r^2/c^2)  (the second term r < c)
    delta_t = (3 mu P / (16 a)) ((2 - nu) / G) [1 - (1 - Q / (mu P))^(2/3)]

with a and p0 = 3 P / (2 pi a^2) the Hertz radius and peak pressure of P. Here P is the
normal force the contact solve gives at the approach d (not Hertz's force of d: the
hemisphere is stiffer than the half-space, ``validation/hertz.py``), and a is Hertz's
radius of that P.

delta_t is the tangential approach of points far from the contact of a half-space; the
hemisphere is driven at its flat face, R from the contact, which adds the body's own
shear compliance: ``body_tangential_compliance`` measures the displacement of the pole
relative to the held flat face under the Mindlin traction q(r) applied as a surface load
(no contact, the same mesh): the reference of the tangential compliance ("Mindlin +
body"), beside which the raw delta_t is reported.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from tetcontact.elements import TRI_DEGREE4, element_for_faces
from tetcontact.fem.material import Material
from tetcontact.fem.surface import consistent_traction
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.model.motion import VelocityProfile
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.coulomb import FrictionalStepper
from tetcontact.stepping.frictionless import FrictionlessOptions, FrictionlessStepper
from tetcontact.stepping.setup import Driven
from tetcontact.validation.hertz import E_MOD, R_SRC, HertzCase, hertz_hemisphere

__all__ = ["MindlinRow", "MindlinResult", "hertz_radius", "mindlin_traction",
           "nodal_field_error", "traction_error",
           "mindlin_compliance", "body_tangential_compliance", "run_cattaneo_mindlin"]


def hertz_radius(P: float, R: float, E: float, nu: float) -> float:
    """Hertz contact radius [m] of the normal force P [N] (rigid plane): a^3 = 3 P R / (4 E*)."""
    e_star = E / (1.0 - nu * nu)
    return float((3.0 * P * R / (4.0 * e_star)) ** (1.0 / 3.0))


def mindlin_traction(r: np.ndarray, a: float, c: float, mu: float, p0: float) -> np.ndarray:
    """Mindlin's tangential traction magnitude q(r) [Pa] (zero for r >= a)."""
    r = np.asarray(r, dtype=float)
    q = mu * p0 * np.sqrt(np.clip(1.0 - r * r / (a * a), 0.0, None))
    if c > 0.0:
        q = q - (c / a) * mu * p0 * np.sqrt(np.clip(1.0 - r * r / (c * c), 0.0, None))
    return q


def mindlin_compliance(ratio: float, P: float, a: float, mu: float, nu: float,
                       E: float) -> float:
    """Half-space tangential approach delta_t [m] at Q / (mu P) = ``ratio``."""
    G = E / (2.0 * (1.0 + nu))
    return float(3.0 * mu * P / (16.0 * a) * (2.0 - nu) / G
                 * (1.0 - (1.0 - ratio) ** (2.0 / 3.0)))


def _traction_loads(src, a: float, c: float, mu: float, p0: float) -> np.ndarray:
    """Consistent nodal loads (n,) [N] of the traction -q(r) e_x on the pole's face."""
    faces = compute_boundary(src).faces
    X = src.points
    facet = element_for_faces(faces)
    rule = TRI_DEGREE4
    N, dN = facet.shape(rule.points), facet.shape_gradients(rule.points)
    x = X[faces]
    xq = np.einsum("qa,kai->kqi", N, x)
    J = np.einsum("kai,qad->kqid", x, dN)
    jac = np.linalg.norm(np.cross(J[..., 0], J[..., 1]), axis=2)
    r = np.linalg.norm(xq[..., :2], axis=2)
    q = np.where(xq[..., 2] < 0.5 * R_SRC, mindlin_traction(r, a, c, mu, p0), 0.0)
    fq = -q * jac * rule.weights[None, :]
    f = np.zeros(len(X))
    np.add.at(f, faces.ravel(), np.einsum("qa,kq->ka", N, fq).ravel())
    return f


def body_tangential_compliance(src, material: Material, mu: float):
    """A function ``(ratios, P) -> delta (k,)`` [m]: the pole's displacement (towards -x,
    positive) relative to the held flat face under Mindlin's traction of each ratio
    Q / (mu P) for the normal force P [N], applied as a surface load (no contact; the flat
    face held in x, y, z). K is factored once."""
    import scipy.sparse.linalg as spla

    from tetcontact.fem.assembly import assemble_stiffness

    X = src.points
    K = assemble_stiffness(X, src.cells, material)
    flat = src.node_groups["flat"]
    fixed = (3 * flat[:, None] + np.arange(3)).ravel()
    free = np.setdiff1d(np.arange(3 * len(X)), fixed)
    solve = spla.factorized(K[free][:, free].tocsc())
    pole = int(np.argmin(np.linalg.norm(X, axis=1)))

    def delta(ratios, P: float) -> np.ndarray:
        a = hertz_radius(P, R_SRC, material.E, material.nu)
        p0 = 3.0 * P / (2.0 * np.pi * a * a)
        out = []
        for ratio in ratios:
            c = a * (1.0 - ratio) ** (1.0 / 3.0) if ratio < 1.0 else 0.0
            f = np.zeros(3 * len(X))
            f[0::3] = _traction_loads(src, a, c, mu, p0)
            u = np.zeros(3 * len(X))
            u[free] = solve(f[free])
            out.append(-u[3 * pole])
        return np.array(out)

    return delta


@dataclass(frozen=True)
class MindlinRow:
    """One tangential load of the Cattaneo-Mindlin case (FE against the closed forms).

    Attributes:
        ratio: Q / (mu P) of the FE solution.
        P, Q: Normal and tangential contact force [N].
        c_fe, c_ref: Stick radius [m]: the largest radius of a stick node; a (1 - ratio)^(1/3).
        q_error: L2 error of the tangential traction over the contact disk, over p0: the
            output's ``contact_traction`` (nodal force over tributary area; tet10 corners
            the mean of their mid-edge nodes: M_s lumped by row sums), interpolated on the
            facets.
        q_error_consistent: The same for the traction whose consistent nodal loads are
            the contact forces (``traction_error``: M_s t = f, M_s consistent).
        delta_fe: Flat-face displacement relative to the pole [m] (tangential compliance).
        delta_ref: Mindlin + body (``body_tangential_compliance``) [m].
        delta_mindlin: Half-space Mindlin delta_t [m].
        outer: Outer (Tresca) iterations of the step.
    """

    ratio: float
    P: float
    Q: float
    c_fe: float
    c_ref: float
    q_error: float
    q_error_consistent: float
    delta_fe: float
    delta_ref: float
    delta_mindlin: float
    outer: int


@dataclass
class MindlinResult:
    fine: float  # element size in the contact zone [m]
    mu: float
    nu: float
    d: float  # approach [m]
    a: float  # Hertz radius of the FE's P [m]
    p0: float  # [Pa]
    rows: list[MindlinRow] = field(default_factory=list)
    nodes: int = 0
    seconds: float = 0.0


def run_cattaneo_mindlin(fine: float = 0.002, ratios=(0.25, 0.5, 0.75), mu: float = 0.3,
                         nu: float = 0.49, d: float = 1e-3, order: int = 2,
                         coarse: float = 0.015) -> MindlinResult:
    """Press the tet10 hemisphere of the Hertz suite by d (step 1, frictionless: Mindlin's
    assumption), then move its flat face
    along +x (the normal approach held) to the displacements that give Q / (mu P) =
    ``ratios`` by the reference compliance, one step each (monotonic loading: the slip
    increments all point along +x). Each row compares at the FE's own Q / (mu P)."""
    t0 = time.perf_counter()
    src, target = hertz_hemisphere(HertzCase("plane", order, nu, fine=fine, coarse=coarse,
                                        zone=0.014))
    mat = Material(E_MOD, nu)
    flat = src.node_groups["flat"]
    dofs = np.sort((3 * flat[:, None] + np.arange(3)).ravel())
    comp = dofs % 3
    press = VelocityProfile((0.0, 1.0, 1.0), (-d, -d, 0.0))
    st = _stepper(src, target, mat, dofs, comp, press, VelocityProfile((0.0,), (0.0,)), mu)
    # Mindlin's normal load is frictionless (it causes no tangential traction); pressed with
    # friction, the finite hemisphere's bulk Poisson expansion (18 um outward on average
    # within 4 mm of the pole when frictionless, nu = 0.49, tet10 3 mm) slides part of the
    # contact and locks radial tractions in: the press runs with a zero slip bound,
    # friction starts with the push
    st.mu = 0.0
    st.advance()
    st.mu = mu
    P = float(st.lam[st.active] @ st.normal[st.active][:, 2])
    a = hertz_radius(P, R_SRC, E_MOD, nu)
    p0 = 3.0 * P / (2.0 * np.pi * a * a)
    reference = body_tangential_compliance(src, mat, mu)
    targets = reference(ratios, P)
    # the push: x(t) through the targets at t = 2, 3, ... (steps of 1 s)
    times, vals = [0.0, 1.0], [0.0, 0.0]
    prev = 0.0
    for k, x in enumerate(targets):
        times += [1.0 + k, 2.0 + k]
        vals += [x - prev, x - prev]
        prev = x
    push = VelocityProfile(tuple(times), tuple(vals))
    st.driven = _driven(dofs, comp, press, push)
    out = MindlinResult(fine, mu, nu, d, a, p0, nodes=src.n_points)
    pole = int(np.argmin(np.linalg.norm(src.points, axis=1)))
    for _ in ratios:
        res = st.advance()
        P, Q = float(res.force[2]), float(-res.force[0])
        ratio = Q / (mu * P)
        a_k = hertz_radius(P, R_SRC, E_MOD, nu)
        p0_k = 3.0 * P / (2.0 * np.pi * a_k * a_k)
        c_ref = a_k * (1.0 - ratio) ** (1.0 / 3.0) if ratio < 1.0 else 0.0
        x = res.points
        r = np.linalg.norm(x[:, :2], axis=1)
        stick = st.fric.stick & st.active
        c_fe = float(r[stick].max()) if stick.any() else 0.0
        err_c = traction_error(src.points, st.faces, res.contact_force[:, 0], a_k, c_ref,
                               mu, p0_k)
        err = nodal_field_error(src.points, st.faces,
                                res.extra_point_data["contact_traction"][:, 0], a_k, c_ref,
                                mu, p0_k)
        U = res.displacement
        delta_fe = float(U[flat, 0].mean() - U[pole, 0])
        out.rows.append(MindlinRow(
            ratio=ratio, P=P, Q=Q, c_fe=c_fe, c_ref=c_ref, q_error=err,
            q_error_consistent=err_c,
            delta_fe=delta_fe,
            delta_ref=float(reference((ratio,), P)[0]),
            delta_mindlin=mindlin_compliance(ratio, P, a_k, mu, nu, E_MOD),
            outer=st.outer))
    out.seconds = time.perf_counter() - t0
    return out


def nodal_field_error(points: np.ndarray, faces: np.ndarray, t_x: np.ndarray, a: float,
                      c: float, mu: float, p0: float) -> float:
    """L2 error over the disk r < a (the contact side, z < R/2) of the traction field
    interpolated from nodal values ``t_x`` [Pa] ``(n,)`` by the facets' shape functions,
    against Mindlin's (the plate holds the source back: -q e_x), over p0; integrated with
    the facets' 6-point rule."""
    facet = element_for_faces(faces)
    rule = TRI_DEGREE4
    N, dN = facet.shape(rule.points), facet.shape_gradients(rule.points)
    x = points[faces]
    J = np.einsum("kai,qad->kqid", x, dN)
    jw = np.linalg.norm(np.cross(J[..., 0], J[..., 1]), axis=2) * rule.weights[None, :]
    tq = np.einsum("qa,ka->kq", N, np.asarray(t_x)[faces])
    xq = np.einsum("qa,kai->kqi", N, x)
    r = np.linalg.norm(xq[..., :2], axis=2)
    inside = (r < a) & (xq[..., 2] < 0.5 * R_SRC)
    ref = -mindlin_traction(r, a, c, mu, p0)
    err2 = float((jw * (tq - ref) ** 2 * inside).sum())
    return float(np.sqrt(err2 / float((jw * inside).sum())) / p0)


def traction_error(points: np.ndarray, faces: np.ndarray, force_x: np.ndarray, a: float,
                   c: float, mu: float, p0: float) -> float:
    """L2 error of the FE tangential traction against Mindlin's over the disk r < a, over
    p0 (dimensionless), for the traction recovered with the consistent surface mass matrix.

    The traction field t (in the span of the face shape functions) is the one whose
    consistent nodal loads are the nodal contact forces: M t = f with M the surface mass
    matrix of the faces near the pole (r < 1.5 a, the contact side). It takes the corner
    reactions of tet10 at face value, and in the stick zone those alternate in sign from
    node to node: at 5 mm this gives 8.7-12.6 % of p0 where the output's lumped recovery
    (``nodal_field_error`` of ``contact_traction``) gives 3.6-4.9 % (docs/validation_friction.md).
    The error is integrated with the faces' 6-point rule.

    Args:
        points: Reference coordinates [m] ``(n, 3)`` (small strain: the contact is there).
        faces: Boundary faces ``(k, 3|6)``.
        force_x: x component of the nodal contact force [N] ``(n,)``.
        a, c: Contact and stick radius [m]; mu; p0 [Pa].
    """
    facet = element_for_faces(faces)
    x = points[faces]
    cen = x[:, :facet.n_corners].mean(axis=1)
    near = (np.linalg.norm(cen[:, :2], axis=1) < 1.5 * a) & (cen[:, 2] < 0.5 * R_SRC)
    f_near = faces[near]
    on = np.zeros(len(points), dtype=bool)
    on[f_near.ravel()] = True  # M_s of exactly the faces f_near
    t = consistent_traction(points, f_near, np.asarray(force_x, dtype=float)[:, None],
                            on)[:, 0]  # [Pa]
    return nodal_field_error(points, f_near, t, a, c, mu, p0)


def _driven(dofs, comp, press: VelocityProfile, push: VelocityProfile) -> Driven:
    profile = np.where(comp == 2, 0, np.where(comp == 0, 1, -1)).astype(np.int64)
    return Driven(dofs=dofs, velocity=np.zeros(dofs.size), profiles=(press, push),
                  profile=profile)


def _stepper(src, target, mat, dofs, comp, press, push, mu) -> FrictionlessStepper:
    return FrictionalStepper(
        StepperContext.rigid_pair(SourceBody(src), mat, target, _driven(dofs, comp, press, push),
                                  1.0),
        FrictionlessOptions(friction=mu))
