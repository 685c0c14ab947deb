"""The rigid flat punch check of ``tetcontact validate`` (validation/punch.py): the
contact run equals the prescribed-face solve on its mesh, lies between Boussinesq (a lower
bound) and the coarse reference, the checks fail off their limits, and the suite runs them."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from tetcontact.validation import report
from tetcontact.validation.punch import (
    PunchStudy,
    boussinesq_force,
    plot_punch_pressure,
    punch_checks,
    punch_lines,
    punch_study,
)


@pytest.fixture(scope="module")
def study() -> PunchStudy:
    return punch_study(quick=True)


def test_boussinesq_closed_form():
    # 2 a E d / (1 - nu^2) for a = 5 mm, E = 10 MPa, d = 1 um, nu = 0.3
    assert boussinesq_force() == pytest.approx(2 * 5e-3 * 1e7 * 1e-6 / 0.91, rel=1e-15)


@pytest.mark.slow  # ~35 s: one contact run, three reference solves
def test_the_punch_checks_pass_on_the_runs(study, tmp_path):
    checks = punch_checks(study)
    assert [c.name for c in checks] == ["rigid flat punch: contact vs prescribed face",
                                        "rigid flat punch: finite block"]
    assert all(c.passed for c in checks), [c.detail for c in checks]
    assert study.same_nodes and study.contact_nodes > 100
    assert study.same_mesh_error <= 1e-10
    # the clamped block is stiffer than the half-space; the coarse mesh stiffer than the limit
    assert study.boussinesq < study.extrapolated < study.forces[-1] < study.forces[0]
    # the edge singularity: the outer nodal pressures exceed the centre's threefold
    centre = study.p[study.r < 0.3 * 5e-3].mean()
    assert study.p[study.r > 0.95 * 5e-3].mean() > 3.0 * centre
    # the centre matches F / (2 pi a^2) of the run's force within 10 %
    assert centre == pytest.approx(study.fz / (2 * np.pi * 25e-6), rel=0.1)
    plot_punch_pressure(tmp_path / "p.png", study)
    assert (tmp_path / "p.png").stat().st_size > 10_000
    assert "## Rigid flat punch" in "\n".join(punch_lines(study))


@pytest.mark.slow
def test_the_punch_checks_fail_off_their_limits(study):
    for edit, failed in (({"force": study.force * (1 + 1e-5)}, [False, True]),
                         ({"force": study.force + np.array([1e-5, 0.0, 0.0])}, [False, True]),
                         ({"same_nodes": False}, [False, True]),
                         ({"extrapolated": study.fz / 1.07}, [True, False]),
                         ({"extrapolated": 0.9 * study.boussinesq}, [True, False])):
        bad = dataclasses.replace(study, **edit)
        assert [c.passed for c in punch_checks(bad)] == failed, edit


def test_the_suite_runs_the_punch_checks():
    src = inspect.getsource(report.run_cases)
    assert "punch_checks(punch)" in src and "punch_study(quick)" in src
