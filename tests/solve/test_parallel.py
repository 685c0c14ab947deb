"""The multithreaded kernels: equal to SciPy / NumPy, the same bits at 1 and 2 threads."""

from __future__ import annotations

import numba
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tetcontact.solve import parallel, smoothers
from tetcontact.solve.parallel import ParallelMatrix, dot, pcg
from tetcontact.solve.smoothers import BlockGaussSeidel, colouring

pytestmark = pytest.mark.skipif(not parallel.HAVE_NUMBA, reason="numba is not installed")


def _at_threads(f):
    """``f()`` at 1 and at 2 threads (Numba's maximum if lower)."""
    before = numba.get_num_threads()
    out = []
    try:
        for n in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(n)
            out.append(f())
    finally:
        numba.set_num_threads(before)
    return out


def _spd_bsr(n_blocks: int, bs: int, seed: int = 0) -> sp.bsr_matrix:
    rng = np.random.default_rng(seed)
    N = n_blocks * bs
    M = sp.random(N, N, density=4.0 / N, random_state=seed, format="csr")
    A = (M @ M.T + sp.identity(N) * (1.0 + rng.random())).tocsr()
    return A.tobsr(blocksize=(bs, bs))


@pytest.mark.parametrize("shape", ["csr", (3, 3), (3, 6), (6, 3), (6, 6)])
def test_products_equal_scipy_and_do_not_depend_on_threads(shape):
    rng = np.random.default_rng(3)
    M = sp.random(600, 1200, density=0.01, random_state=4, format="csr")
    M = M if shape == "csr" else M.tobsr(blocksize=shape)
    x = rng.standard_normal(1200)
    y0 = rng.standard_normal(600)
    P = ParallelMatrix(M)
    runs = _at_threads(lambda: (P.matvec(x), _add(P, y0, x), P.residual(y0, x)))
    for a, b in zip(*runs, strict=True):
        assert a.tobytes() == b.tobytes()
    mv, add, res = runs[0]
    np.testing.assert_allclose(mv, M @ x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(add, y0 + M @ x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res, y0 - M @ x, rtol=1e-12, atol=1e-12)
    # single precision (the mixed V-cycle)
    P32 = ParallelMatrix(M, np.float32)
    np.testing.assert_allclose(P32.matvec(x.astype(np.float32)), M @ x, rtol=1e-4, atol=1e-4)


def _add(P, y0, x):
    y = y0.copy()
    P.add_matvec(y, x)
    return y


@pytest.mark.parametrize("n", [0, 1, 4095, 4096, 4097, 50_000])
def test_dot_is_chunked_and_thread_independent(n):
    rng = np.random.default_rng(n)
    x, y = rng.standard_normal(n), rng.standard_normal(n)
    a, b = _at_threads(lambda: dot(x, y))
    assert a == b
    assert a == pytest.approx(float(np.dot(x, y)), rel=1e-12, abs=1e-12)


def test_pcg_solves_and_counts_like_scipy():
    A = _spd_bsr(200, 3, seed=5).tocsr()
    b = np.random.default_rng(6).standard_normal(A.shape[0])
    d = 1.0 / A.diagonal()
    x, info, it = pcg(ParallelMatrix(A), b, None, lambda r: d * r, 1e-10, 1000)
    assert info == 0
    assert np.linalg.norm(b - A @ x) <= 1e-10 * np.linalg.norm(b) * 1.01
    count = [0]
    spla.cg(A, b, rtol=1e-10, atol=0.0, maxiter=1000, M=sp.diags(d),
            callback=lambda _: count.__setitem__(0, count[0] + 1))
    assert abs(it - count[0]) <= 1
    # the same bits at 1 and 2 threads, from a warm start too
    x0 = np.ones(A.shape[0])
    r1, r2 = _at_threads(lambda: pcg(ParallelMatrix(A), b, x0, lambda r: d * r, 1e-10, 1000))
    assert r1[0].tobytes() == r2[0].tobytes() and r1[2] == r2[2]


def test_pcg_keeps_a_good_warm_start_and_drops_a_bad_one():
    A = _spd_bsr(200, 3, seed=7).tocsr()
    x_true = np.random.default_rng(8).standard_normal(A.shape[0])
    b = A @ x_true
    d = 1.0 / A.diagonal()
    M = lambda r: d * r  # noqa: E731
    cold = pcg(ParallelMatrix(A), b, None, M, 1e-10, 1000)
    # near the answer: kept, and CG needs fewer iterations than from zero
    near = x_true + 1e-6 * np.random.default_rng(9).standard_normal(x_true.size)
    assert parallel.warm_start_helps(b, b - A @ near)
    warm = pcg(ParallelMatrix(A), b, near, M, 1e-10, 1000)
    assert warm[1] == 0 and warm[2] < cold[2]
    # a previous Newton correction, 10^4 times this one: worse than zero, so CG starts
    # from zero, the same bits as no warm start at all
    big = 1e4 * np.random.default_rng(10).standard_normal(x_true.size)
    assert not parallel.warm_start_helps(b, b - A @ big)
    dropped = pcg(ParallelMatrix(A), b, big, M, 1e-10, 1000)
    assert dropped[0].tobytes() == cold[0].tobytes() and dropped[2] == cold[2]


def test_pcg_reports_a_breakdown():
    A = sp.diags([1.0, -1.0, 2.0]).tocsr()  # indefinite
    x, info, _ = pcg(ParallelMatrix(A), np.array([0.0, 1.0, 0.0]), None, lambda r: r.copy(),
                     1e-10, 10)
    assert info == -1


@pytest.mark.parametrize("bs", [3, 6])
def test_colouring_is_proper_and_covers_every_row(bs):
    A = _spd_bsr(300, bs, seed=7)
    rows, offsets = colouring(A)
    assert np.array_equal(np.sort(rows), np.arange(300))
    colour = np.empty(300, int)
    for c in range(offsets.size - 1):
        colour[rows[offsets[c]:offsets[c + 1]]] = c
    r = np.repeat(np.arange(300), np.diff(A.indptr))
    off = r != A.indices
    assert not np.any(colour[r[off]] == colour[A.indices[off]])


@pytest.mark.parametrize("bs", [3, 6])
@pytest.mark.parametrize("sweep", ["symmetric", "forward", "backward"])
def test_multicolour_sweep_is_gauss_seidel_in_colour_order(bs, sweep):
    A = _spd_bsr(300, bs, seed=8)
    rows, _ = colouring(A)
    b = np.random.default_rng(9).standard_normal(A.shape[0])
    x0 = np.random.default_rng(10).standard_normal(A.shape[0])
    gs = BlockGaussSeidel(A, sweep, ordering="multicolour")
    assert gs.colours is not None

    def run():
        x = x0.copy()
        gs(x, b)
        return x

    x1, x2 = _at_threads(run)
    assert x1.tobytes() == x2.tobytes()
    # the natural sweep on the matrix renumbered by colour is the same smoother
    perm = (bs * rows[:, None] + np.arange(bs)).ravel()
    Ap = A.tocsr()[perm][:, perm].tobsr(blocksize=(bs, bs))
    Ap.sort_indices()
    xp = x0[perm].copy()
    BlockGaussSeidel(Ap, sweep)(xp, b[perm])
    np.testing.assert_allclose(x1[perm], xp, rtol=1e-10, atol=1e-12)


def test_auto_ordering_by_level_size(monkeypatch):
    A = _spd_bsr(300, 3, seed=11)
    assert BlockGaussSeidel(A, ordering="auto").colours is None
    monkeypatch.setattr(smoothers, "MULTICOLOUR_MIN_ROWS", 300)
    assert BlockGaussSeidel(A, ordering="auto").colours is not None
