"""Finite-strain frictionless contact (Neo-Hookean, Newton): homogeneous compression between
frictionless rigid plates against the closed forms, a rigid rotation without stress,
quadratic convergence, load-step control and the bitwise resume."""

from __future__ import annotations

import io

import numpy as np
import pytest
from scipy.optimize import brentq

from tetcontact.contact.target import RigidTarget
from tetcontact.errors import InputError, RunFailure
from tetcontact.fem.stress import element_strains, element_stresses
from tetcontact.materials import LinearElastic, NeoHookean
from tetcontact.mesh.generate import generate_box
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.finite_strain import FiniteStrainOptions, FiniteStrainStepper
from tetcontact.stepping.frictionless import FrictionlessStepper
from tetcontact.stepping.registry import get_formulation
from tetcontact.stepping.setup import Driven
from tetcontact.validation.finite_strain import compression_case as _compression

E, NU = 5.0e7, 0.3
MAT = NeoHookean(E, NU)
LAM, MU = MAT.lame()
L, H = 0.03, 0.02


def _driven(dofs, vel):
    dofs, vel = np.asarray(dofs, np.int64), np.asarray(vel, float)
    o = np.argsort(dofs)
    return Driven(dofs=dofs[o], velocity=vel[o])


def _stepper(src, tgt, driven, material=MAT, **opts):
    return FiniteStrainStepper(StepperContext.rigid_pair(SourceBody(src), material, tgt, driven,
                                                         1.0,
                                                         solver="superlu"),
                                                         FiniteStrainOptions(**opts))


def _lateral_stretch(la: float) -> float:
    """mu (lt^2 - 1) + lambda ln(la lt^2) = 0 (free lateral faces, zero lateral stress)."""
    return brentq(lambda lt: MU * (lt * lt - 1.0) + LAM * np.log(la * lt * lt), 0.5, 3.0)


@pytest.mark.parametrize(("order", "steps"), [(1, 5), (2, 2)])
def test_free_compression_to_half_height_matches_the_closed_form(order, steps):
    src, tgt, driven = _compression(order, False, steps)
    st = _stepper(src, tgt, driven)
    X = src.points
    for k in range(1, steps + 1):
        res = st.advance()
        la = 1.0 - 0.5 * k / steps
        lt = _lateral_stretch(la)
        P = MU * (la ** 2 - lt ** 2) / la  # nominal stress [Pa], compressive < 0
        assert res.force[2] / L ** 2 == pytest.approx(-P, rel=1e-8)
        assert np.abs(res.force[:2]).max() <= 1e-8 * abs(P) * L ** 2
        x = X + res.displacement
        assert np.abs(x[:, :2] - lt * X[:, :2]).max() <= 1e-8 * L
        assert np.abs(x[:, 2] - la * X[:, 2]).max() <= 1e-8 * H
        assert np.allclose(res.extra_cell_data["J"], la * lt * lt, rtol=1e-8)
        assert res.max_strain == pytest.approx(abs(np.log(la)), rel=1e-8)
    bottom = np.isclose(X[:, 2], 0.0)
    assert not res.contact[~bottom].any()
    if order == 1:  # (tet10: a uniform pressure loads no corner, which may be released)
        assert res.contact[bottom].all()
    # Cauchy von Mises of uniaxial stress: |sigma_zz| = |P| la / (la lt^2) ... = |P| / lt^2
    assert np.allclose(res.von_mises, abs(P) / lt ** 2, rtol=1e-7)


@pytest.mark.parametrize(("order", "steps"), [(1, 4), (2, 2)])
def test_confined_compression_matches_the_closed_form(order, steps):
    """The plate force on the top face (the driven DOFs' reactions f_int); the contact
    force misses the bottom rim, whose nodes are held by the side conditions."""
    src, tgt, driven = _compression(order, True, steps)
    st = _stepper(src, tgt, driven)
    top = src.node_groups["zmax"]
    for k in range(1, steps + 1):
        res = st.advance()
        la = 1.0 - 0.5 * k / steps
        P = (MU * (la ** 2 - 1.0) + LAM * np.log(la)) / la
        f = st.tl.internal_force(res.displacement.ravel())
        assert f[3 * top + 2].sum() / L ** 2 == pytest.approx(P, rel=1e-8)
        x = src.points + res.displacement
        assert np.abs(x[:, 2] - la * src.points[:, 2]).max() <= 1e-8 * H
        assert np.abs(res.displacement[:, :2]).max() <= 1e-8 * L


