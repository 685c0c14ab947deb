"""Finite strain through the run: the scenario keys, the outputs (J, log strain, step
control, largest strain), the refusal of the paper formulation, the small-strain warning."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

import tetcontact
from tetcontact.cli import main
from tetcontact.errors import InputError
from tetcontact.scenario import parse_scenario
from tetcontact.stepping.run import run_scenario
from tetcontact.stepping.session import Interrupted

STUDY = {
    "run": {"formulation": "frictionless", "dt": 1.0, "steps": 2, "solver": "superlu"},
    "target": {"mesh": {"shape": "box", "lower": [-0.03, -0.03, -0.01],
                        "upper": [0.03, 0.03, 0.0], "size": 0.006}},
    "source": {
        "mesh": {"shape": "hemisphere", "center": [0.0, 0.0, 0.0202], "radius": 0.02,
                 "axis": [0.0, 0.0, -1.0], "size": 0.004},
        "material": {"model": "neo-hookean", "E": 1e7, "nu": 0.3},
        "boundary": [{"select": {"group": "flat"},
                      "velocity": {"x": 0.0, "y": 0.0, "z": -1.5e-3}}],  # m/s
    },
}


def test_a_neo_hookean_run_writes_j_log_strain_and_its_step_control(tmp_path):
    out = run_scenario(parse_scenario(copy.deepcopy(STUDY)), tmp_path / "nh", quiet=True)
    s = out.summary
    assert s["status"] == "done" and s["warnings"] == []
    ctrl = s["step_control"]
    assert len(ctrl["newton_iterations"]) == 2 and ctrl["cutbacks"] == [0, 0]
    assert s["contact_iterations"] == sum(map(sum, ctrl["newton_iterations"]))
    res = tetcontact.read_results(tmp_path / "nh")
    a = res.arrays(-1)
    assert {"J", "log_strain", "von_mises"} <= set(a)
    assert s["max_strain"]["step"] == 2
    assert s["max_strain"]["value"] == pytest.approx(float(a["log_strain"].max()), rel=1e-6)
    assert 0.0 < a["J"].min() < 1.0 < a["J"].max() < 1.5
    assert s["final_force"][2] > 0.0  # the plate pushes the ball up
    assert np.allclose(res.times, [0.0, 1.0, 2.0])  # output times: the scenario's
    on_disk = json.loads((tmp_path / "nh" / "summary.json").read_text())
    assert on_disk["step_control"] == ctrl


def test_paper_refuses_a_neo_hookean_material_with_exit_2(tmp_path, capsys):
    doc = copy.deepcopy(STUDY)
    doc["run"]["formulation"] = "paper"
    with pytest.raises(InputError, match=r"formulation 'paper' takes linear-elastic "
                                         r"materials only.*source\.material\.model"):
        parse_scenario(doc)
    case = tmp_path / "case.toml"
    case.write_text('''
[run]
formulation = "paper"
dt = 1.0
steps = 1
[target]
mesh = { shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0.0], size = 0.006 }
[source]
mesh = { shape = "hemisphere", center = [0.0, 0.0, 0.0202], radius = 0.02, axis = [0.0, 0.0, -1.0], size = 0.004 }
material = { model = "neo-hookean", E = 1e7, nu = 0.3 }
[[source.boundary]]
select = { group = "flat" }
velocity = { z = -1e-4 }
''')
    assert main(["run", str(case), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "takes linear-elastic materials only" in err[0]


@pytest.mark.parametrize(("key", "value", "words"), [
    ("max_cutbacks", -1, "must be >= 0"), ("max_cutbacks", 31, "must be <= 30"),
    ("max_newton_iterations", 0, "must be >= 1"), ("max_newton_iterations", 2.5, "integer")])
def test_step_control_keys_are_checked(key, value, words):
    doc = copy.deepcopy(STUDY)
    doc["run"][key] = value
    with pytest.raises(InputError, match=words) as exc:
        parse_scenario(doc)
    assert f"run.{key}" in str(exc.value)


def test_a_linear_run_beyond_five_percent_strain_warns_once(tmp_path, capsys):
    doc = copy.deepcopy(STUDY)
    doc["source"]["material"] = {"E": 1e7, "nu": 0.3}
    doc["run"]["steps"] = 3
    out = run_scenario(parse_scenario(doc), tmp_path / "lin", quiet=True)
    warned = [w for w in out.summary["warnings"] if "small-strain" in w]
    assert len(warned) == 1
    assert 'material.model = "neo-hookean"' in warned[0] and "step " in warned[0]
    assert out.summary["max_strain"]["value"] > 0.05
    assert "step_control" not in out.summary
    assert capsys.readouterr().err.count("small-strain linear elasticity") == 1


def test_a_step_that_cannot_be_completed_stops_with_exit_3_keeping_the_steps(tmp_path, capsys):
    """Two Newton iterations are too few for 1 mm steps, one halving of dt too few."""
    case = tmp_path / "case.toml"
    lines = ["[run]", 'formulation = "frictionless"', "dt = 1.0", "steps = 3",
             'solver = "superlu"', "max_newton_iterations = 2", "max_cutbacks = 1",
             "[target]",
             'mesh = { shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0.0],'
             " size = 0.006 }",
             "[source]",
             'mesh = { shape = "hemisphere", center = [0.0, 0.0, 0.0202], radius = 0.02, '
             "axis = [0.0, 0.0, -1.0], size = 0.004 }",
             'material = { model = "neo-hookean", E = 1e7, nu = 0.3 }',
             "[[source.boundary]]", 'select = { group = "flat" }',
             "velocity = { x = 0.0, y = 0.0, z = -1.0e-3 }"]
    case.write_text("\n".join(lines) + "\n")
    out = tmp_path / "o"
    assert main(["run", str(case), "-o", str(out), "--quiet"]) == 3
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("tetcontact: error: finite-strain step "), err
    assert "could not be completed" in err[0] and "run.max_cutbacks" in err[0]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["last_good_step"] == s["steps_completed"] < 3
    assert len(s.get("step_control", {}).get("cutbacks", [])) == s["last_good_step"]
    print(err[0])


def test_a_resumed_run_keeps_its_warning_and_does_not_warn_again(tmp_path, capsys,
                                                                 stop_before_step):
    doc = copy.deepcopy(STUDY)
    doc["source"]["material"] = {"E": 1e7, "nu": 0.3}
    doc["run"]["steps"] = 3
    whole = run_scenario(parse_scenario(copy.deepcopy(doc)), tmp_path / "whole", quiet=True)
    warned = [w for w in whole.summary["warnings"] if "small-strain" in w]
    assert len(warned) == 1 and "(source.material)" in warned[0]
    step = int(warned[0].split("step ")[1].split(":")[0])
    assert step < 3  # the cut must come after the warning
    capsys.readouterr()
    restore = stop_before_step(step + 1)
    with pytest.raises(Interrupted):
        run_scenario(parse_scenario(copy.deepcopy(doc)), tmp_path / "cut", quiet=True)
    restore()
    capsys.readouterr()
    out = run_scenario(parse_scenario(copy.deepcopy(doc)), tmp_path / "cut", quiet=True,
                       resume=True)
    assert "small-strain" not in capsys.readouterr().err
    assert out.summary["warnings"] == whole.summary["warnings"]
