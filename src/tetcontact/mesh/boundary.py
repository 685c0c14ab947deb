"""Boundary surface of a tetrahedral mesh: outward triangles, normals, areas, nodes."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tetcontact.mesh.tetmesh import TetMesh

__all__ = [
    "Boundary",
    "extract_boundary",
    "face_normals",
    "boundary_nodes",
    "compute_boundary",
    "orient_like_boundary",
]

# Local faces of a positively oriented tet, ordered so that the right-hand rule on the
# corners gives the outward normal.  Tet10 faces append the mid-edge nodes of the face
# edges (0,1), (1,2), (2,0) (local numbering of Gmsh tet10: 4=(0,1), 5=(1,2), 6=(2,0),
# 7=(0,3), 8=(2,3), 9=(1,3)).
_TET4_FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)
_TET10_FACES = np.array(
    [[1, 2, 3, 5, 8, 9], [0, 3, 2, 7, 8, 6], [0, 1, 3, 4, 9, 7], [0, 2, 1, 6, 5, 4]],
    dtype=np.int64,
)


class Boundary(NamedTuple):
    """Boundary surface of one body.

    Attributes:
        faces: Outward triangles ``shape=(k, 3)`` or ``(k, 6)`` int64.
        normals: Unit outward normals of the corner triangles ``shape=(k, 3)``.
        areas: Corner-triangle areas [m^2] ``shape=(k,)``.
        nodes: Sorted unique boundary node indices (incl. mid-edge) ``shape=(p,)``.
    """

    faces: np.ndarray
    normals: np.ndarray
    areas: np.ndarray
    nodes: np.ndarray


def _all_faces(cells: np.ndarray) -> np.ndarray:
    cells = np.asarray(cells, dtype=np.int64)
    local = _TET4_FACES if cells.shape[1] == 4 else _TET10_FACES
    return cells[:, local].reshape(-1, local.shape[1])


def extract_boundary(cells: np.ndarray) -> np.ndarray:
    """Boundary triangles of a positively oriented tet mesh.

    A face is on the boundary when exactly one tet has it; faces are identified by their
    sorted corner triple (``np.unique`` on the keys, no Python loop).

    Args:
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int, positively oriented.

    Returns:
        Boundary faces ``shape=(k, 3)`` or ``(k, 6)`` int64, corners ordered so that the
        right-hand-rule normal points out of the body, in order of first appearance.
    """
    faces = _all_faces(cells)
    keys = np.sort(faces[:, :3], axis=1)
    _, first, counts = np.unique(keys, axis=0, return_index=True, return_counts=True)
    return faces[np.sort(first[counts == 1])]


def face_normals(points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and areas of the corner triangles.

    n = (x1 - x0) x (x2 - x0) / |...|, area = |(x1 - x0) x (x2 - x0)| / 2.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        faces: Triangles ``shape=(k, 3)`` or ``(k, 6)``; only corners are used.

    Returns:
        ``(normals (k, 3), areas (k,) [m^2])``.
    """
    x = np.asarray(points, dtype=np.float64)[np.asarray(faces)[:, :3]]
    c = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    twice_area = np.linalg.norm(c, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        normals = np.where(twice_area[:, None] > 0, c / twice_area[:, None], 0.0)
    return normals, 0.5 * twice_area


def boundary_nodes(faces: np.ndarray) -> np.ndarray:
    """Sorted unique node indices of ``faces`` (corner and mid-edge) ``shape=(p,)``."""
    return np.unique(np.asarray(faces, dtype=np.int64).ravel())


def compute_boundary(mesh: TetMesh) -> Boundary:
    """Boundary faces, outward normals, areas and nodes of ``mesh``."""
    faces = extract_boundary(mesh.cells)
    normals, areas = face_normals(mesh.points, faces)
    return Boundary(faces, normals, areas, boundary_nodes(faces))


def orient_like_boundary(cells: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Return ``faces`` reoriented (and renumbered to tet-face node order) to point outward.

    Each triangle of ``faces`` (e.g. from a Gmsh physical surface, of arbitrary
    orientation) is matched by its corner set to a boundary face of ``cells``; faces not on
    the boundary keep their given order.

    Args:
        cells: Positively oriented tetrahedra ``shape=(m, 4|10)``.
        faces: Triangles ``shape=(k, 3|6)`` with the same order as ``cells``.

    Returns:
        ``shape=(k, 3|6)`` int64.
    """
    faces = np.asarray(faces, dtype=np.int64)
    if faces.shape[0] == 0:
        return faces.copy()
    bnd = extract_boundary(cells)
    bkeys = np.sort(bnd[:, :3], axis=1)
    fkeys = np.sort(faces[:, :3], axis=1)
    allkeys = np.concatenate([bkeys, fkeys])
    _, inverse = np.unique(allkeys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    lookup = np.full(inverse.max() + 1, -1, dtype=np.int64)
    lookup[inverse[: len(bkeys)]] = np.arange(len(bkeys))
    match = lookup[inverse[len(bkeys) :]]
    out = faces.copy()
    found = match >= 0
    if bnd.shape[1] == faces.shape[1]:
        out[found] = bnd[match[found]]
    return out
