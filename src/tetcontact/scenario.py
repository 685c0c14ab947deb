"""The TOML scenario: parse, validate, explain errors (schema in docs/scenario.md).

Every problem a user can put in a scenario file is reported as one
:class:`~tetcontact.errors.InputError` line of the form
``<what is wrong> (<file>, <key>)``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import numbers
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tetcontact.elements import ELEMENTS as _ELEMENT_TYPES
from tetcontact.errors import InputError
from tetcontact.materials.registry import (
    DEFAULT_MATERIAL,
    get_material,
    material_names,
    parameter_set,
)
from tetcontact.mesh.generate import SHAPES as _GENERATORS
from tetcontact.model.motion import VelocityProfile
from tetcontact.solve.base import registered_backends
from tetcontact.stepping.registry import (
    formulation_names,
    friction_formulation_names,
    get_formulation,
    table_formulation_names,
)

__all__ = [
    "BodySpec",
    "MORTAR",
    "is_mortar",
    "BoundarySpec",
    "ContactSpec",
    "MeshSpec",
    "OutputSpec",
    "RunSpec",
    "Scenario",
    "Selection",
    "SourceSpec",
    "TargetSpec",
    "load_scenario",
    "parse_scenario",
    "with_solver",
    "FORMULATIONS",
    "MATERIALS",
    "ELEMENTS",
    "SHAPES",
    "E_RANGE",
    "SUPPORTED_BODIES",
    "TET4_WARN_NU",
    "TET4_LOCKING",
    "TET4_LOCKING_SIZES",
    "locking_warnings",
]

# the choices come from the registries that define them (a new formulation, solver
# backend or generator is a line there, not here)
FORMULATIONS = formulation_names()
FRICTION_FORMULATIONS = friction_formulation_names()
TABLE_FORMULATIONS = table_formulation_names()
#: the two-body formulation of a [[contact]] pair (run by ``stepping.run_mortar``)
MORTAR = "mortar"
MATERIALS = material_names()
ELEMENTS = tuple(n for n, e in _ELEMENT_TYPES.items() if e.dim == 3)  # tet4, tet10
SHAPES = tuple(_GENERATORS)
SOLVERS = ("auto", *registered_backends())
_COMPONENTS = {"x": 0, "y": 1, "z": 2}
_MAX_STEPS = 10**9
#: Accepted Young's modulus [Pa]: below the softest gels (~10 Pa) to far above diamond
#: (1.2e12 Pa), so that stiffnesses, forces and stresses stay normal float64 numbers.
# largest Poisson's ratio accepted with tet4 elements (volumetric locking above it)
TET4_MAX_NU = 0.495
#: Poisson's ratio above which a tet4 body's run warns of volumetric locking
TET4_WARN_NU = 0.45
#: Measured tet4 force / tet10 force, ``(nu, on the finer mesh, on the coarser)``: a
#: hemisphere R = 20 mm pressed 0.5 mm on a rigid flat (benchmarks/tet4_locking.py,
#: docs/scenario.md "Volumetric locking of tet4"); the warning interpolates linearly
#: between the rows.
TET4_LOCKING = ((0.3, 1.044, 1.002), (0.45, 1.085, 1.040), (0.47, 1.119, 1.082),
                (0.49, 1.259, 1.244), (0.495, 1.428, 1.447))
#: element size at the contact of the finer and of the coarser mesh of ``TET4_LOCKING`` [m]
TET4_LOCKING_SIZES = (0.0008, 0.0026)
E_RANGE = (1e-3, 1e15)
_NO_MOTION = ("the source has no prescribed motion: add a [[source.boundary]] entry (without "
              "one, rigid-body motion is possible and the system is singular)")


@dataclass(frozen=True)
class Refine:
    """Local refinement: element size ``size`` [m] within ``radius`` [m] of ``point`` [m]."""

    point: tuple[float, float, float]
    radius: float
    size: float


@dataclass(frozen=True)
class MeshSpec:
    """Where a body's mesh comes from and how it is placed.

    Exactly one of ``shape`` (a generated Gmsh shape with ``params``) or ``file`` is set.
    Placement is applied in the order scale (about the origin), rotate (about the
    origin), translate.
    """

    shape: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    refine: Refine | None = None
    file: Path | None = None
    translate: tuple[float, float, float] | None = None
    rotate_axis: tuple[float, float, float] | None = None
    rotate_angle: float = 0.0  # degrees
    scale: float | None = None
    max_elements: int | None = None  # limit of a generated mesh's estimated count (run.*)


@dataclass(frozen=True)
class Selection:
    """A node set of the source: all given criteria must hold."""

    surface: bool = False
    group: str | None = None
    halfspace: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    box: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None


@dataclass(frozen=True)
class BoundarySpec:
    """Prescribed motion of a node set: velocity components [m/s] by index (0, 1, 2),
    constant (``velocity``) or piecewise linear in time (``tables``: a
    ``model.motion.VelocityProfile`` per component; docs/scenario.md)."""

    select: Selection
    velocity: dict[int, float]
    key: str  # e.g. "source.boundary[0]", for error messages
    tables: dict[int, VelocityProfile] = field(default_factory=dict)


@dataclass(frozen=True)
class RunSpec:
    formulation: str
    dt: float
    steps: int
    snapshots: tuple[float, ...] = ()
    solver: str = "auto"
    max_contact_iterations: int = 20
    output_every: int = 1
    max_active_set_iterations: int = 50
    max_elements: int = 20_000_000  # refuse generated meshes estimated above this
    friction: float = 0.0  # Coulomb coefficient mu (run.friction / [[contact]] friction)
    max_newton_iterations: int = 30  # finite strain: Newton iterations per sub-step
    max_cutbacks: int = 6  # finite strain: halvings of dt per step before exit 3
    # [run.petsc]: (name, value) pairs for PETSc's options database (solver "petsc")
    petsc: tuple[tuple[str, str], ...] = ()
    threads: int | None = None  # kernels' threads (None: environment, else the cores)


@dataclass(frozen=True)
class OutputSpec:
    """``[output]``: what the figures show.

    Attributes:
        section: ``(point [m], unit normal)`` of the section figures' plane, or None for
            the automatic plane (docs/scenario.md, ``[output]``).
    """

    section: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None


@dataclass(frozen=True)
class TargetSpec:
    mesh: MeshSpec


@dataclass(frozen=True)
class SourceSpec:
    mesh: MeshSpec
    E: float
    nu: float
    element: str
    boundary: tuple[BoundarySpec, ...]
    material_model: str = DEFAULT_MATERIAL  # source.material.model (materials registry)


@dataclass(frozen=True)
class BodySpec:
    """One body of the scenario, named (``[[bodies]]``; the old form's ``[source]`` is the
    deformable body "source", its ``[target]`` the rigid body "target").

    Attributes:
        name: Names the body's output files (``NAME_NNNN.vtu``, ``NAME.vtu``).
        kind: ``"deformable"`` or ``"rigid"`` (a surface with a prescribed motion).
        key: Where the body is in the file, for messages (``"bodies[1]"``, ``"source"``).
        mesh: Its mesh table.
        solid: A deformable body's material, element and boundary (the
            :class:`SourceSpec` the steppers read); None for a rigid body.
        velocity: A rigid body's velocity ``(3,)`` [m/s]; zero: fixed.
    """

    name: str
    kind: str
    key: str
    mesh: MeshSpec
    solid: SourceSpec | None = None
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ContactSpec:
    """A contact pair ``(deformable body name, rigid body name)`` and its formulation
    options (``[[contact]]``; the old form has the one pair ("source", "target") with the
    ``[run]`` options)."""

    pair: tuple[str, str]
    formulation: str
    max_contact_iterations: int
    max_active_set_iterations: int
    key: str = "run"
    friction: float = 0.0  # Coulomb coefficient mu >= 0
    #: the mortar formulation's slave body as given (``slave = "NAME"``); None: the run
    #: takes the finer mesh (summary.json says which)
    slave: str | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``path`` is the file it came from (for messages and paths)."""

    path: Path
    run: RunSpec
    target: TargetSpec
    source: SourceSpec
    text: str = ""  # the file's text, for the resume check
    output: OutputSpec = field(default_factory=OutputSpec)
    data: dict | None = None  # the decoded document (a copy), for the resume check
    #: every body, named (the [source]/[target] form: "target" then "source"); the
    #: ``source`` and ``target`` fields above are the deformable and the rigid one
    bodies: tuple[BodySpec, ...] = ()
    contacts: tuple[ContactSpec, ...] = ()

    @property
    def base_dir(self) -> Path:
        return self.path.parent

    def body(self, kind: str) -> BodySpec:
        """The one body of ``kind`` ("deformable" or "rigid"; the run supports one each)."""
        return next(b for b in self.bodies if b.kind == kind)


