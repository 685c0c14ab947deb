"""The two-body dual mortar stepper (stepping/mortar.py): the contact patch test between
non-matching meshes, equal and opposite forces, the rigid master, the state round trip."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mortar_cases import stacked_blocks

from tetcontact.errors import InputError
from tetcontact.stepping.base import StepperState
from tetcontact.stepping.mortar import MortarOptions, MortarStepper

# (lower cubes per side, upper cubes per side, lower order, upper order, slave, method)
PATCH = [
    (4, 3, 1, 1, "low", "eliminate"),  # fine slave under a coarse master
    (3, 4, 1, 1, "low", "eliminate"),  # coarse slave under a fine master
    (4, 3, 1, 1, "up", "eliminate"),  # coarse slave over a fine master
    (3, 4, 1, 1, "up", "saddle"),  # fine slave over a coarse master, saddle point
    (3, 2, 2, 2, "low", "eliminate"),  # tet10 both, fine slave
    (2, 3, 2, 2, "low", "eliminate"),  # tet10 both, coarse slave
    (3, 2, 2, 2, "up", "saddle"),  # tet10 both, coarse slave, saddle point
    (2, 3, 2, 1, "up", "eliminate"),  # tet4 slave on a tet10 master
    (2, 3, 1, 2, "up", "eliminate"),  # tet10 slave on a tet4 master
]


def _run(prob, slave, method, steps=1):
    master = "up" if slave == "low" else "low"
    st = MortarStepper(prob, slave, master, 1.0, "superlu", MortarOptions(method=method))
    for _ in range(steps):
        res = st.advance()
    return st, res, master


@pytest.mark.parametrize("n_low,n_up,o_low,o_up,slave,method", PATCH)
def test_patch_test_non_matching(n_low, n_up, o_low, o_up, slave, method):
    """Uniform sigma_zz = -v / (H0/E0 + H1/E1) in both blocks to 1e-8, the other stresses
    zero, the contact pressure uniform and equal to -sigma_zz, the force on the slave
    equal and opposite to the master's own nodal reactions (1e-8 relative)."""
    prob, sig = stacked_blocks(n_low, n_up, o_low, o_up)
    st, res, master = _run(prob, slave, method)
    s = np.vstack([b.stress for b in res.bodies.values()])
    assert np.abs(s[:, 2] / sig - 1.0).max() < 1e-8
    assert np.abs(s[:, [0, 1, 3, 4, 5]]).max() < 1e-8 * abs(sig)
    p = res.bodies[slave].contact_pressure[st.active]
    assert st.active.sum() == st.last_coupling.nodes.size  # every interface corner
    assert np.abs(p / -sig - 1.0).max() < 1e-8
    fs, fm = res.force, res.bodies[master].reaction_force
    assert np.abs(fs + fm).max() < 1e-8 * np.abs(fs).max()
    # the force on the slave: the uniform pressure over the interface (area 1 m^2)
    sign = 1.0 if slave == "up" else -1.0
    assert abs(fs[2] - sign * abs(sig)) < 1e-8 * abs(sig)
    assert res.max_penetration < st.pen_tol


@pytest.mark.parametrize("order", [1, 2])
def test_both_methods_agree(order):
    prob, _ = stacked_blocks(3, 2, order, order)
    _, a, _ = _run(prob, "low", "eliminate")
    _, b, _ = _run(prob, "low", "saddle")
    for name in ("low", "up"):
        assert np.allclose(a.bodies[name].displacement, b.bodies[name].displacement,
                           rtol=0, atol=1e-12 * np.abs(a.bodies[name].displacement).max())


def test_rigid_master_patch():
    """A rigid master (no DOFs): the upper block on a rigid, fixed lower block,
    sigma_zz = -v E1 / H1."""
    prob, sig = stacked_blocks(3, 4, rigid_low=True)
    st = MortarStepper(prob, "up", "low", 1.0, "superlu")
    res = st.advance()
    s = res.bodies["up"].stress
    assert np.abs(s[:, 2] / sig - 1.0).max() < 1e-8
    assert abs(res.force[2] - abs(sig)) < 1e-8 * abs(sig)


