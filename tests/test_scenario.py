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


# --------------------------------------------------------------------------- generated meshes

_BALL = ('[run]\nformulation = "paper"\ndt = 1.0\nsteps = 1\n{run}\n'
         '[target]\nmesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, '
         'size = {size} }}\n'
         '[source]\nmesh = {{ shape = "box", lower = [0.06, -0.01, -0.01], upper = [0.08, 0.01, '
         '0.01], size = 0.005 }}\nmaterial = {{ E = 1e7, nu = 0.3 }}\n'
         '[[source.boundary]]\nselect = {{ surface = true }}\nvelocity = {{ x = -0.001 }}\n')


def _ball(tmp_path, size, run=""):
    from tetcontact.scenario import load_scenario

    path = tmp_path / "case.toml"
    path.write_text(_BALL.format(size=size, run=run))
    return load_scenario(path)


def test_too_many_elements_refused_at_parse_time(tmp_path):
    from tetcontact.errors import InputError

    with pytest.raises(InputError) as info:  # grew to gigabytes before
        _ball(tmp_path, "2e-4")
    text = str(info.value)
    assert "about 314 million tetrahedra" in text and "run.max_elements" in text
    assert "--force" not in text and text.endswith("(case.toml, target.mesh.size)")


def test_run_max_elements_sets_the_limit(tmp_path):
    from tetcontact.errors import InputError

    assert _ball(tmp_path, "0.01").run.max_elements == 20_000_000
    s = _ball(tmp_path, "2e-4", "max_elements = 400_000_000")
    assert s.run.max_elements == 400_000_000 and s.target.mesh.max_elements == 400_000_000
    with pytest.raises(InputError, match=r"above the limit of 1e\+03; .*\(case.toml, "
                                         r"target.mesh.size\)$"):
        _ball(tmp_path, "0.01", "max_elements = 1000")
    with pytest.raises(InputError, match=r"must be >= 1, got 0 \(case.toml, run.max_elements\)"):
        _ball(tmp_path, "0.01", "max_elements = 0")


@pytest.mark.parametrize("size, words, key", [
    ("0.2", "exceeds the sphere's diameter 0.1 m", "target.mesh.size"),
    ("1e-300", "more than 1e15 tetrahedra", "target.mesh.size"),
])
def test_shapes_gmsh_cannot_mesh_name_the_key(tmp_path, size, words, key):
    from tetcontact.errors import InputError

    with pytest.raises(InputError) as info:  # was "internal error: Exception: ..."
        _ball(tmp_path, size)
    assert words in str(info.value) and str(info.value).endswith(f"(case.toml, {key})")


def test_parse_scenario_takes_a_dict_without_a_path():
    import tomllib

    from tetcontact.scenario import parse_scenario

    data = tomllib.loads(_BALL.format(size="0.01", run=""))
    s = parse_scenario(data)
    assert s.path.name == "scenario" and s.source.E == 1e7
    data["source"]["material"]["E"] = 2e7  # the scenario keeps its own copy
    assert s.source.E == 1e7 and s.data["source"]["material"]["E"] == 1e7


def test_parse_scenario_takes_numpy_values_and_tuples():
    # a parameter study from Python passes numpy scalars, arrays and tuples: they are
    # numbers and vectors, not "expected an integer, got int64"
    import tomllib

    import numpy as np

    from tetcontact.scenario import parse_scenario

    data = tomllib.loads(_BALL.format(size="0.01", run=""))
    data["run"]["steps"] = np.int64(2)
    data["source"]["material"]["E"] = np.float32(2e7)
    data["source"]["mesh"]["lower"] = np.array(data["source"]["mesh"]["lower"])
    data["target"]["mesh"]["center"] = tuple(data["target"]["mesh"]["center"])
    s = parse_scenario(data)
    assert s.run.steps == 2 and type(s.run.steps) is int
    assert s.source.E == 2e7 and type(s.source.E) is float
    data["run"]["steps"] = np.bool_(True)
    with pytest.raises(InputError, match="expected an integer, got"):
        parse_scenario(data)


def test_parse_scenario_non_string_key_is_an_input_error():
    import tomllib

    from tetcontact.scenario import parse_scenario

    data = tomllib.loads(_BALL.format(size="0.01", run=""))
    data["run"][5] = 1  # was TypeError: 'int' object is not iterable
    with pytest.raises(InputError) as info:
        parse_scenario(data)
    assert "keys must be strings" in str(info.value)
    assert str(info.value).endswith("(scenario, run.5)")


@pytest.mark.parametrize("nu", [0.499, 0.4999999999])
def test_tet4_near_incompressible_is_refused(tmp_path, nu):
    # tet4 locks: a ball on a plate gave 34 times tet10's force at nu = 0.4999, status done
    text = GOOD.replace("nu = 0.49 }", f"nu = {nu!r} }}")
    assert text != GOOD
    path = tmp_path / "case.toml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert f"Poisson's ratio {nu!r} is too close to 0.5 for tet4" in msg
    assert 'element = "tet10"' in msg and msg.endswith("(case.toml, source.material.nu)")
    path.write_text(text.replace('element = "tet4"', 'element = "tet10"'))
    assert load_scenario(path).source.nu == nu  # tet10 does not lock


def test_tet4_at_the_largest_accepted_nu_loads(tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(GOOD.replace("nu = 0.49 }", "nu = 0.495 }"))
    assert load_scenario(path).source.nu == 0.495
