"""Assembly and solve timings on the paper's ball (r = 0.05 m, ~70 000 tet4, nu = 0.49).

Boundary conditions as in the paper: surface nodes with x > centre have u_y = u_z = 0,
u_x = 1 mm. Prints meshing, first assembly, re-assembly on moved coordinates, one solve
per installed backend, peak memory. ``--smoke`` runs a small ball (for CI).

    .venv/bin/python benchmarks/bench_fem.py [--size 0.0033] [--smoke]
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from tetcontact.fem import Material, StiffnessAssembler
from tetcontact.solve import DirichletSolver, available_backends


def ball(radius: float, size: float) -> tuple[np.ndarray, np.ndarray]:
    try:
        from tetcontact.mesh.generate import generate_sphere

        mesh = generate_sphere((0.0, 0.0, 0.0), radius, size, order=1)
        return mesh.points, mesh.cells
    except ImportError:
        import gmsh

        gmsh.initialize()
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addSphere(0, 0, 0, radius)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMin", size)
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.model.mesh.generate(3)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        _, _, conn = gmsh.model.mesh.getElements(3)
        gmsh.finalize()
        order = np.argsort(tags)
        lookup = np.empty(int(tags.max()) + 1, dtype=np.int64)
        lookup[tags[order]] = np.arange(len(tags))
        points = coords.reshape(-1, 3)[order]
        return points, lookup[conn[0].astype(np.int64)].reshape(-1, 4)


def surface_nodes(cells: np.ndarray) -> np.ndarray:
    faces = np.sort(cells[:, [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]].reshape(-1, 3), axis=1)
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    return np.unique(uniq[counts == 1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=float, default=0.0033)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    size = 0.012 if args.smoke else args.size
    radius = 0.05

    t = time.perf_counter()
    points, cells = ball(radius, size)
    print(f"mesh: {len(points)} nodes, {len(cells)} tets, {time.perf_counter() - t:.2f} s")
    mat = Material(5e7, 0.49)

    t = time.perf_counter()
    asm = StiffnessAssembler(cells, len(points))
    t_setup = time.perf_counter() - t
    t = time.perf_counter()
    K = asm.assemble(points, mat)
    print(
        f"assembly: pattern+map {t_setup:.3f} s, first values {time.perf_counter() - t:.3f} s,"
        f" nnz {K.nnz}"
    )
    rng = np.random.default_rng(0)
    times = []
    for _ in range(args.repeat):
        moved = points + 1e-5 * rng.standard_normal(points.shape)
        t = time.perf_counter()
        asm.assemble(moved, mat)
        times.append(time.perf_counter() - t)
    print(
        f"re-assembly on moved coordinates: min {min(times):.3f} s, "
        f"mean {np.mean(times):.3f} s (target <= 0.15 s)"
    )

    surf = surface_nodes(cells)
    right = surf[points[surf, 0] > 0.0]
    fixed = (3 * right[:, None] + np.arange(3)).ravel()
    values = np.tile([1e-3, 0.0, 0.0], len(right))
    n_free = 3 * len(points) - fixed.size
    print(f"DOFs {3 * len(points)}, free {n_free}, prescribed {fixed.size}")

    ref = None
    for name in available_backends():
        if name == "superlu" and n_free > 30_000:
            print("superlu: skipped (REFERENCE.md: ~47 s at this size)")
            continue
        ds = DirichletSolver(points, solver=name, reuse_hierarchy=True, warm_start=False)
        r1 = ds.solve(K, fixed, values)
        # A second step: moved coordinates, re-assembled K, reused solver state.
        K2 = asm.assemble(points + r1.u.reshape(-1, 3) * 0.01, mat)
        ds.set_points(points)
        r2 = ds.solve(K2, fixed, values)
        err = (
            ""
            if ref is None
            else (
                f", max |u - u_{ref[0]}| / max|u| = "
                f"{np.abs(r1.u - ref[1]).max() / np.abs(ref[1]).max():.1e}"
            )
        )
        print(
            f"{name}: first solve {r1.seconds:.2f} s ({r1.iterations} it), "
            f"second (new K, kept state) {r2.seconds:.2f} s ({r2.iterations} it), "
            f"sum reaction x {r1.reactions[0::3].sum():.1f} N{err}"
        )
        if ref is None:
            ref = (name, r1.u)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (max RSS): {peak:.0f} MB")


if __name__ == "__main__":
    main()
