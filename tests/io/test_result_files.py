"""A run's output folder read back: the VTU points are the reference coordinates (the
``displacement`` field moves them), ``read_results`` gives both, makes the caller choose
the body of a two-body run, and refuses a damaged history.csv in one line."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import meshio
import numpy as np
import pytest

import tetcontact
from tetcontact.cli import main
from tetcontact.elements import ELEMENTS
from tetcontact.errors import InputError
from tetcontact.io.history import HISTORY_HEADER, target_pair_header
from tetcontact.scenario import load_scenario
from tetcontact.stepping import session as session_module
from tetcontact.stepping.run import run_scenario
from tetcontact.stepping.setup import build_mesh

# a ball (R = 20 mm) 0.5 mm above a plate, pressed 0.5 mm per step
ONE_BODY = """\
[run]
formulation = "{formulation}"
dt = 1.0
steps = 2
solver = "superlu"

[target]
mesh = {{ shape = "box", lower = [-0.03, -0.03, -0.02], upper = [0.03, 0.03, 0.0], size = 0.01 }}

[source]
mesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0205], radius = 0.02, size = 0.006 }}
material = {{ E = 1.0e6, nu = 0.3 }}
element = "{element}"

[[source.boundary]]
select = {{ surface = true, halfspace = {{ point = [0.0, 0.0, 0.0205], normal = [0.0, 0.0, 1.0] }} }}
velocity = {{ x = 0.0, y = 0.0, z = -5e-4 }}
"""

# two hemispheres 0.2 mm apart, flat faces away from each other; "up" pressed 0.5 mm
TWO_BODIES = textwrap.dedent("""\
    [run]
    dt = 1.0
    steps = 1

    [[bodies]]
    name = "low"
    kind = "deformable"
    mesh = { shape = "hemisphere", center = [0.0, 0.0, 0.0], radius = 0.02, axis = [0.0, 0.0, 1.0], size = 0.007 }
    material = { E = 1.0e7, nu = 0.3 }

    [[bodies.boundary]]
    select = { group = "flat" }
    velocity = { x = 0.0, y = 0.0, z = 0.0 }

    [[bodies]]
    name = "up"
    kind = "deformable"
    mesh = { shape = "hemisphere", center = [0.0, 0.0, 0.0402], radius = 0.02, axis = [0.0, 0.0, -1.0], size = 0.006 }
    material = { E = 2.0e7, nu = 0.45 }

    [[bodies.boundary]]
    select = { group = "flat" }
    velocity = { x = 0.0, y = 0.0, z = -5e-4 }

    [[contact]]
    pair = ["low", "up"]
    formulation = "mortar"
""")


def _close(a: np.ndarray, b: np.ndarray) -> None:
    """Equal to rounding: the paper stepper keeps x and writes u = x - X, so X + u is x
    to one ulp of the coordinates (4 ulp of the largest allowed)."""
    tol = 4 * np.finfo(float).eps * max(1.0, float(np.abs(b).max()))
    assert np.abs(a - b).max() <= tol


@pytest.fixture(scope="module", params=[("paper", "tet4"), ("frictionless", "tet10")],
                ids=lambda p: "-".join(p))
def one_body(request, tmp_path_factory):
    """A one-body run, the stepper's deformed positions of every step kept."""
    formulation, element = request.param
    tmp = tmp_path_factory.mktemp(f"{formulation}-{element}")
    case = tmp / "case.toml"
    case.write_text(ONE_BODY.format(formulation=formulation, element=element))
    scenario = load_scenario(case)
    deformed: dict[int, np.ndarray] = {}
    commit = session_module.RunSession.commit

    def keep(self, res, write_vtu):
        deformed[res.step] = res.points.copy()
        commit(self, res, write_vtu)

    mp = pytest.MonkeyPatch()
    mp.setattr(session_module.RunSession, "commit", keep)
    try:
        run_scenario(scenario, tmp / "out", quiet=True)
    finally:
        mp.undo()
    mesh = build_mesh(scenario.source.mesh, ELEMENTS[element].order, "source.mesh", case.name)
    return tmp / "out", mesh, deformed