# --------------------------------------------------------------------------- helpers


class _Ctx:
    """Carries the file name so every message ends in ``(<file>, <key>)``."""

    def __init__(self, path: Path):
        self.name = path.name

        # the [[bodies]] form is parsed as [source]/[target] tables: their keys are
        # reported as the body's ("source.material.E" -> "bodies[1].material.E")
        self.alias: dict[str, str] = {}

    def key(self, key: str) -> str:
        """``key`` as the user wrote it (the body's key in the [[bodies]] form)."""
        head, dot, rest = key.partition(".")
        return self.alias.get(head, head) + dot + rest

    def fail(self, what: str, key: str) -> InputError:
        return InputError(f"{_printable(what)} ({self.name}, {_printable(self.key(key))})")


def _printable(text: str) -> str:
    """One line: control characters (from quoted TOML keys or strings) escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _type_name(value: Any) -> str:
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "an array",
        dict: "a table",
    }.get(type(value), type(value).__name__)


def _check_keys(ctx: _Ctx, table: dict, allowed: tuple[str, ...], required: tuple[str, ...],
                prefix: str) -> None:
    for key in table:
        if not isinstance(key, str):
            raise ctx.fail(f"keys must be strings, got {_short(key)} ({type(key).__name__})",
                           f"{prefix}{key}")
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.5)
            hint = (f"; did you mean '{close[0]}'?" if close
                    else f"; valid keys: {', '.join(allowed)}")
            raise ctx.fail(f"unknown key '{key}'{hint}", f"{prefix}{key}")
    for key in required:
        if key not in table:
            raise ctx.fail(f"missing required key '{key}'", f"{prefix}{key}")


def _table(ctx: _Ctx, value: Any, key: str) -> dict:
    if not isinstance(value, dict):
        raise ctx.fail(f"expected a table, got {_type_name(value)}", key)
    return value


def _number(ctx: _Ctx, value: Any, key: str, *, positive: bool = False) -> float:
    # Python callers (parse_scenario) may pass numpy scalars: any real number but a bool
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise ctx.fail(f"expected a number, got {_type_name(value)}", key)
    try:
        value = float(value)
    except OverflowError:  # a TOML integer beyond the float range
        value = math.inf
    if not math.isfinite(value):
        raise ctx.fail(f"must be finite, got {value}", key)
    if positive and value <= 0:
        raise ctx.fail(f"must be > 0, got {value:g}", key)
    return value


def _integer(ctx: _Ctx, value: Any, key: str, minimum: int) -> int:
    if _is_bool(value) or not isinstance(value, numbers.Integral):
        raise ctx.fail(f"expected an integer, got {_type_name(value)}", key)
    value = int(value)
    if value < minimum:
        raise ctx.fail(f"must be >= {minimum}, got {value}", key)
    return int(value)


def _string(ctx: _Ctx, value: Any, key: str, choices: tuple[str, ...] | None = None) -> str:
    if not isinstance(value, str):
        raise ctx.fail(f"expected a string, got {_type_name(value)}", key)
    if choices is not None and value not in choices:
        close = difflib.get_close_matches(value, choices, n=1, cutoff=0.5)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise ctx.fail(f"unknown value {_short(value)}; {hint}expected one of "
                       f"{', '.join(choices)}", key)
    return value


def _is_bool(value: Any) -> bool:
    return isinstance(value, bool) or type(value).__name__ == "bool_"  # numpy.bool_


def _vec3(ctx: _Ctx, value: Any, key: str, *, nonzero: bool = False) -> tuple[float, float, float]:
    if type(value).__name__ == "ndarray" and value.ndim == 1:  # from Python callers
        value = value.tolist()
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ctx.fail(f"expected an array of 3 numbers, got {_short(value)}", key)
    out = tuple(_number(ctx, v, f"{key}[{i}]") for i, v in enumerate(value))
    if nonzero and not any(out):
        raise ctx.fail("must not be the zero vector", key)
    return out  # type: ignore[return-value]


def _direction(ctx: _Ctx, value: Any, key: str) -> tuple[float, float, float]:
    """A vector used only for its direction (normalised later, scaled by its largest
    component): any finite non-zero length, but not only subnormal components."""
    out = _vec3(ctx, value, key, nonzero=True)
    biggest = max(abs(c) for c in out)
    if biggest < 2.2250738585072014e-308:  # the smallest normal float64
        raise ctx.fail(f"too short to give a direction (largest component {biggest:g}); "
                       "give a non-zero vector of normal size", key)
    return out


def _bool(ctx: _Ctx, value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise ctx.fail(f"expected true or false, got {_type_name(value)}", key)
    return value


# --------------------------------------------------------------------------- sections

_SHAPE_KEYS = {
    "sphere": (("center", "radius", "size"), ()),
    "hemisphere": (("center", "radius", "size"), ("axis",)),
    "box": (("lower", "upper", "size"), ()),
    "cylinder": (("base", "axis", "radius", "size"), ()),
}
_PLACEMENT = ("translate", "rotate", "scale")


def _parse_mesh(ctx: _Ctx, raw: Any, key: str, base: Path, max_elements: int,
                rigid: bool = False) -> MeshSpec:
    m = _table(ctx, raw, key)
    p = f"{key}."
    placement: dict[str, Any] = {}
    if "translate" in m:
        placement["translate"] = _vec3(ctx, m["translate"], p + "translate")
    if "rotate" in m:
        rot = _table(ctx, m["rotate"], p + "rotate")
        _check_keys(ctx, rot, ("axis", "angle"), ("axis", "angle"), p + "rotate.")
        placement["rotate_axis"] = _direction(ctx, rot["axis"], p + "rotate.axis")
        placement["rotate_angle"] = _number(ctx, rot["angle"], p + "rotate.angle")
    if "scale" in m:
        placement["scale"] = _number(ctx, m["scale"], p + "scale", positive=True)

    if "file" in m:
        _check_keys(ctx, m, ("file", *_PLACEMENT), ("file",), p)
        path = Path(_string(ctx, m["file"], p + "file"))
        path = path if path.is_absolute() else base / path
        return MeshSpec(file=path, **placement)
    if "shape" not in m:
        raise ctx.fail("missing required key 'shape' (or 'file')", p + "shape")
    shape = _string(ctx, m["shape"], p + "shape", SHAPES)
    required, optional = _SHAPE_KEYS[shape]
    _check_keys(ctx, m, ("shape", *required, *optional, "refine", *_PLACEMENT), required, p)
    params: dict[str, Any] = {}
    for k in required + optional:
        if k not in m:
            continue
        if k in ("radius", "size"):
            params[k] = _number(ctx, m[k], p + k, positive=True)
        else:
            params[k] = _vec3(ctx, m[k], p + k, nonzero=(k == "axis"))
    if shape == "hemisphere":
        params.setdefault("axis", (0.0, 0.0, 1.0))
    if shape == "box":
        if rigid:  # only a rigid body's surface is used: one element across is enough
            params["surface_only"] = True
        lo, hi = params["lower"], params["upper"]
        if any(h <= lo_ for lo_, h in zip(lo, hi, strict=True)):
            raise ctx.fail(f"upper {list(hi)} must exceed lower {list(lo)} in every component",
                           p + "upper")
    refine = None
    if "refine" in m:
        r = _table(ctx, m["refine"], p + "refine")
        _check_keys(ctx, r, ("point", "radius", "size"), ("point", "radius", "size"), p + "refine.")
        refine = Refine(
            point=_vec3(ctx, r["point"], p + "refine.point"),
            radius=_number(ctx, r["radius"], p + "refine.radius", positive=True),
            size=_number(ctx, r["size"], p + "refine.size", positive=True),
        )
    _check_generated(ctx, shape, params, refine, key, max_elements)
    return MeshSpec(shape=shape, params=params, refine=refine, max_elements=max_elements,
                    **placement)


def _check_generated(ctx: _Ctx, shape: str, params: dict, refine: Refine | None, key: str,
                     max_elements: int) -> None:
    """What Gmsh cannot mesh, and meshes estimated above ``run.max_elements``, refused
    before anything runs (``tetcontact.mesh.limits.check_shape``)."""
    from tetcontact.mesh.limits import MeshParamError, check_shape

    geometry = {k: v for k, v in params.items() if k not in ("size", "surface_only")}
    ref = None if refine is None else (refine.point, refine.radius, refine.size)
    try:
        check_shape(shape, geometry, params["size"], ref, max_elements,
                    surface_only=params.get("surface_only", False))
    except MeshParamError as exc:
        what = exc.what.replace("run.max_elements in a scenario, --force on the command line",
                                "run.max_elements")
        raise ctx.fail(what, f"{key}.{exc.param}" if exc.param else key) from None


def _parse_selection(ctx: _Ctx, raw: Any, key: str) -> Selection:
    s = _table(ctx, raw, key)
    p = f"{key}."
    _check_keys(ctx, s, ("surface", "group", "halfspace", "box"), (), p)
    if not s:
        raise ctx.fail("empty selection: give surface, group, halfspace and/or box", key)
    surface = _bool(ctx, s["surface"], p + "surface") if "surface" in s else False
    group = _string(ctx, s["group"], p + "group") if "group" in s else None
    halfspace = None
    if "halfspace" in s:
        h = _table(ctx, s["halfspace"], p + "halfspace")
        _check_keys(ctx, h, ("point", "normal"), ("point", "normal"), p + "halfspace.")
        halfspace = (_vec3(ctx, h["point"], p + "halfspace.point"),
                     _direction(ctx, h["normal"], p + "halfspace.normal"))
    box = None
    if "box" in s:
        b = _table(ctx, s["box"], p + "box")
        _check_keys(ctx, b, ("lower", "upper"), ("lower", "upper"), p + "box.")
        box = (_vec3(ctx, b["lower"], p + "box.lower"), _vec3(ctx, b["upper"], p + "box.upper"))
    return Selection(surface=surface, group=group, halfspace=halfspace, box=box)


def _parse_boundary(ctx: _Ctx, raw: Any, key: str) -> BoundarySpec:
    b = _table(ctx, raw, key)
    _check_keys(ctx, b, ("select", "velocity"), ("select", "velocity"), f"{key}.")
    sel = _parse_selection(ctx, b["select"], f"{key}.select")
    v = _table(ctx, b["velocity"], f"{key}.velocity")
    _check_keys(ctx, v, ("x", "y", "z"), (), f"{key}.velocity.")
    if not v:
        raise ctx.fail("no velocity component given (x, y and/or z)", f"{key}.velocity")
    vel = {_COMPONENTS[c]: _number(ctx, val, f"{key}.velocity.{c}") for c, val in v.items()
           if not isinstance(val, list)}
    tables = {_COMPONENTS[c]: _velocity_table(ctx, val, f"{key}.velocity.{c}")
              for c, val in v.items() if isinstance(val, list)}
    return BoundarySpec(select=sel, velocity=vel, key=key, tables=tables)


def _velocity_table(ctx: _Ctx, raw: list, key: str) -> VelocityProfile:
    """``[[t0, v0], [t1, v1], ...]``: times [s] from 0, non-decreasing (a time given twice
    is a jump of the velocity), velocities [m/s]; linear in between, the last velocity
    held after the last time."""
    if not raw:
        raise ctx.fail("expected a velocity table [[t0, v0], [t1, v1], ...] (time [s], "
                       "velocity [m/s]), got an empty array", key)
    times, values = [], []
    for i, point in enumerate(raw):
        k = f"{key}[{i}]"
        if not isinstance(point, list) or len(point) != 2:
            raise ctx.fail(f"expected a pair [time, velocity], got {_short(point)}", k)
        times.append(_number(ctx, point[0], k))
        values.append(_number(ctx, point[1], k))
        if i == 0 and times[0] != 0.0:
            raise ctx.fail(f"the table must start at time 0, got {times[0]:g} s", k)
        if i and times[i] < times[i - 1]:
            raise ctx.fail(f"times must not decrease: {times[i]:g} s after "
                           f"{times[i - 1]:g} s", k)
        if i > 1 and times[i] == times[i - 2]:
            raise ctx.fail(f"time {times[i]:g} s is given three times (twice makes a jump of "
                           "the velocity; a third has no meaning)", k)
    return VelocityProfile(tuple(times), tuple(values))


def _parse_run(ctx: _Ctx, raw: Any, mortar: bool = False) -> RunSpec:
    r = _table(ctx, raw, "run")
    if not mortar and r.get("formulation") == MORTAR:
        raise ctx.fail(f"formulation \"{MORTAR}\" couples two bodies: name them in "
                       "[[bodies]] and give formulation = \"mortar\" in their [[contact]] "
                       "pair (the [source]/[target] form runs "
                       f"{', '.join(FORMULATIONS)})", "run.formulation")
    if mortar:
        r = {**r, "formulation": FORMULATIONS[0]}  # checked below, replaced by the caller
    allowed = ("formulation", "dt", "steps", "snapshots", "solver", "max_contact_iterations",
               "output_every", "max_active_set_iterations", "max_elements", "friction",
               "max_newton_iterations", "max_cutbacks", "petsc", "threads")
    _check_keys(ctx, r, allowed, ("formulation", "dt", "steps"), "run.")
    formulation = _string(ctx, r["formulation"], "run.formulation", FORMULATIONS)
    friction = _friction(ctx, r, formulation)
    dt = _number(ctx, r["dt"], "run.dt", positive=True)
    steps = _integer(ctx, r["steps"], "run.steps", 1)
    if steps > _MAX_STEPS:
        raise ctx.fail(f"must be <= {_MAX_STEPS}, got {steps}", "run.steps")
    t_end = dt * steps
    if not math.isfinite(t_end):
        raise ctx.fail(f"the run's end time steps * dt = {steps} * {dt:g} s is not a finite "
                       "number", "run.steps")
    snapshots: list[float] = []
    if "snapshots" in r:
        if not isinstance(r["snapshots"], list):
            raise ctx.fail(f"expected an array of times, got {_type_name(r['snapshots'])}",
                           "run.snapshots")
        for i, t in enumerate(r["snapshots"]):
            key = f"run.snapshots[{i}]"
            t = _number(ctx, t, key)
            if t < 0 or t > t_end * (1 + 1e-12):
                raise ctx.fail(f"snapshot time {t:g} s is outside the run (0 to {t_end:g} s)", key)
            k = t / dt  # finite: 0 <= t <= t_end, so k <= steps
            if abs(k - round(k)) > 1e-9 * max(1.0, k):
                raise ctx.fail(f"snapshot time {t:g} s is not a step time (dt = {dt:g} s)", key)
            snapshots.append(t)
    solver = _string(ctx, r.get("solver", "auto"), "run.solver", SOLVERS)
    mci = _integer(ctx, r.get("max_contact_iterations", 20), "run.max_contact_iterations", 1)
    every = _integer(ctx, r.get("output_every", 1), "run.output_every", 1)
    masi = _integer(ctx, r.get("max_active_set_iterations", 50),
                    "run.max_active_set_iterations", 1)
    max_elements = _integer(ctx, r.get("max_elements", RunSpec.max_elements),
                            "run.max_elements", 1)
    newton = _integer(ctx, r.get("max_newton_iterations", RunSpec.max_newton_iterations),
                      "run.max_newton_iterations", 1)
    cutbacks = _integer(ctx, r.get("max_cutbacks", RunSpec.max_cutbacks), "run.max_cutbacks", 0)
    if cutbacks > 30:
        raise ctx.fail(f"must be <= 30, got {cutbacks}", "run.max_cutbacks")
    petsc = _petsc_options(ctx, r.get("petsc", {}))
    threads = (_integer(ctx, r["threads"], "run.threads", 1) if "threads" in r else None)
    return RunSpec(formulation=formulation, dt=dt, steps=steps, snapshots=tuple(snapshots),
                   solver=solver, max_contact_iterations=mci, output_every=every,
                   max_active_set_iterations=masi, max_elements=max_elements,
                   friction=friction, max_newton_iterations=newton,
                   max_cutbacks=cutbacks, petsc=petsc, threads=threads)


#: Largest friction coefficient accepted (mu above 10 is no Coulomb contact anyone meant).
MAX_FRICTION = 10.0


def _friction(ctx: _Ctx, r: dict, formulation: str, key: str = "run.friction") -> float:
    """``run.friction`` (or ``key``): the Coulomb coefficient mu (0 <= mu <= MAX_FRICTION;
    0 when absent), refused for a formulation that takes none."""
    if "friction" not in r:
        return 0.0
    mu = _number(ctx, r["friction"], key)
    if not 0.0 <= mu <= MAX_FRICTION:
        raise ctx.fail(f"the friction coefficient must be between 0 and {MAX_FRICTION:g}, "
                       f"got {mu:g}", key)
    if formulation not in FRICTION_FORMULATIONS:
        raise ctx.fail(f"formulation '{formulation}' takes no friction coefficient; use "
                       f"{' or '.join(repr(f) for f in FRICTION_FORMULATIONS)}", key)
    return mu


def _petsc_options(ctx: _Ctx, raw: Any) -> tuple[tuple[str, str], ...]:
    """``[run.petsc]``: PETSc option names (without the leading ``-``) and their values
    (strings, numbers, booleans), passed to PETSc's options database (docs/scenario.md)."""
    t = _table(ctx, raw, "run.petsc")
    out = []
    for name, value in t.items():
        key = f"run.petsc.{name}"
        if not isinstance(name, str) or not name or name.startswith(("-", "_")) \
                or not name.replace("_", "").isalnum():
            raise ctx.fail("not a PETSc option name (write e.g. ksp_type = \"cg\", without "
                           "the leading '-')", key)
        if _is_bool(value):
            value = "true" if value else "false"
        elif isinstance(value, numbers.Real) or isinstance(value, str):
            value = str(value)
        else:
            raise ctx.fail(f"expected a string, number or boolean, got {_type_name(value)}", key)
        out.append((name, value))
    return tuple(out)