def test_separation_releases_contact():
    """Driving the upper block up after pressing: no contact, zero stress, zero force."""
    prob, _ = stacked_blocks(3, 2, v=-1e-3)  # the top moves up: the blocks separate
    st, res, _ = _run(prob, "low", "eliminate")
    assert res.contact_nodes == 0 and np.all(res.force == 0.0)
    assert np.abs(res.bodies["low"].stress).max() < 1e-6


def test_state_round_trip_is_bitwise():
    prob, _ = stacked_blocks(3, 2)
    a, _, _ = _run(prob, "low", "eliminate", steps=2)
    b, _, _ = _run(prob, "low", "eliminate", steps=1)
    buf = io.BytesIO()
    np.savez(buf, **b.state().to_arrays())
    buf.seek(0)
    with np.load(buf) as z:
        saved = StepperState.from_arrays(dict(z))
    c = MortarStepper(prob, "low", "up", 1.0, "superlu")
    c.load_state(saved)
    c.reset_solver_state()
    c.advance()
    assert c.step == a.step == 2
    assert np.array_equal(c.u, a.u) and np.array_equal(c.lam, a.lam)
    assert np.array_equal(c.active, a.active)
    with pytest.raises(ValueError, match="formulation"):
        c.load_state(StepperState("frictionless", 1, 1.0, {}, {}))


def test_refusals():
    prob, _ = stacked_blocks(2, 2, 2, 2)
    with pytest.raises(InputError, match="method"):
        MortarStepper(prob, "low", "up", 1.0, options=MortarOptions(method="nodal"))
    prob, _ = stacked_blocks(2, 2, rigid_low=True)
    with pytest.raises(InputError, match="deformable"):
        MortarStepper(prob, "low", "up", 1.0)
    prob, _ = stacked_blocks(3, 2, overlap=1e-3)
    with pytest.raises(InputError, match=r"interpenetrate at t = 0: .* by 1 mm"):
        MortarStepper(prob, "low", "up", 1.0)


def test_master_node_inside_slave_refused():
    """The t = 0 check in the other direction: one node of the fine master's top face
    raised 1 mm into the coarse slave, whose own nodes all lie on the master's surface
    (none inside the master): refused, naming the master's node."""
    prob, _ = stacked_blocks(4, 2)
    x = prob.body("low").mesh.points
    k = int(np.argmin(np.linalg.norm(x - [0.25, 0.25, 0.5], axis=1)))
    x[k, 2] += 1e-3
    with pytest.raises(InputError, match=r"node\(s\) of 'low' are inside 'up', the deepest "
                                         rf"\(node {k}\) by 1 mm"):
        MortarStepper(prob, "up", "low", 1.0, "superlu")
    x[k, 2] -= 1e-3  # back on the surface: accepted
    MortarStepper(prob, "up", "low", 1.0, "superlu")


def test_accepted_sets_meet_the_gap_tolerance_with_their_own_integrals(tmp_path):
    """AMG (loose search solves, then tight ones once the set settles; relaxed
    re-projection when the gaps stop contracting): every accepted step's active nodes
    have |g_j / d_j| <= pen_tol with the integrals recomputed at the accepted positions,
    no usable inactive node penetrates by more than pen_tol, and no pressure pulls."""
    from pathlib import Path

    from test_run_two_bodies import CASE

    from tetcontact.scenario import load_scenario
    from tetcontact.stepping.common import Timers
    from tetcontact.stepping.run import build_run

    p = tmp_path / "case.toml"
    p.write_text(CASE.replace("steps = 3", 'steps = 3\nsolver = "amg"'))
    st = build_run(load_scenario(p), Path(tmp_path), None, None, Timers()).stepper
    assert st.backend_name == "amg"
    for _ in range(3):
        st.advance()
        c = st.coupling(st.u, st.time)
        xs, xm = st._positions(st.u, st.time)
        g = np.einsum("ij,ij->i", c.normals, c.M @ xm - c.D_full @ xs) / c.d
        usable = st.pairs[0].usable(c)
        act = st.active[c.nodes]
        assert act.any()
        assert np.abs(g[usable & act]).max() <= st.pen_tol
        assert g[usable & ~act].min(initial=np.inf) >= -st.pen_tol
        assert st.lam[st.active].min() >= -1e-10 * np.abs(st.lam).max()


