"""Mesh convergence of the Neo-Hookean two balls (issue 13's validation list): three
meshes (12, 8.485, 6 mm), F_x(t = 25 s). ``tetcontact validate`` (full mode) reports the
same study."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.validation.finite_strain import mesh_convergence


@pytest.fixture(scope="module")
def study():
    return mesh_convergence()  # three two-ball runs, ~3 min


@pytest.mark.slow
def test_three_meshes_complete_and_refine(study):
    assert [len(r.force_x) for r in study.runs] == [25, 25, 25]
    elements = [r.elements[0] for r in study.runs]
    assert elements[0] < elements[1] < elements[2]
    assert np.all(study.forces > 0.0)  # ball 2 pushed along -x: the contact force is +x


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError, reason="measured: F_x = 121452, "
                   "113297, 102039 N, the differences grow (|d2 / d1| = 1.38): tet4 at "
                   "nu = 0.49 locks and these meshes are not in the asymptotic range "
                   "(docs/validation.md)")
def test_force_differences_shrink(study):
    d = np.abs(study.differences)
    assert d[1] < d[0], f"F_x = {study.forces} N: the differences do not shrink"
