"""Tet4, Tet10 and their facet elements Tri3, Tri6 (Gmsh node order).

Tet: corners 0-3, mid-edge nodes 4-9 on edges (0,1), (1,2), (2,0), (0,3), (2,3), (1,3);
barycentrics L0 = 1 - xi - eta - zeta, L1 = xi, L2 = eta, L3 = zeta. Triangle: corners
0-2, mid-edge nodes 3-5 on (0,1), (1,2), (2,0); L0 = 1 - s - t, L1 = s, L2 = t. Quadratic
shapes: N_k = L_k (2 L_k - 1) at corners, N_kl = 4 L_k L_l at edges.
"""

from __future__ import annotations

import numpy as np

from tetcontact.elements.element import Element
from tetcontact.elements.quadrature import (
    TET_CENTROID,
    TET_DEGREE2,
    TET_DEGREE5,
    TRI_CENTROID,
    TRI_DEGREE4,
)

__all__ = ["TET4", "TET10", "TRI3", "TRI6"]

_TET_EDGES = np.array([[0, 1], [1, 2], [2, 0], [0, 3], [2, 3], [1, 3]], dtype=np.int64)
_TRI_EDGES = np.array([[0, 1], [1, 2], [2, 0]], dtype=np.int64)
# Outward faces of a positively oriented tet (right-hand rule on the corners); tet10 faces
# append the mid-edge nodes of the face edges (0,1), (1,2), (2,0).
_TET_FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)
_TET10_FACES = np.array(
    [[1, 2, 3, 5, 8, 9], [0, 3, 2, 7, 8, 6], [0, 1, 3, 4, 9, 7], [0, 2, 1, 6, 5, 4]],
    dtype=np.int64,
)
_DL_TET = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
_DL_TRI = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])


def _tet_bary(xi: np.ndarray) -> np.ndarray:
    xi = np.atleast_2d(xi)
    return np.column_stack([1.0 - xi.sum(axis=1), xi])


def _tet4_shape(xi: np.ndarray) -> np.ndarray:
    """Tet4 shapes at ``xi (p, 3)`` -> ``(p, 4)``."""
    return _tet_bary(xi)


def _tet4_gradients(xi: np.ndarray) -> np.ndarray:
    """Tet4 reference gradients at ``xi (p, 3)`` -> ``(p, 4, 3)`` (constant)."""
    return np.tile(_DL_TET, (len(np.atleast_2d(xi)), 1, 1))


def _tet10_shape(xi: np.ndarray) -> np.ndarray:
    """Tet10 shapes at ``xi (p, 3)`` -> ``(p, 10)``."""
    L = _tet_bary(xi)
    N = np.empty((L.shape[0], 10))
    N[:, :4] = L * (2.0 * L - 1.0)
    N[:, 4:] = 4.0 * L[:, _TET_EDGES[:, 0]] * L[:, _TET_EDGES[:, 1]]
    return N


def _tet10_gradients(xi: np.ndarray) -> np.ndarray:
    """Tet10 reference gradients dN_a/dxi_r at ``xi (p, 3)`` -> ``(p, 10, 3)``."""
    L = _tet_bary(xi)
    dN = np.empty((L.shape[0], 10, 3))
    dN[:, :4] = (4.0 * L - 1.0)[:, :, None] * _DL_TET[None]
    k, l_ = _TET_EDGES[:, 0], _TET_EDGES[:, 1]
    dN[:, 4:] = 4.0 * (L[:, k, None] * _DL_TET[l_][None] + L[:, l_, None] * _DL_TET[k][None])
    return dN


def _tri3_shape(xi: np.ndarray) -> np.ndarray:
    """Tri3 shapes at ``xi (p, 2)`` -> ``(p, 3)``."""
    s, t = xi[:, 0], xi[:, 1]
    return np.column_stack([1 - s - t, s, t])


def _tri3_gradients(xi: np.ndarray) -> np.ndarray:
    """Tri3 reference gradients at ``xi (p, 2)`` -> ``(p, 3, 2)`` (constant)."""
    return np.tile(_DL_TRI, (len(xi), 1, 1))


