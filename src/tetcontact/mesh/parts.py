"""Parts of a tet mesh that shared faces hold together.

A set of tets connected through shared faces moves, at zero strain energy, only as one
rigid body (two tets sharing a face share three non-collinear nodes). Tets that meet
only at a node or along an edge do not: the one can turn about the other (a hinge), so
each face-connected part needs its own restraint.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tetcontact.mesh.boundary import face_keys

__all__ = ["Parts", "face_connected_parts"]

_CORNER_FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])


class Parts(NamedTuple):
    """Face-connected parts of a mesh.

    Attributes:
        count: Number of parts.
        cell_part: The part of each tet ``shape=(m,)`` int64.
        nodes: Each part's nodes, concatenated part after part ``shape=(q,)`` int64 (a node
            on several parts, a hinge, appears once per part).
        start: ``nodes[start[p]:start[p + 1]]`` are part p's nodes ``shape=(count + 1,)``.
        multiplicity: On how many parts each node lies ``shape=(n,)`` int64.
    """

    count: int
    cell_part: np.ndarray
    nodes: np.ndarray
    start: np.ndarray
    multiplicity: np.ndarray

    def part_nodes(self, part: int) -> np.ndarray:
        """The nodes of ``part`` (sorted) ``shape=(k,)``."""
        return self.nodes[self.start[part]:self.start[part + 1]]


def face_connected_parts(n_points: int, cells: np.ndarray) -> Parts:
    """Split a mesh into the parts that shared (corner) faces connect.

    ``scipy.sparse.csgraph.connected_components`` on the graph whose vertices are the tets
    and whose edges join two tets with the same three corner nodes on a face.

    Args:
        n_points: Number of nodes.
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int.

    Returns:
        Parts (count, the part of each tet, each part's nodes).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    cells = np.asarray(cells, dtype=np.int64)
    m = cells.shape[0]
    keys = face_keys(cells[:, _CORNER_FACES].reshape(-1, 3), n_points)
    order = np.lexsort(keys.T[::-1]) if keys.ndim == 2 else np.argsort(keys, kind="stable")
    ranked = keys[order]
    same = (ranked[1:] == ranked[:-1]) if keys.ndim == 1 else (ranked[1:] == ranked[:-1]).all(1)
    a, b = order[:-1][same] // 4, order[1:][same] // 4
    graph = coo_matrix((np.ones(a.size, dtype=np.int8), (a, b)), shape=(m, m))
    count, cell_part = connected_components(graph, directed=False)
    if count == 1:  # the usual case: no incidence to sort
        mark = np.zeros(n_points, dtype=bool)
        mark[cells.ravel()] = True
        nodes = np.flatnonzero(mark)
        return Parts(1, cell_part.astype(np.int64), nodes, np.array([0, nodes.size]),
                     mark.astype(np.int64))
    # (part, node) incidence, each pair once: part p's nodes are a slice
    pairs = np.unique(np.repeat(cell_part.astype(np.int64), cells.shape[1]) * n_points
                      + cells.ravel())
    part, nodes = np.divmod(pairs, n_points)
    start = np.searchsorted(part, np.arange(count + 1))
    multiplicity = np.bincount(nodes, minlength=n_points)
    return Parts(int(count), cell_part.astype(np.int64), nodes, start, multiplicity)
