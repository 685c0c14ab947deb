"""The scenario schema, declared: one pydantic model per table, ``extra="forbid"``, and
discriminated unions for what comes in kinds (a body's ``kind``, a mesh's ``shape``, a
material's ``model`` and parameter set, a formulation's options).

Each object declares its own keys: a formulation's options are ``FORMULATION_OPTIONS``
(a new formulation is a model there and a line in ``stepping.registry``); a material's
table is made from its class's ``parameter_names`` (``materials.registry``); a generated
shape's keys are ``SHAPE_MODELS`` (``mesh.generate.SHAPES``). What needs two tables at
once (the set of bodies, the material against the formulation, a mesh against
``run.max_elements``) is checked by the documents (``scenario.documents``). Every
error becomes one line in ``scenario.messages``.
"""

from __future__ import annotations

import copy
import math
import numbers
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PlainValidator,
    PrivateAttr,
    create_model,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from tetcontact.elements import ELEMENTS as _ELEMENT_TYPES
from tetcontact.errors import InputError
from tetcontact.materials.registry import (
    DEFAULT_MATERIAL,
    get_material,
    material_names,
    parameter_set,
)
from tetcontact.mesh.generate import SHAPES as _GENERATORS
from tetcontact.model.load import LoadTable
from tetcontact.model.motion import VelocityProfile
from tetcontact.scenario.messages import KeyedError, refuse_key, short, tagged, type_name
from tetcontact.solve.base import registered_backends
from tetcontact.stepping.registry import (
    formulation_names,
    friction_formulation_names,
    get_formulation,
    rigid_pair_formulation_names,
    table_formulation_names,
)

__all__ = ["E_RANGE", "ELEMENTS", "FORMULATIONS", "FORMULATION_OPTIONS",
           "FRICTION_FORMULATIONS", "MATERIALS", "MAX_FRICTION", "MORTAR",
           "SHAPES", "SHAPE_MODELS", "SOLVERS", "TABLE_FORMULATIONS", "TET4_MAX_NU",
           "CONTACT_MODELS", "RUN_OPTION_KEYS", "THERMAL_KINDS", "THERMAL_MATERIAL_KEYS",
           "THERMAL_MODES", "as_list", "bodies_refusal", "material_refusal"]

# the choices come from the registries that define them (a new formulation, solver
# backend or generator is a line there, not here)
#: the formulations of one deformable body against one rigid body ([source]/[target])
FORMULATIONS = rigid_pair_formulation_names()
FRICTION_FORMULATIONS = friction_formulation_names()
TABLE_FORMULATIONS = table_formulation_names()
#: the formulation of every pair of a problem that is not one deformable body against
#: one rigid body (``stepping.mortar_problem``; registered in ``stepping.registry``)
MORTAR = "mortar"
assert MORTAR in formulation_names(), "the mortar formulation is not registered"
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


# --------------------------------------------------------------------------- scalars


def _fail(kind: str, message: str) -> PydanticCustomError:
    # braces in user text must not be read as the template's fields
    return PydanticCustomError(kind, message.replace("{", "{{").replace("}", "}}"))


def _is_bool(value: Any) -> bool:
    return isinstance(value, bool) or type(value).__name__ == "bool_"  # numpy.bool_


def _number(value: Any) -> float:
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
            out.append(_number(v))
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


Number = Annotated[float, PlainValidator(_number)]  # finite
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
            times.append(_number(point[0]))
            values.append(_number(point[1]))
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
    return _velocity_table(value) if isinstance(value, list) else _number(value)


Component = Annotated[Any, PlainValidator(_component)]


def _load_value(value: Any) -> float | LoadTable:
    """A load value [Pa]: a number, or a table ``[[t, value], ...]`` (linear in t, not
    integrated)."""
    return LoadTable(*_time_table(value, "load", "Pa")) if isinstance(value, list) \
        else _number(value)


LoadValue = Annotated[Any, PlainValidator(_load_value)]


def _thermal_value(value: Any) -> float | LoadTable:
    """A thermal value (temperature [K], flux [W/m^2], film coefficient [W/(m^2 K)]): a
    number, or a table ``[[t, value], ...]`` (linear in t, not integrated)."""
    return LoadTable(*_time_table(value, "value", "SI")) if isinstance(value, list) \
        else _number(value)


