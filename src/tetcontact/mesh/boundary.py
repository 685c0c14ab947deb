"""Boundary surface of a tetrahedral mesh: outward triangles, normals, areas, nodes."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tetcontact.elements import element_for_cells, element_for_faces
from tetcontact.mesh.chunks import element_chunks
from tetcontact.mesh.tetmesh import TetMesh

__all__ = [
    "Boundary",
    "face_keys",
    "extract_boundary",
    "face_normals",
    "boundary_nodes",
    "compute_boundary",
    "boundary_faces",
    "share_boundary",
    "orient_like_boundary",
    "locate_faces",
]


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
    local = element_for_cells(cells).faces
    return cells[:, local].reshape(-1, local.shape[1])


# Corner-set keys (lo n + mid) n + hi fit in one int64 while n**3 < 2**63.
_PACKED_KEY_MAX_NODES = 2_097_151


def face_keys(tris: np.ndarray, n: int) -> np.ndarray:
    """One key per triangle that identifies its corner set.

    ``(lo * n + mid) * n + hi`` (int64, ``shape=(k,)``) of the sorted corners when
    ``n <= _PACKED_KEY_MAX_NODES``, else the sorted corner rows ``shape=(k, 3)``.
    """
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    lo = np.minimum(np.minimum(a, b), c)
    hi = np.maximum(np.maximum(a, b), c)
    mid = a + b + c - lo - hi
    if n <= _PACKED_KEY_MAX_NODES:
        return (lo * n + mid) * n + hi
    return np.column_stack([lo, mid, hi])


def locate_faces(faces: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Row of ``faces`` with the same corner set as each row of ``query``, or -1.

    Corner sets are compared with the keys of :func:`face_keys` (packed int64 below
    ``_PACKED_KEY_MAX_NODES`` nodes, sorted corner rows above, so no key overflows).

    Args:
        faces: Triangles ``shape=(k, 3)`` int (corner order free); where a corner set
            occurs several times, the first such row is returned.
        query: Triangles ``shape=(q, 3)`` int.

    Returns:
        ``shape=(q,)`` int64 row indices into ``faces``, -1 where absent.
    """
    faces = np.asarray(faces, dtype=np.int64)
    query = np.asarray(query, dtype=np.int64)
    if faces.shape[0] == 0 or query.shape[0] == 0:
        return np.full(query.shape[0], -1, dtype=np.int64)
    n = int(max(faces.max(), query.max())) + 1
    fk, qk = face_keys(faces, n), face_keys(query, n)
    if fk.ndim == 2:
        _, inverse = np.unique(np.concatenate([fk, qk]), axis=0, return_inverse=True)
        inverse = inverse.ravel()
        lookup = np.full(int(inverse.max()) + 1, -1, dtype=np.int64)
        lookup[inverse[: len(fk)][::-1]] = np.arange(len(fk))[::-1]  # first row wins
        return lookup[inverse[len(fk):]]
    order = np.argsort(fk, kind="stable")
    sk = fk[order]
    pos = np.minimum(np.searchsorted(sk, qk), sk.size - 1)
    return np.where(sk[pos] == qk, order[pos], -1)


