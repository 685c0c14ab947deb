"""The two forms of a scenario document, and what needs more than one table to check.

The [source]/[target] form (:class:`LegacyDocument`) and the [[bodies]] / [[contact]]
form (:class:`BodiesDocument`) are both read as :class:`Parts`: a ``[run]``, bodies and
contact pairs, each with its key in the file. :func:`check_document` then checks the set
of bodies, the pairs, the materials against the formulation and the generated meshes
against ``run.max_elements``, for both forms alike; every refusal is a
``messages.KeyedError`` at its key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar

from pydantic import BaseModel, BeforeValidator, Field, ValidationInfo, model_validator

from tetcontact.materials.registry import get_material
from tetcontact.scenario.messages import KeyedError, Loc, short
from tetcontact.scenario.schema import (
    CONTACT_MODELS,
    FORMULATIONS,
    MORTAR,
    RUN_OPTION_KEYS,
    TABLE_FORMULATIONS,
    Body,
    Contact,
    DeformableBody,
    LegacyRun,
    Output,
    RigidBody,
    RunTable,
    Shaped,
    Solid,
    Table,
    Target,
    Velocity,
    as_list,
    bodies_refusal,
    material_refusal,
    rigid_refusal,
)
from tetcontact.scenario.thermal_checks import check_thermal

__all__ = ["BodiesDocument", "LegacyDocument", "Parts", "SUPPORTED_BODIES", "check_document"]

#: what the node-to-surface formulations compute, said in every refusal of another set of
#: bodies for them (which sets they take: ``stepping.registry``, ``Formulation.refusal_of``)
SUPPORTED_BODIES = (f"the node-to-surface formulations ({', '.join(FORMULATIONS)}) run "
                    "exactly one deformable body against one rigid body (held, moving or "
                    "load-controlled), with one "
                    "[[contact]] pair between them; any other set of bodies and pairs runs "
                    f"every pair by formulation = \"{MORTAR}\" (the default when the bodies "
                    "are not one deformable and one rigid)")

#: a mortar stepper's options that hold for the whole system of pairs (one value)
SYSTEM_OPTION_KEYS = ("max_active_set_iterations", "max_newton_iterations", "max_cutbacks")


def default_formulation(bodies: Any) -> str | None:
    """The formulation of a pair that names none (docs/scenario.md, "Many bodies and
    pairs"): None (it must be given: "paper", "frictionless" or "coulomb") for one
    deformable body and one rigid body, else "mortar". ``bodies``: the document's
    ``[[bodies]]`` as written (None when they are not a list of tables)."""
    if not isinstance(bodies, list) or not all(isinstance(b, Mapping) for b in bodies):
        return None
    kinds = sorted(str(b.get("kind")) for b in bodies)
    return None if kinds == ["deformable", "rigid"] else MORTAR


@dataclass(frozen=True)
class Parts:
    """A validated document as the run reads it, whichever form it came in.

    Attributes:
        run: The ``[run]`` table (its formulation options are the pairs').
        bodies: ``(key, body)`` in file order; the key is where the body is written
            (``("bodies", 1)``; ``("source",)`` and ``("target",)`` in the old form).
        contacts: ``(key, pair)``: a ``schema.Contact`` variant with its formulation's
            options (the old form: one pair source-target, key ``("run",)``).
        output: The ``[output]`` table.
        legacy: Whether the document is the [source]/[target] form.
    """

    run: RunTable
    bodies: list[tuple[Loc, BaseModel]]
    contacts: list[tuple[Loc, BaseModel]]
    output: Output
    legacy: bool

    @property
    def mortar(self) -> bool:
        return any(c.formulation == MORTAR for _, c in self.contacts)


def _velocity_words(velocity: Velocity | None, unit: str) -> tuple[list[float], list[str]]:
    out, tables = [0.0, 0.0, 0.0], []
    if velocity is None:
        return out, tables
    for i, v in velocity.components().items():
        if isinstance(v, float):
            out[i] = v
        elif any(v.values):
            points = [list(p) for p in zip(v.times, v.values, strict=True)]
            tables.append(f"{'xyz'[i]} = {points}")
    return out, tables


def rigid_motion(motion: Any, load: Any = None) -> str | None:
    """A rigid body's motion and load in words for a refusal (where a moving rigid body
    is not run), or None when it stays fixed (every component zero at all times, no
    load)."""
    words = []
    for name, unit in (("velocity", "m/s"), ("angular_velocity", "rad/s")):
        out, tables = _velocity_words(getattr(motion, name, None) if motion else None, unit)
        if tables:
            words.append(f"{name} table " + ", ".join(tables) + f" [s, {unit}]")
        elif any(out):
            words.append(f"{name} {out} {unit}")
    if load is not None:
        given = [f"{k}.{'xyz'[i]}" for k in ("force", "moment")
                 if getattr(load, k, None) is not None
                 for i in getattr(load, k).components()]
        words.append("load " + ", ".join(given))
    return "; ".join(words) or None


def _moving_key(b: Any) -> Loc:
    """The key of what makes rigid body ``b`` move: its load, else its motion."""
    if b.load is not None:
        return ("load", "force" if b.load.force is not None else "moment")
    return ("motion", "velocity" if b.motion.velocity is not None else "angular_velocity")


def _check_bodies(p: Parts) -> None:
    """The set of bodies and pairs of a [[bodies]] document: what the run computes.

    Node-to-surface pairs: exactly one deformable body and one fixed rigid body, one
    pair. Mortar pairs: any number of bodies and pairs, every pair by mortar (one system),
    at least one deformable body in each pair, a rigid body held or translating.
    """
    bodies = [b for _, b in p.bodies]
    kinds = [b.kind for b in bodies]
    # what the pair's formulation takes (the registry's declaration); a mortar document's
    # pairs are all mortar (below), which takes any set
    kind_of = {b.name: b.kind for b in reversed(bodies)}
    # pairs naming an unknown body, or one body twice, are refused below at their key
    pair_kinds = [tuple(kind_of[n] for n in c.pair) for _, c in p.contacts
                  if all(n in kind_of for n in c.pair) and c.pair[0] != c.pair[1]]
    refused = None if p.mortar else bodies_refusal(p.contacts[0][1].formulation, kinds,
                                                   pair_kinds)
    if refused is not None and refused[0] == "bodies":  # what a user tries first
        counts = f"{kinds.count('deformable')} deformable and {kinds.count('rigid')} rigid"
        raise KeyedError(f"{len(bodies)} bodies ({counts}): {SUPPORTED_BODIES}", ("bodies",))
    names: dict[str, int] = {}
    for (key, b) in p.bodies:
        if b.name in names:
            raise KeyedError(f"body name '{b.name}' is given twice (bodies[{names[b.name]}] "
                             f"and bodies[{key[1]}]); each body needs its own name",
                             (*key, "name"))
        names[b.name] = key[1]
        if b.kind == "deformable" and not b.boundary:
            raise KeyedError(f"body '{b.name}' has no prescribed motion: add a "
                             "[[bodies.boundary]] entry (without one, rigid-body motion is "
                             "possible and the system is singular)", (*key, "boundary"))
    for key, c in p.contacts:
        for n in c.pair:
            if n not in names:
                raise KeyedError(f"unknown body {short(n)}; the bodies are "
                                 f"{', '.join(names)}", (*key, "pair"))
        if c.pair[0] == c.pair[1]:
            raise KeyedError(f"a body cannot be in contact with itself ('{c.pair[0]}')",
                             (*key, "pair"))
        if all(kinds[names[n]] == "rigid" for n in c.pair):
            raise KeyedError(f"'{c.pair[0]}' and '{c.pair[1]}' are both rigid: a contact "
                             "pair needs at least one deformable body", (*key, "pair"))
    seen: dict[frozenset, int] = {}
    for key, c in p.contacts:
        both = frozenset(c.pair)
        if both in seen:
            raise KeyedError(f"the pair of '{c.pair[0]}' and '{c.pair[1]}' is given twice "
                             f"(contact[{seen[both]}] and contact[{key[1]}])", (*key, "pair"))
        seen[both] = key[1]
    if not p.mortar:
        # a moving or load-controlled rigid body: _check_moving_rigid (by formulation)
        if refused is not None:  # more pairs than the formulation takes
            raise KeyedError(f"{len(p.contacts)} contact pairs: {SUPPORTED_BODIES}",
                             ("contact",))
        return
    for key, c in p.contacts:
        if c.formulation != MORTAR:  # one system: every pair by mortar
            raise KeyedError(f"formulation '{c.formulation}' is node-to-surface and another "
                             "pair is \"mortar\": the pairs of one problem are solved as one "
                             "system, all by \"mortar\" (a problem of one deformable body "
                             "and one rigid body may run \"" + c.formulation + "\" alone)",
                             (*key, "formulation"))
        if c.slave is not None:
            if c.slave not in c.pair:
                raise KeyedError(f"slave {short(c.slave)} is not a body of the pair "
                                 f"({', '.join(c.pair)})", (*key, "slave"))
            if kinds[names[c.slave]] != "deformable":
                raise KeyedError(f"slave '{c.slave}' is rigid; the slave carries the contact "
                                 "pressure and must be deformable", (*key, "slave"))
    # the stepper's limits are the whole system's: the run reads the first pair's
    # (build._run), so another pair's different value would be ignored
    _, first = p.contacts[0]
    for key, c in p.contacts[1:]:
        for k in SYSTEM_OPTION_KEYS:
            mine, theirs = getattr(c, k), getattr(first, k)
            if mine != theirs:
                raise KeyedError(f"{k} = {mine} differs from the first pair's ({theirs}): the "
                                 "mortar pairs are solved as one system with one limit; give "
                                 "it once in [run], or the same in every pair", (*key, k))
    _check_moving_rigid(p, MORTAR, 0.0)


def _check_moving_rigid(p: Parts, formulation: str, friction: float) -> None:
    """Every rigid body with a motion or a load against what the pair's formulation
    declares a rigid body may do (its registry line: ``Formulation.rigid_refusal``)."""
    for key, b in p.bodies:
        if b.kind != "rigid" or (b.motion is None and b.load is None):
            continue
        v = rigid_motion(b.motion, b.load)
        refused = rigid_refusal(
            formulation, moves=v is not None, loaded=b.load is not None,
            rotates=b.motion is not None and b.motion.angular_velocity is not None,
            friction=friction)
        if refused is None:
            continue
        what, reason = refused
        if what == "load":
            raise KeyedError(reason, (*key, "load"))
        # (an angular velocity of zero moves nothing, and some formulation takes none)
        raise KeyedError(reason if v is None else f"a moving rigid body ({v}): {reason}",
                         (*key, *_moving_key(b)))


def _check_mesh(mesh: BaseModel, key: Loc, max_elements: int, rigid: bool) -> None:
    """What Gmsh cannot mesh, and meshes estimated above ``run.max_elements``, refused
    before anything runs (``tetcontact.mesh.limits.check_shape``)."""
    from tetcontact.mesh.limits import MeshParamError, check_shape

    if not isinstance(mesh, Shaped):
        return
    geometry = {k: getattr(mesh, k) for k in mesh.params if k != "size"}
    surface = rigid and mesh.shape == "box"
    r = mesh.refine
    ref = None if r is None else (r.point, r.radius, r.size)
    try:
        check_shape(mesh.shape, geometry, mesh.size, ref, max_elements, surface_only=surface)
    except MeshParamError as exc:
        what = exc.what.replace("run.max_elements in a scenario, --force on the command line",
                                "run.max_elements")
        raise KeyedError(what, (*key, "mesh", *((exc.param,) if exc.param else ()))) from None


def _check_solid(key: Loc, b: Solid, formulation: str) -> None:
    """A deformable body against its pair's formulation."""
    if not b.boundary:
        raise KeyedError("the source has no prescribed motion: add a [[source.boundary]] "
                         "entry (without one, rigid-body motion is possible and the system "
                         "is singular)", (*key, "boundary"))
    model = b.material.model
    why = material_refusal(formulation, model)
    if why is not None:
        raise KeyedError(why, (*key, "material", "model"))
    if formulation == MORTAR and not get_material(model).is_linear:
        # the mortar system's loads are nodal forces on the reference faces (dead loads);
        # a pressure on a finite-strain body follows the deformed faces
        for i, load in enumerate(b.load or ()):
            if "pressure" in load.model_fields_set:
                raise KeyedError(f"a pressure on a body of material model '{model}' in a "
                                 f"mortar pair is not available yet (it follows the deformed "
                                 "faces); give a traction, or a linear-elastic material",
                                 (*key, "load", i, "pressure"))
    for i, boundary in enumerate(b.boundary):
        tables = [c for c, v in boundary.velocity.components().items()
                  if not isinstance(v, float)]
        if not tables:
            continue
        where = (*key, "boundary", i, "velocity", "xyz"[min(tables)])
        if formulation not in TABLE_FORMULATIONS:
            raise KeyedError(f"a velocity table needs formulation "
                             f"{' or '.join(repr(f) for f in TABLE_FORMULATIONS)} (the "
                             f"formulation is '{formulation}'); give a constant velocity",
                             where)


def check_document(p: Parts) -> None:
    """Everything that needs more than one table (both forms alike).

    Raises:
        KeyedError: at the key of the first problem.
    """
    if not p.legacy:
        _check_bodies(p)
    _, contact = p.contacts[0]
    for key, b in p.bodies:
        _check_mesh(b.mesh, key, p.run.max_elements, rigid=b.kind == "rigid")
        if b.kind == "deformable":
            _check_solid(key, b, contact.formulation)
    if not p.legacy and not p.mortar:
        _check_moving_rigid(p, contact.formulation, getattr(contact, "friction", 0.0))
    check_thermal(p)


class LegacyDocument(Table):
    """The [source]/[target] form: one deformable body against one fixed rigid body."""

    run: LegacyRun
    target: Target
    source: Solid
    output: Output = Output()

    @model_validator(mode="before")
    @classmethod
    def _no_mortar(cls, data: Any) -> Any:
        run = data.get("run") if isinstance(data, Mapping) else None
        if isinstance(run, Mapping) and run.get("formulation") == MORTAR:
            raise KeyedError(f"formulation \"{MORTAR}\" couples two bodies: name them in "
                             "[[bodies]] and give formulation = \"mortar\" in their "
                             "[[contact]] pair (the [source]/[target] form runs "
                             f"{', '.join(FORMULATIONS)})", ("run", "formulation"))
        return data

    @model_validator(mode="after")
    def _checked(self) -> LegacyDocument:
        check_document(self.parts())
        return self

    def parts(self) -> Parts:
        """The document as bodies and pairs, as the other form is read."""
        run = self.run
        options = {k: getattr(run, k) for k in RUN_OPTION_KEYS[1:]}  # every formulation's
        contact = CONTACT_MODELS[run.formulation].model_construct(
            pair=("source", "target"), formulation=run.formulation, **options)
        target = RigidBody.model_construct(name="target", kind="rigid", mesh=self.target.mesh,
                                           motion=None, load=None, center=None,
                                           temperature=self.target.temperature)
        source = DeformableBody.model_construct(
            {"name", "kind", *self.source.model_fields_set}, name="source", kind="deformable",
            **{k: getattr(self.source, k) for k in Solid.model_fields})
        return Parts(run=run, bodies=[(("target",), target), (("source",), source)],
                     contacts=[(("run",), contact)], output=self.output, legacy=True)


def _with_default_formulation(data: dict) -> dict:
    """``data`` with :func:`default_formulation` in each [[contact]] pair that names none
    (neither there nor in [run])."""
    name = default_formulation(data.get("bodies"))
    contacts = data.get("contact")
    entries = [contacts] if isinstance(contacts, Mapping) else contacts
    if name is None or not isinstance(entries, list):
        return data
    return {**data, "contact": [{"formulation": name, **c}
                                if isinstance(c, Mapping) and "formulation" not in c else c
                                for c in entries]}


class PairsRunTable(RunTable):
    """[run] of a [[bodies]] document: it may give the pairs' formulation and options."""

    moved_keys: ClassVar[tuple[str, ...]] = RUN_OPTION_KEYS


class BodiesDocument(Table):
    """The [[bodies]] / [[contact]] form."""

    run: PairsRunTable
    bodies: Annotated[list[Body], Field(min_length=1)]
    contact: Annotated[list[Contact], BeforeValidator(as_list), Field(min_length=1)]
    output: Output = Output()

    @model_validator(mode="before")
    @classmethod
    def _pairs_take_the_run_options(cls, data: Any, info: ValidationInfo) -> Any:
        """[run]'s formulation and options go to each [[contact]] pair; where the user
        wrote them is kept in ``info.context["alias"]`` for messages."""
        if not isinstance(data, Mapping):
            return data
        for old in ("source", "target"):
            if old in data:
                raise KeyedError(f"[{old}] and [[bodies]] are two forms of the same thing; "
                                 "give the bodies either as [source]/[target] or as "
                                 "[[bodies]]", (old,))
        run = data.get("run")
        if not isinstance(run, Mapping):
            return data
        moved = {k: run[k] for k in RUN_OPTION_KEYS if k in run}
        data = {**data, "run": {k: v for k, v in run.items() if k not in moved}}
        contacts = data.get("contact")
        entries = [contacts] if isinstance(contacts, Mapping) else contacts
        if not moved or not isinstance(entries, list):
            return _with_default_formulation(data)
        alias = (info.context if info.context is not None else {}).setdefault("alias", {})
        out = []
        for j, c in enumerate(entries):
            if isinstance(c, Mapping):
                for k in moved:
                    if k in c:
                        raise KeyedError(f"'{k}' is given in [run] and in [[contact]]; give "
                                         "it once", ("contact", j, k))
                    alias[("contact", j, k)] = ("run", k)
                c = {**c, **moved}
            out.append(c)
        data["contact"] = out
        return _with_default_formulation(data)

    @model_validator(mode="after")
    def _checked(self) -> BodiesDocument:
        check_document(self.parts())
        return self

    def parts(self) -> Parts:
        return Parts(run=self.run, bodies=[(("bodies", i), b) for i, b in enumerate(self.bodies)],
                     contacts=[(("contact", j), c) for j, c in enumerate(self.contact)],
                     output=self.output, legacy=False)
