"""Friction and velocity tables through the command line: a block pressed, then pushed
sideways and back in one scenario; its outputs, its resume (bitwise), mu = 0 against the
frictionless formulation (bitwise) and the refusals of malformed input (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from reliability_cases import history_rows, run_main, vtu_arrays, write_case
from test_resume import _interrupt_at, assert_same_results

from tetcontact.model.motion import VelocityProfile

BLOCK = """\
[run]
formulation = "coulomb"
friction = 0.3
dt = 1.0
steps = 6
solver = "superlu"

[target]
mesh = { shape = "box", lower = [-0.01, -0.01, -0.01], upper = [0.04, 0.04, 0.0], size = 0.01 }

[source]
mesh = { shape = "box", lower = [0.0, 0.0, 0.0], upper = [0.03, 0.03, 0.02], size = 0.01 }
material = { E = 5.0e7, nu = 0.3 }
element = "tet4"

[[source.boundary]]
select = { group = "zmax" }
# pressed by 0.1 mm in 2 s, then pushed along +x by 0.4 mm and back by 0.2 mm
velocity = { x = [[0.0, 0.0], [2.0, 0.0], [2.0, 2e-4], [4.0, 2e-4], [4.0, -1e-4]], y = 0.0, z = [[0.0, -5e-5], [2.0, -5e-5], [2.0, 0.0]] }
"""


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def test_velocity_profile_displacement_is_the_exact_integral():
    p = VelocityProfile((0.0, 2.0, 2.0, 4.0, 6.0), (1.0, 3.0, -1.0, 1.0, 1.0))
    # 0-2: ramp 1 -> 3 (area 4); jump to -1; 2-4: ramp -1 -> 1 (area 0); then 1 m/s held
    assert p.displacement(0.0) == 0.0
    assert p.displacement(1.0) == pytest.approx(1.0 + 0.5)  # v = 1 + t
    assert p.displacement(2.0) == pytest.approx(4.0)
    assert p.displacement(3.0) == pytest.approx(4.0 - 0.5)  # v = -1 + (t - 2)
    assert p.displacement(4.0) == pytest.approx(4.0)
    assert p.displacement(9.0) == pytest.approx(9.0)  # the last velocity held
    assert p.velocity(2.0) == -1.0 and p.velocity(1.0) == 2.0 and p.velocity(7.0) == 1.0


def test_block_pressed_then_pushed_writes_the_friction_outputs(tmp_path, capsys):
    out = tmp_path / "out"
    code, err = run_main(["run", str(write_case(tmp_path, BLOCK)), "-o", str(out), "--quiet"],
                         capsys)
    assert code == 0, err
    s = _summary(out)
    fr = s["friction"]
    assert fr["mu"] == 0.3 and len(fr["outer_iterations"]) == 6
    assert fr["stick_nodes"] + fr["slip_nodes"] == s["final_contact_nodes"] > 0
    assert fr["dissipation"] > 0.0 and fr["max_slip"] > 0.0
    rows = history_rows(out)
    fx = [float(r[3]) for r in rows]
    fz = [float(r[5]) for r in rows]
    assert abs(fx[1]) < 1e-3 * fz[1]  # pressed only: no net tangential force
    assert fx[3] < -0.25 * fz[3]  # pushed along +x: the plate holds it back, near mu
    assert all(abs(x) <= 0.3 * z * (1 + 1e-6) for x, z in zip(fx, fz, strict=True))
    assert fx[5] > fx[3]  # pushed back: the friction force turned
    a = vtu_arrays(out / "source_0006.vtu")
    assert a["point:contact_traction"].shape == (len(a["points"]), 3)
    stick, contact = a["point:stick"], a["point:contact"]
    assert set(stick.tolist()) <= {0, 1} and a["point:slip"].max() > 0.0
    assert ((stick == 1) <= (contact == 1)).all()


def test_friction_resume_in_process_is_bitwise(tmp_path, capsys, monkeypatch):
    case = str(write_case(tmp_path, BLOCK))
    ref, out = tmp_path / "ref", tmp_path / "out"
    assert run_main(["run", case, "-o", str(ref), "--quiet"], capsys)[0] == 0
    _interrupt_at(monkeypatch, 4)  # inside the push: slip history carried over
    assert run_main(["run", case, "-o", str(out), "--quiet"], capsys)[0] == 130
    monkeypatch.undo()
    assert run_main(["run", case, "-o", str(out), "--quiet", "--resume"], capsys)[0] == 0
    assert_same_results(out, ref)
    a, b = _summary(out)["friction"], _summary(ref)["friction"]
    assert a == b


def test_mu_zero_is_the_frictionless_run_bit_for_bit(tmp_path, capsys):
    frictionless = BLOCK.replace('formulation = "coulomb"\nfriction = 0.3\n',
                                 'formulation = "frictionless"\n')
    zero = BLOCK.replace("friction = 0.3", "friction = 0.0")
    a, b = tmp_path / "a", tmp_path / "b"
    assert run_main(["run", str(write_case(tmp_path, frictionless, "a.toml")), "-o", str(a),
                     "--quiet"], capsys)[0] == 0
    assert run_main(["run", str(write_case(tmp_path, zero, "b.toml")), "-o", str(b),
                     "--quiet"], capsys)[0] == 0
    assert_same_results(a, b)
    assert "friction" not in _summary(a) and "friction" not in _summary(b)


@pytest.mark.parametrize(("old", "new", "words"), [
    ("x = [[0.0, 0.0], [2.0, 0.0]", "x = [[1.0, 0.0], [2.0, 0.0]",
     "must start at time 0, got 1 s (case.toml, source.boundary[0].velocity.x[0])"),
    ("[2.0, 2e-4], [4.0, 2e-4]", "[2.0, 2e-4], [1.0, 2e-4]",
     "times must not decrease: 1 s after 2 s (case.toml, source.boundary[0].velocity.x[3])"),
    ("[2.0, 0.0], [2.0, 2e-4]", "[2.0, 0.0], [2.0, 2e-4], [2.0, 1e-4]",
     "is given three times"),
    ("[4.0, -1e-4]]", "[4.0]]",
     "expected a pair [time, velocity], got [4.0] (case.toml, source.boundary[0].velocity.x[4])"),
    ("z = [[0.0, -5e-5], [2.0, -5e-5], [2.0, 0.0]]", "z = []",
     "got an empty array (case.toml, source.boundary[0].velocity.z)"),
    ('formulation = "coulomb"\nfriction = 0.3', 'formulation = "paper"',
     "a velocity table needs formulation 'frictionless' or 'coulomb'"),
    ("friction = 0.3", "friction = -0.1", "between 0 and 10, got -0.1 (case.toml, run.friction)"),
    ('formulation = "coulomb"', 'formulation = "paper"',
     "formulation 'paper' takes no friction coefficient"),
])
def test_malformed_friction_input_is_one_line_exit_2(tmp_path, capsys, old, new, words):
    assert old in BLOCK
    code, err = run_main(["run", str(write_case(tmp_path, BLOCK.replace(old, new))), "-o",
                          str(tmp_path / "o"), "--quiet"], capsys)
    assert code == 2 and words in err, err
