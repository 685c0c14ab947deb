"""A finite-strain (Neo-Hookean) run interrupted and resumed equals the uninterrupted one
bit for bit (its sub-step length and Newton state are part of the saved state)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from reliability_cases import CASE, history_rows, run_main, write_case
from test_resume import _interrupt_at, assert_same_results

NH_CASE = (CASE.replace('formulation = "paper"', 'formulation = "frictionless"')
           .replace("max_contact_iterations = 5", "max_cutbacks = 4")
           .replace("material = { E = 5.0e7, nu = 0.3 }",
                    'material = { model = "neo-hookean", E = 5.0e7, nu = 0.3 }'))


@pytest.mark.parametrize("solver", ["amg"])  # the default path (superlu: as bitwise)
def test_finite_strain_resume_is_bitwise(tmp_path, capsys, monkeypatch, solver):
    case = str(write_case(tmp_path, NH_CASE.replace('solver = "superlu"',
                                                    f'solver = "{solver}"')))
    ref, out = str(tmp_path / "ref"), str(tmp_path / "out")
    assert run_main(["run", case, "-o", ref, "--quiet"], capsys)[0] == 0
    _interrupt_at(monkeypatch, 3)
    assert run_main(["run", case, "-o", out, "--quiet"], capsys)[0] == 130
    monkeypatch.undo()
    assert len(history_rows(Path(out))) == 2
    assert run_main(["run", case, "-o", out, "--quiet", "--resume"], capsys)[0] == 0
    assert_same_results(Path(out), Path(ref))
    a, b = (json.loads((Path(p) / "summary.json").read_text()) for p in (ref, out))
    assert a["step_control"] == b["step_control"] and a["max_strain"] == b["max_strain"]
