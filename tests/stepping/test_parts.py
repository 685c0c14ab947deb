"""A source mesh of several parts that no element connects: each part must be held."""

from __future__ import annotations

import textwrap
from pathlib import Path

import meshio
import numpy as np
import pytest

from tetcontact.cli import main
from tetcontact.errors import InputError
from tetcontact.mesh.parts import face_connected_parts
from tetcontact.mesh.structured import box_tets
from tetcontact.scenario import load_scenario
from tetcontact.stepping.setup import check_restrains_rigid_motion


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


def _scenario(tmp_path: Path, x: float, mesh=None) -> Path:
    points, cells = mesh if mesh is not None else _two_boxes()[:2]
    tags = {"gmsh:physical": [np.ones(len(cells), int)],
            "gmsh:geometrical": [np.ones(len(cells), int)]}
    meshio.write_points_cells(str(tmp_path / "parts.msh"), points, [("tetra", cells)],
                              cell_data=tags, file_format="gmsh22", binary=False)
    path = tmp_path / "case.toml"
    path.write_text(SCENARIO.format(x=x))
    return path


def test_face_connected_parts_labels_the_two_boxes():
    points, cells, na = _two_boxes()
    parts = face_connected_parts(len(points), cells)
    assert parts.count == 2
    half = len(cells) // 2
    assert (parts.cell_part[:half] == parts.cell_part[0]).all()
    assert (parts.cell_part[half:] == parts.cell_part[half]).all()
    assert parts.cell_part[0] != parts.cell_part[half]
    assert np.array_equal(parts.part_nodes(int(parts.cell_part[0])), np.arange(na))
    assert (parts.multiplicity == 1).all()


def _join(pa, ca, pb, cb):
    """One mesh of A and B, B's nodes that coincide with A's merged into A's."""
    key = {tuple(np.round(p, 12)): i for i, p in enumerate(pa)}
    index = np.empty(len(pb), dtype=np.int64)
    new = []
    for j, p in enumerate(pb):  # a handful of nodes: test set-up only
        i = key.get(tuple(np.round(p, 12)))
        if i is None:
            new.append(j)
            i = len(pa) + len(new) - 1
        index[j] = i
    return np.concatenate([pa, pb[new]]), np.concatenate([ca, index[cb]])


BOX_A = dict(lower=(0.06, -0.01, -0.01), upper=(0.08, 0.01, 0.01))
HINGES = {  # B touches A at ...
    "node": dict(lower=(0.08, 0.01, 0.01), upper=(0.10, 0.03, 0.03)),
    "edge": dict(lower=(0.08, 0.01, -0.01), upper=(0.10, 0.03, 0.01)),
}


@pytest.mark.parametrize("kind", HINGES)
def test_a_part_joined_only_at_a_node_or_edge_is_named(tmp_path, kind):
    # B can turn about the shared node or edge: the run ended `done` with a garbage
    # displacement field (SuperLU factored the singular system) when only A was held
    pa, ca = box_tets(2, **BOX_A)
    pb, cb = box_tets(2, **HINGES[kind])
    points, cells = _join(pa, ca, pb, cb)
    assert len(points) == len(pa) + len(pb) - {"node": 1, "edge": 3}[kind]
    scenario = load_scenario(_scenario(tmp_path, 0.11))
    dofs = _face_dofs(points, 0.06)  # A's far face only
    check_restrains_rigid_motion(points, dofs, scenario)  # body-wide: passes (the old check)
    with pytest.raises(InputError) as err:
        check_restrains_rigid_motion(points, dofs, scenario, cells)
    shared = {"node": 1, "edge": 3}[kind]
    assert (f"is joined to the rest only through {shared} node(s) (no shared face: a hinge) "
            "and is not held") in str(err.value)
    assert "the part of 27 nodes around node" in str(err.value)


def test_a_part_pinned_at_three_corners_is_held_through_them(tmp_path):
    # B (2 x 2 x 2 cubes) sits on A (1 cube) and shares A's four top corners but no face
    # (the triangulations differ): B is held by A through those nodes
    pa, ca = box_tets(1, lower=(0.06, -0.01, -0.01), upper=(0.08, 0.01, 0.01))
    pb, cb = box_tets(2, lower=(0.06, -0.01, 0.01), upper=(0.08, 0.01, 0.03))
    points, cells = _join(pa, ca, pb, cb)
    assert face_connected_parts(len(points), cells).count == 2
    assert len(points) == len(pa) + len(pb) - 4
    scenario = load_scenario(_scenario(tmp_path, 0.11))
    bottom = np.flatnonzero(np.isclose(points[:, 2], -0.01))
    dofs = np.sort((3 * bottom[:, None] + np.arange(3)).ravel())
    check_restrains_rigid_motion(points, dofs, scenario, cells)
    # shifted by half its width in y, B shares only two of those corners: a line, about
    # which it turns
    pb, cb = box_tets(2, lower=(0.06, 0.0, 0.01), upper=(0.08, 0.02, 0.03))
    points, cells = _join(pa, ca, pb, cb)
    assert len(points) == len(pa) + len(pb) - 2
    bottom = np.flatnonzero(np.isclose(points[:, 2], -0.01))
    dofs = np.sort((3 * bottom[:, None] + np.arange(3)).ravel())
    with pytest.raises(InputError, match=r"only through 2 node\(s\)"):
        check_restrains_rigid_motion(points, dofs, scenario, cells)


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
    assert "the source mesh has 2 parts that no shared element face connects" in text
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


@pytest.mark.parametrize("kind", ["apart", "node-hinge"])
def test_run_with_a_loose_part_exits_2(tmp_path, capsys, kind):
    # it used to run to `done` (SuperLU factored the singular system): zero force, and for
    # the hinge a displacement field of garbage
    if kind == "apart":
        case, words = _scenario(tmp_path, 0.1099), "the part of 27 nodes"
    else:
        pa, ca = box_tets(2, **BOX_A)
        pb, cb = box_tets(2, **HINGES["node"])
        text = SCENARIO.format(x=0.0601).replace("normal = [1.0, 0.0, 0.0]",
                                                 "normal = [-1.0, 0.0, 0.0]")
        case = _scenario(tmp_path, 0.0601, _join(pa, ca, pb, cb))
        case.write_text(text)
        words = "only through 1 node(s) (no shared face: a hinge)"
    code = main(["run", str(case), "-o", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("tetcontact: error: the source mesh has 2 parts") and "\n" not in err
    assert words in err and err.endswith("(case.toml, source.boundary)")
    assert not (tmp_path / "out" / "history.csv").exists()
