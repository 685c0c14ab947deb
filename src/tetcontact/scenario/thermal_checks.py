"""The checks of a scenario's thermal keys that need more than one table
(``run.thermal`` against the bodies' and the pairs' keys; docs/scenario.md,
"Thermomechanical contact"). Each refusal is a ``messages.KeyedError`` at its key."""

from __future__ import annotations

from typing import Any

from tetcontact.materials.registry import get_material
from tetcontact.scenario.messages import KeyedError
from tetcontact.scenario.schema import MORTAR, THERMAL_MATERIAL_KEYS

__all__ = ["THERMAL_FORMULATIONS", "check_thermal"]

#: the formulations a thermal run couples to (the steppers with the thermal-force hook;
#: a friction coefficient: the frictional heat, node to surface or mortar)
THERMAL_FORMULATIONS = ("frictionless", "coulomb", MORTAR)


def _given(model, key: str) -> bool:
    return key in model.model_fields_set


def check_thermal(p: Any) -> None:
    """``run.thermal`` and the thermal keys of the document ``p``
    (``scenario.documents.Parts``) agree.

    Without ``run.thermal`` no thermal key may be given (the run would ignore it). With
    it: every deformable body's material has a conductivity (a transient run: a density
    and a heat capacity too); every pair has a conductance; a rigid body of a pair (node
    to surface or mortar) needs its temperature; a finite-strain material's expansion only
    against a rigid body (node to surface).

    Raises:
        KeyedError: at the key of the first problem.
    """
    mode = p.run.thermal
    if mode is None:
        _no_thermal_keys(p)
        return
    kinds = {b.name: b.kind for _, b in p.bodies}
    mortar = any(c.formulation == MORTAR for _, c in p.contacts)
    for key, b in p.bodies:
        if b.kind != "deformable":
            continue
        m = b.material
        if m.conductivity is None:
            raise KeyedError(f"run.thermal = \"{mode}\" needs the heat conduction of body "
                             f"'{b.name}': give its material's conductivity [W/(m K)]",
                             (*key, "material", "conductivity"))
        if mode == "transient":
            for k in ("density", "heat_capacity"):
                if getattr(m, k) is None:
                    unit = "kg/m^3" if k == "density" else "J/(kg K)"
                    raise KeyedError(f"a transient thermal run needs the material's {k} "
                                     f"[{unit}] of body '{b.name}'", (*key, "material", k))
        if ((m.expansion or 0.0) > 0.0 and not get_material(m.model).is_linear
                and mortar):
            raise KeyedError(f"thermal expansion of material model '{m.model}' (finite "
                             "strain, F = F_e F_th) runs against a rigid body only (node to "
                             "surface), not in a mortar pair: give expansion = 0 or a "
                             "linear-elastic material", (*key, "material", "expansion"))
    for key, c in p.contacts:
        if c.formulation not in THERMAL_FORMULATIONS:
            raise KeyedError(f"run.thermal couples to formulation "
                             f"{' or '.join(repr(f) for f in THERMAL_FORMULATIONS)}, not "
                             f"'{c.formulation}'", (*key, "formulation"))
        if c.conductance is None:
            raise KeyedError(f"run.thermal = \"{mode}\" needs the pair's gap conductance: "
                             "give conductance = h [W/(m^2 K)] or { h0, h1 }",
                             (*key, "conductance"))
        rigid = [n for n in c.pair if kinds[n] == "rigid"]
        for n in rigid:
            key_b, b = next((k, b) for k, b in p.bodies if b.name == n)
            if b.temperature is None:
                raise KeyedError(f"run.thermal with a rigid body needs its temperature: give "
                                 f"rigid body '{n}' temperature = T [K] (an isothermal "
                                 "body)", (*key_b, "temperature"))


def _no_thermal_keys(p: Any) -> None:
    why = "is a thermal key: give run.thermal = \"steady\" or \"transient\" (without it the " \
          "run has no temperature field)"
    for key, b in p.bodies:
        if b.kind == "rigid":
            if b.temperature is not None:
                raise KeyedError(f"'temperature' {why}", (*key, "temperature"))
            continue
        for k in THERMAL_MATERIAL_KEYS:
            if getattr(b.material, k) is not None:
                raise KeyedError(f"'{k}' {why}", (*key, "material", k))
        if _given(b, "temperature0"):
            raise KeyedError(f"'temperature0' {why}", (*key, "temperature0"))
        if b.thermal:
            raise KeyedError(f"[[{'.'.join(map(str, key[:1]))}.thermal]] {why}",
                             (*key, "thermal"))
    for key, c in p.contacts:
        for k in ("conductance", "heat_partition"):
            if getattr(c, k) is not None:
                raise KeyedError(f"'{k}' {why}", (*key, k))
