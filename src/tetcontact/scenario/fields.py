"""The scenario's value types and choices: numbers, vectors, names, tables, the base
:class:`Table` (``extra="forbid"``) and :func:`tagged_union` (a discriminated union chosen
by a tag); the choices that come from the registries that define them."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Annotated, Any, Union

from pydantic import AfterValidator, BaseModel, ConfigDict, Discriminator, Field, PlainValidator
from pydantic_core import PydanticCustomError

from tetcontact.elements import ELEMENTS as _ELEMENT_TYPES
from tetcontact.materials.registry import material_names
from tetcontact.mesh.generate import SHAPES as _GENERATORS
from tetcontact.model.load import LoadTable
from tetcontact.model.motion import VelocityProfile
from tetcontact.scenario.messages import KeyedError, short, tagged, type_name
from tetcontact.solve.base import registered_backends

__all__ = ["Bool", "Component", "Direction", "ELEMENTS", "E_RANGE", "Fraction", "Friction", "Int",
           "LoadComponent", "LoadValue", "MATERIALS", "MAX_FRICTION", "MAX_STEPS", "NonNegative",
           "NonZero", "Number", "Positive", "SHAPES", "SOLVERS", "Str", "TET4_MAX_NU",
           "THERMAL_MODES", "Table", "ThermalValue", "Vec3", "as_list", "body_name",
           "check_non_negative", "pair_names", "petsc_names", "petsc_value", "tagged_union",
           "to_number"]


# the choices come from the registries that define them (a new material, solver backend
# or generator is a line there, not here; the formulations: scenario/formulations.py)
MATERIALS = material_names()
ELEMENTS = tuple(n for n, e in _ELEMENT_TYPES.items() if e.dim == 3)  # tet4, tet10
SHAPES = tuple(_GENERATORS)
SOLVERS = ("auto", *registered_backends())
#: Accepted Young's modulus [Pa]: below the softest gels (~10 Pa) to far above diamond
#: (1.2e12 Pa), so that stiffnesses, forces and stresses stay normal float64 numbers.
E_RANGE = (1e-3, 1e15)
# largest Poisson's ratio accepted with tet4 elements (volumetric locking above it)
TET4_MAX_NU = 0.495
#: Largest friction coefficient accepted (mu above 10 is no Coulomb contact anyone meant).
MAX_FRICTION = 10.0
MAX_STEPS = 10**9
#: ``run.thermal``: the heat equation steady or transient (absent: no thermal field)
THERMAL_MODES = ("steady", "transient")
_NAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-")



def _fail(kind: str, message: str) -> PydanticCustomError:
    # braces in user text must not be read as the template's fields
    return PydanticCustomError(kind, message.replace("{", "{{").replace("}", "}}"))


def _is_bool(value: Any) -> bool:
    return isinstance(value, bool) or type(value).__name__ == "bool_"  # numpy.bool_


def to_number(value: Any) -> float:
    # Python callers (parse_scenario) may pass numpy scalars: any real number but a bool
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise _fail("number", f"expected a number, got {type_name(value)}")
    try:
        value = float(value)
    except OverflowError:  # a TOML integer beyond the float range
        value = math.inf
    if not math.isfinite(value):
        raise _fail("finite", f"must be finite, got {value}")
    return value


def _positive(value: float) -> float:
    if value <= 0:
        raise _fail("positive", f"must be > 0, got {value:g}")
    return value


def _integer(value: Any) -> int:
    if _is_bool(value) or not isinstance(value, numbers.Integral):
        raise _fail("integer", f"expected an integer, got {type_name(value)}")
    return int(value)


def _string(value: Any) -> str:
    if not isinstance(value, str):
        raise _fail("string", f"expected a string, got {type_name(value)}")
    return value


def _bool(value: Any) -> bool:
    if not isinstance(value, bool):
        raise _fail("bool", f"expected true or false, got {type_name(value)}")
    return value


def _vec3(value: Any) -> tuple[float, float, float]:
    if type(value).__name__ == "ndarray" and value.ndim == 1:  # from Python callers
        value = value.tolist()
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise _fail("vector", f"expected an array of 3 numbers, got {short(value)}")
    out = []
    for i, v in enumerate(value):
        try:
            out.append(to_number(v))
        except PydanticCustomError as exc:
            raise KeyedError(exc.message(), (i,)) from None
    return tuple(out)  # type: ignore[return-value]


def _nonzero(value: tuple[float, ...]) -> tuple[float, ...]:
    if not any(value):
        raise _fail("zero", "must not be the zero vector")
    return value


def _direction(value: tuple[float, ...]) -> tuple[float, ...]:
    """A vector used only for its direction (normalised later, scaled by its largest
    component): any finite non-zero length, but not only subnormal components."""
    biggest = max(abs(c) for c in value)
    if biggest < 2.2250738585072014e-308:  # the smallest normal float64
        raise _fail("direction", f"too short to give a direction (largest component "
                    f"{biggest:g}); give a non-zero vector of normal size")
    return value


def Int(low: int, high: int | None = None) -> Any:
    """An integer (not a boolean) in ``[low, high]``."""
    return Annotated[int, PlainValidator(_integer), Field(ge=low, le=high)]


Number = Annotated[float, PlainValidator(to_number)]  # finite
Positive = Annotated[Number, AfterValidator(_positive)]
Str = Annotated[str, PlainValidator(_string)]
Bool = Annotated[bool, PlainValidator(_bool)]
Vec3 = Annotated[tuple[float, float, float], PlainValidator(_vec3)]
NonZero = Annotated[Vec3, AfterValidator(_nonzero)]
Direction = Annotated[NonZero, AfterValidator(_direction)]


def _friction(mu: float) -> float:
    if not 0.0 <= mu <= MAX_FRICTION:
        raise _fail("friction", f"the friction coefficient must be between 0 and "
                    f"{MAX_FRICTION:g}, got {mu:g}")
    return mu


Friction = Annotated[Number, AfterValidator(_friction)]


def _fraction(x: float) -> float:
    if not 0.0 <= x <= 1.0:
        raise _fail("fraction", f"a fraction must be between 0 and 1, got {x:g}")
    return x


Fraction = Annotated[Number, AfterValidator(_fraction)]


def _time_table(raw: list, what: str, unit: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``[[t0, v0], [t1, v1], ...]``: times [s] from 0, non-decreasing (a time given twice
    is a jump of the value), values of ``what`` [``unit``]; linear in between, the last
    value held after the last time."""
    if not raw:
        raise _fail("table", f"expected a {what} table [[t0, v0], [t1, v1], ...] (time [s], "
                    f"{what} [{unit}]), got an empty array")
    times: list[float] = []
    values: list[float] = []
    for i, point in enumerate(raw):
        if not isinstance(point, list | tuple) or len(point) != 2:
            raise KeyedError(f"expected a pair [time, {what}], got {short(point)}", (i,))
        try:
            times.append(to_number(point[0]))
            values.append(to_number(point[1]))
        except PydanticCustomError as exc:
            raise KeyedError(exc.message(), (i,)) from None
        if i == 0 and times[0] != 0.0:
            raise KeyedError(f"the table must start at time 0, got {times[0]:g} s", (i,))
        if i and times[i] < times[i - 1]:
            raise KeyedError(f"times must not decrease: {times[i]:g} s after "
                             f"{times[i - 1]:g} s", (i,))
        if i > 1 and times[i] == times[i - 2]:
            raise KeyedError(f"time {times[i]:g} s is given three times (twice makes a jump "
                             f"of the {what}; a third has no meaning)", (i,))
    return tuple(times), tuple(values)


