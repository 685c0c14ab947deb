"""The two-balls example shipped inside the package, and edits to it on the parsed data.

``tetcontact/examples/two_balls.toml`` is package data (pyproject.toml), so the
validation finds it in an installed wheel as in the source tree; it is the same file as
the repository's ``examples/two_balls.toml`` (``tests/validation/test_render.py``
compares them). Edits go through the decoded TOML document: a key the edit names but
the document lacks is an error, never an edit that silently does nothing.
"""

from __future__ import annotations

import copy
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from tetcontact.errors import InputError
from tetcontact.scenario import Scenario, parse_scenario

__all__ = ["EXAMPLE_NAME", "example_document", "edit_document", "two_balls_scenario"]

EXAMPLE_NAME = "two_balls.toml"


def example_document(name: str = EXAMPLE_NAME) -> dict[str, Any]:
    """The packaged example ``name`` decoded (tables are dicts, arrays lists).

    Raises:
        InputError: the package holds no such example (an install without its data).
    """
    res = resources.files("tetcontact").joinpath("examples").joinpath(name)
    try:
        text = res.read_text(encoding="utf-8")
    except (FileNotFoundError, NotADirectoryError):
        raise InputError(f"the packaged example {name} is missing from this tetcontact "
                         f"install (tetcontact/examples/{name})") from None
    return tomllib.loads(text)


def edit_document(data: dict[str, Any], edits: dict[str, Any], what: str) -> dict[str, Any]:
    """A copy of ``data`` with each dotted key of ``edits`` (e.g. ``"run.steps"``) replaced.

    Args:
        data: A decoded scenario document.
        edits: Dotted key -> new value; every key must already exist in ``data``.
        what: Names the document in messages (e.g. the example's file name).

    Raises:
        InputError: a key of ``edits`` is not in ``data`` (named with ``what``).
    """
    out = copy.deepcopy(data)
    for dotted, value in edits.items():
        *parents, last = dotted.split(".")
        table = out
        for key in parents:
            table = table.get(key) if isinstance(table, dict) else None
        if not isinstance(table, dict) or last not in table:
            raise InputError(f"the scenario has no key {dotted} to set ({what})")
        table[last] = copy.deepcopy(value)
    return out


def two_balls_scenario(size: float, steps: int, formulation: str,
                       data: dict[str, Any] | None = None) -> Scenario:
    """The two-balls example with both Gmsh sizes ``size`` [m], ``steps`` steps, no
    snapshot figures and ``run.formulation`` set.

    Args:
        size: Element size of both balls [m].
        steps: Number of steps.
        formulation: ``run.formulation`` ("paper", "frictionless").
        data: The document to edit (default the packaged example).

    Raises:
        InputError: the document lacks one of the edited keys, or the edited scenario is
            invalid (the message names the key).
    """
    doc = example_document() if data is None else data
    edited = edit_document(doc, {
        "target.mesh.size": size, "source.mesh.size": size, "run.steps": steps,
        "run.snapshots": [], "run.formulation": formulation}, EXAMPLE_NAME)
    return parse_scenario(edited, Path(f"two_balls_{formulation}.toml"))