def test_newton_converges_quadratically_once_the_active_set_is_fixed():
    src, tgt, driven = _compression(1, False, 5)
    st = _stepper(src, tgt, driven)
    st.advance()
    st.advance()
    r = np.asarray(st.last_residuals)  # ||R_free|| [N] at each iterate of step 2
    print("residual norms [N]:", " ".join(f"{v:.3e}" for v in r))
    # r[0]: at the predictor (step 1's rate carried on: the prescribed increment reached)
    scale = MU * 0.007 ** 2  # [N]
    big = r[r > 1e-12 * scale]  # above the round-off floor
    assert big.size >= 3
    # quadratic: r_{k+1} = C r_k^2 with one C while r_k falls by orders of magnitude
    C = big[1:] / big[:-1] ** 2
    assert C.max() <= 3.0 * C.min(), C
    assert big[-1] <= 1e-6 * big[0]


def test_rigid_rotation_has_no_stress_unlike_small_strain():
    """Every boundary node driven to a 90-degree rotation about z in 10 steps (u_d = t v,
    linear in t: the intermediate states are homogeneous, non-rigid deformations)."""
    src = generate_box((0.0, 0.0, 0.0), (L, L, H), size=0.01, order=1)
    tgt = RigidTarget(generate_box((1.0, 1.0, 1.0), (1.1, 1.1, 1.1), size=0.05))
    body = SourceBody(src)
    X = src.points
    c = np.array([L / 2, L / 2, 0.0])
    Q = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    u_end = (X - c) @ Q.T + c - X
    s = body.surface_nodes
    dofs = (3 * s[:, None] + np.arange(3)).ravel()
    driven = _driven(dofs, (u_end[s] / 10.0).ravel())
    st = _stepper(src, tgt, driven)
    for _ in range(10):
        res = st.advance()
    assert np.abs(res.displacement - u_end).max() <= 1e-12 * L
    assert res.von_mises.max() <= 1e-10 * E
    assert np.abs(res.extra_cell_data["J"] - 1.0).max() <= 1e-12
    lin = FrictionlessStepper(StepperContext.rigid_pair(body, LinearElastic(E, NU), tgt, driven,
                                                        1.0,
                                                        solver="superlu"))
    for _ in range(10):
        lres = lin.advance()
    sig = element_stresses(element_strains(X, src.cells, lres.displacement.ravel()),
                           LinearElastic(E, NU))
    assert np.abs(sig).max() >= 0.5 * E  # eps = sym(Q - I): strains of -1 in x and y


def test_cutbacks_and_regrowth_are_recorded_and_bounded():
    src, tgt, driven = _compression(1, False, 1, la_end=0.5)
    st = _stepper(src, tgt, driven, max_newton_iterations=4)
    res = st.advance()
    ctrl = res.step_control
    assert ctrl["cutbacks"] >= 1 and len(ctrl["newton_iterations"]) == res.substeps >= 2
    assert res.time == 1.0
    lt = _lateral_stretch(0.5)
    assert res.force[2] / L ** 2 == pytest.approx(-MU * (0.25 - lt ** 2) / 0.5, rel=1e-8)
    st2 = _stepper(src, tgt, driven, max_newton_iterations=4, max_cutbacks=1)
    with pytest.raises(RunFailure, match="could not be completed.*run.max_cutbacks"):
        st2.advance()


def test_resume_from_the_saved_state_is_bitwise():
    src, tgt, driven = _compression(1, False, 4)
    a = _stepper(src, tgt, driven)
    a.advance()
    saved = a.state()
    ra = a.advance()
    b = _stepper(src, tgt, driven)
    buf = io.BytesIO()  # through the .npz, as the run saves it
    np.savez(buf, **saved.to_arrays())
    buf.seek(0)
    b.load_state(type(saved).from_arrays(dict(np.load(buf))))
    rb = b.advance()
    assert np.array_equal(ra.displacement, rb.displacement)
    assert np.array_equal(ra.contact_force, rb.contact_force)
    assert a.state().counters == b.state().counters


