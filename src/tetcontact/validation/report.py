"""Run the validation cases and write ``out_dir/validation.md`` and ``out_dir/validation/*.png``."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import meshio
import numpy as np

from tetcontact.elements import element_of_order
from tetcontact.errors import InputError
from tetcontact.validation.checks import (
    Check,
    ValidationReport,
    hertz_check,
    patch_check,
    two_balls_check,
)
from tetcontact.validation.hertz import (
    COMPLIANCE_MESH,
    E_MOD,
    HertzCase,
    boussinesq_compliance,
    corrected_force,
    coupling_factor,
    hertz_force,
    patch_test,
    reference_compliance,
    run_hertz,
)

__all__ = ["run_validation"]

DS = (0.25e-3, 0.5e-3, 1e-3, 2e-3)

FORMULATION_NOTES = """## The frictionless formulation in brief

`run.formulation = "frictionless"` (tetcontact.stepping.frictionless): small-strain total
displacements from the initial configuration, K assembled once; driven DOFs get t v.
Signorini conditions at every source surface node without a driven DOF (corner and
mid-edge nodes for tet10) by a primal-dual active set (deal.II step-41/42): active nodes
are held on the tangent plane of the target at their closest point p with normal n
(n . u = n . (p - X)), tangential motion free; nodes that penetrate (gap < -1e-6 h) are
added, nodes whose normal reaction pulls (negative) are released, p and n are re-projected
each iteration; converged when the set is unchanged, nothing penetrates and the active
nodes lie on the target. A node that changes state 8 times within a step is kept active
for the rest of the step (ping-pong guard; counted in `frozen`); no convergence within
`run.max_active_set_iterations` is a RunFailure naming the step, the penetrating and
pulling node counts.

*Normal-only constraints by nodal rotation, not multipliers*: the three DOFs of each
active node are rotated into (n, t1, t2); K' = R^T K R is still symmetric positive
definite and the normal DOF is an ordinary Dirichlet DOF, so every backend (AMG, CHOLMOD,
PARDISO, SuperLU) applies unchanged and the normal reaction is the nodal contact force.
A multiplier (saddle-point) system would lose definiteness and the AMG/CG and Cholesky
paths. The AMG near-null space is rotated with the DOFs (R^T B); the hierarchy is
rebuilt at the start of each step, so a resumed run repeats the same arithmetic.

*Pressure*: nodal normal force over its tributary area A_i = integral of N_i over the
source surface, each face weighted by max(0, -n_face . n) (area facing the target). For
tet10 the corner shape functions of a tri6 integrate to zero (a uniform pressure loads
only mid-edge nodes) and a smooth positive pressure gives corners small forces of either
sign; so for the `contact_pressure` output corners take the mean pressure of their
neighbouring mid-edge nodes. The release test uses the raw nodal reaction (the
multiplier of the discrete Signorini problem): with K SPD the discrete problem has one
solution, so the converged state does not depend on the path to it (pressing to 1 mm in
one step or through 0.25 and 0.5 mm gives the same force to all digits; releasing by the
recovered pressure instead gave 550 N vs 560 N). In that solution a few tet10 corner
nodes inside the contact zone are released at gaps of a few micrometres (their
consistent load would pull), so for tet10 the contact area counts the surface triangles
whose three mid-edge nodes are active. The total contact force is the sum of the nodal
reactions.
"""


HERTZ_NOTES = """Deformable hemisphere R = 50 mm (pole at the origin), flat face driven by -d in z
only (plus three pins as in the patch test: node nearest the flat-face centre in x and y,
node nearest (R/2, 0) in y), pressed onto a rigid plane (R_eff = 50 mm) and onto a rigid
sphere R = 50 mm (R_eff = 25 mm). Gmsh refinement around the pole: tet10 2 mm within
14 mm (15 mm elsewhere); tet4 0.7 mm within 20 mm (5 mm elsewhere: linear tets are too
stiff with coarse bulk elements, the bulk compliance matters at the 1 % level). The
rigid sphere is refined to 0.6 mm facets within 10 mm of its contact point: a chord s on
radius R lies s^2/(8R) inside the sphere, 22 um for 3 mm facets (2 % of d = 1 mm, a
biased gap), 0.9 um for 0.6 mm.

**What Hertz assumes.** Two elastic half-spaces touching over a circle a << R, the
profile near the contact a paraboloid, frictionless; d is the *approach of points far
from the contact* (at infinite depth). Then a^2 = R d, F = (4/3) E* sqrt(R) d^1.5 and
p = p0 sqrt(1 - r^2/a^2).

