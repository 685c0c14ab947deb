"""Finite-strain validation cases (Neo-Hookean, Newton): homogeneous compression between
frictionless rigid plates against the closed forms, a rigid rotation, the small-load
limit against the small-strain formulation. Each case returns a record; the table is
``finite_strain_lines`` and the acceptance ``finite_strain_check``.

Closed forms (compressible Neo-Hookean, W = mu/2 (I1 - 3) - mu ln J + lambda/2 (ln J)^2,
uniaxial stretch la between frictionless plates):

- free lateral faces: the lateral stretch lt solves mu (lt^2 - 1) + lambda ln(la lt^2) = 0
  (zero lateral stress) and the nominal stress is P = mu (la^2 - lt^2) / la;
- laterally confined: P = [mu (la^2 - 1) + lambda ln la] / la.

Mesh convergence of the Neo-Hookean two balls (full mode, ``mesh_convergence``): the
final force F_x(t = 25 s) on three meshes of sizes h, h / r, h / r^2 (both balls); the
successive differences d1 = F2 - F1, d2 = F3 - F2 and, when they shrink, the observed
order p = ln(|d1| / |d2|) / ln(r) (Roache 1994). It assumes the three meshes are in the
asymptotic range (one error term C h^p dominating); the differences are reported as
measured, and "not in the asymptotic range" when they do not shrink.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from tetcontact.contact.target import RigidTarget
from tetcontact.materials import LinearElastic, NeoHookean
from tetcontact.mesh.generate import Refinement, generate_box, generate_hemisphere
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.finite_strain import FiniteStrainOptions, FiniteStrainStepper
from tetcontact.stepping.frictionless import FrictionlessStepper
from tetcontact.stepping.setup import Driven

__all__ = ["CompressionRow", "FiniteStrainStudy", "MeshConvergence", "compression_case",
           "finite_strain_check", "finite_strain_lines", "finite_strain_study",
           "lateral_stretch", "mesh_convergence", "mesh_convergence_lines", "CONVERGENCE_MESH"]

E, NU = 5.0e7, 0.3
L_BOX, H_BOX = 0.03, 0.02  # block [m]
TOL = 1e-8  # acceptance of the closed-form cases (relative)
CONVERGENCE_MESH = (0.012, 2.0 ** 0.5, 25)  # (coarsest Gmsh size [m], ratio r, steps)


def _driven(dofs, vel) -> Driven:
    dofs, vel = np.asarray(dofs, np.int64), np.asarray(vel, float)
    o = np.argsort(dofs)
    return Driven(dofs=dofs[o], velocity=vel[o])


def lateral_stretch(material: NeoHookean, la: float) -> float:
    """lt of free uniaxial compression: mu (lt^2 - 1) + lambda ln(la lt^2) = 0."""
    lam, mu = material.lame()
    return brentq(lambda lt: mu * (lt * lt - 1.0) + lam * np.log(la * lt * lt), 0.5, 3.0)


def compression_case(order: int, confined: bool, steps: int, la_end: float = 0.5,
                     size: float = 0.007):
    """``(source mesh, target, driven)``: a 30 x 30 x 20 mm block (irregular Gmsh mesh) on
    a rigid plate, its top face driven down (normal only: a frictionless top plate) to the
    stretch ``la_end`` in ``steps`` steps of 1 s.

    Free lateral faces: pins at (0, 0, H) in x, y and (L, 0, H) in y remove the three
    rigid motions the frictionless plates leave; they carry no force under the
    homogeneous solution. Confined: the side faces' normal components are held, and the
    bottom nodes on them (not contact candidates) in z too.
    """
    L, H = L_BOX, H_BOX
    src = generate_box((0.0, 0.0, 0.0), (L, L, H), size=size, order=order)
    tgt = RigidTarget(generate_box((-0.02, -0.02, -0.01), (L + 0.02, L + 0.02, 0.0),
                                   size=0.01))
    X, g = src.points, src.node_groups
    top = g["zmax"]
    v = -(1.0 - la_end) * H / steps
    dofs, vel = [3 * top + 2], [np.full(top.size, v)]
    if confined:
        side = {0: np.unique(np.r_[g["xmin"], g["xmax"]]),
                1: np.unique(np.r_[g["ymin"], g["ymax"]])}
        for c, nodes in side.items():
            dofs.append(3 * nodes + c)
            vel.append(np.zeros(nodes.size))
        rim = np.setdiff1d(np.intersect1d(np.r_[side[0], side[1]], g["zmin"]), top)
        dofs.append(3 * rim + 2)
        vel.append(np.zeros(rim.size))
    else:
        a = int(np.flatnonzero(np.linalg.norm(X - [0.0, 0.0, H], axis=1) < 1e-12)[0])
        b = int(np.flatnonzero(np.linalg.norm(X - [L, 0.0, H], axis=1) < 1e-12)[0])
        dofs.append(np.r_[3 * a, 3 * a + 1, 3 * b + 1])
        vel.append(np.zeros(3))
    d, v = np.concatenate(dofs), np.concatenate(vel)
    keep = np.unique(d, return_index=True)[1]
    return src, tgt, _driven(d[keep], v[keep])


@dataclass(frozen=True)
class CompressionRow:
    """One compression run at its last stretch.

    Attributes:
        element: ``tet4`` or ``tet10``.
        confined: Lateral faces held (else free).
        la: Final stretch [-].
        nodes, steps, newton: Mesh nodes, steps, Newton iterations in all.
        P_fe, P_ref: Nominal stress from the top-plate force and the closed form [Pa].
        disp_err: Largest nodal position error against the homogeneous field, relative to
            the block size [-].
    """

    element: str
    confined: bool
    la: float
    nodes: int
    steps: int
    newton: int
    P_fe: float
    P_ref: float
    disp_err: float

    @property
    def rel_err(self) -> float:
        return abs(self.P_fe / self.P_ref - 1.0)


def run_compression(order: int, confined: bool, steps: int) -> CompressionRow:
    """Compress to la = 0.5 and compare with the closed form (module docstring)."""
    src, tgt, driven = compression_case(order, confined, steps)
    mat = NeoHookean(E, NU)
    lam, mu = mat.lame()
    st = FiniteStrainStepper(StepperContext.rigid_pair(SourceBody(src), mat, tgt, driven, 1.0,
                                                       solver="superlu"), FiniteStrainOptions())
    for _ in range(steps):
        res = st.advance()
    la = 0.5
    top = src.node_groups["zmax"]
    force = st.tl.internal_force(res.displacement.ravel())[3 * top + 2].sum()  # [N]
    X, x = src.points, src.points + res.displacement
    if confined:
        P = (mu * (la ** 2 - 1.0) + lam * np.log(la)) / la
        lt = 1.0
    else:
        lt = lateral_stretch(mat, la)
        P = mu * (la ** 2 - lt ** 2) / la
    exact = X * np.array([lt, lt, la])
    return CompressionRow("tet4" if order == 1 else "tet10", confined, la, src.n_points,
                          steps, st.contact_iterations_total, float(force / L_BOX ** 2),
                          float(P), float(np.abs(x - exact).max() / H_BOX))


@dataclass(frozen=True)
class FiniteStrainStudy:
    """The finite-strain cases of the suite.

    Attributes:
        compression: The four compression rows (tet4/tet10, free/confined).
        rotation_nh, rotation_linear: Largest von Mises [Pa] after a 90-degree rigid
            rotation in 10 steps, Neo-Hookean and small strain.
        small_load: ``(d [m], F_neo_hookean [N], F_small_strain [N], max strain [-])`` of
            a hemisphere pressed onto a rigid plane.
    """

    compression: tuple[CompressionRow, ...]
    rotation_nh: float
    rotation_linear: float
    small_load: tuple[float, float, float, float]
    two_balls: TwoBallsNeoHookean | None = None
    convergence: MeshConvergence | None = None


@dataclass(frozen=True)
class TwoBallsNeoHookean:
    """The two-balls example (Gmsh ``size`` [m], ``steps`` steps) with the ball
    Neo-Hookean: F_x per step [N], Newton iterations per step, the largest log strain
    [-], the run's wall time [s] and the element counts ``(ball 2, ball 1)``."""

    size: float
    steps: int
    force_x: tuple[float, ...]
    newton: tuple[int, ...]
    cutbacks: int
    max_strain: float
    seconds: float
    elements: tuple[int, int]