def _side_pressure(mesh, q):
    """A pressure ``q`` [Pa] on the four side faces x, y in {0, 1} of a unit block."""
    from tetcontact.fem.loads import surface_pressure_forces
    from tetcontact.mesh.boundary import compute_boundary
    from tetcontact.model import BodyLoad, SurfaceLoad

    faces = compute_boundary(mesh).faces
    xy = mesh.points[faces][:, :, :2]
    side = np.any(np.all(np.abs(xy) < 1e-12, axis=1) | np.all(np.abs(xy - 1.0) < 1e-12, axis=1),
                  axis=1)
    f = faces[side]
    return BodyLoad((SurfaceLoad("load[0]", "pressure", f, (q,),
                                 surface_pressure_forces(mesh.points, f, 1.0)[None, :]),))


@pytest.mark.parametrize("method", ["eliminate", "saddle"])
def test_surface_loads_enter_the_mortar_solve(method):
    """Stacked blocks of one material pressed by the top's motion and squeezed by a
    lateral pressure q on their sides: sigma_xx = sigma_yy = -q in both, and sigma_zz from
    the shortening v t = -sum_i H_i (sigma_zz + 2 nu q) / E, to 1e-8. (With two
    materials the blocks' lateral strains differ and one overhangs the other by about
    1e-4 m: the interface pressure then leaves the overhang unloaded, the stress is not
    homogeneous, and the closed form holds to about 1e-4 only.)"""
    import dataclasses

    from tetcontact.model import Problem

    q = 5.0e3
    E, nu, H, v = (1e7, 1e7), (0.3, 0.3), (0.5, 0.5), 1e-3
    prob, _ = stacked_blocks(3, 2, 1, 1, E=E, nu=nu, H=H, v=v)
    bodies = [dataclasses.replace(b, load=_side_pressure(b.mesh, q), dofs=range(0))
              for b in prob.bodies]
    prob = Problem.from_bodies(bodies, prob.pairs)
    st, res, _ = _run(prob, "up", method)
    szz = -(v + 2 * q * sum(n * h / e for n, h, e in zip(nu, H, E, strict=True))) / sum(
        h / e for h, e in zip(H, E, strict=True))
    s = np.vstack([b.stress for b in res.bodies.values()])
    assert np.abs(s[:, 2] / szz - 1.0).max() < 1e-8
    assert np.abs(s[:, :2] / -q - 1.0).max() < 1e-8
    assert np.abs(s[:, 3:]).max() < 1e-8 * abs(szz)
    assert abs(res.force[2] - abs(szz)) < 1e-8 * abs(szz)  # on the slave (upper), upwards
    assert res.certificate.residual < 1e-8


def test_active_nodes_carry_their_tangents_from_solve_to_solve_within_a_step():
    from tetcontact.contact.frames import tangent_basis

    prob, _ = stacked_blocks(3, 2)
    system = MortarStepper(prob, "up", "low", 1.0, "superlu").system
    nodes = np.array([3, 7, 9])
    unit = lambda v: v / np.linalg.norm(v, axis=1)[:, None]  # noqa: E731
    # normals on both sides of tangent_basis's axis switch (|n_y| = |n_z|)
    n0 = unit(np.array([[1.0, 0.0100, 0.0101], [1.0, 0.0200, 0.0199], [0.0, 0.0, 1.0]]))
    n1 = unit(np.array([[1.0, 0.0101, 0.0100], [1.0, 0.0199, 0.0200], [0.0, 0.0, 1.0]]))
    b0, _ = tangent_basis(n0)
    b1, _ = tangent_basis(n1)
    assert np.all(np.abs(np.sum(b0[:2] * b1[:2], axis=1)) < 0.1)  # it turns by ~90 deg
    t0, _ = system.tangents(nodes, n0)
    assert np.array_equal(t0, b0)  # the step's first solve: tangent_basis's
    t1, t2 = system.tangents(nodes[[2, 0, 1]], n1[[2, 0, 1]])  # any order
    t1, t2 = t1[[1, 2, 0]], t2[[1, 2, 0]]
    assert np.all(np.sum(t0 * t1, axis=1) > 0.9999)  # carried: turned with the normal
    np.testing.assert_allclose(np.sum(t1 * n1, axis=1), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(t1, axis=1), 1.0, rtol=1e-15)
    np.testing.assert_allclose(t2, np.cross(n1, t1), rtol=0, atol=1e-15)
    system.reset()  # a new step: tangent_basis's again
    assert np.array_equal(system.tangents(nodes, n1)[0], b1)
