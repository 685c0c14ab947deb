"""The multithreaded re-assembly gives the former sequential sums bit for bit."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from tetcontact.fem import Material, StiffnessAssembler, kernels
from tetcontact.fem.tet4 import tet4_stiffness_upper

pytestmark = pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba is not installed")


@pytest.mark.parametrize("order", [1, 2])
def test_assembly_equals_the_sequential_sums_at_1_and_2_threads(order):
    from tetcontact.mesh.generate import generate_sphere

    mesh = generate_sphere((0.0, 0.0, 0.0), 0.05, 0.02, order=order)
    mat = Material(5e7, 0.49)
    asm = StiffnessAssembler(mesh.cells, mesh.n_points)
    p = mesh.points * (1.0 + 1e-3)
    if order == 1:
        ref = np.bincount(asm.scatter, weights=tet4_stiffness_upper(p, asm.cells, mat).ravel(),
                          minlength=asm.n_upper)
    else:
        rule = asm.element.stiffness_rule
        r, c = np.triu_indices(30)
        ref, bad, _, _ = kernels.upper_sum(
            p, asm.cells, asm.element.shape_gradients(rule.points), rule.weights,
            *mat.lame(), r, c, asm.scatter.reshape(mesh.n_cells, -1), asm.n_upper)
        assert bad == -1
    before = numba.get_num_threads()
    try:
        for n in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(n)
            K = asm.assemble(p, mat)
            assert K.data.tobytes() == ref[asm.full_to_upper].tobytes()
    finally:
        numba.set_num_threads(before)


def test_an_inverted_tet10_is_named():
    from tetcontact.errors import RunFailure
    from tetcontact.mesh.generate import generate_sphere

    mesh = generate_sphere((0.0, 0.0, 0.0), 0.05, 0.02, order=2)
    asm = StiffnessAssembler(mesh.cells, mesh.n_points)
    p = mesh.points.copy()
    e = 5
    a, b = mesh.cells[e, 0], mesh.cells[e, 1]
    p[[a, b]] = p[[b, a]]  # swaps two corners: element 5 (and its neighbours) invert
    with pytest.raises(RunFailure, match=r"element \d+ has a non-positive Jacobian"):
        asm.assemble(p, Material(5e7, 0.3))
