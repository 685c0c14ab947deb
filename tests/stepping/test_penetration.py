"""Runs that used to end `done` with the source inside the target, and the step-size rule.

Coarse two balls (R = 0.05 m, element size 0.02 m, superlu): a few steps take ~1 s.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from tetcontact.contact.detect import penetration_depth
from tetcontact.contact.target import RigidTarget
from tetcontact.errors import InputError, RunFailure
from tetcontact.fem.material import Material
from tetcontact.mesh.generate import generate_cached
from tetcontact.scenario import load_scenario
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import MAX_SUBSTEPS, SourceBody
from tetcontact.stepping.frictionless import FrictionlessStepper
from tetcontact.stepping.paper import PaperStepper
from tetcontact.stepping.run import run_scenario
from tetcontact.stepping.setup import Driven

CASE = """\
[run]
formulation = "{formulation}"
dt = 1.0
steps = {steps}
solver = "superlu"
max_contact_iterations = 20

[target]
mesh = {{ shape = "sphere", center = [0.0, 0.0, 0.0], radius = {tr}, size = {ts} }}

[source]
mesh = {{ shape = "sphere", center = [0.101, 0.0, 0.0], radius = 0.05, size = 0.02 }}
material = {{ E = 5.0e7, nu = 0.3 }}
element = "tet4"
{boundary}
"""

FAR_HALF = 'halfspace = { point = [0.101, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }'
NEAR_HALF = 'halfspace = { point = [0.101, 0.0, 0.0], normal = [-1.0, 0.0, 0.0] }'


def _scenario(tmp_path: Path, boundary: str, steps: int = 3, formulation: str = "paper",
              target_radius: float = 0.05, target_size: float = 0.02) -> Path:
    p = tmp_path / "case.toml"
    p.write_text(CASE.format(boundary=boundary, steps=steps, formulation=formulation,
                             tr=target_radius, ts=target_size))
    return p


def _history(out: Path) -> list[dict[str, float]]:
    with open(out / "history.csv") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def test_partly_driven_collision_nodes_end_on_the_target(tmp_path):
    # the half facing the target has u_y = u_z = 0 (x free); the far half is driven in x
    boundary = f"""
[[source.boundary]]
select = {{ surface = true, {FAR_HALF} }}
velocity = {{ x = -0.004, y = 0.0, z = 0.0 }}

[[source.boundary]]
select = {{ surface = true, {NEAR_HALF} }}
velocity = {{ y = 0.0, z = 0.0 }}
"""
    scen = _scenario(tmp_path, boundary)
    out = tmp_path / "out"
    outcome = run_scenario(load_scenario(scen), out, quiet=True)
    rows = _history(out)
    assert outcome.status == "done" and rows[-1]["contact_nodes"] >= 3
    tol = 1e-6 * 0.02
    assert max(r["max_penetration"] for r in rows) <= tol
    # independent check on the written result: no source surface node inside the target
    import meshio

    sc = load_scenario(scen)
    from tetcontact.stepping.setup import build_mesh

    target = RigidTarget(build_mesh(sc.target.mesh, 1, "target.mesh", "case.toml"))
    src = SourceBody(build_mesh(sc.source.mesh, 1, "source.mesh", "case.toml"))
    m = meshio.read(out / "source_0003.vtu")
    x = m.points + m.point_data["displacement"]  # the points are the reference
    assert penetration_depth(target, x[src.surface_nodes]).max() <= tol


def test_frictionless_partly_driven_nodes_inside_the_target_stop_the_run(tmp_path):
    # the near half has u_y = u_z = 0 (x free): frictionless cannot constrain their normal
    # (they are not candidates), so they went inside with 0 N and status done
    boundary = f"""
[[source.boundary]]
select = {{ surface = true, {FAR_HALF} }}
velocity = {{ x = -0.004, y = 0.0, z = 0.0 }}

[[source.boundary]]
select = {{ surface = true, {NEAR_HALF} }}
velocity = {{ y = 0.0, z = 0.0 }}
"""
    scen = _scenario(tmp_path, boundary, formulation="frictionless")
    out = tmp_path / "out"
    with pytest.raises(RunFailure) as exc:
        run_scenario(load_scenario(scen), out, quiet=True)
    msg = str(exc.value)
    assert "prescribed and free velocity components" in msg and "inside the target" in msg
    assert "formulation 'paper'" in msg and "\n" not in msg
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_fully_driven_nodes_inside_the_target_are_warned_and_summarised(tmp_path, capsys,
                                                                        formulation):
    # every surface node driven: none is a contact candidate, the source goes in
    boundary = """
