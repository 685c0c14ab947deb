"""Structured box meshes (Kuhn split into 6 tets per cube, optional jitter) for tests and
benchmarks: no Gmsh needed."""

from __future__ import annotations

import numpy as np

from tetcontact.elements import TET10

__all__ = ["box_tets", "box_grid_tets", "add_midedge_nodes"]

# Kuhn split of the unit cube into 6 positively oriented tets around the 0-7 diagonal.
_CUBE_TETS = np.array(
    [[0, 1, 3, 7], [0, 3, 2, 7], [0, 2, 6, 7], [0, 6, 4, 7], [0, 4, 5, 7], [0, 5, 1, 7]]
)


def box_tets(
    n: int,
    lower: tuple[float, float, float] = (0.0, 0.0, 0.0),
    upper: tuple[float, float, float] = (1.0, 1.0, 1.0),
    jitter: float = 0.0,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Structured box of ``n^3`` cubes, 6 tets each; interior nodes jittered.

    Args:
        n: Cubes per side. lower, upper: Box corners [m].
        jitter: Random interior-node shift as a fraction of the cube size (< 0.25 keeps
            all tets positive); boundary nodes stay on their faces (moved in-plane).
        seed: Random seed.

    Returns:
        ``(points (n+1)^3 x 3 [m], cells (6 n^3, 4))``.
    """
    P, cells = box_grid_tets((n, n, n), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    if jitter:
        rng = np.random.default_rng(seed)
        d = rng.uniform(-jitter, jitter, P.shape) / n
        on_face = (P <= 0.0) | (P >= 1.0)
        d[on_face] = 0.0  # keep boundary nodes on their faces
        P = P + d
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    return lo + P * (hi - lo), cells


def box_grid_tets(divisions, lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """Structured box of ``nx * ny * nz`` cuboids, 6 tets each (the Kuhn split above).

    Args:
        divisions: Cuboids along x, y and z ``shape=(3,)`` int, each >= 1.
        lower, upper: Box corners [m] ``shape=(3,)``.

    Returns:
        ``(points ((nx+1)(ny+1)(nz+1), 3) [m], cells (6 nx ny nz, 4))``.
    """
    n = [int(d) for d in divisions]
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    axes = [np.linspace(lo[k], hi[k], n[k] + 1) for k in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    P = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    idx = np.arange(P.shape[0]).reshape(n[0] + 1, n[1] + 1, n[2] + 1)
    i, j, k = (a.ravel() for a in np.meshgrid(*(np.arange(m) for m in n), indexing="ij"))
    corners = np.stack(
        [idx[i + a, j + b, k + c] for c in (0, 1) for b in (0, 1) for a in (0, 1)], axis=1
    )
    return P, corners[:, _CUBE_TETS].reshape(-1, 4).astype(np.int64)


def add_midedge_nodes(points: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tet4 -> tet10 with straight edges (Gmsh order), shared mid-edge nodes.

    Returns ``(points (n + n_edges, 3), cells (m, 10))``.
    """
    e = np.sort(cells[:, TET10.edges].reshape(-1, 2), axis=1)
    uniq, inv = np.unique(e, axis=0, return_inverse=True)
    mid = 0.5 * (points[uniq[:, 0]] + points[uniq[:, 1]])
    new = len(points) + inv.reshape(len(cells), 6)
    return np.vstack([points, mid]), np.hstack([cells, new]).astype(np.int64)