@dataclass(frozen=True)
class MeshConvergence:
    """The Neo-Hookean two balls on three meshes, coarsest first (module docstring).

    Attributes:
        ratio: Size ratio r of successive meshes [-] (h_k = h_1 / r^(k-1)).
        runs: One record per mesh, sizes decreasing.
    """

    ratio: float
    runs: tuple[TwoBallsNeoHookean, ...]

    @property
    def forces(self) -> np.ndarray:
        """F_x at the last step per mesh [N], shape (3,)."""
        return np.array([r.force_x[-1] for r in self.runs])

    @property
    def differences(self) -> np.ndarray:
        """F_{k+1} - F_k [N], shape (2,)."""
        return np.diff(self.forces)

    @property
    def shrinking(self) -> bool:
        """The second difference is smaller than the first in magnitude."""
        d = np.abs(self.differences)
        return bool(d[1] < d[0])

    @property
    def monotone(self) -> bool:
        """Both differences have the same sign (the force converges from one side)."""
        d = self.differences
        return bool(d[0] * d[1] > 0.0)

    @property
    def order(self) -> float | None:
        """Observed order p = ln(|d1| / |d2|) / ln(r); None unless the differences
        shrink and are both non-zero."""
        d = np.abs(self.differences)
        if not self.shrinking or d[1] == 0.0:
            return None
        return float(np.log(d[0] / d[1]) / np.log(self.ratio))

    @property
    def verdict(self) -> str:
        """One phrase: where the three meshes stand."""
        if not self.shrinking:
            return "not in the asymptotic range (the differences do not shrink)"
        if not self.monotone:
            return ("the differences shrink but change sign (not monotone): the order is "
                    "indicative only")
        return "the differences shrink monotonically"


