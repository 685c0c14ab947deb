"""``[run]`` and ``[[contact]]``: the time stepping and limits, and each formulation's
options (``FORMULATION_OPTIONS``; a new formulation is a model here and a line in
``stepping.registry``), as the discriminated unions ``LegacyRun`` and ``Contact``."""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar, Literal

from pydantic import AfterValidator, BaseModel, Field, PlainValidator, create_model, model_validator

from tetcontact.scenario.fields import (
    MAX_STEPS,
    SOLVERS,
    THERMAL_MODES,
    Fraction,
    Friction,
    Int,
    Number,
    Positive,
    Str,
    Table,
    pair_names,
    petsc_names,
    petsc_value,
    tagged_union,
)
from tetcontact.scenario.formulations import (
    FORMULATIONS,
    FRICTION_FORMULATIONS,
    MORTAR,
    PAIR_FORMULATIONS,
)
from tetcontact.scenario.messages import KeyedError, refuse_key
from tetcontact.scenario.thermal_tables import Conductance

__all__ = ["CONTACT_MODELS", "Contact", "ContactTable", "CoulombOptions", "FORMULATION_OPTIONS",
           "FormulationOptions", "FrictionlessOptions", "LegacyRun", "MortarOptions",
           "PaperOptions", "RUN_OPTION_KEYS", "RunTable"]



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
    #: the part of the frictional heat that enters the deformable body [-] (run.thermal
    #: with friction; None: 0.5)
    heat_partition: Fraction | None = None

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
    max_newton_iterations: Int(1) = 30  # finite strain: Newton iterations per sub-step
    max_cutbacks: Int(0, 30) = 6  # finite strain: halvings of dt per step before exit 3


class MortarOptions(FormulationOptions):
    contact_only: ClassVar[tuple[str, ...]] = ("slave",)
    refused: ClassVar[dict[str, str]] = {
        "max_contact_iterations": "not used by the mortar formulation (its active set is "
                                  "bounded by max_active_set_iterations)"}
    max_active_set_iterations: Int(1) = 50
    friction: Friction = 0.0  # Coulomb coefficient mu of the pair (stepping/mortar_friction.py)
    #: the slave body as given; None: the run takes the finer mesh
    slave: Str | None = None
    max_newton_iterations: Int(1) = 30  # a Neo-Hookean body: Newton iterations per solve
    max_cutbacks: Int(0, 30) = 6  # a Neo-Hookean body: halvings of dt per step before exit 3


#: Each formulation's options (the keys of its ``[[contact]]`` pair, or of ``[run]``)
FORMULATION_OPTIONS: dict[str, type[FormulationOptions]] = {
    "paper": PaperOptions, "frictionless": FrictionlessOptions, "coulomb": CoulombOptions,
    MORTAR: MortarOptions}
assert set(FORMULATION_OPTIONS) == set(PAIR_FORMULATIONS), "a formulation without options"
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
    petsc: Annotated[dict[str, Annotated[str, PlainValidator(petsc_value)]],
                     AfterValidator(petsc_names)] = ()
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

    pair: Annotated[tuple[str, str], PlainValidator(pair_names)]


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
LegacyRun = tagged_union(_RUNS, "formulation", FORMULATIONS, _formulation_tag("run", FORMULATIONS))
_CONTACTS = _variants(ContactTable, "contact")
#: the contact pair's model of each formulation
CONTACT_MODELS = {t.split(":", 1)[1]: m for t, m in _CONTACTS.items()}
Contact = tagged_union(_CONTACTS, "formulation", PAIR_FORMULATIONS,
                 _formulation_tag("contact", PAIR_FORMULATIONS),
                 f" (one of {', '.join(PAIR_FORMULATIONS)}; in the [[contact]] pair or in "
                 "[run])")
