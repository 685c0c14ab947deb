"""Mortar Coulomb friction against its limits: a block pressed and then sheared (partial
slip, then full slide) on a block 10^4 and 10^5 times stiffer, against node-to-surface
Coulomb on a rigid plane with the same block mesh (the difference is the stiff block's
compliance: it falls with the stiffness ratio); on a rigid master the two formulations
are one constraint (flat master, diagonal D) and agree to the solver's round-off.
Cattaneo-Mindlin between two identical hemispheres (validation/mortar_mindlin.py)."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.contact.target import RigidTarget
from tetcontact.fem.material import Material
from tetcontact.materials.linear import LinearElastic
from tetcontact.model import DEFORMABLE, RIGID, Body, ContactPair, Driven, Problem
from tetcontact.model.motion import VelocityProfile
from tetcontact.stepping.base import StepperContext
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.coulomb import FrictionalStepper
from tetcontact.stepping.frictionless import FrictionlessOptions
from tetcontact.stepping.mortar import MortarOptions, MortarStepper
from tetcontact.validation.mortar import block_mesh

E, NU, MU = 1.0e7, 0.3, 0.3  # the block [Pa], [-], [-]
VZ, VX = 5.0e-4, 2.0e-4  # pressed by 0.5 mm per step in steps 1-2, then sheared 0.2 mm per step
STEPS = 8


def _top_path(t: float) -> np.ndarray:
    """The top face's displacement at ``t`` [s] ``(3,)`` [m]."""
    return np.array([VX * max(t - 2.0, 0.0), 0.0, -VZ * min(t, 2.0)])


def _meshes():
    """The 1 m x 1 m x 0.5 m block (3^3 cubes, its bottom z = 0.5 the contact face), the
    2 m x 2 m x 0.5 m block below (5^3 cubes), their top DOFs."""
    up = block_mesh(3, (0.0, 0.0, 0.5), (1.0, 1.0, 1.0), 1, 2)
    low = block_mesh(5, (-0.5, -0.5, 0.0), (1.5, 1.5, 0.5), 1, 1)
    top = np.flatnonzero(np.abs(up.points[:, 2] - 1.0) < 1e-12)
    return up, low, (3 * top[:, None] + np.arange(3)).ravel().astype(np.int64)


