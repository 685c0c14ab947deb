"""The formulations by name: each a stepper class and its options dataclass.

Nothing registers itself at import: ``_FORMULATIONS`` below is the whole list, and a new
formulation is one line of it (docs/architecture.md, "Adding a formulation"). Entries
name their module, so that the scenario can list the names without importing the
steppers (and their FEM, contact and solver imports).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from tetcontact.errors import InputError
from tetcontact.model import DEFORMABLE, RIGID, RigidMotion
from tetcontact.stepping.base import Stepper, StepperContext

__all__ = ["RIGID_FIXED", "RIGID_MOTIONS", "RIGID_PRESCRIBED", "RIGID_TRANSLATING",
           "Formulation", "formulation_names", "friction_formulation_names",
           "get_formulation", "make_stepper", "rigid_pair_formulation_names", "rigid_use",
           "table_formulation_names"]

#: What a rigid body may do under a formulation (``Formulation.rigid``): held where it is
#: placed; held or translated (each translation a number or a velocity table; no rotation,
#: no load); or each of its six components prescribed (a number or a velocity table) or,
#: with ``Formulation.rigid_load``, carried by a load.
RIGID_FIXED = "fixed"
RIGID_TRANSLATING = "translating"
RIGID_PRESCRIBED = "prescribed"
RIGID_MOTIONS = (RIGID_FIXED, RIGID_TRANSLATING, RIGID_PRESCRIBED)


@dataclass(frozen=True)
class Formulation:
    """One registered formulation.

    What it takes (the registry refuses the rest, :meth:`refusal_of`): ``takes_rigid_pair``,
    ``takes_two_deformable``, ``max_pairs``, ``max_bodies``, its materials (linear
    ones, and the nonlinear ones when it names a ``finite_strain`` stepper) and what a
    rigid body may do (``rigid``, ``rigid_load``, ``rigid_load_friction``:
    :meth:`rigid_refusal`).

    Attributes:
        name: The ``run.formulation`` value.
        module: Module holding the stepper and its options.
        stepper: Name of the stepper class, called as ``Stepper(context, options)``, or of
            its constructor from a context (``"Class.method"``).
        options: Name of its options dataclass; its fields are filled from the
            ``run`` keys of the same names (``RunSpec`` attributes).
        friction: Whether it takes a Coulomb friction coefficient (``run.friction``,
            ``[[contact]] friction``); the scenario refuses the key for the others.
        tables: Whether it follows piecewise-linear velocity tables
            (``model.motion.VelocityProfile``); the scenario refuses them for the others.
        frictional: ``(module, stepper)`` of the stepper that extends this one with
            Coulomb friction, used when ``run.friction`` is above 0 (None: this stepper
            takes the coefficient itself, or none).
        finite_strain: ``(module, stepper, options)`` of the formulation's stepper for
            a material that is not linear (``MaterialModel.is_linear`` false: finite
            strain, Newton), or None when the formulation takes linear materials only.
            The material decides the kinematics: ``for_material`` picks the entry.
        finite_strain_frictional: ``(module, stepper)`` of the stepper that extends the
            finite-strain one with Coulomb friction (the ``frictional`` of the entry
            ``for_material`` gives), or None.
        nonlinear: Whether its own stepper also takes materials that are not linear
            (Newton inside it; no separate ``finite_strain`` entry).
        takes_rigid_pair: Whether it takes a pair of a deformable body (the pair's
            ``source``) and a rigid one (its ``target``).
        takes_two_deformable: Whether it takes a pair of two deformable bodies.
        max_pairs: The most contact pairs one stepper takes (None: any number).
        max_bodies: The most bodies of the problem it takes (None: any number; a body in
            no pair is then allowed).
        rigid: What a rigid body may do (:data:`RIGID_MOTIONS`).
        rigid_load: Whether a rigid body's components may be carried by a load (load
            control) instead of prescribed.
        rigid_load_friction: Whether load control is taken with a friction coefficient
            above 0.
        run: ``(module, function)`` of its run hook: ``function(bodies, coordinator)``
            turns the bodies set up once for every formulation (``stepping/build.py:
            BodySet``) into the run driver's ``RunProblem``, with what is its own (its
            checks, its element share, its records).
        contact_holds: Whether a body in a pair may be held by its contact alone (the
            stepper starts its touching nodes active): its driven DOFs need not stop its
            rigid-body motion.
        meshes_by_role: Whether the saved state names the meshes "source" and "target"
            (one deformable body against one rigid body) rather than by body name.
    """

    name: str
    module: str
    stepper: str
    options: str
    friction: bool = False
    tables: bool = False
    frictional: tuple[str, str] | None = None
    finite_strain: tuple[str, str, str] | None = None
    finite_strain_frictional: tuple[str, str] | None = None
    nonlinear: bool = False
    takes_rigid_pair: bool = True
    takes_two_deformable: bool = False
    max_pairs: int | None = 1
    max_bodies: int | None = 2
    rigid: str = RIGID_FIXED
    rigid_load: bool = False
    rigid_load_friction: bool = False
    run: tuple[str, str] = ("tetcontact.stepping.target_problem", "target_run")
    contact_holds: bool = False
    meshes_by_role: bool = True

    def __post_init__(self) -> None:
        if self.rigid not in RIGID_MOTIONS or (self.rigid_load
                                               and self.rigid != RIGID_PRESCRIBED):
            raise ValueError(f"formulation {self.name!r}: rigid = {self.rigid!r} "
                             f"(rigid_load {self.rigid_load}) is not one of {RIGID_MOTIONS}"
                             " (load control with prescribed motion only)")

    def rigid_refusal(self, *, moves: bool, rotates: bool, loaded: bool,
                      friction: float = 0.0) -> tuple[str, str] | None:
        """Why this formulation cannot take a rigid body that does this, or None.

        Args:
            moves: Whether it moves or carries a load (some component not zero at some
                time).
            rotates: Whether an angular velocity is given (even zero).
            loaded: Whether a component is carried by a load.
            friction: The pair's Coulomb coefficient [-].

        Returns:
            ``(what, reason)``: ``what`` is ``"motion"`` (what moves the body) or ``"load"``
            (its load); ``reason`` one line. (Every formulation that moves a rigid body
            follows velocity tables.)
        """
        takers = [f for f in _FORMULATIONS.values()
                  if f.rigid == RIGID_PRESCRIBED and f.rigid_load]
        names = " or ".join(repr(f.name) for f in takers)
        if self.rigid == RIGID_FIXED and (moves or loaded):
            return "motion", (f"formulation {self.name!r} holds its rigid target fixed; a "
                              "moving or load-controlled rigid body runs with formulation "
                              f"{names}")
        if self.rigid == RIGID_TRANSLATING and (rotates or loaded):
            return "motion", (f"under formulation {self.name!r} a rigid body is held or "
                              "translates (a velocity or a velocity table per component); a "
                              f"rotating or load-controlled one runs with formulation {names} "
                              f"({takers[0].takes()})")
        if loaded and not self.rigid_load:
            return "motion", (f"formulation {self.name!r} prescribes a rigid body's motion; "
                              f"a load-controlled rigid body runs with formulation {names}")
        if loaded and friction > 0.0 and not self.rigid_load_friction:
            return "load", (f"a load-controlled rigid body with Coulomb friction (friction = "
                            f"{friction:g}) is not available yet with formulation "
                            f"{self.name!r}; prescribe its motion, or run without friction")
        return None

    def refusal_of(self, bodies: Sequence[str], pairs: Sequence[tuple[str, str]]
                   ) -> tuple[str, str] | None:
        """Why this formulation cannot take a problem whose bodies are of kinds ``bodies``
        (:data:`~tetcontact.model.DEFORMABLE`, :data:`~tetcontact.model.RIGID`) and whose
        pairs join bodies of kinds ``pairs``, or None when it can.

        Returns:
            ``(what, reason)``: ``what`` is ``"bodies"`` (the set of bodies, or the kinds
            a pair joins) or ``"pairs"`` (their number); ``reason`` one line.
        """
        n_d, n_r = bodies.count(DEFORMABLE), bodies.count(RIGID)
        counts = f"{len(bodies)} bodies ({n_d} deformable and {n_r} rigid)"
        if n_d == 0:
            return "bodies", "a contact problem needs at least one deformable body"
        if ((self.max_bodies is not None and len(bodies) > self.max_bodies)
                or (n_r == 0 and not self.takes_two_deformable)):
            return "bodies", f"formulation {self.name!r} takes {self.takes()}, not {counts}"
        for kinds in pairs:
            rigid = list(kinds).count(RIGID)
            if rigid == 2:
                return "bodies", "a contact pair needs at least one deformable body"
            if (rigid == 1 and not self.takes_rigid_pair) or (
                    rigid == 0 and not self.takes_two_deformable):
                return "bodies", (f"formulation {self.name!r} takes {self.takes()}, not "
                                  f"{counts}")
        if self.max_pairs is not None and len(pairs) > self.max_pairs:
            return "pairs", (f"formulation {self.name!r} takes {self.takes()}, not "
                             f"{len(pairs)} contact pairs")
        return None

    def takes(self) -> str:
        """What it takes, in words (its refusals say it)."""
        kinds = [w for w, on in (("a deformable body against a rigid one",
                                  self.takes_rigid_pair),
                                 ("two deformable bodies", self.takes_two_deformable)) if on]
        pairs = ("one contact pair" if self.max_pairs == 1 else
                 "any number of contact pairs" if self.max_pairs is None else
                 f"at most {self.max_pairs} contact pairs")
        return f"{pairs} of {' or '.join(kinds)}"

    def accepts(self, is_linear: bool) -> bool:
        """Whether a material with this ``is_linear`` can run under this formulation."""
        return is_linear or self.nonlinear or self.finite_strain is not None

    def refusal(self, model: str) -> str:
        """The one-line reason a nonlinear material ``model`` is refused."""
        # each taker with what it takes when that differs (mortar's bodies, e.g.)
        takers = [repr(f.name) + ("" if f.takes() == self.takes() else f" ({f.takes()})")
                  for f in _FORMULATIONS.values() if f.finite_strain is not None or f.nonlinear]
        return (f"formulation {self.name!r} takes linear-elastic materials only (small "
                f"strain), not material model {model!r}; finite-strain materials run with "
                f"formulation {' or '.join(takers)}")

    def for_material(self, is_linear: bool, model: str = "") -> Formulation:
        """This entry for a linear material (or one whose stepper takes any:
        ``nonlinear``), its finite-strain stepper otherwise.

        Raises:
            InputError: a nonlinear material and no finite-strain stepper.
        """
        if is_linear or self.nonlinear:
            return self
        if self.finite_strain is None:
            raise InputError(self.refusal(model) + " (source.material.model)")
        return dataclasses.replace(self, module=self.finite_strain[0],
                                   stepper=self.finite_strain[1],
                                   options=self.finite_strain[2], finite_strain=None,
                                   frictional=self.finite_strain_frictional,
                                   finite_strain_frictional=None)

    def stepper_class(self) -> Any:
        """The stepper's constructor (its class, or ``Class.method``)."""
        out: Any = importlib.import_module(self.module)
        for part in self.stepper.split("."):
            out = getattr(out, part)
        return out

    def run_hook(self) -> Any:
        """The run hook ``function(bodies, coordinator) -> RunProblem`` (:attr:`run`)."""
        return getattr(importlib.import_module(self.run[0]), self.run[1])

    def options_class(self) -> type:
        return getattr(importlib.import_module(self.module), self.options)

    def options_from(self, run: Any) -> Any:
        """The options dataclass filled from ``run`` (a ``scenario.RunSpec``); a field the
        run has no key for keeps its default."""
        cls = self.options_class()
        return cls(**{f.name: getattr(run, f.name) for f in dataclasses.fields(cls)
                      if hasattr(run, f.name)})


