"""The compiled tet4 element kernel gives the NumPy fast path's entries bit for bit, at 1
and 2 threads, and names an inverted element as it does."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from tetcontact.errors import RunFailure
from tetcontact.fem import Material, kernels
from tetcontact.fem.tet4 import (
    TET4_UPPER_COLS,
    TET4_UPPER_ROWS,
    tet4_stiffness,
    tet4_stiffness_upper,
    tet4_stiffness_upper_compiled,
)
from tetcontact.mesh.structured import box_tets

pytestmark = pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba is not installed")


@pytest.mark.parametrize(("n", "jitter", "scale"), [(6, 0.0, 1.0), (12, 0.2, 0.05),
                                                     (8, 0.24, 3e-4)])
def test_the_same_bits_as_the_numpy_path(n, jitter, scale):
    pts, cells = box_tets(n, jitter=jitter, seed=n)
    pts = pts * scale + np.array([0.3, -0.1, 2.0]) * scale
    mat = Material(5e7, 0.49)
    ref = tet4_stiffness_upper(pts, cells, mat)
    before = numba.get_num_threads()
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            got = tet4_stiffness_upper_compiled(pts, cells, mat)
            assert got.shape == ref.shape and got.tobytes() == ref.tobytes()
    finally:
        numba.set_num_threads(before)
    # and the full element matrices (another formula, batched matmul) to 1e-14
    full = tet4_stiffness(pts, cells, mat)[:, TET4_UPPER_ROWS, TET4_UPPER_COLS].T
    assert np.abs(got - full).max() <= 1e-14 * np.abs(full).max()


def test_an_inverted_element_is_named_as_by_the_numpy_path():
    pts, cells = box_tets(4)
    cells = cells.copy()
    cells[7, [1, 2]] = cells[7, [2, 1]]
    cells[11, [0, 3]] = cells[11, [3, 0]]
    mat = Material(5e7, 0.3)
    with pytest.raises(RunFailure) as numpy_error:
        tet4_stiffness_upper(pts, cells, mat)
    with pytest.raises(RunFailure) as compiled_error:
        tet4_stiffness_upper_compiled(pts, cells, mat)
    assert str(compiled_error.value) == str(numpy_error.value)
    assert "element 7 " in str(compiled_error.value)