def _velocity_table(raw: list) -> VelocityProfile:
    """A velocity table (:func:`_time_table`, [m/s])."""
    return VelocityProfile(*_time_table(raw, "velocity", "m/s"))


def _component(value: Any) -> float | VelocityProfile:
    """A velocity component [m/s]: a number, or a velocity table ``[[t, v], ...]``."""
    return _velocity_table(value) if isinstance(value, list) else to_number(value)


Component = Annotated[Any, PlainValidator(_component)]


def _load_value(value: Any) -> float | LoadTable:
    """A load value [Pa]: a number, or a table ``[[t, value], ...]`` (linear in t, not
    integrated)."""
    return LoadTable(*_time_table(value, "load", "Pa")) if isinstance(value, list) \
        else to_number(value)


LoadValue = Annotated[Any, PlainValidator(_load_value)]


def _thermal_value(value: Any) -> float | LoadTable:
    """A thermal value (temperature [K], flux [W/m^2], film coefficient [W/(m^2 K)]): a
    number, or a table ``[[t, value], ...]`` (linear in t, not integrated)."""
    return LoadTable(*_time_table(value, "value", "SI")) if isinstance(value, list) \
        else to_number(value)


ThermalValue = Annotated[Any, PlainValidator(_thermal_value)]


def check_non_negative(value: float) -> float:
    if value < 0:
        raise _fail("non_negative", f"must be >= 0, got {value:g}")
    return value


