"""Thermal expansion of a Neo-Hookean body, F = F_e F_th with F_th = theta I, theta =
1 + alpha (T - T0) (fem/total_lagrangian.py): the kernel (the tangent the derivative of
the internal force, Newton's quadratic convergence on a heated body, a confined cube's
pressure in closed form) and through ``tetcontact run`` (a free cube stretched by exactly
theta at alpha dT = 0.1, a block confined between the floor and a held top against the
closed form and, at a small alpha dT, the linear thermoelastic force)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from scipy.optimize import brentq

from tetcontact.fem.total_lagrangian import TotalLagrangian
from tetcontact.io.read_results import read_results
from tetcontact.materials import NeoHookean
from tetcontact.mesh.structured import add_midedge_nodes, box_tets
from tetcontact.scenario import load_scenario
from tetcontact.stepping.run import run_scenario

E, NU = 5.0e7, 0.3
MAT = NeoHookean(E, NU)
LAM, MU = MAT.lame()


def _mesh(order: int):
    p, c = box_tets(3, upper=(0.02, 0.03, 0.01), jitter=0.2, seed=1)
    return add_midedge_nodes(p, c) if order == 2 else (p, c)


def confined_pressure(theta: float) -> float:
    """p = -sigma of a body held at F = I with F_th = theta I (docs/validation_thermal.md):
    J_e = theta^-3, sigma = theta^2 P_e(I / theta) = mu (theta - theta^3) - 3 lambda
    theta^3 ln theta."""
    return -(MU * (theta - theta ** 3) - 3.0 * LAM * theta ** 3 * math.log(theta))


@pytest.mark.parametrize("order", [1, 2])
def test_heated_tangent_is_the_derivative_of_the_internal_force(order):
    p, c = _mesh(order)
    tl = TotalLagrangian(p, c, MAT)
    theta = 1.0 + 0.08 * p[:, 2] / 0.01 + 0.02 * p[:, 0] / 0.02  # a graded temperature
    tl.set_thermal_stretch(theta)
    u = 3e-4 * np.random.default_rng(0).standard_normal(p.size)
    K = tl.tangent(u)
    du = 1e-8 * np.random.default_rng(1).standard_normal(p.size)
    fd = (tl.internal_force(u + du) - tl.internal_force(u - du)) / 2.0
    assert np.abs(fd - K @ du).max() <= 1e-5 * np.abs(K @ du).max()
    # the isothermal tangent is another matrix (the stretch enters), and None undoes it
    assert abs(tl.tangent(u, isothermal=True) - K).max() > 1e-3 * abs(K).max()
    tl.set_thermal_stretch(None)
    assert np.array_equal(tl.tangent(u).data, tl.tangent(u, isothermal=True).data)


def test_theta_one_is_the_isothermal_arithmetic_bitwise():
    p, c = _mesh(2)
    tl = TotalLagrangian(p, c, MAT)
    u = 1e-4 * np.random.default_rng(2).standard_normal(p.size)
    f0, K0 = tl.internal_force(u), tl.tangent(u)
    tl.set_thermal_stretch(np.ones(len(p)))
    assert np.array_equal(tl.internal_force(u), f0)
    assert np.array_equal(tl.tangent(u).data, K0.data)


def test_newton_on_a_heated_body_converges_quadratically():
    """A block held at one face corner set (its rigid motions only), a temperature graded
    in z (theta from 1 to 1.1): Newton from u = 0 with the consistent tangent."""
    p, c = _mesh(1)
    tl = TotalLagrangian(p, c, MAT)
    tl.set_thermal_stretch(1.0 + 0.1 * p[:, 2] / 0.01)
    # six DOFs: node a all, node b y and z, node d z (three corners of the bottom face)
    a = int(np.argmin(np.linalg.norm(p, axis=1)))
    b = int(np.argmin(np.linalg.norm(p - [0.02, 0.0, 0.0], axis=1)))
    d = int(np.argmin(np.linalg.norm(p - [0.0, 0.03, 0.0], axis=1)))
    held = np.array([3 * a, 3 * a + 1, 3 * a + 2, 3 * b + 1, 3 * b + 2, 3 * d + 2])
    free = np.setdiff1d(np.arange(p.size), held)
    u = np.zeros(p.size)
    res = []
    for _ in range(8):
        r = tl.internal_force(u)[free]
        res.append(float(np.linalg.norm(r)))
        if res[-1] <= 1e-9 * res[0]:
            break
        K = tl.tangent(u).tocsc()[free][:, free]
        u[free] -= spla.spsolve(K, r)
    assert res[-1] <= 1e-9 * res[0] and len(res) <= 8
    # quadratic once close: each relative residual at most 10 times the square of the
    # last, down to the round-off floor (~1e-13 of the first)
    rel = np.array(res) / res[0]
    close = [k for k in range(1, len(rel) - 1) if rel[k] < 1e-3 and rel[k + 1] > 1e-12]
    assert close, rel
    for k in close:
        assert rel[k + 1] <= 10.0 * rel[k] ** 2, rel


@pytest.mark.parametrize("order", [1, 2])
def test_confined_cube_pressure_closed_form(order):
    """Every node held (F = I), theta = 1 + alpha dT = 1.1: the top face's nodal forces sum
    to -p A (divergence theorem, a uniform P = -p I), p the closed form at J_e =
    1 / theta^3, to 1e-8; the interior nodes carry none."""
    p, c = _mesh(order)
    tl = TotalLagrangian(p, c, MAT)
    theta = 1.1
    tl.set_thermal_stretch(np.full(len(p), theta))
    pressure = confined_pressure(theta)
    assert pressure > 0.0
    f = tl.internal_force(np.zeros(p.size)).reshape(-1, 3)
    top = np.abs(p[:, 2] - 0.01) < 1e-12
    area = 0.02 * 0.03
    assert abs(f[top, 2].sum() + pressure * area) <= 1e-8 * pressure * area
    # a uniform stress: no force on an interior node
    inner = np.all((p > 1e-12) & (p < np.array([0.02, 0.03, 0.01]) - 1e-12), axis=1)
    assert inner.any() and np.abs(f[inner]).max() <= 1e-8 * pressure * area


# --------------------------------------------------------------------------- the run

L, H, T_R, T0 = 0.03, 0.02, 450.0, 293.15
DT = T_R - T0


def _pin(x: float, z: float) -> str:
    return (f"{{ box = {{ lower = [{x - 1e-6}, -1e-6, {z - 1e-6}], "
            f"upper = [{x + 1e-6}, 1e-6, {z + 1e-6}] }} }}")


def _held(select: str, velocity: str) -> str:
    return f"\n[[source.boundary]]\nselect = {select}\nvelocity = {velocity}\n"


def _scenario(alpha: float, floor_top: float, held: str) -> str:
    floor = (f'{{ shape = "box", lower = [-0.01, -0.01, -0.02], upper = [0.04, 0.04, '
             f'{floor_top}], size = 0.01 }}')
    return f"""
