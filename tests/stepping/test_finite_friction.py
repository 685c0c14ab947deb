"""Coulomb friction at finite strain (stepping/finite_friction.py): a Neo-Hookean pad on a
rigid floor, pressed and slid into gross sliding by one velocity table per component;
pressed, slid, held and lifted off, with its energy balance; at small loads the
small-strain Coulomb result."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetcontact.contact.target import RigidTarget
from tetcontact.fem.material import Material
from tetcontact.materials import NeoHookean
from tetcontact.mesh.generate import generate_box
from tetcontact.model.motion import VelocityProfile
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.coulomb import FrictionalStepper
from tetcontact.stepping.finite_friction import FiniteStrainFrictionalStepper
from tetcontact.stepping.finite_strain import FiniteStrainOptions, FiniteStrainStepper
from tetcontact.stepping.frictionless import FrictionlessOptions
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
    ctx = StepperContext.rigid_pair(SourceBody(src), NeoHookean(5e7, 0.3), RigidTarget(tgt), drv,
                                    0.5,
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

    ctx = StepperContext.rigid_pair(st.source, st.material, st.target, st.driven, 0.5,
                                    solver="superlu")
    assert type(make_stepper("frictionless", ctx, Run())) is FiniteStrainFrictionalStepper
    Run.friction = 0.0
    assert type(make_stepper("frictionless", ctx, Run())) is FiniteStrainStepper


def _cycle_pad(scale: float = 1.0, finite: bool = True):
    """The pad of ``_pad`` on the whole load path, one velocity table per component, all
    velocities times ``scale``: pressed by 0.5 mm in 2 s, moved along +x at 1 mm/s for
    2 s (gross sliding), held for 1 s, lifted at 0.6 mm/s (off the floor at 5.83 s);
    Neo-Hookean (``finite``) or the small-strain Coulomb stepper of the same E, nu."""
    src = generate_box((0.0, 0.0, 0.0), (L, L, H), size=0.005, order=1)
    tgt = generate_box((-0.02, -0.02, -0.03), (L + 0.03, L + 0.02, 0.0), size=0.01)
    top = src.node_groups["zmax"]
    dofs = (3 * top[:, None] + np.arange(3)).ravel()
    comp = dofs % 3
    press = VelocityProfile((0.0, 2.0, 2.0, 5.0, 5.0),
                            tuple(scale * v for v in (-2.5e-4, -2.5e-4, 0.0, 0.0, 6e-4)))
    slide = VelocityProfile((0.0, 2.0, 2.0, 4.0, 4.0),
                            tuple(scale * v for v in (0.0, 0.0, 1e-3, 1e-3, 0.0)))
    drv = Driven(dofs=dofs, velocity=np.zeros(dofs.size), profiles=(press, slide),
                 profile=np.where(comp == 2, 0, np.where(comp == 0, 1, -1)))
    if finite:
        ctx = StepperContext.rigid_pair(SourceBody(src), NeoHookean(5e7, 0.3), RigidTarget(tgt),
                                        drv,
                                        0.5, solver="superlu")
        return FiniteStrainFrictionalStepper(ctx, FiniteStrainOptions(friction=MU))
    ctx = StepperContext.rigid_pair(SourceBody(src), Material(5e7, 0.3), RigidTarget(tgt), drv, 0.5,
                                    solver="superlu")
    return FrictionalStepper(ctx, FrictionlessOptions(friction=MU))


def _stored_energy(st, u: np.ndarray) -> float:
    """The Neo-Hookean W integrated over the reference volume [J] at ``u`` [m]."""
    F = st.tl.deformation_gradients(u)
    return float((st.material.energy(F) * st.tl.weights).sum())


def _internal_work(st, u0: np.ndarray, du: np.ndarray) -> float:
    """The work [J] of f_int along the straight path u0 + s du, s in [0, 1] (8-point
    Gauss-Legendre)."""
    s, w = np.polynomial.legendre.leggauss(8)
    return float(sum(0.5 * wk * (st.tl.internal_force(u0 + 0.5 * (1 + sk) * du) @ du)
                     for sk, wk in zip(s, w, strict=True)))


def test_neo_hookean_pad_pressed_slid_held_and_lifted_off_balances_its_energy():
    """Per step (one sub-step each, backward Euler), from the driven reactions r_d = the
    driven rows of f_int(u_{k+1}):

        r_d . du_d = dPsi + B - W_n + D,

    dPsi the change of the integrated W, B = f_int(u_{k+1}) . du - (the work of f_int along
    the step) the backward-Euler excess (at small strain du K du / 2), W_n the normal
    contact forces' work and D the stepper's sum g_i |s_i| over its slip nodes."""
    st = _cycle_pad()
    d = st.driven.dofs
    rows, D = [], []
    work = stored = excess = normal = 0.0
    for _ in range(13):
        u0, d0 = st.state_.u.copy(), st.fric.dissipation
        res = st.advance()
        assert st.last_newton.__len__() == 1 and st.last_cutbacks == 0
        assert res.certificate.cone <= 1e-6
        u1 = st.state_.u
        du = u1 - u0
        f1 = st.tl.internal_force(u1)
        a = st.state_.active
        work += f1[d] @ du[d]
        stored += _stored_energy(st, u1) - _stored_energy(st, u0)
        excess += f1 @ du - _internal_work(st, u0, du)
        normal += float((st.state_.lam[a] * np.einsum(
            "ij,ij->i", st.state_.normal[a], du.reshape(-1, 3)[a])).sum())
        D.append(st.fric.dissipation - d0)
        rows.append((res.force.copy(), res.contact_nodes, int((st.fric.stick & a).sum())))
    ratio = [math.hypot(f[0], f[1]) / f[2] if f[2] else 0.0 for f, _, _ in rows]
    assert ratio[7] == pytest.approx(MU, rel=1e-4)  # gross sliding at 4 s
    for k in (8, 9):  # held: inside the cone, the slide's force kept, every node sticks
        assert ratio[k] <= MU * (1 + 1e-6)
        assert rows[k][0][0] == pytest.approx(rows[7][0][0], rel=1e-4)
        assert rows[k][2] == rows[k][1] == 30 and D[k] == 0.0
    assert 0.0 < rows[10][0][2] < 0.5 * rows[9][0][2]  # lifting unloads
    assert ratio[10] <= MU * (1 + 1e-6)
    assert rows[11][1] == rows[12][1] == 0 and not rows[12][0].any()  # off the floor
    dissipated = sum(D)
    assert dissipated == pytest.approx(st.fric.dissipation) and dissipated > 0.5
    # off the floor the pad is stress-free again: all of its stored energy came back
    assert abs(stored) <= 1e-12 * dissipated
    assert work == pytest.approx(stored + excess - normal + dissipated, rel=1e-6)
    assert excess > 0.1 * work  # backward Euler's excess is no round-off here


def test_at_small_loads_the_pad_is_the_small_strain_coulomb_result():
    """With every velocity scaled by 0.1 and 0.01, at the slide's end (4 s), the hold's
    end (5 s) and halfway through the lift (5.5 s): the finite-strain forces differ from
    the small-strain Coulomb ones by the geometric nonlinearity, in proportion to the
    load."""
    diff = []
    for scale in (0.1, 0.01):
        a, b = _cycle_pad(scale), _cycle_pad(scale, finite=False)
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