def two_balls_neo_hookean(size: float, steps: int) -> TwoBallsNeoHookean:
    """Run ``examples/two_balls.toml`` (packaged) with ``material.model = "neo-hookean"``
    and formulation "frictionless", as the small-strain comparison runs it."""
    import tempfile
    import time
    from pathlib import Path

    from tetcontact.stepping.run import run_scenario
    from tetcontact.validation.example import (
        EXAMPLE_NAME,
        edit_document,
        example_document,
        two_balls_scenario,
    )

    doc = example_document()
    mat = dict(doc["source"]["material"], model="neo-hookean")
    doc = edit_document(doc, {"source.material": mat}, EXAMPLE_NAME)
    scenario = two_balls_scenario(size, steps, "frictionless", doc)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_scenario(scenario, Path(tmp) / "nh", overwrite=True, quiet=True)
        wall = time.perf_counter() - t0
        h = np.genfromtxt(Path(tmp) / "nh" / "history.csv", delimiter=",", names=True)
    s = res.summary
    ctrl = s["step_control"]
    return TwoBallsNeoHookean(size, steps, tuple(float(f) for f in np.atleast_1d(h["force_x"])),
                              tuple(sum(n) for n in ctrl["newton_iterations"]),
                              sum(ctrl["cutbacks"]), float(s["max_strain"]["value"]), wall,
                              (int(s["source"]["elements"]), int(s["target"]["elements"])))


def mesh_convergence(coarsest: float = CONVERGENCE_MESH[0], ratio: float = CONVERGENCE_MESH[1],
                     steps: int = CONVERGENCE_MESH[2]) -> MeshConvergence:
    """The Neo-Hookean two balls (``two_balls_neo_hookean``: the scenario of
    examples/two_balls_neo_hookean.toml, both mesh sizes replaced) on the sizes
    ``coarsest``, ``coarsest / ratio``, ``coarsest / ratio^2`` [m], ``steps`` steps of
    1 s (25: t = 25 s), each size rounded to 1 um. About 3 min on a shared 2-core machine
    for the defaults (12, 8.485, 6 mm)."""
    sizes = np.round(coarsest / ratio ** np.arange(3), 6)  # 0.006, not 0.005999999999999998:
    # the Gmsh mesh (and the mesh cache's key) follows the size's bits
    return MeshConvergence(float(ratio), tuple(two_balls_neo_hookean(float(h), steps)
                                               for h in sizes))


