"""Frictionless active set: contact patch test, release, Signorini conditions, resume, tet10."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from tetcontact.contact.target import RigidTarget
from tetcontact.fem.material import Material
from tetcontact.fem.stress import element_strains, element_stresses
from tetcontact.fem.surface import nodal_pressure, tributary_areas
from tetcontact.mesh.generate import generate_box
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.frictionless import FrictionlessStepper
from tetcontact.stepping.setup import Driven

E, NU = 5.0e7, 0.3
L, H, DELTA = 0.03, 0.02, 1.0e-4


def _block(order: int, size: float = 0.007):
    """Block on a rigid box, top face driven down by DELTA per step (normal only).

    Pins: corner A (0, 0, H) in x and y, corner B (L, 0, H) in y. They remove exactly the
    three rigid motions the frictionless contact leaves free (x, y translation, rotation
    about z), so they carry no force and the exact solution is the free uniaxial one.
    """
    src = generate_box((0.0, 0.0, 0.0), (L, L, H), size=size, order=order)
    tgt = RigidTarget(generate_box((-0.01, -0.01, -0.01), (L + 0.01, L + 0.01, 0.0), size=0.01))
    X = src.points
    top = src.node_groups["zmax"]
    a = int(np.flatnonzero(np.linalg.norm(X - [0.0, 0.0, H], axis=1) < 1e-12)[0])
    b = int(np.flatnonzero(np.linalg.norm(X - [L, 0.0, H], axis=1) < 1e-12)[0])
    dofs = np.r_[3 * top + 2, 3 * a, 3 * a + 1, 3 * b + 1]
    vel = np.r_[np.full(top.size, -DELTA), 0.0, 0.0, 0.0]
    o = np.argsort(dofs)
    return src, tgt, Driven(dofs=dofs[o], velocity=vel[o])


@pytest.mark.parametrize("order", [1, 2])
def test_contact_patch_test_uniform_stress(order):
    src, tgt, driven = _block(order)
    st = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), Material(E, NU), tgt,
                                                       driven, 1.0))
    res = st.advance()
    s = element_stresses(element_strains(src.points, src.cells, st.u), Material(E, NU))
    ref = E * DELTA / H
    assert np.abs(s[:, 2] + ref).max() <= 1e-8 * ref  # sigma_zz = -E delta / H
    assert np.abs(s[:, [0, 1, 3, 4, 5]]).max() <= 1e-8 * ref  # free lateral expansion
    assert res.force == pytest.approx([0.0, 0.0, ref * L * L], rel=1e-8, abs=1e-8 * ref * L * L)
    bottom = src.node_groups["zmin"]
    assert res.contact[bottom].all() and res.contact.sum() == bottom.size
    p = res.extra_point_data["contact_pressure"]
    assert np.allclose(p[bottom], ref, rtol=1e-8)
    # area of the deformed contact face: free Poisson expansion
    assert res.contact_area == pytest.approx((L * (1 + NU * DELTA / H)) ** 2, rel=1e-10)
    assert res.max_penetration <= 1e-6 * st.h
    assert np.nanmax(np.abs(res.extra_point_data["gap"][bottom])) <= 1e-12


def test_release_when_motion_reverses():
    src, tgt, driven = _block(1)
    st = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), Material(E, NU), tgt,
                                                       driven, 1.0))
    assert st.advance().contact_nodes > 0
    # the top now rises: u_top(t = 2 s) = +DELTA, the block lifts off
    st.driven = Driven(dofs=driven.dofs, velocity=-0.5 * driven.velocity)
    res = st.advance()
    assert res.contact_nodes == 0
    assert np.allclose(res.force, 0.0)
    assert res.iterations >= 2  # the pressed set was tried, then released


def test_resume_is_bitwise():
    src, tgt, driven = _block(1)
    a = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), Material(E, NU), tgt,
                                                      driven, 1.0))
    a.advance()
    saved = copy.deepcopy(a.state())
    ra = a.advance()
    b = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), Material(E, NU), tgt,
                                                      driven, 1.0))
    b.load_state(saved)
    rb = b.advance()
    assert np.array_equal(ra.points, rb.points)
    assert np.array_equal(ra.contact_force, rb.contact_force)
    assert (a.step, a.contact_iterations_total) == (b.step, b.contact_iterations_total)


def test_tri6_tributary_areas_zero_at_corners():
    # one flat tri6: corners integrate to 0, mid-edge nodes to a third of the area each
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.5, 0, 0], [0.5, 0.5, 0], [0, 0.5, 0.0]])
    A = tributary_areas(pts, np.array([[0, 1, 2, 3, 4, 5]]))
    assert np.allclose(A, [0, 0, 0, 1 / 6, 1 / 6, 1 / 6], atol=1e-14)
    # uniform pressure 2 Pa: consistent loads 2 A_i -> pressure 2 everywhere after recovery
    p = nodal_pressure(2.0 * A, A, np.array([[0, 1, 2, 3, 4, 5]]))
    assert np.allclose(p, 2.0)


def test_frozen_and_relaxed_counts_reported():
    # a flat contact settles exactly: nothing frozen by the ping-pong guard, no relaxed
    # acceptance; the counters exist on the stepper and the total survives a resume
    src, tgt, driven = _block(1)
    st = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), Material(E, NU), tgt,
                                                       driven, 1.0))
    st.advance()
    assert (st.frozen, st.frozen_total, st.relaxed, st.relaxed_total) == (0, 0, False, 0)
    assert st.state().counters["frozen_total"] == st.frozen_total


def test_ping_pong_guard_freezes_nodes_and_the_step_still_converges(monkeypatch):
    from tetcontact.stepping import active_set
    from tetcontact.validation.hertz import HertzCase, run_hertz

    case = HertzCase("plane", 2, 0.3, fine=0.004, coarse=0.015, zone=0.014)
    monkeypatch.setattr(active_set, "MAX_FLIPS", 1)  # every change freezes the node
    r = run_hertz(case, (1e-3,), compliance=False)
    assert r.frozen > 0 and r.force[0] > 0 and r.penetration <= 1e-6 * r.h
