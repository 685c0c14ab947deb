"""The validation cases: each runs and returns a typed record of its measured numbers.

Nothing here writes or formats: ``tetcontact.validation.render`` turns the records into
``validation.md`` and its figures, ``tetcontact.validation.checks`` judges them, and
``tetcontact.validation.report.run_validation`` runs the suite. The references
(Hertz, Hertz + body compliance, Hertz + body + coupling) are computed here, beside the
FE numbers they are compared with, so that a record holds everything its table shows.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import meshio
import numpy as np

from tetcontact.elements import element_of_order
from tetcontact.validation.example import two_balls_scenario
from tetcontact.validation.hertz import (
    COMPLIANCE_MESH,
    E_MOD,
    HertzCase,
    HertzResult,
    boussinesq_compliance,
    corrected_force,
    coupling_factor,
    hertz_force,
    patch_test,
    reference_compliance,
    run_hertz,
)

__all__ = ["DS", "TET10_MESH", "TET4_MESH", "PatchResult", "HertzRow", "HertzOutcome",
           "ComplianceRow", "ComplianceStudy", "PoissonRow", "ConvergenceStudy",
           "TwoBallsRun", "TwoBallsComparison", "run_patch_test", "hertz_cases",
           "run_hertz_outcome", "compliance_study", "poisson_sweep", "convergence_study",
           "richardson", "two_balls_comparison", "TWO_BALLS_QUICK", "TWO_BALLS_FULL",
           "ValidationData"]

DS = (0.25e-3, 0.5e-3, 1e-3, 2e-3)  # approaches of the full Hertz runs [m]
# contact meshes of the acceptance: tet10 2 mm within 14 mm of the pole; tet4 0.7 mm
# within 20 mm and 5 mm in the bulk (linear tets need a fine contact zone and bulk)
TET10_MESH = {"fine": 0.002, "coarse": 0.015, "zone": 0.014}
TET4_MESH = {"fine": 0.0007, "coarse": 0.005, "zone": 0.02}
POISSON_NUS = (0.0, 0.15, 0.3, 0.4, 0.49)
# convergence meshes: Richardson on the three finest (size ratio 1.5; 2 mm is the
# acceptance mesh)
CONVERGENCE_SIZES = (0.006, 0.0042, 0.003, 0.002, 0.00133)
TWO_BALLS_QUICK = (0.015, 8)  # (Gmsh size [m], steps)
TWO_BALLS_FULL = (0.01, 25)


def _e_star(nu: float) -> float:
    return E_MOD / (1 - nu ** 2)


# --------------------------------------------------------------------------- patch test


@dataclass(frozen=True)
class PatchResult:
    """The contact patch test of one element: largest errors over the elements, relative
    to E delta/H [-], and the largest penetration [m]."""

    order: int
    element: str
    nodes: int
    szz: float
    sxx_syy: float
    shear: float
    force: float
    pressure: float
    penetration: float


def run_patch_test(order: int) -> PatchResult:
    """``hertz.patch_test(order)`` as a record."""
    r = patch_test(order)
    return PatchResult(order, element_of_order(order).name, int(r["nodes"]), r["szz"],
                       r["sxx_syy"], r["shear"], r["force"], r["pressure"], r["penetration"])


# --------------------------------------------------------------------------- Hertz


@dataclass(frozen=True)
class HertzRow:
    """One approach d of one Hertz case: the FE numbers and their references."""

    d: float  # driven approach [m]
    force: float  # F_FE [N]
    f_hertz: float  # Hertz [N]
    f_body: float  # Hertz + body compliance [N]
    f_ref: float  # Hertz + body compliance + coupling [N]
    radius: float  # a_FE = sqrt(A / pi) [m]
    radius_hertz: float  # sqrt(R d) [m]
    a_fit: float  # radius of the fitted Hertz profile [m]
    f_of_a_fit: float  # 4 E* a_fit^3 / (3 R) [N]
    p0_fit: float  # peak of the fitted profile [Pa]
    p0_of_a_fit: float  # 2 E* a_fit / (pi R) [Pa]


@dataclass(frozen=True)
class HertzOutcome:
    """A Hertz case run (``result``: forces, radii, pressures per d) and its table rows."""

    result: HertzResult
    rows: tuple[HertzRow, ...]


def run_hertz_outcome(case: HertzCase, ds) -> HertzOutcome:
    """Run ``case`` at each approach of ``ds`` [m] and compute its references."""
    r = run_hertz(case, ds)
    rows = []
    for k, d in enumerate(r.d):
        af = r.a_fit[k]  # NumPy scalar arithmetic, as the table has always been computed
        rows.append(HertzRow(
            d=float(d), force=float(r.force[k]),
            f_hertz=float(hertz_force(d, case.R, E_MOD, case.nu)), f_body=r.f_body(k),
            f_ref=r.f_ref(k), radius=float(r.radius[k]),
            radius_hertz=float(np.sqrt(case.R * d)), a_fit=float(af),
            f_of_a_fit=float(4 * _e_star(case.nu) * af ** 3 / (3 * case.R)),
            p0_fit=float(r.p0_fit[k]),
            p0_of_a_fit=float(2 * _e_star(case.nu) * af / (np.pi * case.R))))
    return HertzOutcome(r, tuple(rows))


def hertz_cases(quick: bool) -> list[tuple[HertzCase, tuple[float, ...]]]:
    """The Hertz cases of the suite and their approaches [m]: quick, the tet10 plane at
    nu = 0.3 and d = 1 mm; full, plane and sphere x (tet10, tet4) x nu (0.3, 0.49) at the
    four ``DS`` (tet4 at nu = 0.49, shown for locking only, at d = 1 mm)."""
    if quick:
        return [(HertzCase("plane", 2, 0.3, **TET10_MESH), (1e-3,))]
    cases = [HertzCase(t, o, nu, **(TET10_MESH if o == 2 else TET4_MESH))
             for t in ("plane", "sphere") for o, nu in ((2, 0.3), (2, 0.49), (1, 0.3), (1, 0.49))]
    return [(c, (1e-3,) if (c.order == 1 and c.nu > 0.45) else DS) for c in cases]


# --------------------------------------------------------------------------- body compliance


@dataclass(frozen=True)
class ComplianceRow:
    """Body compliance c at d = 1 mm for one (nu, R_eff) on each mesh of the study."""

    nu: float
    R: float  # effective radius [m]
    compliance: tuple[float, ...]  # c per mesh [m/N], the reference mesh last
    force_previous: float  # Hertz + body with c of the next-to-last mesh [N] (nan if none)
    force_reference: float  # Hertz + body with c of the reference mesh [N]
    boussinesq: float  # half-space compliance below depth R [m/N]

    @property
    def force_change(self) -> float:
        """Relative change of the corrected force from the next-to-last mesh [-]."""
        return self.force_reference / self.force_previous - 1


@dataclass(frozen=True)
class ComplianceStudy:
    """c on tet10 meshes of element sizes ``mesh_sizes`` [m] (the reference mesh last)."""

    mesh_sizes: tuple[float, ...]
    rows: tuple[ComplianceRow, ...]


def compliance_study(quick: bool) -> ComplianceStudy:
    """c at d = 1 mm for nu 0.3 and 0.49 on the plane (R = 50 mm) and the sphere (25 mm)
    on three tet10 meshes (quick: nu = 0.3 on the plane, the two finest meshes)."""
    meshes = [(2, 0.003, 0.015, 0.014), (2, 0.002, 0.012, 0.014), COMPLIANCE_MESH]
    combos = [(0.3, 0.05), (0.49, 0.05), (0.3, 0.025), (0.49, 0.025)]
    if quick:
        combos, meshes = combos[:1], meshes[1:]
    rows = []
    for nu, R in combos:
        cs = [float(reference_compliance(nu, R, (1e-3,), m)[0]) for m in meshes]
        f2 = corrected_force(1e-3, R, E_MOD, nu, cs[-2]) if len(cs) > 1 else float("nan")
        f1 = corrected_force(1e-3, R, E_MOD, nu, cs[-1])
        rows.append(ComplianceRow(nu, R, tuple(cs), f2, f1, boussinesq_compliance(nu)))
    return ComplianceStudy(tuple(m[1] for m in meshes), tuple(rows))


# --------------------------------------------------------------------------- Poisson sweep


@dataclass(frozen=True)
class PoissonRow:
    """tet10, h_c = 2 mm, d = 1 mm on one target at one nu."""

    target: str
    nu: float
    force: float  # F_FE [N]
    f_hertz: float
    f_body: float
    coupling: float  # (1 + k)^1.5 - 1 at the local approach of F_ref [-]
    f_ref: float

    @property
    def err_body(self) -> float:
        return self.force / self.f_body - 1

    @property
    def err_ref(self) -> float:
        return self.force / self.f_ref - 1


def poisson_sweep(done: list[HertzOutcome]) -> list[PoissonRow]:
    """Both targets at each of ``POISSON_NUS``; a case already in ``done`` (tet10 with
    d = 1 mm) is reused, the others run at d = 1 mm."""
    have = {(o.result.case.target, o.result.case.nu): o.result for o in done
            if o.result.case.order == 2 and 1e-3 in o.result.d}
    rows = []
    for tgt in ("plane", "sphere"):
        for nu in POISSON_NUS:
            r = have.get((tgt, nu)) or run_hertz(HertzCase(tgt, 2, nu, **TET10_MESH), (1e-3,))
            k = int(np.flatnonzero(r.d == 1e-3)[0])
            fr = r.f_ref(k)
            kap = float(coupling_factor(1e-3 + r.compliance[k] * fr, r.case.R, nu)) - 1
            rows.append(PoissonRow(tgt, nu, float(r.force[k]),
                                   float(hertz_force(1e-3, r.case.R, E_MOD, nu)), r.f_body(k),
                                   kap, fr))
    return rows


# --------------------------------------------------------------------------- convergence


def richardson(v, h) -> tuple[float, float]:
    """(q, extrapolated value) from three levels ``v`` on sizes ``h`` of constant ratio;
    nan when the differences change sign or do not shrink (no asymptotic order)."""
    e1, e2 = v[0] - v[1], v[1] - v[2]
    if e1 * e2 <= 0 or abs(e2) >= abs(e1):
        return float("nan"), float("nan")
    q = np.log(abs(e1 / e2)) / np.log(h[0] / h[1])
    return q, float(v[2] - e2 / ((h[1] / h[2]) ** q - 1))


@dataclass(frozen=True)
class ConvergenceStudy:
    """Plane, tet10, nu = 0.3, d = 1 mm on meshes of sizes ``sizes`` [m] (pressed in one
    step); references from the finest mesh's body compliance."""

    sizes: np.ndarray  # h_c (s,) [m]
    nodes: np.ndarray  # (s,)
    force: np.ndarray  # (s,) [N]
    radius: np.ndarray  # a_FE (s,) [m]
    a_fit: np.ndarray  # (s,) [m]
    f_hertz: float
    f_body: float
    f_ref: float
    force_order: tuple[float, float]  # Richardson (q, extrapolated F [N]) on the 3 finest
    radius_order: tuple[float, float]  # Richardson (q, extrapolated a_fit [m])
    path_force: float | None = None  # the 2 mm mesh pressed through all DS [N], if run
    meshes: list[HertzResult] = field(default_factory=list, repr=False)