**Why the hemisphere differs.** Our d is imposed on the flat face, only R = 50 mm from
the contact. A half-space would keep deforming below that depth; the hemisphere's flat
face is held, so that far-field compliance is missing and the body is stiffer: the raw
force is 4-12 % above Hertz at d = 1 mm (the column *raw err*, kept in the table) on
every mesh, and it grows with a/R. Refining the mesh does not remove it (convergence
below): it is geometry, not discretization.

**The correction.** Split the approach into the local Hertz part and the body's far
field: d = d_H(F) - c F, d_H(F) = (3F/(4 E* sqrt R))^(2/3) the half-space approach, c
[m/N] the compliance the half-space has and the hemisphere lacks. c is measured *without
contact*: the Hertz pressure of approach d is applied as a traction on the hemisphere
(flat face held in z as in the contact runs), one linear solve gives the pole
displacement u_pole towards the target, and c = (a^2/R - u_pole)/F (a^2/R = d_H is the
half-space pole displacement of that same load). F_ref solves d = d_H(F) - c F
(bisection, below the maximum of the right side; nan if there is no root).

**Why it is not circular.** c comes from a different problem (a prescribed traction, no
contact, no active set) on a different and finer mesh: tet10 with 1.5 mm near the pole,
finer than every contact mesh; the contact runs do not touch it. Its convergence over
three tet10 meshes is tabulated below (the force change from the 2 mm to the 1.5 mm mesh
bounds its own error; the contact runs use 2 mm too, but a different problem), and the Boussinesq value of the half-space compliance below depth
R is shown as an order-of-magnitude check. The correction is 3-4 % of the force at
d = 1 mm at nu = 0.3 and 0.49; the test suite also asserts it stays between 0 and 12 %.

