"""Surface loads ([[bodies.load]]) in the steppers: a block pressed onto a rigid floor by a
pressure on its top (homogeneous stress, closed forms), a traction table in time, and a
Neo-Hookean block under a follower pressure against uniaxial compression."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from tetcontact.contact.target import RigidTarget
from tetcontact.fem.loads import surface_pressure_forces, surface_traction_forces
from tetcontact.fem.material import Material
from tetcontact.fem.stress import element_strains, element_stresses
from tetcontact.materials.neo_hookean import NeoHookean
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.mesh.generate import generate_box
from tetcontact.model import BodyLoad, LoadTable, SurfaceLoad
from tetcontact.model.load import PRESSURE, TRACTION
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.coulomb import FrictionalStepper
from tetcontact.stepping.finite_strain import FiniteStrainStepper
from tetcontact.stepping.frictionless import FrictionlessOptions, FrictionlessStepper
from tetcontact.stepping.paper import PaperStepper
from tetcontact.stepping.setup import Driven

E, NU = 5.0e7, 0.3
L, H = 0.03, 0.02
P = 2.0e5  # [Pa]


def _top_faces(mesh):
    faces = compute_boundary(mesh).faces
    return faces[np.all(np.abs(mesh.points[faces][:, :, 2] - H) < 1e-12, axis=1)]


def _load(mesh, kind, values):
    faces = _top_faces(mesh)
    if kind == PRESSURE:
        unit = surface_pressure_forces(mesh.points, faces, 1.0)[None, :]
    else:
        unit = np.stack([surface_traction_forces(mesh.points, faces, e) for e in np.eye(3)])
    return BodyLoad((SurfaceLoad("source.load[0]", kind, faces, values, unit),))


def _pins(X, bottom_roller=False):
    """Corner A (0, 0, H) held in x and y, corner B (L, 0, H) in y: the three rigid
    motions a frictionless floor leaves free, with no force in the exact solution;
    ``bottom_roller``: the bottom also held in z (no contact needed)."""
    a = int(np.flatnonzero(np.linalg.norm(X - [0.0, 0.0, H], axis=1) < 1e-12)[0])
    b = int(np.flatnonzero(np.linalg.norm(X - [L, 0.0, H], axis=1) < 1e-12)[0])
    dofs = [3 * a, 3 * a + 1, 3 * b + 1]
    if bottom_roller:
        dofs += list(3 * np.flatnonzero(np.abs(X[:, 2]) < 1e-12) + 2)
    dofs = np.sort(np.array(dofs, dtype=np.int64))
    return Driven(dofs=dofs, velocity=np.zeros(dofs.size))


def _block(order, size=0.01, floor=0.0):
    src = generate_box((0.0, 0.0, 0.0), (L, L, H), size=size, order=order)
    tgt = RigidTarget(generate_box((-0.01, -0.01, floor - 0.02), (L + 0.01, L + 0.01, floor),
                                   size=0.01))
    return src, tgt


def _check_uniaxial(src, u, p, rel=1e-8):
    """sigma_zz = -p, the other components 0; u = (nu p x / E, nu p y / E, -p z / E)."""
    s = element_stresses(element_strains(src.points, src.cells, u), Material(E, NU))
    assert np.abs(s[:, 2] + p).max() <= rel * p
    assert np.abs(s[:, [0, 1, 3, 4, 5]]).max() <= rel * p
    X = src.points
    ref = np.stack([NU * p * X[:, 0] / E, NU * p * X[:, 1] / E, -p * X[:, 2] / E], axis=1)
    assert np.abs(u.reshape(-1, 3) - ref).max() <= rel * p * H / E


@pytest.mark.parametrize("order", [1, 2])
def test_pressure_on_a_block_on_a_frictionless_floor(order):
    src, tgt = _block(order)
    st = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), Material(E, NU), tgt,
                                                       _pins(src.points), 1.0,
                                                       load=_load(src, PRESSURE, (P,))))
    res = st.advance()
    _check_uniaxial(src, st.u, P)
    # the floor carries the whole load: p A
    assert res.force == pytest.approx([0.0, 0.0, P * L * L], rel=1e-8, abs=1e-8 * P * L * L)
    assert res.certificate.residual <= 1e-8


def test_pressure_with_coulomb_friction_on_the_floor():
    src, tgt = _block(1)
    st = FrictionalStepper(StepperContext.rigid_pair(SourceBody(src), Material(E, NU), tgt,
                                                     _pins(src.points), 1.0,
                                                     load=_load(src, PRESSURE, (P,))),
                           FrictionlessOptions(friction=0.3))
    res = st.advance()
    assert res.force[2] == pytest.approx(P * L * L, rel=1e-8)


def test_pressure_in_the_paper_scheme_with_a_bottom_roller():
    src, tgt = _block(1, floor=-0.005)  # the floor out of reach: the roller holds it
    st = PaperStepper(StepperContext.rigid_pair(SourceBody(src), Material(E, NU), tgt,
                                                _pins(src.points, bottom_roller=True), 1.0,
                                                translation=None,
                                                load=_load(src, PRESSURE, ((LoadTable((0.0, 2.0),
                                                                                      (0.0,
                                                2 * P))),))))
    st.advance()  # t = 1 s: p = P
    _check_uniaxial(src, (st.x - src.points).ravel(), P)


def test_traction_table_in_time():
    src, tgt = _block(1)
    table = LoadTable((0.0, 2.0, 3.0), (0.0, -2 * P, -P))  # t_z [Pa]: linear, not integrated
    st = FrictionlessStepper(StepperContext.rigid_pair(SourceBody(src), Material(E, NU), tgt,
                                                       _pins(src.points), 1.0,
                                                       load=_load(src, TRACTION, (0.0, 0.0,
                                                       table))))
    for t, p in ((1.0, P), (2.0, 2 * P), (3.0, P), (4.0, P)):
        res = st.advance()
        assert st.time == t
        _check_uniaxial(src, st.u, p)
        assert res.force[2] == pytest.approx(p * L * L, rel=1e-8)


def _uniaxial_neo_hookean(mu, lam, p):
    """Stretches (axial l1, lateral l2) of a Neo-Hookean bar under the Cauchy stress
    sigma_zz = -p on its deformed faces, free laterally (sigma_xx = sigma_yy = 0):
    sigma = (mu (b - I) + lambda ln J I) / J, J = l1 l2^2."""
    def lateral(l2, l1):  # sigma_xx J = mu (l2^2 - 1) + lambda ln J
        return mu * (l2 * l2 - 1.0) + lam * np.log(l1 * l2 * l2)

    def axial(l1):
        l2 = brentq(lateral, 0.5, 2.0, args=(l1,), xtol=1e-15, rtol=1e-15)
        return (mu * (l1 * l1 - 1.0) + lam * np.log(l1 * l2 * l2)) / (l1 * l2 * l2) + p

    l1 = brentq(axial, 0.3, 1.0, xtol=1e-15, rtol=1e-15)
    return l1, brentq(lateral, 0.5, 2.0, args=(l1,), xtol=1e-15, rtol=1e-15)


@pytest.mark.parametrize("order", [1, 2])
def test_neo_hookean_block_under_a_follower_pressure(order):
    E_r, nu_r = 1.0e6, 0.3
    mat = NeoHookean(E_r, nu_r)
    lam_, mu = mat.lame()
    p = 0.3 * E_r  # a large compression (about 25 %)
    src, tgt = _block(order)
    st = FiniteStrainStepper(StepperContext.rigid_pair(
        SourceBody(src), mat, tgt, _pins(src.points), 1.0, solver="superlu",
        load=_load(src, PRESSURE, (LoadTable((0.0, 1.0), (0.0, p)),))))
    res = st.advance()
    l1, l2 = _uniaxial_neo_hookean(mu, lam_, p)
    X = src.points
    ref = np.stack([(l2 - 1) * X[:, 0], (l2 - 1) * X[:, 1], (l1 - 1) * X[:, 2]], axis=1)
    assert np.abs(st.state_.u.reshape(-1, 3) - ref).max() <= 1e-8 * H
    # the floor carries p times the deformed top area
    assert res.force[2] == pytest.approx(p * (l2 * L) ** 2, rel=1e-8)
    # quadratic convergence: the residuals fall as the square (measured above 1e-6 of the
    # first: below it the settled corrections are solved to a looser tolerance on purpose,
    # the inexact Newton of stepping/finite_strain.py, and round-off is near)
    # (the contact set never changes: the iterates are one Newton sequence)
    assert len(st.last_set_changes) == len(st.last_residuals) and not any(st.last_set_changes)
    r = np.array(st.last_residuals)
    r = r[r > 1e-6 * r[0]]
    orders = np.log(r[2:] / r[1:-1]) / np.log(r[1:-1] / r[:-2])
    assert orders[-1] > 1.8, r
    # converged where the first quadratic run ends: no restart from a jumped residual
    assert np.all(np.diff(st.last_residuals) < 0), st.last_residuals


def test_neo_hookean_follower_tangent_against_finite_differences():
    mat = NeoHookean(1.0e6, 0.3)
    src, tgt = _block(2)
    st = FiniteStrainStepper(StepperContext.rigid_pair(
        SourceBody(src), mat, tgt, _pins(src.points), 1.0, solver="superlu",
        load=BodyLoad(_load(src, PRESSURE, (3.0e5,)).entries
                      + _load(src, TRACTION, (1.0e4, 0.0, -2.0e4)).entries)))
    rng = np.random.default_rng(3)
    u = 2e-4 * rng.standard_normal(3 * src.n_points)  # [m], elements of about 10 mm
    K = st.tl.tangent(u)
    S, W = st._load_tangent(u, 1.0)
    KT = K + S + W
    d = rng.standard_normal(u.size)
    eps = 1e-7
    fd = (st._residual(u + eps * d, 1.0)[0] - st._residual(u - eps * d, 1.0)[0]) / (2 * eps)
    assert np.abs(fd - KT @ d).max() <= 1e-6 * np.abs(fd).max()
    assert abs(W).max() > 1e-3 * abs(S).max()  # the load stiffness is not symmetric
