"""The element type: topology, shape functions and quadrature of one reference element."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tetcontact.elements.quadrature import QuadratureRule

__all__ = ["Element"]


@dataclass(frozen=True, eq=False)
class Element:
    """A Lagrange element on a reference simplex (Gmsh node order).

    Attributes:
        name: Registry key (``"tet4"``, ``"tet10"``, ``"tri3"``, ``"tri6"``).
        dim: Reference dimension (3 tetrahedra, 2 triangles).
        order: Polynomial order (1 or 2).
        n_nodes: Nodes per element.
        n_corners: Corner (vertex) nodes; they come first.
        edges: Corner pairs of the edges ``shape=(e, 2)``; for quadratic elements the
            mid-edge node of edge ``k`` is local node ``n_corners + k``.
        faces: Local nodes of the facets ``shape=(f, facet.n_nodes)``, corners ordered
            so that the right-hand rule gives the outward normal of a positively
            oriented element, then the facet's mid-edge nodes (empty for triangles).
        facet: The facet element (tri3 for tet4, tri6 for tet10; None for triangles).
        reflection: Node permutation that swaps corners 1 and 2 (and the mid-edge nodes
            with them): it turns a negatively oriented element into a positive one.
        gmsh_type: Gmsh element type code. vtk_type: VTK cell type code.
        meshio_type: meshio cell block name.
        gmsh_to_vtk: Node permutation from Gmsh to VTK order ``shape=(n_nodes,)``.
        rules: Quadrature rules on the reference element, by increasing degree.
        shape: ``shape(xi (p, dim)) -> N (p, n_nodes)`` shape functions.
        shape_gradients: ``shape_gradients(xi (p, dim)) -> dN (p, n_nodes, dim)``
            reference gradients dN_a/dxi_r.
        affine: The map from the reference element is affine (its Jacobian is the same
            at every point: the linear simplex), so kinematics evaluates it once.
        stiffness_degree: Degree the stiffness rule must be exact to: that of
            grad N . grad N on a straight-sided element, 2 (order - 1).
        strain_point: Reference point ``shape=(1, dim)`` where element strains and
            stresses are reported (the centroid).
        scatter_layout: Layout of the element stiffness entries the assembly sums,
            ``"entry_major"`` ``(n_upper_local, m)`` or ``"element_major"``
            ``(m, n_upper_local)``: the layout the element's stiffness kernel writes.
        stiffness_kernel: Name of the kernel in ``fem.stiffness.STIFFNESS_KERNELS`` that
            evaluates the element's stiffness entries (``"quadrature"``: the generic
            compiled kernel; ``"linear_tet"``: the measured tet4 fast path).
    """

    name: str
    dim: int
    order: int
    n_nodes: int
    n_corners: int
    edges: np.ndarray
    faces: np.ndarray
    reflection: np.ndarray
    gmsh_type: int
    vtk_type: int
    meshio_type: str
    gmsh_to_vtk: np.ndarray
    rules: tuple[QuadratureRule, ...]
    shape: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    shape_gradients: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    facet: Element | None = field(default=None, repr=False)
    affine: bool = False
    stiffness_degree: int = 0
    strain_point: np.ndarray = field(default_factory=lambda: np.zeros((1, 0)), repr=False)
    scatter_layout: str = "element_major"
    stiffness_kernel: str = "quadrature"

    def __post_init__(self) -> None:
        if self.scatter_layout not in ("entry_major", "element_major"):
            raise ValueError(f"{self.name}: unknown scatter_layout {self.scatter_layout!r}")
        for name in ("edges", "faces", "reflection", "gmsh_to_vtk", "strain_point"):
            getattr(self, name).setflags(write=False)

    @property
    def edge_nodes(self) -> np.ndarray:
        """Local mid-edge nodes, one per row of ``edges`` (empty for linear elements)."""
        if self.order == 1:
            return np.zeros(0, dtype=np.int64)
        return np.arange(self.n_corners, self.n_nodes, dtype=np.int64)

    @property
    def reference_nodes(self) -> np.ndarray:
        """Node coordinates on the reference simplex ``shape=(n_nodes, dim)``: the origin
        and the unit vectors, then the midpoints of ``edges`` for quadratic elements."""
        corners = np.vstack([np.zeros(self.dim), np.eye(self.dim)])
        if self.order == 1:
            return corners
        return np.vstack([corners, 0.5 * (corners[self.edges[:, 0]] + corners[self.edges[:, 1]])])

    @property
    def vtk_to_gmsh(self) -> np.ndarray:
        """Node permutation from VTK (and meshio) order to Gmsh order ``(n_nodes,)``."""
        return np.argsort(self.gmsh_to_vtk)

    @property
    def pressure_nodes(self) -> np.ndarray:
        """Local nodes whose shape functions integrate to a positive value over the
        reference element ``(p,) int64``: where a uniform pressure puts its consistent load
        (every node of a linear element; the mid-edge nodes of tri6, whose corners
        integrate to zero, and of tet10, whose corners integrate below zero). The other
        nodes carry no meaningful force-over-area ratio."""
        r = self.rules[-1]
        integrals = self.shape(r.points).T @ r.weights
        return np.flatnonzero(integrals > 1e-12 * r.weights.sum()).astype(np.int64)

    @property
    def stiffness_rule(self) -> QuadratureRule:
        """The quadrature rule of the stiffness (and of the internal forces and
        tangents): the first rule exact to ``stiffness_degree``."""
        return self.rule(self.stiffness_degree)

    def rule(self, degree: int) -> QuadratureRule:
        """The first of ``rules`` that is exact to ``degree`` (a ``ValueError`` if none)."""
        for r in self.rules:
            if r.degree >= degree:
                return r
        raise ValueError(f"{self.name}: no quadrature rule of degree {degree}")