**Coupling of normal and tangential displacements.** With the body correction alone the
FE force was still 3-4 % high at nu = 0.3 and within 1 % at nu = 0.49, the gap growing
with d: Hertz's half-space theory decouples normal and tangential surface displacements,
and on curved surfaces they couple at first order in a/R for compressible material. Two
terms, both in the FE model (`tetcontact.validation.hertz.coupling_factor`):
(1) the Hertz pressure moves surface points inwards by
u_r = -(1-2nu)(1+nu)/(3E) (a^2/r) p0 [1 - (1 - r^2/a^2)^1.5] (Johnson 3.41b), and sliding
along surface slopes r/R_s and r/R_t closes the gap by -u_r r/R = K [1 - (1 - r^2/a^2)^1.5];
(2) the contact force acts along the target normal, tilted by r/R from the source surface
normal, i.e. an outward radial shear p r/R on the source, which moves the surface inside
radius r towards the target by (1-2nu)(1+nu)/E int_r^a q ds = K (1 - r^2/a^2)^1.5
(Cerruti's point-force solution integrated over the circle). Together a *uniform* closure
K = (1-2nu)(1+nu) p0 a^2/(3ER) over the contact: the profile is unchanged and the approach
grows from d to d + K, F/F_Hertz = (1 + k)^1.5 with k = 2(1-2nu) a/(3 pi (1-nu) R):
+2.6 % on the plane and +3.7 % on the sphere at nu = 0.3 and d = 1 mm, +0.2 % at
nu = 0.49, zero at nu = 0.5. The tests integrate both closures numerically (Johnson's u_r
and Cerruti's kernel by quadrature over the contact circle) and find the sum uniform and
equal to K to 0.5 %. The reference of the acceptance, F_ref, solves d = d_l - c F with
F = F_Hertz(d_l) (1 + k(d_l))^1.5; the tables keep the raw Hertz and the Hertz + body
errors beside it, and the Poisson's-ratio sweep below checks the nu dependence.

**Checks that need no correction.** The relations between the contact radius and the
force or the peak pressure, F = 4 E* a^3/(3R) and p0 = 2 E* a/(pi R) = 3F/(2 pi a^2),
are local: the far field adds an almost uniform rigid shift over the contact circle
(a << R), which changes d but not the pressure needed to flatten the paraboloid over a
circle of radius a. So F against a does not depend on the truncation (nor on the
coupling, which is a uniform shift too). a_fit and p0_fit
come from fitting p0 sqrt(1 - r^2/a^2) to the nodal pressures; F depends on a^3, so this
check needs several elements across the contact to be sharp.

**Active-set acceptance on a faceted target.** The stepper accepts a set when nothing
changes, nothing penetrates (gap >= -1e-6 h) and the active nodes lie on the target
(|gap| <= 1e-6 h, or their closest-point planes stopped moving). A relaxed criterion
remains in the code: after 10 iterations a positive active-node gap below 1e-4 h is
accepted (a node near a facet edge of a coarse faceted sphere can alternate between the
two facet planes). With the target refined to 0.6 mm facets it is not used: the column
*relaxed* counts the solves it accepted, and the ping-pong guard's frozen nodes are in
*frozen* (the stepper's `frozen` / `frozen_total` and `relaxed` / `relaxed_total`).
"""


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _two_balls(work: Path, size: float, steps: int) -> dict[str, np.ndarray]:
    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import run_scenario

    src = Path(__file__).resolve().parents[3] / "examples" / "two_balls.toml"
    if not src.is_file():  # an installed package: the examples stay in the source tree
        raise InputError("the two-balls validation case needs examples/two_balls.toml of the "
                         f"source tree, which is not installed with the package ({src})")
    text = src.read_text()
    text = text.replace("size = 0.00328", f"size = {size!r}").replace("size = 0.0033", f"size = {size!r}")
    text = text.replace("steps = 25", f"steps = {steps}").replace(
        "snapshots = [5.0, 10.0, 15.0, 25.0]", "snapshots = []")
    out = {}
    for form in ("paper", "frictionless"):
        p = work / f"two_balls_{form}.toml"
        p.write_text(text.replace('formulation = "paper"', f'formulation = "{form}"'))
        res = run_scenario(load_scenario(p), work / form, overwrite=True, quiet=True)
        h = np.genfromtxt(work / form / "history.csv", delimiter=",", names=True)
        out[form] = h
        out[form + "_summary"] = res.summary
        last = meshio.read(work / form / f"source_{steps:04d}.vtu")
        out[form + "_final"] = (last.points, last.cells_dict["tetra"],
                                last.cell_data["von_mises"][0])
        if form == "paper":
            tgt = meshio.read(work / form / "target.vtu")
            out["target"] = (tgt.points, tgt.cells_dict["tetra"])
    return out


def _plot_sections(path: Path, tb: dict, t_end: float) -> None:
    """The two sources cut by z = 0 at the end, side by side, one colour scale."""
    from matplotlib.collections import PolyCollection

    from tetcontact.io.figures import section_polygons

    plt = _plt()
    vmax = max(np.percentile(tb[f + "_final"][2], 99) for f in ("paper", "frictionless"))
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.6))
    tp, _ = section_polygons(*tb["target"])
    for ax, form in zip(axs, ("paper", "frictionless"), strict=True):
        pts, tets, vm = tb[form + "_final"]
        ax.add_collection(PolyCollection(tp, facecolors=(0.88, 0.88, 0.9),
                                         edgecolors=(0.6, 0.6, 0.65), linewidths=0.15))
        sp, cut = section_polygons(pts, tets)
        pc = PolyCollection(sp, array=vm[cut] / 1e6, cmap="viridis",
                            edgecolors=(0.1, 0.1, 0.1, 0.6), linewidths=0.25)
        pc.set_clim(0, vmax / 1e6)
        ax.add_collection(pc)
        ax.set_xlim(0.02, 0.16)
        ax.set_ylim(-0.065, 0.065)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{form}, section z = 0, t = {t_end:g} s")
    fig.colorbar(pc, ax=axs, shrink=0.85, label="von Mises [MPa]")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _prepare(out_dir: Path, overwrite: bool) -> None:
    """Create ``out_dir``; refuse to replace a report in it unless ``overwrite``."""
    old = [p for p in (out_dir / "validation.md", out_dir / "validation") if p.exists()]
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"output path exists and is not a directory ({out_dir})")
    if old and not overwrite:
        raise InputError(f"{old[0]} exists; pass overwrite=True to replace the report "
                         f"({out_dir})")
    try:
        (out_dir / "validation").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"output directory cannot be created: "
                         f"{exc.strerror or type(exc).__name__} ({out_dir})") from None


def run_validation(out_dir: Path, quick: bool = False, *, overwrite: bool = False,
                   on_check: Callable[[Check], None] | None = None) -> ValidationReport:
    """Run the suite; write ``out_dir/validation.md`` and its figures.

    ``quick``: patch tests, one coarse Hertz case and a coarse two-ball comparison
    (< 2 min); otherwise all Hertz cases, the convergence study and the two-ball example
    on a mesh of 10 mm (the full mode takes ~15 min on a 2-core machine).

    Args:
        out_dir: Folder of the report (created).
        quick: The short suite.
        overwrite: Replace an existing ``validation.md`` / ``validation/`` in ``out_dir``.
        on_check: Called with each ``Check`` (pass/fail of a case) as soon as it is known.

    Returns:
        ValidationReport(path of validation.md, checks).

    Raises:
        InputError: a report exists in ``out_dir`` and ``overwrite`` is false, or
            ``out_dir`` cannot be created; nothing has run then.
    """
    out_dir = Path(out_dir)
    _prepare(out_dir, overwrite)
    plt = _plt()
    figs = out_dir / "validation"
    checks: list[Check] = []

    def check(c: Check | None) -> None:
        if c is not None:
            checks.append(c)
            if on_check is not None:
                on_check(c)

    t0 = time.perf_counter()
    L: list[str] = []
    w = L.append
    w("# Validation of the frictionless formulation\n")
    w(f"Generated by `tetcontact validate{' --quick' if quick else ''}` "
      f"({'quick' if quick else 'full'} mode). E = {E_MOD:g} Pa everywhere.\n")
    w(FORMULATION_NOTES)

    # ---------------------------------------------------------------- patch test
    w("## Contact patch test\n")
    w("Block 30 x 30 x 20 mm (Gmsh, unstructured) on a rigid box, frictionless, top face "
      "pressed by delta = 0.1 mm in z only; pins: corner (0, 0, H) in x, y and corner "
      "(L, 0, H) in y (statically determinate: they remove only the rigid motions the "
      "frictionless contact leaves free). Exact: sigma_zz = -E delta/H uniform, all other "
      "stresses zero. Errors are max over elements, relative to E delta/H.\n")
    w("| element | nodes | sigma_zz | sigma_xx, sigma_yy | shear | force | pressure | penetration [m] |")
    w("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for order in (1, 2):
        r = patch_test(order)
        check(patch_check(order, r))
        w(f"| {element_of_order(order).name} | {r['nodes']} | {r['szz']:.1e} | {r['sxx_syy']:.1e} | "
          f"{r['shear']:.1e} | {r['force']:.1e} | {r['pressure']:.1e} | {r['penetration']:.1e} |")
    w("")

    # ---------------------------------------------------------------- Hertz
    tet10 = dict(fine=0.002, coarse=0.015, zone=0.014)
    tet4 = dict(fine=0.0007, coarse=0.005, zone=0.02)
    if quick:
        cases = [HertzCase("plane", 2, 0.3, **tet10)]
        ds = (1e-3,)
    else:
        cases = [HertzCase(t, o, nu, **(tet10 if o == 2 else tet4))
                 for t in ("plane", "sphere") for o, nu in ((2, 0.3), (2, 0.49), (1, 0.3), (1, 0.49))]
        ds = DS
    # tet4 at nu = 0.49 (locking comparison only) at d = 1 mm, to keep the run short
    results = [run_hertz(c, (1e-3,) if (c.order == 1 and c.nu > 0.45) else ds) for c in cases]
    for r in results:
        check(hertz_check(r))
    w("## Hertz contact\n")
    w(HERTZ_NOTES)
    w("### Body compliance c on the reference mesh and its convergence\n")
    w("c = (a^2/R - u_pole)/F at d = 1 mm from the traction solve (no contact), flat face "
      "held in z. Last column: the Boussinesq half-space compliance below depth R, "
      "(1+nu)(3-2nu)/(2 pi E R), an order-of-magnitude bound only (the hemisphere's free "
      "curved side is not a half-space cut at z = R). The contact runs use the 1.5 mm "
      "tet10 mesh (bold); the change from 2 mm to 1.5 mm shows what the reference's own "
      "discretization error is worth in force.\n")
    comp_meshes = [(2, 0.003, 0.015, 0.014), (2, 0.002, 0.012, 0.014), COMPLIANCE_MESH]
    comp_rows = [(0.3, 0.05), (0.49, 0.05), (0.3, 0.025), (0.49, 0.025)]
    if quick:
        comp_rows = comp_rows[:1]
        comp_meshes = comp_meshes[1:]
    w("| nu | R_eff [mm] | " + " | ".join(f"c, tet10 h_c={m[1] * 1e3:g} mm [m/N]" for m in comp_meshes)
      + " | force change of F_ref, 2 -> 1.5 mm | Boussinesq below R [m/N] |")
    w("| --- | --- |" + " --- |" * len(comp_meshes) + " --- | --- |")
    for nu, R in comp_rows:
        cs = [float(reference_compliance(nu, R, (1e-3,), m)[0]) for m in comp_meshes]
        F2 = corrected_force(1e-3, R, E_MOD, nu, cs[-2]) if len(cs) > 1 else float("nan")
        F1 = corrected_force(1e-3, R, E_MOD, nu, cs[-1])
        cells = [f"{c:.3e}" for c in cs]
        cells[-1] = f"**{cells[-1]}**"
        w(f"| {nu:g} | {R * 1e3:g} | " + " | ".join(cells) + f" | {F1 / F2 - 1:+.2%} | "
          f"{boussinesq_compliance(nu):.2e} |")
    w("")
    w("### Results\n")
    w("a_FE = sqrt(A/pi), A the area of source surface triangles in contact (tet4: all "
      "three nodes active; tet10: all three mid-edge nodes active). a_fit, p0_fit: Hertz profile p0 sqrt(1 - r^2/a^2) fitted to the active "
      "nodal pressures (least squares of p^2 against r^2, nodes with r < 0.8 r_max). "
      "*F vs F(a_fit)* compares F_FE with 4 E* a_fit^3/(3R) and *p0 vs a_fit* p0_fit with "
      "2 E* a_fit/(pi R): both free of the far-field approach, so no body correction "
      "enters, but a^3 makes the first sensitive to the radius fit (a few elements across "
      "the contact on the 2 mm tet10 meshes). h_c: element size of the refined zone. frozen: "
      "nodes the ping-pong guard froze; relaxed: solves accepted by the relaxed "
      "faceted-target criterion (see below).\n")
    w("| case | nodes | d [mm] | F_FE [N] | F_Hertz [N] | raw err | F_H+body [N] | err vs Hertz+body | F_ref [N] | **err vs ref** | a_FE [mm] | sqrt(Rd) [mm] | a err / h_c | a_fit [mm] | F vs F(a_fit) | p0 vs a_fit | max pen. [m] | min active p [Pa] | AS iters | frozen | relaxed | time [s] |")
    w("| --- " * 22 + "|")
    Es = lambda nu: E_MOD / (1 - nu ** 2)  # noqa: E731
    for r in results:
        c = r.case
        for k, d in enumerate(r.d):
            Fh = float(hertz_force(d, c.R, E_MOD, c.nu))
            Fr = r.f_ref(k)
            Fb = r.f_body(k)
            a = np.sqrt(c.R * d)
            af = r.a_fit[k]
            Fa = 4 * Es(c.nu) * af ** 3 / (3 * c.R)
            p0a = 2 * Es(c.nu) * af / (np.pi * c.R)
            w(f"| {c.label} | {r.nodes} | {d * 1e3:g} | {r.force[k]:.1f} | {Fh:.1f} | "
              f"{r.force[k] / Fh - 1:+.1%} | {Fb:.1f} | {r.force[k] / Fb - 1:+.1%} | "
              f"{Fr:.1f} | **{r.force[k] / Fr - 1:+.1%}** | "
              f"{r.radius[k] * 1e3:.2f} | {a * 1e3:.2f} | {(r.radius[k] - a) / c.fine:+.2f} | "
              f"{af * 1e3:.2f} | {r.force[k] / Fa - 1:+.1%} | {r.p0_fit[k] / p0a - 1:+.1%} | "
              f"{r.penetration:.1e} | {r.max_pull:.3g} | {r.iterations} | {r.frozen} | "
              f"{r.relaxed} | {r.seconds:.0f} |" if k == 0 else
              f"| {c.label} | {r.nodes} | {d * 1e3:g} | {r.force[k]:.1f} | {Fh:.1f} | "
              f"{r.force[k] / Fh - 1:+.1%} | {Fb:.1f} | {r.force[k] / Fb - 1:+.1%} | "
              f"{Fr:.1f} | **{r.force[k] / Fr - 1:+.1%}** | "
              f"{r.radius[k] * 1e3:.2f} | {a * 1e3:.2f} | {(r.radius[k] - a) / c.fine:+.2f} | "
              f"{af * 1e3:.2f} | {r.force[k] / Fa - 1:+.1%} | {r.p0_fit[k] / p0a - 1:+.1%} | "
              f"| | | | | |")
    w("")
    w("Per case, max pen., min active p, AS iters (summed over the d), frozen, relaxed and "
      "time are given on the first row. Acceptance (d = 1 mm): |err vs ref| <= 3 % "
      "for tet10 at nu = 0.3 and 0.49, <= 5 % for tet4 at nu = 0.3, on both targets; "
      "|a err| <= 1 h_c; max pen. <= 1e-6 h; min active p >= 0. tet4 at nu = 0.49 is "
      "shown for the locking comparison only.\n")
    # figures
    fig, ax = plt.subplots(1, 2, figsize=(12, 5))
    for r in results:
        c = r.case
        Fr = np.array([r.f_ref(k) for k in range(len(r.d))])
        ax[0].plot(Fr, r.force, "o-", label=c.label)
        ax[1].plot(np.sqrt(c.R * r.d) * 1e3, r.radius * 1e3, "o-", label=c.label)
    m = max(float(np.nanmax([r.force.max() for r in results])) * 1.1, 1.0)
    ax[0].plot([0, m], [0, m], "k--", label="F_FE = F_ref")
    ax[0].set_xlabel("reference F_ref: Hertz + body compliance + coupling [N]")
    ax[0].set_ylabel("FE contact force F_FE [N]")
    ax[0].set_title("force (raw Hertz comparison: table)")
    ax[1].plot([0, 11], [0, 11], "k--", label="a = sqrt(R d)")
    ax[1].set_xlabel("Hertz contact radius sqrt(R d) [mm]")
    ax[1].set_ylabel("FE contact radius sqrt(A/pi) [mm]")
    ax[1].set_title("contact radius")
    for a_ in ax:
        a_.grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(figs / "hertz_force_radius.png", dpi=110)
    plt.close(fig)
    w("![force and contact radius](validation/hertz_force_radius.png)\n")

    show = [r for r in results if r.case.order == 2][:4] if not quick else results
    ncol = min(2, len(show))
    nrow = (len(show) + ncol - 1) // ncol
    fig, axs = plt.subplots(nrow, ncol, figsize=(6 * ncol, 4 * nrow), squeeze=False)
    for ax_, r in zip(axs.ravel(), show, strict=False):
        c = r.case
        k = int(np.argmin(np.abs(r.d - 1e-3)))
        d = r.d[k]
        a = np.sqrt(c.R * d)
        Fr = r.f_ref(k)
        rr, p = r.pressure_r[k]
        ax_.plot(rr * 1e3, p / 1e6, ".", label="FE active nodes")
        x = np.linspace(0, a, 200)
        p0 = 3 * Fr / (2 * np.pi * a ** 2)
        ax_.plot(x * 1e3, p0 * np.sqrt(1 - x ** 2 / a ** 2) / 1e6, "k-",
                 label="Hertz, p0 = 3 F_ref/(2 pi a^2), a = sqrt(Rd)")
        af, pf = r.a_fit[k], r.p0_fit[k]
        if np.isfinite(af):
            x = np.linspace(0, af, 200)
            ax_.plot(x * 1e3, pf * np.sqrt(1 - x ** 2 / af ** 2) / 1e6, "g:",
                     label="fit p0_fit sqrt(1 - r^2/a_fit^2)")
        ax_.set_title(f"{c.label}, d = {d * 1e3:g} mm", fontsize=9)
        ax_.set_xlabel("radius r from the pole [mm]")
        ax_.set_ylabel("contact pressure [MPa]")
        ax_.grid(alpha=0.3)
        ax_.legend(fontsize=7)
    for ax_ in axs.ravel()[len(show):]:
        ax_.set_visible(False)
    fig.tight_layout()
    fig.savefig(figs / "hertz_pressure.png", dpi=110)
    plt.close(fig)
    w("Pressure profiles at d = 1 mm (tet10 cases):\n")
    w("![pressure profile](validation/hertz_pressure.png)\n")

    # ---------------------------------------------------------------- Poisson sweep
    if not quick:
        w("## Poisson's ratio sweep: the coupling term (tet10, h_c = 2 mm, d = 1 mm)\n")
        w("The coupling correction is zero at nu = 0.5 and grows as (1 - 2 nu)/(1 - nu). If "
          "it is the cause of the nu dependence seen against Hertz + body, the error against "
          "the full reference must stay flat across nu while the error against Hertz + body "
          "follows k. Same meshes and body-compliance reference mesh as above.\n")
        w("| target | nu | F_FE [N] | F_Hertz [N] | F_H+body [N] | err vs Hertz+body | "
          "coupling (1+k)^1.5 - 1 | F_ref [N] | err vs ref |")
        w("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        done = {(r.case.target, r.case.nu): r for r in results
                if r.case.order == 2 and 1e-3 in r.d}
        err_body: dict[float, list[float]] = {}
        err_ref: dict[float, list[float]] = {}
        for tgt in ("plane", "sphere"):
            for nu in (0.0, 0.15, 0.3, 0.4, 0.49):
                r = done.get((tgt, nu)) or run_hertz(HertzCase(tgt, 2, nu, **tet10), (1e-3,))
                k = int(np.flatnonzero(r.d == 1e-3)[0])
                Fh = float(hertz_force(1e-3, r.case.R, E_MOD, nu))
                Fb, Fr, F = r.f_body(k), r.f_ref(k), r.force[k]
                kap = float(coupling_factor(1e-3 + r.compliance[k] * Fr, r.case.R, nu)) - 1
                w(f"| {tgt} | {nu:g} | {F:.1f} | {Fh:.1f} | {Fb:.1f} | {F / Fb - 1:+.2%} | "
                  f"{kap:+.2%} | {Fr:.1f} | {F / Fr - 1:+.2%} |")
                err_body.setdefault(nu, []).append(F / Fb - 1)
                err_ref.setdefault(nu, []).append(F / Fr - 1)

        def worst(errs, nus):
            return max(abs(e) for nu in nus for e in errs[nu])

        w(f"\nThe coupling takes the nu = 0.3 errors (both targets) from "
          f"{min(err_body[0.3]):+.1%} and {max(err_body[0.3]):+.1%} against Hertz + body to "
          f"{min(err_ref[0.3]):+.2%} and {max(err_ref[0.3]):+.2%}, and leaves nu = 0.3-0.49 "
          f"within {worst(err_ref, (0.3, 0.4, 0.49)):.1%} and nu = 0.15 within "
          f"{worst(err_ref, (0.15,)):.1%}. At nu = 0, where the coupling is largest "
          f"(4.5-6.4 %), {min(err_ref[0.0]):+.1%} to {max(err_ref[0.0]):+.1%} remain: the "
          "next, second-order terms of the same expansion are of order k^2 and (a/R)^2, "
          "and the body compliance c is negative there (the hemisphere is more compliant "
          "than the half-space), a regime the traction reference was not built for.\n")

    # ---------------------------------------------------------------- convergence
    if not quick:
        w("## Convergence (plane, tet10, nu = 0.3, d = 1 mm)\n")
        # five meshes; Richardson on the three finest (size ratio 1.5; 2 mm is the
        # acceptance mesh)
        sizes = (0.006, 0.0042, 0.003, 0.002, 0.00133)
        main = [r for r in results if (r.case.target, r.case.order, r.case.nu) ==
                ("plane", 2, 0.3) and r.case.fine == 0.002 and 1e-3 in r.d]
        done_plane_2mm = (float(main[0].force[int(np.flatnonzero(main[0].d == 1e-3)[0])])
                          if main else None)
        conv = [run_hertz(HertzCase("plane", 2, 0.3, fine=s, coarse=0.015, zone=0.014), (1e-3,))
                for s in sizes]
        F = np.array([c.force[0] for c in conv])
        AF = np.array([c.a_fit[0] for c in conv])
        hs = np.array(sizes)
        Fr = conv[-1].f_ref(0)
        w("| h_c [mm] | nodes | F [N] | err vs ref | a_FE [mm] | a_fit [mm] |")
        w("| --- | --- | --- | --- | --- | --- |")
        for s, c in zip(sizes, conv, strict=True):
            w(f"| {s * 1e3:g} | {c.nodes} | {c.force[0]:.2f} | {c.force[0] / Fr - 1:+.2%} | "
              f"{c.radius[0] * 1e3:.3f} | {c.a_fit[0] * 1e3:.3f} |")

        def richardson(v, h):
            """(q, extrapolated value) from three levels of constant size ratio; nan
            when the differences change sign or do not shrink (no asymptotic order)."""
            e1, e2 = v[0] - v[1], v[1] - v[2]
            if e1 * e2 <= 0 or abs(e2) >= abs(e1):
                return float("nan"), float("nan")
            q = np.log(abs(e1 / e2)) / np.log(h[0] / h[1])
            return q, float(v[2] - e2 / ((h[1] / h[2]) ** q - 1))

        qF, FF = richardson(F[-3:], hs[-3:])
        qA, AA = richardson(AF[-3:], hs[-3:])
        Fh = float(hertz_force(1e-3, 0.05, E_MOD, 0.3))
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
        w(f"\nRichardson on the three finest meshes (size ratio {hs[-3] / hs[-2]:.3g}): "
          f"{est}; {radius} (sqrt(Rd) = {np.sqrt(0.05e-3) * 1e3:.3f} mm; the coupling "
          "widens the contact by ~1 % at nu = 0.3). References: Hertz "
          f"{Fh:.1f} N, Hertz+body {conv[-1].f_body(0):.1f} N, Hertz+body+coupling "
          f"{Fr:.1f} N. On the three finest meshes the force spans {spread:.2%} and stays "
          f"within {np.abs(F[-3:] / Fr - 1).max():.2%} of the reference. The coarse meshes "
          "(6, 4.2 mm) are outside the asymptotic range: a_FE, the area of fully active "
          "triangles, moves by whole element rows there. Pressing the 2 mm mesh to 1 mm in "
          f"one step (this table, {F[-2]:.3f} N) or through 0.25 and 0.5 mm (the results "
          f"table, {done_plane_2mm:.3f} N) differs by "
          f"{abs(F[-2] - done_plane_2mm) / Fr:.1e} relative: the discrete Signorini "
          "solution does not depend on the load path (with the ping-pong guard at 4 flips "
          "it froze nodes that would have settled, and the two differed by 0.24 %).\n"
          if done_plane_2mm is not None else
          f"\nObserved order (Richardson on the three finest meshes): force q = {qF:.2f}, "
          f"extrapolated F = {FF:.2f} N; reference {Fr:.1f} N.\n")
        fig, ax = plt.subplots(figsize=(6, 4.5))
        ax.plot(hs * 1e3, F, "o-", label="F_FE (tet10)")
        ax.axhline(Fh, color="k", ls="--", label="Hertz (half-space)")
        ax.axhline(conv[-1].f_body(0), color="0.5", ls=":", label="Hertz + body compliance")
        ax.axhline(Fr, color="g", ls=":", label="reference: Hertz + body + coupling")
        ax.set_xlabel("element size near the contact h_c [mm]")
        ax.set_ylabel("contact force at d = 1 mm [N]")
        ax.set_title("plane, tet10, nu = 0.3")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(figs / "convergence.png", dpi=110)
        plt.close(fig)
        w("![convergence](validation/convergence.png)\n")

    # ---------------------------------------------------------------- paper vs frictionless
    w("## The paper's scheme vs frictionless: two balls\n")
    size, steps = (0.015, 8) if quick else (0.01, 25)
    with tempfile.TemporaryDirectory() as tmp:
        tb = _two_balls(Path(tmp), size, steps)
    check(two_balls_check(tb, steps))
    w(f"examples/two_balls.toml with Gmsh size {size * 1e3:g} mm, {steps} steps, "
      "E = 5e7 Pa, nu = 0.49, tet4; only `run.formulation` differs.\n")
    w("| t [s] | paper F_x [N] | frictionless F_x [N] | paper contact nodes | frictionless contact nodes |")
    w("| --- | --- | --- | --- | --- |")
    hp, hf = tb["paper"], tb["frictionless"]
    for k in range(len(hp)):
        if (k + 1) % max(1, steps // 5) == 0 or k == len(hp) - 1:
            w(f"| {hp['time'][k]:g} | {hp['force_x'][k]:.1f} | {hf['force_x'][k]:.1f} | "
              f"{int(hp['contact_nodes'][k])} | {int(hf['contact_nodes'][k])} |")
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(hp["time"], np.abs(hp["force_x"]), "o-", label="paper")
    ax[0].plot(hf["time"], np.abs(hf["force_x"]), "s-", label="frictionless")
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("|F_x| [N]")
    ax[0].legend()
    ax[1].plot(hp["time"], hp["contact_nodes"], "o-", label="paper")
    ax[1].plot(hf["time"], hf["contact_nodes"], "s-", label="frictionless")
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("contact nodes")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(figs / "two_balls.png", dpi=110)
    plt.close(fig)
    _plot_sections(figs / "two_balls_sections.png", tb, float(hp["time"][-1]))
    w("\n![two balls](validation/two_balls.png)\n")
    w("![two balls, sections](validation/two_balls_sections.png)\n")
    w("Within each step the paper's scheme holds every collision node at its projection "
      "on the target with all three components (the node sticks: no tangential sliding "
      "in that step, and no release by the sign of its force; a node leaves the contact "
      "only when the next trial move no longer puts it inside the target), "
      "re-assembles K on the moved coordinates and adds force and stress increments "
      "step by step (so the answer depends on the step history). The frictionless "
      "formulation solves one small-strain problem per time in total displacements, "
      "constrains only the normal component (nodes slide and may separate) and releases "
      "nodes whose pressure would pull. Sticking adds tangential stiffness, so the paper's "
      "force is the larger for the same approach.\n")
    w(f"\nTotal validation time: {time.perf_counter() - t0:.0f} s.\n")
    path = out_dir / "validation.md"
    path.write_text("\n".join(L))
    return ValidationReport(path, checks)
