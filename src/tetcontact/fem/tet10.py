"""Quadratic tetrahedron (tet10), isoparametric, Gmsh node order.

Nodes: corners 0-3, then mid-edge nodes of edges (0,1), (1,2), (2,0), (0,3), (2,3), (1,3).
Reference tet (0,0,0), (1,0,0), (0,1,0), (0,0,1); barycentrics L0 = 1 - xi - eta - zeta,
L1 = xi, L2 = eta, L3 = zeta; N_k = L_k (2 L_k - 1) at corners, N_kl = 4 L_k L_l at edges.

The Jacobian is evaluated at every quadrature point, so mid-edge nodes may sit off the
edge midpoints (curved meshes). The weak form is that of ``tet4`` (paper eqs. 7-9).
Stiffness quadrature: the 4-point degree-2 rule (the symmetric 4-point rule: points at barycentrics
(a, b, b, b) permuted, a = 0.5854101966, b = 0.1381966011, weights 1/24) which integrates
grad N . grad N exactly on straight-sided tets (a degree-2 polynomial there).
"""

from __future__ import annotations

import numpy as np

from tetcontact.elements import TET10, TET_DEGREE2
from tetcontact.fem.kinematics import shape_gradients_at
from tetcontact.fem.material import Material
from tetcontact.fem.stiffness import element_stiffness

__all__ = [
    "TET10_EDGES",
    "QUAD4_POINTS",
    "QUAD4_WEIGHTS",
    "tet10_shape",
    "tet10_shape_gradients_ref",
    "tet10_gradients",
    "tet10_stiffness",
]

TET10_EDGES = TET10.edges
QUAD4_POINTS = TET_DEGREE2.points
"""Reference coordinates (xi, eta, zeta) of the 4-point degree-2 rule ``shape=(4, 3)``."""
QUAD4_WEIGHTS = TET_DEGREE2.weights
"""Weights of the 4-point rule (sum = 1/6, the reference volume)."""
tet10_shape = TET10.shape
"""Shape functions at reference points ``xi (p, 3)`` -> ``shape=(p, 10)``."""
tet10_shape_gradients_ref = TET10.shape_gradients
"""Reference gradients dN_a/dxi_r at points ``xi (p, 3)`` -> ``shape=(p, 10, 3)``."""


def tet10_gradients(
    points: np.ndarray, cells: np.ndarray, xi: np.ndarray = QUAD4_POINTS
) -> tuple[np.ndarray, np.ndarray]:
    """Physical gradients and Jacobian determinants of tet10 at reference points.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        cells: Tet10 cells ``shape=(m, 10)``.
        xi: Reference points ``shape=(p, 3)`` (default: the 4 stiffness quadrature points).

    Returns:
        ``(grads, detJ)``: ``grads[e, q, a, i] = dN_a/dx_i`` [1/m] ``shape=(m, p, 10, 3)``;
        ``detJ`` [m^3 per reference volume] ``shape=(m, p)`` (6 x volume on straight tets).
    """
    return shape_gradients_at(points, cells, TET10, xi)


def tet10_stiffness(
    points: np.ndarray, cells: np.ndarray, material: Material, check: bool = True
) -> np.ndarray:
    """Element stiffness of quadratic tets [N/m] ``shape=(m, 30, 30)``, DOF ``3 a + i``.

    4-point degree-2 quadrature (module docstring; ``stiffness.element_stiffness`` of
    ``TET10``). Raises ``RunFailure`` naming the first
    element with a non-positive Jacobian at a quadrature point when ``check`` is set.
    """
    return element_stiffness(points, cells, TET10, material, check)
