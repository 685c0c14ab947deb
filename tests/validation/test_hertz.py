"""Hertz contact of a hemisphere (R = 50 mm) on a rigid plane / sphere, frictionless.

The reference is Hertz plus the hemisphere's global compliance measured on the same mesh
(tetcontact.validation.hertz: the flat face, held in z at R from the contact, makes the
body ~7 % stiffer than the half-space at d = 1 mm; that is geometry, not mesh error).
"""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.validation.hertz import HertzCase, corrected_force, hertz_force, run_hertz

E = 5.0e7


def _check(r, tol_force):
    c = r.case
    d = r.d[0]
    F_ref = corrected_force(d, c.R, E, c.nu, r.compliance)
    assert abs(r.force[0] / F_ref - 1) <= tol_force
    # contact radius within one element size (of the refined zone) of sqrt(R d)
    assert abs(r.radius[0] - np.sqrt(c.R * d)) <= c.fine
    # Signorini after convergence: no penetration beyond 1e-6 h, no active node pulls
    assert r.penetration <= 1e-6 * min(r.h, c.fine)
    assert r.max_pull >= 0.0
    # the body correction is a correction, not the answer
    F_h = float(hertz_force(d, c.R, E, c.nu))
    assert 0.0 < F_ref / F_h - 1 < 0.12


def test_coarse_hertz_tet10_plane():
    # 3 mm near the pole: a = 7.07 mm spans ~2.5 elements; measured 0.9 % off, 3 % allowed
    r = run_hertz(HertzCase("plane", 2, 0.3, fine=0.003, coarse=0.015), (1e-3,))
    _check(r, 0.03)


@pytest.mark.slow
@pytest.mark.parametrize("target", ["plane", "sphere"])
@pytest.mark.parametrize("order,nu,tol", [(2, 0.3, 0.03), (2, 0.49, 0.03), (1, 0.3, 0.05)])
def test_hertz_acceptance(target, order, nu, tol):
    r = run_hertz(HertzCase(target, order, nu, fine=0.003, coarse=0.015), (1e-3,))
    _check(r, tol)
