"""What a mortar run writes of its bodies (stepping/mortar_problem.py): a rigid body at a
constant velocity as a VTU series with its displacement v t, listed in results.pvd and
drawn at its placement; a frictional pair's slave's friction fields (the node-to-surface
run's names and units)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import meshio
import numpy as np
import pytest

from tetcontact.io.read_results import read_results
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.scenario import load_scenario
from tetcontact.stepping.mortar_figures import MortarFigures
from tetcontact.stepping.run import run_scenario
from tetcontact.stepping.tangential import BOUND_TOL

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
V_PUNCH = np.array([0.0, 0.0, -2.0e-6])  # examples/stack.toml's punch [m/s]


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Path:
    """examples/stack.toml, coarse, 2 steps (snapshot at 2 s): its output folder."""
    tmp = tmp_path_factory.mktemp("stack")
    text = (EXAMPLES / "stack.toml").read_text()
    for fine, coarse in (("0.001 }", "0.003 }"), ("0.0008 }", "0.0025 }"),
                         ("0.0012 }", "0.0035 }")):
        text = text.replace(f"size = {fine}", f"size = {coarse}")
    text = text.replace("steps = 5", "steps = 2").replace("snapshots = [5.0]",
                                                         "snapshots = [2.0]")
    assert "z = -2.0e-6" in text
    (tmp / "stack.toml").write_text(text)
    run_scenario(load_scenario(tmp / "stack.toml"), tmp / "out", quiet=True)
    return tmp / "out"


def test_the_moving_punch_is_written_per_step_with_displacement_v_t(stack):
    res = read_results(stack)
    punch = res.body("punch")
    assert punch.kind == "rigid" and len(punch) == 3
    assert [f.name for f in punch.files] == [f"punch_{k:04d}.vtu" for k in range(3)]
    assert np.array_equal(punch.times, [0.0, 1.0, 2.0])
    first = punch.arrays(0)["points"]
    for i, t in enumerate(punch.times):
        a = punch.arrays(i)
        assert np.array_equal(a["points"], first)  # the reference configuration
        # (X + v t) - X: round-off of the coordinates (~1e-2 m) only
        assert np.abs(a["displacement"] - t * V_PUNCH).max() <= 1e-16 * 64
    # the held plate stays one file, listed at every time
    plate = res.body("plate")
    assert plate.kind == "rigid" and [f.name for f in plate.files] == ["plate.vtu"]
    assert not list(stack.glob("plate_*.vtu"))


def test_results_pvd_lists_every_file_and_each_exists(stack):
    root = ET.parse(stack / "results.pvd").getroot()
    listed = [(float(d.get("timestep")), d.get("name"), d.get("file"))
              for d in root.iter("DataSet")]
    for t in (0.0, 1.0, 2.0):
        k = int(t)
        at = {n: f for tt, n, f in listed if tt == t}
        assert at == {"low": f"low_{k:04d}.vtu", "mid": f"mid_{k:04d}.vtu",
                      "top": f"top_{k:04d}.vtu", "punch": f"punch_{k:04d}.vtu",
                      "plate": "plate.vtu"}
    assert all((stack / f).is_file() for _, _, f in listed)
    on_disk = {p.name for p in stack.glob("*.vtu")}
    assert on_disk == {f for _, _, f in listed}


def test_the_snapshot_figures_draw_a_moving_master_at_its_placement(stack, monkeypatch):
    """The figures of the pair top-punch (the punch its rigid master) at t = 2 s: the
    punch's points are its reference points plus v t, as its VTU places it."""
    import tetcontact.io.figures as figures

    meshes = {}
    for name, f in (("top", "top_0000.vtu"), ("punch", "punch_0000.vtu")):
        m = meshio.read(stack / f)
        meshes[name] = TetMesh(np.asarray(m.points, float), np.asarray(m.cells[0].data))
    drawn = []
    monkeypatch.setattr(figures, "draw_snapshot_files",
                        lambda *args: drawn.append(args) or True)
    from tetcontact.io.results import source_vtu_name

    writer = SimpleNamespace(out=stack, figure_path=lambda n: stack / "figures" / n,
                             step_file=lambda body, step: source_vtu_name(step, body))
    MortarFigures(meshes, "top", "punch", ("top",), None, ("punch",)).draw(writer,
                                                                           {2: 2.0})
    (state_path, _, state_args, _, section_args, _), = drawn
    master = state_args[0]
    assert np.abs(master - (meshes["punch"].points + 2.0 * V_PUNCH)).max() <= 1e-16 * 64
    assert np.array_equal(section_args[3], master)
    assert not np.array_equal(master, meshes["punch"].points)


def test_frictional_mortar_slave_writes_the_friction_fields(tmp_path):
    """examples/two_blocks_friction.toml, 2 steps: the slave "up" has contact_traction,
    stick and slip; every contact node slips, and its tangential traction is mu times
    the contact pressure (within the bound tolerance BOUND_TOL of the largest pressure:
    the accepted solve's bound is the one of the iterate before)."""
    src = (EXAMPLES / "two_blocks_friction.toml").read_text()
    assert "steps = 4" in src and "friction = 0.3" in src
    p = tmp_path / "case.toml"
    p.write_text(src.replace("steps = 4", "steps = 2"))
    run_scenario(load_scenario(p), tmp_path / "out", quiet=True)
    res = read_results(tmp_path / "out")
    up, low = res.body("up"), res.body("low")
    assert "contact_traction" not in low.arrays(1)  # the master has none
    rest = up.arrays(0)
    assert not rest["contact_traction"].any() and not rest["stick"].any()
    for i in (1, 2):
        a = up.arrays(i)
        assert a["stick"].dtype == np.int8 and a["contact_traction"].shape == (len(a["points"]), 3)
        p_ = a["contact_pressure"]
        on = p_ > 0
        slip = on & (a["stick"] == 0)
        assert on.sum() > 10 and slip.sum() == on.sum()
        T = a["contact_traction"]
        assert not T[~on].any()
        # normal part = the pressure, tangential part at right angles to it
        t_mag = np.sqrt((T[on] ** 2).sum(axis=1) - p_[on] ** 2)
        assert np.abs(t_mag - 0.3 * p_[on]).max() <= 10 * BOUND_TOL * p_.max()
        # the accumulated slip [m]: positive where the node slips, at most the drive's
        # travel (2e-5 m/s along x), growing from step to step
        assert np.all(a["slip"][slip] > 0.0) and a["slip"].max() <= 2e-5 * i
        assert np.all(a["slip"] >= up.arrays(i - 1)["slip"])
        assert res.history["low-up_slip_nodes"][i - 1] == slip.sum()
