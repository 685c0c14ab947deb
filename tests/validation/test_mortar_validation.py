"""Two-body mortar against independent references (validation/mortar.py): the rigid
limit against the frictionless formulation, Hertz between two deformable spheres."""

from __future__ import annotations

import pytest

from tetcontact.validation.mortar import rigid_limit, two_spheres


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
    no penetration, no pulling multiplier, and the force above Hertz's half-space value by
    less than 30 %: two hemispheres are stiffer than two half-spaces (+5.2 % measured on
    the tet10 1.5 mm mesh, docs/validation.md) and a coarse tet4 mesh is stiffer still
    (+21 % measured here, +13 % at 1.5 mm: converging from above)."""
    r = two_spheres(1, 0.003, solver="superlu", compliance=False)
    assert abs(r.master_reaction - r.force) < 1e-8 * r.force
    assert r.max_penetration < 1e-6 * 0.003
    assert r.min_pressure > 0.0
    assert 1.0 < r.force / r.force_hertz_d < 1.3, r


@pytest.mark.slow
def test_two_spheres_hertz_tet10():
    """tet10, 1.5 mm near the contact (a / h ~ 3.3): p0 against F within 3 % (measured
    -0.5 %), F against the fitted a within 4 % (measured +3.4 %: the dual multiplier
    smooths the edge of the zone over one element, which biases the fitted a up)."""
    r = two_spheres(2, 0.0015)
    assert abs(r.p0_fit / r.p0_hertz_force - 1.0) < 0.03, r
    assert abs(r.force / r.force_hertz_a - 1.0) < 0.04, r
    assert abs(r.master_reaction - r.force) < 1e-8 * r.force
