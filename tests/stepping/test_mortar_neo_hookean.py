"""Neo-Hookean (finite-strain) bodies in dual mortar pairs (stepping/mortar_bodies.py):
the small-load limit against linear bodies, the finite-strain patch test, Newton's
quadratic convergence, cut-backs and their failure, the state round trip, the rigid
limit against the node-to-surface finite-strain formulation, a resumed run, the example."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import meshio
import numpy as np
import pytest
from mortar_cases import stacked_blocks, through_npz
from scipy.optimize import brentq

from tetcontact.errors import InputError, RunFailure
from tetcontact.io.read_results import read_results
from tetcontact.materials.neo_hookean import NeoHookean
from tetcontact.model import Problem
from tetcontact.scenario import load_scenario
from tetcontact.stepping.mortar import MortarOptions, MortarStepper
from tetcontact.stepping.run import Interrupted, run_scenario

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "rubber_on_block.toml"


def _neo(prob: Problem, names=("low", "up")) -> Problem:
    """The problem with the bodies ``names`` Neo-Hookean of the same E and nu."""
    bodies = [dataclasses.replace(b, material=NeoHookean(b.material.E, b.material.nu))
              if b.name in names else b for b in prob.bodies]
    return Problem.from_bodies(bodies, prob.pairs)


# equal materials: both blocks expand alike laterally, so the deformation stays homogeneous
# (with unequal ones the interface slides and one block's rim overhangs the other)
SAME = {"E": (1e7, 1e7), "nu": (0.3, 0.3)}


def _stepper(prob, method="auto", **options):
    return MortarStepper(prob, "low", "up", 1.0, "superlu",
                         MortarOptions(method=method, **options))


def test_small_load_limit_agrees_with_linear_bodies_to_the_strain():
    """At a compression of 1e-5 .. 1e-3 (the strain) the Neo-Hookean pair's force is the
    linear pair's to O(strain): measured |F_nh / F_lin - 1| = 0.89 strain, shrinking
    tenfold with the load."""
    dev = []
    for v in (1e-5, 1e-4, 1e-3):
        prob, _ = stacked_blocks(3, 2, v=v)
        f_lin = _stepper(prob).advance().force[2]
        f_nh = _stepper(_neo(prob)).advance().force[2]
        dev.append(abs(f_nh / f_lin - 1.0))
        assert dev[-1] <= v  # O(strain): measured 0.89 v
    assert dev[0] > 0.0
    assert dev[1] / dev[0] > 8.0 and dev[2] / dev[1] > 8.0


@pytest.mark.parametrize(("order", "method", "names"), [
    (1, "eliminate", ("low", "up")), (1, "saddle", ("low", "up")), (1, "eliminate", ("up",)),
    (2, "eliminate", ("low", "up"))])
def test_finite_strain_patch_test_and_equilibrium(order, method, names):
    """10 % compression of two non-matching blocks of one material (laterally free), in
    two steps: the deformation is homogeneous, the closed form is uniaxial stress at the
    stretch a = 0.9 with the lateral stretch b where P_xx(diag(b, b, a)) = 0 (the
    material's own P): the force on the slave is P_zz (unit reference area), each
    block's Cauchy stress P_zz / b^2, to 1e-8 (measured 2e-14); the slave's contact force
    is equal and opposite to the master's own internal forces (measured 6e-16) and the
    step is certified. A linear lower block under a Neo-Hookean upper one (their lateral
    expansions differ): equilibrium and certificate."""
    prob, _ = stacked_blocks(3, 2, order, order, v=0.05, **SAME)
    st = _stepper(_neo(prob, names), method)
    st.advance()
    res = st.advance()
    F = res.force[2]
    mat = NeoHookean(*SAME["E"][:1], *SAME["nu"][:1])

    def P(b):
        return mat.stress(np.diag([b, b, 0.9])[None])[0]

    b_lat = brentq(lambda b: P(b)[0, 0], 0.9, 1.2, xtol=1e-15)
    if len(names) == 2:
        assert abs(F / P(b_lat)[2, 2] - 1.0) < 1e-8
    for b in ("low", "up") if len(names) == 2 else ():
        s = res.bodies[b].stress
        assert np.abs(s[:, 2] / (P(b_lat)[2, 2] / b_lat ** 2) - 1.0).max() < 1e-8
        assert np.abs(s[:, [0, 1, 3, 4, 5]]).max() < 1e-8 * abs(s[0, 2])
        vm = res.bodies[b].von_mises
        assert np.abs(vm / abs(s[0, 2]) - 1.0).max() < 1e-8
    assert abs(res.bodies["up"].reaction_force[2] + F) <= 1e-10 * abs(F)
    assert np.abs(res.bodies["low"].reaction_force - res.force).max() <= 1e-10 * abs(F)
    assert res.certificate.residual <= 1e-12 and res.max_penetration < st.pen_tol
    assert res.contact_nodes == st.last_coupling.nodes.size


def test_newton_converges_quadratically():
    """The residual sequence of the last Newton solve at 10 % compression (measured
    1.4e5, 3.4e2, 1.9e-2, 7e-9 N): relative to the first, each is below the square of the
    one before until round-off (a linear rate would not be, from the third on)."""
    prob, _ = stacked_blocks(3, 2, v=0.1)
    st = _stepper(_neo(prob))
    st.advance()
    r = np.array(st.bodies.last_residuals)
    rho = r / r[0]
    assert len(r) >= 4
    above = rho[1:] > 1e-12
    assert np.all(rho[1:][above] <= rho[:-1][above] ** 2)
    assert rho[2] <= 1e-5


def test_a_failed_newton_solve_is_cut_back():
    """Three Newton iterations per solve are too few for 10 % in one step (it takes 4):
    the step is done in sub-steps (cut back, then grown again) to the same solution
    (1e-10; hyperelastic and frictionless: no path dependence); with no halving allowed
    the run stops with RunFailure naming the keys."""
    prob, _ = stacked_blocks(3, 2, v=0.1, **SAME)
    st = _stepper(_neo(prob), max_newton_iterations=3)
    res = st.advance()
    assert st.bodies.last_cutbacks > 0 and st.substeps_total > 1
    assert res.certificate.residual <= 1e-10
    ref = _stepper(_neo(prob)).advance()
    assert abs(res.force[2] / ref.force[2] - 1.0) <= 1e-10
    with pytest.raises(RunFailure, match="raise run.max_cutbacks or run.max_newton"):
        _stepper(_neo(prob), max_newton_iterations=3, max_cutbacks=0).advance()


def test_crushing_the_blocks_stops_with_a_run_failure():
    """Pressing the two blocks (1 m together) by 0.1 m a step: Newton follows to 60 %
    and beyond, but no step reaches a zero height: RunFailure (exit 3), never done."""
    prob, _ = stacked_blocks(3, 2, v=0.1, **SAME)
    st = _stepper(_neo(prob), max_cutbacks=2)
    with pytest.raises(RunFailure):
        for _ in range(10):
            st.advance()
    assert 6 <= st.step < 10


def test_state_round_trip_is_bitwise():
    prob, _ = stacked_blocks(3, 2, v=0.05, **SAME)
    prob = _neo(prob)
    a = _stepper(prob, max_newton_iterations=3)
    a.advance()
    a.advance()
    b = _stepper(prob, max_newton_iterations=3)
    b.advance()
    c = _stepper(prob, max_newton_iterations=3)
    c.load_state(through_npz(b.state()))
    c.reset_solver_state()
    c.advance()
    assert c.bodies.h_sub == a.bodies.h_sub
    assert np.array_equal(c.u, a.u) and np.array_equal(c.lam, a.lam)
    assert c.substeps_total == a.substeps_total


# ---------------------------------------------------------------------- scenarios
_RUBBER = """[run]
dt = 1.0
steps = 5
solver = "superlu"

[[bodies]]
name = "rubber"
kind = "deformable"
mesh = { shape = "box", lower = [0.0, 0.0, 0.0], upper = [0.01, 0.01, 0.005], size = 0.0025 }
material = { model = "neo-hookean", E = 1.0e6, nu = 0.3 }

[[bodies.boundary]]
select = { group = "zmax" }
velocity = { x = 0.0, y = 0.0, z = -1.5e-4 }

[[bodies]]
name = "base"
"""
_BASE = ('mesh = { shape = "box", lower = [-0.005, -0.005, -0.004], '
         'upper = [0.015, 0.015, 0.0], size = 0.0025 }\n')
MORTAR = _RUBBER + 'kind = "deformable"\n' + _BASE + """material = { E = 1.0e10, nu = 0.3 }

[[bodies.boundary]]
select = { group = "zmin" }
velocity = { x = 0.0, y = 0.0, z = 0.0 }

[[contact]]
pair = ["rubber", "base"]
slave = "rubber"
formulation = "mortar"
"""
RIGID = _RUBBER + 'kind = "rigid"\n' + _BASE + """
[[contact]]
pair = ["rubber", "base"]
formulation = "frictionless"
"""


def _write(tmp_path: Path, text: str, name: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def rubber_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rubber")
    out = {}
    for name, text in (("mortar", MORTAR), ("rigid", RIGID)):
        out[name] = tmp / name
        run_scenario(load_scenario(_write(tmp, text, f"{name}.toml")), out[name], quiet=True)
    return tmp, out


def test_rigid_limit_matches_the_node_to_surface_finite_strain_run(rubber_runs):
    """A Neo-Hookean block (10 x 10 x 5 mm, E 1 MPa) compressed 3-15 % in five steps
    onto a linear block 1e4 times stiffer, by mortar, against the same block on a rigid
    plane by the finite-strain frictionless stepper: forces within 1e-4 (measured
    5.0e-5 .. 5.8e-5, the base's compliance: 1e3 gives 5.0e-4 .. 5.7e-4, 1e5 5e-6),
    Cauchy von Mises and displacements within 2e-4 (measured 7.4e-5, 7.2e-5)."""
    _, out = rubber_runs
    m, r = read_results(out["mortar"]).history, read_results(out["rigid"]).history
    dev = m["rubber-base_force_z"] / r["rubber-base_force_z"] - 1.0  # both [[bodies]]
    assert np.all(np.abs(dev) <= 1e-4) and np.all(np.abs(dev) > 1e-6)
    assert np.all(m["rubber-base_contact_nodes"] == r["rubber-base_contact_nodes"])
    a = meshio.read(out["mortar"] / "rubber_0005.vtu")
    b = meshio.read(out["rigid"] / "rubber_0005.vtu")
    va, vb = a.cell_data["von_mises"][0], b.cell_data["von_mises"][0]
    assert np.abs(va - vb).max() <= 2e-4 * vb.max()
    ua, ub = a.point_data["displacement"], b.point_data["displacement"]
    assert np.abs(ua - ub).max() <= 2e-4 * np.abs(ub).max()
    s = json.loads((out["mortar"] / "summary.json").read_text())
    assert s["status"] == "done" and s["certificate"]["residual"]["worst"] <= 1e-12


def test_a_neo_hookean_mortar_run_resumes_bitwise(rubber_runs, stop_before_step):

    tmp, out = rubber_runs
    case = tmp / "mortar.toml"
    cut = tmp / "cut"
    restore = stop_before_step(4)
    with pytest.raises(Interrupted, match="after step 3"):
        run_scenario(load_scenario(case), cut, quiet=True)
    restore()
    run_scenario(load_scenario(case), cut, quiet=True, resume=True)

    def history(d):
        return [line.split(",")[:-1] for line in (d / "history.csv").read_text().splitlines()]

    assert history(cut) == history(out["mortar"])
    for k in (4, 5):
        for body in ("rubber", "base"):
            x, y = (meshio.read(d / f"{body}_{k:04d}.vtu") for d in (cut, out["mortar"]))
            assert x.points.tobytes() == y.points.tobytes()
            for key in x.point_data:
                assert x.point_data[key].tobytes() == y.point_data[key].tobytes()
            assert x.cell_data["von_mises"][0].tobytes() == y.cell_data["von_mises"][0].tobytes()


def test_example_rubber_on_block_runs(tmp_path):
    """examples/rubber_on_block.toml, two steps: done, the rubber pressed onto the block
    (a positive force on the slave), certified, Cauchy von Mises in the rubber's VTU."""
    text = EXAMPLE.read_text().replace("steps = 5", "steps = 2").replace(
        "snapshots = [5.0]", "snapshots = [2.0]")
    out = tmp_path / "out"
    run_scenario(load_scenario(_write(tmp_path, text, "rubber.toml")), out, quiet=True)
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "done" and s["final_force"][2] > 0.0
    assert s["certificate"]["residual"]["worst"] <= 1e-10
    vm = meshio.read(out / "rubber_0002.vtu").cell_data["von_mises"][0]
    assert vm.max() > 0.0


def test_scenario_accepts_neo_hookean_mortar_and_refuses_a_pressure_on_it(tmp_path):
    """The Neo-Hookean body in a mortar pair is accepted (it was refused), with its
    Newton keys in the pair; a pressure on it is refused at its key (one line, exit 2)."""
    text = MORTAR.replace('formulation = "mortar"\n', 'formulation = "mortar"\n'
                          "max_newton_iterations = 12\nmax_cutbacks = 3\n")
    sc = load_scenario(_write(tmp_path, text, "ok.toml"))
    assert sc.run.max_newton_iterations == 12 and sc.run.max_cutbacks == 3
    loaded = MORTAR.replace('velocity = { x = 0.0, y = 0.0, z = -1.5e-4 }\n',
                            'velocity = { x = 0.0, y = 0.0, z = -1.5e-4 }\n\n'
                            '[[bodies.load]]\nselect = { group = "xmin" }\npressure = 1e3\n')
    with pytest.raises(InputError, match=r"^a pressure on a body of material model "
                                         r"'neo-hookean' in a mortar pair .*"
                                         r"\(bad.toml, bodies\[0\]\.load\[0\]\.pressure\)$"):
        load_scenario(_write(tmp_path, loaded, "bad.toml"))
