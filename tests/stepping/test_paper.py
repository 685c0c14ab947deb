"""The paper's scheme end to end: non-penetration, prescribed motion, single pass, sub-steps."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pytest
import scipy.sparse.linalg as spla

from tetcontact.contact.target import RigidTarget
from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.material import Material
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario
from tetcontact.stepping.setup import build_mesh

COARSE = textwrap.dedent("""
    [run]
    formulation = "paper"
    dt = 1.0
    steps = {steps}
    snapshots = [{snap}]
    max_contact_iterations = {mci}

    [target]
    mesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.012 }}

    [source]
    mesh = {{ shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, size = 0.013 }}
    material = {{ E = 5.0e7, nu = 0.45 }}
    element = "{element}"

    [[source.boundary]]
    select = {{ surface = true, halfspace = {{ point = [0.101, 0.0, 0.0], normal = [1, 0, 0] }} }}
    velocity = {{ x = {vx}, y = 0.0, z = 0.0 }}
""")


def _scenario(tmp_path: Path, name: str = "coarse", steps: int = 5, mci: int = 20,
              vx: float = -0.0015, dt: float = 1.0, element: str = "tet4", snap: str = "") -> Path:
    text = COARSE.format(steps=steps, mci=mci, vx=vx, element=element, snap=snap)
    text = text.replace("dt = 1.0", f"dt = {dt!r}")
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def _history(out: Path) -> list[dict[str, float]]:
    with open(out / "history.csv") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _brute_inside_distance(target: RigidTarget, x: np.ndarray) -> np.ndarray:
    """Distance [m] to the faceted target surface of points inside the target (0 outside),
    by brute force over all tets (barycentric) and all boundary triangles."""
    from tetcontact.contact.geometry import closest_point_on_triangles

    T = target.points[target.tets]  # (m, 4, 3)
    inside = np.zeros(len(x), dtype=bool)
    for i, p in enumerate(x):
        A = np.stack([T[:, 1] - T[:, 0], T[:, 2] - T[:, 0], T[:, 3] - T[:, 0]], axis=2)
        lam = np.linalg.solve(A, (p - T[:, 0])[:, :, None])[:, :, 0]
        bary = np.column_stack([1 - lam.sum(1), lam])
        inside[i] = np.any(bary.min(axis=1) >= -1e-12)
    tri = target.points[target.triangles]
    d = np.empty(len(x))
    for i, p in enumerate(x):
        P = np.broadcast_to(p, (len(tri), 3))
        _, d2 = closest_point_on_triangles(P, tri[:, 0], tri[:, 1], tri[:, 2])
        d[i] = np.sqrt(d2.min())
    return np.where(inside, d, 0.0)


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """A coarse two-balls run through the CLI, in a subprocess."""
    tmp = tmp_path_factory.mktemp("cli")
    scen = _scenario(tmp, steps=5, vx=-0.0025, snap="2.0, 5.0")
    out = tmp / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "tetcontact.cli", "run", str(scen), "-o", str(out), "--quiet"],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return scen, out


def test_cli_outputs_exist_and_read_back(cli_run):
    scen, out = cli_run
    rows = _history(out)
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4, 5]
    header = (out / "history.csv").read_text().splitlines()[0]
    assert header == ("step,time,contact_nodes,force_x,force_y,force_z,max_penetration,"
                      "contact_area,contact_penetration,tensile_ratio,cone_violation,"
                      "stick_slip,residual_ratio,solve_seconds")
    pvd = ET.parse(out / "results.pvd").getroot()
    entries = [(float(d.get("timestep")), d.get("file")) for d in pvd.iter("DataSet")
               if d.get("part") == "0"]
    targets = [(float(d.get("timestep")), d.get("file")) for d in pvd.iter("DataSet")
               if d.get("part") == "1"]
    assert targets == [(t, "target.vtu") for t, _ in entries]
    assert entries == [(float(k), f"source_{k:04d}.vtu") for k in range(6)]
    for _, name in entries:
        m = meshio.read(out / name)
        assert {"displacement", "contact", "contact_force"} <= set(m.point_data)
        assert "von_mises" in m.cell_data
    assert meshio.read(out / "target.vtu").points.shape[1] == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "done" and summary["steps_completed"] == 5
    for name in ("state_t002.png", "section_t002.png", "state_t005.png", "section_t005.png",
                 "force.png"):
        assert (out / "figures" / name).stat().st_size > 10_000


def _deformed(path) -> np.ndarray:
    """The deformed node positions of a result VTU [m] ``(n, 3)``: its points are the
    reference coordinates, its ``displacement`` moves them."""
    m = meshio.read(path)
    return m.points + m.point_data["displacement"]


def test_cli_run_no_penetration_and_contact_on_surface(cli_run):
    scen, out = cli_run
    sc = load_scenario(scen)
    target = RigidTarget(build_mesh(sc.target.mesh, 1, "target.mesh", scen.name))
    source_mesh = build_mesh(sc.source.mesh, 1, "source.mesh", scen.name)
    h = 0.012
    rows = _history(out)
    assert rows[-1]["contact_nodes"] > 5, "the coarse run must reach contact"
    surf = compute_boundary(source_mesh).nodes
    for k in range(1, 6):
        assert rows[k - 1]["max_penetration"] <= 1e-6 * h
        m = meshio.read(out / f"source_{k:04d}.vtu")
        x = m.points + m.point_data["displacement"]  # the points are the reference
        # brute force: no surface node is inside the target (beyond round-off)
        depth = _brute_inside_distance(target, x[surf])
        assert depth.max() <= 1e-6 * h
        # every collision node lies on the target surface
        c = np.flatnonzero(m.point_data["contact"] == 1)
        if c.size:
            tri = target.points[target.triangles]
            from tetcontact.contact.geometry import closest_point_on_triangles

            for p in x[c]:
                P = np.broadcast_to(p, (len(tri), 3))
                _, d2 = closest_point_on_triangles(P, tri[:, 0], tri[:, 1], tri[:, 2])
                assert np.sqrt(d2.min()) <= 1e-9


def test_cli_run_driven_nodes_move_exactly(cli_run):
    scen, out = cli_run
    sc = load_scenario(scen)
    source_mesh = build_mesh(sc.source.mesh, 1, "source.mesh", scen.name)
    surf = compute_boundary(source_mesh).nodes
    x0 = source_mesh.points
    driven = surf[x0[surf, 0] >= 0.101]
    for k in (1, 3, 5):
        u = meshio.read(out / f"source_{k:04d}.vtu").point_data["displacement"]
        np.testing.assert_allclose(u[driven], np.tile([k * -0.0025, 0.0, 0.0], (driven.size, 1)),
                                   rtol=0, atol=1e-15)


def _reference_single_pass(scen: Path, steps: int) -> tuple[np.ndarray, list[int]]:
    """The paper's six-step loop written out plainly (brute-force detection and projection,
    a direct solve), for comparison with the stepper at max_contact_iterations = 1."""
    from tetcontact.contact.geometry import closest_point_on_triangles

    sc = load_scenario(scen)
    target = RigidTarget(build_mesh(sc.target.mesh, 1, "target.mesh", scen.name))
    mesh = build_mesh(sc.source.mesh, 1, "source.mesh", scen.name)
    surf = compute_boundary(mesh).nodes
    x = mesh.points.copy()
    driven = surf[x[surf, 0] >= 0.101]
    v = np.array([sc.source.boundary[0].velocity[c] for c in range(3)])
    mat = Material(sc.source.E, sc.source.nu)
    asm = StiffnessAssembler(mesh.cells, mesh.n_points)
    T = target.points[target.tets]
    tri = target.points[target.triangles]
    counts = []
    for _ in range(steps):
        trial = x + sc.run.dt * v  # 1. translation
        coll = []
        for nd in np.setdiff1d(surf, driven):  # 2. detection (eq. 11 == barycentric >= 0)
            p = trial[nd]
            A = np.stack([T[:, 1] - T[:, 0], T[:, 2] - T[:, 0], T[:, 3] - T[:, 0]], axis=2)
            lam = np.linalg.solve(A, (p - T[:, 0])[:, :, None])[:, :, 0]
            if np.any(np.column_stack([1 - lam.sum(1), lam]).min(axis=1) >= -1e-9):
                coll.append(nd)
        counts.append(len(coll))
        fixed = {}
        for nd in driven:  # 3. boundary conditions
            for c in range(3):
                fixed[3 * nd + c] = sc.run.dt * v[c]
        for nd in coll:
            P = np.broadcast_to(trial[nd], (len(tri), 3))
            cp, d2 = closest_point_on_triangles(P, tri[:, 0], tri[:, 1], tri[:, 2])
            q = cp[np.argmin(d2)]
            for c in range(3):
                fixed[3 * nd + c] = q[c] - x[nd, c]
        K = asm.assemble(x, mat).tocsc()  # 4. solve
        dofs = np.array(sorted(fixed))
        vals = np.array([fixed[d] for d in dofs])
        free = np.setdiff1d(np.arange(K.shape[0]), dofs)
        du = np.zeros(K.shape[0])
        du[dofs] = vals
        du[free] = spla.spsolve(K[free][:, free], -K[free][:, dofs] @ vals)
        x = x + du.reshape(-1, 3)  # 5. update
    return x, counts


def test_single_pass_reproduces_the_paper_scheme(tmp_path):
    scen = _scenario(tmp_path, steps=3, mci=1, vx=-0.002)
    out = tmp_path / "out"
    run_scenario(load_scenario(scen), out, quiet=True)
    x_ref, counts = _reference_single_pass(scen, 3)
    rows = _history(out)
    assert [int(r["contact_nodes"]) for r in rows] == counts
    assert counts[-1] > 0
    x = _deformed(out / "source_0003.vtu")
    scale = np.abs(x_ref).max()
    assert np.abs(x - x_ref).max() <= 1e-8 * scale


def test_step_size_rule_splits_a_large_step(tmp_path):
    sc = load_scenario(_scenario(tmp_path, steps=1))
    layer = RigidTarget(build_mesh(sc.target.mesh, 1, "target.mesh", "x")).layer_thickness
    speed = 1.6 * layer  # one step moves 1.6 layer thicknesses: two sub-steps
    big = _scenario(tmp_path, name="big", steps=2, vx=-speed, dt=1.0)
    small = _scenario(tmp_path, name="small", steps=4, vx=-speed, dt=0.5)
    out_big, out_small = tmp_path / "big", tmp_path / "small"
    s_big = run_scenario(load_scenario(big), out_big, quiet=True).summary
    s_small = run_scenario(load_scenario(small), out_small, quiet=True).summary
    assert s_big["substeps"] == 4 and s_small["substeps"] == 4
    rows = _history(out_big)
    assert rows[-1]["contact_nodes"] > 0
    # two sub-steps of 0.5 s are the same computation as two steps of 0.5 s
    xb = _deformed(out_big / "source_0002.vtu")
    xs = _deformed(out_small / "source_0004.vtu")
    np.testing.assert_allclose(xb, xs, rtol=0, atol=1e-9 * np.abs(xs).max())


def test_tet10_source_runs_and_stays_outside(tmp_path):
    scen = _scenario(tmp_path, steps=3, element="tet10")
    out = tmp_path / "out"
    run_scenario(load_scenario(scen), out, quiet=True)
    rows = _history(out)
    assert rows[-1]["contact_nodes"] > 0
    assert max(r["max_penetration"] for r in rows) <= 1e-6 * 0.012
    m = meshio.read(out / "source_0003.vtu")
    assert "tetra10" in m.cells_dict
