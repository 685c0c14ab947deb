"""The moving rigid body checks of ``tetcontact validate`` (validation/rigid_study.py):
they pass on the real runs, fail on records off by more than their limits, and the
suite runs them (``report.run_cases``) and the report shows them."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from tetcontact.validation import report
from tetcontact.validation.rigid_study import (
    RigidStudy,
    rigid_checks,
    rigid_lines,
    rigid_study,
)


@pytest.fixture(scope="module")
def study() -> RigidStudy:
    return rigid_study(quick=True)


def test_the_rigid_checks_pass_on_the_plate_runs(study):
    checks = rigid_checks(study)
    assert [c.name for c in checks] == ["rigid motion equivalence (linear-elastic)",
                                        "rigid motion equivalence (neo-hookean)",
                                        "rigid force control (neo-hookean)"]
    assert all(c.passed for c in checks), [c.detail for c in checks]
    assert all(e.error <= 1e-12 for e in study.equivalence)
    f = study.force
    assert f.touch.tolist() == [False, True, True] and f.requested[-1] < -100.0
    lines = "\n".join(rigid_lines(study))
    assert "## Moving rigid bodies" in lines and "| neo-hookean | 143 |" in lines


def test_the_rigid_checks_fail_off_their_limits(study):
    e = study.equivalence[1]
    off = dataclasses.replace(e, moving=e.moving * (1.0 + 1e-9))
    bad = dataclasses.replace(study, equivalence=(study.equivalence[0], off))
    assert [c.passed for c in rigid_checks(bad)] == [True, False, True]
    f = study.force
    for edit in ({"uz_force": f.uz_force * (1.0 + 1e-7)},
                 {"fz": f.fz + 1e-7 * np.abs(f.requested).max()},
                 {"uz_force": np.where(f.touch, f.uz_force, -1e-6)}):
        bad = dataclasses.replace(study, force=dataclasses.replace(f, **edit))
        assert [c.passed for c in rigid_checks(bad)] == [True, True, False]


def test_the_suite_runs_the_rigid_checks():
    src = inspect.getsource(report.run_cases)
    assert "rigid_checks(rigid)" in src and "rigid_study(quick)" in src
