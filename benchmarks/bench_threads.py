"""The multithreaded kernels at 1 and 2 threads (and the sequential paths they replace).

The system of benchmarks/bench_fem.py (Gmsh ball r = 0.05 m, size 3.3 mm, nu = 0.49,
the paper's boundary conditions: the W1 source's size), one AMG hierarchy; then, timed
at each thread count in the same process (the ratios are what to read on a shared
machine): re-assembly, the fine-level matrix-vector product (SciPy vs compiled), a dot
product (NumPy vs chunked), the V-cycle, the whole CG solve (SciPy ``cg`` vs ``pcg``) with
its iterations, and that the answers at 1 and N threads are the same bits.

    .venv/bin/python benchmarks/bench_threads.py [--size 0.0033] [--threads 1,2] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import time

import numba
import numpy as np
import scipy.sparse.linalg as spla

from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.solve import DirichletSolver
from tetcontact.solve.base import single_threaded_blas
from tetcontact.solve.parallel import ParallelMatrix, dot


def best(f, repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls [s] (the least disturbed on a shared machine)."""
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=float, default=0.0033)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default=None, help="write the numbers to this file")
    args = ap.parse_args()
    counts = [int(t) for t in args.threads.split(",")]

    from bench_fem import ball, surface_nodes

    points, cells = ball(0.05, args.size)
    mat = Material(5e7, 0.49)
    asm = StiffnessAssembler(cells, len(points))
    K = asm.assemble(points, mat)
    surf = surface_nodes(cells)
    right = surf[points[surf, 0] > 0.0]
    fixed = (3 * right[:, None] + np.arange(3)).ravel()
    values = np.tile([1e-3, 0.0, 0.0], len(right))
    ds = DirichletSolver(points, solver="amg")
    ds.solve(K, fixed, values)
    amg = ds.backend
    A = amg.A
    n = A.shape[0]
    rng = np.random.default_rng(0)
    x = rng.standard_normal(n)
    b = A @ rng.standard_normal(n)
    Ap = ParallelMatrix(A)
    amg._M = None
    print(f"{len(points)} nodes, {len(cells)} tets, {n} free DOFs, nnz {A.nnz}, "
          f"{len(amg.ml.levels)} levels")

    rows: dict[str, dict[int, float]] = {}
    answers = {}
    with single_threaded_blas():
        seq = {
            "matvec scipy": best(lambda: A @ x, args.repeat * 4),
            "dot numpy": best(lambda: np.dot(x, x), args.repeat * 20),
            "cg scipy (+ V-cycle)": None,
        }
        t = time.perf_counter()
        amg.solve(b)  # builds the V-cycle operator
        M = amg._M
        t = time.perf_counter()
        xs, _ = spla.cg(A, b, rtol=amg.rtol, atol=0.0, maxiter=2000, M=M)
        seq["cg scipy (+ V-cycle)"] = time.perf_counter() - t
        for nt in counts:
            numba.set_num_threads(nt)
            r = {
                "re-assembly": best(lambda: asm.assemble(points, mat), args.repeat),
                "matvec": best(lambda: Ap.matvec(x), args.repeat * 4),
                "dot": best(lambda: dot(x, x), args.repeat * 20),
                "V-cycle": best(lambda: M.apply(x), args.repeat * 2),
            }
            amg.ordering, amg._M = "natural", None
            u = amg.solve(b)
            r["cg (+ V-cycle)"] = best(lambda: amg.solve(b), max(2, args.repeat // 2))
            r["iterations"] = amg.iterations
            extra = []
            for ordering in ("multicolour", "auto"):
                amg.ordering, amg._M = ordering, None
                extra.append(amg.solve(b).copy())
                r[f"V-cycle {ordering}"] = best(lambda: amg._M.apply(x), args.repeat * 2)
                r[f"cg {ordering}"] = best(lambda: amg.solve(b), max(2, args.repeat // 2))
                r[f"iterations {ordering}"] = amg.iterations
                extra.append(amg._M.apply(x))
            amg.ordering, amg._M = "natural", None
            amg.solve(b)
            answers[nt] = (u.copy(), M.apply(x).copy(), asm.assemble(points, mat).data.copy(),
                           *extra)
            for k, v in r.items():
                rows.setdefault(k, {})[nt] = v
    same = all(all(np.array_equal(a, c) for a, c in zip(answers[counts[0]], answers[nt],
                                                          strict=True)) for nt in counts)
    print(f"{'kernel':24s}" + "".join(f"{nt:>10d} thr" for nt in counts) + "  speed-up")
    for k, v in rows.items():
        vals = [v[nt] for nt in counts]
        if k.startswith("iterations"):
            print(f"{k:24s}" + "".join(f"{x:>14d}" for x in vals))
            continue
        print(f"{k:24s}" + "".join(f"{x * 1e3:>11.3f} ms" for x in vals)
              + f"  {vals[0] / vals[-1]:.2f}x")
    for k, v in seq.items():
        print(f"{k:24s}{v * 1e3:>11.3f} ms (sequential path)")
    print(f"answers bitwise equal across thread counts: {same}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": {k: {str(a): b for a, b in v.items()} for k, v in rows.items()},
                       "sequential": seq, "bitwise_equal": same}, f, indent=1)


if __name__ == "__main__":
    main()
