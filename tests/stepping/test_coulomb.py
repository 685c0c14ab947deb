"""Coulomb friction on the frictionless active set (stepping/coulomb.py): a block pressed
onto a rigid plane and pushed sideways, on a flat and on an inclined plane; mu = 0 is the
frictionless path bit for bit; the tangential history resumes bitwise."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from tetcontact.contact.target import RigidTarget
from tetcontact.fem.material import Material
from tetcontact.mesh.generate import generate_box
from tetcontact.mesh.transform import rotate, rotation_matrix
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.coulomb import FrictionalStepper
from tetcontact.stepping.frictionless import FrictionlessOptions, FrictionlessStepper
from tetcontact.stepping.setup import Driven

E = 5.0e7
L, H, DELTA = 0.03, 0.02, 1.0e-4


def _block(push: float, mu: float, nu: float = 0.0, angle: float = 0.0, size: float = 0.007):
    """A block L x L x H on a rigid plate, its top face moved by ``-DELTA`` along the plate's
    normal and by ``push`` [m] along the plate's x axis (per unit time, dt = 1 s), the
    whole scene turned by ``angle`` [deg] about -y (the plate rises towards +x)."""
    src = generate_box((0.0, 0.0, 0.0), (L, L, H), size=size, order=1)
    tgt = generate_box((-0.01, -0.01, -0.01), (L + 0.01, L + 0.01, 0.0), size=0.01)
    rot = rotation_matrix((0.0, -1.0, 0.0), angle)
    if angle:
        src, tgt = rotate(src, (0.0, -1.0, 0.0), angle), rotate(tgt, (0.0, -1.0, 0.0), angle)
    top = src.node_groups["zmax"]
    motion = rot @ np.array([push, 0.0, -DELTA])
    dofs = (3 * top[:, None] + np.arange(3)).ravel()
    vel = np.tile(motion, top.size)
    ctx = StepperContext.rigid_pair(SourceBody(src), Material(E, nu), RigidTarget(tgt),
                                    Driven(dofs=dofs, velocity=vel), 1.0)
    return FrictionalStepper(ctx, FrictionlessOptions(friction=mu)), rot


def _coulomb_residual(st: FrictionlessStepper) -> tuple[float, float]:
    """(largest |f_i| / (mu lambda_i) - 1 over the active nodes, the same over the slip
    nodes as |.|)."""
    a = st.active
    ft = np.linalg.norm(st.fric.tangential[a], axis=1)
    g = st.mu * st.lam[a]
    slip = ~st.fric.stick[a]
    return float((ft / g - 1.0).max()), float(np.abs(ft[slip] / g[slip] - 1.0).max(initial=0))


def test_no_gross_sliding_below_the_friction_limit():
    st, _ = _block(1e-6, 0.3)
    res = st.advance()
    ratio = math.hypot(res.force[0], res.force[1]) / res.force[2]
    assert 0.0 < ratio < 0.3 * 0.5  # well below mu: the block sticks
    assert st.fric.stick[st.active].all() and res.contact_nodes > 0
    assert st.fric.slip.max() == 0.0
    assert _coulomb_residual(st)[0] <= 0.0  # inside the cone at every node
    extra = res.extra_point_data
    assert extra["stick"].sum() == res.contact_nodes and extra["slip"].max() == 0.0
    # the traction integrates to the force (tet4: each node's share of the area)
    assert extra["contact_traction"].shape == (st.n, 3)


def test_gross_sliding_force_ratio_is_mu():
    st, _ = _block(1e-3, 0.3)
    res = st.advance()
    assert not st.fric.stick[st.active].any()  # every contact node slides
    assert math.hypot(res.force[0], res.force[1]) / res.force[2] == pytest.approx(0.3, rel=1e-6)
    assert res.force[0] < 0.0  # the plate holds the block back (push along +x)
    worst_cone, worst_slip = _coulomb_residual(st)
    assert worst_cone <= 1e-6 and worst_slip <= 1e-6
    summary = st.friction_summary()
    assert summary["slip_nodes"] == res.contact_nodes and summary["stick_nodes"] == 0
    assert summary["outer_iterations"][0] >= 2 and summary["dissipation"] > 0.0


def test_partial_slip_obeys_the_cone_at_every_node():
    st, _ = _block(1e-5, 0.3, nu=0.3)  # Poisson expansion: the rim slides, the centre sticks
    st.advance()
    stick = st.fric.stick[st.active]
    assert stick.any() and not stick.all()
    worst_cone, worst_slip = _coulomb_residual(st)
    assert worst_cone <= 1e-6 and worst_slip <= 1e-6


def test_incline_force_ratio():
    """Pushed up an incline tan(alpha) = 0.1 with mu = 0.3 at gross sliding: the force of
    the plate on the block has |F_x| / F_z = (tan a + mu) / (1 - mu tan a) = 0.412371."""
    alpha = math.degrees(math.atan(0.1))
    st, rot = _block(1e-3, 0.3, angle=alpha)
    res = st.advance()
    assert rot[0, 2] < 0.0  # the plate's normal leans towards -x: +x pushes up the slope
    ref = (0.1 + 0.3) / (1 - 0.3 * 0.1)
    assert ref == pytest.approx(0.412371, abs=5e-7)
    assert abs(res.force[0]) / res.force[2] == pytest.approx(ref, rel=1e-3)


def test_mu_zero_is_the_frictionless_path_bit_for_bit():
    a, _ = _block(1e-5, 0.0, nu=0.3)
    ctx = StepperContext.rigid_pair(a.source, a.material, a.target, a.driven, 1.0)
    b = FrictionlessStepper(ctx)  # default options: no friction key at all
    for _ in range(2):
        ra, rb = a.advance(), b.advance()
        assert np.array_equal(a.u, b.u) and np.array_equal(ra.force, rb.force)
        assert set(ra.extra_point_data) == {"contact_pressure", "gap"}
    assert a.fric is None and a.friction_summary() is None
    assert set(a.state().arrays) == set(b.state().arrays)


def test_friction_resume_is_bitwise():
    a, _ = _block(2e-5, 0.3, nu=0.3)
    a.advance()
    saved = copy.deepcopy(a.state())
    assert {"friction_anchor", "friction_stick", "friction_slip"} <= set(saved.arrays)
    ra = a.advance()
    b, _ = _block(2e-5, 0.3, nu=0.3)
    b.load_state(saved)
    b.reset_solver_state()
    rb = b.advance()
    assert np.array_equal(a.u, b.u) and np.array_equal(ra.force, rb.force)
    assert np.array_equal(a.fric.slip, b.fric.slip)
    assert a.friction_summary() == b.friction_summary()
    # a frictional stepper refuses a frictionless state (it has no tangential history)
    c, _ = _block(2e-5, 0.0, nu=0.3)
    b2, _ = _block(2e-5, 0.3, nu=0.3)
    with pytest.raises(ValueError, match="friction_anchor"):
        b2.load_state(copy.deepcopy(c.state()))


def _cycle_stepper(nu: float = 0.3):
    """The block of ``_block``, pressed by DELTA in 5 s, then its top moved along +x by
    3e-5 m and back (s 5-8 and 8-11), the press held: velocity tables."""
    from tetcontact.model.motion import VelocityProfile

    st, _ = _block(0.0, 0.3, nu=nu)
    d = st.driven
    press = VelocityProfile((0.0, 5.0, 5.0), (-DELTA / 5, -DELTA / 5, 0.0))
    push = VelocityProfile((0.0, 5.0, 5.0, 8.0, 8.0, 11.0, 11.0),
                           (0.0, 0.0, 1e-5, 1e-5, -1e-5, -1e-5, 0.0))
    comp = d.dofs % 3
    profile = np.where(comp == 2, 0, np.where(comp == 0, 1, -1))
    st.driven = Driven(dofs=d.dofs, velocity=np.zeros(d.dofs.size), profiles=(press, push),
                       profile=profile)
    return st


def test_closed_load_cycle_dissipates_what_the_slip_does():
    """Backward-Euler energy balance of each step, from the driven reactions only:
    r_d . du_d = dE + du K du / 2 + W_normal + D, with D the frictional dissipation;
    over the cycle D >= 0 and D = sum mu lambda_i |s_i| (what the stepper sums)."""
    st = _cycle_stepper()
    d = st.driven.dofs
    for _ in range(5):
        st.advance()
    assert np.allclose(st.u[d[d % 3 == 2]], -DELTA, rtol=1e-12)  # pressed
    d0 = st.fric.dissipation
    balance = 0.0
    for _k in range(6):
        u0 = st.u.copy()
        st.advance()
        du = st.u - u0
        r = st.K @ st.u
        e_bw = du @ (st.K @ (0.5 * (st.u + u0))) + 0.5 * du @ (st.K @ du)  # = r . du
        w_n = float((st.lam[st.active] * np.einsum(
            "ij,ij->i", st.normal[st.active], du.reshape(-1, 3)[st.active])).sum())
        balance += r[d] @ du[d] - e_bw + w_n  # minus the contact forces' work: D
    assert np.allclose(st.u[d[d % 3 == 0]], 0.0, atol=1e-15)  # back where it was pushed from
    dissipated = st.fric.dissipation - d0
    assert dissipated > 0.0 and st.fric.slip.max() > 0.0
    assert balance == pytest.approx(dissipated, rel=1e-6)
    assert st.friction_summary()["outer_iterations"].__len__() == 11


def test_a_sliding_node_starts_the_next_step_at_its_last_spring():
    """A node that slipped in a step starts the next at g / |s| of that step (saved with the
    state), not at the cap; a state saved without it resumes with every node at the cap."""
    st, _ = _block(1e-3, 0.3)
    st.advance()
    fr = st.fric
    slipping = st.active & ~fr.stick
    assert slipping.any()
    assert fr.spring.shape == (st.n,)
    assert (fr.spring[slipping] > 0.0).all() and (fr.spring[~slipping] == 0.0).all()
    # g / |s|: the bound over the slip of the step (the first: the slip is the whole slip)
    np.testing.assert_allclose(fr.spring[slipping],
                               st.mu * st.lam[slipping] / fr.slip[slipping], rtol=1e-6)
    k_cap = np.full(st.n, 7.0)
    start = fr.initial_springs(k_cap)
    assert np.array_equal(start[slipping], fr.spring[slipping])
    assert (start[~slipping] == 7.0).all()
    assert (fr.initial_springs(k_cap, loaded=True) == 7.0).all()
    saved = copy.deepcopy(st.state())
    assert np.array_equal(saved.arrays["friction_spring"], fr.spring)
    del saved.arrays["friction_spring"]  # a state of the version before
    b, _ = _block(1e-3, 0.3)
    b.load_state(saved)
    assert (b.fric.spring == 0.0).all()
    assert (b.fric.initial_springs(k_cap) == 7.0).all()
