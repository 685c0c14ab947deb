"""The scenario schema: every bad key, type and value gives one line naming the key."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from tetcontact.errors import InputError
from tetcontact.scenario import load_scenario

GOOD = textwrap.dedent("""
    [run]
    formulation = "paper"
    dt = 1.0
    steps = 25
    snapshots = [5.0, 10.0, 15.0, 25.0]
    solver = "auto"
    max_contact_iterations = 20

    [target]
    mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.003 }

    [source]
    mesh = { shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, size = 0.003 }
    material = { E = 5.0e7, nu = 0.49 }
    element = "tet4"

    [[source.boundary]]
    select = { surface = true, halfspace = { point = [0.101, 0.0, 0.0], normal = [1.0, 0.0, 0.0] } }
    velocity = { x = -0.001, y = 0.0, z = 0.0 }
""")


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "case.toml"
    p.write_text(text)
    return p


def test_good_scenario_parses(tmp_path):
    sc = load_scenario(_write(tmp_path, GOOD))
    assert sc.run.steps == 25 and sc.run.dt == 1.0
    assert sc.run.snapshots == (5.0, 10.0, 15.0, 25.0)
    assert sc.source.E == 5.0e7 and sc.source.nu == 0.49
    assert sc.source.boundary[0].velocity == {0: -0.001, 1: 0.0, 2: 0.0}
    assert sc.source.boundary[0].select.halfspace == ((0.101, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert sc.target.mesh.shape == "sphere" and sc.target.mesh.params["radius"] == 0.05


def test_example_file_parses():
    root = Path(__file__).resolve().parents[1]
    sc = load_scenario(root / "examples" / "two_balls.toml")
    assert sc.run.formulation == "paper"


@pytest.mark.parametrize(
    ("old", "new", "key", "words"),
    [
        ("steps = 25", "stps = 25", "run.stps", "did you mean 'steps'"),
        ("steps = 25", "steps = 0", "run.steps", ">= 1"),
        ("steps = 25", "steps = 2.5", "run.steps", "expected an integer"),
        ("dt = 1.0", "dt = -1.0", "run.dt", "> 0"),
        ("dt = 1.0", 'dt = "one"', "run.dt", "expected a number"),
        ('formulation = "paper"', 'formulation = "papr"', "run.formulation", "did you mean"),
        ('solver = "auto"', 'solver = "mumps"', "run.solver", "expected one of"),
        ("E = 5.0e7", "E = -5.0e7", "source.material.E", "> 0"),
        ("E = 5.0e7", "E = 0", "source.material.E", "> 0"),
        ("nu = 0.49", "nu = 0.5", "source.material.nu", "(-1, 0.5)"),
        ("nu = 0.49", "nu = -1.0", "source.material.nu", "(-1, 0.5)"),
        ('element = "tet4"', 'element = "hex8"', "source.element", "expected one of"),
        ('shape = "sphere", center = [0.0, 0.0, 0.0]', 'shape = "cube", center = [0.0, 0.0, 0.0]',
         "target.mesh.shape", "expected one of"),
        ("snapshots = [5.0, 10.0, 15.0, 25.0]", "snapshots = [5.0, 30.0]", "run.snapshots[1]",
         "outside the run"),
        ("snapshots = [5.0, 10.0, 15.0, 25.0]", "snapshots = [2.5]", "run.snapshots[0]",
         "not a step time"),
        ("radius = 0.05, size = 0.003 }\n\n[source]", "radius = 0.05 }\n\n[source]",
         "target.mesh.size", "missing required key"),
        ("velocity = { x = -0.001, y = 0.0, z = 0.0 }", "velocity = { w = 1.0 }",
         "source.boundary[0].velocity.w", "unknown key"),
        ("material = { E = 5.0e7, nu = 0.49 }", "material = { E = 5.0e7 }",
         "source.material.nu", "missing required key"),
        ("center = [0.101, 0.0, 0.0]", "center = [0.101, 0.0]", "source.mesh.center",
         "3 numbers"),
        ("surface = true,", 'surface = "yes",', "source.boundary[0].select.surface",
         "true or false"),
    ],
)
def test_schema_error_names_the_key(tmp_path, old, new, key, words):
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.endswith(f"(case.toml, {key})"), msg
    assert words in msg, msg


def test_missing_section(tmp_path):
    text = GOOD.split("[target]")[0]
    with pytest.raises(InputError, match=r"missing required key 'target' \(case.toml, target\)"):
        load_scenario(_write(tmp_path, text))


def test_no_boundary_entry(tmp_path):
    text = GOOD.split("[[source.boundary]]")[0]
    with pytest.raises(InputError, match="source.boundary"):
        load_scenario(_write(tmp_path, text))


def test_toml_syntax_error_gives_line(tmp_path):
    text = GOOD.replace("dt = 1.0", "dt = = 1.0")
    with pytest.raises(InputError, match=r"invalid TOML: .*\(case.toml, line 4\)"):
        load_scenario(_write(tmp_path, text))


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.toml")


def test_file_mesh_path_is_relative_to_scenario(tmp_path):
    text = GOOD.replace(
        'mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.003 }',
        'mesh = { file = "ball.msh", translate = [0.0, 0.0, 1.0] }')
    sc = load_scenario(_write(tmp_path, text))
    assert sc.target.mesh.file == tmp_path / "ball.msh"
    assert sc.target.mesh.translate == (0.0, 0.0, 1.0)


@pytest.mark.parametrize(("old", "new", "key", "words"), [
    ("dt = 1.0", "dt = 1" + "0" * 400, "run.dt", "must be finite"),
    ("steps = 25", "steps = 10000000000", "run.steps", "<= 1000000000"),
    ("dt = 1.0", "dt = 1e308", "run.steps", "not a finite number"),
    ("dt = 1.0", "dt = nan", "run.dt", "must be finite"),
    ("steps = 25", '"st\\neps" = 25', "run.st\\neps", "unknown key"),
])
def test_extreme_values_are_input_errors(tmp_path, old, new, key, words):
    path = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg and msg.endswith(f"(case.toml, {key})") and words in msg, msg


def test_deep_nesting_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="nested too deeply"):
        load_scenario(_write(tmp_path, "x = " + "[" * 100000))


def test_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "case.toml"
    path.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert load_scenario(path).run.steps == 25