def _parse_output(ctx: _Ctx, raw: Any) -> OutputSpec:
    o = _table(ctx, raw, "output")
    _check_keys(ctx, o, ("section",), (), "output.")
    section = None
    if "section" in o:
        sec = _table(ctx, o["section"], "output.section")
        _check_keys(ctx, sec, ("point", "normal"), ("point", "normal"), "output.section.")
        point = _vec3(ctx, sec["point"], "output.section.point")
        normal = _vec3(ctx, sec["normal"], "output.section.normal", nonzero=True)
        length = math.sqrt(sum(c * c for c in normal))
        if not length > 0 or not math.isfinite(length):
            raise ctx.fail("must be a vector of finite, non-zero length", "output.section.normal")
        section = (point, tuple(c / length for c in normal))
    return OutputSpec(section=section)  # type: ignore[arg-type]


def parse_scenario(data: dict, path: str | Path | None = None, text: str = "") -> Scenario:
    """Validate a scenario given as a dict (a decoded TOML document or built in Python).

    Args:
        data: The document, as :func:`tomllib.loads` returns it: tables are dicts,
            arrays lists (a parameter study can build it in a loop, see README.md).
        path: The scenario file, for messages and for resolving relative mesh paths;
            default ``scenario`` in the current folder.
        text: The file's text (kept so a resumed run can check it is unchanged).

    Raises:
        InputError: on the first problem, naming the key.
    """
    path = Path("scenario" if path is None else path)
    if not isinstance(data, dict):
        raise InputError(f"a scenario must be a dict of tables, got {type(data).__name__} "
                         f"({path.name})")
    ctx = _Ctx(path)
    document = data
    if "bodies" in data or "contact" in data:
        _check_formulation_given(ctx, data)
        if _wants_mortar(data):
            return _parse_mortar(ctx, data, path, text)
        data = _bodies_as_source_target(ctx, data)
    _check_keys(ctx, data, ("run", "target", "source", "output"), ("run", "target", "source"),
                "")
    run = _parse_run(ctx, data["run"])
    output = _parse_output(ctx, data["output"]) if "output" in data else OutputSpec()
    t = _table(ctx, data["target"], "target")
    _check_keys(ctx, t, ("mesh",), ("mesh",), "target.")
    target = TargetSpec(mesh=_parse_mesh(ctx, t["mesh"], "target.mesh", path.parent,
                                         run.max_elements, rigid=True))

    source = _parse_solid(ctx, data["source"], path, run)
    return _with_bodies(ctx, Scenario(path=path, run=run, target=target, source=source,
                                      text=text, output=output,
                                      data=copy.deepcopy(document)))


