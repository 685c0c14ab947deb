"""Two deformable bodies through ``tetcontact run`` (``[[contact]]`` formulation "mortar"):
the outputs, equal and opposite forces from each body's own stiffness, resume bit for bit,
and the refusals of bad pairs (exit 2, one line)."""

from __future__ import annotations

import json
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pytest

from tetcontact.cli import main
from tetcontact.errors import InputError
from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.io.read_results import read_results
from tetcontact.materials.linear import LinearElastic
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import Interrupted, run_scenario

# two hemispheres, flat faces away from each other, 0.2 mm apart; "up" pressed down
# 0.5 mm per step
LOW = ('{ shape = "hemisphere", center = [0.0, 0.0, 0.0], radius = 0.02, '
       'axis = [0.0, 0.0, 1.0], size = 0.006 }')
UP = ('{ shape = "hemisphere", center = [0.0, 0.0, 0.0402], radius = 0.02, '
      'axis = [0.0, 0.0, -1.0], size = 0.005 }')
CASE = textwrap.dedent(f"""
    [run]
    dt = 1.0
    steps = 3
    snapshots = [2.0, 3.0]

    [[bodies]]
    name = "low"
    kind = "deformable"
    mesh = {LOW}
    material = {{ E = 1.0e7, nu = 0.3 }}

    [[bodies.boundary]]
    select = {{ group = "flat" }}
    velocity = {{ x = 0.0, y = 0.0, z = 0.0 }}

    [[bodies]]
    name = "up"
    kind = "deformable"
    mesh = {UP}
    material = {{ E = 2.0e7, nu = 0.45 }}

    [[bodies.boundary]]
    select = {{ group = "flat" }}
    velocity = {{ x = 0.0, y = 0.0, z = -5e-4 }}

    [[contact]]
    pair = ["low", "up"]
    formulation = "mortar"
""")
MATERIALS = {"low": LinearElastic(1.0e7, 0.3), "up": LinearElastic(2.0e7, 0.45)}
FLAT_Z = {"low": 0.0, "up": 0.0402}  # [m] the held / driven flat faces


def _write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _arrays(path: Path) -> dict[str, bytes]:
    m = meshio.read(path)
    out = {"points": m.points.tobytes(), "cells": m.cells[0].data.tobytes()}
    out.update({f"p.{k}": v.tobytes() for k, v in m.point_data.items()})
    out.update({f"c.{k}": v[0].tobytes() for k, v in m.cell_data.items()})
    return out


def _reaction(path: Path, body: str) -> np.ndarray:
    """The body's contact force from its own stiffness: sum over its non-driven nodes of
    K u, from the VTU's displacement (recomputed here, not the run's)."""
    m = meshio.read(path)
    u = np.asarray(m.point_data["displacement"], dtype=np.float64)
    x0 = np.asarray(m.points, dtype=np.float64)  # the VTU's points: reference
    cells = m.cells[0].data
    K = StiffnessAssembler(cells, len(x0)).assemble(x0, MATERIALS[body])
    r = (K @ u.ravel()).reshape(-1, 3)
    r[np.abs(x0[:, 2] - FLAT_Z[body]) < 1e-9] = 0.0
    return r.sum(axis=0)


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mortar_run")
    out = tmp / "full"
    assert main(["run", str(_write(tmp, CASE)), "-o", str(out), "--quiet"]) == 0
    return out


