"""The error catalogue: every bad input gives exit code 2 and one line
``tetcontact: error: <what> (<file>, <key or line or element>)``, no traceback."""

from __future__ import annotations

from pathlib import Path

import pytest
from reliability_cases import (
    CASE,
    SOURCE_SHAPE,
    TARGET_SHAPE,
    TWO_TETS,
    assert_one_error_line,
    run_cli,
    run_main,
    write_case,
)

# (id, old text, new text, words in the message, the message's "(...)" ending)
SCHEMA_CASES = [
    ("toml-syntax", "dt = 1.0", "dt = = 1.0", "invalid TOML", "(case.toml, line 3)"),
    ("unknown-key", "steps = 4", "stpes = 4", "did you mean 'steps'", "(case.toml, run.stpes)"),
    ("wrong-type", "dt = 1.0", 'dt = "1.0"', "expected a number, got a string",
     "(case.toml, run.dt)"),
    ("missing-key", "dt = 1.0\n", "", "missing required key 'dt'", "(case.toml, run.dt)"),
    ("E-zero", "E = 5.0e7", "E = 0.0", "Young's modulus must be > 0",
     "(case.toml, source.material.E)"),
    ("E-negative", "E = 5.0e7", "E = -1.0", "Young's modulus must be > 0",
     "(case.toml, source.material.E)"),
    ("nu-half", "nu = 0.3", "nu = 0.5", "(-1, 0.5), got 0.5", "(case.toml, source.material.nu)"),
    ("nu-minus-one", "nu = 0.3", "nu = -1", "(-1, 0.5)", "(case.toml, source.material.nu)"),
    ("dt-zero", "dt = 1.0", "dt = 0.0", "must be > 0", "(case.toml, run.dt)"),
    ("steps-zero", "steps = 4", "steps = 0", "must be >= 1", "(case.toml, run.steps)"),
    ("snapshot-outside", "snapshots = [2.0]", "snapshots = [2.0, 9.0]",
     "snapshot time 9 s is outside the run (0 to 4 s)", "(case.toml, run.snapshots[1])"),
    ("snapshot-negative", "snapshots = [2.0]", "snapshots = [-1.0]", "outside the run",
     "(case.toml, run.snapshots[0])"),
    ("unknown-shape", 'shape = "sphere", center = [0.0,', 'shape = "sphre", center = [0.0,',
     "did you mean 'sphere'", "(case.toml, target.mesh.shape)"),
    ("unknown-element", 'element = "tet4"', 'element = "tet8"', "expected one of tet4, tet10",
     "(case.toml, source.element)"),
    ("unknown-formulation", 'formulation = "paper"', 'formulation = "penalty"',
     "expected one of paper, frictionless", "(case.toml, run.formulation)"),
    ("unknown-solver", 'solver = "superlu"', 'solver = "mumps"', "expected one of auto, amg",
     "(case.toml, run.solver)"),
    ("no-motion", CASE[CASE.index("[[source.boundary]]"):], "",
     "no prescribed motion", "(case.toml, source.boundary)"),
]


@pytest.mark.parametrize(("old", "new", "words", "where"),
                         [c[1:] for c in SCHEMA_CASES], ids=[c[0] for c in SCHEMA_CASES])