def _tri6_shape(xi: np.ndarray) -> np.ndarray:
    """Tri6 shapes at ``xi (p, 2)`` -> ``(p, 6)``."""
    s, t = xi[:, 0], xi[:, 1]
    l0, l1, l2 = 1 - s - t, s, t
    return np.column_stack([l0 * (2 * l0 - 1), l1 * (2 * l1 - 1), l2 * (2 * l2 - 1),
                            4 * l0 * l1, 4 * l1 * l2, 4 * l2 * l0])


def _tri6_gradients(xi: np.ndarray) -> np.ndarray:
    """Tri6 reference gradients at ``xi (p, 2)`` -> ``(p, 6, 2)``."""
    s, t = xi[:, 0], xi[:, 1]
    L = np.column_stack([1 - s - t, s, t])
    dN = np.zeros((len(xi), 6, 2))
    dN[:, :3] = (4 * L - 1)[:, :, None] * _DL_TRI[None]
    a, b = _TRI_EDGES[:, 0], _TRI_EDGES[:, 1]
    dN[:, 3:] = 4 * (L[:, a, None] * _DL_TRI[b][None] + L[:, b, None] * _DL_TRI[a][None])
    return dN


_TET_RULES = (TET_CENTROID, TET_DEGREE2, TET_DEGREE5)
_TRI_RULES = (TRI_CENTROID, TRI_DEGREE4)
_NO_FACES = np.zeros((0, 0), dtype=np.int64)

TRI3 = Element(
    name="tri3", dim=2, order=1, n_nodes=3, n_corners=3, edges=_TRI_EDGES.copy(),
    faces=_NO_FACES.copy(), reflection=np.array([0, 2, 1], dtype=np.int64),
    gmsh_type=2, vtk_type=5, meshio_type="triangle", gmsh_to_vtk=np.arange(3),
    rules=_TRI_RULES, shape=_tri3_shape, shape_gradients=_tri3_gradients,
    affine=True, stiffness_degree=0, strain_point=TRI_CENTROID.points.copy(),
)
"""Linear triangle (facet of tet4)."""

TRI6 = Element(
    name="tri6", dim=2, order=2, n_nodes=6, n_corners=3, edges=_TRI_EDGES.copy(),
    faces=_NO_FACES.copy(), reflection=np.array([0, 2, 1, 5, 4, 3], dtype=np.int64),
    gmsh_type=9, vtk_type=22, meshio_type="triangle6", gmsh_to_vtk=np.arange(6),
    rules=_TRI_RULES, shape=_tri6_shape, shape_gradients=_tri6_gradients,
    affine=False, stiffness_degree=2, strain_point=TRI_CENTROID.points.copy(),
)
"""Quadratic triangle (facet of tet10)."""

TET4 = Element(
    name="tet4", dim=3, order=1, n_nodes=4, n_corners=4, edges=_TET_EDGES.copy(),
    faces=_TET_FACES.copy(), facet=TRI3,
    reflection=np.array([0, 2, 1, 3], dtype=np.int64),
    gmsh_type=4, vtk_type=10, meshio_type="tetra", gmsh_to_vtk=np.arange(4),
    rules=_TET_RULES, shape=_tet4_shape, shape_gradients=_tet4_gradients,
    affine=True, stiffness_degree=0, strain_point=TET_CENTROID.points.copy(),
    # the NumPy kernel on contiguous length-m rows (fem/tet4.py) is the measured fast
    # path for tet4; it writes the entries entry-major
    scatter_layout="entry_major", stiffness_kernel="linear_tet",
)
"""Linear tetrahedron."""

TET10 = Element(
    name="tet10", dim=3, order=2, n_nodes=10, n_corners=4, edges=_TET_EDGES.copy(),
    faces=_TET10_FACES.copy(), facet=TRI6,
    reflection=np.array([0, 2, 1, 3, 6, 5, 4, 7, 9, 8], dtype=np.int64),
    # VTK quadratic tetra orders the edges 01, 12, 02, 03, 13, 23.
    gmsh_type=11, vtk_type=24, meshio_type="tetra10",
    gmsh_to_vtk=np.array([0, 1, 2, 3, 4, 5, 6, 7, 9, 8]),
    rules=_TET_RULES, shape=_tet10_shape, shape_gradients=_tet10_gradients,
    affine=False, stiffness_degree=2, strain_point=TET_CENTROID.points.copy(),
    scatter_layout="element_major", stiffness_kernel="quadrature",
)
"""Quadratic tetrahedron (isoparametric)."""
