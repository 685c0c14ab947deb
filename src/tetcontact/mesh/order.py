"""Change element order: tet4 -> tet10 (straight mid-edge nodes) and tet10 -> tet4."""

from __future__ import annotations

import numpy as np

from tetcontact.elements import TET10, TRI6
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["to_order", "TET10_EDGES", "TRI6_EDGES"]

# Gmsh tet10 mid-edge nodes 4..9 sit on these corner pairs (the element's table).
TET10_EDGES = TET10.edges
# Gmsh triangle6 mid-edge nodes 3..5.
TRI6_EDGES = TRI6.edges


def _edge_keys(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return lo.astype(np.int64) * n + hi


def _elevate(mesh: TetMesh) -> TetMesh:
    n = mesh.n_points
    c = mesh.cells
    a = c[:, TET10_EDGES[:, 0]].ravel()
    b = c[:, TET10_EDGES[:, 1]].ravel()
    keys = _edge_keys(a, b, n)
    uniq, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    mid = 0.5 * (mesh.points[a[first]] + mesh.points[b[first]])
    points = np.vstack([mesh.points, mid])
    cells = np.hstack([c, (n + inv).reshape(-1, 6)]).astype(np.int64)

    def mid_of(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        k = _edge_keys(p, q, n)
        pos = np.searchsorted(uniq, k)
        pos = np.minimum(pos, uniq.size - 1)
        found = uniq[pos] == k
        return np.where(found, n + pos, -1)

    faces = {}
    for name, tri in mesh.face_groups.items():
        t = tri[:, :3]
        extra = np.stack([mid_of(t[:, i], t[:, j]) for i, j in TRI6_EDGES], axis=1)
        faces[name] = np.hstack([t, extra]).astype(np.int64)
    groups = {}
    ea, eb = a[first], b[first]
    for name, nodes in mesh.node_groups.items():
        inside = np.zeros(n, dtype=bool)
        inside[nodes] = True
        new = n + np.flatnonzero(inside[ea] & inside[eb])
        groups[name] = np.concatenate([nodes, new]).astype(np.int64)
    return TetMesh(points, cells, groups, faces)


def _reduce(mesh: TetMesh) -> TetMesh:
    corners = mesh.cells[:, :4]
    used = np.unique(corners)
    new_index = np.full(mesh.n_points, -1, dtype=np.int64)
    new_index[used] = np.arange(used.size)
    groups = {}
    for name, nodes in mesh.node_groups.items():
        kept = new_index[nodes]
        groups[name] = np.sort(kept[kept >= 0])
    faces = {name: new_index[tri[:, :3]] for name, tri in mesh.face_groups.items()}
    return TetMesh(mesh.points[used].copy(), new_index[corners], groups, faces)


def to_order(mesh: TetMesh, order: int) -> TetMesh:
    """Return ``mesh`` with elements of ``order`` (1: tet4, 2: tet10); unchanged if equal.

    Raising the order adds one node at the midpoint of every edge (straight edges); node
    groups gain the mid-edge nodes of edges whose two ends are in the group.
    """
    if mesh.order == order:
        return mesh
    return _elevate(mesh) if order == 2 else _reduce(mesh)