[[source.boundary]]
select = { surface = true }
velocity = { x = -0.002, y = 0.0, z = 0.0 }
"""
    scen = _scenario(tmp_path, boundary, steps=3, formulation=formulation)
    out = tmp_path / "out"
    run_scenario(load_scenario(scen), out, quiet=True)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "warning" in ln]
    assert len(lines) == 1, err  # once, at the first step with driven nodes inside
    assert lines[0].startswith("tetcontact: warning: step 2: ")  # coarse facets: 1.6 mm gap
    assert "inside the target" in lines[0] and "driven_penetration" in lines[0]
    summary = json.loads((out / "summary.json").read_text())
    dp = summary["driven_penetration"]
    assert dp["step"] == 3 and dp["nodes"] > 0
    rows = _history(out)
    assert dp["max_depth"] == pytest.approx(rows[-1]["max_penetration"], rel=1e-12)
    assert dp["max_depth"] > 3e-3  # 6 mm of motion against a 1 mm gap
    assert summary["status"] == "done"  # the prescribed motion is the user's to give


def test_no_driven_penetration_key_is_null(tmp_path):
    boundary = f"""
[[source.boundary]]
select = {{ surface = true, {FAR_HALF} }}
velocity = {{ x = -0.002, y = 0.0, z = 0.0 }}
"""
    out = tmp_path / "out"
    run_scenario(load_scenario(_scenario(tmp_path, boundary, steps=2)), out, quiet=True)
    assert json.loads((out / "summary.json").read_text())["driven_penetration"] is None


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_target_inside_the_source_at_t0_is_refused(tmp_path, formulation):
    # a small target ball entirely inside the source ball: no source node is inside it
    boundary = f"""
[[source.boundary]]
select = {{ surface = true, {FAR_HALF} }}
velocity = {{ x = -0.002, y = 0.0, z = 0.0 }}
"""
    text = _scenario(tmp_path, boundary, formulation=formulation, target_radius=0.01,
                     target_size=0.005).read_text()
    scen = tmp_path / "inside.toml"
    scen.write_text(text.replace("center = [0.0, 0.0, 0.0]", "center = [0.1, 0.0, 0.0]"))
    with pytest.raises(InputError) as exc:
        run_scenario(load_scenario(scen), tmp_path / "out", quiet=True)
    msg = str(exc.value)
    assert "interpenetrate at t = 0" in msg and "target node" in msg
    assert "inside the source" in msg and msg.endswith("(inside.toml, target.mesh)")
    assert "\n" not in msg


def _slab_msh(path: Path, z0: float, z1: float, half: float) -> None:
    """A plate of six tets (nodes at its eight corners only), ``|x|, |y| <= half``."""
    import meshio

    pts = np.array([[x, y, z] for z in (z0, z1) for y in (-half, half) for x in (-half, half)])
    kuhn = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7],
                     [0, 4, 6, 7]])
    meshio.write(path, meshio.Mesh(pts, [("tetra", kuhn)]), file_format="gmsh22",
                 binary=False)


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_thin_target_cutting_the_source_at_t0_is_refused(tmp_path, formulation):
    # a thin plate through the middle of the source ball, its nodes all far outside the
    # ball and no source node inside the plate: the bodies cross between their nodes
    _slab_msh(tmp_path / "slab.msh", -0.0011, -0.00105, 0.3)
    text = _scenario(tmp_path, f"""
