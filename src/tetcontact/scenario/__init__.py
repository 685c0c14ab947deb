"""The TOML scenario: parse, validate, explain errors (schema in docs/scenario.md).

Every problem a user can put in a scenario file is reported as one
:class:`~tetcontact.errors.InputError` line of the form
``<what is wrong> (<file>, <key>)``. The schema is declared in ``scenario.schema`` (one
pydantic model per table) and ``scenario.documents`` (the two forms of a document and
the checks across tables); ``scenario.messages`` turns its errors into that line;
``scenario.build`` makes the records of ``scenario.spec`` that the run reads.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

from pydantic import ValidationError

from tetcontact.errors import InputError
from tetcontact.scenario.build import build_scenario
from tetcontact.scenario.documents import SUPPORTED_BODIES, BodiesDocument, LegacyDocument
from tetcontact.scenario.messages import input_error
from tetcontact.scenario.schema import (
    E_RANGE,
    ELEMENTS,
    FORMULATIONS,
    MATERIALS,
    MAX_FRICTION,
    MORTAR,
    RUN_OPTION_KEYS,
    SHAPES,
    SOLVERS,
    TET4_MAX_NU,
)
from tetcontact.scenario.spec import (
    BodySpec,
    BoundarySpec,
    ContactSpec,
    LoadSpec,
    MeshSpec,
    OutputSpec,
    Refine,
    RunSpec,
    Scenario,
    Selection,
    SourceSpec,
    TargetSpec,
)

__all__ = [
    "BodySpec",
    "MORTAR",
    "is_mortar",
    "BoundarySpec",
    "LoadSpec",
    "ContactSpec",
    "MeshSpec",
    "OutputSpec",
    "Refine",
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
    "MAX_FRICTION",
    "ELEMENTS",
    "SHAPES",
    "SOLVERS",
    "E_RANGE",
    "SUPPORTED_BODIES",
    "TET4_MAX_NU",
    "TET4_WARN_NU",
    "TET4_LOCKING",
    "TET4_LOCKING_SIZES",
    "locking_warnings",
]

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
    root = BodiesDocument if "bodies" in data or "contact" in data else LegacyDocument
    context: dict = {"alias": {}}
    try:
        doc = root.model_validate(data, context=context)
    except ValidationError as exc:
        raise input_error(exc, path.name, root, context["alias"]) from None
    moved = {k[2] for k in context["alias"]}
    entries = data.get("contact")
    entries = [entries] if isinstance(entries, dict) else entries or []
    given_in_contact = any(k in c and k not in moved for c in entries for k in RUN_OPTION_KEYS)
    return build_scenario(doc.parts(), path, text, data, given_in_contact)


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
        lo, hi = sorted((fine, coarse))
        fine_mm, coarse_mm = (f"{h * 1e3:g}" for h in TET4_LOCKING_SIZES)
        out.append(f"warning: tet4 elements lock in volume at nu = {s.nu:g} "
                   f"({b.key}.material.nu): the contact force comes out too large, "
                   f"{lo:.2f} to {hi:.2f} times tet10's (measured on a hemisphere "
                   f"pressed on a rigid flat, {fine_mm} and {coarse_mm} mm elements at the "
                   "contact: docs/scenario.md, \"Volumetric locking of tet4\"); set "
                   f"element = \"tet10\" ({b.key}.element)")
    return out


def is_mortar(scenario: Scenario) -> bool:
    """Whether ``scenario`` is run by the mortar formulation (all its pairs, one system)."""
    return any(c.formulation == MORTAR for c in scenario.contacts)
