"""The two-body dual mortar cases of ``tetcontact validate``: records, checks, report lines.

The cases themselves are ``validation.mortar`` (``mortar_patch``, ``rigid_limit``,
``two_spheres``, ``mortar_stack``). Quick mode: the nine patch tests, the stack of three
pairs, the tet4 rigid limit and the tet10 two spheres on the 3 mm mesh. Full mode adds the
tet10 rigid limit and the two-spheres mesh sweep (tet10 and tet4 on ``SWEEP_SIZES``, size
ratio ~sqrt(2)) with the observed order of the force (Richardson on the three finest
meshes, ``cases.richardson``: q = ln(|F1 - F2| / |F2 - F3|) / ln(r), which assumes one
error term C h^q dominates).

Acceptance (``mortar_checks``):

- patch test: every deviation <= 1e-8 and every interface corner active;
- the stack (three pairs in one system, three steps): the pair forces equal to 1e-8 and
  the springs in series d / (H1/(E1 A) + H2/(E2 A)) to 1e-6;
- rigid limit: |F_mortar / F_frictionless - 1| <= 0.5 %, the box's own reactions
  balancing the slave's force to 1e-8;
- two spheres (every run): forces equal and opposite to 1e-8, no penetration beyond
  the stepper's tolerance (1e-6 of the mean edge length), no pulling multiplier; tet10
  also F within 3 % of the finite-body reference (Hertz + both bodies' compliances +
  coupling); on the finest tet10 mesh of the full mode also F against 4 E* a^3 / (3R)
  and p0 against F within 3 % (the weak fit; a / h >= 3 there; on coarser meshes they
  are shown, not judged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.validation.mortar import (
    PATCH_CASES,
    MortarPatch,
    MortarStack,
    RigidLimit,
    TwoSpheres,
    mortar_patch,
    mortar_stack,
    rigid_limit,
    two_spheres,
)

__all__ = ["MortarStudy", "SWEEP_SIZES", "mortar_study", "mortar_checks", "mortar_lines",
           "sweep_order"]

# element sizes near the contact of the upper body [m] (the lower body 1.17 times
# coarser): ratio ~sqrt(2); the quick mode runs the first tet10 one only
SWEEP_SIZES = {2: (0.003, 0.00212, 0.0015, 0.00106), 1: (0.003, 0.00212, 0.0015, 0.00106)}
PATCH_TOL = 1e-8
RIGID_TOL = 0.005
HERTZ_TOL = 0.03
STACK_TOL = 1e-6  # the stack's force against the springs in series


@dataclass(frozen=True)
class MortarStudy:
    quick: bool
    patch: tuple[MortarPatch, ...]
    rigid: tuple[RigidLimit, ...]
    spheres: tuple[TwoSpheres, ...]  # tet10 sizes decreasing, then tet4
    seconds: float = 0.0
    stack: MortarStack | None = None  # three pairs in one system


def mortar_study(quick: bool) -> MortarStudy:
    """Run the mortar cases of the suite (module text)."""
    import time

    t0 = time.perf_counter()
    patch = tuple(mortar_patch(*c) for c in PATCH_CASES)
    rigid = tuple(rigid_limit(o) for o in ((1,) if quick else (1, 2)))
    runs = [(2, SWEEP_SIZES[2][0])] if quick else \
        [(o, h) for o in (2, 1) for h in SWEEP_SIZES[o]]
    spheres = tuple(two_spheres(o, h) for o, h in runs)
    stack = mortar_stack(steps=3)
    return MortarStudy(quick, patch, rigid, spheres, time.perf_counter() - t0, stack)


def sweep_order(runs: tuple[TwoSpheres, ...]) -> tuple[float, float]:
    """(q, extrapolated F [N]) by Richardson on the three finest of ``runs`` (one
    element order, sizes decreasing); nan when the differences change sign or do not
    shrink."""
    from tetcontact.validation.cases import richardson

    if len(runs) < 3:
        return float("nan"), float("nan")
    last = runs[-3:]
    return richardson(np.array([r.force for r in last]), np.array([r.fine for r in last]))


def _sphere_ok(r: TwoSpheres, finest: bool) -> tuple[bool, str]:
    bal = abs(r.master_reaction - r.force) / r.force
    ok = (bal <= PATCH_TOL and r.max_penetration <= r.penetration_tol
          and r.min_pressure > 0)
    detail = (f"balance {bal:.1e}, penetration {r.max_penetration:.1e} m (tolerance "
              f"{r.penetration_tol:.1e}), min active multiplier {r.min_pressure:.3g} Pa")
    if r.order == 2:
        e = r.force / r.f_ref - 1
        ok &= bool(abs(e) <= HERTZ_TOL)
        detail = f"F {e:+.2%} vs Hertz + both bodies' compliance + coupling, " + detail
        if finest:
            fa, pf = r.force / r.force_hertz_a - 1, r.p0_fit / r.p0_hertz_force - 1
            ok &= bool(abs(fa) <= HERTZ_TOL and abs(pf) <= HERTZ_TOL)
            detail = f"F vs F(a) {fa:+.2%}, p0 vs p0(F) {pf:+.2%}, " + detail
    return bool(ok), detail


def mortar_checks(study: MortarStudy):
    """The ``Check`` list of ``study`` (module text)."""
    from tetcontact.validation.checks import Check

    out = []
    worst = max(p.worst for p in study.patch)
    out.append(Check("mortar patch test (9 pairs of non-matching meshes)",
                     bool(worst <= PATCH_TOL and all(p.all_active for p in study.patch)),
                     f"largest relative deviation {worst:.1e} (limit {PATCH_TOL:g})"))
    st = study.stack
    if st is not None:
        out.append(Check("mortar stack (three pairs in one system)",
                         bool(st.spread <= PATCH_TOL and st.error <= STACK_TOL),
                         f"pair forces within {st.spread:.1e} of each other (limit "
                         f"{PATCH_TOL:g}), {st.error:.1e} from the springs in series (limit "
                         f"{STACK_TOL:g})"))
    for r in study.rigid:
        bal = abs(r.master_reaction + r.force_mortar) / abs(r.force_mortar)
        out.append(Check(f"mortar rigid limit {'tet4' if r.order == 1 else 'tet10'}",
                         bool(abs(r.error) <= RIGID_TOL and bal <= PATCH_TOL),
                         f"{r.error:+.3%} vs frictionless (limit 0.5 %), balance {bal:.1e}"))
    tet10 = [r for r in study.spheres if r.order == 2]
    for r in study.spheres:
        ok, detail = _sphere_ok(r, r is tet10[-1] and not study.quick)
        out.append(Check(f"mortar two spheres {'tet4' if r.order == 1 else 'tet10'}, "
                         f"h = {r.fine * 1e3:g} mm", ok, detail))
    return out


def _pct(x: float) -> str:
    return f"{x:+.2%}" if np.isfinite(x) else "-"


def mortar_lines(study: MortarStudy) -> list[str]:
    """The report's section of the mortar cases."""
    L = ["## Two deformable bodies: dual mortar (`stepping/mortar.py`)\n",
         "Frictionless small-strain contact between two deformable bodies with independent "
         "meshes, by segment-to-segment dual mortar (docs/method.md, \"Two deformable "
         "bodies\"); method `eliminate` unless said. More on each case: "
         "docs/validation_mortar.md.\n",
         "**Contact patch test between non-matching meshes**: two stacked blocks "
         "[0,1]^2 x [0, 0.5] m (E = 10 MPa, nu = 0.3) and [0,1]^2 x [0.5, 1] m (E = 20 MPa, "
         "nu = 0.45), structured Kuhn tets with 20 % jitter, meshed independently; bottom "
         "u_z = 0, top u_z = -1 mm. Closed form: sigma_zz = -v / (H0/E0 + H1/E1) in both, "
         "the other stresses zero, the multiplier uniform. Largest relative deviations; "
         "balance: |F_slave + F_master| / |F_slave| from the master's own nodal "
         "reactions.\n",
         "| cubes lower / upper | elements lower / upper | slave | method | sigma_zz | "
         "other stresses | pressure | balance |",
         "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    name = {1: "tet4", 2: "tet10"}
    for p in study.patch:
        L.append(f"| {p.n_low}^3 / {p.n_up}^3 | {name[p.order_low]} / {name[p.order_up]} | "
                 f"{'lower' if p.slave == 'low' else 'upper'} | {p.method} | {p.szz:.1e} | "
                 f"{p.others:.1e} | {p.pressure:.1e} | {p.balance:.1e} |")
    st = study.stack
    if st is not None:
        L += ["", "**A stack, three pairs in one system**: a held rigid plate, the blocks "
              "[0,1]^2 x [0, 0.8] m (E = 10 MPa, nu = 0.3) and [0,1]^2 x [0.8, 1.4] m "
              "(E = 30 MPa, nu = 0.4) on independent jittered meshes, each held by symmetry "
              "rollers on two side faces and its contacts, and a rigid punch moving 1 mm per "
              "step; pairs (low, plate), (up, low), (up, punch). Closed form: the springs "
              "in series F = d / (H1/(E1 A) + H2/(E2 A)) (docs/validation_mortar.md, \"A "
              "stack\").\n",
              "| d [mm] | F closed form [N] | F plate-low | F low-up | F up-punch | "
              "F / closed form - 1 |", "| --- | --- | --- | --- | --- | --- |"]
        for d, F, c in zip(st.d, st.forces, st.closed_form, strict=True):
            L.append(f"| {d * 1e3:g} | {c:.6f} | {F[0]:.6f} | {F[1]:.6f} | {F[2]:.6f} | "
                     f"{np.abs(F / c - 1.0).max():.1e} |")
    L += ["", "**Rigid limit**: the Hertz hemisphere of the suite (R = 50 mm, E = 50 MPa, "
          "nu = 0.3, 3 mm near the pole) pressed 0.5 mm on a box 10^6 times stiffer "
          "(mortar, the box the master) and on the same box as a rigid target "
          "(frictionless).\n",
          "| element | F mortar [N] | F frictionless [N] | difference | AS iterations | "
          "time [s] |", "| --- | --- | --- | --- | --- | --- |"]
    for r in study.rigid:
        L.append(f"| {name[r.order]} | {r.force_mortar:.3f} | {r.force_frictionless:.3f} | "
                 f"{r.error:+.3%} | {r.iterations} | {r.seconds:.0f} |")
    s0 = study.spheres[0]
    (E1, n1), (E2, n2) = s0.materials
    L += ["", f"**Hertz between two deformable hemispheres**: R1 = R2 = 50 mm touching at "
          f"their poles, upper E = {E1 / 1e6:g} MPa, nu = {n1:g}, lower E = {E2 / 1e6:g} MPa, "
          f"nu = {n2:g} (E* = {s0.E_star / 1e6:.3f} MPa, R = 25 mm), meshed independently "
          "(the lower 1.17 times coarser near the contact, 15 mm away from it), upper flat "
          f"face driven by d = {s0.d * 1e3:g} mm, lower held. h: element size within 14 mm "
          "of the contact (upper body). a and p0: the Hertz profile fitted to the "
          "multipliers in their own weak sense (`weak_hertz_fit`: the moments "
          "lambda_k int L_k against p0 int sqrt(1 - r^2/a^2) L_k); the nodal fit "
          "(p^2 linear in r^2 over the nodes within 0.8 of the outermost, as for one body) "
          "beside it. F_ref: Hertz for the local approach d_l, d = d_l - (c1 + c2) F, c_i "
          "each hemisphere's compliance missing against a half-space (measured without "
          "contact, as for one body), times both bodies' coupling factor.\n",
          "| element | h [mm] | nodes upper + lower | F [N] | F / F_Hertz(d) - 1 | "
          "F / F_H+body - 1 | **F / F_ref - 1** | a weak [mm] | F / F(a) - 1 | "
          "p0 / p0(F) - 1 | a nodal [mm] | F / F(a nodal) - 1 | p0 nodal / p0(F) - 1 | "
          "AS its | time [s] |", "| --- |" + " --- |" * 14]
    for r in study.spheres:
        fan = r.force / (4 * r.E_star * r.a_nodal ** 3 / (3 * r.R)) - 1
        L.append(f"| {name[r.order]} | {r.fine * 1e3:g} | {r.nodes[0]} + {r.nodes[1]} | "
                 f"{r.force:.2f} | {_pct(r.force / r.force_hertz_d - 1)} | "
                 f"{_pct(r.force / r.f_body - 1)} | **{_pct(r.force / r.f_ref - 1)}** | "
                 f"{r.a_fit * 1e3:.3f} | {_pct(r.force / r.force_hertz_a - 1)} | "
                 f"{_pct(r.p0_fit / r.p0_hertz_force - 1)} | {r.a_nodal * 1e3:.3f} | "
                 f"{_pct(fan)} | {_pct(r.p0_nodal / r.p0_hertz_force - 1)} | "
                 f"{r.iterations} | {r.seconds:.0f} |")
    c = s0.compliance
    L += ["", f"References: F_Hertz(d) = {s0.force_hertz_d:.2f} N, Hertz + body compliance "
          f"{s0.f_body:.2f} N (c_upper = {c[0]:.3e}, c_lower = {c[1]:.3e} m/N), with the "
          f"coupling {s0.f_ref:.2f} N."]
    for order in (2, 1):
        runs = tuple(r for r in study.spheres if r.order == order)
        if len(runs) < 3:
            continue
        q, F = sweep_order(runs)
        f = [r.force for r in runs[-3:]]
        text = (f"observed order q = {q:.2f}, extrapolated F = {F:.2f} N "
                f"({_pct(F / s0.f_ref - 1)} from F_ref)" if np.isfinite(q) else
                "no observed order (the differences change sign or do not shrink)")
        L.append(f"Mesh convergence, {name[order]} (three finest, h = "
                 + ", ".join(f"{r.fine * 1e3:g}" for r in runs[-3:]) + " mm): F = "
                 + ", ".join(f"{x:.2f}" for x in f)
                 + f" N, differences {f[1] - f[0]:+.2f}, {f[2] - f[1]:+.2f} N: {text}.")
    L.append(f"\nMortar cases: {study.seconds:.0f} s.\n")
    return L
