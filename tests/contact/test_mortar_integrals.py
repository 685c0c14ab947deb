"""Dual mortar integrals (contact/mortar.py): partition of unity, overlap area, exactness
on non-matching meshes, the tri6 dual-times-quadratic integrals, cost."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tetcontact.contact.mortar import mortar_coupling, weighted_gap
from tetcontact.elements import TRI3, TRI6, TRI_DEGREE4
from tetcontact.mesh.boundary import extract_boundary
from tetcontact.mesh.structured import add_midedge_nodes, box_tets


def _block(n, lower, upper, order, seed):
    x, c = box_tets(n, lower, upper, jitter=0.2, seed=seed)
    if order == 2:
        x, c = add_midedge_nodes(x, c)
    return x, c


def _face_on(x, faces, axis, value):
    on = np.all(np.abs(x[faces[:, :3], axis] - value) < 1e-12, axis=1)
    return faces[on]


def _interface(ns, nm, order_s, order_m, gap=0.0):
    """Lower block (slave, n = ns) top face against the upper block (master) bottom."""
    xs, cs = _block(ns, (0, 0, 0), (1, 1, 0.5), order_s, 1)
    xm, cm = _block(nm, (0, 0, 0.5 + gap), (1, 1, 1), order_m, 2)
    fs = _face_on(xs, extract_boundary(cs), 2, 0.5)
    fm = _face_on(xm, extract_boundary(cm), 2, 0.5 + gap)
    return xs, fs, xm, fm


ORDERS = [(1, 1), (1, 2), (2, 1), (2, 2)]


@pytest.mark.parametrize("order_s,order_m", ORDERS)
@pytest.mark.parametrize("ns,nm", [(3, 5), (5, 3)])
def test_partition_of_unity_and_area(ns, nm, order_s, order_m):
    xs, fs, xm, fm = _interface(ns, nm, order_s, order_m)
    c = mortar_coupling(xs, fs, xm, fm, search_distance=0.1)
    rows = np.asarray(c.M.sum(axis=1)).ravel()
    assert np.abs(rows - c.d).max() < 1e-14
    assert abs(c.area - 1.0) < 1e-13
    assert abs(c.d.sum() - 1.0) < 1e-13 and abs(c.M.sum() - 1.0) < 1e-13
    assert np.abs(np.asarray(c.D_full.sum(axis=1)).ravel() - c.d).max() < 1e-14
    # multipliers on the corner nodes only; their normals are the interface normal
    assert np.isin(c.nodes, fs[:, :3]).all() and c.nodes.size == np.unique(fs[:, :3]).size
    assert np.allclose(c.normals, [0.0, 0.0, 1.0], atol=1e-14)
    # full coverage: d_j = int N_j (the biorthogonal dual basis), positive
    A = 0.5 * np.linalg.norm(np.cross(xs[fs[:, 1]] - xs[fs[:, 0]], xs[fs[:, 2]] - xs[fs[:, 0]]),
                             axis=1)
    intN = np.zeros(len(xs))
    np.add.at(intN, fs[:, :3].ravel(), np.repeat(A / 3.0, 3))
    assert np.abs(c.d - intN[c.nodes]).max() < 1e-15


def _slave_reference(xs, fs, f):
    """int psi_j f over the whole slave facets (degree-4 rule on each facet, no clipping):
    an independent reference for the clipped segment integrals."""
    xi = TRI_DEGREE4.points
    L = np.column_stack([1 - xi.sum(axis=1), xi])
    p = np.einsum("qa,kai->kqi", L, xs[fs[:, :3]])  # (k, q, 3) points
    A = 0.5 * np.linalg.norm(np.cross(xs[fs[:, 1]] - xs[fs[:, 0]], xs[fs[:, 2]] - xs[fs[:, 0]]),
                             axis=1)
    w = A[:, None] * TRI_DEGREE4.weights[None, :] / TRI_DEGREE4.weights.sum()
    val = w[:, :, None] * f(p)[:, :, None] * (4 * L[None, :, :] - 1)  # (k, q, 3)
    out = np.zeros(len(xs))
    np.add.at(out, fs[:, :3].ravel(), val.sum(axis=1).ravel())
    return out


@pytest.mark.parametrize("order_s,order_m", ORDERS)
def test_exact_on_non_matching_meshes(order_s, order_m):
    """sum_k M_jk f(x_k) = int psi_j f for every f the master interpolates exactly
    (linear; quadratic on tri6); for a linear f also = d_j f(x_j) (biorthogonality)."""
    xs, fs, xm, fm = _interface(4, 3, order_s, order_m)
    c = mortar_coupling(xs, fs, xm, fm, search_distance=0.1)

    def lin(p):
        return 0.3 + 1.7 * p[..., 0] - 0.9 * p[..., 1]

    def quad(p):
        return 0.3 + p[..., 0] ** 2 - 2.0 * p[..., 0] * p[..., 1] + 0.5 * p[..., 1] ** 2

    mf = c.M @ lin(xm)
    assert np.abs(mf - c.d * lin(xs[c.nodes])).max() < 1e-14
    assert np.abs(mf - _slave_reference(xs, fs, lin)[c.nodes]).max() < 1e-14
    if order_m == 2:
        ref = _slave_reference(xs, fs, quad)[c.nodes]
        assert np.abs(c.M @ quad(xm) - ref).max() < 1e-14
    if order_s == 2:  # the slave side against its own quadratic shapes, same integrals
        ref = _slave_reference(xs, fs, quad)[c.nodes]
        assert np.abs(c.D_full @ quad(xs) - ref).max() < 1e-14


def test_tri6_dual_times_quadratic_on_one_facet():
    """int (4 L_1 - 1) N_k over a tri6 facet of area A: corners 2A/15, -A/15, -A/15,
    mid-edge nodes A/5 (edges at corner 1) and -A/15 (opposite edge), by the monomial
    integrals int L^a = 2 A a! / (a + 2)!."""
    xs = np.array([[0, 0, 0], [2, 0, 0], [0, 1, 0], [1, 0, 0], [1, 0.5, 0], [0, 0.5, 0.0]])
    fs = np.array([[0, 1, 2, 3, 4, 5]])
    xm = np.array([[-1, -1, 0.1], [-1, 3, 0.1], [3, -1, 0.1]])
    fm = np.array([[0, 1, 2]])
    assert TRI6.n_nodes == 6 and TRI3.n_nodes == 3
    c = mortar_coupling(xs, fs, xm, fm, search_distance=1.0)
    A = 1.0
    D = c.D_full.toarray()
    assert np.allclose(D[0], [2 * A / 15, -A / 15, -A / 15, A / 5, -A / 15, A / 5],
                       rtol=0, atol=1e-15)
    assert np.allclose(c.d, A / 3, rtol=0, atol=1e-15)
    assert abs(c.area - A) < 1e-15
    # the master plane is 0.1 above: each weighted gap is d_j * 0.1
    assert np.allclose(weighted_gap(c, xs, xm), 0.1 * c.d, rtol=1e-13)


def test_partial_overlap_and_translation():
    """A master square shifted by (0.5, 0.25): overlap 0.5 x 0.75; a common translation
    of both bodies leaves every weighted gap unchanged; a master lift by h adds h d_j."""
    xs, fs, xm, fm = _interface(4, 3, 1, 1, gap=0.02)
    xm = xm + [0.5, 0.25, 0.0]
    c = mortar_coupling(xs, fs, xm, fm, search_distance=0.1)
    assert abs(c.area - 0.375) < 1e-13
    rows = np.asarray(c.M.sum(axis=1)).ravel()
    assert np.abs(rows - c.d).max() < 1e-15
    g = weighted_gap(c, xs, xm)
    assert np.allclose(g, 0.02 * c.d, rtol=0, atol=1e-15)
    t = np.array([0.3, -0.2, 0.7])
    assert np.allclose(weighted_gap(c, xs + t, xm + t), g, rtol=0, atol=1e-15)
    assert np.allclose(weighted_gap(c, xs, xm + [0, 0, 0.01]), g + 0.01 * c.d, rtol=0,
                       atol=1e-15)


def test_far_and_back_facing_pairs_are_not_coupled():
    xs, fs, xm, fm = _interface(3, 3, 1, 1, gap=0.3)
    assert mortar_coupling(xs, fs, xm, fm, search_distance=0.1).segments == 0
    xs, fs, xm, fm = _interface(3, 3, 1, 1)
    back = mortar_coupling(xs, fs, xm, fm[:, [0, 2, 1]], search_distance=0.1)
    assert back.segments == 0 and back.nodes.size == 0


def test_curved_interface_cost():
    """Two touching spheres of radius 0.05 m, ~3 mm facets (the two-balls size, ~1.2e4
    nodes a ball; only the cap within 8 mm of the contact is passed): the coupling is
    computed well below a second (target 0.1 s; the machine is shared, so the assertion
    is loose and the measured figure goes to docs/performance.md)."""
    from tetcontact.mesh.generate import generate_cached

    a = generate_cached("sphere", center=(0.0, 0.0, 0.0), radius=0.05, size=0.00328)
    b = generate_cached("sphere", center=(0.1, 0.0, 0.0), radius=0.05, size=0.0033)
    fa, fb = extract_boundary(a.cells), extract_boundary(b.cells)
    ca = a.points[fa].mean(axis=1)
    cb = b.points[fb].mean(axis=1)
    fa = fa[ca[:, 0] > 0.05 - 0.008]
    fb = fb[cb[:, 0] < 0.05 + 0.008]
    mortar_coupling(b.points, fb, a.points, fa, search_distance=0.004)  # compile / warm
    t0 = time.perf_counter()
    c = mortar_coupling(b.points, fb, a.points, fa, search_distance=0.004)
    dt = time.perf_counter() - t0
    rows = np.asarray(c.M.sum(axis=1)).ravel()
    assert np.abs(rows - c.d).max() < 1e-15
    assert c.segments > 100
    assert dt < 1.0, dt
