"""What reuse across steps could save on the W1 system (docs/performance.md, "Threads,
second round"): the parts of one AMG setup (what reusing the aggregates would skip), and
the best case of Krylov recycling (deflated CG with Ritz vectors of the same matrix).

The system of benchmarks/bench_fem.py (Gmsh ball r = 0.05 m, size 3.3 mm, nu = 0.49,
the right half of the surface driven: the W1 source's size). CPU time of this thread
(``time.thread_time``), best of ``--repeat``, BLAS held to one thread as in a run.

    .venv/bin/python benchmarks/bench_reuse.py [--size 0.0033] [--repeat 5] [--k 0,5,10,20,40]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp

from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.solve import DirichletSolver
from tetcontact.solve.base import _VCycle, single_threaded_blas
from tetcontact.solve.dirichlet import _reduce


def best(f, repeat: int) -> tuple[float, object]:
    """Smallest CPU time of ``repeat`` calls [s] and the last result."""
    ts, out = [], None
    for _ in range(repeat):
        t = time.thread_time()
        out = f()
        ts.append(time.thread_time() - t)
    return min(ts), out


def setup_parts(A: sp.bsr_matrix, B: np.ndarray, repeat: int) -> dict[str, float]:
    """CPU time [s] of each step of ``solve.hierarchy.smoothed_aggregation``'s first level,
    of the whole hierarchy and of the V-cycle operator."""
    from pyamg.aggregation import fit_candidates, standard_aggregation
    from pyamg.strength import symmetric_strength_of_connection

    from tetcontact.solve.hierarchy import smoothed_aggregation, spectral_radius_dinv_a

    out = {}
    out["strength"], C = best(lambda: symmetric_strength_of_connection(A, theta=0.0), repeat)
    out["aggregation"], (Agg, _) = best(lambda: standard_aggregation(C), repeat)
    out["tentative prolongator"], (T, _) = best(lambda: fit_candidates(Agg, B), repeat)
    dinv = 1.0 / A.diagonal()
    out["lanczos"], rho = best(lambda: spectral_radius_dinv_a(A, dinv), repeat)

    def smooth():
        DinvA = (sp.diags(dinv) @ A).tobsr(blocksize=A.blocksize)
        return (T - (4.0 / 3.0 / rho) * (DinvA @ T)).tobsr(blocksize=T.blocksize)

    out["prolongator smoothing"], P = best(smooth, repeat)
    out["galerkin RAP"], _ = best(
        lambda: P.T.tobsr(blocksize=(P.blocksize[1], P.blocksize[0])) @ A @ P, repeat)
    out["whole hierarchy"], ml = best(lambda: smoothed_aggregation(A, B, 300), repeat)
    out["v-cycle operator"], _ = best(lambda: _VCycle(ml, "symmetric", np.float64, "auto"),
                                      repeat)
    return out


def deflated_pcg(A, M, b, W=None, rtol=1e-10, maxiter=500, keep=False):
    """PCG with the initial guess and each preconditioned residual projected off span W
    (Saad, Yeung, Erhel and Guyomarc'h 2000); returns ``(x, iterations, alphas, betas,
    lanczos vectors)`` (the last three for the Ritz values when ``keep``)."""
    n = A.shape[0]
    x = np.zeros(n)
    if W is not None:
        AW = np.column_stack([A @ W[:, j] for j in range(W.shape[1])])
        Einv = np.linalg.inv(W.T @ AW)
        x = W @ (Einv @ (W.T @ b))
    r = b - A @ x
    z = M(r)
    if W is not None:
        z = z - W @ (Einv @ (AW.T @ z))
    p, rz, bn = z.copy(), r @ z, np.linalg.norm(b)
    alphas, betas, V = [], [], []
    it = 0
    while np.linalg.norm(r) > rtol * bn and it < maxiter:
        if keep:
            V.append(z / np.sqrt(rz))
        q = A @ p
        a = rz / (p @ q)
        x += a * p
        r -= a * q
        z = M(r)
        if W is not None:
            z = z - W @ (Einv @ (AW.T @ z))
        rz_new = r @ z
        alphas.append(a)
        betas.append(rz_new / rz)
        p = z + betas[-1] * p
        rz = rz_new
        it += 1
    return x, it, alphas, betas, V


def ritz(alphas, betas, V) -> tuple[np.ndarray, np.ndarray]:
    """Ritz values (ascending) and vectors of M^-1 A from the CG coefficients."""
    m = len(alphas)
    d = np.array([1 / alphas[0]] + [1 / alphas[j] + betas[j - 1] / alphas[j - 1]
                                    for j in range(1, m)])
    e = np.array([np.sqrt(betas[j]) / alphas[j] for j in range(m - 1)])
    w, Y = np.linalg.eigh(np.diag(d) + np.diag(e, 1) + np.diag(e, -1))
    return w, np.column_stack(V[:m]) @ Y


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=float, default=0.0033)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--k", default="0,5,10,20,40")
    args = ap.parse_args()

    from bench_fem import ball, surface_nodes

    points, cells = ball(0.05, args.size)
    K = StiffnessAssembler(cells, len(points)).assemble(points, Material(5e7, 0.49))
    surf = surface_nodes(cells)
    right = surf[points[surf, 0] > 0.0]
    fixed = (3 * right[:, None] + np.arange(3)).ravel()
    values = np.tile([1e-3, 0.0, 0.0], len(right))
    ds = DirichletSolver(points, solver="amg")
    ds.solve(K, fixed, values)
    amg = ds.backend
    A, B = amg.A, amg.built_near_null_space
    free = np.ones(K.shape[0], dtype=bool)
    free[fixed] = False
    uc = np.zeros(K.shape[0])
    uc[fixed] = values
    _, b = _reduce(sp.csr_matrix(K), free, uc)
    print(f"{len(points)} nodes, {A.shape[0]} free DOFs, {A.nnz} stored entries")
    with single_threaded_blas():
        parts = setup_parts(A, B, args.repeat)
        for name, t in parts.items():
            print(f"  {name:24s} {1e3 * t:8.2f} ms")
        skipped = parts["strength"] + parts["aggregation"]
        total = parts["whole hierarchy"] + parts["v-cycle operator"]
        print(f"  reusing the aggregates skips {1e3 * skipped:.2f} ms of {1e3 * total:.1f} ms "
              f"({100 * skipped / total:.1f} %)")
        M = _VCycle(amg.ml, "symmetric", np.float64, "auto").apply
        _, it, al, be, V = deflated_pcg(A, M, b, keep=True)
        w, X = ritz(al, be, V)
        print(f"  CG {it} iterations; smallest Ritz values of M^-1 A {np.round(w[:10], 3)}, "
              f"largest {w[-1]:.3f}")
        rng = np.random.default_rng(0)
        b2 = 1.3 * b + 0.2 * np.linalg.norm(b) / np.sqrt(len(b)) * rng.standard_normal(
            len(b)) * (b != 0)
        for k in (int(s) for s in args.k.split(",")):
            W = None if k == 0 else np.linalg.qr(X[:, :k])[0]
            its = [deflated_pcg(A, M, rhs, W)[1] for rhs in (b, b2)]
            print(f"  deflation k = {k:3d}: {its[0]} iterations (same b), {its[1]} (another b)")


if __name__ == "__main__":
    main()