def mesh_convergence_lines(mc: MeshConvergence) -> list[str]:
    """The report's paragraph and table of ``mc``."""
    t_end = mc.runs[0].steps  # dt = 1 s
    d, p = mc.differences, mc.order
    L = ["", f"**Mesh convergence of the Neo-Hookean two balls** (the scenario of "
         "examples/two_balls_neo_hookean.toml: tet4, E = 5e7 Pa, nu = 0.49, frictionless, "
         f"Newton; both balls on each Gmsh size, size ratio r = {mc.ratio:.4g}): F_x at "
         f"t = {t_end:g} s.\n",
         "| Gmsh size [mm] | elements ball 2 / ball 1 | F_x [N] | difference to the "
         "previous mesh [N] | Newton its per step, mean (max) | cut-backs | time [s] |",
         "| --- | --- | --- | --- | --- | --- | --- |"]
    prev = None
    for r in mc.runs:
        f = r.force_x[-1]
        diff = "-" if prev is None else f"{f - prev:+.1f}"
        L.append(f"| {r.size * 1e3:.4g} | {r.elements[0]} / {r.elements[1]} | {f:.1f} | "
                 f"{diff} | {np.mean(r.newton):.2f} ({max(r.newton)}) | {r.cutbacks} | "
                 f"{r.seconds:.0f} |")
        prev = f
    ratio = abs(d[1] / d[0]) if d[0] != 0.0 else float("inf")
    order = ("no observed order" if p is None
             else f"observed order p = ln(|d1| / |d2|) / ln(r) = {p:.2f}")
    L += ["", f"d1 = {d[0]:+.1f} N, d2 = {d[1]:+.1f} N, |d2 / d1| = {ratio:.3f}: "
          f"{mc.verdict}; {order}. The order assumes one error term C h^p dominates on "
          "all three meshes; contact (the active set changes node by node) and the curved "
          "faceted surfaces make the error less regular than that, so p is an "
          "observation, not a rate the method guarantees."]
    if not mc.shrinking and mc.monotone and d[0] < 0.0:
        L[-1] += (" The force falling ever faster as the mesh is refined is consistent with "
                  "the locking of tet4 at nu = 0.49 (lambda / mu = 49; the tet4 nu = 0.49 "
                  "Hertz rows above): coarse meshes too stiff, the asymptotic range only on "
                  "finer meshes (or with tet10) than the suite's time allows.")
    L[-1] += (" Reported, not judged (no pass/fail). The times are wall times on a shared "
              "machine.")
    return L


def _rotation() -> tuple[float, float]:
    src = generate_box((0.0, 0.0, 0.0), (L_BOX, L_BOX, H_BOX), size=0.01, order=1)
    tgt = RigidTarget(generate_box((1.0, 1.0, 1.0), (1.1, 1.1, 1.1), size=0.05))
    body = SourceBody(src)
    X = src.points
    c = np.array([L_BOX / 2, L_BOX / 2, 0.0])
    Q = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    u_end = (X - c) @ Q.T + c - X
    s = body.surface_nodes
    driven = _driven((3 * s[:, None] + np.arange(3)).ravel(), (u_end[s] / 10.0).ravel())
    out = []
    for mat, cls in ((NeoHookean(E, NU), FiniteStrainStepper),
                     (LinearElastic(E, NU), FrictionlessStepper)):
        st = cls(StepperContext.rigid_pair(body, mat, tgt, driven, 1.0, solver="superlu"))
        for _ in range(10):
            res = st.advance()
        out.append(float(res.von_mises.max()))
    return out[0], out[1]


def _small_load() -> tuple[float, float, float, float]:
    R, d = 0.02, 4e-5
    src = generate_hemisphere((0.0, 0.0, R), R, (0.0, 0.0, -1.0), size=0.004,
                              refine=Refinement((0.0, 0.0, 0.0), 0.003, 0.0004))
    tgt = RigidTarget(generate_box((-0.03, -0.03, -0.01), (0.03, 0.03, 0.0), size=0.01))
    flat = src.node_groups["flat"]
    driven = _driven((3 * flat[:, None] + np.arange(3)).ravel(),
                     np.tile([0.0, 0.0, -d], flat.size))
    body = SourceBody(src)
    lin = FrictionlessStepper(StepperContext.rigid_pair(body, LinearElastic(1e7, NU), tgt, driven,
                                                        1.0,
                                                        solver="amg")).advance()
    nh = FiniteStrainStepper(StepperContext.rigid_pair(body, NeoHookean(1e7, NU), tgt, driven, 1.0,
                                                       solver="amg")).advance()
    return d, float(nh.force[2]), float(lin.force[2]), float(nh.max_strain or 0.0)


