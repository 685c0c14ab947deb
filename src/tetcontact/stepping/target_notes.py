"""The per-step notes of a run against a rigid target: source nodes left inside it, driven
nodes inside it, the single-pass warning, the end-of-run line when no step had contact,
and the ``[run.petsc]`` options (one :class:`InputError` line when they do not apply);
how they, the start's checks and the figures name the two bodies (:class:`BodyWords`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tetcontact.errors import InputError
from tetcontact.scenario import Scenario

__all__ = ["BodyWords", "LEGACY_WORDS", "apply_petsc_options", "left_inside",
           "no_contact_message", "note_driven_penetration", "scenario_is_legacy",
           "single_pass_message"]


def scenario_is_legacy(scenario: Scenario) -> bool:
    """Whether the scenario is the [source]/[target] form (its bodies' keys say so)."""
    return scenario.body("rigid").key == "target"


@dataclass(frozen=True)
class BodyWords:
    """How the messages and figure titles of a run against a rigid body name its two
    bodies: the words "source" and "target" in the [source]/[target] form, the bodies'
    names in a [[bodies]] run (docs/scenario.md, "Outputs by body name").

    Attributes:
        source, target: The deformable and the rigid body's names ("source", "target"
            in the [source]/[target] form).
        legacy: The [source]/[target] form (its messages keep their words).
    """

    source: str = "source"
    target: str = "target"
    legacy: bool = True

    @classmethod
    def of(cls, scenario: Scenario) -> BodyWords:
        if scenario_is_legacy(scenario):
            return cls()
        return cls(scenario.body("deformable").name, scenario.body("rigid").name, False)

    def the(self, role: str) -> str:
        """The body ``role`` ("source" or "target") in a sentence: ``the source``, or its
        name quoted (``'part'``)."""
        return f"the {role}" if self.legacy else f"'{getattr(self, role)}'"

    def part(self, role: str, what: str) -> str:
        """``what`` (e.g. ``node 3``) of the body ``role``: ``source node 3``, or
        ``node 3 of 'part'``."""
        return f"{role} {what}" if self.legacy else f"{what} of '{getattr(self, role)}'"


#: the [source]/[target] form's words (the default of the notes)
LEGACY_WORDS = BodyWords()


def left_inside(res, tol: float) -> bool:
    """Whether a step left source surface nodes without prescribed motion deeper than
    ``tol`` [m] inside the target: only the paper's single pass
    (``run.max_contact_iterations = 1``) ends a step so; every other setting re-detects
    until none is left or stops the run. Driven nodes deeper still are reported by
    :func:`note_driven_penetration`."""
    return res.max_penetration > tol and res.max_penetration > res.driven_penetration


def note_driven_penetration(res, seen: dict[str, Any] | None,
                             warn: Callable[[str], None],
                             words: BodyWords = LEGACY_WORDS) -> dict[str, Any] | None:
    """Track driven source nodes inside the target (they are never contact candidates, so
    their prescribed motion wins): the deepest so far for summary.json, and one warning
    line (``warn``: summary.json and stderr) at the first step that has them."""
    if res.driven_penetrating == 0:
        return seen
    if seen is None:
        warn(f"warning: step {res.step}: {res.driven_penetrating} "
             f"{words.part('source', 'node(s)')} with prescribed motion are inside "
             f"{words.the('target')} (up to "
             f"{res.driven_penetration * 1e3:.4g} mm); driven nodes are not contact "
             "candidates, their prescribed motion wins (summary.json: driven_penetration)")
    if seen is None or res.driven_penetration > seen["max_depth"]:
        seen = {"max_depth": res.driven_penetration, "step": res.step,
                "nodes": res.driven_penetrating}
    return seen


def single_pass_message(res, max_contact_iterations: int,
                        words: BodyWords = LEGACY_WORDS) -> str:
    return (f"warning: step {res.step}: {words.part('source', 'surface nodes')} end up to "
            f"{res.max_penetration * 1e3:.4g} mm inside {words.the('target')}: "
            f"run.max_contact_iterations = {max_contact_iterations} "
            "(the paper's single pass) does not detect again after the solve; "
            "history.csv's max_penetration has each step's depth; raise it for "
            "a result without penetration")


def no_contact_message(closest: list[float], dt: float,
                       words: BodyWords = LEGACY_WORDS) -> str:
    """The end-of-run line when no step had contact: the closest approach reached."""
    d, k = closest
    where = (f"{d * 1e3:.4g} mm at t = {k * dt:g} s (step {int(k)})" if np.isfinite(d)
             else "unknown")
    return (f"warning: the bodies never touched: no step had contact; the closest distance "
            f"of a {words.part('source', 'surface node')} to {words.the('target')} was "
            f"{where}; check the units (metres) "
            "and the direction of the motion")
def apply_petsc_options(scenario: Scenario) -> None:
    """``[run.petsc]`` into PETSc's options database (solver "petsc" only)."""
    if scenario.run.solver == "petsc":
        from tetcontact.solve.petsc import set_petsc_options

        set_petsc_options(scenario.run.petsc)
    elif scenario.run.petsc:
        raise InputError(f"run.petsc is given but the solver is {scenario.run.solver!r}; "
                         "[run.petsc] applies to run.solver = \"petsc\" "
                         f"({scenario.path.name})")