def test_scenario_error(tmp_path, capsys, old, new, words, where):
    assert old in CASE
    case = write_case(tmp_path, CASE.replace(old, new, 1))
    code, err = run_main(["run", str(case), "-o", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 2
    assert words in err, err
    assert err.endswith(where), err
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_scenario_missing(tmp_path, capsys):
    code, err = run_main(["run", str(tmp_path / "nope.toml")], capsys)
    assert code == 2
    assert err == f"tetcontact: error: scenario file not found ({tmp_path / 'nope.toml'})"


@pytest.mark.parametrize("kind", ["directory", "not-utf8"])
def test_scenario_unreadable(tmp_path, capsys, kind):
    # running as root, chmod 000 would not stop reading: use a folder and binary bytes
    path = tmp_path / "case.toml"
    if kind == "directory":
        path.mkdir()
        words = "scenario path is a directory"
    else:
        path.write_bytes(b"\xff\xfe\x00bad")
        words = "not UTF-8 text"
    code, err = run_main(["run", str(path)], capsys)
    assert code == 2 and words in err and err.endswith(f"({path})"), err


def _target_file_case(tmp_path: Path, mesh_text: str | bytes | None, name: str = "part.msh"
                      ) -> Path:
    if isinstance(mesh_text, bytes):
        (tmp_path / name).write_bytes(mesh_text)
    elif mesh_text is not None:
        (tmp_path / name).write_text(mesh_text)
    return write_case(tmp_path, CASE.replace(TARGET_SHAPE, f'mesh = {{ file = "{name}" }}'))


MESH_CASES = [
    ("missing", None, "mesh file not found", "(case.toml, target.mesh.file)"),
    ("not-a-mesh", "hello, this is a text file\n", "not a valid Gmsh .msh file",
     "(part.msh; named by case.toml, target.mesh.file)"),
    ("truncated", TWO_TETS[: TWO_TETS.index("$Elements") + 14], "truncated/corrupt",
     "(part.msh; named by case.toml, target.mesh.file)"),
    ("corrupt", TWO_TETS.replace("3 4 2 7 1 2 3 4 5", "3 4 2 7 1 2 3 4 x"), "not a valid Gmsh",
     "(part.msh; named by case.toml, target.mesh.file)"),
    ("no-tets", TWO_TETS.replace("3\n1 2 2", "1\n1 2 2").split("2 4 2 7")[0] + "$EndElements\n",
     "contains no tetrahedra", "(part.msh; named by case.toml, target.mesh.file)"),
    ("non-finite", TWO_TETS.replace("5 1 1 1", "5 nan 1 1"), "non-finite coordinates",
     "(part.msh, element 1; named by case.toml, target.mesh.file)"),
    ("degenerate", TWO_TETS.replace("5 1 1 1", "5 0.5 0.5 0"), "element 1 has zero volume",
     "(part.msh, element 1; named by case.toml, target.mesh.file)"),
]


@pytest.mark.parametrize(("text", "words", "where"), [c[1:] for c in MESH_CASES],
                         ids=[c[0] for c in MESH_CASES])
def test_mesh_file_error(tmp_path, capsys, text, words, where):
    case = _target_file_case(tmp_path, text)
    code, err = run_main(["run", str(case), "-o", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 2
    assert words in err and err.endswith(where), err


def test_good_mesh_file_is_read(tmp_path):
    # the reference for MESH_CASES: the unmodified file reads (and has its group)
    from tetcontact.io.msh import read_msh

    (tmp_path / "part.msh").write_text(TWO_TETS)
    mesh = read_msh(tmp_path / "part.msh")
    assert mesh.n_cells == 2 and "top" in mesh.node_groups


BOX_SOURCE = ('mesh = { shape = "box", lower = [0.06, -0.02, -0.02], upper = [0.1, 0.02, 0.02], '
              'size = 0.02 }')
SETUP_CASES = [
    ("selection-empty", CASE.replace("normal = [1.0, 0.0, 0.0] } }",
                                     "normal = [1.0, 0.0, 0.0] }, box = { lower = [1.0, 1.0, "
                                     "1.0], upper = [2.0, 2.0, 2.0] } }"),
     "the selection matches no node", "(case.toml, source.boundary[0].select)"),
    ("group-unknown", CASE.replace(SOURCE_SHAPE, BOX_SOURCE).replace(
        "select = { surface = true, halfspace = { point = [0.101, 0.0, 0.0], "
        "normal = [1.0, 0.0, 0.0] } }", 'select = { group = "right" }'),
     "group 'right' does not exist in the source mesh (groups: volume, xmax, xmin, ymax, "
     "ymin, zmax, zmin)", "(case.toml, source.boundary[0].select.group)"),
    ("rigid-body-free", CASE.replace("velocity = { x = -0.002, y = 0.0, z = 0.0 }",
                                     "velocity = { x = -0.002 }"),
     "leaves a rigid-body motion free", "(case.toml, source.boundary)"),
    ("interpenetrating", CASE.replace("center = [0.101, 0.0, 0.0], radius",
                                      "center = [0.09, 0.0, 0.0], radius"),
     "the bodies already interpenetrate at t = 0: source node", "(case.toml, source.mesh)"),
]


@pytest.mark.parametrize(("text", "words", "where"), [c[1:] for c in SETUP_CASES],
                         ids=[c[0] for c in SETUP_CASES])
def test_setup_error(tmp_path, capsys, text, words, where):
    assert text != CASE
    case = write_case(tmp_path, text)
    code, err = run_main(["run", str(case), "-o", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 2
    assert words in err and err.endswith(where), err


def test_interpenetration_says_how_deep(tmp_path, capsys):
    case = write_case(tmp_path, SETUP_CASES[3][1])
    code, err = run_main(["run", str(case), "-o", str(tmp_path / "out"), "--quiet"], capsys)
    # the balls overlap by 11 mm along x; the deepest surface node is at most that deep
    depth = float(err.split(" mm inside")[0].rsplit(" ", 1)[1])
    assert code == 2 and 0 < depth <= 11.0 + 1e-9, err
    assert ") m is " in err  # and where


def test_output_dir_not_empty(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"], capsys)
    assert code == 2
    assert "output directory exists and is not empty; pass --overwrite" in err
    assert err.endswith(f"({out})")
    assert (out / "notes.txt").read_text() == "mine"


def test_output_dir_below_a_file(tmp_path, capsys):
    # root ignores permission bits, so make the folder impossible: its parent is a file
    blocker = tmp_path / "results.txt"
    blocker.write_text("a file")
    out = blocker / "run1"
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"], capsys)
    assert code == 2
    assert err == (f"tetcontact: error: output directory cannot be created: {str(blocker)!r} "
                   f"is a file, not a directory ({out})")


def test_output_dir_in_proc(tmp_path, capsys):
    out = Path("/proc/tetcontact-test-out")
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"], capsys)
    assert code == 2
    assert err.startswith("tetcontact: error: output directory cannot be created: ")
    assert err.endswith(f"({out})")


def test_output_path_is_a_file(tmp_path, capsys):
    out = tmp_path / "out"
    out.write_text("x")
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(out), "--quiet"], capsys)
    assert code == 2 and "output path exists and is not a directory" in err


def test_debug_shows_the_traceback(tmp_path, capsys):
    case = write_case(tmp_path, CASE.replace("nu = 0.3", "nu = 0.7"))
    code = __import__("tetcontact.cli", fromlist=["main"]).main(["run", str(case), "--debug"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" in err
    assert err.strip().splitlines()[-1].startswith("tetcontact: error: Poisson's ratio")


def test_command_line_error_is_one_line(capsys):
    code, err = run_main(["run"], capsys)
    assert code == 2 and err.endswith("(command line)")


@pytest.mark.parametrize(("old", "new", "words"), [
    ("nu = 0.3", "nu = 0.5", "Poisson's ratio"),
    ("steps = 4", "stpes = 4", "did you mean 'steps'"),
])
def test_catalogue_through_a_subprocess(tmp_path, old, new, words):
    case = write_case(tmp_path, CASE.replace(old, new))
    p = run_cli(["run", str(case), "-o", str(tmp_path / "out")])
    assert p.returncode == 2
    assert_one_error_line(p.stderr)
    assert words in p.stderr


def test_mesh_error_through_a_subprocess(tmp_path):
    case = _target_file_case(tmp_path, "garbage\n")
    p = run_cli(["run", str(case), "-o", str(tmp_path / "out")])
    assert p.returncode == 2
    assert_one_error_line(p.stderr)
    assert "named by case.toml, target.mesh.file" in p.stderr


def test_unwritable_mesh_cache(tmp_path, capsys, monkeypatch):
    blocker = tmp_path / "cache-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("TETCONTACT_CACHE", str(blocker / "meshes"))
    code, err = run_main(["run", str(write_case(tmp_path)), "-o", str(tmp_path / "out"),
                          "--quiet"], capsys)
    assert code == 2
    assert "cannot write the mesh cache" in err and "TETCONTACT_CACHE" in err
    assert err.endswith("(case.toml, target.mesh)"), err
