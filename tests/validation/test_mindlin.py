"""Cattaneo-Mindlin: the Hertz hemisphere (tet10, nu = 0.49) pressed by d = 1 mm onto a
rigid plane, then loaded tangentially to Q / (mu P) = 0.25, 0.5, 0.75 with mu = 0.3
(tetcontact.validation.mindlin; closed forms and their assumptions in its docstring)."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.validation.mindlin import (
    hertz_radius,
    mindlin_compliance,
    mindlin_traction,
    run_cattaneo_mindlin,
)

RATIOS = (0.25, 0.5, 0.75)


@pytest.mark.parametrize("ratio", RATIOS)
def test_mindlin_traction_integrates_to_the_tangential_load(ratio):
    P, mu, a = 700.0, 0.3, 7e-3
    p0 = 3 * P / (2 * np.pi * a * a)
    c = a * (1 - ratio) ** (1 / 3)
    r = np.linspace(0.0, a, 200_001)
    q = mindlin_traction(r, a, c, mu, p0)
    Q = np.trapezoid(q * 2 * np.pi * r, r)
    assert Q == pytest.approx(ratio * mu * P, rel=1e-6)
    assert mindlin_traction(np.array([a * 1.01]), a, c, mu, p0)[0] == 0.0


def test_mindlin_compliance_and_hertz_radius():
    E, nu, R, P, mu = 5e7, 0.49, 0.05, 700.0, 0.3
    a = hertz_radius(P, R, E, nu)
    assert 4 * E / (1 - nu ** 2) * a ** 3 / (3 * R) == pytest.approx(P, rel=1e-12)
    G = E / (2 * (1 + nu))
    full = 3 * mu * P / (16 * a) * (2 - nu) / G
    assert mindlin_compliance(1.0, P, a, mu, nu, E) == pytest.approx(full, rel=1e-12)
    assert mindlin_compliance(0.0, P, a, mu, nu, E) == 0.0


def _check(r, q_tol, delta_tol):
    assert len(r.rows) == len(RATIOS)
    for target, row in zip(RATIOS, r.rows, strict=True):
        # the push was chosen by the reference compliance: the FE lands near the target
        assert abs(row.ratio - target) < 0.05
        assert abs(row.c_fe - row.c_ref) <= r.fine  # stick radius within one element
        assert row.q_error <= q_tol  # tangential traction, L2 over the contact disk / p0
        # the output's lumped recovery is the better pointwise traction: the consistent
        # projection takes the tet10 corner reactions at face value
        assert row.q_error < row.q_error_consistent
        assert abs(row.delta_fe / row.delta_ref - 1) <= delta_tol  # tangential compliance
        # the body's own shear compliance is most of the difference to the half-space
        assert row.delta_ref > row.delta_mindlin


def test_coarse_cattaneo_mindlin():
    """5 mm tet10 (the contact radius a = 7.4 mm spans 1.5 elements): the stick radius
    within one element as in the acceptance; the output's traction (``contact_traction``)
    to 6 % of p0 and the compliance to 20 % (measured: 3.6, 4.5, 4.9 % and -15.0, -8.1,
    -2.2 %; the consistent recovery M_s t = f: 9.3, 8.7, 12.6 %)."""
    _check(run_cattaneo_mindlin(fine=0.005, ratios=RATIOS), q_tol=0.06, delta_tol=0.20)


@pytest.mark.slow
def test_cattaneo_mindlin_acceptance():
    """2 mm tet10 (the Hertz suite's mesh; 8 390 nodes, 13 min on a loaded 2-core
    machine): the issue's acceptance, the stick radius within one element, the output's
    tangential traction within 5 % of p0 in the L2 sense and the compliance within 5 %
    (measured -3.5, -2.5, -1.8 %). The output's traction: 2.6, 3.1, 3.1 % (3.6-4.9 % at
    5 mm, 3.0-4.1 % at 3 mm); with the consistent recovery 6.4, 6.3, 5.9 %."""
    _check(run_cattaneo_mindlin(fine=0.002, ratios=RATIOS), q_tol=0.05, delta_tol=0.05)
