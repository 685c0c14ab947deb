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
