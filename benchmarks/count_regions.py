"""Parallel regions (fork-join barriers) per CG iteration of the AMG-CG solve.

Every ``prange`` loop is one parallel region: the pool's threads start it together and
wait for each other at its end. On a machine whose cores are shared with other jobs each
region can cost a scheduler time slice (docs/performance.md, "Under load"), so their
number per iteration is what exposes a solve to the load. Counted, not timed (valid on a
busy machine): the compiled kernels of ``solve/parallel.py`` and ``solve/smoothers.py``
are wrapped by counters (a multicolour sweep opens one region per colour) for one solve
of the ball of ``benchmarks/bench_fem.py`` with the paper's boundary conditions.

    .venv/bin/python benchmarks/count_regions.py [--size 0.0033]
"""

from __future__ import annotations

import argparse
import collections
import json

import numpy as np

from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.solve import DirichletSolver, parallel, smoothers


def wrap(module, name: str, counts: collections.Counter, colours: bool = False) -> None:
    """Replace ``module.name`` by a counting wrapper (regions: 1 per call, or per colour)."""
    kernel = getattr(module, name)

    def counted(*args):
        # colour sweeps: args (..., rows, offsets, reverse): one region per colour
        counts[name] += (args[-2].size - 1) if colours else 1
        return kernel(*args)

    setattr(module, name, counted)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=float, default=0.0033)
    args = ap.parse_args()
    from bench_fem import ball, surface_nodes

    counts: collections.Counter = collections.Counter()
    for name in ("_dot", "_cg_update", "_xpby", "_csr_matvec", "_bsr3_matvec", "_bsr_matvec"):
        wrap(parallel, name, counts)
    for name in ("_colour_sweep3", "_colour_sweep"):
        wrap(smoothers, name, counts, colours=True)
    points, cells = ball(0.05, args.size)
    K = StiffnessAssembler(cells, len(points)).assemble(points, Material(5e7, 0.49))
    surf = surface_nodes(cells)
    right = surf[points[surf, 0] > 0.0]
    fixed = (3 * right[:, None] + np.arange(3)).ravel()
    values = np.tile([1e-3, 0.0, 0.0], len(right))
    ds = DirichletSolver(points, solver="amg")
    ds.solve(K, fixed, values)  # builds the hierarchy (its set-up products counted apart)
    counts.clear()
    ds.warm_start = False
    info = ds.solve(K, fixed, values * 1.01)
    its = max(1, int(info.iterations))
    total = sum(counts.values())
    out = {"unknowns": int(K.shape[0]), "cg_iterations": its, "regions": dict(counts),
           "regions_per_iteration": total / its}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
