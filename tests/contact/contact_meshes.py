"""Small target meshes for the contact tests (Gmsh balls, Delaunay boxes)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from tetcontact.mesh.tetmesh import TetMesh


def gmsh_ball(radius: float, size: float, center=(0.0, 0.0, 0.0), order: int = 1) -> TetMesh:
    """A tet mesh of a ball through the Gmsh API (positively oriented corners)."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("ball")
        gmsh.model.occ.addSphere(*center, radius)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMin", size)
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.model.mesh.generate(3)
        if order == 2:
            gmsh.model.mesh.setOrder(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        etype = 4 if order == 1 else 11
        _, enodes = gmsh.model.mesh.getElementsByType(etype)
    finally:
        gmsh.finalize()
    points = coords.reshape(-1, 3)
    lookup = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    lookup[tags.astype(np.int64)] = np.arange(tags.size)
    cells = lookup[enodes.astype(np.int64)].reshape(-1, 4 if order == 1 else 10)
    used = np.unique(cells)
    remap = np.full(points.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    points, cells = points[used], remap[cells]
    return TetMesh(points, _orient(points, cells))


def _orient(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    c = points[cells[:, :4]]
    v = np.einsum("ij,ij->i", np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), c[:, 3] - c[:, 0])
    cells = cells.copy()
    neg = v < 0
    cells[neg, 1], cells[neg, 2] = cells[neg, 2], cells[neg, 1].copy()
    if cells.shape[1] == 10:  # swap mid-edge nodes to match: 01<->02, 12 stays, 13<->23
        cells[neg, 4], cells[neg, 6] = cells[neg, 6], cells[neg, 4].copy()
        cells[neg, 8], cells[neg, 9] = cells[neg, 9], cells[neg, 8].copy()
    return cells


def delaunay_box(n: int = 5, seed: int = 0, jitter: float = 0.15) -> TetMesh:
    """Delaunay tets of a jittered grid near the unit cube: a convex polytope target.

    Every node is jittered, so no four boundary nodes are coplanar and the hull has no
    flat tets.
    """
    rng = np.random.default_rng(seed)
    g = np.linspace(0.0, 1.0, n)
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    pts += rng.uniform(-jitter, jitter, pts.shape) / (n - 1)
    cells = Delaunay(pts).simplices.astype(np.int64)
    return TetMesh(pts, _orient(pts, cells))
