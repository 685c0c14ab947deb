"""The registered formulations as the scenario sees them, and what each takes: the one
module of the scenario that asks ``stepping.registry`` (which imports no stepper)."""

from __future__ import annotations

from tetcontact.materials.registry import get_material
from tetcontact.stepping.registry import (
    formulation_names,
    friction_formulation_names,
    get_formulation,
    rigid_pair_formulation_names,
    table_formulation_names,
)

__all__ = ["FORMULATIONS", "FRICTION_FORMULATIONS", "MORTAR", "PAIR_FORMULATIONS",
           "TABLE_FORMULATIONS", "bodies_refusal", "material_refusal", "rigid_refusal"]


#: the formulations of one deformable body against one rigid body ([source]/[target])
FORMULATIONS = rigid_pair_formulation_names()
FRICTION_FORMULATIONS = friction_formulation_names()
TABLE_FORMULATIONS = table_formulation_names()
#: the formulation of every pair of a problem that is not one deformable body against
#: one rigid body (``stepping.mortar_problem``; registered in ``stepping.registry``)
MORTAR = "mortar"
assert MORTAR in formulation_names(), "the mortar formulation is not registered"
#: every formulation a [[contact]] pair may name
PAIR_FORMULATIONS = formulation_names()


def material_refusal(formulation: str, model: str) -> str | None:
    """Why ``formulation`` cannot run material ``model``, or None when it can (the
    registry's rule, ``Formulation.accepts``)."""
    f = get_formulation(formulation)
    return None if f.accepts(get_material(model).is_linear) else f.refusal(model)


def bodies_refusal(formulation: str, bodies: list[str], pairs: list[tuple[str, ...]]
                   ) -> tuple[str, str] | None:
    """Why ``formulation`` cannot take bodies of kinds ``bodies`` joined by pairs of kinds
    ``pairs``: ``(what, reason)``, ``what`` ``"bodies"`` or ``"pairs"`` (the registry's
    rule, ``Formulation.refusal_of``), or None when it can."""
    return get_formulation(formulation).refusal_of(bodies, pairs)


def rigid_refusal(formulation: str, *, moves: bool, rotates: bool,
                  loaded: bool, friction: float = 0.0) -> tuple[str, str] | None:
    """Why ``formulation`` cannot take a rigid body that does this: ``(what, reason)``,
    ``what`` ``"motion"`` or ``"load"`` (the registry's declaration,
    ``Formulation.rigid_refusal``), or None when it can."""
    return get_formulation(formulation).rigid_refusal(
        moves=moves, rotates=rotates, loaded=loaded, friction=friction)
