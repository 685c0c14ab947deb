"""The materials by model name (the scenario's ``material.model``).

Nothing registers itself at import: ``_MATERIALS`` below is the whole list, and a new
material is a module of its own plus one line here (docs/architecture.md, "Adding a
material").
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from dataclasses import dataclass

from tetcontact.errors import InputError
from tetcontact.materials.base import MaterialModel

__all__ = [
    "DEFAULT_MATERIAL",
    "MaterialEntry",
    "get_material",
    "make_material",
    "material_names",
    "parameter_set",
]

#: The model of a ``material`` table without a ``model`` key.
DEFAULT_MATERIAL = "linear-elastic"


@dataclass(frozen=True)
class MaterialEntry:
    """One registered material.

    Attributes:
        name: The ``material.model`` value (the class's ``name``).
        module: Module holding the class.
        cls: Name of its ``MaterialModel`` subclass, called with the parameters by key.
    """

    name: str
    module: str
    cls: str

    def material_class(self) -> type[MaterialModel]:
        return getattr(importlib.import_module(self.module), self.cls)


_MATERIALS: dict[str, MaterialEntry] = {e.name: e for e in (
    MaterialEntry("linear-elastic", "tetcontact.materials.linear", "LinearElastic"),
    MaterialEntry("neo-hookean", "tetcontact.materials.neo_hookean", "NeoHookean"),
)}


def parameter_set(cls: type[MaterialModel], keys) -> tuple[tuple[str, ...], str | None]:
    """The parameter set of ``cls`` that the given ``keys`` name: ``(names, None)`` for
    its ``parameter_names``, ``(names, builder)`` for one of its
    ``alternative_parameters`` when the keys hold one of those names and none of the
    main set; the main set otherwise (whose checks then name what is missing)."""
    keys = set(keys)
    if not keys & set(cls.parameter_names):
        for names, builder in cls.alternative_parameters.items():
            if keys & set(names):
                return names, builder
    return cls.parameter_names, None


def material_names() -> tuple[str, ...]:
    """Registered material model names, in registration order."""
    return tuple(_MATERIALS)


def get_material(name: str, where: str = "material.model") -> type[MaterialModel]:
    """The class of the registered material ``name``.

    Raises:
        InputError: no material has that name (one line naming ``where`` and listing the
            registered models).
    """
    entry = _MATERIALS.get(name) if isinstance(name, str) else None
    if entry is None:
        raise InputError(f"unknown material model {name!r}; registered models: "
                         f"{', '.join(_MATERIALS)} ({where})")
    return entry.material_class()


def make_material(spec: Mapping[str, object], where: str = "material") -> MaterialModel:
    """A material from a table such as ``{"model": "linear-elastic", "E": 5e7, "nu": 0.3}``.

    ``model`` is optional (default ``DEFAULT_MATERIAL``); the other keys are the model's
    ``parameter_names``, each a finite number in SI units.

    Args:
        spec: The table (a decoded TOML table or a dict).
        where: Its key, for messages (``"source.material"``).

    Raises:
        InputError: an unknown model, a missing or unknown parameter, a value that is not
            a number, or a value the model refuses; one line naming the key.
    """
    if not isinstance(spec, Mapping):
        raise InputError(f"a material must be a table, got {type(spec).__name__} ({where})")
    cls = get_material(spec.get("model", DEFAULT_MATERIAL), f"{where}.model")
    names, builder = parameter_set(cls, [k for k in spec if k != "model"])
    for key in spec:
        if key != "model" and key not in names:
            raise InputError(f"unknown parameter {key!r} of material model {cls.name!r}; "
                             f"its parameters: {', '.join(names)} ({where}.{key})")
    values = {}
    for key in names:
        if key not in spec:
            raise InputError(f"missing parameter {key!r} of material model {cls.name!r} "
                             f"({where}.{key})")
        v = spec[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"expected a finite number, got {v!r} ({where}.{key})")
        values[key] = float(v)
    if builder is not None:
        try:
            return getattr(cls, builder)(**values)
        except InputError as exc:
            raise InputError(f"{exc} ({where})") from None
    try:
        return cls(**values)
    except InputError as exc:
        raise InputError(f"{exc} ({where})") from None
