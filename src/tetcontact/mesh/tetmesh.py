"""The tetrahedral mesh record shared by every stage of the pipeline."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tetcontact.elements import Element, element_for_cells

__all__ = ["TetMesh"]


@dataclass
class TetMesh:
    """A tetrahedral mesh of one body.

    Attributes:
        points: Node coordinates [m] ``shape=(n, 3)``, float64.
        cells: Tetrahedra ``shape=(m, 4)`` (tet4) or ``shape=(m, 10)`` (tet10, Gmsh node
            order: 4 corners, then mid-edge nodes on edges 01, 12, 20, 03, 23, 13), int64,
            positively oriented (corner volume > 0).
        node_groups: Named node sets (Gmsh physical groups of any dimension), each an
            int64 array of node indices, sorted and unique.
        face_groups: Named boundary-face sets (Gmsh 2D physical groups), each
            ``shape=(k, 3)`` or ``(k, 6)`` int64 triangles.

    Quantities derived from the arrays (the boundary, see
    ``tetcontact.mesh.boundary.compute_boundary``) are computed once and kept in
    ``_derived``, keyed by the identity of the arrays they come from: replace an array to
    change the mesh, do not modify it in place.
    """

    points: np.ndarray
    cells: np.ndarray
    node_groups: dict[str, np.ndarray] = field(default_factory=dict)
    face_groups: dict[str, np.ndarray] = field(default_factory=dict)
    _derived: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_cells(self) -> int:
        return int(self.cells.shape[0])

    @property
    def order(self) -> int:
        """Polynomial order of the elements: 1 (tet4) or 2 (tet10)."""
        return self.element.order

    @property
    def element(self) -> Element:
        """The element of ``cells`` (tet4 or tet10)."""
        return element_for_cells(self.cells)
