"""Any number of bodies and contact pairs in one mortar system: the stack against the
springs in series, collisions of two pairs' eliminated DOFs (exit 3), every pair's
history columns, resume of several pairs, examples/stack.toml and the refusals."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from tetcontact.cli import main
from tetcontact.errors import RunFailure
from tetcontact.io.read_results import read_results
from tetcontact.materials.linear import LinearElastic
from tetcontact.mesh.structured import box_tets
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import DEFORMABLE, RIGID, Body, ContactPair, Problem, RigidMotion
from tetcontact.scenario import load_scenario
from tetcontact.stepping.mortar import MortarStepper
from tetcontact.stepping.run import run_scenario
from tetcontact.validation.mortar import block_mesh, holding, mortar_stack, stacked_blocks

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "stack.toml"


def test_stack_pair_forces_are_equal_and_the_springs_in_series():
    """A held rigid plate, two blocks (E 1e7 / 3e7 Pa, nu 0.3 / 0.4, 4 and 3 jittered
    cubes a side) and a punch moving 1 mm per step: the three pairs carry one force (to
    1e-8) equal to d / (H1/(E1 A) + H2/(E2 A)) to 1e-6 over three steps; at step 1 (the
    integrals at the reference positions) to round-off."""
    s = mortar_stack(steps=3)
    assert s.spread <= 1e-8, s.forces
    assert s.error <= 1e-6, (s.forces, s.closed_form)
    assert abs(s.forces[0, 0] / s.closed_form[0] - 1.0) <= 1e-10
    assert all(n > 0 for n in s.contact_nodes)


def test_the_stack_deviation_is_the_blocks_different_lateral_expansion():
    """With nu / E equal in both blocks (their rims expand alike) the same stack meets the
    closed form to round-off at every step: the 1e-7 above is the footprint the small-
    strain closed form leaves out, not the coupling of the pairs."""
    s = mortar_stack(steps=3, nu=(0.1, 0.3))
    assert s.error <= 1e-10 and s.spread <= 1e-10


def _block_between_two_punches(v: float = 1e-3) -> Problem:
    """A block held at its bottom and two rigid punches on the same place above it."""
    low = block_mesh(2, (0, 0, 0), (1, 1, 1.0), 1, 1)
    punch = TetMesh(*box_tets(2, (-0.25, -0.25, 1.0), (1.25, 1.25, 1.5)))
    bodies = [Body("low", DEFORMABLE, low, low.element, LinearElastic(1e7, 0.3),
                   holding(low, 0.0, 0.0, 0.0))]
    bodies += [Body(n, RIGID, punch, punch.element,
                    motion=RigidMotion.translating((0.0, 0.0, -v)))
               for n in ("a", "b")]
    return Problem.from_bodies(bodies, [ContactPair("low", n, "mortar") for n in "ab"])


def test_a_node_active_as_slave_in_two_pairs_stops_with_a_run_failure():
    prob = _block_between_two_punches()
    st = MortarStepper(prob, None, None, 1.0, "superlu", pairs=[("low", "a"), ("low", "b")])
    with pytest.raises(RunFailure, match=r"step 1: node \d+ of body 'low' is active as a "
                                         "slave node in two contact pairs"):
        st.advance()


def test_a_master_node_that_is_an_active_slave_node_of_another_pair_stops():
    """The same interface given twice, each body the slave of one: a constraint row holds
    another pair's eliminated DOF."""
    prob, _ = stacked_blocks(2, 2)
    st = MortarStepper(prob, None, None, 1.0, "superlu", pairs=[("up", "low"), ("low", "up")])
    with pytest.raises(RunFailure, match="a constraint row holds another eliminated DOF"):
        st.advance()


def test_state_of_several_pairs_round_trips_bitwise():
    def stepper():
        from tetcontact.validation import mortar as vm

        low = vm.block_mesh(3, (0, 0, 0), (1, 1, 0.8), 1, 1)
        up = vm.block_mesh(2, (0, 0, 0.8), (1, 1, 1.4), 1, 2)
        plate = TetMesh(*box_tets(2, (-0.25, -0.25, -0.5), (1.25, 1.25, 0.0)))
        bodies = [Body("plate", RIGID, plate, plate.element),
                  Body("low", DEFORMABLE, low, low.element, LinearElastic(1e7, 0.3),
                       vm.rollers(low, 0.0, 0.8)),
                  Body("up", DEFORMABLE, up, up.element, LinearElastic(2e7, 0.3),
                       vm.holding(up, 1.4, -1e-3, 1.4))]
        pairs = [("low", "plate"), ("low", "up")]
        prob = Problem.from_bodies(bodies, [ContactPair(a, b, "mortar") for a, b in pairs])
        return MortarStepper(prob, None, None, 1.0, "superlu", pairs=pairs)

    a = stepper()
    a.advance()
    saved = a.state()
    r2 = a.advance()
    b = stepper()
    b.load_state(saved)
    q2 = b.advance()
    assert np.array_equal(a.u, b.u)
    for p, q in zip(a.pairs, b.pairs, strict=True):
        assert np.array_equal(p.active, q.active) and np.array_equal(p.lam, q.lam)
    assert [p.force.tolist() for p in r2.pairs] == [p.force.tolist() for p in q2.pairs]
    assert all(p.contact_nodes > 0 for p in r2.pairs)