def convergence_study(done: list[HertzOutcome]) -> ConvergenceStudy:
    """The five ``CONVERGENCE_SIZES`` meshes, and the 2 mm case of ``done`` (pressed
    through the ``DS``) for the load-path comparison."""
    main = [o.result for o in done if (o.result.case.target, o.result.case.order,
                                       o.result.case.nu) == ("plane", 2, 0.3)
            and o.result.case.fine == 0.002 and 1e-3 in o.result.d]
    path_force = (float(main[0].force[int(np.flatnonzero(main[0].d == 1e-3)[0])])
                  if main else None)
    conv = [run_hertz(HertzCase("plane", 2, 0.3, fine=s, coarse=0.015, zone=0.014), (1e-3,))
            for s in CONVERGENCE_SIZES]
    F = np.array([c.force[0] for c in conv])
    AF = np.array([c.a_fit[0] for c in conv])
    hs = np.array(CONVERGENCE_SIZES)
    return ConvergenceStudy(
        sizes=hs, nodes=np.array([c.nodes for c in conv]), force=F,
        radius=np.array([c.radius[0] for c in conv]), a_fit=AF,
        f_hertz=float(hertz_force(1e-3, 0.05, E_MOD, 0.3)), f_body=conv[-1].f_body(0),
        f_ref=conv[-1].f_ref(0), force_order=richardson(F[-3:], hs[-3:]),
        radius_order=richardson(AF[-3:], hs[-3:]), path_force=path_force, meshes=conv)


