"""Two-body mortar against independent references (validation/mortar.py): the rigid
limit against the frictionless formulation, Hertz between two deformable spheres."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.validation.hertz import (
    R_SRC,
    coupling_factor,
    fit_pressure,
    hertz_force,
    reference_force,
)
from tetcontact.validation.mortar import (
    PATCH_CASES,
    _hertz_moments,
    mortar_patch,
    pair_coupling_factor,
    pair_reference_force,
    rigid_limit,
    two_spheres,
    weak_hertz_fit,
)


def test_rigid_limit_tet4():
    """A box 10^6 times stiffer than the hemisphere: the mortar force equals the
    frictionless rigid-target force within 0.5 % (measured -0.04 %), and the box's own
    nodal reactions balance it to 1e-8."""
    r = rigid_limit(1, solver="superlu")
    assert abs(r.error) < 0.005, r
    assert abs(r.master_reaction + r.force_mortar) < 1e-8 * abs(r.force_mortar)


@pytest.mark.slow
def test_rigid_limit_tet10():
    """Measured -0.44 %: the frictionless formulation holds every surface node (corners
    and mid-edge) on the target, mortar the weighted gaps of the corners."""
    r = rigid_limit(2)
    assert abs(r.error) < 0.005, r
    assert abs(r.master_reaction + r.force_mortar) < 1e-8 * abs(r.force_mortar)


def test_two_spheres_coarse_tet4():
    """A coarse case (tet4, 3 mm near the contact, a / h ~ 1.7): forces equal and opposite,
    no penetration beyond the stepper's tolerance, no pulling multiplier, and the force
    above Hertz's half-space value by less than 30 %: two hemispheres are stiffer than two
    half-spaces (+5.2 % on the tet10 1.5 mm mesh, +0.5 % against the finite-body
    reference, docs/validation_mortar.md) and a coarse tet4 mesh is stiffer still (+21 %
    measured here, +13 % at 1.5 mm: converging from above). The compliance solves of the
    reference are left out here (slow)."""
    r = two_spheres(1, 0.003, solver="superlu", compliance=False)
    assert abs(r.master_reaction - r.force) < 1e-8 * r.force
    assert r.max_penetration <= r.penetration_tol < 1e-5 * r.d
    assert r.min_pressure > 0.0
    assert 1.0 < r.force / r.force_hertz_d < 1.3, r


@pytest.mark.slow
def test_two_spheres_hertz_tet10():
    """tet10, 1.5 mm near the contact (a / h ~ 3.4), the weak Hertz fit: F against
    4 E* a^3 / (3R) and p0 against F within 3 % (measured +0.1 %, +1.4 %), the force
    within 3 % of Hertz + both bodies' compliances + coupling (measured +0.5 %)."""
    r = two_spheres(2, 0.0015)
    assert abs(r.force / r.force_hertz_a - 1.0) < 0.03, r
    assert abs(r.p0_fit / r.p0_hertz_force - 1.0) < 0.03, r
    assert abs(r.force / r.f_ref - 1.0) < 0.03, r
    assert abs(r.master_reaction - r.force) < 1e-8 * r.force


def _grid(n=33, half=0.008, seed=3):
    """Flat triangulation of [-half, half]^2 at z = 0, interior nodes jittered."""
    rng = np.random.default_rng(seed)
    t = np.linspace(-half, half, n)
    X, Y = np.meshgrid(t, t, indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel(), np.zeros(n * n)])
    inner = (np.abs(x[:, 0]) < half) & (np.abs(x[:, 1]) < half)
    x[inner, :2] += 0.2 * (t[1] - t[0]) * rng.uniform(-1, 1, (inner.sum(), 2))
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    tri = np.vstack([np.column_stack([a, a + n, a + n + 1]),
                     np.column_stack([a, a + n + 1, a + 1])])
    return x, tri


def test_weak_hertz_fit_recovers_the_profile():
    """Multipliers whose moments are those of a Hertz profile (a = 5 mm on 0.5 mm
    triangles, a between nodes): the weak fit returns a and p0 to 1e-5, where the nodal
    fit of the same multipliers (weighted means, not point values) is off by more."""
    x, tri = _grid()
    a, p0 = 0.00497, 4.0e6
    m = p0 * _hertz_moments(x, tri, a, n_sub=16)
    A = np.zeros(len(x))
    p = x[tri]
    np.add.at(A, tri.ravel(), np.repeat(np.linalg.norm(np.cross(p[:, 1] - p[:, 0],
                                                                p[:, 2] - p[:, 0]), axis=1) / 6, 3))
    lam = m / A
    aw, pw = weak_hertz_fit(x, tri, lam)
    assert abs(aw / a - 1) < 1e-5 and abs(pw / p0 - 1) < 1e-5, (aw, pw)
    r = np.linalg.norm(x[:, :2], axis=1)
    an, _ = fit_pressure(r[lam > 0], lam[lam > 0])
    assert abs(an / a - 1) > 1e-3


def test_pair_reference_reduces_to_the_rigid_partner():
    """With a rigid partner (E2 -> inf) on the plane (R = R1), the pair's coupling factor
    and reference force are those of the one-body suite (validation/hertz.py)."""
    d, E, nu, c = 1e-3, 5e7, 0.3, 3e-8
    mats = ((E, nu), (1e30, 0.3))
    assert abs(pair_coupling_factor(d, R_SRC, mats) / coupling_factor(d, R_SRC, nu) - 1) < 1e-12
    assert abs(pair_reference_force(d, R_SRC, mats, c)
               / reference_force(d, R_SRC, E, nu, c) - 1) < 1e-9
    assert abs(pair_reference_force(d, R_SRC, mats, 0.0, coupling=False)
               / hertz_force(d, R_SRC, E, nu) - 1) < 1e-12


@pytest.mark.parametrize("case", [PATCH_CASES[0], PATCH_CASES[6]])
def test_mortar_patch_record(case):
    """The patch-test record ``tetcontact validate`` shows (tet4 eliminate, tet10 saddle):
    every deviation below 1e-8, every interface corner active."""
    r = mortar_patch(*case)
    assert r.worst < 1e-8 and r.all_active, r


@pytest.mark.slow
def test_mortar_sweep_of_validate():
    """The full mortar study of ``tetcontact validate`` (~15 min on a quiet 2-core
    machine, 35 min loaded): every check passes, and the force converges with an observed
    order on the three finest meshes of each element (measured on 2.12, 1.5, 1.06 mm:
    tet10 q = 3.63, extrapolated 279.23 N; tet4 q = 2.26)."""
    from tetcontact.validation.mortar_study import mortar_checks, mortar_study, sweep_order

    study = mortar_study(quick=False)
    failed = [c for c in mortar_checks(study) if not c.passed]
    assert not failed, failed
    for order in (2, 1):
        runs = tuple(r for r in study.spheres if r.order == order)
        q, F = sweep_order(runs)
        assert 1.0 < q < 6.0 and F < min(r.force for r in runs), (order, q, F)
    q, F = sweep_order(tuple(r for r in study.spheres if r.order == 2))
    assert abs(F / study.spheres[0].f_ref - 1.0) < 0.01, F
