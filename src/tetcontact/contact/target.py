"""The rigid, fixed target body: everything the detection and projection reuse each step.

The target never moves or deforms, so its geometry is precomputed once: corner tets,
boundary triangles with outward normals, node and edge normals, the surface layer of
elements, and KD-trees over tet and triangle centroids.

A tet10 target is reduced to its corner tets (4 nodes) and corner triangles: the target
is rigid and only its geometry matters, and straight facets through the corner nodes are
the same piecewise-linear surface the paper's criterion (eq. 11, a corner-volume test)
sees. The mid-edge nodes are ignored.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from tetcontact.elements import TET4, element_for_cells
from tetcontact.errors import InputError
from tetcontact.mesh.boundary import boundary_faces, locate_faces
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["RigidTarget"]

def _face_owners(corners: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Owning tet of each boundary face and the local index (0-3) of its opposite corner.

    The corner sets are matched by :func:`tetcontact.mesh.boundary.locate_faces`, whose
    keys do not overflow int64 on meshes of any size.
    """
    # face j of a tet (TET4.faces, outward for a positive tet) is opposite its corner j
    hit = locate_faces(corners[:, TET4.faces].reshape(-1, 3), faces)
    if (hit < 0).any():
        raise InputError("target mesh: a boundary face is not a face of any tet")
    return hit // 4, hit % 4


