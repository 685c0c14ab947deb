"""The thermal tables: a body's thermal conditions (``[[bodies.thermal]]``) and a pair's
gap conductance."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any

from pydantic import PlainValidator, model_validator

from tetcontact.scenario.conditions import Selection
from tetcontact.scenario.fields import (
    NonNegative,
    Table,
    ThermalValue,
    check_non_negative,
    to_number,
)
from tetcontact.scenario.messages import KeyedError

__all__ = ["Conductance", "ContactConductance", "Convection", "THERMAL_KINDS", "ThermalCondition"]


class Convection(Table):
    """Convection to a fluid: film coefficient h [W/(m^2 K)] and fluid temperature
    T_inf [K], each a number or a table."""

    h: ThermalValue
    T_inf: ThermalValue


#: the kinds of a ``[[bodies.thermal]]`` entry (exactly one is given)
THERMAL_KINDS = ("temperature", "flux", "convection")


class ThermalCondition(Table):
    """A thermal condition (``[[bodies.thermal]]``) on the boundary faces whose nodes are
    all selected: a temperature [K], a flux into the body [W/m^2] or a convection."""

    select: Selection
    temperature: ThermalValue = None
    flux: ThermalValue = None
    convection: Convection | None = None

    @model_validator(mode="after")
    def _one(self) -> ThermalCondition:
        given = [k for k in THERMAL_KINDS if k in self.model_fields_set]
        if len(given) > 1:
            raise KeyedError(f"{' and '.join(given)} on the same faces: give one of "
                             f"{', '.join(THERMAL_KINDS)} (two entries may hold different "
                             "faces)", (given[1],))
        if not given:
            raise KeyedError(f"a thermal condition needs one of {', '.join(THERMAL_KINDS)}")
        return self


class ContactConductance(Table):
    """A pressure-dependent gap conductance h = h0 + h1 p."""

    h0: NonNegative  # [W/(m^2 K)]
    h1: NonNegative = 0.0  # [W/(m^2 K Pa)]


def _conductance(value: Any) -> tuple[float, float]:
    """``conductance = h`` or ``{ h0, h1 }``: ``(h0, h1)``."""
    if isinstance(value, Mapping):
        c = ContactConductance.model_validate(value)
        return (c.h0, c.h1)
    return (check_non_negative(to_number(value)), 0.0)


Conductance = Annotated[Any, PlainValidator(_conductance)]
