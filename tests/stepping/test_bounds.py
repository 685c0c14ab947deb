"""Geometry and motion bounds of a run: placement, selection normals, prescribed travel."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from tetcontact.errors import InputError
from tetcontact.mesh.structured import box_tets
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.scenario import Selection, load_scenario
from tetcontact.stepping.bounds import (
    MAX_BODY_SIZE,
    MAX_REACH,
    MIN_BODY_SIZE,
    check_motion_bounds,
    check_placement,
)
from tetcontact.stepping.setup import select_nodes


@pytest.fixture(scope="module")
def box():
    points, cells = box_tets(3, upper=(0.1, 0.1, 0.1))
    return TetMesh(points=points, cells=cells)


def _moved(mesh, points):
    return TetMesh(points=points, cells=mesh.cells)


def test_placement_within_bounds_passes(box):
    check_placement(box, "the mesh file", "(case.toml, source.mesh.file)")
    far = _moved(box, box.points + 0.9 * MAX_REACH * 0.1)
    check_placement(far, "the translation", "(case.toml, source.mesh.translate)")


@pytest.mark.parametrize(("factor", "words"), [
    (1e308, "makes the body 1e+307 m across"),  # finite, but volumes would overflow
    (2 * MAX_BODY_SIZE / 0.1, "makes the body 2e+06 m across"),
    (0.5 * MIN_BODY_SIZE / 0.1, "makes the body 5e-07 m across"),
    (1e-300, "makes the body 1e-301 m across"),
])
def test_body_size_out_of_bounds_is_refused(box, factor, words):
    with np.errstate(over="ignore"):
        mesh = _moved(box, box.points * factor)
    with pytest.raises(InputError) as err:
        check_placement(mesh, "scaling by x", "(case.toml, source.mesh.scale)")
    assert words in str(err.value) and str(err.value).endswith("(case.toml, source.mesh.scale)")


@pytest.mark.parametrize("offset", [1.1 * MAX_REACH * 0.1, 1e308, -1e200])
def test_body_too_far_from_the_origin_is_refused(box, offset):
    # a 0.1 m box at 1e308 m: every edge vector rounds to zero (it ran into "element 0 has
    # non-positive volume" at step 1, exit 3)
    mesh = _moved(box, box.points + np.array([0.0, offset, 0.0]))
    with pytest.raises(InputError, match=r"from the origin, more than 1e\+06 times its size "
                                         r"\(0\.1 m\).*\(case.toml, target.mesh.translate\)$"):
        check_placement(mesh, "the translation", "(case.toml, target.mesh.translate)")


def test_non_finite_placement_is_refused(box):
    points = box.points.copy()
    points[3, 0] = np.inf
    with pytest.raises(InputError, match=r"not finite numbers \(case.toml, source.mesh.rotate\)"):
        check_placement(_moved(box, points), "the rotation", "(case.toml, source.mesh.rotate)")


@pytest.mark.parametrize("normal", [(1e308, 0.0, 0.0), (1e-300, 0.0, 0.0), (2.0, 0.0, 0.0),
                                    (1.7e308, 1e-300, 0.0)])
def test_halfspace_normal_of_any_length_selects_the_same_nodes(box, normal):
    # a normal of 1e308 made the tolerance -inf and selected every node (the run was
    # `done` with zero force)
    def pick(n):
        sel = Selection(halfspace=((0.05, 0.0, 0.0), n))
        return select_nodes(box, np.arange(box.n_points), sel, "source.boundary[0].select",
                            "case.toml")

    reference = pick((1.0, 0.0, 0.0))
    assert 0 < reference.size < box.n_points
    assert np.array_equal(pick(normal), reference)


SCENARIO = textwrap.dedent("""
    [run]
    formulation = "paper"
    dt = {dt}
    steps = {steps}

    [target]
    mesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.02 }}

    [source]
    mesh = {{ shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, size = 0.02 }}
    material = {{ E = 5.0e7, nu = 0.3 }}

    [[source.boundary]]
    select = {{ surface = true }}
    velocity = {{ x = {vx}, y = 0.0 }}

    [[source.boundary]]
    select = {{ surface = true }}
    velocity = {{ z = {vz} }}
