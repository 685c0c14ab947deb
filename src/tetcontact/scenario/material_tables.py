"""A deformable body's ``material`` table: one model per material and parameter set
(``materials.registry``), and its thermal keys."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from pydantic import PrivateAttr, create_model, model_validator

from tetcontact.errors import InputError
from tetcontact.materials.registry import DEFAULT_MATERIAL, get_material, parameter_set
from tetcontact.scenario.fields import (
    E_RANGE,
    MATERIALS,
    NonNegative,
    Number,
    Positive,
    Str,
    Table,
    tagged_union,
)
from tetcontact.scenario.messages import KeyedError

__all__ = ["Material", "MaterialTable", "THERMAL_MATERIAL_KEYS"]



#: a material's thermal keys (any model; docs/scenario.md)
THERMAL_MATERIAL_KEYS = ("conductivity", "density", "heat_capacity", "expansion")


class MaterialTable(Table):
    """A material's parameters (one set of its law's); ``constants`` are its (E [Pa], nu),
    checked against the supported range and the law's own."""

    law: ClassVar[type]
    builder: ClassVar[str | None] = None
    model: Str = DEFAULT_MATERIAL
    # thermal properties, on any material model (run.thermal)
    conductivity: Positive | None = None  # k [W/(m K)]
    density: Positive | None = None  # rho [kg/m^3]
    heat_capacity: Positive | None = None  # c [J/(kg K)]
    expansion: NonNegative | None = None  # alpha [1/K]
    _constants: tuple[float, float] = PrivateAttr()

    @property
    def constants(self) -> tuple[float, float]:
        return self._constants

    @model_validator(mode="after")
    def _checked(self) -> MaterialTable:
        names = [k for k in type(self).model_fields
                 if k != "model" and k not in THERMAL_MATERIAL_KEYS]
        if self.builder is not None:  # e.g. neo-hookean from (mu, kappa): to its (E, nu)
            try:
                built = getattr(self.law, self.builder)(**{k: getattr(self, k) for k in names})
            except InputError as exc:
                # each value is positive: what is left is how they compare, said at the
                # set's last key (neo-hookean: kappa against mu)
                raise KeyedError(str(exc), (names[-1],)) from None
            E, nu = built.E, built.nu
        else:
            E, nu = self.E, self.nu  # type: ignore[attr-defined]
        if E <= 0:
            raise KeyedError(f"Young's modulus must be > 0 Pa, got {E:g}", ("E",))
        if not E_RANGE[0] <= E <= E_RANGE[1]:
            raise KeyedError(f"Young's modulus {E:g} Pa is outside the supported "
                             f"{E_RANGE[0]:g} to {E_RANGE[1]:g} Pa", ("E",))
        if not -1.0 < nu < 0.5:
            raise KeyedError(f"Poisson's ratio must lie in (-1, 0.5), got {nu:g}", ("nu",))
        try:  # the law's own range (neo-hookean: nu >= 0)
            self.law.check_constants(E, nu)
        except InputError as exc:
            raise KeyedError(str(exc), ("nu",)) from None
        self._constants = (E, nu)
        return self


def _material_models() -> dict[str, type[MaterialTable]]:
    """One table model per registered material and parameter set, made from the law's
    ``parameter_names`` and ``alternative_parameters`` (tag -> model)."""
    out: dict[str, type[MaterialTable]] = {}
    for name in MATERIALS:
        law = get_material(name)
        sets = [(law.parameter_names, None), *law.alternative_parameters.items()]
        for params, builder in sets:
            # E and nu are checked together (and after a builder) by MaterialTable
            kinds = {k: Number if k in ("E", "nu") or builder is None else Positive
                     for k in params}
            model = create_model(f"{law.__name__}Table" + (f"_{builder}" if builder else ""),
                                 __base__=MaterialTable,
                                 **{k: (t, ...) for k, t in kinds.items()})
            model.law, model.builder = law, builder
            out[f"model:{name}" + (f":{builder}" if builder else "")] = model
    return out


_MATERIAL_MODELS = _material_models()


def _material_tag(table: Any) -> str | None:
    if not isinstance(table, Mapping):
        return None
    name = table.get("model", DEFAULT_MATERIAL)
    if not (isinstance(name, str) and name in MATERIALS):
        return None
    _, builder = parameter_set(get_material(name), [k for k in table if k != "model"
                                                    and k not in THERMAL_MATERIAL_KEYS])
    return f"model:{name}" + (f":{builder}" if builder else "")


Material = tagged_union(_MATERIAL_MODELS, "model", MATERIALS, _material_tag)
