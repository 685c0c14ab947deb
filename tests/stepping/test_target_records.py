"""The records of a run against a rigid target: history rows and the summary by field
name (stepping/target_records.py, target_problem.fill_summary)."""

from __future__ import annotations

import json

import pytest

from tetcontact.io.history import HISTORY_HEADER, format_row
from tetcontact.stepping.certificate import TENSILE_TOL, CertificateTolerances
from tetcontact.stepping.common import Timers
from tetcontact.stepping.target_problem import fill_summary
from tetcontact.stepping.target_records import HistoryRow, RunSummary

# summary.json's keys, in the order the run has always written them (docs/scenario.md)
SUMMARY_KEYS = [
    "scenario", "formulation", "element", "source", "target", "steps", "dt",
    "resumed_from_step", "threads", "status", "message", "steps_completed", "last_good_step",
    "last_good_time", "substeps", "driven_penetration", "contact_iterations", "final_force",
    "final_contact_nodes", "max_penetration", "contact_steps", "closest_distance",
    "closest_distance_step", "max_strain", "certificate", "warnings", "timings", "wall_seconds",
]


class _Counters:
    step = 3
    substeps_total = 4
    contact_iterations_total = 9
    certificate_tolerances = CertificateTolerances(1e-6, 1e-6, unchecked=("tensile",))

    def friction_summary(self) -> None:
        return None


def _summary() -> RunSummary:
    return RunSummary(scenario="case.toml", formulation="paper", element="tet4",
                      source={"nodes": 10}, target={"nodes": 20}, steps=5, dt=0.5,
                      resumed_from_step=None)


def test_history_row_is_the_csv_header_and_round_trips():
    assert HistoryRow._fields == HISTORY_HEADER
    row = HistoryRow(2, 1.0, 7, 0.5, -0.25, 0.0, 1e-7, 3e-5, 1e-8, 0.0, 2e-9, 0.0, 3e-12,
                     0.01)
    line = format_row(row)
    assert line == "2,1.0,7,0.5,-0.25,0.0,1e-07,3e-05,1e-08,0.0,2e-09,0.0,3e-12,0.01"
    assert row.certificate() == (1e-8, 0.0, 2e-9, 0.0, 3e-12)
    values = [int(v) if v.lstrip("-").isdigit() else float(v) for v in line.split(",")]
    back = HistoryRow.from_record(values)
    assert back == row and isinstance(back.step, int) and isinstance(back.contact_nodes, int)
    with pytest.raises(ValueError):
        HistoryRow.from_record(values[:-1])  # a row of another layout is not read


def test_summary_is_filled_from_named_row_fields():
    cert = (0.0, 0.0, 0.0, 0.0, 1e-12)
    rows = [HistoryRow(1, 0.5, 0, 0.0, 0.0, 0.0, 0.0, 0.0, *cert, 0.1),
                    HistoryRow(2, 1.0, 5, -1.5, 0.25, 0.0, 2e-6, 1e-4, 1e-7, 0.2, 0.0, 0.0,
                               3e-12, 0.1),
                    HistoryRow(3, 1.5, 8, -3.0, 0.5, 0.125, 1e-6, 2e-4, *cert, 0.1),
                    HistoryRow(4, 2.0, 9, -9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0,
                               0.1)]  # not committed
    s = fill_summary(_summary(), _Counters(), "running", "", 3, rows[:3], [-1e-6, 3], None,
                     None, None, [], Timers(), 0.0)
    assert s.final_force == [-3.0, 0.5, 0.125] and s.final_contact_nodes == 8
    assert s.max_penetration == 2e-6 and s.contact_steps == 2
    assert s.steps_completed == s.last_good_step == 3 and s.last_good_time == 1.5
    assert (s.substeps, s.contact_iterations) == (4, 9)
    assert (s.closest_distance, s.closest_distance_step) == (-1e-6, 3)
    # the certificate's worst values of the committed steps, with the tolerances
    c = s.certificate
    assert c["penetration"] == {"worst": 1e-7, "step": 2, "tolerance": 1e-6, "checked": True}
    assert c["tensile"] == {"worst": 0.2, "step": 2, "tolerance": TENSILE_TOL,
                            "checked": False}
    assert c["residual"]["worst"] == 3e-12 and c["residual"]["step"] == 2
    assert c["cone"]["worst"] == 0.0 and c["stick_slip"]["worst"] == 0.0
    assert list(s.as_dict()) == SUMMARY_KEYS  # figures only once drawn
    s = fill_summary(_summary(), _Counters(), "done", "", 3, rows[:3], [-1e-6, 3], None,
                     None, None, [], Timers(), 0.0, {})
    assert list(s.as_dict()) == [*SUMMARY_KEYS, "figures"]
    json.dumps(s.as_dict())


def test_summary_before_any_step():
    s = fill_summary(_summary(), _Counters(), "failed", "why", 0, [], [float("inf"), 0],
                     None, None, None, [], Timers(), 0.0)
    assert s.final_force == [0.0, 0.0, 0.0] and s.final_contact_nodes == 0
    assert s.max_penetration == 0.0 and s.closest_distance is None
    assert (s.status, s.message) == ("failed", "why")
