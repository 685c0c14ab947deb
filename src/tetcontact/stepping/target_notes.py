"""The per-step notes of a run against a rigid target: source nodes left inside it, driven
nodes inside it, the single-pass warning, the end-of-run line when no step had contact,
and the ``[run.petsc]`` options (one :class:`InputError` line when they do not apply)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from tetcontact.errors import InputError
from tetcontact.scenario import Scenario

__all__ = ["apply_petsc_options", "left_inside", "no_contact_message",
           "note_driven_penetration", "single_pass_message"]


def left_inside(res, tol: float) -> bool:
    """Whether a step left source surface nodes without prescribed motion deeper than
    ``tol`` [m] inside the target: only the paper's single pass
    (``run.max_contact_iterations = 1``) ends a step so; every other setting re-detects
    until none is left or stops the run. Driven nodes deeper still are reported by
    :func:`note_driven_penetration`."""
    return res.max_penetration > tol and res.max_penetration > res.driven_penetration


def note_driven_penetration(res, seen: dict[str, Any] | None,
                             warn: Callable[[str], None]) -> dict[str, Any] | None:
    """Track driven source nodes inside the target (they are never contact candidates, so
    their prescribed motion wins): the deepest so far for summary.json, and one warning
    line (``warn``: summary.json and stderr) at the first step that has them."""
    if res.driven_penetrating == 0:
        return seen
    if seen is None:
        warn(f"warning: step {res.step}: {res.driven_penetrating} source "
             f"node(s) with prescribed motion are inside the target (up to "
             f"{res.driven_penetration * 1e3:.4g} mm); driven nodes are not contact "
             "candidates, their prescribed motion wins (summary.json: driven_penetration)")
    if seen is None or res.driven_penetration > seen["max_depth"]:
        seen = {"max_depth": res.driven_penetration, "step": res.step,
                "nodes": res.driven_penetrating}
    return seen


def single_pass_message(res, max_contact_iterations: int) -> str:
    return (f"warning: step {res.step}: source surface nodes end up to "
            f"{res.max_penetration * 1e3:.4g} mm inside the target: "
            f"run.max_contact_iterations = {max_contact_iterations} "
            "(the paper's single pass) does not detect again after the solve; "
            "history.csv's max_penetration has each step's depth; raise it for "
            "a result without penetration")


def no_contact_message(closest: list[float], dt: float) -> str:
    """The end-of-run line when no step had contact: the closest approach reached."""
    d, k = closest
    where = (f"{d * 1e3:.4g} mm at t = {k * dt:g} s (step {int(k)})" if np.isfinite(d)
             else "unknown")
    return (f"warning: the bodies never touched: no step had contact; the closest distance "
            f"of a source surface node to the target was {where}; check the units (metres) "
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