def finite_strain_study(two_balls: tuple[float, int] | None = None,
                        convergence: bool = False) -> FiniteStrainStudy:
    """Run every finite-strain case (about 20 s), the Neo-Hookean two balls with
    ``two_balls = (size [m], steps)`` when given, and ``mesh_convergence()`` when
    ``convergence`` (a few minutes)."""
    rows = tuple(run_compression(order, confined, steps)
                 for order, confined, steps in ((1, False, 5), (2, False, 2), (1, True, 4),
                                                (2, True, 2)))
    rot_nh, rot_lin = _rotation()
    tb = None if two_balls is None else two_balls_neo_hookean(*two_balls)
    mc = mesh_convergence() if convergence else None
    return FiniteStrainStudy(rows, rot_nh, rot_lin, _small_load(), tb, mc)


def finite_strain_check(study: FiniteStrainStudy):
    """Pass when every compression is within 1e-8 of its closed form (stress and
    positions), the rotated body is free of stress to 1e-10 E, and the small-load force
    is within 0.5 % of the small-strain one."""
    from tetcontact.validation.checks import Check

    worst = max(max(r.rel_err, r.disp_err) for r in study.compression)
    _, f_nh, f_lin, _ = study.small_load
    small = abs(f_nh / f_lin - 1.0)
    ok = worst <= TOL and study.rotation_nh <= 1e-10 * E and small <= 5e-3
    return Check("finite strain (Neo-Hookean)", ok,
                 f"compression worst {worst:.1e} (<= {TOL:g}); rotation von Mises "
                 f"{study.rotation_nh:.1e} Pa (small strain {study.rotation_linear:.3g} Pa); "
                 f"small load {100 * (f_nh / f_lin - 1.0):+.3f} % vs small strain")