ThermalValue = Annotated[Any, PlainValidator(_thermal_value)]


def _non_negative(value: float) -> float:
    if value < 0:
        raise _fail("non_negative", f"must be >= 0, got {value:g}")
    return value


NonNegative = Annotated[Number, AfterValidator(_non_negative)]


def _load_component(value: Any) -> float | LoadTable:
    """A rigid body's load component [N or N m]: a number, or a table ``[[t, value], ...]``
    (values linear in time, not integrated)."""
    if isinstance(value, list):
        return LoadTable(*_time_table(value, "load", "N or N m"))
    return _number(value)


LoadComponent = Annotated[Any, PlainValidator(_load_component)]


def _body_name(value: Any) -> str:
    """A body name: it names output files, so letters, digits, '_' and '-' only."""
    name = _string(value)
    stem, _, tail = name.rpartition("_")
    if (not name or len(name) > 64 or not set(name) <= _NAME_CHARS or not name[0].isalpha()
            or (stem and tail.isdigit())):
        raise _fail("name", f"invalid body name {short(name)}: it names the output files, "
                    "so give 1 to 64 letters, digits, '_' or '-', starting with a letter and "
                    "not ending in '_' and digits (the step numbers)")
    return name


def _pair(value: Any) -> tuple[str, str]:
    if (not isinstance(value, list | tuple) or len(value) != 2
            or not all(isinstance(n, str) for n in value)):
        raise _fail("pair", f"expected an array of two body names, got {short(value)}")
    return (value[0], value[1])


def _petsc_value(value: Any) -> str:
    if _is_bool(value):
        return "true" if value else "false"
    if isinstance(value, numbers.Real | str):
        return str(value)
    raise _fail("petsc", f"expected a string, number or boolean, got {type_name(value)}")


def _petsc_names(table: dict[str, str]) -> tuple[tuple[str, str], ...]:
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


