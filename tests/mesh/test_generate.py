import subprocess
import sys

import numpy as np
import pytest

from tetcontact.errors import InputError, MissingDependencyError
from tetcontact.mesh import generate as gen
from tetcontact.mesh.boundary import compute_boundary, face_normals
from tetcontact.mesh.checks import tet_quality, tet_volumes
from tetcontact.mesh.generate import (
    Refinement,
    generate_box,
    generate_cached,
    generate_cylinder,
    generate_hemisphere,
    generate_sphere,
)

MID_EDGES = [(0, 1), (1, 2), (2, 0), (0, 3), (2, 3), (1, 3)]


def test_sphere_volume_within_facet_error():
    radius = 1.0
    mesh = generate_sphere(center=(0.2, 0, 0), radius=radius, size=0.25)
    b = compute_boundary(mesh)
    x = mesh.points[b.faces]
    # circumradius of each boundary triangle -> sagitta of the spherical cap over it
    a, bb, c = (np.linalg.norm(x[:, i] - x[:, j], axis=1) for i, j in [(1, 2), (2, 0), (0, 1)])
    r_c = a * bb * c / (4 * b.areas)
    sagitta = radius - np.sqrt(radius**2 - r_c**2)
    exact = 4 / 3 * np.pi * radius**3
    volume = tet_volumes(mesh.points, mesh.cells).sum()
    # inscribed polyhedron: smaller than the ball by at most the caps (~ A s / 2 each)
    assert 0 < exact - volume <= (b.areas * sagitta).sum()
    assert np.allclose(np.linalg.norm(mesh.points[b.nodes] - (0.2, 0, 0), axis=1), radius)


def test_tet10_sphere_places_boundary_mid_edge_nodes_on_the_sphere():
    mesh = generate_sphere(radius=0.05, size=0.02, order=2)
    b = compute_boundary(mesh)
    assert mesh.cells.shape[1] == 10
    assert np.allclose(np.linalg.norm(mesh.points[b.faces[:, 3:]], axis=2), 0.05, rtol=1e-6)


def test_hemisphere_flat_group_is_planar_with_normal_minus_axis():
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    centre = np.array([0.0, 0.5, -0.2])
    mesh = generate_hemisphere(center=centre, radius=1.0, axis=2 * axis, size=0.3)
    flat = mesh.face_groups["flat"]
    normals, areas = face_normals(mesh.points, flat)
    assert np.allclose((mesh.points[mesh.node_groups["flat"]] - centre) @ axis, 0.0, atol=1e-9)
    assert np.allclose(normals, -axis, atol=1e-9)
    assert np.isclose(areas.sum(), np.pi, rtol=0.05)
    curved = mesh.points[mesh.node_groups["curved"]] - centre
    assert np.allclose(np.linalg.norm(curved, axis=1), 1.0)
    assert (curved @ axis > -1e-9).all()
    assert set(mesh.face_groups) == {"flat", "curved"} and "volume" in mesh.node_groups


def test_box_face_groups_have_outward_normals():
    mesh = generate_box(lower=(0, 0, 0), upper=(1, 2, 3), size=0.6)
    expected = {
        "xmin": (-1, 0, 0), "xmax": (1, 0, 0), "ymin": (0, -1, 0),
        "ymax": (0, 1, 0), "zmin": (0, 0, -1), "zmax": (0, 0, 1),
    }  # fmt: skip
    assert list(mesh.face_groups) == list(expected)
    for name, normal in expected.items():
        normals, _ = face_normals(mesh.points, mesh.face_groups[name])
        assert np.allclose(normals, normal), name
    assert np.array_equal(mesh.node_groups["volume"], np.arange(mesh.n_points))


def test_cylinder_groups():
    base = np.array([0.0, 0.0, 0.1])
    axis = np.array([0.0, 0.0, 2.0])
    mesh = generate_cylinder(base=base, axis=axis, radius=0.5, size=0.25)
    top_normals, _ = face_normals(mesh.points, mesh.face_groups["top"])
    bottom_normals, _ = face_normals(mesh.points, mesh.face_groups["bottom"])
    side = mesh.points[mesh.node_groups["side"]]
    assert np.allclose(top_normals, (0, 0, 1)) and np.allclose(bottom_normals, (0, 0, -1))
    assert np.allclose(np.hypot(side[:, 0], side[:, 1]), 0.5)
    assert np.isclose(mesh.points[:, 2].max(), 2.1) and np.isclose(mesh.points[:, 2].min(), 0.1)