def test_two_body_run_outputs(full):
    summary = json.loads((full / "summary.json").read_text())
    c = summary["contact"]
    assert summary["status"] == "done" and summary["formulation"] == "mortar"
    assert c["slave_choice"].startswith("the finer mesh") and c["slave"] == "up"
    # the threads the kernels ran with, as in a one-body run's summary
    assert {"threads", "requested", "source", "counts"} <= set(summary["threads"])
    assert summary["threads"]["threads"] >= 1
    assert summary["relaxed_reprojections"] >= 0
    pair = c["pair"]
    assert pair == "low-up"  # as written in [[contact]].pair, whichever is the slave
    lines = (full / "history.csv").read_text().splitlines()
    assert lines[0] == (f"step,time,{pair}_contact_nodes,{pair}_force_x,{pair}_force_y,"
                        f"{pair}_force_z,{pair}_max_penetration,{pair}_contact_area,"
                        f"{pair}_tensile_ratio,residual_ratio,solve_seconds")
    rows = [[float(v) for v in line.split(",")] for line in lines[1:]]
    assert [r[0] for r in rows] == [1, 2, 3]
    assert rows[-1][2] > 0 and rows[-1][5] > 0  # contact; the slave (up) pushed up
    f_slave = np.array(rows[-1][3:6])
    assert np.array_equal(f_slave, summary["final_force"])
    # equal and opposite: the master's force from its own reactions
    for f_master in (np.array(summary["final_force_master"]),
                     _reaction(full / "low_0003.vtu", "low")):
        assert np.linalg.norm(f_slave + f_master) <= 1e-8 * np.linalg.norm(f_slave)
    # ... and the slave's own reactions give its contact force
    f_own = _reaction(full / "up_0003.vtu", "up")
    assert np.linalg.norm(f_own - f_slave) <= 1e-8 * np.linalg.norm(f_slave)
    sets = list(ET.parse(full / "results.pvd").getroot().iter("DataSet"))
    assert {(d.get("timestep"), d.get("name"), d.get("file")) for d in sets} == {
        (repr(float(k)), b, f"{b}_{k:04d}.vtu") for k in range(4) for b in ("low", "up")}
    m = meshio.read(full / "up_0003.vtu")
    p = m.point_data["contact_pressure"]
    assert set(m.point_data) >= {"displacement", "contact_force", "contact_pressure", "gap"}
    assert "von_mises" in m.cell_data and p.max() > 0 and np.all(p >= 0)
    assert np.isfinite(m.point_data["gap"]).sum() > 0
    assert (full / "figures" / "force.png").is_file()
    # the snapshot figures of both bodies, one colour range over the snapshots
    figs = summary["figures"]
    assert figs["force"] == "figures/force.png"
    assert figs["snapshots"] == {f"t00{k}": [f"figures/state_t00{k}.png",
                                             f"figures/section_t00{k}.png"] for k in (2, 3)}
    for files in figs["snapshots"].values():
        assert all((full / f).stat().st_size > 10_000 for f in files)
    assert figs["section"]["rule"] == "contact"
    # the plane contains the line of centres (z here): its normal is orthogonal to it
    assert abs(figs["section"]["normal"][2]) < 1e-12
    vm_top = max(np.percentile(meshio.read(full / f"{b}_{k:04d}.vtu").cell_data["von_mises"][0],
                               99.5) for b in ("low", "up") for k in (2, 3))
    assert figs["von_mises_range"] == [0.0, vm_top]
    assert figs["contact_pressure_range"][1] > 0
    res = read_results(full)
    assert np.array_equal(res.history[f"{pair}_force_z"], [r[5] for r in rows])
    assert res.history[f"{pair}_contact_nodes"].dtype == np.int64
    assert {k: [f.name for f in v.files] for k, v in res.bodies.items()} == {
        b: [f"{b}_{k:04d}.vtu" for k in range(4)] for b in ("low", "up")}
    assert res.target_file is None


def test_two_body_run_interrupted_then_resumed_bitwise(full, tmp_path, stop_before_step):

    case = _write(tmp_path, CASE)
    cut = tmp_path / "cut"
    restore = stop_before_step(3)
    with pytest.raises(Interrupted, match="after step 2"):
        run_scenario(load_scenario(case), cut, quiet=True)
    assert not (cut / "up_0003.vtu").exists()
    assert json.loads((cut / "summary.json").read_text())["status"] == "interrupted"
    restore()
    with pytest.raises(InputError, match="changed since the run"):
        run_scenario(load_scenario(_write(tmp_path, CASE.replace("steps = 3", "steps = 4"),
                                                 "more.toml")),
                     cut, quiet=True, resume=True)
    run_scenario(load_scenario(case), cut, quiet=True, resume=True)

    def history(out):
        return [line.split(",")[:-1] for line in (out / "history.csv").read_text().splitlines()]

    assert history(cut) == history(full)
    for k in range(4):
        for b in ("low", "up"):
            assert _arrays(cut / f"{b}_{k:04d}.vtu") == _arrays(full / f"{b}_{k:04d}.vtu")
    assert (cut / "results.pvd").read_bytes() == (full / "results.pvd").read_bytes()
    assert json.loads((cut / "summary.json").read_text())["resumed_from_step"] == 2


