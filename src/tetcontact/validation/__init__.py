"""``tetcontact validate``: the validation suite (patch test, Hertz, convergence, paper vs
frictionless). ``cases`` runs each case into a record, ``checks`` judges the records,
``render`` writes them as ``validation.md`` with figures in ``validation/``, and
``report.run_validation`` does the three in order."""

from tetcontact.validation.report import run_validation

__all__ = ["run_validation"]