def _parse_solid(ctx: _Ctx, raw: Any, path: Path, run: RunSpec) -> SourceSpec:
    """A deformable body's table (``[source]``; a ``[[bodies]]`` entry through
    ``ctx.alias``): mesh, material, element, boundary."""
    s = _table(ctx, raw, "source")
    _check_keys(ctx, s, ("mesh", "material", "element", "boundary"), ("mesh", "material"),
                "source.")
    if "boundary" not in s:
        raise ctx.fail(_NO_MOTION, "source.boundary")
    mesh = _parse_mesh(ctx, s["mesh"], "source.mesh", path.parent, run.max_elements)
    mat = _table(ctx, s["material"], "source.material")
    model = _string(ctx, mat.get("model", DEFAULT_MATERIAL), "source.material.model",
                    MATERIALS)
    mcls = get_material(model)
    params, builder = parameter_set(mcls, [k for k in mat if k != "model"])
    _check_keys(ctx, mat, ("model", *params), params, "source.material.")
    if builder is not None:  # e.g. neo-hookean from (mu, kappa): to its (E, nu)
        vals = {k: _number(ctx, mat[k], f"source.material.{k}", positive=True)
                for k in params}
        try:
            built = getattr(mcls, builder)(**vals)
        except InputError as exc:
            # each value is positive (checked above): what is left is how they compare,
            # said at the set's last key (neo-hookean: kappa against mu)
            raise ctx.fail(str(exc), f"source.material.{params[-1]}") from None
        mat = {"model": model, "E": built.E, "nu": built.nu}
    linear = get_material(model).is_linear
    if run.formulation == MORTAR:
        if not linear:  # the mortar stepper is small strain
            raise ctx.fail(f"formulation \"{MORTAR}\" is small strain: linear-elastic "
                           f"materials only, not material model '{model}'",
                           "source.material.model")
    elif not get_formulation(run.formulation).accepts(linear):
        raise ctx.fail(get_formulation(run.formulation).refusal(model), "source.material.model")
    if not linear and run.friction > 0.0:
        # the finite-strain stepper has no friction: refused rather than run frictionless
        raise ctx.fail(f"Coulomb friction is not available at finite strain yet (material "
                       f"model '{model}'); use a linear-elastic material or run.friction = 0",
                       "run.friction")
    E = _number(ctx, mat["E"], "source.material.E")
    if E <= 0:
        raise ctx.fail(f"Young's modulus must be > 0 Pa, got {E:g}", "source.material.E")
    if not E_RANGE[0] <= E <= E_RANGE[1]:
        raise ctx.fail(f"Young's modulus {E:g} Pa is outside the supported {E_RANGE[0]:g} to "
                       f"{E_RANGE[1]:g} Pa", "source.material.E")
    nu = _number(ctx, mat["nu"], "source.material.nu")
    if not -1.0 < nu < 0.5:
        raise ctx.fail(f"Poisson's ratio must lie in (-1, 0.5), got {nu:g}", "source.material.nu")
    try:  # the law's own range (neo-hookean: nu >= 0)
        mcls.check_constants(E, nu)
    except InputError as exc:
        raise ctx.fail(str(exc), "source.material.nu") from None
    element = _string(ctx, s.get("element", "tet4"), "source.element", ELEMENTS)
    if element == "tet4" and nu > TET4_MAX_NU:
        # linear tets lock in volume: the stiffness, hence the contact force, grows as
        # 1 / (1 - 2 nu) (ball on a plate: 2.1 times tet10's force at 0.495, 34 times at
        # 0.4999), a wrong result with no sign of it
        raise ctx.fail(f"Poisson's ratio {nu!r} is too close to 0.5 for tet4 elements, "
                       "which lock in volume (the contact force would come out several "
                       f"times too large); use element = \"tet10\", or nu <= {TET4_MAX_NU:g}",
                       "source.material.nu")
    braw = s["boundary"]
    if isinstance(braw, dict):
        braw = [braw]
    if not isinstance(braw, list) or not braw:
        raise ctx.fail(_NO_MOTION, "source.boundary")
    boundary = tuple(_parse_boundary(ctx, b, f"source.boundary[{i}]") for i, b in enumerate(braw))
    for b in boundary:
        if b.tables and not linear:
            c = "xyz"[min(b.tables)]
            raise ctx.fail(f"velocity tables are not available at finite strain yet "
                           f"(material model '{model}'); give a constant velocity",
                           f"{b.key}.velocity.{c}")
        if b.tables and run.formulation not in TABLE_FORMULATIONS:
            c = "xyz"[min(b.tables)]
            raise ctx.fail(f"a velocity table needs formulation "
                           f"{' or '.join(repr(f) for f in TABLE_FORMULATIONS)} (the "
                           f"formulation is '{run.formulation}'); give a constant velocity",
                           f"{b.key}.velocity.{c}")
    source = SourceSpec(mesh=mesh, E=E, nu=nu, element=element, boundary=boundary,
                        material_model=model)
    return source