@pytest.fixture(scope="module")
def two_bodies(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mortar")
    case = tmp / "case.toml"
    case.write_text(TWO_BODIES)
    scenario = load_scenario(case)
    deformed: dict[str, np.ndarray] = {}
    commit = session_module.RunSession.commit

    def keep(self, res, write_vtu):
        deformed.update({n: b.points.copy() for n, b in res.bodies.items()})
        commit(self, res, write_vtu)

    mp = pytest.MonkeyPatch()
    mp.setattr(session_module.RunSession, "commit", keep)
    try:
        run_scenario(scenario, tmp / "out", quiet=True)
    finally:
        mp.undo()
    meshes = {b.name: build_mesh(b.mesh, 1, f"{b.key}.mesh", case.name)
              for b in scenario.bodies}
    return tmp / "out", meshes, deformed


def test_vtu_points_are_the_reference_and_displacement_moves_them(one_body):
    out, mesh, deformed = one_body
    assert sorted(deformed) == [1, 2]
    for k in (0, 1, 2):
        m = meshio.read(out / f"source_{k:04d}.vtu")
        np.testing.assert_array_equal(m.points, mesh.points)  # VTK permutes cells only
        x = deformed.get(k, mesh.points)
        _close(m.points + m.point_data["displacement"], x)
    # the last step moved the ball: reference and deformed differ by the 1 mm drive
    u = meshio.read(out / "source_0002.vtu").point_data["displacement"]
    assert u[:, 2].min() == pytest.approx(-1e-3, rel=1e-9)


def test_read_results_gives_reference_and_deformed_points(one_body):
    out, mesh, deformed = one_body
    res = tetcontact.read_results(out)
    a = res.arrays(-1)
    np.testing.assert_array_equal(a["points"], mesh.points)
    np.testing.assert_array_equal(a["deformed"], a["points"] + a["displacement"])
    _close(a["deformed"], deformed[2])
    np.testing.assert_array_equal(res.mesh(-1).points, mesh.points)
    assert res.body("source").files == res.files
    assert res.body("target").kind == "rigid" and len(res.body("target")) == 1
    t = res.body("target").arrays(0)
    np.testing.assert_array_equal(t["deformed"], t["points"])  # a rigid body: no motion


def test_info_on_a_result_says_reference_and_deformed_boxes(one_body, capsys):
    out, mesh, deformed = one_body
    assert main(["info", str(out / "source_0002.vtu")]) == 0
    text = capsys.readouterr().out
    lo = mesh.points.min(axis=0)
    assert f"bounding box:  ({lo[0]:.6g}, {lo[1]:.6g}, {lo[2]:.6g})" in text
    assert "(reference: the points)" in text
    d_lo = deformed[2].min(axis=0)
    assert f"deformed box:  ({d_lo[0]:.6g}, {d_lo[1]:.6g}, {d_lo[2]:.6g})" in text


def test_two_body_vtus_hold_reference_points(two_bodies):
    out, meshes, deformed = two_bodies
    for name in ("low", "up"):
        for k in (0, 1):
            m = meshio.read(out / f"{name}_{k:04d}.vtu")
            np.testing.assert_array_equal(m.points, meshes[name].points)
        m = meshio.read(out / f"{name}_0001.vtu")
        _close(m.points + m.point_data["displacement"], deformed[name])
    assert np.abs(deformed["up"] - meshes["up"].points).max() > 4e-4


def test_two_body_results_make_the_caller_choose_the_body(two_bodies):
    out, meshes, deformed = two_bodies
    res = tetcontact.read_results(out)
    assert list(res.bodies) == ["low", "up"]
    assert all(b.kind == "deformable" for b in res.bodies.values())
    for what in (lambda: res.arrays(-1), lambda: res.mesh(0), lambda: res.files,
                 lambda: res.times, lambda: len(res)):
        with pytest.raises(InputError, match=r"2 deformable bodies \(low and up\): choose "
                                             r"one, e\.g\. res\.body\('low'\)"):
            what()
    with pytest.raises(InputError, match="no rigid body; its bodies are low, up"):
        res.target()
    with pytest.raises(InputError, match=r"no body 'ball' in this run; its bodies are low, up"):
        res.body("ball")
    up = res.body("up")
    np.testing.assert_array_equal(up.times, [0.0, 1.0])
    a = up.arrays(-1)
    assert a["contact_pressure"].max() > 0  # the slave (finer mesh) carries the pressure
    _close(a["deformed"], deformed["up"])
    assert np.isnan(res.body("low").arrays(-1)["gap"]).all()  # the master: no gap


def test_mortar_snapshot_figures_are_drawn_deformed(two_bodies):
    """The figures are drawn from the VTUs: their points plus the displacement."""
    from tetcontact.stepping.mortar_figures import MortarFigures

    out, meshes, deformed = two_bodies
    figs = MortarFigures(meshes, "up", "low", ("low", "up"), None)
    seen = figs.read(out, 1)
    for name in ("low", "up"):
        _close(seen[name]["points"], deformed[name])


def test_read_snapshot_is_the_deformed_state(one_body):
    from tetcontact.stepping.snapshots import read_snapshot

    out, mesh, deformed = one_body
    _close(read_snapshot(out, 2, 2.0).points, deformed[2])


# --------------------------------------------------------------------------- history.csv


def _copy(out: Path, tmp_path: Path) -> Path:
    import shutil

    dst = tmp_path / "copy"
    shutil.copytree(out, dst, ignore=shutil.ignore_patterns(".state"))
    return dst


def test_history_that_is_not_utf8_is_one_line(one_body, tmp_path):
    out = _copy(one_body[0], tmp_path)
    (out / "history.csv").write_bytes((out / "history.csv").read_bytes() + b"\xff\xfe1,2\n")
    with pytest.raises(InputError, match=r"history.csv is not UTF-8 text .*history.csv\)$"):
        tetcontact.read_results(out)


def test_missing_history_is_an_error_saying_what_the_summary_says(one_body, tmp_path):
    out = _copy(one_body[0], tmp_path)
    (out / "history.csv").unlink()
    done = json.loads((out / "summary.json").read_text())["steps_completed"]
    assert done == 2
    with pytest.raises(InputError, match=r"history.csv is missing: every run writes it; "
                                         r"summary.json says 2 steps completed \("):
        tetcontact.read_results(out)


@pytest.mark.parametrize("pairs, frictional", [
    (("low-up",), ("low-up",)),
    (("plate-low", "low-up", "up-punch"), ("low-up",)),
    (("plate-low", "low-up"), ("plate-low", "low-up")),
])
def test_read_results_reads_the_frictional_pairs_columns(two_bodies, tmp_path, pairs,
                                                          frictional):
    """A mortar run with friction writes each frictional pair's stick/slip and force
    columns after every pair's own (stepping.mortar_problem.history_header): the reader
    takes the header the writer writes."""
    from tetcontact.stepping.mortar_problem import history_header

    out = _copy(two_bodies[0], tmp_path)
    header = history_header(pairs, frictional)
    row = ["1", "1.0", *(["0.5"] * (len(header) - 2))]
    (out / "history.csv").write_text(",".join(header) + "\n" + ",".join(row) + "\n")
    res = tetcontact.read_results(out)
    assert res.history.dtype.names == header
    assert tetcontact.io.read_results.pairs_of(res.history) == pairs
    assert res.history[f"{frictional[-1]}_tangential_force"][0] == 0.5


_RIGID = tuple(f"mould_{c}" for c in ("ux", "uy", "uz", "rx", "ry", "rz", "fx", "fy", "fz",
                                       "mx", "my", "mz"))


@pytest.mark.parametrize("header, pairs", [
    # a [[bodies]] node-to-surface run: the pair's columns, the run's, the rigid body's
    ((*target_pair_header("part-mould"), *_RIGID), ("part-mould",)),
    # ... with the heat columns of a thermal run (frictional)
    ((*target_pair_header("mould-part"), *_RIGID, "mould-part_heat_flow",
      "mould-part_frictional_heat"), ("mould-part",)),
    # such a run written before its columns were the pair's
    ((*HISTORY_HEADER, *_RIGID), ()),
    # the [source]/[target] form
    (HISTORY_HEADER, ()),
])
def test_read_results_reads_the_node_to_surface_headers(one_body, tmp_path, header, pairs):
    out = _copy(one_body[0], tmp_path)
    row = ["1", "1.0", "3", *(["0.5"] * (len(header) - 3))]
    (out / "history.csv").write_text(",".join(header) + "\n" + ",".join(row) + "\n")
    res = tetcontact.read_results(out)
    assert res.history.dtype.names == header
    assert res.pairs == pairs
    nodes = f"{pairs[0]}_contact_nodes" if pairs else "contact_nodes"
    assert res.history[nodes].dtype == np.int64 and res.history[nodes][0] == 3


def test_read_results_refuses_a_pair_header_of_two_names(one_body, tmp_path):
    out = _copy(one_body[0], tmp_path)
    header = list(target_pair_header("part-mould"))
    header[5] = "mould-part_force_z"  # one column of another pair
    (out / "history.csv").write_text(",".join(header) + "\n")
    with pytest.raises(InputError, match="history.csv does not have the header"):
        tetcontact.read_results(out)


def test_read_results_refuses_friction_columns_of_no_pair(two_bodies, tmp_path):
    from tetcontact.stepping.mortar_problem import history_header

    out = _copy(two_bodies[0], tmp_path)
    header = list(history_header(("low-up",), ("low-up",)))
    header[10] = "other_slip_nodes"
    (out / "history.csv").write_text(",".join(header) + "\n")
    with pytest.raises(InputError, match="history.csv does not have the header"):
        tetcontact.read_results(out)


def test_results_of_several_bodies_name_them_in_one_list(tmp_path):
    """A stack: three deformable bodies and two rigid ones; the calls that need one body
    name the candidates as a list ("a, b and c") and say how to choose."""
    def body(name, kind):
        return tetcontact.io.read_results.BodyResults(
            name, kind, np.zeros(1), (tmp_path / f"{name}.vtu",))

    bodies = {n: body(n, k) for n, k in [("low", "deformable"), ("mid", "deformable"),
                                         ("top", "deformable"), ("plate", "rigid"),
                                         ("punch", "rigid")]}
    res = tetcontact.Results(out=tmp_path, history=np.zeros(0), target_file=None,
                             summary={}, bodies=bodies)
    with pytest.raises(InputError, match=r"3 deformable bodies \(low, mid and top\): "
                                         r"choose one, e.g. res.body\('low'\)"):
        res.arrays(-1)
    with pytest.raises(InputError, match=r"2 rigid bodies \(plate and punch\): choose one, "
                                         r"e.g. res.body\('plate'\).mesh\(0\)"):
        res.target()
