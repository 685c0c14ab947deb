"""Surface loads in a scenario ([[bodies.load]], [[source.load]]): the keys, their bad
input (one line naming the key), and a run of a block under a pressure on its top."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.io.read_results import read_results
from tetcontact.scenario import load_scenario, parse_scenario
from tetcontact.stepping.run import run_scenario

E, NU, L, H, P = 5.0e7, 0.3, 0.03, 0.02, 2.0e5
PIN = "{ box = { lower = [-1e-9, -1e-9, 0.019999], upper = [1e-9, 1e-9, 0.020001] } }"
PIN_B = "{ box = { lower = [0.029999, -1e-9, 0.019999], upper = [0.030001, 1e-9, 0.020001] } }"

OLD = f"""
[run]
formulation = "frictionless"
dt = 1.0
steps = 2

[target]
mesh = {{ shape = "box", lower = [-0.01, -0.01, -0.03], upper = [0.04, 0.04, -0.005], size = 0.01 }}

[source]
mesh = {{ shape = "box", lower = [0.0, 0.0, 0.0], upper = [{L}, {L}, {H}], size = 0.01 }}
material = {{ E = {E}, nu = {NU} }}

[[source.boundary]]
select = {{ group = "zmin" }}
velocity = {{ z = 0.0 }}

[[source.boundary]]
select = {PIN}
velocity = {{ x = 0.0, y = 0.0 }}

[[source.boundary]]
select = {PIN_B}
velocity = {{ y = 0.0 }}

[[source.load]]
select = {{ group = "zmax" }}
pressure = [[0.0, 0.0], [2.0, {2 * P}]]
"""


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_pressure_table_on_the_top_of_a_block_run(tmp_path):
    out = tmp_path / "out"
    run_scenario(load_scenario(_write(tmp_path, OLD)), out, quiet=True)
    res = read_results(out)
    header = (out / "history.csv").read_text().splitlines()[0]
    assert "load" not in header  # the history's columns are those of every run
    for k, t in ((1, 1.0), (2, 2.0)):
        m = res.mesh(k)
        X, u = m.points, m.point_data["displacement"]
        p = P * t  # the table, linear in t
        ref = np.stack([NU * p * X[:, 0] / E, NU * p * X[:, 1] / E, -p * X[:, 2] / E], 1)
        assert np.abs(u - ref).max() <= 1e-8 * P * H / E


def _doc(load: str, rigid_load: bool = False) -> dict:
    text = OLD.split("[[source.load]]")[0] + load
    if rigid_load:
        text = text.replace("[target]\n", "[target]\nload = { pressure = 1.0 }\n")
    return tomllib.loads(text)


def _message(doc: dict) -> str:
    with pytest.raises(InputError) as exc:
        parse_scenario(doc)
    return str(exc.value)


BODIES = """
[run]
formulation = "frictionless"
dt = 1.0
steps = 1

[[bodies]]
name = "floor"
kind = "rigid"
mesh = { shape = "box", lower = [-0.01, -0.01, -0.03], upper = [0.04, 0.04, -0.005], size = 0.01 }

[[bodies.load]]
select = { group = "zmax" }
pressure = 1.0e5

[[bodies]]
name = "block"
kind = "deformable"
mesh = { shape = "box", lower = [0.0, 0.0, 0.0], upper = [0.03, 0.03, 0.02], size = 0.01 }
material = { E = 5.0e7, nu = 0.3 }

[[bodies.boundary]]
select = { group = "zmin" }
velocity = { x = 0.0, y = 0.0, z = 0.0 }

[[contact]]
pair = ["block", "floor"]
"""


def test_a_load_on_a_rigid_body_is_refused_at_its_key():
    msg = _message(tomllib.loads(BODIES))
    assert "(scenario, bodies[0].load)" in msg and "deformable body" in msg
    assert "\n" not in msg


@pytest.mark.parametrize("load,key,words", [
    ('[[source.load]]\nselect = { group = "zmax" }\npressure = 1.0\ntraction = { z = 1.0 }\n',
     "source.load[0].traction", "pressure and traction on the same faces"),
    ('[[source.load]]\nselect = { group = "zmax" }\n', "source.load[0]",
     "needs a pressure or a traction"),
    ('[[source.load]]\nselect = { group = "zmax" }\npressure = nan\n', "source.load[0].pressure",
     "finite"),
    ('[[source.load]]\nselect = { group = "zmax" }\ntraction = { x = [[0.0, 1.0], [1.0, inf]] }\n',
     "source.load[0].traction.x[1]", "finite"),
    ('[[source.load]]\nselect = { group = "zmax" }\npressure = [[1.0, 1.0]]\n',
     "source.load[0].pressure[0]", "start at time 0"),
    ('[[source.load]]\nselect = { group = "zmax" }\npressure = 1.0\nforce = 2.0\n',
     "source.load[0].force", "unknown key"),
])
def test_bad_loads_are_one_line_naming_the_key(load, key, words):
    msg = _message(_doc(load))
    assert f"(scenario, {key})" in msg and words in msg, msg
    assert "\n" not in msg


@pytest.mark.parametrize("load,key,words", [
    # one node (a corner) is selected: no face has all its nodes in the selection
    (f"[[source.load]]\nselect = {PIN}\npressure = 1.0\n", "source.load[0].select",
     "picks no boundary face"),
    ('[[source.load]]\nselect = { group = "zmax" }\npressure = 1.0\n'
     '[[source.load]]\nselect = { group = "xmax" }\npressure = 2.0\n'
     '[[source.load]]\nselect = { surface = true }\ntraction = { x = 1.0 }\n',
     "source.load[2]", "pressure and traction on the same faces (source.load[0] and "
     "source.load[2])"),
])
def test_bad_load_faces_are_refused_before_the_run(tmp_path, load, key, words):
    text = OLD.split("[[source.load]]")[0] + load
    with pytest.raises(InputError) as exc:
        run_scenario(load_scenario(_write(tmp_path, text)), tmp_path / "out", quiet=True)
    msg = str(exc.value)
    assert f"(s.toml, {key}" in msg and words in msg, msg
    assert "\n" not in msg


def test_a_load_below_a_deformable_body_of_a_bodies_document():
    text = BODIES.replace("""[[bodies.load]]
select = { group = "zmax" }
pressure = 1.0e5

""", "") + """
[[bodies.load]]
select = { group = "zmax" }
traction = { y = [[0.0, 0.0], [1.0, 3.0e3]] }
"""
    doc = tomllib.loads(text.replace("[[contact]]", "[[bodies.load]]\nselect = { group = "
                                     "\"xmax\" }\npressure = 1.0\n\n[[contact]]"))
    (load, traction) = parse_scenario(doc).source.loads
    assert load.key == "bodies[1].load[0]" and load.pressure == 1.0
    assert traction.key == "bodies[1].load[1]" and traction.traction[0] == 0.0
    assert traction.traction[1].at(0.5) == pytest.approx(1.5e3)