class RigidTarget:
    """Precomputed geometry of the rigid target body.

    Attributes:
        points: Node coordinates [m] ``shape=(n, 3)`` (all nodes of the mesh).
        tets: Corner tets ``shape=(m, 4)`` int64.
        tet_centroids: ``shape=(m, 3)`` [m]; ``tet_radius`` [m] the largest
            centroid-to-corner distance over all tets, so that a point inside tet ``e``
            lies within ``tet_radius`` of its centroid.
        tet_tree: ``cKDTree`` of ``tet_centroids``.
        triangles: Boundary corner triangles ``shape=(f, 3)`` int64, right-hand normal
            outward.
        face_normals: Outward unit normals ``shape=(f, 3)``; ``face_areas`` ``(f,)`` [m^2].
        face_owner: Tet owning each boundary triangle ``shape=(f,)``.
        boundary_nodes: Sorted corner nodes on the boundary ``shape=(b,)``.
        node_normals: Area-weighted unit normals ``shape=(n, 3)`` (zero off the boundary);
            used as the projection normal where the closest point is a vertex or edge
            point at zero distance.
        vertex_pseudonormals: Angle-weighted pseudonormals ``shape=(n, 3)``;
            ``edge_pseudonormals`` ``shape=(f, 3, 3)``, the sum of the two face normals at
            edges ab, bc, ca of each triangle. Used for the inside/outside sign of the
            signed distance: exact for a closed, consistently oriented surface.
        tri_centroids: ``shape=(f, 3)``; ``tri_radii`` ``(f,)`` [m] each triangle's
            largest centroid-to-corner distance, ``tri_radius`` their maximum;
            ``tri_tree`` the ``cKDTree`` of the centroids.
        layer_tets: Surface-layer tets, those with at least one boundary node, ``(l,)``.
        layer_tree: ``cKDTree`` of the layer tets' centroids; ``layer_radius`` as
            ``tet_radius`` over the layer tets.
        layer_thickness: Thickness of the surface layer [m]: the minimum over boundary
            triangles of the height of the owning tet over that triangle,
            ``3 V / A``. A displacement per step smaller than this cannot carry a node
            through the layer tet under a boundary face (paper section 3.2).
        bbox: ``shape=(2, 3)`` [m], lower and upper corners of the target's nodes.
        The target's thickness (the smallest distance, over boundary triangles, from a
        triangle's centroid along its inward normal to where that ray leaves the target)
        is :meth:`thickness_up_to`: a node that moves less than half of it in a step
        cannot cross the target, nor end up nearer to its far side.
    """

    def __init__(self, mesh: TetMesh) -> None:
        points = np.ascontiguousarray(mesh.points, dtype=np.float64)
        cells = np.asarray(mesh.cells, dtype=np.int64)
        if points.ndim != 2 or points.shape[1] != 3 or cells.ndim != 2 or cells.shape[0] == 0:
            raise InputError(
                f"target mesh: expected points (n, 3) and cells (m, 4|10), got "
                f"{points.shape} and {cells.shape}"
            )
        corner_nodes = element_for_cells(cells, "target mesh").n_corners
        tets = np.ascontiguousarray(cells[:, :corner_nodes])
        self.points = points
        self.tets = tets
        corners = points[tets]
        self.tet_centroids = corners.mean(axis=1)
        self.tet_radius = float(
            np.sqrt(((corners - self.tet_centroids[:, None]) ** 2).sum(-1).max())
        )
        self.tet_tree = cKDTree(self.tet_centroids)
        # Axis-aligned boxes of the tets, for a cheap filter before eq. (11).
        self.tet_lower = corners.min(axis=1)
        self.tet_upper = corners.max(axis=1)
        self.bbox = np.stack([points[np.unique(tets)].min(0), points[np.unique(tets)].max(0)])

        # the corner triangles of the mesh's boundary (the same for its corner tets),
        # computed once per mesh
        faces = np.array(boundary_faces(mesh)[:, :3], dtype=np.int64)
        owner, opposite_local = _face_owners(tets, faces)
        # Orient every face outward: away from the opposite corner of its owner.
        a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
        opp = points[tets[owner, opposite_local]]
        cross = np.cross(b - a, c - a)
        flip = np.einsum("ij,ij->i", cross, opp - a) > 0
        faces[flip] = faces[flip][:, [0, 2, 1]]
        cross[flip] *= -1.0
        area2 = np.linalg.norm(cross, axis=1)
        self.triangles = faces
        self.face_owner = owner
        self.face_areas = 0.5 * area2
        self.face_normals = cross / area2[:, None]
        self.boundary_nodes = np.unique(faces)

        self._compute_node_normals()
        self._compute_edge_pseudonormals()

        tri = points[faces]
        self.tri_centroids = tri.mean(axis=1)
        self.tri_radii = np.sqrt(((tri - self.tri_centroids[:, None]) ** 2).sum(-1).max(1))
        self.tri_radius = float(self.tri_radii.max())
        self.tri_tree = cKDTree(self.tri_centroids)

        on_boundary = np.zeros(points.shape[0], dtype=bool)
        on_boundary[self.boundary_nodes] = True
        self.layer_tets = np.flatnonzero(on_boundary[tets].any(axis=1))
        lc = corners[self.layer_tets]
        self.layer_tree = cKDTree(self.tet_centroids[self.layer_tets])
        self.layer_radius = float(
            np.sqrt(((lc - self.tet_centroids[self.layer_tets, None]) ** 2).sum(-1).max())
        )

        d = corners[owner]
        vol6 = np.abs(np.einsum("ij,ij->i", np.cross(d[:, 1] - d[:, 0], d[:, 2] - d[:, 0]),
                                d[:, 3] - d[:, 0]))
        # h = 3 V / A = (6 V) / (2 A)
        self.layer_thickness = float((vol6 / area2).min())
        self._thick_cap = 0.0  # thickness_up_to: ray length followed so far [m]
        self._thick_found = 0.0

    def thickness_up_to(self, limit: float) -> float:
        """Smallest thickness of the target along its facets' inward normals, capped at
        ``limit`` [m]: :func:`tetcontact.contact.rays.inward_thickness` (kept: a larger
        ``limit`` later follows the rays at least twice as far)."""
        from tetcontact.contact.rays import inward_thickness

        limit = float(limit)
        if not limit > 0.0:
            return 0.0
        if limit > self._thick_cap:
            diag = float(np.linalg.norm(self.bbox[1] - self.bbox[0]))
            cap = max(limit, 2.0 * self._thick_cap)
            if cap >= diag:  # no ray inside the target is longer than its diagonal
                cap = np.inf
            self._thick_found = inward_thickness(self, min(cap, 1.01 * diag))
            self._thick_cap = cap
        return min(self._thick_found, limit)

    def segments_through(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Which straight paths ``start -> end`` (``(k, 3)`` [m]) pass through the target,
        ``(k,)`` bool: :func:`tetcontact.contact.rays.segments_through`."""
        from tetcontact.contact.rays import segments_through

        return segments_through(self, start, end)

    def triangle_size_classes(self) -> list[tuple[np.ndarray, cKDTree, float]]:
        """Boundary triangles grouped by radius (factors of 2): ``(ids, KD-tree of their
        centroids, largest radius)`` per class. On a graded mesh a query near small facets
        then searches with a small radius. Built on first use."""
        if getattr(self, "_size_classes", None) is None:
            r = self.tri_radii
            k = np.floor(np.log2(r / r.min())).astype(np.int64)
            self._size_classes = [
                (ids, cKDTree(self.tri_centroids[ids]), float(r[ids].max()))
                for ids in (np.flatnonzero(k == j) for j in np.unique(k))]
        return self._size_classes

    @property
    def n_tets(self) -> int:
        return int(self.tets.shape[0])

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    def _compute_node_normals(self) -> None:
        n = self.points.shape[0]
        f = self.triangles
        weighted = self.face_normals * self.face_areas[:, None]
        acc = np.zeros((n, 3))
        for j in range(3):  # three corner slots, not a loop over nodes
            np.add.at(acc, f[:, j], weighted)
        self.node_normals = _normalize_rows(acc)

        # Angle-weighted pseudonormals: the sign of (x - p) . n at a vertex is then exact.
        p = self.points[f]
        acc = np.zeros((n, 3))
        for j in range(3):
            e1 = p[:, (j + 1) % 3] - p[:, j]
            e2 = p[:, (j + 2) % 3] - p[:, j]
            cosang = np.einsum("ij,ij->i", e1, e2) / (
                np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
            )
            ang = np.arccos(np.clip(cosang, -1.0, 1.0))
            np.add.at(acc, f[:, j], self.face_normals * ang[:, None])
        self.vertex_pseudonormals = _normalize_rows(acc)

    def _compute_edge_pseudonormals(self) -> None:
        f = self.triangles
        nf = f.shape[0]
        edges = np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1).reshape(-1, 2)
        key = np.sort(edges, axis=1)
        _, inverse = np.unique(key, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        acc = np.zeros((int(inverse.max()) + 1, 3))
        np.add.at(acc, inverse, np.repeat(self.face_normals, 3, axis=0))
        self.edge_pseudonormals = _normalize_rows(acc)[inverse].reshape(nf, 3, 3)


def _normalize_rows(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=1)
    out = np.zeros_like(v)
    ok = norm > 0
    out[ok] = v[ok] / norm[ok, None]
    return out
