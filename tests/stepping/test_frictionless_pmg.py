"""The tet10 p-multigrid level in the rotated DOFs of the frictionless stepper."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.solve import base, smoothers
from tetcontact.solve.dirichlet import DirichletSolver
from tetcontact.validation.hertz import HertzCase, run_hertz

# 5 mm near the contact (the Hertz check's 3 mm mesh is test_coarse_hertz_tet10_plane): what is
# compared is the solver with and without the p-level, on the same tet10 active-set path
CASE = HertzCase("plane", 2, 0.3, fine=0.005, coarse=0.015, zone=0.014)


def test_rotated_p_coarsening_changes_the_solver_not_the_answer(monkeypatch):
    if not smoothers.HAVE_NUMBA:
        pytest.skip("numba is not installed")
    used = []
    orig = base.AMGSolver.factor

    def spy(self, A, hints=None):
        builds = self.builds
        orig(self, A, hints)
        if self.builds > builds:  # a hierarchy was built: with the rotated coarsening?
            c = self.coarsening
            used.append(c is not None)
            if c is not None:  # the rigid-body modes are reproduced in the rotated frames
                assert c.interpolation.shape == (A.shape[0], c.near_null_space.shape[0])

    monkeypatch.setattr(base.AMGSolver, "factor", spy)
    with_pmg = run_hertz(CASE, (1e-3,), compliance=False)
    assert used and all(used)
    monkeypatch.setattr(DirichletSolver, "_p1_coarsening", lambda self: None)
    used.clear()
    plain = run_hertz(CASE, (1e-3,), compliance=False)
    assert used and not any(used)
    np.testing.assert_allclose(with_pmg.force, plain.force, rtol=1e-7)
    assert with_pmg.iterations == plain.iterations  # the same active-set path