def test_the_material_picks_the_stepper_and_paper_refuses_neo_hookean():
    f = get_formulation("frictionless")
    assert f.for_material(True) is f
    assert f.for_material(False, "neo-hookean").stepper_class() is FiniteStrainStepper
    with pytest.raises(InputError, match="formulation 'paper' takes linear-elastic materials "
                                         "only.*'frictionless'"):
        get_formulation("paper").for_material(False, "neo-hookean")


def test_small_load_hertz_force_equals_the_small_strain_one():
    """A hemisphere (R = 20 mm, refined to 0.4 mm at the pole) pressed 0.04 mm onto a
    rigid plane: the Neo-Hookean force within 0.5 % of the small-strain frictionless force
    on the same mesh (the one validated against Hertz, docs/validation.md); the largest
    strain there is ~2.5 % (at the elements under the first contact nodes)."""
    from tetcontact.mesh.generate import Refinement, generate_hemisphere

    R, d = 0.02, 4e-5
    src = generate_hemisphere((0.0, 0.0, R), R, (0.0, 0.0, -1.0), size=0.004,
                              refine=Refinement((0.0, 0.0, 0.0), 0.003, 0.0004))
    tgt = RigidTarget(generate_box((-0.03, -0.03, -0.01), (0.03, 0.03, 0.0), size=0.01))
    flat = src.node_groups["flat"]
    driven = _driven((3 * flat[:, None] + np.arange(3)).ravel(),
                     np.tile([0.0, 0.0, -d], flat.size))
    body = SourceBody(src)
    lin = FrictionlessStepper(StepperContext.rigid_pair(body, LinearElastic(1e7, NU), tgt, driven,
                                                        1.0,
                                                        solver="amg")).advance()
    nh = FiniteStrainStepper(StepperContext.rigid_pair(body, NeoHookean(1e7, NU), tgt, driven, 1.0,
                                                       solver="amg")).advance()
    assert lin.contact.sum() >= 15 and np.array_equal(lin.contact, nh.contact)
    assert nh.force[2] == pytest.approx(lin.force[2], rel=5e-3)
    assert nh.max_strain < 0.05


def _lateral_stretch_of(material: NeoHookean, la: float) -> float:
    """Zero lateral stress of W = mu/2 (I1 - 3) - mu ln J + lambda/2 (ln J)^2 at
    F = diag(lt, lt, la): P_xx = mu (lt - 1/lt) + lambda ln(la lt^2) / lt = 0."""
    lam, mu = material.lame()
    return brentq(lambda lt: mu * (lt * lt - 1.0) + lam * np.log(la * lt * lt), 0.5, 3.0)


@pytest.mark.parametrize(("order", "steps"), [(1, 6), (1, 12), (2, 3),
                                             pytest.param(2, 6, marks=pytest.mark.slow)])
def test_compression_to_half_height_with_cg_at_nu_045_matches_the_closed_form(order, steps):
    """nu = 0.45 with the AMG-preconditioned CG backend (``auto`` above 1000 nodes): the
    tangent loses definiteness on the way (tet4 at a predictor near 25 % strain, tet10
    at la = 0.5, where the homogeneous state is a saddle of the discrete energy), CG
    breaks down and the correction is solved by LU; the contact force and the lateral
    stretch follow the closed form at every step."""
    mat = NeoHookean(E, 0.45)
    lam, mu = mat.lame()
    src, tgt, driven = _compression(order, False, steps)
    st = FiniteStrainStepper(StepperContext.rigid_pair(SourceBody(src), mat, tgt, driven, 1.0,
                                                       solver="amg"), FiniteStrainOptions())
    X = src.points
    for k in range(1, steps + 1):
        res = st.advance()
        la = 1.0 - 0.5 * k / steps
        lt = _lateral_stretch_of(mat, la)
        P = mu * (la ** 2 - lt ** 2) / la  # nominal stress [Pa], compressive < 0
        assert res.force[2] / L ** 2 == pytest.approx(-P, rel=1e-6)
        x = X + res.displacement
        # the lateral stretch of every node, measured from the pinned corner (0, 0)
        assert np.abs(x[:, :2] - lt * X[:, :2]).max() <= 1e-6 * lt * L
        assert np.abs(x[:, 2] - la * X[:, 2]).max() <= 1e-6 * H
    if order == 2:  # la = 0.5 is a saddle of the tet10 block: CG cannot solve there
        assert st.indefinite_solves > 0