# --------------------------------------------------------------------------- [[bodies]]

_NAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-")
_KINDS = ("deformable", "rigid")
_BODY_KEYS = {"deformable": ("name", "kind", "mesh", "material", "element", "boundary"),
              "rigid": ("name", "kind", "mesh", "motion")}
_CONTACT_OPTIONS = ("formulation", "max_contact_iterations", "max_active_set_iterations",
                    "friction")
#: what the run computes today, said in every refusal of another set of bodies
SUPPORTED_BODIES = ("this tetcontact runs exactly one deformable body against one fixed rigid "
                    "body, with one [[contact]] pair between them, or two bodies (at least "
                    "one deformable) in one [[contact]] pair with formulation = \"mortar\"")


def _check_body(ctx: _Ctx, b: dict, kind: str, i: int, names: dict[str, int]) -> None:
    """The keys of ``bodies[i]`` of ``kind``, its name (unique: recorded in ``names``) and,
    for a deformable body, that it has a prescribed motion."""
    p = f"bodies[{i}]"
    if kind == "rigid":
        for k in ("material", "element", "boundary"):
            if k in b:
                raise ctx.fail(f"a rigid body takes no '{k}' (only a deformable body has "
                               "a material, an element and a boundary; a rigid body has "
                               "a motion)", f"{p}.{k}")
    _check_keys(ctx, b, _BODY_KEYS[kind], ("name", "kind", "mesh"), f"{p}.")
    name = _body_name(ctx, b["name"], f"{p}.name")
    if name in names:
        raise ctx.fail(f"body name '{name}' is given twice (bodies[{names[name]}] and "
                       f"{p}); each body needs its own name", f"{p}.name")
    names[name] = i
    if kind == "deformable" and "boundary" not in b:
        raise ctx.fail(f"body '{name}' has no prescribed motion: add a [[bodies.boundary]] "
                       "entry (without one, rigid-body motion is possible and the system "
                       "is singular)", f"{p}.boundary")


def _body_name(ctx: _Ctx, value: Any, key: str) -> str:
    """A body name: it names output files, so letters, digits, '_' and '-' only."""
    name = _string(ctx, value, key)
    stem, _, tail = name.rpartition("_")
    if (not name or len(name) > 64 or not set(name) <= _NAME_CHARS or not name[0].isalpha()
            or (stem and tail.isdigit())):
        raise ctx.fail(f"invalid body name {_short(name)}: it names the output files, so give "
                       "1 to 64 letters, digits, '_' or '-', starting with a letter and not "
                       "ending in '_' and digits (the step numbers)", key)
    return name


