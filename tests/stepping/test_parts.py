"""A source mesh of several parts that no element connects: each part must be held."""

from __future__ import annotations

import textwrap
from pathlib import Path

import meshio
import numpy as np
import pytest

from tetcontact.cli import main
from tetcontact.errors import InputError
from tetcontact.mesh.structured import box_tets
from tetcontact.scenario import load_scenario
from tetcontact.stepping.setup import check_restrains_rigid_motion, connected_parts


def _two_boxes():
    """Two 2 x 2 x 2 boxes of 20 mm: A at x in [0.06, 0.08] m, B at x in [0.09, 0.11] m."""
    pa, ca = box_tets(2, lower=(0.06, -0.01, -0.01), upper=(0.08, 0.01, 0.01))
    pb, cb = box_tets(2, lower=(0.09, -0.01, -0.01), upper=(0.11, 0.01, 0.01))
    return np.concatenate([pa, pb]), np.concatenate([ca, cb + len(pa)]), len(pa)


def _face_dofs(points, x):
    nodes = np.flatnonzero(np.isclose(points[:, 0], x))
    return np.sort((3 * nodes[:, None] + np.arange(3)).ravel())


SCENARIO = textwrap.dedent("""
    [run]
    formulation = "paper"
    dt = 1.0
    steps = 2
    solver = "superlu"

    [target]
    mesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.02 }}

    [source]
    mesh = {{ file = "parts.msh" }}
    material = {{ E = 5.0e7, nu = 0.3 }}

    [[source.boundary]]
    select = {{ halfspace = {{ point = [{x}, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }} }}
    velocity = {{ x = -0.002, y = 0.0, z = 0.0 }}
""")


def _scenario(tmp_path: Path, x: float) -> Path:
    points, cells, _ = _two_boxes()
    tags = {"gmsh:physical": [np.ones(len(cells), int)],
            "gmsh:geometrical": [np.ones(len(cells), int)]}
    meshio.write_points_cells(str(tmp_path / "parts.msh"), points, [("tetra", cells)],
                              cell_data=tags, file_format="gmsh22", binary=False)
    path = tmp_path / "case.toml"
    path.write_text(SCENARIO.format(x=x))
    return path


def test_connected_parts_labels_the_two_boxes():
    points, cells, na = _two_boxes()
    count, label = connected_parts(len(points), cells)
    assert count == 2
    assert (label[:na] == label[0]).all() and (label[na:] == label[na]).all()
    assert label[0] != label[na]


def test_a_part_without_prescribed_motion_is_named(tmp_path):
    # the whole body is held (B's far face is prescribed), so the body-wide rank test
    # passes; box A floats
    points, cells, na = _two_boxes()
    scenario = load_scenario(_scenario(tmp_path, 0.11))
    dofs = _face_dofs(points, 0.11)
    check_restrains_rigid_motion(points, dofs, scenario)  # body-wide: passes (the old check)
    with pytest.raises(InputError) as err:
        check_restrains_rigid_motion(points, dofs, scenario, cells)
    text = str(err.value)
    assert "the source mesh has 2 parts that no element connects" in text
    assert "the part of 27 nodes around node 13 at (0.07, 0, 0) m is not held" in text
    assert text.endswith("(case.toml, source.boundary)")


def test_a_part_held_by_too_few_components_is_named(tmp_path):
    # A gets only x on one face: it can still slide in y and z
    points, cells, na = _two_boxes()
    scenario = load_scenario(_scenario(tmp_path, 0.11))
    held_a = 3 * np.flatnonzero(np.isclose(points[:, 0], 0.06))
    dofs = np.sort(np.concatenate([_face_dofs(points, 0.11), held_a]))
    with pytest.raises(InputError, match="the part of 27 nodes around node 13"):
        check_restrains_rigid_motion(points, dofs, scenario, cells)


def test_every_part_held_passes(tmp_path):
    points, cells, _ = _two_boxes()
    scenario = load_scenario(_scenario(tmp_path, 0.11))
    dofs = np.sort(np.concatenate([_face_dofs(points, 0.11), _face_dofs(points, 0.06)]))
    check_restrains_rigid_motion(points, dofs, scenario, cells)


def test_run_with_a_loose_part_exits_2(tmp_path, capsys):
    # it used to run to `done` (SuperLU factored the singular system) with zero force
    case = _scenario(tmp_path, 0.1099)
    code = main(["run", str(case), "-o", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("tetcontact: error: the source mesh has 2 parts") and "\n" not in err
    assert "the part of 27 nodes" in err and err.endswith("(case.toml, source.boundary)")
    assert not (tmp_path / "out" / "history.csv").exists()
