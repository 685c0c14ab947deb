"""Coulomb friction at finite strain (stepping/finite_friction.py): a Neo-Hookean pad on a
rigid floor, pressed and slid into gross sliding by one velocity table per component;
pressed, slid, held and lifted off, with its energy balance; at small loads the
small-strain Coulomb result."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.finite_friction import FiniteStrainFrictionalStepper
from tetcontact.stepping.finite_strain import FiniteStrainOptions, FiniteStrainStepper
from tetcontact.stepping.registry import make_stepper
from tetcontact.validation.friction_pad import (
    HOLD,
    MU,
    SLIDE,
    cycle_pad,
    pad_checks,
    pad_context,
    run_pad_cycle,
)


def _pad(mu: float = MU, cls=FiniteStrainFrictionalStepper):
    """The pad of ``validation.friction_pad`` (tet4, 5 mm, on a rigid floor), its top
    pressed by 0.5 mm in 2 s, then moved along +x at 1 mm/s (dt = 0.5 s): the first 8
    steps of its path."""
    return cls(pad_context(), FiniteStrainOptions(friction=mu))


def test_the_frictionless_finite_strain_stepper_refuses_a_coefficient():
    with pytest.raises(ValueError, match="FiniteStrainFrictionalStepper"):
        _pad(cls=FiniteStrainStepper)


def test_neo_hookean_pad_pressed_then_slid_reaches_mu():
    st = _pad()
    ratios = []
    for _ in range(8):
        res = st.advance()
        ratios.append(math.hypot(res.force[0], res.force[1]) / res.force[2])
        assert res.certificate.cone <= 1e-6 and res.certificate.stick_slip <= st.pen_tol
    assert np.allclose(st.state_.u[st.driven.dofs[st.driven.dofs % 3 == 2]], -5e-4,
                       rtol=1e-12)  # the table's press
    assert max(ratios[:4]) < 0.01 * MU  # pressed: the Poisson expansion only
    assert all(r <= MU * (1 + 1e-6) for r in ratios)
    assert ratios[-1] == pytest.approx(MU, rel=1e-4)  # gross sliding
    summary = st.friction_summary()
    assert summary["stick_nodes"] == 0 and summary["slip_nodes"] == res.contact_nodes > 0
    assert summary["dissipation"] > 0.0 and len(summary["outer_iterations"]) == 8
    assert {"contact_traction", "stick", "slip"} <= set(res.extra_point_data)
    assert {"friction_anchor", "friction_slip"} <= set(st.state().arrays)


def test_the_registry_runs_friction_at_finite_strain_with_the_extension():
    st = _pad(mu=0.0, cls=FiniteStrainStepper)

    class Run:  # the RunSpec attributes the options read
        friction, max_newton_iterations, max_cutbacks = MU, 30, 6

    ctx = StepperContext.rigid_pair(st.source, st.material, st.target, st.driven, 0.5,
                                    solver="superlu")
    assert type(make_stepper("frictionless", ctx, Run())) is FiniteStrainFrictionalStepper
    Run.friction = 0.0
    assert type(make_stepper("frictionless", ctx, Run())) is FiniteStrainStepper


def test_neo_hookean_pad_pressed_slid_held_and_lifted_off_balances_its_energy():
    """The whole path of ``validation.friction_pad.run_pad_cycle`` (its energy balance
    r_d . du_d = dPsi + B - W_n + D per step, in its docstring): one sub-step each, gross
    sliding at 4 s, held inside the cone with the slide's force kept, lifted off, and the
    balance to 1e-6 (the check of ``tetcontact validate``)."""
    p = run_pad_cycle()
    assert (p.substeps == 1).all() and p.cutbacks == 0 and p.cone <= 1e-6
    ratio, f = p.ratio, p.force
    assert ratio[SLIDE] == pytest.approx(MU, rel=1e-4)  # gross sliding at 4 s
    for k in HOLD:  # held: inside the cone, the slide's force kept, every node sticks
        assert ratio[k] <= MU * (1 + 1e-6)
        assert f[k][0] == pytest.approx(f[SLIDE][0], rel=1e-4)
        assert p.stick_nodes[k] == p.contact_nodes[k] == 30 and p.dissipated[k] == 0.0
    assert 0.0 < f[10][2] < 0.5 * f[9][2]  # lifting unloads
    assert ratio[10] <= MU * (1 + 1e-6)
    assert p.contact_nodes[11] == p.contact_nodes[12] == 0 and not f[12].any()  # off
    dissipated = p.dissipated.sum()
    assert dissipated == pytest.approx(p.dissipation) and dissipated > 0.5
    # off the floor the pad is stress-free again: all of its stored energy came back
    assert abs(p.stored) <= 1e-12 * dissipated
    assert p.work == pytest.approx(p.stored + p.excess - p.normal + dissipated, rel=1e-6)
    assert p.balance_error <= 1e-6
    assert p.excess > 0.1 * p.work  # backward Euler's excess is no round-off here
    assert all(c.passed for c in pad_checks(p)), [c.detail for c in pad_checks(p)]


def test_at_small_loads_the_pad_is_the_small_strain_coulomb_result():
    """With every velocity scaled by 0.1 and 0.01, at the slide's end (4 s), the hold's
    end (5 s) and halfway through the lift (5.5 s): the finite-strain forces differ from
    the small-strain Coulomb ones by the geometric nonlinearity, in proportion to the
    load."""
    diff = []
    for scale in (0.1, 0.01):
        a, b = cycle_pad(scale), cycle_pad(scale, finite=False)
        worst = 0.0
        for k in range(11):
            fa, fb = a.advance().force, b.advance().force
            if k in (7, 9, 10):
                worst = max(worst, np.abs(fa - fb).max() / np.abs(fb).max())
            if k == 7:
                assert math.hypot(fb[0], fb[1]) / fb[2] == pytest.approx(MU, rel=1e-4)
        diff.append(worst)
    assert diff[1] < 1e-3
    assert diff[0] / diff[1] == pytest.approx(10.0, rel=0.1)  # linear in the load
