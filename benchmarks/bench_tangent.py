"""Finite-strain tangent assembly: the NumPy path (``StiffnessAssembler.assemble_tangent``
of ``fem/internal.element_tangents``) against the compiled one
(``fem.total_lagrangian.TotalLagrangian.tangent``), Neo-Hookean, on the paper's ball
(~66 500 tet4, size 0.0033 m) and a tet10 ball (size 0.0066 m).

    .venv/bin/python benchmarks/bench_tangent.py [--smoke]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tetcontact.fem import StiffnessAssembler
from tetcontact.fem.total_lagrangian import TotalLagrangian
from tetcontact.materials import NeoHookean
from tetcontact.mesh.generate import generate_cached


def _best(f, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    mat = NeoHookean(5e7, 0.45)
    cases = [(1, 0.012 if args.smoke else 0.0033), (2, 0.02 if args.smoke else 0.0066)]
    for order, size in cases:
        mesh = generate_cached("sphere", center=(0.0, 0.0, 0.0), radius=0.05, size=size,
                               order=order)
        X, cells = mesh.points, mesh.cells
        u = 1e-3 * np.sin(40.0 * X).ravel()  # a smooth, moderate deformation
        asm = StiffnessAssembler(cells, len(X))
        tl = TotalLagrangian(X, cells, mat, asm)
        tl.tangent(u)  # compile / load the cached kernel
        t_np, K_np = _best(lambda asm=asm, X=X, u=u: asm.assemble_tangent(X, u, mat),
                           args.repeat)
        t_c, K_c = _best(lambda tl=tl, u=u: tl.tangent(u), args.repeat)
        t_f, _ = _best(lambda tl=tl, u=u: tl.internal_force(u), args.repeat)
        diff = abs(K_np - K_c).max() / abs(K_np).max()
        print(f"tet{4 if order == 1 else 10}: {len(cells)} cells, tangent NumPy {t_np:.3f} s, "
              f"compiled {t_c:.3f} s ({t_np / t_c:.1f}x), internal force {t_f:.3f} s, "
              f"max rel. difference {diff:.1e}")


if __name__ == "__main__":
    main()
