"""``tetcontact validate``: the validation suite (patch test, Hertz, convergence, paper vs
frictionless), written as ``validation.md`` with figures in ``validation/``."""

from tetcontact.validation.report import run_validation

__all__ = ["run_validation"]