""")


def _scenario(tmp_path: Path, dt=1.0, steps=4, vx=-0.002, vz=0.0):
    path = tmp_path / "case.toml"
    path.write_text(SCENARIO.format(dt=dt, steps=steps, vx=vx, vz=vz))
    return load_scenario(path)


@pytest.mark.parametrize(("kw", "key", "words"), [
    ({"vx": -1e308}, "source.boundary[0].velocity.x", "moves the source beyond 1.8e308 m"),
    ({"vz": 3e5, "steps": 1}, "source.boundary[1].velocity.z", "moves the source 300000 m"),
    ({"dt": 1e300, "steps": 1}, "source.boundary[0].velocity.x", "(dt = 1e+300 s, 1 steps)"),
    ({"steps": 10**9, "vx": -1.0}, "source.boundary[0].velocity.x", "1e+09 m"),
])
def test_prescribed_travel_beyond_bounds_is_refused(tmp_path, box, kw, key, words):
    # a velocity of 1e308 m/s was an internal error (OverflowError, exit 1)
    scenario = _scenario(tmp_path, **kw)
    with pytest.raises(InputError) as err:
        check_motion_bounds(box.points, scenario)
    assert words in str(err.value), str(err.value)
    assert str(err.value).endswith(f"(case.toml, {key})")


def test_prescribed_travel_within_bounds_passes(tmp_path, box):
    check_motion_bounds(box.points, _scenario(tmp_path, steps=10**6, vx=-0.05))


FAR_TETS = """$MeshFormat
2.2 0 8
$EndMeshFormat
$Nodes
5
1 10000000.0 0 0
2 10000001.0 0 0
3 10000000.0 1 0
4 10000000.0 0 1
5 10000001.0 1 1
$EndNodes
$Elements
2
1 4 2 7 1 1 2 3 4
2 4 2 7 1 2 3 4 5
$EndElements
"""


def _far_file(tmp_path: Path) -> Path:
    """Two unit tets 1e7 m out along x (ten million body sizes)."""
    path = tmp_path / "far.msh"
    path.write_text(FAR_TETS)
    return path


def test_far_mesh_file_translated_back_is_accepted(tmp_path):
    from tetcontact.scenario import MeshSpec
    from tetcontact.stepping.setup import build_mesh

    spec = MeshSpec(file=_far_file(tmp_path), translate=(-1e7, 0.0, 0.0))
    mesh = build_mesh(spec, 1, "target.mesh", "case.toml")
    assert np.abs(mesh.points).max() <= 1.0 + 1e-9


def test_far_mesh_file_left_far_names_the_file_key(tmp_path):
    from tetcontact.scenario import MeshSpec
    from tetcontact.stepping.setup import build_mesh

    with pytest.raises(InputError, match=r"^the mesh file puts the body 1e\+07 m from the "
                                         r"origin.*\(case.toml, target.mesh.file\)$"):
        build_mesh(MeshSpec(file=_far_file(tmp_path)), 1, "target.mesh", "case.toml")
    with pytest.raises(InputError, match=r"^the rotation by 90 degrees puts the body .*"
                                         r"\(case.toml, target.mesh.rotate\)$"):
        build_mesh(MeshSpec(file=_far_file(tmp_path), rotate_axis=(0.0, 0.0, 1.0),
                            rotate_angle=90.0), 1, "target.mesh", "case.toml")


@pytest.mark.parametrize(("point", "expected"), [((1.7e308, 0.0, 0.0), 0),
                                                 ((-1.7e308, 1.7e308, 0.0), 64)])
def test_halfspace_point_far_away_selects_a_whole_side(box, recwarn, point, expected):
    # (x - point) . n overflows to +-inf for such points: still on one side, never NaN
    sel = Selection(halfspace=(point, (0.6, -0.8, 0.0)))
    if expected == 0:
        with pytest.raises(InputError, match="the selection matches no node"):
            select_nodes(box, np.arange(box.n_points), sel, "source.boundary[0].select",
                         "case.toml")
    else:
        got = select_nodes(box, np.arange(box.n_points), sel, "source.boundary[0].select",
                           "case.toml")
        assert got.size == expected
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
