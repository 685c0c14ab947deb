"""The command line: exit codes and one-line errors of main(argv)."""

from __future__ import annotations

import pytest

from tetcontact.cli import main


def test_version_exits_0(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("tetcontact ")


def test_help_exits_0(capsys):
    assert main(["run", "--help"]) == 0
    assert "--resume" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [[], ["frobnicate"], ["run"], ["run", "a.toml", "--bogus"]])
def test_usage_error_is_one_line_exit_2(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("tetcontact: error: ") and err[-1].endswith("(command line)")
    assert "Traceback" not in "\n".join(err)


def test_debug_is_accepted_after_the_subcommand(tmp_path, capsys):
    assert main(["run", str(tmp_path / "missing.toml"), "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith(
        "tetcontact: error: scenario file not found")


def test_multi_line_messages_are_joined(monkeypatch, capsys):
    import tetcontact.cli as cli
    from tetcontact.errors import InputError

    def boom(args):
        raise InputError("first\nsecond (x.toml, run)")

    monkeypatch.setattr(cli, "_cmd_run", boom)
    assert main(["run", "x.toml"]) == 2
    assert capsys.readouterr().err == "tetcontact: error: first second (x.toml, run)\n"


def test_internal_error_is_one_line_exit_1(monkeypatch, capsys):
    import tetcontact.cli as cli

    def bug(args):
        raise KeyError("oops")

    monkeypatch.setattr(cli, "_cmd_run", bug)
    assert main(["run", "x.toml"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: KeyError" in err and "--debug" in err


# --------------------------------------------------------------------------- helpers

import argparse  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

SRC = str(Path(__file__).resolve().parents[1] / "src")

# A coarse hemisphere on a plate: generating and running 2 steps takes about a second.
SMALL_CASE = """\
[run]
formulation = "frictionless"
dt = 1.0
steps = 2
solver = "superlu"

[target]
mesh = { shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0.0], size = 0.01 }

[source]
material = { E = 1.0e7, nu = 0.3 }

[source.mesh]
shape = "hemisphere"
center = [0.0, 0.0, 0.0202]
radius = 0.02
axis = [0.0, 0.0, -1.0]
size = 0.008

[[source.boundary]]
select = { group = "flat" }
velocity = { x = 0.0, y = 0.0, z = -2e-4 }
"""


def _error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tetcontact: error: "), err
    assert "Traceback" not in err and "internal error" not in err
    return lines[0]


def _cli(argv, stdout=subprocess.PIPE, timeout=120):
    env = dict(os.environ, PYTHONPATH=SRC)
    return subprocess.run([sys.executable, "-m", "tetcontact.cli", *argv], env=env,
                          stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=timeout)


# --------------------------------------------------------------------------- --help


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def test_every_subcommand_has_a_description_and_every_option_its_default():
    from tetcontact.cli import _build_parser

    subs = _subparsers(_build_parser())
    assert set(subs) == {"run", "validate", "mesh", "info"}
    for name, sub in subs.items():
        assert sub.description and len(sub.description) > 40, name
        for action in sub._actions:
            if not action.option_strings or action.dest == "help":
                continue
            text = (action.help or "").lower()
            assert "default" in text or "required" in text, (name, action.dest, text)


def test_mesh_help_says_which_options_each_shape_needs(capsys):
    assert main(["mesh", "--help"]) == 0
    out = capsys.readouterr().out
    for line in ("sphere      --radius R", "box         --lower X Y Z --upper X Y Z",
                 "cylinder    --radius R --axis X Y Z"):
        assert line in out


def test_run_solver_overrides_the_scenario(tmp_path, monkeypatch):
    import tetcontact.stepping.run as run

    seen = {}

    def fake_run(scenario, out, **kw):
        seen["solver"] = scenario.run.solver
        raise SystemExit(0)

    monkeypatch.setattr(run, "run_scenario", fake_run)
    case = tmp_path / "case.toml"
    case.write_text(SMALL_CASE)
    main(["run", str(case), "-o", str(tmp_path / "o"), "--solver", "amg"])
    assert seen["solver"] == "amg"


def test_run_solver_unknown_is_a_usage_error(tmp_path, capsys):
    assert main(["run", "x.toml", "--solver", "mumps"]) == 2
    assert "invalid choice: 'mumps'" in _error_line(capsys)


# --------------------------------------------------------------------------- info


def test_info_on_a_vtu_result_reads_it(tmp_path, capsys):
    import numpy as np

    from tetcontact.io.vtu import write_vtu

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    path = tmp_path / "source_0003.vtu"
    write_vtu(path, points, np.array([[0, 1, 2, 3]]), {"displacement": np.zeros((4, 3))},
              {"von_mises": np.zeros(1)})
    assert main(["info", str(path)]) == 0  # was: "not a valid Gmsh .msh file" (exit 2)
    out = capsys.readouterr().out
    assert "VTU result file" in out and "1 tetra" in out and "displacement (3)" in out
    assert "volume:        0.166667 m^3" in out


@pytest.mark.parametrize(("content", "words"), [
    (b"", "the file is empty"),
    (None, "not complete XML (truncated or not a VTU file?): no element found"),
    (bytes(range(256)) * 8, "not complete XML (truncated or not a VTU file?)"),
    (b'<?xml version="1.0"?>\n<a/>\n', "Expected tag 'VTKFile'"),
], ids=["empty", "truncated", "random-bytes", "other-xml"])
def test_info_on_a_damaged_vtu_is_one_line_exit_2(tmp_path, capsys, content, words):
    import numpy as np

    from tetcontact.io.vtu import write_vtu

    path = tmp_path / "source_0001.vtu"
    if content is None:  # a result cut short (a copy interrupted)
        write_vtu(path, np.eye(4, 3), np.array([[0, 1, 2, 3]]),
                  {"displacement": np.zeros((4, 3))})
        content = path.read_bytes()[: path.stat().st_size // 2]
    path.write_bytes(content)
    # was: exit 1 and meshio's "Error: Couldn't read file ... as vtu"
    assert main(["info", str(path)]) == 2
    line = _error_line(capsys)
    assert f"not a readable VTU file: {words}" in line and line.endswith(f"({path})")


def test_info_on_a_directory_says_so(tmp_path, capsys):
    assert main(["info", str(tmp_path)]) == 2
    assert "is a directory" in _error_line(capsys)


def test_info_on_a_run_folder_or_its_pvd_names_a_vtu_it_lists(tmp_path, capsys):
    """A [[bodies]] run has no source_0000.vtu: the hint names the first body's last VTU
    that results.pvd lists."""
    (tmp_path / "results.pvd").write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection"><Collection>\n'
        '<DataSet timestep="0.0" part="0" name="part" file="part_0000.vtu"/>\n'
        '<DataSet timestep="0.0" part="1" name="mould" file="mould_0000.vtu"/>\n'
        '<DataSet timestep="1.0" part="0" name="part" file="part_0001.vtu"/>\n'
        '<DataSet timestep="1.0" part="1" name="mould" file="mould_0001.vtu"/>\n'
        '</Collection></VTKFile>\n')
    assert main(["info", str(tmp_path)]) == 2
    assert _error_line(capsys) == (
        f"tetcontact: error: this is a run's output folder; give one of its VTU files, e.g. "
        f"{tmp_path / 'part_0001.vtu'} ({tmp_path})")
    assert main(["info", str(tmp_path / "results.pvd")]) == 2
    assert _error_line(capsys).startswith(
        f"tetcontact: error: a .pvd file only lists a run's VTU files; give one, e.g. "
        f"{tmp_path / 'part_0001.vtu'} (")


def test_info_on_dev_zero_is_refused_without_reading(capsys):
    assert main(["info", "/dev/zero"]) == 2
    assert "is a character device, not a regular file (/dev/zero)" in _error_line(capsys)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
@pytest.mark.parametrize("command", ["info", "run"])
def test_fifo_is_refused_instead_of_blocking(tmp_path, command):
    fifo = tmp_path / ("pipe.msh" if command == "info" else "pipe.toml")
    os.mkfifo(fifo)
    try:  # before: blocked forever waiting for a writer
        r = _cli([command, str(fifo)], timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail(f"tetcontact {command} blocked on a FIFO")
    assert r.returncode == 2 and "is a FIFO (named pipe), not a regular file" in r.stderr


def test_mesh_file_dev_zero_in_a_scenario_says_what_it_is(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(SMALL_CASE.replace(
        'mesh = { shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0.0], '
        'size = 0.01 }', 'mesh = { file = "/dev/zero" }'))
    assert main(["run", str(case), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    line = _error_line(capsys)  # was: "mesh file not found: /dev/zero"
    assert "mesh file is a character device, not a regular file: /dev/zero" in line
    assert line.endswith("(case.toml, target.mesh.file)")


def test_info_into_a_closed_pipe_exits_quietly(tmp_path):
    from tetcontact.mesh.generate import generate_box, write_msh

    path = tmp_path / "b.msh"
    write_msh(generate_box(size=0.5), path)
    read, write = os.pipe()
    os.close(read)  # the reader (e.g. head) has gone
    try:
        r = _cli(["info", str(path)], stdout=write)
    finally:
        os.close(write)
    assert r.returncode == 0 and r.stderr == ""  # was: a BrokenPipeError report


def test_broken_pipe_in_process_is_quiet(monkeypatch, capsys):
    import tetcontact.cli as cli

    def closed(args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(cli, "_cmd_run", closed)
    assert main(["run", "x.toml"]) == 0
    assert capsys.readouterr().err == ""


# --------------------------------------------------------------------------- long names


def test_output_folder_with_a_300_character_name_is_bad_input(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(SMALL_CASE)
    out = tmp_path / ("x" * 300)
    assert main(["run", str(case), "-o", str(out), "--quiet"]) == 2  # was exit 1 OSError
    line = _error_line(capsys)
    assert "output directory has a name that is too long (a path component of 300 bytes" \
        in line and "x" * 300 in line


def test_run_scenario_refuses_a_long_output_name_too(tmp_path):
    import tomllib

    from tetcontact.errors import InputError
    from tetcontact.scenario import parse_scenario
    from tetcontact.stepping.run import run_scenario

    scenario = parse_scenario(tomllib.loads(SMALL_CASE))
    with pytest.raises(InputError, match="output directory has a name that is too long"):
        run_scenario(scenario, tmp_path / ("y" * 300), quiet=True)


def test_mesh_output_with_a_long_name_is_bad_input(tmp_path, capsys):
    out = tmp_path / ("z" * 300 + ".msh")
    assert main(["mesh", "sphere", "--radius", "1", "--size", "0.5", "-o", str(out)]) == 2
    assert "output file has a name that is too long" in _error_line(capsys)


# --------------------------------------------------------------------------- API words


def test_python_callers_read_keywords_and_the_cli_reads_flags(tmp_path, capsys):
    import tomllib

    from tetcontact.errors import InputError
    from tetcontact.scenario import parse_scenario
    from tetcontact.stepping.run import run_scenario

    out = tmp_path / "o"
    out.mkdir()
    (out / "mine.txt").write_text("x")
    with pytest.raises(InputError) as info:
        run_scenario(parse_scenario(tomllib.loads(SMALL_CASE)), out, quiet=True)
    assert "pass overwrite=True" in str(info.value) and "--" not in str(info.value)
    case = tmp_path / "case.toml"
    case.write_text(SMALL_CASE)
    assert main(["run", str(case), "-o", str(out), "--quiet"]) == 2
    line = _error_line(capsys)
    assert "pass --overwrite" in line and "=True" not in line


# --------------------------------------------------------------------------- validate


def test_validate_refuses_to_overwrite_a_report(tmp_path, capsys):
    out = tmp_path / "report"
    out.mkdir()
    (out / "validation.md").write_text("old")
    assert main(["validate", "-o", str(out), "--quick"]) == 2
    assert "validation.md exists; pass --overwrite" in _error_line(capsys)
    assert (out / "validation.md").read_text() == "old"


def test_validate_default_folder_pass_fail_lines(tmp_path, monkeypatch, capsys):
    import tetcontact.validation as validation
    from tetcontact.validation.checks import Check, ValidationReport

    seen = {}

    def fake(out_dir, quick=False, *, overwrite=False, on_check=None):
        seen["out"] = Path(out_dir)
        checks = [Check("patch test tet4", True, "error 1e-15"),
                  Check("Hertz plane", False, "force +4.00 %")]
        for c in checks:
            on_check(c)
        return ValidationReport(Path(out_dir) / "validation.md", checks)

    monkeypatch.setattr(validation, "run_validation", fake)
    monkeypatch.chdir(tmp_path)
    code = main(["validate", "--quick"])
    out = capsys.readouterr()
    assert seen["out"] == Path("validation")  # not ./docs
    assert "pass  patch test tet4: error 1e-15" in out.out
    assert "FAIL  Hertz plane: force +4.00 %" in out.out
    assert "1 of 2 checks passed; report: validation/validation.md" in out.out
    assert code == 3 and "1 validation check(s) failed: Hertz plane" in out.err


def test_validation_checks_judge_the_patch_test():
    from tetcontact.validation.checks import patch_check

    good = {"szz": 1e-14, "sxx_syy": 0.0, "shear": 1e-15, "force": 0.0, "pressure": 2e-14,
            "penetration": 0.0}
    assert patch_check(1, good).passed
    assert not patch_check(2, {**good, "szz": 1e-3}).passed
    assert not patch_check(2, {**good, "penetration": 1e-9}).passed


def test_scenario_with_a_long_name_is_bad_input(tmp_path, capsys):
    assert main(["run", str(tmp_path / ("s" * 300 + ".toml"))]) == 2
    assert "scenario file has a name that is too long" in _error_line(capsys)