def _union(variants: dict[str, type[BaseModel]], key: str, choices, tag_of,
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


# --------------------------------------------------------------------------- meshes


class Rotate(Table):
    axis: Direction
    angle: Number  # degrees


class Refinement(Table):
    point: Vec3
    radius: Positive
    size: Positive


#: Applied in the order scale (about the origin), rotate (about the origin), translate.
_PLACEMENT: dict[str, Any] = {"translate": (Vec3 | None, None), "rotate": (Rotate | None, None),
                              "scale": (Positive | None, None)}
FileMesh = create_model("FileMesh", __base__=Table, __doc__="A mesh file (.msh), placed.",
                        file=(Str, ...), **_PLACEMENT)


class Shaped(Table):
    """A generated Gmsh shape: ``shape``, its generator's keywords ``params`` (in order),
    ``refine``, then the placement (the models are made by ``_shape_model``)."""

    params: ClassVar[tuple[str, ...]] = ()

    @model_validator(mode="after")
    def _ordered_corners(self) -> Shaped:
        lower, upper = getattr(self, "lower", None), getattr(self, "upper", None)
        if lower is not None and any(h <= lo for lo, h in zip(lower, upper, strict=True)):
            raise KeyedError(f"upper {list(upper)} must exceed lower {list(lower)} in every "
                             "component", ("upper",))
        return self


def _shape_model(name: str, keys: dict[str, Any]) -> type[Shaped]:
    model = create_model(f"{name.capitalize()}Mesh", __base__=Shaped, shape=(Str, ...), **keys,
                         refine=(Refinement | None, None), **_PLACEMENT)
    model.params = tuple(keys)
    return model


_SIZE = {"size": (Positive, ...)}  # the element size [m] given to Gmsh
#: Each generator's keys (``mesh.generate.SHAPES``), in its keywords' order.
SHAPE_MODELS: dict[str, type[Shaped]] = {
    "sphere": _shape_model("sphere", {"center": (Vec3, ...), "radius": (Positive, ...),
                                      **_SIZE}),
    "hemisphere": _shape_model("hemisphere", {"center": (Vec3, ...), "radius": (Positive, ...),
                                              **_SIZE, "axis": (NonZero, (0.0, 0.0, 1.0))}),
    "box": _shape_model("box", {"lower": (Vec3, ...), "upper": (Vec3, ...), **_SIZE}),
    "cylinder": _shape_model("cylinder", {"base": (Vec3, ...), "axis": (NonZero, ...),
                                          "radius": (Positive, ...), **_SIZE}),
}
assert set(SHAPE_MODELS) == set(SHAPES), "a generator without its scenario keys"


def _mesh_tag(table: Any) -> str | None:
    if not isinstance(table, Mapping):
        return None
    if "file" in table:
        return "mesh:file"
    shape = table.get("shape")
    return f"shape:{shape}" if isinstance(shape, str) and shape in SHAPE_MODELS else None


Mesh = _union({"mesh:file": FileMesh, **{f"shape:{n}": m for n, m in SHAPE_MODELS.items()}},
              "shape", SHAPES, _mesh_tag, " (or 'file')")


# --------------------------------------------------------------------------- motion


class Halfspace(Table):
    point: Vec3
    normal: Direction


class Bounds(Table):
    lower: Vec3
    upper: Vec3


class Selection(Table):
    """A node set: all given criteria must hold."""

    surface: Bool = False
    group: Str | None = None
    halfspace: Halfspace | None = None
    box: Bounds | None = None

    @model_validator(mode="after")
    def _not_empty(self) -> Selection:
        if not self.model_fields_set:
            raise KeyedError("empty selection: give surface, group, halfspace and/or box")
        return self


class Velocity(Table):
    """Velocity components [m/s]: numbers, or velocity tables ``[[t, v], ...]``."""

    x: Component = None
    y: Component = None
    z: Component = None

    @model_validator(mode="after")
    def _some(self) -> Velocity:
        if not self.model_fields_set:
            raise KeyedError("no velocity component given (x, y and/or z)")
        return self

    def components(self) -> dict[int, float | VelocityProfile]:
        """The given components by index (0, 1, 2)."""
        return {i: getattr(self, c) for i, c in enumerate("xyz") if c in self.model_fields_set}


class Boundary(Table):
    select: Selection
    velocity: Velocity


class Traction(Table):
    """Traction components [Pa] per area of reference face: numbers or tables."""

    x: LoadValue = 0.0
    y: LoadValue = 0.0
    z: LoadValue = 0.0

    @model_validator(mode="after")
    def _some(self) -> Traction:
        if not self.model_fields_set:
            raise KeyedError("no traction component given (x, y and/or z)")
        return self


class Load(Table):
    """A surface load (``[[bodies.load]]``): on the boundary faces whose nodes are all
    selected, a pressure [Pa] along the face's inward normal or a traction [Pa]."""

    select: Selection
    pressure: LoadValue = None
    traction: Traction | None = None

    @model_validator(mode="after")
    def _one(self) -> Load:
        given = [k for k in ("pressure", "traction") if k in self.model_fields_set]
        if len(given) == 2:
            raise KeyedError("pressure and traction on the same faces: give one of them "
                             "(two entries may load different faces)", ("traction",))
        if not given:
            raise KeyedError("a load needs a pressure or a traction")
        return self


class Motion(Table):
    """A rigid body's prescribed motion: ``velocity`` [m/s] of its reference point and
    ``angular_velocity`` [rad/s] about it (components: numbers or velocity tables)."""

    velocity: Velocity | None = None
    angular_velocity: Velocity | None = None

    @model_validator(mode="after")
    def _some(self) -> Motion:
        if not self.model_fields_set:
            raise KeyedError("no motion given (velocity and/or angular_velocity)")
        return self


class LoadVector(Table):
    """Load components (numbers or tables ``[[t, value], ...]``, linear in time)."""

    x: LoadComponent = None
    y: LoadComponent = None
    z: LoadComponent = None

    @model_validator(mode="after")
    def _some(self) -> LoadVector:
        if not self.model_fields_set:
            raise KeyedError("no load component given (x, y and/or z)")
        return self

    def components(self) -> dict[int, float | LoadTable]:
        """The given components by index (0, 1, 2)."""
        return {i: getattr(self, c) for i, c in enumerate("xyz") if c in self.model_fields_set}


class RigidLoad(Table):
    """A rigid body's load: ``force`` [N] at its reference point and ``moment`` [N m]
    about it."""

    force: LoadVector | None = None
    moment: LoadVector | None = None

    @model_validator(mode="after")
    def _some(self) -> RigidLoad:
        if not self.model_fields_set:
            raise KeyedError("no load given (force and/or moment)")
        return self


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
    return (_non_negative(_number(value)), 0.0)


Conductance = Annotated[Any, PlainValidator(_conductance)]


# --------------------------------------------------------------------------- materials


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


Material = _union(_MATERIAL_MODELS, "model", MATERIALS, _material_tag)


# --------------------------------------------------------------------------- bodies


class Solid(Table):
    """A deformable body's table (``[source]``): its boundary is checked by the document
    (a body without one cannot be computed)."""

    mesh: Mesh
    material: Material
    element: Literal[ELEMENTS] = "tet4"  # type: ignore[valid-type]
    boundary: Annotated[list[Boundary] | None, BeforeValidator(as_list)] = None
    load: Annotated[list[Load] | None, BeforeValidator(as_list)] = None
    temperature0: Positive = 293.15  # initial and stress-free temperature [K]
    thermal: Annotated[list[ThermalCondition] | None, BeforeValidator(as_list)] = None

    @model_validator(mode="after")
    def _no_locking(self) -> Solid:
        nu = self.material.constants[1]
        if self.element == "tet4" and nu > TET4_MAX_NU:
            # linear tets lock in volume: the stiffness, hence the contact force, grows as
            # 1 / (1 - 2 nu) (ball on a plate: 2.1 times tet10's force at 0.495, 34 times
            # at 0.4999), a wrong result with no sign of it
            raise KeyedError(f"Poisson's ratio {nu!r} is too close to 0.5 for tet4 "
                             "elements, which lock in volume (the contact force would come "
                             f"out several times too large); use element = \"tet10\", or "
                             f"nu <= {TET4_MAX_NU:g}", ("material", "nu"))
        return self


class Target(Table):
    """The rigid body's table (``[target]``): a fixed surface."""

    mesh: Mesh
    temperature: Positive | None = None  # an isothermal body [K] (run.thermal)


class DeformableBody(Solid):
    name: Annotated[str, PlainValidator(_body_name)]
    kind: Literal["deformable"]


class RigidBody(Target):
    name: Annotated[str, PlainValidator(_body_name)]
    kind: Literal["rigid"]
    motion: Motion | None = None
    load: RigidLoad | None = None
    center: Vec3 | None = None

    @field_validator("load", mode="before")
    @classmethod
    def _not_a_surface_load(cls, value: Any) -> Any:
        """``[[bodies.load]]`` (an array of tables) is a deformable body's surface load."""
        if isinstance(value, list):
            raise KeyedError("a surface load ([[bodies.load]]: pressure, traction) is for a "
                             "deformable body; a rigid body carries load = { force = {...}, "
                             "moment = {...} } at its center")
        return value

    @model_validator(mode="after")
    def _each_component_once(self) -> RigidBody:
        """A component is prescribed by motion or carried by load, not both."""
        pairs = (("velocity", "force"), ("angular_velocity", "moment"))
        for m, f in pairs:
            mv = getattr(self.motion, m, None) if self.motion else None
            fv = getattr(self.load, f, None) if self.load else None
            if mv is None or fv is None:
                continue
            both = sorted(set(mv.components()) & set(fv.components()))
            if both:
                c = "xyz"[both[0]]
                raise KeyedError(f"component {c} is given in motion.{m} and in load.{f}: "
                                 "each component is prescribed by motion or carried by load, "
                                 "not both (a component given by neither is fixed)",
                                 ("load", f, c))
        return self


for _k in ("material", "element", "boundary"):
    refuse_key("kind:rigid", _k, f"a rigid body takes no '{_k}' (only a deformable body has a "
               "material, an element and a boundary; a rigid body has a motion)")
refuse_key("kind:rigid", "thermal", "a thermal condition ([[bodies.thermal]]) is for a "
           "deformable body; a rigid body holds one temperature (temperature = T)")
refuse_key("kind:rigid", "temperature0", "a rigid body has no temperature field: give "
           "temperature = T (an isothermal body)")


def _kind_tag(table: Any) -> str | None:
    kind = table.get("kind") if isinstance(table, Mapping) else None
    return f"kind:{kind}" if kind in ("deformable", "rigid") else None


Body = _union({"kind:deformable": DeformableBody, "kind:rigid": RigidBody}, "kind",
              ("deformable", "rigid"), _kind_tag, ' ("deformable" or "rigid")')


# --------------------------------------------------------------------------- formulations


class FormulationOptions(Table):
    """A formulation's options (the fields of its subclass) and the keys it refuses
    (``refused``: key -> why, said after the value is checked). The other formulations'
    options are accepted beside its own and checked the same way (a ``[run]`` switched
    from one formulation to another keeps them); the run reads the ones it uses."""

    refused: ClassVar[dict[str, str]] = {}
    #: keys of a [[contact]] pair only (not of [run])
    contact_only: ClassVar[tuple[str, ...]] = ()
    #: the pair's gap conductance (h0, h1) [W/(m^2 K)], [W/(m^2 K Pa)] (run.thermal)
    conductance: Conductance = None

    @model_validator(mode="after")
    def _refuse(self) -> FormulationOptions:
        for key, why in self.refused.items():
            if key in self.model_fields_set:
                raise KeyedError(why, (key,))
        return self


class PaperOptions(FormulationOptions):
    max_contact_iterations: Int(1) = 20  # passes of detection + solve per step


class FrictionlessOptions(FormulationOptions):
    max_active_set_iterations: Int(1) = 50
    friction: Friction = 0.0  # Coulomb coefficient mu
    max_newton_iterations: Int(1) = 30  # finite strain: Newton iterations per sub-step
    max_cutbacks: Int(0, 30) = 6  # finite strain: halvings of dt per step before exit 3


class CoulombOptions(FormulationOptions):
    max_active_set_iterations: Int(1) = 50
    friction: Friction = 0.0


class MortarOptions(FormulationOptions):
    contact_only: ClassVar[tuple[str, ...]] = ("slave",)
    refused: ClassVar[dict[str, str]] = {
        "friction": f"formulation \"{MORTAR}\" is frictionless: Coulomb friction between two "
                    "bodies is not available yet (it is for a deformable body against a fixed "
                    "rigid one, formulation \"coulomb\")",
        "max_contact_iterations": "not used by the mortar formulation (its active set is "
                                  "bounded by max_active_set_iterations)"}
    max_active_set_iterations: Int(1) = 50
    #: the slave body as given; None: the run takes the finer mesh
    slave: Str | None = None


#: Each formulation's options (the keys of its ``[[contact]]`` pair, or of ``[run]``)
FORMULATION_OPTIONS: dict[str, type[FormulationOptions]] = {
    "paper": PaperOptions, "frictionless": FrictionlessOptions, "coulomb": CoulombOptions,
    MORTAR: MortarOptions}
assert set(FORMULATION_OPTIONS) == set(formulation_names()), "a formulation without options"
_CONTACT_ONLY = tuple(k for m in FORMULATION_OPTIONS.values() for k in m.contact_only)
#: every formulation's option fields but the pair-only ones (first declaration of each)
_OPTION_FIELDS: dict[str, Any] = {}
for _m in FORMULATION_OPTIONS.values():
    for _k, _f in _m.model_fields.items():
        if _k not in _CONTACT_ONLY:
            _OPTION_FIELDS.setdefault(_k, _f)
#: the keys a [[bodies]] document may give in [run] for its pairs
RUN_OPTION_KEYS = ("formulation", *_OPTION_FIELDS)


class RunTable(Table):
    """``[run]``: time stepping, solver and limits; the formulation and its options are a
    contact pair's (``[[contact]]``; the [source]/[target] form gives them here)."""

    dt: Positive
    steps: Int(1, MAX_STEPS)
    snapshots: Annotated[list[Number], Field(description="times")] = []  # [s], for figures
    solver: Literal[SOLVERS] = "auto"  # type: ignore[valid-type]
    output_every: Int(1) = 1
    max_elements: Int(1) = 20_000_000  # refuse generated meshes estimated above this
    # [run.petsc]: options for PETSc's options database (solver "petsc")
    petsc: Annotated[dict[str, Annotated[str, PlainValidator(_petsc_value)]],
                     AfterValidator(_petsc_names)] = ()
    threads: Int(1) | None = None  # kernels' threads (None: environment, else the cores)
    thermal: Literal[THERMAL_MODES] | None = None  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _times(self) -> RunTable:
        t_end = self.dt * self.steps
        if not math.isfinite(t_end):
            raise KeyedError(f"the run's end time steps * dt = {self.steps} * {self.dt:g} s "
                             "is not a finite number", ("steps",))
        for i, t in enumerate(self.snapshots):
            if t < 0 or t > t_end * (1 + 1e-12):
                raise KeyedError(f"snapshot time {t:g} s is outside the run (0 to "
                                 f"{t_end:g} s)", ("snapshots", i))
            k = t / self.dt  # finite: 0 <= t <= t_end, so k <= steps
            if abs(k - round(k)) > 1e-9 * max(1.0, k):
                raise KeyedError(f"snapshot time {t:g} s is not a step time (dt = "
                                 f"{self.dt:g} s)", ("snapshots", i))
        return self


class ContactTable(Table):
    """A ``[[contact]]`` pair: two body names; its formulation's options beside them."""

    pair: Annotated[tuple[str, str], PlainValidator(_pair)]


def _variants(base: type[Table], prefix: str) -> dict[str, type[BaseModel]]:
    """``base`` with each formulation's options, the other formulations' options and
    ``formulation = NAME`` (tag -> model)."""
    out: dict[str, type[BaseModel]] = {}
    for name, options in FORMULATION_OPTIONS.items():
        tag = f"{prefix}:{name}"
        others = {k: (f.annotation, copy.copy(f)) for k, f in _OPTION_FIELDS.items()
                  if k not in options.model_fields}
        model = create_model(f"{options.__name__[:-7]}{base.__name__}",
                             __base__=(base, options),
                             formulation=(Literal[name], ...),  # type: ignore[valid-type]
                             **others)
        refused = dict(options.refused)
        if name not in FRICTION_FORMULATIONS:
            refused.setdefault("friction", f"formulation '{name}' takes no friction "
                               "coefficient; use "
                               f"{' or '.join(repr(f) for f in FRICTION_FORMULATIONS)}")
        model.refused = refused
        for key in _CONTACT_ONLY:  # e.g. a slave for a pair that is not mortar
            if key not in options.model_fields:
                takers = [f for f, m in FORMULATION_OPTIONS.items() if key in m.model_fields]
                refuse_key(tag, key, f"formulation '{name}' takes no '{key}'; use "
                           f"{' or '.join(repr(f) for f in takers)}")
        out[tag] = model
    return out


def _formulation_tag(prefix: str, choices: tuple[str, ...]):
    def tag_of(table: Any) -> str | None:
        name = table.get("formulation") if isinstance(table, Mapping) else None
        return f"{prefix}:{name}" if isinstance(name, str) and name in choices else None
    return tag_of


_RUNS = {t: m for t, m in _variants(RunTable, "run").items() if not t.endswith(MORTAR)}
#: [run] of the [source]/[target] form: the formulation and its options
LegacyRun = _union(_RUNS, "formulation", FORMULATIONS, _formulation_tag("run", FORMULATIONS))
_PAIR_FORMULATIONS = formulation_names()
_CONTACTS = _variants(ContactTable, "contact")
#: the contact pair's model of each formulation
CONTACT_MODELS = {t.split(":", 1)[1]: m for t, m in _CONTACTS.items()}
Contact = _union(_CONTACTS, "formulation", _PAIR_FORMULATIONS,
                 _formulation_tag("contact", _PAIR_FORMULATIONS),
                 f" (one of {', '.join(_PAIR_FORMULATIONS)}; in the [[contact]] pair or in "
                 "[run])")


# --------------------------------------------------------------------------- [output]


class Section(Table):
    point: Vec3
    normal: NonZero

    @model_validator(mode="after")
    def _finite(self) -> Section:
        length = math.sqrt(sum(c * c for c in self.normal))
        if not length > 0 or not math.isfinite(length):
            raise KeyedError("must be a vector of finite, non-zero length", ("normal",))
        return self


class Output(Table):
    """``[output]``: what the figures show."""

    section: Section | None = None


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
