"""A contact surface built from a volume mesh: what detection and projection search.

The surface keeps two kinds of data. Its topology is computed once from the mesh: the
corner tets (the volume for eq. 11), the boundary corner triangles with their owning
tets, outward orientation, the surface-layer tets and the edge pairing of the
triangles. Its geometry follows the coordinates: tet centroids, radii and boxes,
triangle normals, areas, node and edge (pseudo)normals, the layer thickness, the
bounding box and the KD-trees over tet and triangle centroids.
:meth:`ContactSurface.update` recomputes the geometry for new coordinates of the same
nodes (a moving or deforming body); the topology, the costly part of the set-up
(boundary extraction, face owners, edge pairing), is reused. The KD-trees are rebuilt
on their first use after an update, so an update followed only by projections builds
the triangle tree alone.

A frozen surface (:class:`~tetcontact.contact.target.RigidTarget`, the fixed rigid
target) refuses :meth:`~ContactSurface.update`.

A tet10 mesh is reduced to its corner tets (4 nodes) and corner triangles: straight
facets through the corner nodes are the same piecewise-linear surface the paper's
criterion (eq. 11, a corner-volume test) sees. The mid-edge nodes are ignored.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from tetcontact.elements import TET4, element_for_cells
from tetcontact.errors import InputError, RunFailure
from tetcontact.mesh.boundary import boundary_faces, locate_faces
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["ContactSurface", "FrozenSurfaceError", "face_owners"]


class FrozenSurfaceError(RuntimeError):
    """:meth:`ContactSurface.update` called on a frozen surface (a programming error)."""


def face_owners(corners: np.ndarray, faces: np.ndarray, name: str = "target"
                ) -> tuple[np.ndarray, np.ndarray]:
    """Owning tet of each boundary face and the local index (0-3) of its opposite corner.

    The corner sets are matched by :func:`tetcontact.mesh.boundary.locate_faces`, whose
    keys do not overflow int64 on meshes of any size.
    """
    # face j of a tet (TET4.faces, outward for a positive tet) is opposite its corner j
    hit = locate_faces(corners[:, TET4.faces].reshape(-1, 3), faces)
    if (hit < 0).any():
        raise InputError(f"{name} mesh: a boundary face is not a face of any tet")
    return hit // 4, hit % 4


def _signed_volume6(c: np.ndarray) -> np.ndarray:
    """Six times the signed volumes of tets with corners ``c`` ``shape=(m, 4, 3)``."""
    return np.einsum("ij,ij->i", np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]),
                     c[:, 3] - c[:, 0])


class ContactSurface:
    """Boundary surface and volume of a tet mesh, for detection and projection.

    Attributes (topology, fixed at construction):
        name: What the surface is, for messages (``"target"``).
        tets: Corner tets ``shape=(m, 4)`` int64.
        triangles: Boundary corner triangles ``shape=(f, 3)`` int64, right-hand normal
            outward (oriented once, away from the opposite corner of the owner).
        face_owner: Tet owning each boundary triangle ``shape=(f,)``.
        boundary_nodes: Sorted corner nodes on the boundary ``shape=(b,)``.
        layer_tets: Surface-layer tets, those with at least one boundary node, ``(l,)``.

    Attributes (geometry, recomputed by :meth:`update`):
        points: Node coordinates [m] ``shape=(n, 3)`` (all nodes of the mesh).
        tet_centroids: ``shape=(m, 3)`` [m]; ``tet_radius`` [m] the largest
            centroid-to-corner distance over all tets, so that a point inside tet ``e``
            lies within ``tet_radius`` of its centroid.
        tet_tree: ``cKDTree`` of ``tet_centroids`` (built on first use).
        tet_lower, tet_upper: Axis-aligned boxes of the tets ``shape=(m, 3)`` [m].
        face_normals: Outward unit normals ``shape=(f, 3)``; ``face_areas`` ``(f,)`` [m^2].
        node_normals: Area-weighted unit normals ``shape=(n, 3)`` (zero off the boundary).
        vertex_pseudonormals: Angle-weighted pseudonormals ``shape=(n, 3)``;
            ``edge_pseudonormals`` ``shape=(f, 3, 3)``, the sum of the two face normals at
            edges ab, bc, ca of each triangle (both normalized). Used for the
            inside/outside sign of the signed distance (exact for a closed, consistently
            oriented surface) and as the projection normal where the closest point is a
            vertex or edge point at zero distance.
        tri_centroids: ``shape=(f, 3)``; ``tri_radii`` ``(f,)`` [m] each triangle's
            largest centroid-to-corner distance, ``tri_radius`` their maximum;
            ``tri_tree`` the ``cKDTree`` of the centroids (built on first use).
        layer_tree: ``cKDTree`` of the layer tets' centroids (built on first use);
            ``layer_radius`` as ``tet_radius`` over the layer tets.
        layer_thickness: Thickness of the surface layer [m]: the minimum over boundary
            triangles of the height of the owning tet over that triangle,
            ``3 V / A``. A displacement per step smaller than this cannot carry a node
            through the layer tet under a boundary face (paper section 3.2).
        bbox: ``shape=(2, 3)`` [m], lower and upper corners of the corner nodes.

    The thickness (the smallest distance, over boundary triangles, from a triangle's
    centroid along its inward normal to where that ray leaves the body) is
    :func:`tetcontact.contact.rays.thickness_up_to`: a node that moves less than half of
    it in a step cannot cross the body, nor end up nearer to its far side.

    Args:
        mesh: The volume mesh (tet4 or tet10), either orientation.
        frozen: A surface that never moves: :meth:`update` raises
            :class:`FrozenSurfaceError`.
        name: What the surface is, for messages.

    Raises:
        InputError: The mesh is not a tet mesh, or a boundary face has no owning tet.
    """

    def __init__(self, mesh: TetMesh, frozen: bool = False, name: str = "surface") -> None:
        points = np.ascontiguousarray(mesh.points, dtype=np.float64)
        cells = np.asarray(mesh.cells, dtype=np.int64)
        if points.ndim != 2 or points.shape[1] != 3 or cells.ndim != 2 or cells.shape[0] == 0:
            raise InputError(
                f"{name} mesh: expected points (n, 3) and cells (m, 4|10), got "
                f"{points.shape} and {cells.shape}"
            )
        self.name = name
        self._frozen = bool(frozen)
        corner_nodes = element_for_cells(cells, f"{name} mesh").n_corners
        tets = np.ascontiguousarray(cells[:, :corner_nodes])
        self.tets = tets
        self._tet_nodes = np.unique(tets)

        # the corner triangles of the mesh's boundary (the same for its corner tets),
        # computed once per mesh
        faces = np.array(boundary_faces(mesh)[:, :3], dtype=np.int64)
        owner, opposite_local = face_owners(tets, faces, name)
        # Orient every face outward: away from the opposite corner of its owner. Row 0
        # stays first, so the normal of a flipped face is the exact negative.
        a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
        opp = points[tets[owner, opposite_local]]
        flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), opp - a) > 0
        faces[flip] = faces[flip][:, [0, 2, 1]]
        self.triangles = faces
        self.face_owner = owner
        self.boundary_nodes = np.unique(faces)
        # each triangle edge ab, bc, ca -> its undirected edge (shared by two triangles)
        edges = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]],
                         axis=1).reshape(-1, 2)
        _, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
        self._edge_of = inverse.ravel()
        on_boundary = np.zeros(points.shape[0], dtype=bool)
        on_boundary[self.boundary_nodes] = True
        self.layer_tets = np.flatnonzero(on_boundary[tets].any(axis=1))
        self._set_geometry(points)
        # sign of each tet's volume as meshed: update() refuses a tet that inverts
        self._orientation = None if frozen else np.sign(_signed_volume6(points[tets]))

    @property
    def frozen(self) -> bool:
        """True for a surface that never moves (:meth:`update` raises)."""
        return self._frozen

    def update(self, points: np.ndarray) -> None:
        """New coordinates of the same nodes: recompute every geometric attribute.

        The result equals a surface built afresh on the moved mesh, attribute by
        attribute and query by query (``tests/contact/test_surface.py``). The KD-trees
        are rebuilt on their first use; ``revision`` counts up, so the
        thickness (:func:`tetcontact.contact.rays.thickness_up_to`) is searched again.

        Args:
            points: Node coordinates [m] ``shape=(n, 3)``, all nodes of the mesh in its
                numbering (mid-edge nodes of a tet10 mesh included, and ignored).

        Raises:
            FrozenSurfaceError: The surface is frozen (a rigid, fixed target).
            ValueError: ``points`` is not ``(n, 3)`` for this mesh's ``n`` nodes.
            RunFailure: A coordinate is not finite, or a tet is flat or inverted
                (its volume changed sign) in the new coordinates.
        """
        if self._frozen:
            raise FrozenSurfaceError(f"the {self.name} surface is frozen; it cannot update")
        x = np.ascontiguousarray(points, dtype=np.float64)
        if x.shape != self.points.shape:
            raise ValueError(f"{self.name} surface: update expects points of shape "
                             f"{self.points.shape}, got {x.shape}")
        bad = ~np.isfinite(x[self._tet_nodes]).all(axis=1)
        if bad.any():
            node = int(self._tet_nodes[np.argmax(bad)])
            raise RunFailure(f"{self.name} surface: node {node} has non-finite coordinates")
        sign = np.sign(_signed_volume6(x[self.tets]))
        flipped = (sign != self._orientation) & (self._orientation != 0)
        if flipped.any():
            raise RunFailure(f"{self.name} surface: {int(flipped.sum())} tet(s) flat or "
                             f"inverted in the new coordinates (tet {int(np.argmax(flipped))})")
        self._set_geometry(x)

    def _set_geometry(self, points: np.ndarray) -> None:
        tets, faces, owner = self.tets, self.triangles, self.face_owner
        self.points = points
        corners = points[tets]
        self.tet_centroids = corners.mean(axis=1)
        self.tet_radius = float(
            np.sqrt(((corners - self.tet_centroids[:, None]) ** 2).sum(-1).max())
        )
        # Axis-aligned boxes of the tets, for a cheap filter before eq. (11).
        self.tet_lower = corners.min(axis=1)
        self.tet_upper = corners.max(axis=1)
        used = points[self._tet_nodes]
        self.bbox = np.stack([used.min(0), used.max(0)])

        a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
        cross = np.cross(b - a, c - a)
        area2 = np.linalg.norm(cross, axis=1)
        self.face_areas = 0.5 * area2
        self.face_normals = cross / area2[:, None]
        self._compute_node_normals()
        self._compute_edge_pseudonormals()

        tri = points[faces]
        self.tri_centroids = tri.mean(axis=1)
        self.tri_radii = np.sqrt(((tri - self.tri_centroids[:, None]) ** 2).sum(-1).max(1))
        self.tri_radius = float(self.tri_radii.max())

        lc = corners[self.layer_tets]
        self.layer_radius = float(
            np.sqrt(((lc - self.tet_centroids[self.layer_tets, None]) ** 2).sum(-1).max())
        )
        d = corners[owner]
        vol6 = np.abs(_signed_volume6(d))
        # h = 3 V / A = (6 V) / (2 A)
        self.layer_thickness = float((vol6 / area2).min())
        self._trees: dict[str, cKDTree] = {}
        # counts the geometries set: what is cached elsewhere for one geometry (the
        # thickness of contact.rays.thickness_up_to) is keyed by it
        self.revision = getattr(self, "revision", -1) + 1
        self._size_classes: list[tuple[np.ndarray, cKDTree, float]] | None = None

    def _tree(self, key: str, data) -> cKDTree:
        tree = self._trees.get(key)
        if tree is None:
            tree = self._trees[key] = cKDTree(data())
        return tree

    @property
    def tet_tree(self) -> cKDTree:
        return self._tree("tet", lambda: self.tet_centroids)

    @property
    def tri_tree(self) -> cKDTree:
        return self._tree("tri", lambda: self.tri_centroids)

    @property
    def layer_tree(self) -> cKDTree:
        return self._tree("layer", lambda: self.tet_centroids[self.layer_tets])

    def triangle_size_classes(self) -> list[tuple[np.ndarray, cKDTree, float]]:
        """Boundary triangles grouped by radius (factors of 2): ``(ids, KD-tree of their
        centroids, largest radius)`` per class. On a graded mesh a query near small facets
        then searches with a small radius. Built on first use."""
        if self._size_classes is None:
            r = self.tri_radii
            k = np.floor(np.log2(r / r.min())).astype(np.int64)
            self._size_classes = [
                (ids, cKDTree(self.tri_centroids[ids]), float(r[ids].max()))
                for ids in (np.flatnonzero(k == j) for j in np.unique(k))]
        return self._size_classes

    n_tets = property(lambda self: len(self.tets), doc="Number of (corner) tets.")
    n_triangles = property(lambda self: len(self.triangles), doc="Number of boundary triangles.")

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
        inverse = self._edge_of
        acc = np.zeros((int(inverse.max()) + 1, 3))
        np.add.at(acc, inverse, np.repeat(self.face_normals, 3, axis=0))
        self.edge_pseudonormals = _normalize_rows(acc)[inverse].reshape(-1, 3, 3)


def _normalize_rows(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=1)
    out = np.zeros_like(v)
    ok = norm > 0
    out[ok] = v[ok] / norm[ok, None]
    return out
