"""Coulomb friction at finite strain (stepping/finite_friction.py): a Neo-Hookean pad on a
rigid floor, pressed and slid into gross sliding by one velocity table per component."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetcontact.contact.target import RigidTarget
from tetcontact.materials import NeoHookean
from tetcontact.mesh.generate import generate_box
from tetcontact.model.motion import VelocityProfile
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.finite_friction import FiniteStrainFrictionalStepper
from tetcontact.stepping.finite_strain import FiniteStrainOptions, FiniteStrainStepper
from tetcontact.stepping.registry import make_stepper
from tetcontact.stepping.setup import Driven

L, H, MU = 0.02, 0.01, 0.3


def _pad(mu: float = MU, cls=FiniteStrainFrictionalStepper):
    """A pad L x L x H (tet4, 5 mm) on a rigid floor, its top pressed by 0.5 mm in 2 s,
    then moved along +x at 1 mm/s (dt = 0.5 s)."""
    src = generate_box((0.0, 0.0, 0.0), (L, L, H), size=0.005, order=1)
    tgt = generate_box((-0.02, -0.02, -0.03), (L + 0.03, L + 0.02, 0.0), size=0.01)
    top = src.node_groups["zmax"]
    dofs = (3 * top[:, None] + np.arange(3)).ravel()
    comp = dofs % 3
    press = VelocityProfile((0.0, 2.0, 2.0), (-2.5e-4, -2.5e-4, 0.0))
    slide = VelocityProfile((0.0, 2.0, 2.0), (0.0, 0.0, 1e-3))
    drv = Driven(dofs=dofs, velocity=np.zeros(dofs.size), profiles=(press, slide),
                 profile=np.where(comp == 2, 0, np.where(comp == 0, 1, -1)))
    ctx = StepperContext(SourceBody(src), NeoHookean(5e7, 0.3), RigidTarget(tgt), drv, 0.5,
                         solver="superlu")
    return cls(ctx, FiniteStrainOptions(friction=mu))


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

    ctx = StepperContext(st.source, st.material, st.target, st.driven, 0.5, solver="superlu")
    assert type(make_stepper("frictionless", ctx, Run())) is FiniteStrainFrictionalStepper
    Run.friction = 0.0
    assert type(make_stepper("frictionless", ctx, Run())) is FiniteStrainStepper
