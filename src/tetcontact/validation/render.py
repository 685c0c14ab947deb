"""Case records -> ``validation.md`` and its figures in ``validation/``.

``render_report(data, out_dir)`` only formats: every number comes from the records of
``tetcontact.validation.cases``; nothing here runs a case. The ``*_lines`` functions
return the markdown lines of one section, so that a table can be checked on hand-made
records (``tests/validation/test_render.py``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tetcontact.validation import plots
from tetcontact.validation.cases import (
    ComplianceStudy,
    ConvergenceStudy,
    HertzOutcome,
    PatchResult,
    PoissonRow,
    TwoBallsComparison,
    ValidationData,
)
from tetcontact.validation.finite_strain import finite_strain_lines
from tetcontact.validation.hertz import E_MOD
from tetcontact.validation.mortar_study import mortar_lines
from tetcontact.validation.notes import FORMULATION_NOTES, HERTZ_NOTES, RIGID_NOTE
from tetcontact.validation.pairs_study import pairs_lines
from tetcontact.validation.punch import plot_punch_pressure, punch_lines
from tetcontact.validation.rigid_study import rigid_lines
from tetcontact.validation.thermal_study import thermal_lines

__all__ = ["render_report", "patch_lines", "compliance_lines", "hertz_table_lines",
           "poisson_lines", "convergence_lines", "two_balls_table_lines"]

FIGURES = "validation"  # folder of the figures, beside validation.md


def patch_lines(results: tuple[PatchResult, ...]) -> list[str]:
    """The contact patch test section."""
    L = ["## Contact patch test\n",
         "Block 30 x 30 x 20 mm (Gmsh, unstructured) on a rigid box, frictionless, top face "
         "pressed by delta = 0.1 mm in z only; pins: corner (0, 0, H) in x, y and corner "
         "(L, 0, H) in y (statically determinate: they remove only the rigid motions the "
         "frictionless contact leaves free). Exact: sigma_zz = -E delta/H uniform, all other "
         "stresses zero. Errors are max over elements, relative to E delta/H.\n",
         "| element | nodes | sigma_zz | sigma_xx, sigma_yy | shear | force | pressure | "
         "penetration [m] |",
         "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        L.append(f"| {r.element} | {r.nodes} | {r.szz:.1e} | {r.sxx_syy:.1e} | "
                 f"{r.shear:.1e} | {r.force:.1e} | {r.pressure:.1e} | {r.penetration:.1e} |")
    L.append("")
    return L


def compliance_lines(study: ComplianceStudy) -> list[str]:
    """The body-compliance table (c per mesh, the reference mesh in bold)."""
    L = ["### Body compliance c on the reference mesh and its convergence\n",
         "c = (a^2/R - u_pole)/F at d = 1 mm from the traction solve (no contact), flat face "
         "held in z. Last column: the Boussinesq half-space compliance below depth R, "
         "(1+nu)(3-2nu)/(2 pi E R), an order-of-magnitude bound only (the hemisphere's free "
         "curved side is not a half-space cut at z = R). The contact runs use the 1.5 mm "
         "tet10 mesh (bold); the change from 2 mm to 1.5 mm shows what the reference's own "
         "discretization error is worth in force.\n",
         "| nu | R_eff [mm] | " + " | ".join(f"c, tet10 h_c={s * 1e3:g} mm [m/N]"
                                            for s in study.mesh_sizes)
         + " | force change of F_ref, 2 -> 1.5 mm | Boussinesq below R [m/N] |",
         "| --- | --- |" + " --- |" * len(study.mesh_sizes) + " --- | --- |"]
    for row in study.rows:
        cells = [f"{c:.3e}" for c in row.compliance]
        cells[-1] = f"**{cells[-1]}**"
        L.append(f"| {row.nu:g} | {row.R * 1e3:g} | " + " | ".join(cells)
                 + f" | {row.force_change:+.2%} | {row.boussinesq:.2e} |")
    L.append("")
    return L


_HERTZ_HEADER = ("| case | nodes | d [mm] | F_FE [N] | F_Hertz [N] | raw err | F_H+body [N] | "
                 "err vs Hertz+body | F_ref [N] | **err vs ref** | a_FE [mm] | sqrt(Rd) [mm] | "
                 "a err / h_c | a_fit [mm] | F vs F(a_fit) | p0 vs a_fit | max pen. [m] | "
                 "min active p [Pa] | AS iters | frozen | relaxed | time [s] |")


def hertz_table_lines(outcomes: tuple[HertzOutcome, ...]) -> list[str]:
    """The Hertz results table: one row per case and d; the per-case columns (max pen.
    to time) on each case's first row."""
    L = [_HERTZ_HEADER, "| --- " * 22 + "|"]
    for o in outcomes:
        r, c = o.result, o.result.case
        for k, row in enumerate(o.rows):
            F = row.force
            head = (f"| {c.label} | {r.nodes} | {row.d * 1e3:g} | {F:.1f} | {row.f_hertz:.1f} | "
                    f"{F / row.f_hertz - 1:+.1%} | {row.f_body:.1f} | {F / row.f_body - 1:+.1%} | "
                    f"{row.f_ref:.1f} | **{F / row.f_ref - 1:+.1%}** | "
                    f"{row.radius * 1e3:.2f} | {row.radius_hertz * 1e3:.2f} | "
                    f"{(row.radius - row.radius_hertz) / c.fine:+.2f} | "
                    f"{row.a_fit * 1e3:.2f} | {F / row.f_of_a_fit - 1:+.1%} | "
                    f"{row.p0_fit / row.p0_of_a_fit - 1:+.1%} | ")
            L.append(head + (f"{r.penetration:.1e} | {r.max_pull:.3g} | {r.iterations} | "
                             f"{r.frozen} | {r.relaxed} | {r.seconds:.0f} |" if k == 0 else
                             "| | | | | |"))
    return L


