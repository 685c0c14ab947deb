"""The compiled tet10 re-assembly equals the NumPy path."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.errors import RunFailure
from tetcontact.fem import Material, StiffnessAssembler, kernels
from tetcontact.mesh.structured import add_midedge_nodes, box_tets

pytestmark = pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba is not installed")


def _mesh():
    points, cells = box_tets(4, upper=(0.02, 0.03, 0.01), jitter=0.2, seed=3)
    points, cells = add_midedge_nodes(points, cells)
    rng = np.random.default_rng(0)
    points = points + 2e-5 * rng.standard_normal(points.shape)  # curved (off-midpoint) edges
    return points, cells


def test_tet10_compiled_equals_numpy(monkeypatch):
    points, cells = _mesh()
    asm = StiffnessAssembler(cells, len(points))
    mat = Material(5e7, 0.3)
    fast = asm.assemble(points, mat)
    monkeypatch.setattr(kernels, "HAVE_NUMBA", False)
    ref = asm.assemble(points, mat)
    assert np.array_equal(fast.indptr, ref.indptr) and np.array_equal(fast.indices, ref.indices)
    np.testing.assert_allclose(fast.data, ref.data, rtol=0, atol=1e-13 * np.abs(ref.data).max())


def test_tet10_compiled_reports_the_inverted_element():
    points, cells = _mesh()
    asm = StiffnessAssembler(cells, len(points))
    bad = points.copy()
    e = 7
    bad[cells[e, 0]] = 2 * points[cells[e, 1:4]].mean(axis=0) - points[cells[e, 0]]  # flip
    with pytest.raises(RunFailure, match=r"element \d+ has a non-positive Jacobian"):
        asm.assemble(bad, Material(5e7, 0.3))
