"""The thermal contact cases of ``tetcontact validate``: records, checks and the report's
section (the cases themselves: ``validation/thermal.py``)."""

from __future__ import annotations

from dataclasses import dataclass

from tetcontact.validation.thermal import (
    BarsResult,
    PressureConductanceResult,
    SeriesResult,
    ThermalStressResult,
    confined_block_thermal_stress,
    pressure_dependent_conductance,
    two_bars_in_contact,
    two_blocks_in_series,
)

__all__ = ["BARS_STUDY", "ThermalStudy", "thermal_checks", "thermal_lines", "thermal_study"]

SERIES_TOL = 1e-8  # heat flow and interface jump of the blocks in series (exact)
CONDUCTANCE_TOL = 1e-8  # pressure-dependent conductance against the closed form
STRESS_TOL = 1e-8  # the confined block's force and stress against E alpha dT (exact)
BARS_TOL = 1e-3  # interface temperature of the finest bars in the quick mode, of |T1 - T2|

# the bars on meshes halved and steps quartered: (size [m], dt [s], steps, compared from)
BARS_STUDY = ((0.003, 0.2, 10, 3), (0.0015, 0.05, 40, 12), (0.00075, 0.0125, 160, 48))


@dataclass(frozen=True)
class ThermalStudy:
    """Every thermal record of one validation run."""

    quick: bool
    series: tuple[SeriesResult, ...]
    bars: tuple[BarsResult, ...]
    conductance: PressureConductanceResult
    stress: ThermalStressResult


def thermal_study(quick: bool) -> ThermalStudy:
    """The blocks in series (tet4, tet10), the bars (two meshes quick, three full), the
    pressure-dependent conductance and the confined block's thermal stress."""
    bars = BARS_STUDY[:2] if quick else BARS_STUDY
    return ThermalStudy(
        quick, tuple(two_blocks_in_series(order=o) for o in (1, 2)),
        tuple(two_bars_in_contact(size=s, dt=dt, steps=n, compare_from=c)
              for s, dt, n, c in bars),
        pressure_dependent_conductance(), confined_block_thermal_stress())


def _series_error(r: SeriesResult) -> float:
    return max(abs(r.heat_flow / r.reference - 1), abs(r.reaction / r.reference - 1),
               abs(r.jump / r.jump_reference - 1))


def thermal_checks(study: ThermalStudy):
    """The ``Check`` list of ``study``."""
    from tetcontact.validation.checks import Check

    out = []
    for r in study.series:
        e = _series_error(r)
        out.append(Check(f"thermal blocks in series {'tet4' if r.order == 1 else 'tet10'}",
                         bool(e <= SERIES_TOL), f"heat flow and jump within {e:.1e} of the "
                         f"closed form (limit {SERIES_TOL:g})"))
    errs = [b.max_error for b in study.bars]
    falling = all(a > 3.0 * b for a, b in zip(errs, errs[1:], strict=False))
    out.append(Check("thermal bars: interface temperature", bool(errs[-1] <= BARS_TOL and falling),
                     "error " + " -> ".join(f"{e:.1e}" for e in errs)
                     + f" of |T1 - T2| (finest within {BARS_TOL:g}, each > 3x the next)"))
    c = study.conductance
    out.append(Check("thermal pressure-dependent conductance",
                     bool(c.max_error <= CONDUCTANCE_TOL and c.heat_flow[0] == 0.0),
                     f"heat flow within {c.max_error:.1e} of h0 + h1 p, none while open"))
    t = study.stress
    out.append(Check("thermal stress of a confined block",
                     bool(t.max_error <= STRESS_TOL and t.contact_nodes > 0),
                     f"floor force and von Mises within {t.max_error:.1e} of E alpha dT "
                     f"(limit {STRESS_TOL:g})"))
    return out


def thermal_lines(study: ThermalStudy) -> list[str]:
    """The report's section of the thermal cases."""
    L = ["## Thermal contact: conduction, gap conductance (`stepping/thermal.py`)\n",
         "Heat conduction in each body and a gap conductance across the contact through the "
         "mortar operators of the pressure (docs/method.md, \"Thermomechanical contact\"; "
         "docs/validation_thermal.md).\n",
         "**Two blocks in series** (10 x 10 mm, heights 10 and 15 mm, k = 50 and 15 W/(m K), "
         "h = 2e4 W/(m^2 K), 400 K below, 300 K above, non-matching meshes of 4 and 5.5 mm): "
         "Q = A (T1 - T2)/(H1/k1 + 1/h + H2/k2), jump q/h; exact (T linear in each block).\n",
         "| element | nodes | Q [W] | Q / closed form - 1 | hot-face heat - 1 | jump / (q/h) - 1 |",
         "| --- | --- | --- | --- | --- | --- |"]
    for r in study.series:
        L.append(f"| {'tet4' if r.order == 1 else 'tet10'} | {r.nodes[0]} + {r.nodes[1]} | "
                 f"{r.heat_flow:.6f} | {r.heat_flow / r.reference - 1:+.1e} | "
                 f"{r.reaction / r.reference - 1:+.1e} | {r.jump / r.jump_reference - 1:+.1e} |")
    b0 = study.bars[0]
    L += ["", "**Two bars brought into contact** (steel-like 400 K against aluminium-like "
          "300 K, 60 mm long, h = 1e9 W/(m^2 K): perfect contact), backward Euler: while the "
          "heat has not reached the far ends the interface stays at "
          f"T_i = (e1 T1 + e2 T2)/(e1 + e2) = {b0.reference:.4f} K, e = sqrt(k rho c). "
          "The first steps (the implicit start-up) are not compared.\n",
          "| size [mm] | dt [s] | compared [s] | max error / (T1 - T2) |",
          "| --- | --- | --- | --- |"]
    for b in study.bars:
        L.append(f"| {b.size * 1e3:g} | {b.dt:g} | {b.times[0]:g} to {b.times[-1]:g} | "
                 f"{b.max_error:.2e} |")
    c = study.conductance
    L += ["", "**Pressure-dependent conductance** (the mortar patch blocks, equal materials, "
          "starting 1.5 mm apart and pressed at 1 mm/s; h = 1e3 + 2e-2 p): the mechanics of "
          "each step, then the heat at its contact state.\n",
          "| step | mean pressure [Pa] | Q [W] | closed form [W] |", "| --- | --- | --- | --- |"]
    for k, (p, q, r) in enumerate(zip(c.pressure, c.heat_flow, c.reference, strict=True)):
        L.append(f"| {k + 1} | {p:.1f} | {q:.6f} | {r:.6f} |")
    L.append(f"\nLargest relative difference {c.max_error:.1e}.\n")
    t = study.stress
    L += ["**A block heated between two walls** (`tetcontact run`, the [source]/[target] "
          "form: 30 x 30 x 20 mm, E = 5e7 Pa, nu = 0.3, alpha = 1.2e-5 1/K, on a rigid floor "
          "at 450 K, its top held in z and at 450 K, two top corners pinned in x/y, the "
          "lateral faces free; T0 = 293.15 K): steady, the block is at 450 K, "
          "sigma_zz = -E alpha dT, the floor's force E alpha dT A.\n",
          "| floor force [N] | E alpha dT A [N] | von Mises [Pa], min / max | E alpha dT [Pa] "
          "| largest relative difference |", "| --- | --- | --- | --- | --- |",
          f"| {t.force:.9g} | {t.reference:.9g} | {t.von_mises.min():.9g} / "
          f"{t.von_mises.max():.9g} | {t.stress_reference:.9g} | {t.max_error:.1e} |", ""]
    return L