# --------------------------------------------------------------------------- two balls


@dataclass(frozen=True)
class TwoBallsRun:
    """One formulation's run of the two-balls example."""

    formulation: str
    history: np.ndarray  # history.csv as a structured array (one row per step)
    summary: dict  # summary.json
    points: np.ndarray  # final source coordinates (n, 3) [m]
    tets: np.ndarray  # source cells (m, 4)
    von_mises: np.ndarray  # final von Mises per cell (m,) [Pa]


@dataclass(frozen=True)
class TwoBallsComparison:
    """The two-balls example with Gmsh size ``size`` [m] and ``steps`` steps, run with
    the paper's scheme and with the frictionless formulation."""

    size: float
    steps: int
    paper: TwoBallsRun
    frictionless: TwoBallsRun
    target_points: np.ndarray  # (n, 3) [m]
    target_tets: np.ndarray  # (m, 4)


def two_balls_comparison(size: float, steps: int, data: dict | None = None
                         ) -> TwoBallsComparison:
    """Run the packaged two-balls example (or the document ``data``) with both
    formulations, in a temporary folder.

    Raises:
        InputError: the example lacks a key the edit sets (``example.two_balls_scenario``).
    """
    from tetcontact.stepping.run import run_scenario

    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for form in ("paper", "frictionless"):
            scenario = two_balls_scenario(size, steps, form, data)
            res = run_scenario(scenario, work / form, overwrite=True, quiet=True)
            h = np.genfromtxt(work / form / "history.csv", delimiter=",", names=True)
            last = meshio.read(work / form / f"source_{steps:04d}.vtu")
            deformed = last.points + last.point_data["displacement"]  # VTU: reference
            runs[form] = TwoBallsRun(form, h, res.summary, deformed,
                                     last.cells_dict["tetra"], last.cell_data["von_mises"][0])
        tgt = meshio.read(work / "paper" / "target.vtu")
    return TwoBallsComparison(size, steps, runs["paper"], runs["frictionless"], tgt.points,
                              tgt.cells_dict["tetra"])


# --------------------------------------------------------------------------- the suite


@dataclass(frozen=True)
class ValidationData:
    """Every record of one validation run (``poisson``, ``convergence``: full mode only)."""

    quick: bool
    patch: tuple[PatchResult, ...]
    hertz: tuple[HertzOutcome, ...]
    compliance: ComplianceStudy
    two_balls: TwoBallsComparison
    poisson: tuple[PoissonRow, ...] | None = None
    convergence: ConvergenceStudy | None = None
    seconds: float = 0.0  # wall time of the whole suite [s]
    finite_strain: Any = None  # validation.finite_strain.FiniteStrainStudy
    mortar: Any = None  # validation.mortar_study.MortarStudy
    thermal: Any = None  # validation.thermal_study.ThermalStudy
    rigid: Any = None  # validation.rigid_study.RigidStudy
    punch: Any = None  # validation.punch.PunchStudy
    pairs: Any = None  # validation.pairs_study.PairsStudy