RIGID = CASE.replace('kind = "deformable"\nmesh = { shape = "hemisphere", center = [0.0, 0.0, '
                     '0.0]', 'kind = "rigid"\nmesh = { shape = "hemisphere", center = [0.0, '
                     '0.0, 0.0]').replace(
    'material = { E = 1.0e7, nu = 0.3 }\n\n[[bodies.boundary]]\nselect = { group = "flat" }\n'
    'velocity = { x = 0.0, y = 0.0, z = 0.0 }\n', "")


@pytest.mark.parametrize(("text", "key", "words"), [
    (CASE.replace('pair = ["low", "up"]', 'pair = ["low", "top"]'), "contact[0].pair",
     "unknown body 'top'; the bodies are low, up"),
    (RIGID.replace('kind = "deformable"', 'kind = "rigid"').replace(
        'material = { E = 2.0e7, nu = 0.45 }\n\n[[bodies.boundary]]\nselect = { group = '
        '"flat" }\nvelocity = { x = 0.0, y = 0.0, z = -5e-4 }\n', ""), "contact[0].pair",
     "'low' and 'up' are both rigid"),
    (CASE + '\n[[contact]]\npair = ["up", "low"]\nformulation = "mortar"\n', "contact[1].pair",
     "the pair of 'up' and 'low' is given twice (contact[0] and contact[1])"),
    # a body in no contact pair is held by its boundary alone
    (CASE.replace("[[contact]]", '[[bodies]]\nname = "side"\nkind = "deformable"\nmesh = { '
                  'shape = "box", lower = [0.1, 0.1, 0.0], upper = [0.12, 0.12, 0.02], '
                  'size = 0.01 }\nmaterial = { E = 1.0e7, nu = 0.3 }\n\n[[bodies.boundary]]'
                  '\nselect = { group = "zmin" }\nvelocity = { z = 0.0 }\n\n[[contact]]'),
     "bodies[2].boundary", "body 'side' (in no contact pair)'s prescribed motion leaves a "
     "rigid-body motion free"),
    (CASE.replace('formulation = "mortar"', 'formulation = "frictionless"'), "bodies",
     "2 bodies (2 deformable and 0 rigid): the node-to-surface formulations"),
    (CASE.replace('formulation = "mortar"', 'formulation = "mortar"\nslave = "side"'),
     "contact[0].slave", "slave 'side' is not a body of the pair"),
    (RIGID.replace('formulation = "mortar"', 'formulation = "mortar"\nslave = "low"'),
     "contact[0].slave", "slave 'low' is rigid"),
    (CASE.replace('[run]\n', '[run]\nformulation = "mortar"\n'), "contact[0].formulation",
     "'formulation' is given in [run] and in [[contact]]"),
    (CASE.replace('snapshots = [2.0, 3.0]', 'snapshots = [1.5]'), "run.snapshots[0]",
     "not a step time"),
    (CASE.replace("center = [0.0, 0.0, 0.0402]", "center = [0.0, 0.0, 0.035]"), "",
     "interpenetrate at t = 0"),
])
def test_bad_pairs_are_refused_in_one_line_exit_2(tmp_path, capsys, text, key, words):
    out = tmp_path / "out"
    assert main(["run", str(_write(tmp_path, text)), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("tetcontact: error: ") and words in err, err
    if key:
        assert err.endswith(f"(case.toml, {key})"), err


def test_mortar_in_the_source_target_form_is_refused(tmp_path):
    text = textwrap.dedent("""
        [run]
        formulation = "mortar"
        dt = 1.0
        steps = 1

        [target]
        mesh = { shape = "box", lower = [-0.03, -0.03, -0.01], upper = [0.03, 0.03, 0], size = 1 }

        [source]
        material = { E = 1e7, nu = 0.3 }
        boundary = [{ select = { group = "flat" }, velocity = { z = -2e-4 } }]

        [source.mesh]
        shape = "hemisphere"
        center = [0.0, 0.0, 0.0202]
        radius = 0.02
        axis = [0.0, 0.0, -1.0]
        size = 0.01
    """)
    with pytest.raises(InputError, match=r"couples two bodies.*\(case.toml, run.formulation\)"):
        load_scenario(_write(tmp_path, text))


def test_rigid_master_runs(tmp_path, monkeypatch):
    """A deformable body against a fixed rigid one by mortar: the rigid body is NAME.vtu,
    the slave is the deformable body; the figures draw the rigid body grey (it has no
    stress), not at 0 MPa on the von Mises scale."""
    from matplotlib.figure import Figure

    drawn, savefig = [], Figure.savefig
    monkeypatch.setattr(Figure, "savefig",
                        lambda self, *a, **k: (drawn.append(self), savefig(self, *a, **k)))
    out = tmp_path / "out"
    text = RIGID.replace("steps = 3", "steps = 2").replace("[2.0, 3.0]", "[2.0]")
    run_scenario(load_scenario(_write(tmp_path, text)), out, quiet=True)
    titles = [ax.get_title() for f in drawn for ax in f.axes]
    assert "t = 2 s: scene, low grey" in titles
    (section,) = [f for f in drawn if any("section" in ax.get_title() for ax in f.axes)]
    cut = [c for c in section.axes[0].collections if c.get_array() is None]
    assert len(cut) == 1 and len(cut[0].get_paths()) > 0  # the rigid body's cut, grey
    summary = json.loads((out / "summary.json").read_text())
    assert summary["contact"]["slave"] == "up" and summary["contact"]["master"] == "low"
    assert summary["contact"]["slave_choice"].startswith("the deformable body")
    assert sorted(p.name for p in out.glob("*.vtu")) == [
        "low.vtu", "up_0000.vtu", "up_0001.vtu", "up_0002.vtu"]
    sets = list(ET.parse(out / "results.pvd").getroot().iter("DataSet"))
    assert {d.get("file") for d in sets if d.get("name") == "low"} == {"low.vtu"}
    assert summary["final_force"][2] > 0
    assert list(summary["figures"]["snapshots"]) == ["t002"]  # the rigid master drawn at rest
    assert (out / "figures" / "section_t002.png").is_file()


def test_failure_keeps_the_completed_steps_and_resumes(full, tmp_path, monkeypatch, capsys):
    """A RunFailure in step 3 (exit 3) keeps steps 1-2 as written; resume finishes the run
    as an uninterrupted one."""
    from tetcontact.errors import RunFailure
    from tetcontact.stepping.mortar import MortarStepper

    case = _write(tmp_path, CASE)
    out = tmp_path / "out"
    advance = MortarStepper.advance

    def fail_at_3(self):
        if self.step == 2:
            raise RunFailure("mortar active set did not converge at step 3 (a test)")
        return advance(self)

    monkeypatch.setattr(MortarStepper, "advance", fail_at_3)
    assert main(["run", str(case), "-o", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "steps 1 to 2 are kept" in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["steps_completed"] == 2
    assert len((out / "history.csv").read_text().splitlines()) == 3
    assert not (out / "up_0003.vtu").exists()
    monkeypatch.setattr(MortarStepper, "advance", advance)
    assert main(["run", str(case), "-o", str(out), "--quiet", "--resume"]) == 0
    assert [line.split(",")[:-1] for line in (out / "history.csv").read_text().splitlines()] \
        == [line.split(",")[:-1] for line in (full / "history.csv").read_text().splitlines()]
    assert _arrays(out / "low_0003.vtu") == _arrays(full / "low_0003.vtu")


def test_kill_9_keeps_the_completed_steps_and_resumes_bitwise(full, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    case = _write(tmp_path, CASE)
    out = tmp_path / "out"

    def start(*extra):
        return subprocess.Popen([sys.executable, "-m", "tetcontact.cli", "run", str(case),
                                 "-o", str(out), "--quiet", *extra], stderr=subprocess.PIPE,
                                text=True)

    proc = start()
    t0 = time.monotonic()
    while not (out / "history.csv").is_file() or \
            len((out / "history.csv").read_text().splitlines()) < 2:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() - t0 < 120, "run too slow"
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "running" and summary["last_good_step"] < 3
    p = start("--resume")
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert [line.split(",")[:-1] for line in (out / "history.csv").read_text().splitlines()] \
        == [line.split(",")[:-1] for line in (full / "history.csv").read_text().splitlines()]
    for k in range(4):
        for b in ("low", "up"):
            assert _arrays(out / f"{b}_{k:04d}.vtu") == _arrays(full / f"{b}_{k:04d}.vtu")
    assert (out / "results.pvd").read_bytes() == (full / "results.pvd").read_bytes()
