"""The formulations by name: each a stepper class and its options dataclass.

Nothing registers itself at import: ``_FORMULATIONS`` below is the whole list, and a new
formulation is one line of it (docs/architecture.md, "Adding a formulation"). Entries
name their module, so that the scenario can list the names without importing the
steppers (and their FEM, contact and solver imports).
"""

from __future__ import annotations

import dataclasses
import importlib
from dataclasses import dataclass
from typing import Any

from tetcontact.errors import InputError
from tetcontact.stepping.base import Stepper, StepperContext

__all__ = ["Formulation", "formulation_names", "friction_formulation_names",
           "get_formulation", "make_stepper", "table_formulation_names"]


@dataclass(frozen=True)
class Formulation:
    """One registered formulation.

    Attributes:
        name: The ``run.formulation`` value.
        module: Module holding the stepper and its options.
        stepper: Name of the stepper class, called as ``Stepper(context, options)``.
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

    def accepts(self, is_linear: bool) -> bool:
        """Whether a material with this ``is_linear`` can run under this formulation."""
        return is_linear or self.finite_strain is not None

    def refusal(self, model: str) -> str:
        """The one-line reason a nonlinear material ``model`` is refused."""
        takers = [f.name for f in _FORMULATIONS.values() if f.finite_strain is not None]
        return (f"formulation {self.name!r} takes linear-elastic materials only (small "
                f"strain), not material model {model!r}; finite-strain materials run with "
                f"formulation {' or '.join(repr(t) for t in takers)}")

    def for_material(self, is_linear: bool, model: str = "") -> Formulation:
        """This entry for a linear material, its finite-strain stepper otherwise.

        Raises:
            InputError: a nonlinear material and no finite-strain stepper.
        """
        if is_linear:
            return self
        if self.finite_strain is None:
            raise InputError(self.refusal(model) + " (source.material.model)")
        return Formulation(self.name, *self.finite_strain, friction=self.friction,
                           tables=self.tables, frictional=self.finite_strain_frictional)

    def stepper_class(self) -> type:
        return getattr(importlib.import_module(self.module), self.stepper)

    def options_class(self) -> type:
        return getattr(importlib.import_module(self.module), self.options)

    def options_from(self, run: Any) -> Any:
        """The options dataclass filled from ``run`` (a ``scenario.RunSpec``)."""
        cls = self.options_class()
        return cls(**{f.name: getattr(run, f.name) for f in dataclasses.fields(cls)})


_FORMULATIONS: dict[str, Formulation] = {f.name: f for f in (
    Formulation("paper", "tetcontact.stepping.paper", "PaperStepper", "PaperOptions"),
    Formulation("frictionless", "tetcontact.stepping.frictionless", "FrictionlessStepper",
                "FrictionlessOptions", friction=True, tables=True,
                frictional=("tetcontact.stepping.coulomb", "FrictionalStepper"), finite_strain=(
                    "tetcontact.stepping.finite_strain", "FiniteStrainStepper",
                    "FiniteStrainOptions"),
                finite_strain_frictional=("tetcontact.stepping.finite_friction",
                                          "FiniteStrainFrictionalStepper")),
    # the same active set, under the name that says it takes run.friction (Coulomb)
    Formulation("coulomb", "tetcontact.stepping.coulomb", "CoulombStepper",
                "FrictionlessOptions", friction=True, tables=True),
)}


def formulation_names() -> tuple[str, ...]:
    """Registered formulation names, in registration order."""
    return tuple(_FORMULATIONS)


def friction_formulation_names() -> tuple[str, ...]:
    """The formulations that take a friction coefficient, in registration order."""
    return tuple(f.name for f in _FORMULATIONS.values() if f.friction)


def table_formulation_names() -> tuple[str, ...]:
    """The formulations that follow velocity tables, in registration order."""
    return tuple(f.name for f in _FORMULATIONS.values() if f.tables)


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


def make_stepper(name: str, context: StepperContext, run: Any) -> Stepper:
    """Build formulation ``name``'s stepper from ``context`` and the options in ``run``
    (a ``scenario.RunSpec``); the material's ``is_linear`` picks the finite-strain
    stepper of the formulation (``Formulation.for_material``)."""
    m = context.material
    f = get_formulation(name).for_material(m.is_linear, m.name)
    options = f.options_from(run)
    if f.frictional is not None and getattr(options, "friction", 0.0) > 0.0:
        f = dataclasses.replace(f, module=f.frictional[0], stepper=f.frictional[1])
    return f.stepper_class()(context, options)