[[source.boundary]]
select = {{ surface = true, {FAR_HALF} }}
velocity = {{ x = -0.002, y = 0.0, z = 0.0 }}
""", formulation=formulation).read_text()
    old = 'mesh = { shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.02 }'
    assert old in text
    text = text.replace(old, 'mesh = { file = "slab.msh", translate = [0.101, 0.0, 0.0] }')
    scen = tmp_path / "slab.toml"
    scen.write_text(text)
    with pytest.raises(InputError) as exc:
        run_scenario(load_scenario(scen), tmp_path / "out", quiet=True)
    msg = str(exc.value)
    # an edge, not a node: no node of either body is inside the other (the node checks
    # pass), yet the plate cuts the ball
    assert "interpenetrate at t = 0" in msg and "surface edge" in msg, msg
    assert "passes through" in msg and "\n" not in msg
    assert msg.endswith("(slab.toml, source.mesh)") or msg.endswith("(slab.toml, target.mesh)")


# ---------------------------------------------------------------- the step-size rule


def _balls(size: float = 0.02):
    target = RigidTarget(generate_cached("sphere", center=(0.0, 0.0, 0.0), radius=0.05,
                                         size=size))
    src = SourceBody(generate_cached("sphere", center=(0.101, 0.0, 0.0), radius=0.05,
                                     size=0.02))
    far = src.surface_nodes[src.mesh.points[src.surface_nodes, 0] >= 0.101]
    return target, src, far


def _driven(nodes: np.ndarray, v: dict[int, float]) -> Driven:
    dofs = np.concatenate([3 * nodes + c for c in v])
    vel = np.concatenate([np.full(nodes.size, s) for s in v.values()])
    o = np.argsort(dofs)
    return Driven(dofs=dofs[o], velocity=vel[o])


def test_step_size_rule_counts_the_length_of_diagonal_motion():
    # v = (-1, -1, 0) s on the far half, no common translation given (the trial is a solve);
    # the largest component moves 0.8 layer thicknesses, the vector 1.13
    target, src, far = _balls()
    layer = target.layer_thickness
    s = 0.8 * layer
    st = PaperStepper(StepperContext.rigid_pair(src, Material(5e7, 0.3), target,
                                                _driven(far, {0: -s, 1: -s, 2: 0.0}), 1.0,
                                                solver="superlu"))
    res = st.advance()
    assert res.substeps == 2
    assert res.max_penetration <= st.pen_tol


def test_moving_away_needs_no_substeps():
    # 50 layer thicknesses in one step, away from the target: nothing to split
    target, src, far = _balls()
    v = 50.0 * target.layer_thickness
    for stepper in (
        PaperStepper(StepperContext.rigid_pair(src, Material(5e7, 0.3), target,
                                               _driven(far, {0: v, 1: 0.0, 2: 0.0}), 1.0,
                                               np.array([v, 0.0, 0.0]), solver="superlu")),
        FrictionlessStepper(StepperContext.rigid_pair(
            src, Material(5e7, 0.3), target, _driven(src.surface_nodes, {0: v, 1: 0.0, 2: 0.0}),
            1.0, solver="superlu")),
    ):
        res = stepper.advance()
        assert res.substeps == 1 and res.contact_nodes == 0


@pytest.mark.parametrize("dt", [1e6, 1e9])
@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_a_step_needing_too_many_substeps_is_refused(dt, formulation):
    target, src, far = _balls()
    v = {0: -1e-3, 1: 0.0, 2: 0.0}
    if formulation == "paper":
        st = PaperStepper(StepperContext.rigid_pair(src, Material(5e7, 0.3), target,
                                                    _driven(far, v), dt,
                                                    np.array([-1e-3, 0.0, 0.0]), solver="superlu"))
    else:
        st = FrictionlessStepper(StepperContext.rigid_pair(src, Material(5e7, 0.3), target,
                                                           _driven(far, v),
                                                           dt, solver="superlu"))
    with pytest.raises(RunFailure) as exc:
        st.advance()
    msg = str(exc.value)
    assert "step 1 would need" in msg and f"at most {MAX_SUBSTEPS}" in msg
    assert "run.dt" in msg
    assert st.step == 0  # refused before any work


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_huge_steps_moving_away(tmp_path, formulation):
    # dt = 1e5 s away from the target: one sub-step per step (5 300 before), done;
    boundary = f"""