# the finite-strain steppers of the node-to-surface formulations (a Neo-Hookean body)
_FINITE_STRAIN = ("tetcontact.stepping.finite_strain", "FiniteStrainStepper",
                  "FiniteStrainOptions")
_FINITE_FRICTION = ("tetcontact.stepping.finite_friction", "FiniteStrainFrictionalStepper")

_FORMULATIONS: dict[str, Formulation] = {f.name: f for f in (
    Formulation("paper", "tetcontact.stepping.paper", "PaperStepper", "PaperOptions",
                rigid=RIGID_FIXED),
    Formulation("frictionless", "tetcontact.stepping.frictionless", "FrictionlessStepper",
                "FrictionlessOptions", friction=True, tables=True,
                frictional=("tetcontact.stepping.coulomb", "FrictionalStepper"),
                finite_strain=_FINITE_STRAIN, finite_strain_frictional=_FINITE_FRICTION,
                rigid=RIGID_PRESCRIBED, rigid_load=True, rigid_load_friction=True),
    # the same active set, under the name that says it takes run.friction (Coulomb); a
    # Neo-Hookean body: the same finite-strain steppers as "frictionless"
    Formulation("coulomb", "tetcontact.stepping.coulomb", "CoulombStepper",
                "FrictionlessOptions", friction=True, tables=True,
                finite_strain=_FINITE_STRAIN, finite_strain_frictional=_FINITE_FRICTION,
                rigid=RIGID_PRESCRIBED, rigid_load=True, rigid_load_friction=True),
    # every pair of the problem in one system; each pair's source is its slave; linear
    # and Neo-Hookean bodies (stepping/mortar_bodies.py), Coulomb friction per pair
    Formulation("mortar", "tetcontact.stepping.mortar", "MortarStepper.from_context",
                "MortarOptions", friction=True, nonlinear=True, takes_two_deformable=True,
                max_pairs=None, max_bodies=None, rigid=RIGID_TRANSLATING, tables=True,
                run=("tetcontact.stepping.mortar_problem", "mortar_run"), contact_holds=True,
                meshes_by_role=False),
)}