def _rigid_velocity(ctx: _Ctx, raw: Any, key: str) -> str | None:
    """A rigid body's ``motion = { velocity = { x, y, z } }``: each component a number
    [m/s] or a velocity table ``[[t, v], ...]`` (``_velocity_table``, as for a deformable
    body's boundary). Returns None when the body stays fixed (every component zero at all
    times), else the motion in words for the refusal (a moving rigid body is not run)."""
    m = _table(ctx, raw, key)
    _check_keys(ctx, m, ("velocity",), ("velocity",), f"{key}.")
    v = _table(ctx, m["velocity"], f"{key}.velocity")
    _check_keys(ctx, v, ("x", "y", "z"), (), f"{key}.velocity.")
    out: list[float] = [0.0, 0.0, 0.0]
    tables = []
    for c, val in v.items():
        k = f"{key}.velocity.{c}"
        if isinstance(val, list):
            prof = _velocity_table(ctx, val, k)
            if any(prof.values):
                points = [list(p) for p in zip(prof.times, prof.values, strict=True)]
                tables.append(f"{c} = {points}")
        else:
            out[_COMPONENTS[c]] = _number(ctx, val, k)
    if tables:
        return "velocity table " + ", ".join(tables) + " [s, m/s]"
    return f"velocity {out} m/s" if any(out) else None


def _check_formulation_given(ctx: _Ctx, data: dict) -> None:
    """A [[bodies]] document's formulation, checked before the set of bodies (which
    depends on it: two deformable bodies need "mortar"): each one given, in a [[contact]]
    entry or in [run], is a known name (did-you-mean at its key), and one is given.

    Raises:
        InputError: an unknown formulation, or none given (at ``contact[0].formulation``).
    """
    choices = (*FORMULATIONS, MORTAR)
    craw = data.get("contact")
    entries = [craw] if isinstance(craw, dict) else craw if isinstance(craw, list) else []
    run = data.get("run")
    given = False
    for j, c in enumerate(entries):
        if isinstance(c, dict) and "formulation" in c:
            _string(ctx, c["formulation"], f"contact[{j}].formulation", choices)
            given = True
    if isinstance(run, dict) and "formulation" in run:
        _string(ctx, run["formulation"], "run.formulation", choices)
        given = True
    if not given and entries and isinstance(run, dict):
        raise ctx.fail(f"missing required key 'formulation' (one of {', '.join(choices)}; "
                       "in the [[contact]] pair or in [run])", "contact[0].formulation")


def _bodies_as_source_target(ctx: _Ctx, data: dict) -> dict:
    """Check a ``[[bodies]]`` / ``[[contact]]`` document and translate it into the
    ``[source]`` / ``[target]`` form that the run computes (one deformable body against one
    fixed rigid body), so both forms are parsed and run by the same code. ``ctx.alias``
    then maps ``source``/``target`` to the bodies' keys for every later message.

    Raises:
        InputError: a bad key or value, or a set of bodies the run does not support yet.
    """
    for old in ("source", "target"):
        if old in data:
            raise ctx.fail(f"[{old}] and [[bodies]] are two forms of the same thing; give "
                           "the bodies either as [source]/[target] or as [[bodies]]", old)
    _check_keys(ctx, data, ("run", "bodies", "contact", "output"), ("run", "bodies", "contact"),
                "")
    raw = data["bodies"]
    if not isinstance(raw, list) or not raw or not all(isinstance(b, dict) for b in raw):
        raise ctx.fail(f"expected an array of tables ([[bodies]]), got {_type_name(raw)}",
                       "bodies")
    for i, b in enumerate(raw):
        if "kind" not in b:
            raise ctx.fail("missing required key 'kind' (\"deformable\" or \"rigid\")",
                           f"bodies[{i}].kind")
        _string(ctx, b["kind"], f"bodies[{i}].kind", _KINDS)
    kinds = [b["kind"] for b in raw]
    counts = f"{kinds.count('deformable')} deformable and {kinds.count('rigid')} rigid"
    if sorted(kinds) != ["deformable", "rigid"]:  # said first: what a user tries first
        raise ctx.fail(f"{len(raw)} bodies ({counts}): {SUPPORTED_BODIES}", "bodies")
    names: dict[str, int] = {}
    for i, (b, kind) in enumerate(zip(raw, kinds, strict=True)):
        _check_body(ctx, b, kind, i, names)
    i_src, i_tgt = kinds.index("deformable"), kinds.index("rigid")
    if "motion" in raw[i_tgt]:
        v = _rigid_velocity(ctx, raw[i_tgt]["motion"], f"bodies[{i_tgt}].motion")
        if v is not None:
            raise ctx.fail(f"a moving rigid body ({v}): {SUPPORTED_BODIES}; drive the "
                           "deformable body by the opposite motion instead",
                           f"bodies[{i_tgt}].motion.velocity")

    craw = data["contact"]
    if isinstance(craw, dict):
        craw = [craw]
    if not isinstance(craw, list) or not all(isinstance(c, dict) for c in craw):
        raise ctx.fail(f"expected an array of tables ([[contact]]), got {_type_name(craw)}",
                       "contact")
    if len(craw) != 1:
        raise ctx.fail(f"{len(craw)} contact pairs: {SUPPORTED_BODIES}", "contact")
    c = craw[0]
    _check_keys(ctx, c, ("pair", *_CONTACT_OPTIONS), ("pair",), "contact[0].")
    pair = c["pair"]
    if (not isinstance(pair, list) or len(pair) != 2
            or not all(isinstance(n, str) for n in pair)):
        raise ctx.fail(f"expected an array of two body names, got {_short(pair)}",
                       "contact[0].pair")
    for n in pair:
        if n not in names:
            raise ctx.fail(f"unknown body {_short(n)}; the bodies are {', '.join(names)}",
                           "contact[0].pair")
    if pair[0] == pair[1]:
        raise ctx.fail(f"a body cannot be in contact with itself ('{pair[0]}')",
                       "contact[0].pair")
    run = _table(ctx, data["run"], "run")
    run = dict(run)
    for k in _CONTACT_OPTIONS:
        if k not in c:
            continue
        if k in run:
            raise ctx.fail(f"'{k}' is given in [run] and in [[contact]]; give it once",
                           f"contact[0].{k}")
        if k == "formulation":
            run[k] = _string(ctx, c[k], f"contact[0].{k}", FORMULATIONS)
        elif k == "friction":
            run[k] = c[k]
        else:
            run[k] = _integer(ctx, c[k], f"contact[0].{k}", 1)
    if "friction" in c:  # checked here, so that the message names [[contact]]
        _friction(ctx, {"friction": c["friction"]}, str(run.get("formulation", "")),
                  "contact[0].friction")
    ctx.alias = {"source": f"bodies[{i_src}]", "target": f"bodies[{i_tgt}]"}
    src, tgt = raw[i_src], raw[i_tgt]
    out = {"run": run,
           "source": {k: v for k, v in src.items() if k not in ("name", "kind")},
           "target": {k: v for k, v in tgt.items() if k not in ("name", "kind", "motion")}}
    if "output" in data:
        out["output"] = data["output"]
    return out


