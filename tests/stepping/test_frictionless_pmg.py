"""The tet10 p-multigrid level in the rotated DOFs of the frictionless stepper."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.solve import smoothers
from tetcontact.stepping import frictionless
from tetcontact.validation.hertz import HertzCase, run_hertz

CASE = HertzCase("plane", 2, 0.3, fine=0.003, coarse=0.015, zone=0.014)


def test_rotated_p_coarsening_changes_the_solver_not_the_answer(monkeypatch):
    if not smoothers.HAVE_NUMBA:
        pytest.skip("numba is not installed")
    used = []
    orig = frictionless.FrictionlessStepper._p_coarsening

    def spy(self, R, free):
        out = orig(self, R, free)
        used.append(out is not None)
        if out is not None:  # the rigid-body modes are reproduced in the rotated frames
            P, B = out
            assert P.shape[1] == B.shape[0]
        return out

    monkeypatch.setattr(frictionless.FrictionlessStepper, "_p_coarsening", spy)
    with_pmg = run_hertz(CASE, (1e-3,), compliance=False)
    assert used and all(used)
    monkeypatch.setattr(frictionless.FrictionlessStepper, "_p_coarsening",
                        lambda self, R, free: None)
    plain = run_hertz(CASE, (1e-3,), compliance=False)
    np.testing.assert_allclose(with_pmg.force, plain.force, rtol=1e-7)
    assert with_pmg.iterations == plain.iterations  # the same active-set path