def formulation_names() -> tuple[str, ...]:
    """Registered formulation names, in registration order."""
    return tuple(_FORMULATIONS)


def friction_formulation_names() -> tuple[str, ...]:
    """The formulations that take a friction coefficient, in registration order."""
    return tuple(f.name for f in _FORMULATIONS.values() if f.friction)


def rigid_pair_formulation_names() -> tuple[str, ...]:
    """The formulations of exactly one deformable body against one rigid body (one pair,
    two bodies: the [source]/[target] form's), in registration order."""
    return tuple(f.name for f in _FORMULATIONS.values()
                 if f.max_pairs == 1 and f.max_bodies == 2 and f.takes_rigid_pair
                 and not f.takes_two_deformable)


def table_formulation_names() -> tuple[str, ...]:
    """The formulations that follow velocity tables, in registration order."""
    return tuple(f.name for f in _FORMULATIONS.values() if f.tables)


def rigid_use(motion: RigidMotion) -> dict[str, bool]:
    """What a rigid body with ``motion`` does, as :meth:`Formulation.rigid_refusal` takes
    it (``moves``, ``rotates``, ``loaded``)."""
    return {"moves": not motion.is_fixed,
            "rotates": any(m is not None for m in motion.motion[3:]),
            "loaded": bool(motion.loaded.size)}