def _with_bodies(ctx: _Ctx, scenario: Scenario) -> Scenario:
    """``scenario`` with its named bodies and its contact pair (both forms)."""
    doc = scenario.data or {}
    if "bodies" in doc:
        raw = doc["bodies"]
        i_src = next(i for i, b in enumerate(raw) if b["kind"] == "deformable")
        i_tgt = 1 - i_src
        names = {i_src: raw[i_src]["name"], i_tgt: raw[i_tgt]["name"]}
        craw = doc["contact"]
        c = craw if isinstance(craw, dict) else craw[0]
        key = "contact[0]"
    else:
        i_src, i_tgt, names, c, key = 1, 0, {1: "source", 0: "target"}, {}, "run"
    src = scenario.source
    boundary = tuple(dataclasses.replace(b, key=ctx.key(b.key)) for b in src.boundary)
    source = dataclasses.replace(src, boundary=boundary)
    bodies = {
        i_src: BodySpec(name=names[i_src], kind="deformable", key=ctx.key("source"),
                        mesh=src.mesh, solid=source),
        i_tgt: BodySpec(name=names[i_tgt], kind="rigid", key=ctx.key("target"),
                        mesh=scenario.target.mesh),
    }
    run = scenario.run
    contact = ContactSpec(pair=(names[i_src], names[i_tgt]), formulation=run.formulation,
                          max_contact_iterations=run.max_contact_iterations,
                          max_active_set_iterations=run.max_active_set_iterations,
                          key=key if any(k in c for k in _CONTACT_OPTIONS) else "run",
                          friction=run.friction)
    return dataclasses.replace(scenario, source=source, bodies=(bodies[0], bodies[1]),
                               contacts=(contact,))