def _hertz_lines(outcomes: tuple[HertzOutcome, ...], compliance: ComplianceStudy,
                 quick: bool, figs: Path) -> list[str]:
    L = ["## Hertz contact\n", HERTZ_NOTES]
    L += compliance_lines(compliance)
    L += ["### Results\n",
          "a_FE = sqrt(A/pi), A the area of source surface triangles in contact (tet4: all "
          "three nodes active; tet10: all three mid-edge nodes active). a_fit, p0_fit: Hertz "
          "profile p0 sqrt(1 - r^2/a^2) fitted to the active "
          "nodal pressures (least squares of p^2 against r^2, nodes with r < 0.8 r_max). "
          "*F vs F(a_fit)* compares F_FE with 4 E* a_fit^3/(3R) and *p0 vs a_fit* p0_fit with "
          "2 E* a_fit/(pi R): both free of the far-field approach, so no body correction "
          "enters, but a^3 makes the first sensitive to the radius fit (a few elements across "
          "the contact on the 2 mm tet10 meshes). h_c: element size of the refined zone. "
          "frozen: nodes the ping-pong guard froze; relaxed: solves accepted by the relaxed "
          "faceted-target criterion (see below).\n"]
    L += hertz_table_lines(outcomes)
    L += ["",
          "Per case, max pen., min active p, AS iters (summed over the d), frozen, relaxed and "
          "time are given on the first row. Acceptance (d = 1 mm): |err vs ref| <= 3 % "
          "for tet10 at nu = 0.3 and 0.49, <= 5 % for tet4 at nu = 0.3, on both targets; "
          "|a err| <= 1 h_c; max pen. <= 1e-6 h; min active p >= 0. tet4 at nu = 0.49 is "
          "shown for the locking comparison only.\n"]
    plots.plot_hertz_force_radius(figs / "hertz_force_radius.png", outcomes)
    L.append(f"![force and contact radius]({FIGURES}/hertz_force_radius.png)\n")
    show = list(outcomes) if quick else [o for o in outcomes if o.result.case.order == 2][:4]
    plots.plot_hertz_pressure(figs / "hertz_pressure.png", show)
    L += ["Pressure profiles at d = 1 mm (tet10 cases):\n",
          f"![pressure profile]({FIGURES}/hertz_pressure.png)\n"]
    return L


