"""Contact-surface costs at the two-balls size: build, update(x), output-step projection.

Target: Gmsh ball R = 0.05 m, size 3.28 mm (the W1 target). The output fields project
every source surface node (ball 2, size 3.3 mm, 1 mm away) onto it each step; most of
them are far from the target. Times are per-thread CPU time (``time.thread_time``), best
of ``--repeat``, so that other jobs on the machine matter less.

Run: ``.venv/bin/python benchmarks/bench_surface.py [--smoke]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tetcontact.contact.project import min_signed_distance, project_to_surface
from tetcontact.contact.surface import ContactSurface
from tetcontact.contact.target import RigidTarget
from tetcontact.mesh.boundary import extract_boundary
from tetcontact.mesh.generate import generate_sphere


def _cpu_seconds(fn) -> float:
    t0 = time.thread_time()
    fn()
    return time.thread_time() - t0


def _best(fn, repeat: int) -> float:
    return min(_cpu_seconds(fn) for _ in range(repeat))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args(argv)
    size, repeat = (0.01, 1) if args.smoke else (0.00328, args.repeat)
    R = 0.05
    tmesh = generate_sphere((0.0, 0.0, 0.0), R, size)
    smesh = generate_sphere((2 * R + 0.001, 0.0, 0.0), R, size * 0.0033 / 0.00328)
    q = smesh.points[np.unique(extract_boundary(smesh.cells))]

    t_build = _best(lambda: RigidTarget(tmesh), max(1, repeat // 3))
    target = RigidTarget(tmesh)
    project_to_surface(target, q[:10])  # compile / load the kernel
    t_proj = _best(lambda: project_to_surface(target, q), repeat)
    # the smallest gap alone (a step without a VTU), at rest and 20 mm further in
    t_min = _best(lambda: min_signed_distance(target, q), repeat)
    q_in = q - np.array([0.02, 0.0, 0.0])
    t_proj_in = _best(lambda: project_to_surface(target, q_in), repeat)
    t_min_in = _best(lambda: min_signed_distance(target, q_in), repeat)
    same = all(min_signed_distance(target, x) == project_to_surface(target, x)
               .signed_distance.min() for x in (q, q_in))
    surface = ContactSurface(tmesh)
    moved = tmesh.points + np.array([1e-4, 0.0, 0.0])
    t_update = _best(lambda: surface.update(moved), repeat)

    def update_tri():
        surface.update(moved)
        _ = surface.tri_tree

    def update_all():
        surface.update(moved)
        _ = surface.tri_tree, surface.tet_tree, surface.layer_tree

    t_tri = _best(update_tri, repeat)
    t_all = _best(update_all, repeat)
    print(f"target: {target.n_tets} tets, {target.n_triangles} triangles; "
          f"{len(q)} source surface nodes")
    print(f"RigidTarget build {t_build * 1e3:.1f} ms; update {t_update * 1e3:.1f} ms, "
          f"+ triangle tree {t_tri * 1e3:.1f} ms, + all trees {t_all * 1e3:.1f} ms")
    print(f"project every source surface node {t_proj * 1e3:.1f} ms")
    print(f"smallest gap only (min_signed_distance) {t_min * 1e3:.1f} ms; 20 mm further "
          f"in: every node {t_proj_in * 1e3:.1f} ms, smallest gap {t_min_in * 1e3:.1f} ms; "
          f"the same value: {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
