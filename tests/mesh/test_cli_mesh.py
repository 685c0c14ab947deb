import argparse

import numpy as np
import pytest

from tetcontact.cli_mesh import add_mesh_commands, mesh_info
from tetcontact.errors import InputError
from tetcontact.io.msh import read_msh
from tetcontact.mesh.generate import generate_box


def _run(argv):
    parser = argparse.ArgumentParser(prog="tetcontact")
    add_mesh_commands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_mesh_then_info(tmp_path, capsys):
    out = tmp_path / "cyl.msh"
    argv = ["mesh", "cylinder", "--radius", "0.5", "--axis", "0", "0", "1", "--size", "0.3",
            "--order", "2", "--msh-version", "2.2", "-o", str(out)]  # fmt: skip
    assert _run(argv) == 0
    mesh = read_msh(out)
    assert mesh.order == 2 and {"top", "bottom", "side"} <= set(mesh.face_groups)
    capsys.readouterr()
    assert _run(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"nodes:         {mesh.n_points}" in text
    assert "tet10" in text and "side:" in text


def test_mesh_with_refinement(tmp_path):
    out = tmp_path / "s.msh"
    argv = ["mesh", "sphere", "--radius", "1", "--size", "0.4", "--refine-point", "0", "0", "-1",
            "--refine-radius", "0.3", "--refine-size", "0.15", "-o", str(out)]  # fmt: skip
    assert _run(argv) == 0
    assert read_msh(out).n_cells > 0


@pytest.mark.parametrize(
    "argv",
    [
        ["mesh", "box", "--radius", "1", "--size", "0.5", "-o", "x.msh"],
        ["mesh", "sphere", "--size", "0.5", "-o", "x.msh"],
        ["mesh", "sphere", "--radius", "1", "--size", "0.5", "--refine-size", "0.1", "-o", "x.msh"],
        ["mesh", "sphere", "--radius", "1", "--size", "0.5", "-o", "x.vtu"],
        ["info", "does-not-exist.msh"],
    ],
)
def test_bad_input_raises_input_error(argv, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError):
        _run(argv)


def test_mesh_info_of_unit_cube():
    info = mesh_info(generate_box(size=0.5))
    assert info["element_type"] == "tet4"
    assert np.isclose(info["volume"], 1.0) and np.isclose(info["surface_area"], 6.0)
    assert info["bbox_lower"] == [0.0, 0.0, 0.0] and info["bbox_upper"] == [1.0, 1.0, 1.0]
    assert 0 < info["quality_min"] <= info["quality_mean"] <= 1
    assert info["groups"]["xmin"]["faces"] > 0


@pytest.mark.parametrize("argv, missing", [
    # a box without corners silently meshed the unit cube (4.4 million tets at 0.01 m)
    (["mesh", "box", "--size", "0.01", "-o", "x.msh"], "--lower and --upper"),
    (["mesh", "box", "--lower", "0", "0", "0", "--size", "0.01", "-o", "x.msh"], "--upper"),
    (["mesh", "cylinder", "--radius", "0.1", "--size", "0.01", "-o", "x.msh"], "--axis"),
])
def test_shape_dimensions_are_required(argv, missing, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=f"needs {missing} \\(no default"):
        _run(argv)
    assert not (tmp_path / "x.msh").exists()


def test_too_many_elements_refused_unless_force(tmp_path, monkeypatch):
    import tetcontact.mesh.generate as gen

    argv = ["mesh", "sphere", "--radius", "0.05", "--size", "2e-4", "-o", str(tmp_path / "b.msh")]
    with pytest.raises(InputError, match=r"about 314 million tetrahedra .* \(command line, "
                                         r"--size\)$"):
        _run(argv)
    seen = {}

    def fake_sphere(**kw):  # --force lifts the limit (without meshing 314 million tets here)
        seen.update(kw)
        raise InputError("stop")

    monkeypatch.setitem(gen.SHAPES, "sphere", fake_sphere)
    with pytest.raises(InputError, match="stop"):
        _run([*argv, "--force"])
    assert seen["max_elements"] is None


@pytest.mark.parametrize("argv, where", [
    (["mesh", "sphere", "--radius", "0.05", "--size", "0.2"], "--size"),
    (["mesh", "sphere", "--radius", "1e308", "--size", "1e307"], "--radius"),
    (["mesh", "box", "--lower", "0", "0", "0", "--upper", "1", "1", "1e-10", "--size", "0.1"],
     "--upper"),
    (["mesh", "sphere", "--radius", "0.05", "--size", "0.01", "--refine-point", "0", "0", "0",
      "--refine-radius", "0.01", "--refine-size", "1e-5"], "--refine-size"),
])
def test_gmsh_input_errors_name_the_option(argv, where, tmp_path):
    # these were "internal error: Exception: ..." (exit 1) or meshed for hours
    with pytest.raises(InputError) as info:
        _run([*argv, "-o", str(tmp_path / "x.msh")])
    assert str(info.value).endswith(f"(command line, {where})")


def test_gmsh_failure_names_the_shape(tmp_path, monkeypatch):
    import tetcontact.mesh.generate as gen

    def fails(**kwargs):
        raise Exception("Invalid boundary mesh (overlapping facets) on surface 1")

    monkeypatch.setattr(gen, "_mesh_sphere", fails)
    with pytest.raises(InputError) as info:
        _run(["mesh", "sphere", "--radius", "0.05", "--size", "0.01", "-o",
              str(tmp_path / "x.msh")])
    text = str(info.value)
    assert text.startswith("Gmsh could not mesh the sphere: Invalid boundary mesh")
    assert "likely cause: an element size too large" in text
    assert text.endswith("(command line, mesh sphere)")
