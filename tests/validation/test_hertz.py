"""Hertz contact of a hemisphere (R = 50 mm) on a rigid plane / sphere, frictionless.

The force reference is Hertz plus the hemisphere's body compliance (the flat face, driven
at R from the contact, makes the body stiffer than the half-space), measured without
contact on a fine tet10 reference mesh independent of the contact mesh, plus the
first-order coupling of the radial slide and the surface curvatures that Hertz's
half-space theory leaves out (tetcontact.validation.hertz, docs/validation.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.validation.hertz import (
    HertzCase,
    corrected_force,
    coupling_closure,
    coupling_factor,
    fit_pressure,
    hertz_force,
    reference_force,
    run_hertz,
)

E = 5.0e7

# Contact meshes of the acceptance: tet10 2 mm near the pole; tet4 0.7 mm within 20 mm of
# the pole and 5 mm in the bulk (linear tets need a fine contact zone and bulk).
TET10 = dict(fine=0.002, coarse=0.015, zone=0.014)
# The coarse case of the normal run: tet10 3 mm (a = 7.07 mm spans ~2.5 elements); the
# acceptance meshes are asserted in the slow tests.
TET10_COARSE = dict(fine=0.003, coarse=0.015, zone=0.014)
TET4 = dict(fine=0.0007, coarse=0.005, zone=0.02)


def _check(r, tol_force):
    c = r.case
    d = r.d[0]
    F_ref = r.f_ref(0)
    assert abs(r.force[0] / F_ref - 1) <= tol_force
    # contact radius within one element size (of the refined zone) of sqrt(R d)
    assert abs(r.radius[0] - np.sqrt(c.R * d)) <= c.fine
    # Signorini after convergence: no penetration beyond 1e-6 h, no active node pulls
    assert r.penetration <= 1e-6 * min(r.h, c.fine)
    assert r.max_pull >= 0.0
    # the corrections are corrections, not the answer
    F_h = float(hertz_force(d, c.R, E, c.nu))
    assert 0.0 < F_ref / F_h - 1 < 0.12
    assert abs(r.f_body(0) / F_h - 1) < 0.12


def test_corrected_force_inverts_the_compliance_relation():
    d, R, nu, c = 1e-3, 0.05, 0.3, 6.5e-8
    F = corrected_force(d, R, E, nu, c)
    dh = (3 * F / (4 * E / (1 - nu ** 2) * np.sqrt(R))) ** (2 / 3)
    assert dh - c * F == pytest.approx(d, rel=1e-10)
    assert corrected_force(d, R, E, nu, 0.0) == pytest.approx(float(hertz_force(d, R, E, nu)))
    # a body more compliant than the half-space (c < 0, the hemisphere at nu = 0)
    F = corrected_force(d, R, E, nu, -6.5e-8)
    dh = (3 * F / (4 * E / (1 - nu ** 2) * np.sqrt(R))) ** (2 / 3)
    assert dh + 6.5e-8 * F == pytest.approx(d, rel=1e-10)
    # no root (d beyond the maximum of d_H(F) - c F) or no number: nan, never inf
    assert np.isnan(corrected_force(d, R, E, nu, 1e-3))
    assert np.isnan(corrected_force(d, R, E, nu, np.nan))


def test_reference_force_adds_the_coupling_to_the_local_law():
    d, R, nu, c = 1e-3, 0.025, 0.3, 5.7e-8
    F = reference_force(d, R, E, nu, c)
    # the root: d = d_l - c F with F = kappa(d_l) F_Hertz(d_l)
    dl = d + c * F
    assert F == pytest.approx(float(hertz_force(dl, R, E, nu) * coupling_factor(dl, R, nu)),
                              rel=1e-12)
    assert reference_force(d, R, E, nu, c, coupling=False) == corrected_force(d, R, E, nu, c)
    assert reference_force(d, R, E, 0.5 - 1e-12, 0.0) == pytest.approx(
        float(hertz_force(d, R, E, 0.5 - 1e-12)), rel=1e-9)


def _closures(r, a, p0, nu, R, n=1600):
    """Gap closure [m] at radius r from (1) the radial slide u_r (Johnson 3.41b/3.42b) along
    the slope r/R and (2) the outward shear q = p r/R, integrated numerically over the
    contact circle with Cerruti's point-force kernel u_z = (1-2nu)(1+nu)/(2 pi E) Q.x/|x|^2
    (midpoint rule in polar coordinates; the 1/|x| singularity is integrable)."""
    x = min(r / a, 1.0)
    u_r = -(1 - 2 * nu) * (1 + nu) / (3 * E) * a ** 2 / r * p0 * (1 - (1 - x ** 2) ** 1.5)
    slide = -u_r * r / R
    s = (np.arange(n) + 0.5) / n * a
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    S, PHI = np.meshgrid(s, phi, indexing="ij")
    q = p0 * np.sqrt(1 - S ** 2 / a ** 2) * S / R  # outward radial shear [Pa]
    dx, dy = r - S * np.cos(PHI), -S * np.sin(PHI)  # from the load point to (r, 0)
    kernel = (np.cos(PHI) * dx + np.sin(PHI) * dy) / (dx ** 2 + dy ** 2)
    u_z = (1 - 2 * nu) * (1 + nu) / (2 * np.pi * E) * np.sum(
        q * kernel * S) * (a / n) * (np.pi / n)  # into the body
    return slide, -u_z


@pytest.mark.parametrize("nu", [0.0, 0.3])
def test_coupling_closures_sum_to_a_uniform_approach(nu):
    """The two first-order couplings of coupling_factor, computed independently of its
    closed forms, add up to the same closure K at every radius inside and outside a."""
    R, d = 0.05, 1e-3
    a = np.sqrt(R * d)
    p0 = 2 * E / (1 - nu ** 2) * a / (np.pi * R)
    K = float(coupling_closure(d, R, nu))
    for r in (0.13 * a, 0.51 * a, 0.87 * a, 1.3 * a):
        slide, shear = _closures(r, a, p0, nu, R)
        assert slide + shear == pytest.approx(K, rel=5e-3)
    # F = F_Hertz(d + K): the factor
    assert float(coupling_factor(d, R, nu)) == pytest.approx((1 + K / d) ** 1.5, rel=1e-12)
    assert float(coupling_factor(d, R, 0.5)) == 1.0


def test_fit_pressure_recovers_a_hertz_profile():
    r = np.linspace(0.0, 6.9e-3, 40)
    p = 2.0e6 * np.sqrt(1 - r ** 2 / 7e-3 ** 2)
    a, p0 = fit_pressure(r, p)
    assert a == pytest.approx(7e-3, rel=1e-10) and p0 == pytest.approx(2.0e6, rel=1e-10)


def test_coarse_hertz_tet10_plane():
    r = run_hertz(HertzCase("plane", 2, 0.3, **TET10_COARSE), (1e-3,))
    _check(r, 0.03)


@pytest.mark.slow
@pytest.mark.parametrize(
    "target,order,nu,tol",
    [("plane", 2, 0.3, 0.03), ("plane", 2, 0.49, 0.03), ("plane", 1, 0.3, 0.05),
     ("sphere", 2, 0.3, 0.03),
     ("sphere", 2, 0.49, 0.03), ("sphere", 1, 0.3, 0.05)])
def test_hertz_acceptance(target, order, nu, tol):
    mesh = TET10 if order == 2 else TET4
    r = run_hertz(HertzCase(target, order, nu, **mesh), (1e-3,))
    _check(r, tol)
