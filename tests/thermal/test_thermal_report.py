"""The thermal section of the validation report and its checks, on hand-made records."""

import numpy as np

from tetcontact.validation.thermal import (
    BarsResult,
    PressureConductanceResult,
    SeriesResult,
    ThermalStressResult,
)
from tetcontact.validation.thermal_study import ThermalStudy, thermal_checks, thermal_lines


def _study(q_series=8.0, errs=(3e-3, 6e-4), cond_err=1e-14, force=84.699):
    series = (SeriesResult(1, (81, 54), q_series, 8.0, 8.0, 4.0, 4.0, 0.0),
              SeriesResult(2, (423, 281), 8.0, 8.0, 8.0, 4.0, 4.0, 0.0))
    bars = tuple(BarsResult(1, 0.003 / 2 ** k, 0.2 / 4 ** k, np.array([0.6, 2.0]),
                            np.array([369.0, 368.9]), 368.93, e) for k, e in enumerate(errs))
    cond = PressureConductanceResult(np.array([0.0, 5e3]), np.array([0.0, 2265.4]),
                                     np.array([0.0, 2265.4]), cond_err)
    vm = np.full(3, 94110.0)
    stress = ThermalStressResult(force, 84.699, vm, 94110.0, 20, abs(force / 84.699 - 1))
    return ThermalStudy(True, series, bars, cond, stress)


def test_the_checks_pass_on_good_records_and_fail_on_bad_ones():
    assert all(c.passed for c in thermal_checks(_study()))
    bad = {c.name: c.passed for c in thermal_checks(_study(q_series=8.001))}
    assert not bad["thermal blocks in series tet4"]
    assert not {c.name: c.passed for c in thermal_checks(_study(errs=(1e-3, 6e-4)))}[
        "thermal bars: interface temperature"]  # not falling by 3x
    assert not {c.name: c.passed for c in thermal_checks(_study(cond_err=1e-6))}[
        "thermal pressure-dependent conductance"]
    assert not {c.name: c.passed for c in thermal_checks(_study(force=84.7))}[
        "thermal stress of a confined block"]


def test_the_section_has_one_row_per_record():
    L = thermal_lines(_study())
    text = "\n".join(L)
    assert "| tet4 | 81 + 54 | 8.000000 |" in text
    assert "| 1.5 | 0.05 |" in text and "| 2 | 5000.0 | 2265.400000 | 2265.400000 |" in text
    assert "| 84.699 | 84.699 | 94110 / 94110 | 94110 |" in text