def test_refinement_gives_smaller_elements_near_the_point():
    point = (0.0, 0.0, 0.0)
    mesh = generate_box(size=0.3, refine=Refinement(point, 0.2, 0.06))
    x = mesh.points[mesh.cells]
    edge = np.linalg.norm(x[:, 1] - x[:, 0], axis=1)
    distance = np.linalg.norm(x.mean(axis=1) - point, axis=1)
    assert edge[distance < 0.15].mean() < 0.1
    assert edge[distance > 0.8].mean() > 0.2


def test_tet10_box_mid_edge_nodes_at_edge_midpoints():
    mesh = generate_box(size=0.4, order=2)
    x = mesh.points[mesh.cells]
    for k, (i, j) in enumerate(MID_EDGES):
        assert np.allclose(x[:, 4 + k], 0.5 * (x[:, i] + x[:, j]))
    assert (tet_volumes(mesh.points, mesh.cells) > 0).all()


def test_generation_is_deterministic():
    a = generate_sphere(radius=1.0, size=0.3, refine=Refinement((0, 0, -1), 0.3, 0.1))
    b = generate_sphere(radius=1.0, size=0.3, refine=Refinement((0, 0, -1), 0.3, 0.1))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.cells, b.cells)


def test_generated_quality_is_positive():
    mesh = generate_sphere(radius=1.0, size=0.3)
    q = tet_quality(mesh.points, mesh.cells)
    assert (q > 0).all() and (q <= 1).all()


def test_generate_cached_writes_once_and_reads_back(tmp_path, monkeypatch):
    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path))
    first = generate_cached("box", size=0.5, upper=(1, 1, 2))
    files = list(tmp_path.glob("*.msh"))
    second = generate_cached("box", size=0.5, upper=(1, 1, 2))
    direct = generate_box(size=0.5, upper=(1, 1, 2))
    assert len(files) == 1 and list(tmp_path.glob("*.msh")) == files
    assert np.array_equal(first.points, direct.points)
    assert np.array_equal(second.cells, direct.cells)
    assert sorted(second.face_groups) == sorted(direct.face_groups)
    generate_cached("box", size=0.45, upper=(1, 1, 2))
    assert len(list(tmp_path.glob("*.msh"))) == 2


def test_read_cached_reads_only_what_is_cached(tmp_path, monkeypatch):
    """``read_cached`` (a distributed run's worker reading ahead) never meshes: None and
    no file when the mesh is not in the cache; the cached mesh, as ``generate_cached``
    gives it, when it is; a damaged entry is not regenerated."""
    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path))
    assert gen.read_cached("box", size=0.5, upper=(1, 1, 2)) is None
    assert list(tmp_path.glob("*.msh")) == []
    made = generate_cached("box", size=0.5, upper=(1, 1, 2))
    read = gen.read_cached("box", size=0.5, upper=(1, 1, 2))
    assert np.array_equal(read.points, made.points) and np.array_equal(read.cells, made.cells)
    (entry,) = tmp_path.glob("*.msh")
    entry.write_bytes(b"not a mesh")
    assert gen.read_cached("box", size=0.5, upper=(1, 1, 2)) is None
    assert entry.read_bytes() == b"not a mesh"
    with pytest.raises(InputError):  # the parameter checks run as for a new mesh
        gen.read_cached("box", size=-1.0)


def test_a_cached_mesh_is_refused_exactly_when_a_new_one_would_be(tmp_path, monkeypatch):
    # a cache entry written before a parameter check existed must not bypass that check
    import hashlib
    import json

    from tetcontact.mesh.limits import MeshParamError

    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path))
    thin = dict(lower=(-0.03, -0.03, -0.002), upper=(0.03, 0.03, 0.0), size=0.006)
    rigid = generate_cached("box", surface_only=True, **thin)
    (entry,) = tmp_path.glob("*.msh")
    with pytest.raises(MeshParamError, match="exceeds the box's z extent"):
        generate_box(**thin)
    # the same file under the plain box's key, as a cache from before the check holds it
    key = json.dumps({"shape": "box", "params": gen._jsonable(dict(thin)),
                      "gmsh": gen._gmsh_version(), "format": 1}, sort_keys=True)
    stale = tmp_path / f"box-{hashlib.sha256(key.encode()).hexdigest()[:32]}.msh"
    stale.write_bytes(entry.read_bytes())
    with pytest.raises(MeshParamError, match="exceeds the box's z extent"):
        generate_cached("box", **thin)
    assert rigid.n_cells > 0


