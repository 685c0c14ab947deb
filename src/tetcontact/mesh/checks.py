"""Element checks: signed volumes, orientation repair, degeneracy detection, shape quality."""

from __future__ import annotations

import numpy as np

from tetcontact.elements import TET10, element_for_cells
from tetcontact.errors import InputError
from tetcontact.mesh.chunks import element_chunks

__all__ = [
    "tet_volumes",
    "orient_and_check",
    "tet_quality",
    "REORIENT_PERMUTATION",
    "COINCIDENT_RTOL",
    "MAX_FILE_COORDINATE",
    "MIN_FILE_EXTENT",
    "find_repeated_cells",
    "find_repeated_nodes",
    "find_split_mid_edges",
    "find_coincident_nodes",
    "find_overlapping_cells",
]

#: Node permutation that swaps corners 1 and 2 of a tet10 (Gmsh order) and moves the
#: mid-edge nodes with them: new edges (0,1),(1,2),(2,0),(0,3),(2,3),(1,3) are the old
#: edges (0,2),(2,1),(1,0),(0,3),(1,3),(2,3).  ``Element.reflection`` of each element.
REORIENT_PERMUTATION = TET10.reflection

#: Relative tolerance below which |V| counts as zero: |V| <= ZERO_VOLUME_RTOL * mean |V|.
ZERO_VOLUME_RTOL = 1e-12

#: A mesh's coordinates must lie within MAX_FILE_COORDINATE [m] of the origin and the mesh
#: must be at least MIN_FILE_EXTENT [m] across, so that volumes (products of three
#: coordinate differences) are finite, normal float64 numbers. The run's own, tighter
#: bounds apply after placement (``tetcontact.stepping.bounds``).
MAX_FILE_COORDINATE = 1e100
MIN_FILE_EXTENT = 1e-100

#: Two nodes closer than COINCIDENT_RTOL * (median length of the tets' edge 0-1) count as
#: one point.
COINCIDENT_RTOL = 1e-6


def tet_volumes(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Signed volumes of the corner tetrahedra.

    V = det[x1 - x0, x2 - x0, x3 - x0] / 6, positive when corners 1, 2, 3 seen from
    corner 0 follow the right-hand rule.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)``; only the corners are used.

    Returns:
        Signed volumes [m^3] ``shape=(m,)``.
    """
    points = np.asarray(points, dtype=np.float64)
    cells = np.asarray(cells)
    out = np.empty(cells.shape[0])
    for c in element_chunks(cells.shape[0]):
        x = points[cells[c, :4]]
        d = x[:, 1:4, :] - x[:, :1, :]
        out[c] = np.einsum("ij,ij->i", d[:, 0], np.cross(d[:, 1], d[:, 2])) / 6.0
    return out


def orient_and_check(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Return ``cells`` with every tet positively oriented; reject broken input.

    Negatively oriented tets get corners 1 and 2 swapped (and, for tet10, the mid-edge
    nodes permuted with them, see ``REORIENT_PERMUTATION``).

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int.

    Returns:
        A new int64 array of the same shape, positively oriented.

    Raises:
        InputError: no cells, bad shape, node index out of range, a node with non-finite
            coordinates or beyond MAX_FILE_COORDINATE, a mesh less than MIN_FILE_EXTENT
            across, or an element whose |V| <= 1e-12 * mean |V|; the message names the
            first offending element.
    """
    points = np.asarray(points, dtype=np.float64)
    cells = np.asarray(cells)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {points.shape}")
    element = element_for_cells(cells)
    if cells.shape[0] == 0:
        raise InputError("mesh has no tetrahedra")
    cells = cells.astype(np.int64, copy=True)
    out_of_range = (cells < 0) | (cells >= points.shape[0])
    if out_of_range.any():
        e = int(np.argmax(out_of_range.any(axis=1)))
        raise InputError(
            f"element {e} refers to node {int(cells[e][out_of_range[e]][0])}, "
            f"but there are only {points.shape[0]} nodes"
        )
    bad_point = ~np.isfinite(points).all(axis=1)
    if bad_point.any():
        bad_elem = bad_point[cells].any(axis=1)
        if bad_elem.any():
            e = int(np.argmax(bad_elem))
            node = int(cells[e][bad_point[cells[e]]][0])
            raise InputError(f"element {e} has non-finite coordinates (node {node})")
    far = np.abs(points).max(axis=1) > MAX_FILE_COORDINATE
    if far.any() and far[cells].any():
        e = int(np.argmax(far[cells].any(axis=1)))
        node = int(cells[e][far[cells[e]]][0])
        raise InputError(f"element {e} has a node beyond {MAX_FILE_COORDINATE:g} m from the "
                         f"origin (node {node}, largest coordinate "
                         f"{np.abs(points[node]).max():.3g} m)")
    used = np.zeros(points.shape[0], dtype=bool)  # the corner nodes, in node order
    used[cells[:, :4]] = True
    corners = points[used]
    extent = float(np.max(np.ptp(corners, axis=0)))
    if extent < MIN_FILE_EXTENT:
        raise InputError(f"the mesh is {extent:.3g} m across, less than {MIN_FILE_EXTENT:g} m: "
                         "its element volumes would underflow to zero")
    vol = tet_volumes(points, cells)
    mean_abs = float(np.mean(np.abs(vol)))
    zero = np.abs(vol) <= ZERO_VOLUME_RTOL * mean_abs
    if zero.any():
        e = int(np.argmax(zero))
        raise InputError(
            f"element {e} has zero volume ({vol[e]:.3e} m^3, mean |V| {mean_abs:.3e} m^3)"
        )
    negative = vol < 0
    if negative.any():
        perm = element.reflection
        cells[negative] = cells[negative][:, perm]
    return cells