[run]
formulation = "frictionless"
dt = 1.0
steps = 1
thermal = "steady"
conductance = 2000.0
solver = "superlu"

[target]
mesh = {floor}
temperature = {T_R}

[source]
mesh = {{ shape = "box", lower = [0.0, 0.0, 0.0], upper = [{L}, {L}, {H}], size = 0.01 }}
material = {{ model = "neo-hookean", E = {E}, nu = {NU}, conductivity = 15.0, expansion = {alpha} }}
element = "tet4"
{held}
[[source.thermal]]
select = {{ group = "zmax" }}
temperature = {T_R}
"""


def _run(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(text)
    out = tmp_path / "out"
    run_scenario(load_scenario(path), out, quiet=True)
    return out


def test_free_neo_hookean_cube_heated_is_stretched_by_theta(tmp_path):
    """A block on a roller (bottom held in z, two pins against the rigid motions), away
    from the floor, its temperature T_R everywhere (steady, the top held at T_R), alpha dT
    = 0.1: u = 0.1 X to round-off (F = theta I, stress-free)."""
    held = (_held('{ group = "zmin" }', "{ z = 0.0 }")
            + _held(_pin(0.0, 0.0), "{ x = 0.0, y = 0.0 }") + _held(_pin(L, 0.0), "{ y = 0.0 }"))
    out = _run(tmp_path, _scenario(0.1 / DT, -0.005, held))
    a = read_results(out).arrays(1)
    X, u = a["points"], a["displacement"]
    assert np.abs(u - 0.1 * X).max() <= 1e-10 * 0.1 * H
    top = np.abs(X[:, 2] - H) < 1e-12
    assert np.abs(u[top, 2] - 0.1 * H).max() <= 1e-10 * 0.1 * H
    assert np.abs(a["J"] - 1.1 ** 3).max() <= 1e-10
    assert np.abs(a["von_mises"]).max() <= 1e-8 * E * 0.1
    s = json.loads((out / "summary.json").read_text())
    assert s["thermal"]["coupling"] == "staggered" and s["thermal"]["passes"] == 2


def uniaxial_force(theta: float) -> float:
    """The floor's force [N] on a block at F = diag(a, a, 1) (held between the floor and
    its top, lateral faces free) with F_th = theta I: P_xx(a) = 0 fixes a, the force is
    -P_zz A (docs/validation_thermal.md)."""
    def p_xx(a):
        je = a * a / theta ** 3
        return MU * (a / theta - theta / a) + LAM * math.log(je) * theta / a

    a = brentq(p_xx, 1.0, theta ** 2, xtol=1e-15, rtol=1e-15)
    je = a * a / theta ** 3
    p_zz = theta ** 2 * (MU * (1.0 / theta - theta) + LAM * math.log(je) * theta)
    return -p_zz * L * L


@pytest.mark.parametrize("alpha_dt", [0.05, 1e-4])
def test_neo_hookean_block_between_floor_and_held_top(tmp_path, alpha_dt):
    """The block on the floor (contact), its top held in z (two pins against the rigid
    motions), lateral faces free, heated by dT: the floor force is the closed form to
    1e-8; at a small alpha dT it is the linear thermoelastic E alpha dT A to O(alpha dT)."""
    held = (_held('{ group = "zmax" }', "{ z = 0.0 }")
            + _held(_pin(0.0, H), "{ x = 0.0, y = 0.0 }") + _held(_pin(L, H), "{ y = 0.0 }"))
    out = _run(tmp_path, _scenario(alpha_dt / DT, 0.0, held))
    lines = (out / "history.csv").read_text().splitlines()
    header, row = lines[0].split(","), [float(v) for v in lines[1].split(",")]
    force = row[header.index("force_z")]
    exact = uniaxial_force(1.0 + alpha_dt)
    assert abs(force - exact) <= 1e-8 * exact
    linear = E * alpha_dt * L * L
    assert abs(force / linear - 1.0) <= 5.0 * alpha_dt
