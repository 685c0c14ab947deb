"""Detection + projection time per step on the paper's two-ball geometry.

Target: Gmsh ball R = 0.05 m, size 0.0033 m (~70 000 tets). Query: the surface nodes of
a second ball shifted along x so that the balls overlap by ``overlap`` [m], either
those inside the target's bounding box (what the step loop passes after its own
pre-selection) or larger caps of the source surface facing the target (300-3500 nodes,
to measure the scaling with the query count).

Run: ``.venv/bin/python benchmarks/bench_contact.py [--smoke]`` (``--smoke``: coarse
meshes, one repetition, for CI).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tetcontact.contact.detect import find_collision_nodes
from tetcontact.contact.project import project_to_surface
from tetcontact.contact.target import RigidTarget
from tetcontact.mesh.boundary import extract_boundary
from tetcontact.mesh.generate import generate_sphere


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--size", type=float, default=0.0033)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args(argv)
    size, repeat = (0.01, 1) if args.smoke else (args.size, args.repeat)
    R = 0.05

    t0 = time.perf_counter()
    tmesh = generate_sphere((0.0, 0.0, 0.0), R, size)
    t_mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    target = RigidTarget(tmesh)
    t_setup = time.perf_counter() - t0
    print(f"target: {target.n_tets} tets, {target.n_triangles} triangles, "
          f"layer thickness {target.layer_thickness * 1e3:.3f} mm; mesh {t_mesh:.1f} s, "
          f"RigidTarget {t_setup * 1e3:.0f} ms")

    source_surface = np.unique(extract_boundary(tmesh.cells[:, :4]))
    for overlap in (0.001, 0.002):
        shift = np.array([2 * R - overlap, 0.0, 0.0])
        xs = tmesh.points[source_surface] + shift  # the same mesh as the source ball
        lo, hi = target.bbox
        near = np.all((xs >= lo) & (xs <= hi), axis=1)
        cases = (
            ("in target bbox", xs[near]),
            ("cap x < R + 10 mm", xs[xs[:, 0] < R + 0.01]),
            ("cap x < R + 20 mm", xs[xs[:, 0] < R + 0.02]),
            ("facing hemisphere", xs[xs[:, 0] < shift[0]]),
        )
        for label, q in cases:
            hits = find_collision_nodes(target, q)
            t_det = _best(lambda q=q: find_collision_nodes(target, q), repeat)
            t_proj = _best(lambda q=q: project_to_surface(target, q), repeat)
            t_proj_hit = _best(lambda q=q, h=hits: project_to_surface(target, q[h.index]),
                               repeat)
            print(f"overlap {overlap * 1e3:.0f} mm, {label}: {len(q)} query nodes, "
                  f"{hits.index.size} collisions, {hits.n_tested} eq.(11) tests; "
                  f"detect {t_det * 1e3:.2f} ms, project all {t_proj * 1e3:.2f} ms, "
                  f"project collisions {t_proj_hit * 1e3:.2f} ms, "
                  f"detect + project {(t_det + t_proj) * 1e3:.2f} ms")
    # Detection on many candidates: 2000 points in a shell around the target surface.
    rng = np.random.default_rng(0)
    v = rng.normal(size=(2000, 3))
    q = v / np.linalg.norm(v, axis=1)[:, None] * rng.uniform(R - 0.005, R + 0.005, (2000, 1))
    hits = find_collision_nodes(target, q)
    t_det = _best(lambda: find_collision_nodes(target, q), repeat)
    t_proj = _best(lambda: project_to_surface(target, q), repeat)
    print(f"shell |x| in R +- 5 mm: 2000 query nodes, {hits.index.size} collisions, "
          f"{hits.n_tested} eq.(11) tests; detect {t_det * 1e3:.2f} ms, project all "
          f"{t_proj * 1e3:.2f} ms, detect + project {(t_det + t_proj) * 1e3:.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