def tet_quality(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Shape quality q = 3 r / R of each corner tetrahedron.

    r is the inscribed radius (r = 3 |V| / total face area), R the circumscribed radius
    from the edge-length formula R = sqrt((aA+bB+cC)(aA+bB-cC)(aA-bB+cC)(-aA+bB+cC)) /
    (24 |V|), with (a, A), (b, B), (c, C) the lengths of opposite edge pairs. q = 1 for
    the regular tetrahedron and q -> 0 for a degenerate one (q = 0 for |V| = 0).

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)``.

    Returns:
        Quality in [0, 1] ``shape=(m,)``.
    """
    x = np.asarray(points, dtype=np.float64)[np.asarray(cells)[:, :4]]
    d = x[:, 1:4, :] - x[:, :1, :]
    vol = np.abs(np.einsum("ij,ij->i", d[:, 0], np.cross(d[:, 1], d[:, 2]))) / 6.0

    def length(i: int, j: int) -> np.ndarray:
        return np.linalg.norm(x[:, i] - x[:, j], axis=1)

    def area(i: int, j: int, k: int) -> np.ndarray:
        return 0.5 * np.linalg.norm(np.cross(x[:, j] - x[:, i], x[:, k] - x[:, i]), axis=1)

    total_area = area(1, 2, 3) + area(0, 2, 3) + area(0, 1, 3) + area(0, 1, 2)
    p1 = length(0, 1) * length(2, 3)
    p2 = length(0, 2) * length(1, 3)
    p3 = length(0, 3) * length(1, 2)
    prod = (p1 + p2 + p3) * (p1 + p2 - p3) * (p1 - p2 + p3) * (-p1 + p2 + p3)
    with np.errstate(divide="ignore", invalid="ignore"):
        r_in = 3.0 * vol / total_area
        r_circ = np.sqrt(np.maximum(prod, 0.0)) / (24.0 * vol)
        q = 3.0 * r_in / r_circ
    q = np.where(vol > 0, q, 0.0)
    return np.clip(np.nan_to_num(q, nan=0.0), 0.0, 1.0)


def find_repeated_nodes(cells: np.ndarray) -> np.ndarray:
    """Elements that name one node twice (e.g. a tet10 mid-edge node that is a corner).

    Args:
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int.

    Returns:
        ``shape=(r, 2)`` int64 rows ``(element, node)``, one per such element, sorted.
    """
    ranked = np.sort(np.asarray(cells, dtype=np.int64), axis=1)
    twice = ranked[:, 1:] == ranked[:, :-1]
    bad = np.flatnonzero(twice.any(axis=1))
    node = ranked[bad, np.argmax(twice[bad], axis=1) + 1]
    return np.column_stack([bad, node]).astype(np.int64)


def find_split_mid_edges(cells: np.ndarray) -> np.ndarray:
    """Tet10 elements that give one corner edge different mid-edge nodes.

    Two tets that share an edge must share its mid-edge node, else the quadratic fields
    are not continuous along it (the elements meet only at the corners there).

    Args:
        cells: Tetrahedra ``shape=(m, 10)`` int (Gmsh order); tet4 gives no rows.

    Returns:
        ``shape=(r, 4)`` int64 rows ``(element, other element, corner a, corner b)``, one
        per edge that is split, ordered by edge.
    """
    cells = np.asarray(cells, dtype=np.int64)
    element = element_for_cells(cells)
    if not element.edge_nodes.size:  # no mid-edge nodes: nothing to split
        return np.zeros((0, 4), dtype=np.int64)
    a, b = cells[:, element.edges[:, 0]].ravel(), cells[:, element.edges[:, 1]].ravel()
    ends = np.column_stack([np.minimum(a, b), np.maximum(a, b)])
    mid = cells[:, element.edge_nodes].reshape(-1)
    n = int(cells.max(initial=0)) + 1
    key = ends[:, 0] * n + ends[:, 1] if n < 3_000_000_000 else None
    order = (np.lexsort((mid, key)) if key is not None
             else np.lexsort((mid, ends[:, 1], ends[:, 0])))
    e, m = ends[order], mid[order]
    same_edge = (key[order][1:] == key[order][:-1]) if key is not None else \
        (e[1:] == e[:-1]).all(axis=1)
    split = np.flatnonzero(same_edge & (m[1:] != m[:-1]))
    first, second = order[split] // 6, order[split + 1] // 6
    rows = np.column_stack([first, second, e[split, 0], e[split, 1]])
    _, keep = np.unique(rows[:, 2:], axis=0, return_index=True)
    return rows[np.sort(keep)].astype(np.int64)


def find_repeated_cells(cells: np.ndarray) -> np.ndarray:
    """Pairs of tets with the same four corner nodes (in any order).

    Args:
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int; only the corners are compared.

    Returns:
        ``shape=(r, 2)`` int64 rows ``(first, repeat)``: element ``repeat`` has the corners
        of the earlier element ``first``; sorted by ``repeat``. Empty when none repeats.
    """
    corners = np.sort(np.asarray(cells, dtype=np.int64)[:, :4], axis=1)
    n = int(corners.max(initial=0)) + 1
    # two keys of two nodes each (exact while n^2 fits int64); a stable lexsort keeps equal
    # rows in element order, so a run's head is its first element
    packed = n < 3_000_000_000
    keys = ([corners[:, 2] * n + corners[:, 3], corners[:, 0] * n + corners[:, 1]]
            if packed else corners.T[::-1])
    order = np.lexsort(keys)
    if packed:  # the two keys are the sorted corners exactly: compare them, not the rows
        del corners
        same = np.ones(order.size, dtype=bool)
        same[:1] = False
        for k in keys:
            ranked = k[order]
            same[1:] &= ranked[1:] == ranked[:-1]
        del ranked
    else:
        ranked = corners[order]
        same = np.concatenate(([False], (ranked[1:] == ranked[:-1]).all(axis=1)))
    head = order[np.flatnonzero(~same)][np.cumsum(~same) - 1]
    repeat = order[same]
    pairs = np.column_stack([head[same], repeat]).astype(np.int64)
    return pairs[np.argsort(repeat, kind="stable")]


def find_coincident_nodes(points: np.ndarray, cells: np.ndarray,
                          rtol: float = COINCIDENT_RTOL) -> np.ndarray:
    """Pairs of distinct nodes at (nearly) the same point.

    Two nodes count as coincident when they are less than ``rtol`` times the median
    length of the tets' edge 0-1 apart (``scipy.spatial.cKDTree.query_pairs``). A mesher
    writes such duplicates where it failed to merge the nodes of two touching regions;
    the elements on either side are then not connected and the body is cracked.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``, finite.
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int, indices into ``points``.
        rtol: Tolerance relative to the median corner edge length.

    Returns:
        ``shape=(p, 2)`` int64 rows ``(i, j)`` with ``i < j``, sorted. Empty when none.
    """
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64)
    cells = np.asarray(cells)
    edges = np.linalg.norm(points[cells[:, 1]] - points[cells[:, 0]], axis=1)
    tol = rtol * float(np.median(edges))
    if not tol > 0:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray").astype(np.int64)
    pairs.sort(axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def find_overlapping_cells(cells: np.ndarray) -> np.ndarray:
    """Pairs of positively oriented tets that overlap across a shared face.

    Two tets that share a face in a valid mesh lie on opposite sides of it, so the face
    appears in them with opposite orientations (each element's face is numbered with
    its normal pointing out of that element, ``Element.faces``). The same orientation
    in both means both lie on the same side: the elements overlap (a folded mesh, or a
    second layer of elements meshed over the first). A face of three or more tets is
    flagged too (its third tet overlaps one of the first two). Purely topological
    (integer keys and permutation parities), so exact; overlaps between elements that
    share no face (two separately meshed parts laid over each other) are not found.

    Args:
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` int, positively oriented
            (``orient_and_check``); only the corners are used.

    Returns:
        ``shape=(r, 2)`` int64 rows ``(first, other)``, the elements of each offending
        face in element order, sorted by ``other``. Empty when none overlap.
    """
    corners = np.asarray(cells)[:, :4]
    m = corners.shape[0]
    # the tet4 faces of Element.faces, each numbered outward
    local = element_for_cells(corners).faces
    nf = local.shape[0]
    n = int(corners.max(initial=0)) + 1
    packed = n <= 2_097_151  # one packed int64 key per face while n**3 < 2**63
    even = np.empty(m * nf, dtype=bool)
    sorted_corners = np.empty((m * nf, 1 if packed else 3), dtype=np.int64)
    for ch in element_chunks(m):
        tri = corners[ch][:, local].reshape(-1, 3).astype(np.int64, copy=False)
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        rows = slice(ch.start * nf, ch.stop * nf)
        even[rows] = ((a < b) & (b < c)) | ((b < c) & (c < a)) | ((c < a) & (a < b))
        lo = np.minimum(np.minimum(a, b), c)
        hi = np.maximum(np.maximum(a, b), c)
        mid = a + b + c - lo - hi
        if packed:
            sorted_corners[rows, 0] = (lo * n + mid) * n + hi
        else:
            sorted_corners[rows] = np.column_stack([lo, mid, hi])
    if packed:
        key = sorted_corners[:, 0]
        del sorted_corners
        order = np.argsort(key, kind="stable")
        key = key[order]
        same = key[1:] == key[:-1]
        del key
    else:
        lo, mid, hi = sorted_corners.T
        order = np.lexsort((hi, mid, lo))
        lo, mid, hi = lo[order], mid[order], hi[order]
        same = (lo[1:] == lo[:-1]) & (mid[1:] == mid[:-1]) & (hi[1:] == hi[:-1])
    even = even[order]
    # a face run of two with equal parity, or any face beyond the second of its run
    third = np.concatenate(([False], same[:-1] & same[1:])) if m else same
    bad = np.flatnonzero(same & ((even[1:] == even[:-1]) | third))
    if bad.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    first, other = order[bad] // 4, order[bad + 1] // 4
    pairs = np.column_stack([np.minimum(first, other), np.maximum(first, other)])
    pairs = np.unique(pairs, axis=0)
    return pairs[np.argsort(pairs[:, 1], kind="stable")].astype(np.int64)