NonNegative = Annotated[Number, AfterValidator(check_non_negative)]


def _load_component(value: Any) -> float | LoadTable:
    """A rigid body's load component [N or N m]: a number, or a table ``[[t, value], ...]``
    (values linear in time, not integrated)."""
    if isinstance(value, list):
        return LoadTable(*_time_table(value, "load", "N or N m"))
    return to_number(value)


LoadComponent = Annotated[Any, PlainValidator(_load_component)]


def body_name(value: Any) -> str:
    """A body name: it names output files, so letters, digits, '_' and '-' only."""
    name = _string(value)
    stem, _, tail = name.rpartition("_")
    if (not name or len(name) > 64 or not set(name) <= _NAME_CHARS or not name[0].isalpha()
            or (stem and tail.isdigit())):
        raise _fail("name", f"invalid body name {short(name)}: it names the output files, "
                    "so give 1 to 64 letters, digits, '_' or '-', starting with a letter and "
                    "not ending in '_' and digits (the step numbers)")
    return name


def pair_names(value: Any) -> tuple[str, str]:
    if (not isinstance(value, list | tuple) or len(value) != 2
            or not all(isinstance(n, str) for n in value)):
        raise _fail("pair", f"expected an array of two body names, got {short(value)}")
    return (value[0], value[1])


def petsc_value(value: Any) -> str:
    if _is_bool(value):
        return "true" if value else "false"
    if isinstance(value, numbers.Real | str):
        return str(value)
    raise _fail("petsc", f"expected a string, number or boolean, got {type_name(value)}")


def petsc_names(table: dict[str, str]) -> tuple[tuple[str, str], ...]:
    for name in table:
        if not name or name.startswith(("-", "_")) or not name.replace("_", "").isalnum():
            raise KeyedError("not a PETSc option name (write e.g. ksp_type = \"cg\", without "
                             "the leading '-')", (name,))
    return tuple(table.items())


def as_list(value: Any) -> Any:
    return [value] if isinstance(value, Mapping) else value  # one table: an array of one


class Table(BaseModel):
    """A TOML table: its keys are the fields, and no others."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def tagged_union(variants: dict[str, type[BaseModel]], key: str, choices, tag_of,
           missing: str = "") -> Any:
    """A discriminated union of ``variants`` (tag -> model) chosen by ``tag_of(table)``
    (None: ``key`` missing or not one of ``choices``, said by ``scenario.messages``)."""
    members = tuple(tagged(m, t) for t, m in variants.items())
    return Annotated[Union[members],  # noqa: UP007 (a tuple of members)
                     Discriminator(tag_of, custom_error_type="tag",
                                   custom_error_message=f"bad or missing '{key}'",
                                   custom_error_context={"key": key,
                                                         "choices": ",".join(choices),
                                                         "missing": missing})]
