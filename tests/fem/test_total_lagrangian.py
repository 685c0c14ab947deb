"""The compiled total-Lagrangian tangent: the same matrix as the NumPy element tangents,
the derivative of the internal force, and rejected inverted iterates."""

from __future__ import annotations

import numpy as np
import pytest

from tetcontact.fem import assemble_internal_force, element_tangents
from tetcontact.fem.total_lagrangian import InvertedIterate, TotalLagrangian
from tetcontact.materials import NeoHookean
from tetcontact.mesh.structured import add_midedge_nodes, box_tets

MAT = NeoHookean(5.0e7, 0.45)


def _mesh(order):
    p, c = box_tets(3, upper=(0.02, 0.03, 0.01), jitter=0.2, seed=1)
    return add_midedge_nodes(p, c) if order == 2 else (p, c)


@pytest.mark.parametrize("order", [1, 2])
def test_compiled_tangent_is_the_numpy_tangent_and_the_force_derivative(order):
    p, c = _mesh(order)
    tl = TotalLagrangian(p, c, MAT)
    u = 3e-4 * np.random.default_rng(0).standard_normal(p.size)
    K = tl.tangent(u)
    ref = tl.assembler.assemble_elements(element_tangents(p, c, u, MAT))
    assert abs(K - ref).max() <= 1e-14 * abs(ref).max()
    assert np.array_equal(K.indices, ref.indices) and np.array_equal(K.indptr, ref.indptr)
    assert np.array_equal(tl.tangent(u).data, K.data)  # deterministic: same bits again
    f = tl.internal_force(u)
    assert np.abs(f - assemble_internal_force(p, c, u, MAT)).max() <= 1e-12 * np.abs(f).max()
    du = 1e-8 * np.random.default_rng(1).standard_normal(p.size)
    fd = (tl.internal_force(u + du) - tl.internal_force(u - du)) / 2.0
    assert np.abs(fd - K @ du).max() <= 1e-5 * np.abs(K @ du).max()


def test_inverted_iterate_names_the_element():
    p, c = _mesh(1)
    tl = TotalLagrangian(p, c, MAT)
    u = np.zeros_like(p)
    e = 7
    u[c[e, 0]] = 2 * (p[c[e, 1:4]].mean(axis=0) - p[c[e, 0]])  # push a corner through
    with pytest.raises(InvertedIterate) as exc:
        tl.internal_force(u.ravel())
    assert exc.value.count >= 1 and exc.value.min_J <= 0.0
    assert c[exc.value.element, 0] == c[e, 0] or c[e, 0] in c[exc.value.element]


def test_measures_of_a_stretch():
    p, c = _mesh(2)
    tl = TotalLagrangian(p, c, MAT)
    la = 1.2
    u = (p * np.array([0.0, 0.0, la - 1.0])).ravel()
    m = tl.measures(u, MAT.cauchy_stress)
    sig = MAT.cauchy_stress(np.diag([1.0, 1.0, la]))
    vm = abs(sig[2, 2] - sig[0, 0])
    assert np.allclose(m.J, la, rtol=1e-12)
    assert np.allclose(m.log_strain, np.log(la), rtol=1e-12)
    assert np.allclose(m.von_mises, vm, rtol=1e-10)


@pytest.mark.parametrize("order", [1, 2])
def test_deformation_gradients_sum_the_nodes_in_order(order):
    """F = I + grad_X u: each entry the sum over the element's nodes in node order from
    0, then + I (the compiled kernel against that sum written out in NumPy), at one and
    at every thread count."""
    import numba

    p, c = _mesh(order)
    tl = TotalLagrangian(p, c, MAT)
    u = 3e-4 * np.random.default_rng(2).standard_normal(p.size)
    U = u.reshape(-1, 3)[tl.cells]  # (m, nn, 3)
    ref = np.zeros(tl.grads.shape[:2] + (3, 3))
    for a in range(tl.cells.shape[1]):
        ref += U[:, None, a, :, None] * tl.grads[:, :, a, None, :]
    ref += np.eye(3)
    threads = numba.get_num_threads()
    try:
        for n in sorted({1, threads}):
            numba.set_num_threads(n)
            F = tl.deformation_gradients(u)
            assert np.array_equal(F.view(np.int64), ref.view(np.int64))
    finally:
        numba.set_num_threads(threads)


@pytest.mark.parametrize("order", [1, 2])
def test_compiled_internal_force_is_the_weak_form_at_any_thread_count(order):
    """f_int from the compiled element forces: the NumPy contraction of P, the weights and
    the gradients to round-off, the same bits at one and at every thread count."""
    import numba

    p, c = _mesh(order)
    tl = TotalLagrangian(p, c, MAT)
    u = 1e-4 * np.random.default_rng(3).standard_normal(p.size)
    P = MAT.stress(tl.deformation_gradients(u))
    fe = np.einsum("mqij,mqaj->mai", P * tl.weights[:, :, None, None], tl.grads)
    ref = np.bincount(tl.dofs.ravel(), weights=fe.reshape(-1), minlength=tl.n_dofs)
    threads = numba.get_num_threads()
    out = []
    try:
        for n in sorted({1, threads}):
            numba.set_num_threads(n)
            out.append(tl.internal_force(u))
    finally:
        numba.set_num_threads(threads)
    assert abs(out[0] - ref).max() <= 1e-14 * abs(ref).max()
    assert all(f.tobytes() == out[0].tobytes() for f in out)
    assert np.allclose(out[0], assemble_internal_force(p, c, u, MAT), rtol=0,
                       atol=1e-12 * abs(ref).max())