def _node_to_surface(up, low, dofs):
    """Node-to-surface Coulomb on the rigid plane: each step's (force (3,) [N], stick
    nodes); the path by velocity tables."""
    px = VelocityProfile((0.0, 2.0, 2.0), (0.0, 0.0, VX))
    pz = VelocityProfile((0.0, 2.0, 2.0), (-VZ, -VZ, 0.0))
    prof = np.tile(np.array([0, -1, 1]), dofs.size // 3)
    drv = Driven(dofs, np.zeros(dofs.size), (px, pz), prof)
    st = FrictionalStepper(StepperContext.rigid_pair(SourceBody(up), Material(E, NU),
                                                     RigidTarget(low), drv, 1.0,
                                                     solver="superlu"),
                           FrictionlessOptions(friction=MU))
    out = []
    for _ in range(STEPS):
        res = st.advance()
        out.append((np.asarray(res.force), int(st.fric.stick[st.active].sum())))
    return out


def _mortar(up, low, dofs, E_low: float | None, material=LinearElastic):
    """Mortar Coulomb on the lower block (E_low [Pa], bottom held; None: rigid), both
    blocks of ``material`` (a class taking (E, nu)): each step's (force of the contact on
    the upper block (3,) [N], stick nodes)."""
    if E_low is None:
        bl = Body("low", RIGID, low, low.element)
    else:
        on = np.flatnonzero(np.abs(low.points[:, 2]) < 1e-12)
        bl = Body("low", DEFORMABLE, low, low.element, material(E_low, NU),
                  Driven((3 * on[:, None] + np.arange(3)).ravel().astype(np.int64),
                         np.zeros(3 * on.size)))
    bu = Body("up", DEFORMABLE, up, up.element, material(E, NU),
              Driven(dofs, np.tile([VX, 0.0, VZ], dofs.size // 3)))
    prob = Problem.from_bodies([bl, bu], [ContactPair("up", "low", "mortar")])
    st = MortarStepper(prob, "up", "low", 1.0, "superlu", MortarOptions(friction=(MU,)))
    comp = st.d_dofs % 3
    on_top = np.isin(st.d_dofs, prob.dofmap.to_global("up", dofs))
    out = []
    for k in range(STEPS):
        t = k + 1.0
        # the mortar stepper prescribes t * d_vel (constant velocities; the velocity
        # bound of its search is that of the constructor): the path's displacement at t
        st.d_vel = np.where(on_top, _top_path(t)[comp] / t, 0.0)
        res = st.advance()
        out.append((res.bodies["up"].contact_force.sum(axis=0),
                    res.pairs[0].friction.stick_nodes))
    return out


def _differences(a, b) -> tuple[float, float]:
    """Largest relative difference of the normal (z) and the tangential (x) force over
    the steps (the tangential one over the sheared steps 3...)."""
    fa, fb = np.array([f for f, _ in a]), np.array([f for f, _ in b])
    dn = np.abs(fa[:, 2] - fb[:, 2]) / np.abs(fb[:, 2])
    dt = np.abs(fa[2:, 0] - fb[2:, 0]) / np.abs(fb[2:, 0])
    return float(dn.max()), float(dt.max())


def test_rigid_limit_against_node_to_surface_coulomb():
    """Partial slip (steps 3-7: 10 stick nodes of 16 falling to 1) then full slide (step
    8): mortar on a rigid master = node-to-surface to 1e-8 (measured 4e-10); on a block
    10^4 times stiffer within 1e-4 (measured 5.4e-5 normal, 5.3e-5 tangential), 10 times
    less at 10^5 (a compliance: linear in 1 / stiffness ratio)."""
    up, low, dofs = _meshes()
    ref = _node_to_surface(up, low, dofs)
    sticks = [s for _, s in ref]
    assert max(sticks[2:]) >= 8 and 0 < sticks[6] < 4 and sticks[7] == 0
    rigid = _mortar(up, low, dofs, None)
    assert max(_differences(rigid, ref)) < 1e-8
    assert [s for _, s in rigid] == sticks
    d4 = _differences(_mortar(up, low, dofs, 1e4 * E), ref)
    assert max(d4) < 1e-4
    d5 = _differences(_mortar(up, low, dofs, 1e5 * E), ref)
    for a, b in zip(d4, d5, strict=True):
        assert a / b == pytest.approx(10.0, rel=0.05)


def _check_mindlin(rows, fine: float, q_tol: float, c_tol: float) -> None:
    for w in rows:
        assert w.stick_nodes > 0 and w.slip_nodes > 0  # partial slip
        assert abs(w.Q / w.Q_ref - 1.0) < q_tol
        assert abs(w.c_fe - w.c_ref) < c_tol * fine


def test_cattaneo_mindlin_between_two_hemispheres_coarse():
    """Two identical tet4 hemispheres (3 mm at the contact, a = 5.3 mm), pressed by 1 mm
    and sheared to Q / (mu P) ~ 0.5: a stick zone and a slipping rim (7 and 3 nodes), Q
    within 5 % of Mindlin + body at the prescribed motion (measured -2.0 %), the stick
    radius within one element size (measured 0.8 mm)."""
    from tetcontact.validation.mortar_mindlin import mindlin_checks, run_mortar_mindlin

    res = run_mortar_mindlin(fine=0.003, ratios=(0.5,))
    _check_mindlin(res.rows, 0.003, 0.05, 1.0)
    # the check of ``tetcontact validate`` (quick mode: this run): compliance within 5 %
    assert mindlin_checks(res)[0].passed, mindlin_checks(res)[0].detail


@pytest.mark.slow
def test_cattaneo_mindlin_between_two_hemispheres():
    """2 mm at the contact, Q / (mu P) ~ 0.25, 0.5, 0.75: Q within 5 % of Mindlin + body
    (measured 1.4-4.1 %), the stick radius within one element size (measured 0.2-1.3 mm;
    1.5 mm: 1.6-3.1 % and 0.03-0.29 mm, docs/validation_mortar.md)."""
    from tetcontact.validation.mortar_mindlin import run_mortar_mindlin

    res = run_mortar_mindlin(fine=0.002)
    _check_mindlin(res.rows, 0.002, 0.05, 1.0)