def with_solver(scenario: Scenario, solver: str) -> Scenario:
    """``scenario`` with ``run.solver`` replaced (the command line's ``--solver``).

    Raises:
        InputError: an unknown solver name.
    """
    if solver not in SOLVERS:
        raise InputError(f"unknown solver {solver!r}; expected one of {', '.join(SOLVERS)} "
                         "(solver)")
    return dataclasses.replace(scenario, run=dataclasses.replace(scenario.run, solver=solver))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Raises:
        InputError: file missing or unreadable, TOML syntax error (with its line), or any
            schema problem (naming the key).
    """
    from tetcontact.io.paths import not_regular_file_reason

    path = Path(path)
    reason = not_regular_file_reason(path)
    if reason == "does not exist":
        raise InputError(f"scenario file not found ({path})")
    if reason == "is a directory, not a file":
        raise InputError(f"scenario path is a directory, not a file ({path})")
    if reason and not reason.startswith(("cannot be read", "is not a valid path")):
        raise InputError(f"scenario file {reason} ({path})")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"scenario file not found ({path})") from None
    except IsADirectoryError:
        raise InputError(f"scenario path is a directory, not a file ({path})") from None
    except UnicodeDecodeError:
        raise InputError(f"scenario file is not UTF-8 text ({path})") from None
    except OSError as exc:
        raise InputError(f"cannot read scenario file: {exc.strerror or exc} ({path})") from None
    except ValueError as exc:  # e.g. a NUL byte in the path
        raise InputError(f"cannot read scenario file: {exc} ({path!r})") from None
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise InputError(f"invalid TOML: arrays or tables nested too deeply ({path.name}, "
                         "syntax)") from None
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        line = getattr(exc, "lineno", None)
        where = f"line {line}" if line else "syntax"
        if "(at line" in msg:
            head, _, tail = msg.partition(" (at line ")
            msg = head
            if line is None:
                where = "line " + tail.split(",")[0].rstrip(")")
                line = int(where[5:]) if where[5:].isdigit() else None
        hint = ""
        if line and _opens_inline_table(text, line):
            hint = ("; an inline table { ... } must be on one line in TOML 1.0 "
                    "(docs/scenario.md, \"Inline tables are one line\")")
        raise InputError(f"invalid TOML: {msg}{hint} ({path.name}, {where})") from None
    return parse_scenario(data, path, text)


def _opens_inline_table(text: str, line: int) -> bool:
    """Whether line ``line`` (1-based) of ``text`` leaves an inline table ``{`` open at
    its end (outside strings and comments): a table continued on the next line, which
    TOML 1.0 does not allow (tomllib then says "Invalid initial character for a key
    part")."""
    lines = text.splitlines()
    if not 1 <= line <= len(lines):
        return False
    depth, quote, i, row = 0, "", 0, lines[line - 1]
    while i < len(row):
        c = row[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 1
            elif c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == "#":
            break
        elif c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
        i += 1
    return depth > 0


# --------------------------------------------------------------------------- mortar pairs

_MORTAR_CONTACT_KEYS = ("pair", "formulation", "slave", "max_active_set_iterations")
_MORTAR_ONLY = ("the mortar run takes exactly two bodies and one [[contact]] pair between "
                "them")


def _wants_mortar(data: dict) -> bool:
    """Whether a [[bodies]] document asks for the mortar formulation (in a [[contact]]
    pair or in [run])."""
    craw = data.get("contact")
    entries = [craw] if isinstance(craw, dict) else craw if isinstance(craw, list) else []
    run = data.get("run")
    return (any(isinstance(c, dict) and c.get("formulation") == MORTAR for c in entries)
            or (isinstance(run, dict) and run.get("formulation") == MORTAR))


def _parse_mortar(ctx: _Ctx, data: dict, path: Path, text: str) -> Scenario:
    """A [[bodies]] / [[contact]] document with formulation = "mortar": two bodies, at
    least one deformable (each deformable body parsed as a [source] table is, its keys
    reported as ``bodies[i]...``), one pair; the second body may be rigid and fixed.

    ``Scenario.source`` is the first deformable body's table and ``Scenario.target`` the
    other body's mesh (the fingerprint of a resumed run reads both mesh files); the run
    reads ``Scenario.bodies`` and ``Scenario.contacts``.
    """
    for old in ("source", "target"):
        if old in data:
            raise ctx.fail(f"[{old}] and [[bodies]] are two forms of the same thing; give "
                           "the bodies either as [source]/[target] or as [[bodies]]", old)
    _check_keys(ctx, data, ("run", "bodies", "contact", "output"), ("run", "bodies", "contact"),
                "")
    output = _parse_output(ctx, data["output"]) if "output" in data else OutputSpec()
    raw = data["bodies"]
    if not isinstance(raw, list) or not raw or not all(isinstance(b, dict) for b in raw):
        raise ctx.fail(f"expected an array of tables ([[bodies]]), got {_type_name(raw)}",
                       "bodies")
    craw = data["contact"]
    if isinstance(craw, dict):
        craw = [craw]
    if not isinstance(craw, list) or not craw or not all(isinstance(c, dict) for c in craw):
        raise ctx.fail(f"expected an array of tables ([[contact]]), got {_type_name(craw)}",
                       "contact")
    names: dict[str, int] = {}
    kinds: list[str] = []
    for i, b in enumerate(raw):
        p = f"bodies[{i}]"
        if "kind" not in b:
            raise ctx.fail("missing required key 'kind' (\"deformable\" or \"rigid\")",
                           f"{p}.kind")
        kind = _string(ctx, b["kind"], f"{p}.kind", _KINDS)
        kinds.append(kind)
        _check_body(ctx, b, kind, i, names)
    pairs = []
    for j, c in enumerate(craw):
        key = f"contact[{j}]"
        pair = c.get("pair")
        if pair is None:
            raise ctx.fail("missing required key 'pair'", f"{key}.pair")
        if (not isinstance(pair, list) or len(pair) != 2
                or not all(isinstance(n, str) for n in pair)):
            raise ctx.fail(f"expected an array of two body names, got {_short(pair)}",
                           f"{key}.pair")
        for n in pair:
            if n not in names:
                raise ctx.fail(f"unknown body {_short(n)}; the bodies are {', '.join(names)}",
                               f"{key}.pair")
        if pair[0] == pair[1]:
            raise ctx.fail(f"a body cannot be in contact with itself ('{pair[0]}')",
                           f"{key}.pair")
        if all(kinds[names[n]] == "rigid" for n in pair):
            raise ctx.fail(f"'{pair[0]}' and '{pair[1]}' are both rigid: a contact pair needs "
                           "at least one deformable body", f"{key}.pair")
        pairs.append(pair)
    seen: dict[str, int] = {}
    for j, pair in enumerate(pairs):
        for n in pair:
            if n in seen:
                raise ctx.fail(f"body '{n}' is in two contact pairs (contact[{seen[n]}] and "
                               f"contact[{j}]): {_MORTAR_ONLY}", f"contact[{j}].pair")
            seen[n] = j
    if len(craw) != 1:
        raise ctx.fail(f"{len(craw)} contact pairs: {_MORTAR_ONLY}", "contact")
    if len(raw) != 2:
        extra = next(n for n in names if n not in pairs[0])
        raise ctx.fail(f"{len(raw)} bodies, '{extra}' in no contact pair: {_MORTAR_ONLY}",
                       "bodies")
    c = craw[0]
    run_raw = dict(_table(ctx, data["run"], "run"))
    for k, where in (("contact[0].friction", c), ("run.friction", run_raw)):
        if "friction" in where:
            raise ctx.fail(f"formulation \"{MORTAR}\" is frictionless: Coulomb friction "
                           "between two bodies is not available yet (it is for a deformable "
                           "body against a fixed rigid one, formulation \"coulomb\")", k)
    _check_keys(ctx, c, _MORTAR_CONTACT_KEYS, ("pair",), "contact[0].")
    for k in ("formulation", "max_active_set_iterations"):
        if k in c and k in run_raw:
            raise ctx.fail(f"'{k}' is given in [run] and in [[contact]]; give it once",
                           f"contact[0].{k}")
    form = c.get("formulation", run_raw.get("formulation"))
    key = "contact[0].formulation" if "formulation" in c else "run.formulation"
    if form != MORTAR:
        raise ctx.fail(f"formulation {_short(form)} with formulation = \"mortar\" elsewhere; "
                       "give \"mortar\" once, in [[contact]]", key)
    run_raw["formulation"] = MORTAR
    if "max_active_set_iterations" in c:
        run_raw["max_active_set_iterations"] = _integer(
            ctx, c["max_active_set_iterations"], "contact[0].max_active_set_iterations", 1)
    if "max_contact_iterations" in run_raw:
        raise ctx.fail("not used by the mortar formulation (its active set is bounded by "
                       "max_active_set_iterations)", "run.max_contact_iterations")
    run = dataclasses.replace(_parse_run(ctx, run_raw, mortar=True), formulation=MORTAR)
    slave = None
    if "slave" in c:
        slave = _string(ctx, c["slave"], "contact[0].slave")
        if slave not in pairs[0]:
            raise ctx.fail(f"slave {_short(slave)} is not a body of the pair "
                           f"({', '.join(pairs[0])})", "contact[0].slave")
        if kinds[names[slave]] != "deformable":
            raise ctx.fail(f"slave '{slave}' is rigid; the slave carries the contact "
                           "pressure and must be deformable", "contact[0].slave")
    bodies = []
    for i, b in enumerate(raw):
        ctx.alias = {"source": f"bodies[{i}]", "target": f"bodies[{i}]"}
        if kinds[i] == "deformable":
            solid = _parse_solid(ctx, {k: v for k, v in b.items() if k not in ("name", "kind")},
                                 path, run)
            solid = dataclasses.replace(solid, boundary=tuple(
                dataclasses.replace(x, key=ctx.key(x.key)) for x in solid.boundary))
            bodies.append(BodySpec(name=b["name"], kind="deformable", key=f"bodies[{i}]",
                                   mesh=solid.mesh, solid=solid))
        else:
            mesh = _parse_mesh(ctx, b["mesh"], "target.mesh", path.parent, run.max_elements,
                               rigid=True)
            v = _rigid_velocity(ctx, b["motion"], "target.motion") if "motion" in b else None
            if v is not None:
                raise ctx.fail(f"a moving rigid body ({v}): the mortar "
                               "run keeps a rigid body fixed; drive the deformable body",
                               "target.motion.velocity")
            bodies.append(BodySpec(name=b["name"], kind="rigid", key=f"bodies[{i}]",
                                   mesh=mesh))
    ctx.alias = {}
    first = next(b for b in bodies if b.kind == "deformable")
    other = next(b for b in bodies if b is not first)
    contact = ContactSpec(pair=(pairs[0][0], pairs[0][1]), formulation=MORTAR,
                          max_contact_iterations=run.max_contact_iterations,
                          max_active_set_iterations=run.max_active_set_iterations,
                          key="contact[0]", slave=slave)
    return Scenario(path=path, run=run, target=TargetSpec(mesh=other.mesh),
                    source=first.solid, text=text, data=copy.deepcopy(data),
                    bodies=tuple(bodies), contacts=(contact,), output=output)


def locking_warnings(scenario: Scenario) -> list[str]:
    """One warning per deformable tet4 body whose Poisson's ratio is above
    ``TET4_WARN_NU``: linear tetrahedra lock in volume as nu nears 0.5, so the contact
    force comes out too large, by the factor measured in ``TET4_LOCKING`` (the run goes
    on: the result is usable with that error in mind; tet10 does not lock).

    Returns:
        One line per such body, naming its keys (``source.material.nu``,
        ``bodies[i].element``); empty for a run without one. The run prints each once
        and keeps it in summary.json ``warnings``.
    """
    out = []
    for b in scenario.bodies:
        s = b.solid
        if s is None or s.element != "tet4" or not s.nu > TET4_WARN_NU:
            continue
        pts = TET4_LOCKING
        i = next((k for k in range(1, len(pts)) if s.nu <= pts[k][0]), len(pts) - 1)
        w = (s.nu - pts[i - 1][0]) / (pts[i][0] - pts[i - 1][0])
        fine, coarse = ((1 - w) * pts[i - 1][j] + w * pts[i][j] for j in (1, 2))
        fine_mm, coarse_mm = (f"{h * 1e3:g}" for h in TET4_LOCKING_SIZES)
        out.append(f"warning: tet4 elements lock in volume at nu = {s.nu:g} "
                   f"({b.key}.material.nu): the contact force comes out too large, "
                   f"{fine:.2f} to {coarse:.2f} times tet10's (measured on a hemisphere "
                   f"pressed on a rigid flat, {fine_mm} and {coarse_mm} mm elements at the "
                   "contact: docs/scenario.md, \"Volumetric locking of tet4\"); set "
                   f"element = \"tet10\" ({b.key}.element)")
    return out


def is_mortar(scenario: Scenario) -> bool:
    """Whether ``scenario`` is run by the mortar formulation (two bodies, one pair)."""
    return any(c.formulation == MORTAR for c in scenario.contacts)
