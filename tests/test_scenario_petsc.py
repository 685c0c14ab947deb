"""``[run.petsc]`` (options for PETSc's options database) and ``solver = "petsc"``: parsed
without petsc4py, refused in one line when wrong or when the solver is another."""

from __future__ import annotations

import pytest

from test_scenario import GOOD, _write
from tetcontact.errors import InputError
from tetcontact.scenario import load_scenario

PETSC = GOOD.replace('solver = "auto"', 'solver = "petsc"')


def test_petsc_table_is_read_as_option_pairs(tmp_path):
    text = PETSC + '\n[run.petsc]\nksp_type = "cg"\npc_gamg_threshold = 0.02\nksp_monitor = true\n'
    # [run.petsc] after [[source.boundary]]: a TOML sub-table of run
    s = load_scenario(_write(tmp_path, text))
    assert s.run.solver == "petsc"
    assert s.run.petsc == (("ksp_type", "cg"), ("pc_gamg_threshold", "0.02"),
                           ("ksp_monitor", "true"))


@pytest.mark.parametrize(("line", "message"), [
    ('"-ksp_type" = "cg"', "run.petsc.-ksp_type"),
    ('ksp_type = ["cg"]', "expected a string, number or boolean, got an array"),
])
def test_bad_petsc_option_is_one_line(tmp_path, line, message):
    with pytest.raises(InputError, match=message) as e:
        load_scenario(_write(tmp_path, PETSC + f"\n[run.petsc]\n{line}\n"))
    assert "\n" not in str(e.value)


def test_petsc_options_with_another_solver_are_refused(tmp_path):
    from tetcontact.stepping.target_notes import apply_petsc_options

    s = load_scenario(_write(tmp_path, GOOD + '\n[run.petsc]\nksp_type = "cg"\n'))
    with pytest.raises(InputError, match='run.petsc is given but the solver is \'auto\''):
        apply_petsc_options(s)