def _coarse_example(tmp_path: Path, steps: int = 2) -> Path:
    text = EXAMPLE.read_text()
    for fine, coarse in (("0.001 }", "0.003 }"), ("0.0008 }", "0.0025 }"),
                         ("0.0012 }", "0.0035 }")):
        assert text.count(f"size = {fine}") == 1
        text = text.replace(f"size = {fine}", f"size = {coarse}")
    text = text.replace("steps = 5", f"steps = {steps}").replace("snapshots = [5.0]",
                                                                 f"snapshots = [{steps}.0]")
    p = tmp_path / "stack.toml"
    p.write_text(text)
    return p


def test_example_stack_runs_with_every_pairs_columns(tmp_path):
    """examples/stack.toml at a coarse size: four pairs, their columns in [[contact]]
    order, one force through the stack (to 1e-8) equal to the springs in series (1e-6)."""
    sc = load_scenario(_coarse_example(tmp_path))
    assert [c.formulation for c in sc.contacts] == ["mortar"] * 4
    out = tmp_path / "out"
    run_scenario(sc, out, quiet=True)
    res = read_results(out)
    pairs = ("plate-low", "low-mid", "mid-top", "top-punch")
    assert res.pairs == pairs
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "done" and [p["pair"] for p in s["pairs"]] == list(pairs)
    slaves = [p["slave"] for p in s["pairs"]]
    assert slaves[0] == "low" and slaves[3] == "top"
    # the z force on each pair's slave, compression positive: the lower body of a pair
    # pushes up, the upper one down
    h = res.history
    F = np.array([h[f"{p}_force_z"] * (1.0 if s_ == p.split("-")[1] else -1.0)
                  for p, s_ in zip(pairs, slaves, strict=True)])
    assert np.all(F > 0)
    assert np.abs(F - F[0]).max() <= 1e-8 * np.abs(F).max()
    bodies = {b.name: b.solid for b in sc.bodies if b.solid is not None}
    heights = {"low": 0.006, "mid": 0.005, "top": 0.004}
    compliance = sum(heights[n] / (bodies[n].E * 1e-4) for n in heights)
    d = 2.0e-6 * h["time"]
    assert np.abs(F / (d / compliance) - 1.0).max() <= 1e-6
    assert all(h[f"{p}_contact_nodes"].min() > 0 for p in pairs)
    assert s["certificate"]["residual"]["worst"] <= 1e-10
    assert (out / "figures" / "force.png").is_file()
    assert sorted(p.name for p in out.glob("*.vtu")) == sorted(
        [f"{n}_{k:04d}.vtu" for n in (*heights, "punch") for k in range(3)] + ["plate.vtu"])
    # the contact force on a block in two pairs: its two pairs' forces, balanced
    for name in heights:
        f = res.body(name).arrays(-1)["contact_force"].sum(axis=0)
        assert abs(f[2]) <= 1e-8 * F[0, -1]


@pytest.mark.parametrize(("edit", "key", "words"), [
    (lambda t: t + '\n[[contact]]\npair = ["mid", "mid"]\n', "contact[4].pair",
     "a body cannot be in contact with itself ('mid')"),
    (lambda t: t + '\n[[contact]]\npair = ["plate", "punch"]\n', "contact[4].pair",
     "'plate' and 'punch' are both rigid"),
    (lambda t: t.replace('pair = ["mid", "top"]', 'pair = ["mid", "top"]\nformulation = '
                         '"frictionless"'), "contact[2].formulation",
     "formulation 'frictionless' is node-to-surface and another pair is \"mortar\""),
    # what a rigid body may do is the formulation's registry line (mortar: no rotation)
    (lambda t: t.replace("z = -2.0e-6 } }", "z = -2.0e-6 }, angular_velocity = { z = 0.1 } }"),
     "bodies[4].motion.velocity", "under formulation 'mortar' a rigid body is held or "
     "translates (a velocity or a velocity table per component); a rotating or "
     "load-controlled one runs with formulation 'frictionless' or 'coulomb'"),
])
def test_bad_pairs_of_a_stack_are_one_line_exit_2(tmp_path, capsys, edit, key, words):
    p = tmp_path / "case.toml"
    p.write_text(edit(EXAMPLE.read_text()))
    assert main(["run", str(p), "-o", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and words in err and err.endswith(f"(case.toml, {key})"), err
    assert re.match(r"tetcontact: error: ", err)


def test_a_body_in_no_pair_runs_when_its_boundary_holds_it(tmp_path):
    """A fourth block beside the stack, held at its bottom, in no contact pair: accepted
    (the per-body rigid-motion check passes), written, and it does not move."""
    p = _coarse_example(tmp_path, steps=1)
    extra = ('\n[[bodies]]\nname = "aside"\nkind = "deformable"\nmesh = { shape = "box", '
             'lower = [0.03, 0.0, 0.0], upper = [0.035, 0.005, 0.005], size = 0.005 }\n'
             'material = { E = 1.0e7, nu = 0.3 }\n\n[[bodies.boundary]]\n'
             'select = { group = "zmin" }\nvelocity = { x = 0.0, y = 0.0, z = 0.0 }\n')
    text = p.read_text()
    p.write_text(text.replace("\n[[contact]]", extra + "\n[[contact]]", 1))
    out = tmp_path / "out"
    run_scenario(load_scenario(p), out, quiet=True)
    res = read_results(out)
    assert res.pairs == ("plate-low", "low-mid", "mid-top", "top-punch")
    assert np.abs(res.body("aside").arrays(-1)["displacement"]).max() == 0.0
    assert res.history["plate-low_contact_nodes"][-1] > 0
