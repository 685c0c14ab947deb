"""The smoothed-aggregation hierarchy built from pyamg's components."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.mesh.structured import box_tets
from tetcontact.solve.base import _VCycle, rigid_body_modes
from tetcontact.solve.dirichlet import _reduce
from tetcontact.solve.hierarchy import smoothed_aggregation, spectral_radius_dinv_a


def _system(n=10, nu=0.45):
    points, cells = box_tets(n, upper=(0.1, 0.1, 0.1), jitter=0.2)
    K = StiffnessAssembler(cells, len(points)).assemble(points, Material(5e7, nu))
    bottom = np.flatnonzero(points[:, 2] < 1e-9)
    top = np.flatnonzero(points[:, 2] > 0.1 - 1e-9)
    free = np.ones(K.shape[0], dtype=bool)
    uc = np.zeros(K.shape[0])
    for nodes, v in ((bottom, (0.0, 0.0, 0.0)), (top, (1e-4, 0.0, -1e-3))):
        d = (3 * nodes[:, None] + np.arange(3)).ravel()
        free[d] = False
        uc[d] = np.tile(v, nodes.size)
    A, b = _reduce(K, free, uc)
    return A, b, rigid_body_modes(points)[free]


def test_spectral_radius_is_a_close_lower_bound():
    A, _, _ = _system(5)
    d = 1.0 / A.diagonal()
    exact = float(np.max(np.linalg.eigvals(np.diag(d) @ A.toarray()).real))
    est = spectral_radius_dinv_a(A, d)
    assert est <= exact * (1 + 1e-12)
    assert est >= 0.97 * exact


def _cg_iterations(A, b, ml):
    count = [0]
    x, info = spla.cg(A, b, rtol=1e-10, atol=0.0, M=_VCycle(ml), maxiter=500,
                      callback=lambda _x: count.__setitem__(0, count[0] + 1))
    assert info == 0
    return count[0], x


def test_same_method_as_pyamg():
    import pyamg

    A, b, B = _system()
    ours = smoothed_aggregation(A, B, max_coarse=30)
    np.random.seed(0)  # noqa: NPY002 - pyamg's Arnoldi start vector
    ref = pyamg.smoothed_aggregation_solver(A, B=B, strength=("symmetric", {"theta": 0.0}),
                                            smooth="jacobi", improve_candidates=None,
                                            max_coarse=30, coarse_solver="splu")
    assert [L.A.shape for L in ours.levels] == [L.A.shape for L in ref.levels]
    it_ours, x = _cg_iterations(A, b, ours)
    it_ref, x_ref = _cg_iterations(A, b, ref)
    assert abs(it_ours - it_ref) <= max(2, 0.1 * it_ref)
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-8 * np.abs(x_ref).max())


def test_deterministic():
    A, _, B = _system(6)
    m1, m2 = smoothed_aggregation(A, B, 30), smoothed_aggregation(A, B, 30)
    state = np.random.get_state()  # noqa: NPY002
    for L1, L2 in zip(m1.levels[:-1], m2.levels[:-1], strict=True):
        assert np.array_equal(L1.P.data, L2.P.data)
    assert np.array_equal(m1.levels[-1].A.toarray(), m2.levels[-1].A.toarray())
    # the global random state is not touched
    assert all(np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b
               for a, b in zip(state, np.random.get_state(), strict=True))  # noqa: NPY002


@pytest.mark.parametrize("smoother", ["symmetric", "forward-backward"])
def test_amg_solver_converges_with_both_smoothers(smoother):
    from tetcontact.solve.base import AMGSolver

    A, b, B = _system(8)
    s = AMGSolver(near_null_space=B, smoother=smoother)
    s.factor(A)
    x = s.solve(b)
    assert np.linalg.norm(b - A @ x) <= 1e-10 * np.linalg.norm(b) * 1.0001


def _tet10_box(n=6):
    from tetcontact.mesh.structured import add_midedge_nodes

    points, cells = box_tets(n, upper=(0.1, 0.1, 0.1), jitter=0.15)
    return add_midedge_nodes(points, cells)


def test_p1_interpolation_reproduces_linear_fields():
    from tetcontact.solve.hierarchy import p1_interpolation

    points, cells = _tet10_box(4)
    Pn, corners = p1_interpolation(cells, len(points))
    assert np.array_equal(corners, np.unique(cells[:, :4]))
    f = points @ np.array([1.0, -2.0, 0.5]) + 3.0  # linear field
    np.testing.assert_allclose(Pn @ f[corners], f, rtol=1e-14, atol=1e-14)


def test_tet10_p_multigrid_gives_the_same_solution_in_fewer_iterations():
    from tetcontact.solve.dirichlet import DirichletSolver

    points, cells = _tet10_box(6)
    K = StiffnessAssembler(cells, len(points)).assemble(points, Material(5e7, 0.49))
    bottom = np.flatnonzero(points[:, 2] < 1e-9)
    top = np.flatnonzero(points[:, 2] > 0.1 - 1e-9)
    dofs = np.r_[(3 * bottom[:, None] + np.arange(3)).ravel(),
                 (3 * top[:, None] + np.arange(3)).ravel()]
    vals = np.r_[np.zeros(3 * bottom.size), np.tile([1e-4, 0.0, -1e-3], top.size)]
    o = np.argsort(dofs)
    plain = DirichletSolver(points, "amg").solve(K, dofs[o], vals[o])
    pmg_solver = DirichletSolver(points, "amg", cells=cells)
    pmg = pmg_solver.solve(K, dofs[o], vals[o])
    assert pmg_solver.backend.coarsening is not None
    assert len(pmg_solver.backend.ml.levels[1].A.shape) == 2
    assert pmg_solver.backend.ml.levels[1].A.shape[0] == 3 * np.unique(
        cells[:, :4][~np.isin(cells[:, :4], np.r_[bottom, top])]).size
    np.testing.assert_allclose(pmg.u, plain.u, rtol=0, atol=1e-8 * np.abs(plain.u).max())
    assert pmg.iterations < plain.iterations


def test_mixed_precision_cycle_gives_the_double_answer():
    from tetcontact.solve import base, smoothers
    from tetcontact.solve.base import AMGSolver

    if not smoothers.HAVE_NUMBA:
        pytest.skip("numba is not installed (the mixed cycle needs the compiled sweeps)")
    A, b, B = _system(8)
    xs = {}
    for precision in ("mixed", "double"):
        s = AMGSolver(near_null_space=B, precision=precision)
        s.factor(A)
        xs[precision] = s.solve(b)
        assert np.linalg.norm(b - A @ xs[precision]) <= 1e-10 * np.linalg.norm(b) * 1.0001
        assert s._M.dtype_cycle == (np.float32 if precision == "mixed" else np.float64)
    np.testing.assert_allclose(xs["mixed"], xs["double"], rtol=0,
                               atol=1e-8 * np.abs(xs["double"]).max())
    with pytest.raises(Exception, match="precision"):
        AMGSolver(precision="half")
    # auto: double below MIXED_PRECISION_MIN_NNZ stored entries
    s = AMGSolver(near_null_space=B)
    s.factor(A)
    s.solve(b)
    assert A.nnz < base.MIXED_PRECISION_MIN_NNZ and s._M.dtype_cycle == np.float64


def _tied_boxes(n=6):
    """Two boxes side by side (x in [0, 0.1] and [0.1, 0.2]), the first held at x = 0,
    the second pressed at x = 0.2, tied at their coincident interface nodes in x only
    (as a frictionless contact's normal rows tie two bodies): ``(A, b, B, parts)`` of the
    reduced system, ``parts`` the box of each of its rows."""
    import scipy.sparse as sp

    p1, c1 = box_tets(n, upper=(0.1, 0.1, 0.1))
    p2 = p1 + [0.1, 0.0, 0.0]
    points = np.vstack([p1, p2])
    cells = np.vstack([c1, c1 + len(p1)])
    K = StiffnessAssembler(cells, len(points)).assemble(points, Material(5e7, 0.45))
    a = np.flatnonzero(np.isclose(p1[:, 0], 0.1))
    b_ = len(p1) + np.flatnonzero(np.isclose(p2[:, 0], 0.1))
    assert np.allclose(points[a], points[b_])
    k = float(K.diagonal().max())
    i, j = 3 * a, 3 * b_
    tie = sp.coo_matrix((np.r_[np.full(a.size, k), np.full(a.size, k), np.full(a.size, -k),
                               np.full(a.size, -k)], (np.r_[i, j, i, j], np.r_[i, j, j, i])),
                        shape=K.shape)
    K = (K + tie).tocsr()
    free = np.ones(K.shape[0], dtype=bool)
    uc = np.zeros(K.shape[0])
    for nodes, v in ((np.flatnonzero(np.isclose(points[:, 0], 0.0)), 0.0),
                     (np.flatnonzero(np.isclose(points[:, 0], 0.2)), -1e-4)):
        d = (3 * nodes[:, None] + np.arange(3)).ravel()
        free[d] = False
        uc[d] = np.where(d % 3 == 0, v, 0.0)
    A, rhs = _reduce(K, free, uc)
    parts = np.repeat(np.arange(2), 3 * len(p1))[free]
    return A, rhs, rigid_body_modes(points)[free], parts


def _mixed_aggregates(ml, parts):
    """Aggregates (over all levels) whose rows are of more than one part."""
    labels, mixed = parts[::3], 0
    for L in ml.levels[:-1]:
        agg = L.AggOp.tocsr()
        rows = np.repeat(np.arange(agg.shape[0]), np.diff(agg.indptr))
        lo = np.full(agg.shape[1], 2)
        hi = np.full(agg.shape[1], -1)
        np.minimum.at(lo, agg.indices, labels[rows])
        np.maximum.at(hi, agg.indices, labels[rows])
        mixed += int(np.sum(lo != hi))
        labels = lo
    return mixed


def test_parts_keep_every_aggregate_within_one_body():
    A, b, B, parts = _tied_boxes()
    plain = smoothed_aggregation(A, B, max_coarse=10)
    assert len(plain.levels) >= 3
    assert _mixed_aggregates(plain, parts) > 0  # the tie is strong enough to merge them
    split = smoothed_aggregation(A, B, max_coarse=10, parts=parts)
    assert len(split.levels) >= 3
    assert _mixed_aggregates(split, parts) == 0
    # still a preconditioner of the same system: CG reaches the direct solution
    x_ref = spla.spsolve(A.tocsc(), b)
    M = _VCycle(split)
    x, info = spla.cg(A, b, M=M, rtol=1e-10, maxiter=200)
    assert info == 0
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-7 * np.abs(x_ref).max())
