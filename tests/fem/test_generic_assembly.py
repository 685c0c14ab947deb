"""Assembly is generic over the element: the element declares its stiffness rule,
kernel and scatter layout; the generic (quadrature) kernel is the reference of tet4's
fast path (that no module of fem/ or io/ branches on the element order:
``tests/test_layers.py``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tetcontact.elements import ELEMENTS, TET4, TET10
from tetcontact.fem import Material, StiffnessAssembler, kernels
from tetcontact.fem.kinematics import shape_gradients_at
from tetcontact.fem.stiffness import STIFFNESS_KERNELS, element_stiffness
from tetcontact.mesh.structured import add_midedge_nodes, box_tets

MAT = Material(5e7, 0.3)
VOLUME = [e for e in ELEMENTS.values() if e.dim == 3]


def _mesh(element):
    p, c = box_tets(3, upper=(0.02, 0.03, 0.01), jitter=0.2, seed=4)
    if element.n_nodes == 10:
        p, c = add_midedge_nodes(p, c)
        p = p + 1e-5 * np.random.default_rng(2).standard_normal(p.shape)  # curved edges
    return p, c


@pytest.mark.parametrize("element", VOLUME, ids=lambda e: e.name)
def test_every_element_declares_a_known_kernel_and_an_exact_stiffness_rule(element):
    assert element.stiffness_kernel in STIFFNESS_KERNELS
    assert element.scatter_layout in ("entry_major", "element_major")
    # on a straight-sided element grad N . grad N is of degree stiffness_degree: the rule
    # integrates it as the 64-point rule does
    p, c = box_tets(1, jitter=0.2, seed=1)
    if element.n_nodes == 10:
        p, c = add_midedge_nodes(p, c)
    K = element_stiffness(p, c, element, MAT)
    fine = dataclasses.replace(element, stiffness_degree=5)
    np.testing.assert_allclose(K, element_stiffness(p, c, fine, MAT), rtol=0,
                               atol=1e-12 * np.abs(K).max())


@pytest.mark.parametrize("layout", ["element_major", "entry_major"])
def test_tet4_fast_path_equals_the_generic_kernel(layout):
    p, c = _mesh(TET4)
    fast = StiffnessAssembler(c, len(p)).assemble(p, MAT)
    generic = dataclasses.replace(TET4, stiffness_kernel="quadrature", scatter_layout=layout)
    ref = StiffnessAssembler(c, len(p), element=generic).assemble(p, MAT)
    assert np.array_equal(fast.indices, ref.indices)
    np.testing.assert_allclose(fast.data, ref.data, rtol=0, atol=1e-13 * np.abs(ref.data).max())


def test_tet10_in_either_layout_gives_the_same_matrix():
    p, c = _mesh(TET10)
    a = StiffnessAssembler(c, len(p)).assemble(p, MAT)
    other = dataclasses.replace(TET10, scatter_layout="entry_major")
    b = StiffnessAssembler(c, len(p), element=other).assemble(p, MAT)
    # the slots sum the same entries in another order (by position in the scatter map)
    np.testing.assert_allclose(a.data, b.data, rtol=0, atol=1e-14 * np.abs(a.data).max())


@pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba is not installed")
def test_compiled_jacobian_inverse_equals_numpy_and_inverts(monkeypatch):
    rng = np.random.default_rng(5)
    J = rng.standard_normal((200, 4, 3, 3)) + 3 * np.eye(3)
    Ji, det = kernels.jacobian_inverses(J)
    monkeypatch.setattr(kernels, "HAVE_NUMBA", False)
    Jn, dn = kernels.jacobian_inverses(J)
    assert Ji.tobytes() == Jn.tobytes() and det.tobytes() == dn.tobytes()
    np.testing.assert_allclose(J @ Ji, np.broadcast_to(np.eye(3), J.shape), atol=1e-12)
    np.testing.assert_allclose(det, np.linalg.det(J), rtol=1e-12)
    singular = np.zeros((1, 3, 3))
    _, d0 = kernels.jacobian_inverses(singular)
    assert d0[0] == 0.0


def test_affine_gradients_equal_the_pointwise_ones():
    p, c = _mesh(TET4)
    xi = TET4.rule(5).points
    g, det = shape_gradients_at(p, c, TET4, xi)
    pointwise = dataclasses.replace(TET4, affine=False)
    g2, det2 = shape_gradients_at(p, c, pointwise, xi)
    np.testing.assert_allclose(g, g2, rtol=1e-13, atol=1e-13 * np.abs(g).max())
    np.testing.assert_allclose(det, det2, rtol=1e-13)


@pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba is not installed")
@pytest.mark.parametrize("element", VOLUME, ids=lambda e: e.name)
def test_compiled_gradients_equal_the_numpy_path(element, monkeypatch):
    p, c = _mesh(element)
    xi = element.rule(5).points
    g, det = shape_gradients_at(p, c, element, xi)
    monkeypatch.setattr(kernels, "HAVE_NUMBA", False)
    g2, det2 = shape_gradients_at(p, c, element, xi)
    np.testing.assert_allclose(g, g2, rtol=0, atol=1e-14 * np.abs(g).max())
    np.testing.assert_allclose(det, det2, rtol=1e-14)
