"""The mortar section of ``tetcontact validate`` on hand-made records: its checks judge
by the acceptance validation/mortar_study.py states, its lines show the numbers (no case
is run)."""

from __future__ import annotations

import dataclasses

import numpy as np

from tetcontact.validation.mortar import MortarPatch, MortarStack, RigidLimit, TwoSpheres
from tetcontact.validation.mortar_study import (
    MortarStudy,
    mortar_checks,
    mortar_lines,
    sweep_order,
)

MATS = ((1e8, 0.3), (5e7, 0.45))
C = (2.86e-8, 5.78e-8)


def _sphere(order, fine, force, a, p0, reaction=None, pmin=1e3, pen=0.0):
    return TwoSpheres(order, fine, 1e-3, (100, 90), "upper", force,
                      force if reaction is None else reaction, a, p0, a, p0, MATS, C, pen,
                      1e-9, pmin, 5, 1.0)


def _study(spheres, quick=False, worst=1e-13):
    patch = (MortarPatch(4, 3, 1, 1, "low", "eliminate", worst, 1e-13, 1e-13, 1e-15, True),)
    rigid = (RigidLimit(1, 5e-4, 212.0, 212.1, -212.0, 5, 1.0),)
    return MortarStudy(quick, patch, rigid, tuple(spheres), 10.0)


def _exact(order, fine, scale=1.0):
    """A record at F = F_ref with a, p0 of Hertz at that force (scale: F times)."""
    s = _sphere(order, fine, 1.0, 1.0, 1.0)
    F = s.f_ref * scale
    a = (3 * F * s.R / (4 * s.E_star)) ** (1 / 3)
    return _sphere(order, fine, F, a, 3 * F / (2 * np.pi * a ** 2))


def test_checks_pass_and_fail():
    good = _study([_exact(2, 0.003), _exact(2, 0.0015)])
    assert all(c.passed for c in mortar_checks(good))
    # 4 % above the reference on the finest tet10 mesh fails; tet4 is not judged on it
    bad = _study([_exact(2, 0.003), _exact(2, 0.0015, 1.04), _exact(1, 0.0015, 1.2)])
    res = {c.name: c.passed for c in mortar_checks(bad)}
    assert res["mortar two spheres tet10, h = 3 mm"]
    assert not res["mortar two spheres tet10, h = 1.5 mm"]
    assert res["mortar two spheres tet4, h = 1.5 mm"]
    # unbalanced forces, a pulling multiplier, a penetration beyond the stepper's
    # tolerance, a patch deviation: each fails
    s = _exact(2, 0.003)
    off = _sphere(2, 0.003, s.force, s.a_fit, s.p0_fit, reaction=s.force * (1 + 1e-6))
    pull = _sphere(2, 0.003, s.force, s.a_fit, s.p0_fit, pmin=-1.0)
    pen = _sphere(2, 0.003, s.force, s.a_fit, s.p0_fit, pen=2e-9)
    for study in (_study([off]), _study([pull]), _study([pen]), _study([s], worst=1e-6)):
        assert not all(c.passed for c in mortar_checks(study))


def test_sweep_order_and_lines():
    """Forces F_inf + C h^2 on h = 3, 2.12, 1.5 mm: q = 2 and F_inf back (to the size
    ratios' spread, 1.415 and 1.413: ``richardson`` takes the first as r)."""
    hs = (0.003, 0.00212, 0.0015)
    runs = [_sphere(2, h, 280.0 + 1e5 * h ** 2, 5e-3, 4e6) for h in hs]
    q, F = sweep_order(tuple(runs))
    assert abs(q - 2.0) < 0.01 and abs(F - 280.0) < 0.05, (q, F)
    text = "\n".join(mortar_lines(_study(runs)))
    assert "observed order q = 2.01, extrapolated F = 280.0" in text
    assert "| tet10 | 1.5 | 100 + 90 | 280.23 |" in text
    nonmono = [_sphere(2, h, f, 5e-3, 4e6) for h, f in
               zip(hs, (281.3, 281.9, 280.0), strict=True)]
    assert np.isnan(sweep_order(tuple(nonmono))[0])
    assert "no observed order" in "\n".join(mortar_lines(_study(nonmono)))


def _stack(spread=1e-14, error=2e-7):
    d = np.array([1e-3, 2e-3])
    closed = d / (0.8 / 1e7 + 0.6 / 3e7)
    F = np.outer(closed * (1 - error), [1.0, 1.0 + spread, 1.0])
    return MortarStack(d, F, closed, spread, error, (25, 16, 16))


def test_stack_check_judges_spread_and_the_springs_in_series():
    base = _study([_exact(2, 0.003)], quick=True)
    res = {c.name: c.passed for c in mortar_checks(dataclasses.replace(base, stack=_stack()))}
    assert res["mortar stack (three pairs in one system)"]
    for bad in (_stack(spread=1e-7), _stack(error=2e-6)):
        res = {c.name: c.passed
               for c in mortar_checks(dataclasses.replace(base, stack=bad))}
        assert not res["mortar stack (three pairs in one system)"]
    text = "\n".join(mortar_lines(dataclasses.replace(base, stack=_stack())))
    assert "**A stack, three pairs in one system**" in text and "| 2 | " in text
