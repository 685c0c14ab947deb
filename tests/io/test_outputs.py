"""What a run writes: every VTU's arrays, the PVD's bodies, read_results, the summary."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pytest
from output_cases import ARRAYS, run_plate, write_plate

import tetcontact
from tetcontact.errors import InputError
from tetcontact.io.vtu import GMSH_TO_VTK_TET10
from tetcontact.mesh.boundary import extract_boundary
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario


@pytest.fixture(scope="module", params=[("paper", "tet4"), ("frictionless", "tet4"),
                                        ("paper", "tet10")], ids=lambda p: "-".join(p))
def plate_run(request, tmp_path_factory) -> tuple[str, Path]:
    formulation, element = request.param
    folder = tmp_path_factory.mktemp(f"{formulation}-{element}")
    return formulation, run_plate(folder, formulation=formulation, element=element)


def _faces(mesh: meshio.Mesh) -> np.ndarray:
    """Boundary faces in Gmsh order (the VTU holds VTK's tet10 order)."""
    cells = mesh.cells[0].data
    if cells.shape[1] == 10:
        cells = cells[:, GMSH_TO_VTK_TET10]  # the permutation is its own inverse
    return extract_boundary(cells)


def _surface_nodes(mesh: meshio.Mesh) -> np.ndarray:
    return np.unique(_faces(mesh))


def test_every_vtu_has_the_same_arrays_including_step_0(plate_run):
    _, out = plate_run
    res = tetcontact.read_results(out)
    assert len(res) == 4  # steps 0..3
    for i in range(len(res)):
        m = res.mesh(i)
        assert set(m.point_data) == ARRAYS["point"], (res.files[i], set(m.point_data))
        assert set(m.cell_data) == ARRAYS["cell"]


def test_gap_is_defined_on_every_surface_node_and_nan_inside(plate_run):
    _, out = plate_run
    res = tetcontact.read_results(out)
    for i in (0, len(res) - 1):
        a = res.arrays(i)
        surf = _surface_nodes(res.mesh(i))
        inner = np.setdiff1d(np.arange(len(a["points"])), surf)
        assert np.isfinite(a["gap"][surf]).all()
        assert np.isnan(a["gap"][inner]).all()
    # step 0: the lowest node is 0.5 mm above the plate (to the mesh's faceting)
    g0 = res.arrays(0)["gap"]
    assert np.nanmin(g0) == pytest.approx(0.0005, abs=2e-5)
    assert (res.arrays(0)["contact_pressure"] == 0).all()


def test_contact_pressure_balances_the_normal_force(plate_run):
    """Pressure x tributary area summed over the nodes that carry area equals the normal
    force on those nodes: all contact nodes for tet4 (so it is the total force), the
    mid-edge nodes for tet10 (the corners of a quadratic face have no tributary area; their
    pressure is the mean of their edges' and their consistent forces are not in it)."""
    from tetcontact.fem.surface import tributary_areas

    _, out = plate_run
    res = tetcontact.read_results(out)
    a = res.arrays(len(res) - 1)
    faces = _faces(res.mesh(len(res) - 1))
    contact = a["contact"] > 0
    normals = np.zeros_like(a["points"])
    normals[contact] = [0.0, 0.0, 1.0]  # the plate's top face
    areas = tributary_areas(a["deformed"], faces, normals)
    carry = np.zeros(len(contact), bool)
    carry[np.unique(faces[:, 3:]) if faces.shape[1] == 6 else np.unique(faces)] = True
    carry &= contact
    fz = a["contact_force"][carry, 2].sum()
    assert fz > 1.0
    if faces.shape[1] == 3:
        assert fz == pytest.approx(res.history["force_z"][-1], rel=1e-12)
    # 5 %: the pressure uses the target normal at each node's closest point and the
    # current coordinates, the check the plate's normal
    assert (a["contact_pressure"][carry] * areas[carry]).sum() == pytest.approx(fz, rel=0.05)


def test_pvd_lists_every_body_at_every_time(plate_run):
    _, out = plate_run
    sets = list(ET.parse(out / "results.pvd").getroot().iter("DataSet"))
    by_time: dict[float, set[str]] = {}
    for d in sets:
        by_time.setdefault(float(d.get("timestep")), set()).add(d.get("file"))
        assert (out / d.get("file")).is_file()
    assert sorted(by_time) == [0.0, 1.0, 2.0, 3.0]
    for t, files in by_time.items():
        assert files == {f"source_{int(t):04d}.vtu", "target.vtu"}


def test_read_results_returns_history_and_series(plate_run):
    _, out = plate_run
    res = tetcontact.read_results(out)
    csv = np.genfromtxt(out / "history.csv", delimiter=",", names=True)
    assert res.history.dtype.names == csv.dtype.names
    for name in csv.dtype.names:
        np.testing.assert_array_equal(res.history[name], csv[name])
    assert res.history["step"].dtype == np.int64
    np.testing.assert_array_equal(res.times, [0.0, 1.0, 2.0, 3.0])
    assert [f.name for f in res.files] == [f"source_{k:04d}.vtu" for k in range(4)]
    assert res.target().points.shape[1] == 3
    assert res.summary["status"] == "done"
    m = meshio.read(res.files[-1])
    np.testing.assert_array_equal(res.arrays(-1)["displacement"], m.point_data["displacement"])


def test_read_results_refuses_a_folder_that_is_not_a_run(tmp_path):
    with pytest.raises(InputError, match=r"no results.pvd: not the output folder of a run"):
        tetcontact.read_results(tmp_path)
    with pytest.raises(InputError, match="results folder not found"):
        tetcontact.read_results(tmp_path / "missing")
    (tmp_path / "results.pvd").write_text("<VTKFile/>")  # a file, not the folder
    with pytest.raises(InputError, match="not a folder: give the output folder of a run"):
        tetcontact.read_results(tmp_path / "results.pvd")


def test_summary_documents_contact_and_closest_distance(plate_run):
    _, out = plate_run
    s = json.loads((out / "summary.json").read_text())
    assert s["contact_steps"] >= 1
    # the ball reaches ~7 % strain at step 2: the one small-strain warning (issue 13)
    assert [w for w in s["warnings"] if "small-strain linear elasticity" not in w] == []
    assert s["max_strain"]["value"] > 0.05
    assert s["closest_distance"] <= 1e-6
    assert s["figures"]["section"]["rule"] == "contact"


def test_no_contact_warns_with_the_closest_distance(tmp_path, capsys):
    # 0.2 mm per step for 3 steps after a 1 mm gap: never touches, closest 0.4 mm at t = 3
    case = write_plate(tmp_path, steps=3, vz=-0.0002, gap=0.001)
    run_scenario(load_scenario(case), tmp_path / "out")
    err = capsys.readouterr().err
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["contact_steps"] == 0
    assert s["closest_distance"] == pytest.approx(0.0004, abs=2e-5)
    assert s["closest_distance_step"] == 3
    [line] = [w for w in s["warnings"] if "never touched" in w]
    assert "0.4" in line and "mm at t = 3 s" in line and "units" in line
    assert line in err
    # quiet drops the progress bar, not the warning
    run_scenario(load_scenario(case), tmp_path / "quiet", quiet=True)
    assert "tetcontact: warning: the bodies never touched" in capsys.readouterr().err
    assert json.loads((tmp_path / "quiet" / "summary.json").read_text())["warnings"]


def test_read_results_names_a_damaged_vtu_in_one_line(plate_run, tmp_path):
    import shutil

    _, done = plate_run
    out = tmp_path / "out"
    shutil.copytree(done, out)
    (out / "source_0001.vtu").write_bytes(b"<VTKFile")
    res = tetcontact.read_results(out)
    with pytest.raises(InputError, match=r"not a readable VTU file: .*source_0001.vtu\)$"):
        res.mesh(1)
    (out / "source_0001.vtu").unlink()
    with pytest.raises(InputError, match=r"VTU file not found \(.*source_0001.vtu\)"):
        res.arrays(1)
    res.mesh(2)  # the others still read
