"""Coulomb friction in dual mortar pairs with Neo-Hookean bodies (stepping/mortar_friction.py
inside the Newton solves of stepping/mortar_bodies.py): mu = 0 bitwise the frictionless
run, a full slide at |F_t| = mu F_n, the slip measure unchanged by a superposed rotation,
the rigid limit against node-to-surface finite-strain Coulomb, the bitwise resume, the
Cauchy stress of the elastic part of F = F_e F_th."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from mortar_cases import assert_friction_round_trip
from test_mortar_friction import MU, _blocks
from test_mortar_friction_limits import (
    NU,
    STEPS,
    VX,
    VZ,
    E,
    _differences,
    _meshes,
    _mortar,
)

from tetcontact.contact.target import RigidTarget
from tetcontact.materials.neo_hookean import NeoHookean
from tetcontact.model import Driven, Problem
from tetcontact.model.motion import VelocityProfile
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.finite_friction import FiniteStrainFrictionalStepper
from tetcontact.stepping.finite_strain import FiniteStrainOptions
from tetcontact.stepping.mortar import MortarOptions, MortarStepper
from tetcontact.stepping.mortar_bodies import MortarBodies


def _neo(prob: Problem, names=("low", "up")) -> Problem:
    """The problem with the bodies ``names`` Neo-Hookean of the same E and nu."""
    bodies = [dataclasses.replace(b, material=NeoHookean(b.material.E, b.material.nu))
              if b.name in names else b for b in prob.bodies]
    return Problem.from_bodies(bodies, prob.pairs)


def _stepper(prob, mu=MU, method="eliminate"):
    return MortarStepper(prob, "up", "low", 1.0, "superlu",
                         MortarOptions(method=method, friction=(mu,)))


def test_zero_friction_is_the_frictionless_neo_hookean_run_bitwise():
    """mu = 0: no friction object, every bit of the frictionless Newton run; mu > 0 on the
    same system runs and carries a tangential force."""
    prob = _neo(_blocks(0.01))
    a = MortarStepper(prob, "up", "low", 1.0, "superlu")
    b = _stepper(prob, mu=0.0)
    assert b.friction is None
    for _ in range(2):
        ra, rb = a.advance(), b.advance()
    assert np.array_equal(a.u, b.u) and np.array_equal(a.lam, b.lam)
    assert np.array_equal(ra.force, rb.force)
    assert a.bodies.last_newton == b.bodies.last_newton
    c = _stepper(prob)
    rc = c.advance()
    assert rc.pairs[0].friction.tangential_force > 0.1 * MU * rc.pairs[0].friction.normal_force


@pytest.mark.parametrize("method", ["eliminate", "saddle"])
def test_neo_hookean_block_slides_at_mu_times_the_normal_force(method):
    """A Neo-Hookean block pressed by 1 mm and moved 100 mm per step on a Neo-Hookean
    block: every active node slips, |F_t| / (mu F_n) - 1 within 1e-4 (measured 3.4e-7,
    1.8e-7), the cone holds, the pair's forces sum to zero, Newton's residual meets its
    tolerance with the slip block in the tangent."""
    st = _stepper(_neo(_blocks(0.1)), method=method)
    for _ in range(2):
        res = st.advance()
        f = res.pairs[0].friction
        assert f.stick_nodes == 0 and f.slip_nodes == res.contact_nodes == 16
        assert abs(f.tangential_force / (MU * f.normal_force) - 1.0) < 1e-4
        assert res.certificate.cone < 1e-8 and res.certificate.residual < 1e-10
        total = res.bodies["up"].contact_force.sum(axis=0)
        assert total[0] < 0.0  # against the slide
        both = total + res.bodies["low"].contact_force.sum(axis=0)
        assert np.abs(both).max() < 1e-12 * np.abs(total).max()
        assert st.bodies.last_residuals[-1] <= 1e-10 * np.abs(total).max()
    summary = st.friction_summary()
    assert summary["slip_nodes"] == 16 and summary["dissipation"] > 0.0


def test_partial_slip_of_neo_hookean_blocks_settles():
    """nu = 0.3 Neo-Hookean blocks pressed by 1 mm and moved 0.1 mm sideways: the middle
    sticks, the rim slips on the cone (measured 10 stick, 6 slip nodes), the stick nodes
    do not slip."""
    st = _stepper(_neo(_blocks(1e-4, nu=0.3)))
    for _ in range(2):
        res = st.advance()
        f = res.pairs[0].friction
        assert f.stick_nodes >= 4 and f.slip_nodes >= 3
        assert f.stick_nodes + f.slip_nodes == res.contact_nodes == 16
        assert 0.0 < f.tangential_force < MU * f.normal_force
        assert f.stick_slip < 1e-12 and res.certificate.cone < 1e-8


def test_friction_that_does_not_settle_stops_with_a_run_failure(monkeypatch):
    """A Neo-Hookean step out of solves with friction stops with one RunFailure line
    (exit 3) that says how many it had, never a result."""
    from tetcontact.errors import RunFailure
    from tetcontact.stepping import mortar_friction

    monkeypatch.setattr(mortar_friction, "MAX_OUTER_ITERATIONS", 2)
    st = MortarStepper(_neo(_blocks(1e-4, nu=0.3)), "up", "low", 1.0, "superlu",
                       MortarOptions(friction=(MU,), max_active_set_iterations=4))
    with pytest.raises(RunFailure, match=r"mortar Coulomb friction did not settle at step 1 "
                       r".*after 6 solves") as e:
        st.advance()
    assert "\n" not in str(e.value) and st.step == 0


def test_slip_is_unchanged_by_a_superposed_rotation():
    """The finite-strain slip of a node is its motion against the master material point
    it was on at the step's start (the anchor, start integrals), in the current tangent
    plane: the upper block moved by delta along x on the lower one, then both rotated by
    0.3 rad about y, slips by R (delta e_x) at every contact node (to 1e-9 delta); the
    small-strain measure (the master's motion at the current integrals) gives delta e_x
    projected, |s| = delta cos 0.3."""
    theta, delta = 0.3, 0.1
    c_, s_ = np.cos(theta), np.sin(theta)
    R = np.array([[c_, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c_]])
    centre = np.array([0.5, 0.5, 0.5])
    for finite in (True, False):
        prob = _blocks(0.0)
        st = _stepper(_neo(prob) if finite else prob)
        fr = st.friction
        fr.begin(st, 1.0, [np.zeros(p.n, dtype=bool) for p in st.pairs])
        parts = {}
        for b in st.problem.bodies:
            X = b.mesh.points
            shift = np.array([delta, 0.0, 0.0]) if b.name == "up" else np.zeros(3)
            parts[b.name] = ((X + shift - centre) @ R.T + centre - X).ravel()
        u = np.concatenate([parts[b.name] for b in st.problem.bodies])
        cs = st.couplings(u, 1.0)
        rows = [np.flatnonzero(c.d > 0.0) for c in cs]  # every overlapping node
        fr.after_solve(st, cs, rows, u, [np.zeros(p.n) for p in st.pairs], np.zeros(0))
        X = st.pairs[0].sb.mesh.points
        touching = np.intersect1d(cs[0].nodes[rows[0]],
                                  np.flatnonzero(np.abs(X[:, 2] - 0.5) < 1e-12))
        assert touching.size == 16
        s = fr.k[0]["slip"][touching]
        if finite:
            assert np.abs(s - delta * R[:, 0]).max() < 1e-9 * delta
        else:
            assert np.abs(np.linalg.norm(s, axis=1) - delta * c_).max() < 1e-9 * delta


def _node_to_surface_finite(up, low, dofs):
    """Node-to-surface finite-strain Coulomb (the Neo-Hookean block on the rigid plane):
    each step's (force on the block (3,) [N], stick nodes)."""
    px = VelocityProfile((0.0, 2.0, 2.0), (0.0, 0.0, VX))
    pz = VelocityProfile((0.0, 2.0, 2.0), (-VZ, -VZ, 0.0))
    prof = np.tile(np.array([0, -1, 1]), dofs.size // 3)
    drv = Driven(dofs, np.zeros(dofs.size), (px, pz), prof)
    st = FiniteStrainFrictionalStepper(
        StepperContext.rigid_pair(SourceBody(up), NeoHookean(E, NU), RigidTarget(low), drv,
                                  1.0, solver="superlu"),
        FiniteStrainOptions(friction=MU))
    out = []
    for _ in range(STEPS):
        res = st.advance()
        out.append((np.asarray(res.force), int((st.fric.stick & st.state_.active).sum())))
    return out


def _mortar_finite(up, low, dofs, E_low: float):
    """Mortar Coulomb of the Neo-Hookean block on a Neo-Hookean block of E_low [Pa]
    (bottom held): each step's (force on the upper block (3,) [N], stick nodes)."""
    return _mortar(up, low, dofs, E_low, material=NeoHookean)


def test_rigid_limit_against_node_to_surface_finite_strain_coulomb():
    """A Neo-Hookean block pressed (steps 1-2) then sheared (partial slip, then full
    slide at step 8) on a Neo-Hookean block 10^4 times stiffer, against node-to-surface
    finite-strain Coulomb on a rigid plane with the same block mesh: normal and
    tangential forces within 1e-4 (measured 5.46e-5 and 5.25e-5; the linear pair's
    5.44e-5, 5.29e-5); the same stick nodes at every step (4, 4, 10, 9, 7, 4, 1, 0)."""
    up, low, dofs = _meshes()
    ref = _node_to_surface_finite(up, low, dofs)
    sticks = [s for _, s in ref]
    assert max(sticks[2:]) >= 8 and sticks[7] == 0
    m4 = _mortar_finite(up, low, dofs, 1e4 * E)
    assert max(_differences(m4, ref)) < 1e-4 and [s for _, s in m4] == sticks


@pytest.mark.slow
def test_rigid_limit_difference_is_the_master_compliance():
    """The same at 10^4 and 10^5: the difference falls 10 times (measured 5.46e-6,
    5.25e-6 at 10^5), linear in 1 / stiffness ratio: the stiff block's compliance."""
    up, low, dofs = _meshes()
    ref = _node_to_surface_finite(up, low, dofs)
    d4 = _differences(_mortar_finite(up, low, dofs, 1e4 * E), ref)
    d5 = _differences(_mortar_finite(up, low, dofs, 1e5 * E), ref)
    for a, b in zip(d4, d5, strict=True):
        assert a / b == pytest.approx(10.0, rel=0.1)


def test_state_round_trip_is_bitwise():
    prob = _neo(_blocks(1e-4, nu=0.3))
    a, c = assert_friction_round_trip(lambda: _stepper(prob))
    assert c.bodies.h_sub == a.bodies.h_sub


_CASE = """[run]
dt = 1.0
steps = 3
solver = "superlu"

[[bodies]]
name = "block"
kind = "deformable"
mesh = { shape = "box", lower = [-0.01, -0.01, -0.01], upper = [0.01, 0.01, 0.0], size = 0.005 }
material = { model = "neo-hookean", E = 1.0e7, nu = 0.3 }

[[bodies.boundary]]
select = { group = "zmin" }
velocity = { x = 0.0, y = 0.0, z = 0.0 }

[[bodies]]
name = "top"
kind = "deformable"
mesh = { shape = "box", lower = [-0.006, -0.006, 0.0], upper = [0.006, 0.006, 0.008], size = 0.004 }
material = { model = "neo-hookean", E = 1.0e7, nu = 0.3 }

[[bodies.boundary]]
select = { group = "zmax" }
velocity = { x = 2.0e-5, y = 0.0, z = -5.0e-5 }

[[contact]]
pair = ["block", "top"]
formulation = "mortar"
slave = "top"
friction = 0.3
"""


def test_a_neo_hookean_mortar_friction_run_resumes_bitwise(tmp_path, monkeypatch,
                                                          stop_before_step):
    import meshio

    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.run import Interrupted, run_scenario

    monkeypatch.setenv("TETCONTACT_CACHE", str(tmp_path / "cache"))
    case = tmp_path / "case.toml"
    case.write_text(_CASE)
    full, cut = tmp_path / "full", tmp_path / "cut"
    run_scenario(load_scenario(case), full, quiet=True)
    restore = stop_before_step(3)
    with pytest.raises(Interrupted, match="after step 2"):
        run_scenario(load_scenario(case), cut, quiet=True)
    restore()
    run_scenario(load_scenario(case), cut, quiet=True, resume=True)

    def history(d):
        return [line.split(",")[:-1] for line in (d / "history.csv").read_text().splitlines()]

    assert history(cut) == history(full)
    s = json.loads((full / "summary.json").read_text())
    assert s["status"] == "done" and s["friction"]["slip_nodes"] > 0
    for body in ("block", "top"):
        x, y = (meshio.read(d / f"{body}_0003.vtu") for d in (cut, full))
        assert x.points.tobytes() == y.points.tobytes()
        for key in x.point_data:
            assert x.point_data[key].tobytes() == y.point_data[key].tobytes()
    sc, sf = (json.loads((d / "summary.json").read_text())["friction"] for d in (cut, full))
    assert sc == sf


def test_stress_of_a_thermally_stretched_neo_hookean_body_is_that_of_f_e():
    """F = F_e F_th with F_th = theta I: a free expansion u = (theta - 1) X is stress
    free (F_e = I); the Cauchy stress of F itself would be that of a 1 % dilatation."""
    prob = _neo(_blocks(0.0))
    bodies = MortarBodies(prob)
    up = prob.body("up")
    theta = 1.01
    bodies.tl["up"].set_thermal_stretch(np.full(up.mesh.n_points, theta))
    stress, vm = bodies.stresses(up, ((theta - 1.0) * up.mesh.points).ravel())
    assert np.abs(stress).max() < 1e-6 and np.abs(vm).max() < 1e-6
    # without the stretch the same displacement is a dilatation under pressure
    bodies.tl["up"].set_thermal_stretch(None)
    stress, _ = bodies.stresses(up, ((theta - 1.0) * up.mesh.points).ravel())
    assert stress[:, 0].min() > 1e-3 * up.material.E