def extract_boundary(cells: np.ndarray) -> np.ndarray:
    """Boundary triangles of a positively oriented tet mesh.

    A face is on the boundary when exactly one tet has it. Faces are identified by their
    corner set packed into one int64 key: one sort of the keys finds those that occur
    once, and a binary search over that (short) list marks them in element order. Meshes
    with more than ``_PACKED_KEY_MAX_NODES`` nodes use ``np.unique`` on the sorted corner
    rows instead (same result).

    Args:
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int, positively oriented.

    Returns:
        Boundary faces ``shape=(k, 3)`` or ``(k, 6)`` int64, corners ordered so that the
        right-hand-rule normal points out of the body, in order of first appearance
        (element by element, local faces in ``TET4.faces`` order).
    """
    cells = np.asarray(cells)
    local = element_for_cells(cells).faces
    m, nf = cells.shape[0], local.shape[0]
    n = int(cells.max(initial=0)) + 1
    if m == 0 or n > _PACKED_KEY_MAX_NODES:
        faces = _all_faces(cells)
        if faces.shape[0] == 0:
            return faces
        keys = face_keys(faces[:, :3], n)
        _, first, counts = np.unique(keys, axis=0, return_index=True, return_counts=True)
        return faces[np.sort(first[counts == 1])]
    # the keys of every face, element by element, made by chunks (no (4 m, 3) array of
    # all faces); the faces themselves only for those on the boundary
    keys = np.empty(m * nf, dtype=np.int64)
    for ch in element_chunks(m):
        tri = cells[ch][:, local[:, :3]].reshape(-1, 3).astype(np.int64, copy=False)
        keys[ch.start * nf:ch.stop * nf] = face_keys(tri, n)
    ks = np.sort(keys)
    new = np.ones(ks.size + 1, dtype=bool)
    new[1:-1] = ks[1:] != ks[:-1]
    once = ks[new[:-1] & new[1:]]
    del ks, new
    if once.size == 0:
        return np.zeros((0, local.shape[1]), dtype=np.int64)
    on = np.empty(keys.size, dtype=bool)
    for ch in element_chunks(keys.size):
        k = keys[ch]
        on[ch] = once[np.minimum(np.searchsorted(once, k), once.size - 1)] == k
    face = np.flatnonzero(on)
    return cells[(face // nf)[:, None], local[face % nf]].astype(np.int64)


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


def boundary_faces(mesh: TetMesh) -> np.ndarray:
    """``extract_boundary(mesh.cells)``, computed once per mesh and kept on it.

    The array is shared and read-only. It is recomputed when ``mesh.cells`` is replaced
    by another array (the arrays of a TetMesh are never changed in place).
    """
    cache = getattr(mesh, "_derived", None)
    hit = cache.get("boundary_faces") if cache is not None else None
    if hit is not None and hit[0] is mesh.cells:
        return hit[1]
    faces = extract_boundary(mesh.cells)
    faces.setflags(write=False)
    if cache is not None:
        cache["boundary_faces"] = (mesh.cells, faces)
    return faces


def share_boundary(source: TetMesh, dest: TetMesh) -> None:
    """Give ``dest`` the boundary faces already computed for ``source``, if any.

    For a ``dest`` with the same cells as ``source`` (equal content) and the same
    orientation, e.g. a rigid motion or positive scaling of it.
    """
    hit = getattr(source, "_derived", {}).get("boundary_faces")
    cache = getattr(dest, "_derived", None)
    if hit is not None and hit[0] is source.cells and cache is not None:
        cache["boundary_faces"] = (dest.cells, hit[1])


def compute_boundary(mesh: TetMesh) -> Boundary:
    """Boundary faces, outward normals, areas and nodes of ``mesh``.

    Computed once per mesh (faces through :func:`boundary_faces`) and kept on it; the
    arrays are shared and read-only. Recomputed when ``mesh.points`` or ``mesh.cells`` is
    replaced by another array.
    """
    cache = getattr(mesh, "_derived", None)
    hit = cache.get("boundary") if cache is not None else None
    if hit is not None and hit[0] is mesh.points and hit[1] is mesh.cells:
        return hit[2]
    faces = boundary_faces(mesh)
    normals, areas = face_normals(mesh.points, faces)
    nodes = boundary_nodes(faces)
    for a in (normals, areas, nodes):
        a.setflags(write=False)
    b = Boundary(faces, normals, areas, nodes)
    if cache is not None:
        cache["boundary"] = (mesh.points, mesh.cells, b)
    return b


def orient_like_boundary(cells: np.ndarray, faces: np.ndarray,
                         boundary: np.ndarray | None = None) -> np.ndarray:
    """Return ``faces`` reoriented (and renumbered to tet-face node order) to point outward.

    Each triangle of ``faces`` (e.g. from a Gmsh physical surface, of arbitrary
    orientation) is matched by its corner set to a boundary face of ``cells``; faces not on
    the boundary keep their given order.

    Args:
        cells: Positively oriented tetrahedra ``shape=(m, 4|10)``.
        faces: Triangles ``shape=(k, 3|6)`` with the same order as ``cells``.
        boundary: ``extract_boundary(cells)`` when already known (it is computed here
            otherwise).

    Returns:
        ``shape=(k, 3|6)`` int64.
    """
    faces = np.asarray(faces, dtype=np.int64)
    if faces.shape[0] == 0:
        return faces.copy()
    bnd = extract_boundary(cells) if boundary is None else np.asarray(boundary, np.int64)
    out = faces.copy()
    if bnd.shape[0] == 0:
        return out
    n = int(max(bnd[:, :3].max(), faces[:, :3].max())) + 1
    bkeys = face_keys(bnd[:, :3], n)
    fkeys = face_keys(faces[:, :3], n)
    if bkeys.ndim == 1:
        order = np.argsort(bkeys)
        sorted_keys = bkeys[order]
        pos = np.minimum(np.searchsorted(sorted_keys, fkeys), order.size - 1)
        found = sorted_keys[pos] == fkeys
        match = order[pos]
    else:
        allkeys = np.concatenate([bkeys, fkeys])
        _, inverse = np.unique(allkeys, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        lookup = np.full(inverse.max() + 1, -1, dtype=np.int64)
        lookup[inverse[: len(bkeys)]] = np.arange(len(bkeys))
        match = lookup[inverse[len(bkeys) :]]
        found = match >= 0
    if element_for_faces(bnd) is element_for_faces(faces):
        out[found] = bnd[match[found]]
    return out
