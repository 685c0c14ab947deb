"""Load control with Coulomb friction: a rigid plate carrying a force (its components
condensed with the stick/slip state, stepping/coulomb.py and stepping/finite_strain.py)
against a linear and a Neo-Hookean block. The force tables of displacement-controlled
frictional runs give back their approach and forces; the body's balance (normal and
tangential forces) and the cone are in the certificate; a sideways load that friction
cannot hold stops the run (exit 3)."""

from __future__ import annotations

import numpy as np
import pytest
from test_rigid_motion import BLOCK, _exit_code, run
from test_rigid_motion import case as sphere_case
from test_rigid_motion_finite_strain import NEO, PLATE

MODELS = pytest.mark.parametrize("model", ["", NEO], ids=["linear", "neo-hookean"])
MU = 0.3
FRICTION = f"friction = {MU}"
# pressed 0.5 mm past contact (touching at t = 1 s), then held in z
Z = "[[0.0, -5e-4], [2.0, -5e-4], [2.0, 0.0]]"


def case(*args, **kw) -> str:
    """test_rigid_motion's case with a coarser block (2 layers of 8 mm elements)."""
    return sphere_case(*args, **kw).replace(BLOCK, BLOCK.replace("0.004", "0.008"))


def _table(time: np.ndarray, values: np.ndarray) -> str:
    return str([[0.0, 0.0]] + [[float(t), float(v)] for t, v in zip(time, values,
                                                                    strict=True)])


@MODELS
def test_a_force_pressed_plate_sliding_sideways_reproduces_the_displacement_run(
        tmp_path, model):
    """The plate pressed down 0.5 mm past contact and then moved 1 mm per step along x
    (prescribed), and the same with its z force from that run's table: the same approach
    (1e-6 of the largest) and forces (1e-6 of the largest) at every step; NAME_fz is the
    load to 1e-8; in gross sliding F_x / |F_z| = mu to 1e-4; the body's balance is in the
    certificate."""
    x = "[[0.0, 0.0], [2.0, 0.0], [2.0, 1e-3]]"
    disp = run(tmp_path, case(f"motion = {{ velocity = {{ x = {x}, z = {Z} }} }}",
                              model=model, mesh=PLATE, steps=5, extra=FRICTION),
               "disp").history
    table = _table(disp["time"], -disp["punch_fz"])
    force = run(tmp_path, case(f"motion = {{ velocity = {{ x = {x}, y = 0.0 }} }}\n"
                               f"load = {{ force = {{ z = {table} }} }}", model=model,
                               mesh=PLATE, steps=5, extra=FRICTION), "force").history
    touch = disp["block-punch_contact_nodes"] > 0
    assert touch.sum() == 4 and np.array_equal(force["block-punch_contact_nodes"],
                                               disp["block-punch_contact_nodes"])
    uz = np.abs(disp["punch_uz"]).max()
    assert np.abs(force["punch_uz"] - disp["punch_uz"])[touch].max() <= 1e-6 * uz
    assert not np.any(force["punch_uz"][~touch])  # no load, no contact: kept in place
    scale = np.abs(disp["punch_fz"]).max()
    for c in "xyz":
        assert np.abs(force[f"punch_f{c}"] - disp[f"punch_f{c}"]).max() <= 1e-6 * scale
        np.testing.assert_allclose(force[f"punch_f{c}"], -force[f"block-punch_force_{c}"],
                                   rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(force["punch_fz"], disp["punch_fz"], rtol=0, atol=1e-8 * scale)
    # the friction force on the plate opposes its motion (+x)
    assert abs(-force["punch_fx"][-1] / abs(force["punch_fz"][-1]) - MU) <= 1e-4 * MU
    assert force["residual_ratio"].max() < 1e-8
    assert force["block-punch_cone_violation"].max() <= 1e-6


@MODELS
def test_a_sideways_load_held_by_friction_gives_the_motion_of_the_displacement_run(
        tmp_path, model):
    """The plate pressed (prescribed z) and moved 0.1 mm per step along x, in partial slip,
    and the same with its x force from that run's table (load control along x, held by
    friction alone): the same x displacement (1e-6) and forces (1e-6); NAME_fx is the
    load to 1e-8 of the normal force (the tangential forces are in its balance, and it is
    in the certificate), inside the cone."""
    x = "[[0.0, 0.0], [2.0, 0.0], [2.0, 1e-4]]"
    disp = run(tmp_path, case(f"motion = {{ velocity = {{ x = {x}, y = 0.0, z = {Z} }} }}",
                              model=model, mesh=PLATE, steps=4, extra=FRICTION),
               "disp").history
    fx = -disp["punch_fx"]
    assert 0.1 * MU < abs(fx[-1]) / abs(disp["punch_fz"][-1]) < MU  # partial slip
    force = run(tmp_path, case(f"motion = {{ velocity = {{ y = 0.0, z = {Z} }} }}\n"
                               f"load = {{ force = {{ x = {_table(disp['time'], fx)} }} }}",
                               model=model, mesh=PLATE, steps=4, extra=FRICTION),
                "force").history
    ux = np.abs(disp["punch_ux"]).max()
    assert ux > 3e-5 and np.abs(force["punch_ux"] - disp["punch_ux"]).max() <= 1e-6 * ux
    scale = np.abs(disp["punch_fz"]).max()
    for c in "xyz":
        assert np.abs(force[f"punch_f{c}"] - disp[f"punch_f{c}"]).max() <= 1e-6 * scale
    np.testing.assert_allclose(force["punch_fx"], -fx, rtol=0, atol=1e-8 * scale)
    # (relative to the load along x: 0.09 N at step 2, where the slip nodes' forces, -g d
    # to the direction tolerance 1e-8, are 50 times larger)
    assert force["residual_ratio"].max() < 1e-6
    assert force["block-punch_cone_violation"].max() <= 1e-6


@MODELS
def test_a_sideways_load_beyond_what_friction_holds_stops_the_run(tmp_path, capsys, model):
    """Load control along x with a load above mu F_n: nothing holds the plate along x
    once every node slips; the run stops (exit 3) naming the body and the load, never
    ``done``."""
    fx = "[[0.0, 0.0], [2.0, 0.0], [3.0, 2000.0]]"
    code, line = _exit_code(tmp_path, case(f"motion = {{ velocity = {{ y = 0.0, z = {Z} }} }}\n"
                                           f"load = {{ force = {{ x = {fx} }} }}", model=model,
                                           mesh=PLATE, steps=3, extra=FRICTION), capsys)
    assert code == 3
    assert "rigid body 'punch'" in line and "load.force.x" in line and "friction" in line


def test_the_certificate_checks_the_balance_of_a_load_controlled_body_with_friction(
        tmp_path, capsys, monkeypatch):
    """With the condensation disabled (dq = 0, balance taken as reached) the plate stays
    where it first touches, far from balancing its load: the certificate's residual
    catches it and the run stops (exit 3)."""
    from tetcontact.stepping.coulomb import FrictionalStepper
    from tetcontact.stepping.rigid_body import RigidPart

    monkeypatch.setattr(RigidPart, "friction_increment",
                        lambda self, S, r, *a: (np.zeros(r.size), -1))
    monkeypatch.setattr(FrictionalStepper, "_balanced", lambda self, *a: True)
    code, line = _exit_code(tmp_path, case("motion = { velocity = { x = 0.0, y = 0.0 } }\n"
                                           "load = { force = { z = -400.0 } }", mesh=PLATE,
                                           steps=1, extra=FRICTION), capsys)
    assert code == 3 and "residual" in line