def get_formulation(name: str) -> Formulation:
    """The registered formulation ``name``.

    Raises:
        InputError: no formulation has that name (the message lists the registered ones).
    """
    try:
        return _FORMULATIONS[name]
    except KeyError:
        raise InputError(f"unknown formulation {name!r}; registered formulations: "
                         f"{', '.join(_FORMULATIONS)}") from None


def make_stepper(name: str, context: StepperContext, run: Any,
                 key: str = "run.formulation") -> Stepper:
    """Build formulation ``name``'s stepper from ``context`` and the options in ``run``
    (a ``scenario.RunSpec``); the materials' ``is_linear`` picks the finite-strain
    stepper of the formulation (``Formulation.for_material``).

    Raises:
        InputError: the formulation does not take the context's pairs (one line, ending
            with ``key``), a rigid body of theirs moves as it does not take
            (:meth:`Formulation.rigid_refusal`; the scenario refuses both first, naming
            the body's key), or a nonlinear material and no finite-strain stepper.
    """
    f = get_formulation(name)
    pairs = context.pairs
    names = {n for c in pairs for n in (c.source, c.target)}
    # the bodies of the selected pairs, in body order
    bodies = [b.kind for b in context.problem.bodies if b.name in names]
    refused = f.refusal_of(bodies, [tuple(context.problem.body(n).kind
                                          for n in (c.source, c.target)) for c in pairs])
    if refused is not None:
        raise InputError(f"{refused[1]} ({key})")
    nonlinear = [m for m in context.materials() if not m.is_linear]
    f = f.for_material(not nonlinear, nonlinear[0].name if nonlinear else "")
    options = f.options_from(run)
    for c in pairs:  # the one check of a rigid body's motion at the steppers
        body = context.problem.body(c.target)
        if body.kind == RIGID and body.motion is not None:
            friction = max(c.friction, getattr(options, "friction", 0.0))
            refused = f.rigid_refusal(**rigid_use(body.motion), friction=friction)
            if refused is not None:
                raise InputError(f"rigid body {body.name!r}: {refused[1]} ({key})")
    if f.frictional is not None and getattr(options, "friction", 0.0) > 0.0:
        f = dataclasses.replace(f, module=f.frictional[0], stepper=f.frictional[1])
    return f.stepper_class()(context, options)