def finite_strain_lines(study: FiniteStrainStudy, small_strain=None) -> list[str]:
    """The report's section of the finite-strain cases; ``small_strain`` the
    ``cases.TwoBallsComparison`` of the same size to put the Neo-Hookean two balls
    beside."""
    L = ["## Finite strain: Neo-Hookean, Newton (`stepping/finite_strain.py`)\n",
         f"Compressible Neo-Hookean, E = {E:g} Pa, nu = {NU:g} (small-strain limit); "
         "formulation `frictionless` with `material.model = \"neo-hookean\"` "
         "(docs/method.md, \"Finite strain\").\n",
         "**Homogeneous compression between frictionless rigid plates** to la = 0.5 "
         "(50 %): a 30 x 30 x 20 mm block, irregular Gmsh mesh (size 7 mm), bottom on a "
         "rigid plate (contact), top face driven in z only. Free: lateral stretch from "
         "mu (lt^2 - 1) + lambda ln(la lt^2) = 0, P = mu (la^2 - lt^2) / la. Confined "
         "(side normals held): P = [mu (la^2 - 1) + lambda ln la] / la. P_FE is the "
         "top-plate force over the reference area; position error: the largest nodal "
         "distance to the homogeneous field over H.\n",
         "| element | lateral | nodes | steps | Newton its | P_FE [Pa] | P_ref [Pa] | "
         "rel. error | position error |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in study.compression:
        L.append(f"| {r.element} | {'confined' if r.confined else 'free'} | {r.nodes} | "
                 f"{r.steps} | {r.newton} | {r.P_fe:.10g} | {r.P_ref:.10g} | "
                 f"{r.rel_err:.1e} | {r.disp_err:.1e} |")
    d, f_nh, f_lin, strain = study.small_load
    L += ["",
          f"**Rigid rotation** by 90 degrees about z in 10 steps (every surface node "
          f"driven, no contact, tet4): largest von Mises {study.rotation_nh:.2e} Pa "
          f"Neo-Hookean ({study.rotation_nh / E:.1e} E), {study.rotation_linear:.4g} Pa "
          "small strain (eps = sym(Q - I) is not zero for a rotation Q).\n",
          f"**Small-load limit**: hemisphere R = 20 mm (refined to 0.4 mm at the pole) "
          f"pressed d = {d * 1e3:g} mm onto a rigid plane, E = 1e7 Pa: F = {f_nh:.6g} N "
          f"Neo-Hookean, {f_lin:.6g} N small strain on the same mesh "
          f"({100 * (f_nh / f_lin - 1.0):+.3f} %; largest strain {100 * strain:.2g} %, "
          "under the first contact nodes). The small-strain formulation is the one "
          "validated against Hertz above.\n",
          "**With CG at nu = 0.45** (`tests/stepping/test_finite_strain.py`, "
          "`test_compression_to_half_height_with_cg_at_nu_045_matches_the_closed_form`): the "
          "free compression above with nu = 0.45 and `solver = \"amg\"` (what `auto` picks "
          "above 1000 nodes), tet4 in 6 and 12 steps, tet10 in 3 and 6, to la = 0.5. The "
          "tangent loses definiteness on the way: tet4 at a predictor iterate near 25 % strain "
          "(out-of-balance forces soften the near-rigid modes that the two corner pins hold), "
          "tet10 at la = 0.5 itself (the homogeneous state of that mesh has three negative "
          "eigenvalues of the reduced K_T: a saddle of the discrete energy). CG broke down "
          "there and the run stopped at 25 % strain (tet4, exit 2 \"singular: rigid-body "
          "motion possible\") or in the first step (tet10); the Newton correction is now "
          "solved by SuperLU (LU with pivoting) when CG breaks down, and a tangent no backend "
          "can solve cuts the sub-step back. Every step matches the closed form (contact "
          "force over the reference area against P = mu (la^2 - lt^2) / la, lateral stretch "
          "lt of every node, with lambda / mu = 9) to 1e-6 (measured: the force to all "
          "printed digits, 48874.626 N at la = 0.5).\n",
          "The same cases run in `tests/stepping/test_finite_strain.py` (make test)."]
    tb = study.two_balls
    if tb is not None:
        L += ["", f"**The two balls, Neo-Hookean** (examples/two_balls.toml with Gmsh size "
              f"{tb.size * 1e3:g} mm, {tb.steps} steps, tet4, E = 5e7 Pa, nu = 0.49, "
              "`material.model = \"neo-hookean\"`, formulation `frictionless`): Newton "
              f"iterations per step {np.mean(tb.newton):.2f} (max {max(tb.newton)}), "
              f"{tb.cutbacks} cut-backs, largest log strain {tb.max_strain:.3f}, "
              f"{tb.seconds:.0f} s.\n",
              "| t [s] | paper F_x [N] | frictionless, small strain F_x [N] | "
              "frictionless, Neo-Hookean F_x [N] | Newton its |",
              "| --- | --- | --- | --- | --- |"]
        every = max(1, tb.steps // 5)
        for k in range(every, tb.steps + 1, every):
            p = f = "-"
            if small_strain is not None and small_strain.steps == tb.steps:
                p = f"{np.atleast_1d(small_strain.paper.history['force_x'])[k - 1]:.1f}"
                f = f"{np.atleast_1d(small_strain.frictionless.history['force_x'])[k - 1]:.1f}"
            L.append(f"| {k:g} | {p} | {f} | {tb.force_x[k - 1]:.1f} | {tb.newton[k - 1]} |")
        L += ["", "Both frictionless runs solve the same contact problem; they differ in the "
              "material law. Small strain measures strain by sym(grad u) and stress on the "
              "reference configuration, so at the strains reached here it is neither "
              "objective (the ball's rotation about the contact would stress it) nor "
              "stiffening as the Neo-Hookean law does under large compression (the "
              "nominal stress of confined compression grows as lambda ln(la) / la, "
              "without bound as la -> 0); the paper's scheme adds sticking and its "
              "incremental stresses (above)."]
    if study.convergence is not None:
        L += mesh_convergence_lines(study.convergence)
    return L