[[source.boundary]]
select = {{ surface = true, {FAR_HALF} }}
velocity = {{ x = 0.001, y = 0.0, z = 0.0 }}
"""
    text = _scenario(tmp_path, boundary, formulation=formulation, steps=2).read_text()
    scen = tmp_path / "away.toml"
    scen.write_text(text.replace("dt = 1.0", "dt = 1e5"))
    outcome = run_scenario(load_scenario(scen), tmp_path / "a", quiet=True)
    assert outcome.status == "done" and outcome.summary["substeps"] == 2
    assert outcome.summary["final_force"] == [0.0, 0.0, 0.0]
    # dt = 1e300 s: refused before the first step by the motion bounds (|v| dt steps
    # within 1e6 source sizes), naming the velocity key
    scen.write_text(text.replace("dt = 1.0", "dt = 1e300"))
    with pytest.raises(InputError) as exc:
        run_scenario(load_scenario(scen), tmp_path / "b", quiet=True)
    assert "source.boundary[0].velocity.x" in str(exc.value)


def test_partly_driven_node_that_cannot_leave_the_target_stops_the_run(tmp_path):
    # the half facing a box target is driven in x (towards it), y and z free: the box
    # face's normal is x, so the free components cannot move a node out
    boundary = f"""
[[source.boundary]]
select = {{ surface = true, {FAR_HALF} }}
velocity = {{ x = -0.004, y = 0.0, z = 0.0 }}

[[source.boundary]]
select = {{ surface = true, {NEAR_HALF} }}
velocity = {{ x = -0.004 }}
"""
    scen = _scenario(tmp_path, boundary)
    text = scen.read_text().replace(
        'shape = "sphere", center = [0.0, 0.0, 0.0], radius = 0.05, size = 0.02',
        'shape = "box", lower = [-0.1, -0.1, -0.1], upper = [0.05, 0.1, 0.1], size = 0.03')
    scen.write_text(text)
    with pytest.raises(RunFailure) as exc:
        run_scenario(load_scenario(scen), tmp_path / "out", quiet=True)
    msg = str(exc.value)
    assert "its free components cannot move it out" in msg and "source node" in msg
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "failed"



def test_nodes_left_inside_are_told_apart_from_driven_ones():
    from types import SimpleNamespace

    from tetcontact.stepping.target_notes import left_inside

    tol = 1e-9
    step = SimpleNamespace  # the two StepResult fields the check reads
    assert left_inside(step(max_penetration=1e-5, driven_penetration=0.0), tol)
    # the deepest node is driven: reported as driven penetration instead
    assert not left_inside(step(max_penetration=1e-5, driven_penetration=1e-5), tol)
    assert not left_inside(step(max_penetration=1e-10, driven_penetration=0.0), tol)


def test_summary_max_penetration_is_the_deepest_step(tmp_path, capsys):
    boundary = f"""
[[source.boundary]]
select = {{ surface = true, {FAR_HALF} }}
velocity = {{ x = -0.004, y = 0.0, z = 0.0 }}
"""
    out = tmp_path / "out"
    run_scenario(load_scenario(_scenario(tmp_path, boundary, steps=2)), out, quiet=True)
    summary = json.loads((out / "summary.json").read_text())
    rows = _history(out)
    assert rows[-1]["contact_nodes"] > 0
    assert summary["max_penetration"] == max(r["max_penetration"] for r in rows) < 1e-8
    assert not [w for w in summary["warnings"] if "single pass" in w]
    # the one warning is the small-strain one (5 % reached at step 1, issue 13)
    err = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert all("small-strain linear elasticity" in ln for ln in err), err


@pytest.mark.parametrize("formulation", ["paper", "frictionless"])
def test_coincident_bodies_at_t0_are_refused(tmp_path, formulation):
    # the source is the target's box again: every node and edge of each lies on the
    # other's surface, so neither the node nor the edge check saw it (done, -228 N)
    box = 'mesh = { shape = "box", lower = [0.0, 0.0, 0.0], upper = [0.04, 0.04, 0.01], '
    scen = tmp_path / "same.toml"
    scen.write_text(f"""
[run]
formulation = "{formulation}"
dt = 1.0
steps = 2
solver = "superlu"

[target]
{box}size = 0.005 }}

[source]
{box}size = 0.004 }}
material = {{ E = 1.0e6, nu = 0.3 }}

[[source.boundary]]
select = {{ surface = true, halfspace = {{ point = [0.0, 0.0, 0.008], normal = [0, 0, 1] }} }}
velocity = {{ x = 0.0, y = 0.0, z = 0.0005 }}
""")
    with pytest.raises(InputError) as exc:
        run_scenario(load_scenario(scen), tmp_path / "out", quiet=True)
    msg = str(exc.value)
    assert "interpenetrate at t = 0" in msg and "the centroid of" in msg, msg
    assert "\n" not in msg and msg.endswith("(same.toml, source.mesh)")
