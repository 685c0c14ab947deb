"""Error types. Every error a user can cause is one of these, with a one-line message."""

from __future__ import annotations

__all__ = ["InputError", "RunFailure", "TetcontactError", "MissingDependencyError"]


class TetcontactError(Exception):
    """Base class of all errors tetcontact reports to a user in one line."""

    exit_code = 1


class InputError(TetcontactError):
    """Bad input (scenario, mesh file, selection, options): exit code 2.

    The message says what is wrong and where, e.g.
    ``"source.material.E must be > 0, got -1.0 (case.toml, source.material.E)"``.
    """

    exit_code = 2


class MissingDependencyError(InputError):
    """An optional dependency (or a system library it needs) is missing."""


class RunFailure(TetcontactError):
    """A physical or numerical failure stopped a run (inverted element, solver failure): exit 3."""

    exit_code = 3