def test_rigid_thin_box_is_one_structured_layer_with_the_box_groups():
    mesh = generate_box(lower=(-0.03, -0.03, -0.002), upper=(0.03, 0.03, 0.0), size=0.006,
                        surface_only=True)
    z = np.unique(mesh.points[:, 2])
    assert z.tolist() == [-0.002, 0.0]  # one layer across the thickness
    assert np.unique(mesh.points[:, 0]).size == 11  # 0.06 m / 0.006 m cubes along x
    assert sorted(mesh.face_groups) == ["xmax", "xmin", "ymax", "ymin", "zmax", "zmin"]
    b = compute_boundary(mesh)
    assert b.faces.shape[0] == sum(f.shape[0] for f in mesh.face_groups.values())
    top = mesh.face_groups["zmax"]
    normals, areas = face_normals(mesh.points, top)
    assert np.allclose(normals, [0.0, 0.0, 1.0]) and areas.sum() == pytest.approx(0.06**2)
    assert tet_volumes(mesh.points, mesh.cells).sum() == pytest.approx(0.06 * 0.06 * 0.002)
    tet10 = generate_box(lower=(0, 0, 0), upper=(0.01, 0.01, 0.001), size=0.004, order=2,
                         surface_only=True)
    assert tet10.cells.shape[1] == 10 and tet_volumes(tet10.points, tet10.cells).min() > 0
    # a box at least as thick as the size is meshed by Gmsh as before
    assert np.unique(generate_box(upper=(1, 1, 1), size=0.5, surface_only=True)
                     .points[:, 2]).size > 2


def test_scenario_allows_a_thin_box_for_a_rigid_body_only(tmp_path):
    from tetcontact.scenario import load_scenario

    body = ('mesh = {{ shape = "box", lower = [-0.03, -0.03, {lo}], upper = [0.03, 0.03, {hi}], '
            'size = 0.006 }}')
    text = f"""
[run]
formulation = "frictionless"
dt = 1.0
steps = 1
[target]
{body.format(lo=-0.002, hi=0.0)}
[source]
{body.format(lo=0.001, hi=0.011)}
material = {{ E = 1e6, nu = 0.3 }}
[[source.boundary]]
select = {{ group = "zmax" }}
velocity = {{ x = 0.0, y = 0.0, z = -0.0005 }}
"""
    path = tmp_path / "s.toml"
    path.write_text(text)
    load_scenario(path)  # the rigid plate 2 mm thick at size 6 mm is accepted
    path.write_text(text.replace("upper = [0.03, 0.03, 0.011]", "upper = [0.03, 0.03, 0.003]"))
    with pytest.raises(InputError, match=r"exceeds the box's z extent.*source\.mesh\.size"):
        load_scenario(path)


@pytest.mark.parametrize(
    "call",
    [
        lambda: generate_sphere(radius=-1.0, size=0.1),
        lambda: generate_sphere(radius=1.0, size=0.0),
        lambda: generate_sphere(radius=1.0, size=0.5, order=3),
        lambda: generate_box(lower=(0, 0, 0), upper=(1, 0, 1), size=0.1),
        lambda: generate_cylinder(axis=(0, 0, 0), radius=1.0, size=0.1),
        lambda: generate_cached("torus", size=0.1),
    ],
)
def test_bad_parameters_raise_input_error(call):
    with pytest.raises(InputError):
        call()


def test_missing_shared_library_message_names_packages():
    exc = OSError("libGLU.so.1: cannot open shared object file: No such file or directory")
    message = gen._missing_library_message(exc)
    assert "\n" not in message
    assert "libGLU.so" in message and "libglu1-mesa" in message


def test_gmsh_api_turns_import_failure_into_missing_dependency(monkeypatch):
    monkeypatch.setitem(sys.modules, "gmsh", None)
    with pytest.raises(MissingDependencyError, match="gmsh"):
        gen.gmsh_api()


def test_importing_mesh_and_reader_does_not_import_gmsh():
    code = "import sys, tetcontact.mesh, tetcontact.io.msh; print('gmsh' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