def poisson_lines(rows: tuple[PoissonRow, ...]) -> list[str]:
    """The Poisson's-ratio sweep table and its summary sentence."""
    L = ["## Poisson's ratio sweep: the coupling term (tet10, h_c = 2 mm, d = 1 mm)\n",
         "The coupling correction is zero at nu = 0.5 and grows as (1 - 2 nu)/(1 - nu). If "
         "it is the cause of the nu dependence seen against Hertz + body, the error against "
         "the full reference must stay flat across nu while the error against Hertz + body "
         "follows k. Same meshes and body-compliance reference mesh as above.\n",
         "| target | nu | F_FE [N] | F_Hertz [N] | F_H+body [N] | err vs Hertz+body | "
         "coupling (1+k)^1.5 - 1 | F_ref [N] | err vs ref |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    err_body: dict[float, list[float]] = {}
    err_ref: dict[float, list[float]] = {}
    for r in rows:
        L.append(f"| {r.target} | {r.nu:g} | {r.force:.1f} | {r.f_hertz:.1f} | "
                 f"{r.f_body:.1f} | {r.err_body:+.2%} | {r.coupling:+.2%} | {r.f_ref:.1f} | "
                 f"{r.err_ref:+.2%} |")
        err_body.setdefault(r.nu, []).append(r.err_body)
        err_ref.setdefault(r.nu, []).append(r.err_ref)

    def worst(errs, nus):
        return max(abs(e) for nu in nus for e in errs[nu])

    L.append(f"\nThe coupling takes the nu = 0.3 errors (both targets) from "
             f"{min(err_body[0.3]):+.1%} and {max(err_body[0.3]):+.1%} against Hertz + body "
             f"to {min(err_ref[0.3]):+.2%} and {max(err_ref[0.3]):+.2%}, and leaves "
             f"nu = 0.3-0.49 within {worst(err_ref, (0.3, 0.4, 0.49)):.1%} and nu = 0.15 "
             f"within {worst(err_ref, (0.15,)):.1%}. At nu = 0, where the coupling is largest "
             f"(4.5-6.4 %), {min(err_ref[0.0]):+.1%} to {max(err_ref[0.0]):+.1%} remain: the "
             "next, second-order terms of the same expansion are of order k^2 and (a/R)^2, "
             "and the body compliance c is negative there (the hemisphere is more compliant "
             "than the half-space), a regime the traction reference was not built for.\n")
    return L


def convergence_lines(conv: ConvergenceStudy) -> list[str]:
    """The convergence table and its Richardson paragraph."""
    L = ["## Convergence (plane, tet10, nu = 0.3, d = 1 mm)\n",
         "| h_c [mm] | nodes | F [N] | err vs ref | a_FE [mm] | a_fit [mm] |",
         "| --- | --- | --- | --- | --- | --- |"]
    F, AF, hs, Fr = conv.force, conv.a_fit, conv.sizes, conv.f_ref
    for s, n, f, a, af in zip(hs, conv.nodes, F, conv.radius, AF, strict=True):
        L.append(f"| {s * 1e3:g} | {n} | {f:.2f} | {f / Fr - 1:+.2%} | "
                 f"{a * 1e3:.3f} | {af * 1e3:.3f} |")
    (qF, FF), (qA, AA) = conv.force_order, conv.radius_order
    spread = (F[-3:].max() - F[-3:].min()) / Fr
    if np.isfinite(qF):
        est = (f"force q = {qF:.2f}, extrapolated F = {FF:.2f} N ({FF / Fr - 1:+.2%} "
               "from the reference)")
    else:
        est = (f"no force order (the differences {F[-3] - F[-2]:+.2f} N and "
               f"{F[-2] - F[-1]:+.2f} N change sign or do not shrink): the force has "
               f"settled at {F[-1]:.2f} N, {F[-1] / Fr - 1:+.2%} from the reference, the "
               f"last refinement changing it by {abs(F[-1] / F[-2] - 1):.2%}")
    radius = (f"fitted contact radius q = {qA:.2f}, extrapolated a = {AA * 1e3:.3f} mm"
              if np.isfinite(qA) else
              f"fitted contact radius {AF[-1] * 1e3:.3f} mm on the finest mesh (no order)")
    path = conv.path_force
    if path is None:
        L.append(f"\nObserved order (Richardson on the three finest meshes): force q = "
                 f"{qF:.2f}, extrapolated F = {FF:.2f} N; reference {Fr:.1f} N.\n")
        return L
    L.append(
        f"\nRichardson on the three finest meshes (size ratio {hs[-3] / hs[-2]:.3g}): "
        f"{est}; {radius} (sqrt(Rd) = {np.sqrt(0.05e-3) * 1e3:.3f} mm; the coupling "
        "widens the contact by ~1 % at nu = 0.3). References: Hertz "
        f"{conv.f_hertz:.1f} N, Hertz+body {conv.f_body:.1f} N, Hertz+body+coupling "
        f"{Fr:.1f} N. On the three finest meshes the force spans {spread:.2%} and stays "
        f"within {np.abs(F[-3:] / Fr - 1).max():.2%} of the reference. The coarse meshes "
        "(6, 4.2 mm) are outside the asymptotic range: a_FE, the area of fully active "
        "triangles, moves by whole element rows there. Pressing the 2 mm mesh to 1 mm in "
        f"one step (this table, {F[-2]:.3f} N) or through 0.25 and 0.5 mm (the results "
        f"table, {path:.3f} N) differs by {abs(F[-2] - path) / Fr:.1e} relative: the "
        "discrete Signorini solution does not depend on the load path (with the ping-pong "
        "guard at 4 flips it froze nodes that would have settled, and the two differed by "
        "0.24 %).\n")
    return L


def two_balls_table_lines(tb: TwoBallsComparison) -> list[str]:
    """The two-balls comparison table: about five rows and the last step."""
    L = [f"examples/two_balls.toml with Gmsh size {tb.size * 1e3:g} mm, {tb.steps} steps, "
         "E = 5e7 Pa, nu = 0.49, tet4; only `run.formulation` differs.\n",
         "| t [s] | paper F_x [N] | frictionless F_x [N] | paper contact nodes | "
         "frictionless contact nodes |",
         "| --- | --- | --- | --- | --- |"]
    hp, hf = tb.paper.history, tb.frictionless.history
    for k in range(len(hp)):
        if (k + 1) % max(1, tb.steps // 5) == 0 or k == len(hp) - 1:
            L.append(f"| {hp['time'][k]:g} | {hp['force_x'][k]:.1f} | {hf['force_x'][k]:.1f} | "
                     f"{int(hp['contact_nodes'][k])} | {int(hf['contact_nodes'][k])} |")
    return L


_TWO_BALLS_NOTE = (
    "Within each step the paper's scheme holds every collision node at its projection "
    "on the target with all three components (the node sticks: no tangential sliding "
    "in that step, and no release by the sign of its force; a node leaves the contact "
    "only when the next trial move no longer puts it inside the target), "
    "re-assembles K on the moved coordinates and adds force and stress increments "
    "step by step (so the answer depends on the step history). The frictionless "
    "formulation solves one small-strain problem per time in total displacements, "
    "constrains only the normal component (nodes slide and may separate) and releases "
    "nodes whose pressure would pull. Sticking adds tangential stiffness, so the paper's "
    "force is the larger for the same approach.\n")


def render_report(data: ValidationData, out_dir: Path) -> Path:
    """Write ``out_dir/validation.md`` and the figures in ``out_dir/validation/``.

    Args:
        data: The records of one validation run.
        out_dir: An existing folder (``report.run_validation`` prepares it).

    Returns:
        The path of validation.md.
    """
    out_dir = Path(out_dir)
    figs = out_dir / FIGURES
    figs.mkdir(parents=True, exist_ok=True)
    quick = data.quick
    L = ["# Validation of the frictionless formulation\n",
         f"Generated by `tetcontact validate{' --quick' if quick else ''}` "
         f"({'quick' if quick else 'full'} mode). E = {E_MOD:g} Pa everywhere.\n",
         RIGID_NOTE, FORMULATION_NOTES]
    L += patch_lines(data.patch)
    L += _hertz_lines(data.hertz, data.compliance, quick, figs)
    if data.poisson is not None:
        L += poisson_lines(data.poisson)
    if data.convergence is not None:
        L += convergence_lines(data.convergence)
        plots.plot_convergence(figs / "convergence.png", data.convergence)
        L.append(f"![convergence]({FIGURES}/convergence.png)\n")
    tb = data.two_balls
    L.append("## The paper's scheme vs frictionless: two balls\n")
    L += two_balls_table_lines(tb)
    plots.plot_two_balls(figs / "two_balls.png", tb)
    sections = plots.plot_two_balls_sections(figs, tb)
    L.append(f"\n![two balls]({FIGURES}/two_balls.png)\n")
    L.append(" ".join(f"![two balls, {f} section]({FIGURES}/{name})"
                      for f, name in zip(("paper", "frictionless"), sections, strict=True))
             + "\n")
    L.append(_TWO_BALLS_NOTE)
    if data.finite_strain is not None:
        L.append("")
        L += finite_strain_lines(data.finite_strain, data.two_balls)
    if data.mortar is not None:
        L.append("")
        L += mortar_lines(data.mortar)
    if data.thermal is not None:
        L.append("")
        L += thermal_lines(data.thermal)
    if data.rigid is not None:
        L.append("")
        L += rigid_lines(data.rigid)
    if data.punch is not None:
        L.append("")
        L += punch_lines(data.punch)
        plot_punch_pressure(figs / "punch_pressure.png", data.punch)
    if data.pairs is not None:
        L.append("")
        L += pairs_lines(data.pairs)
    L.append(f"\nTotal validation time: {data.seconds:.0f} s.\n")
    path = out_dir / "validation.md"
    path.write_text("\n".join(L))
    return path
