"""Body-force load vector (consistent, by quadrature)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tetcontact.elements import TET_DEGREE5, element_for_cells
from tetcontact.fem.kinematics import shape_gradients_at

__all__ = ["assemble_body_force", "quadrature_points", "QUAD_POINTS", "QUAD_WEIGHTS"]

QUAD_POINTS, QUAD_WEIGHTS = TET_DEGREE5.points, TET_DEGREE5.weights
"""64-point collapsed Gauss rule on the reference tet (exact to degree 5, weights sum 1/6);
also used by the tests to measure L2 errors."""


def quadrature_points(points: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Physical quadrature points ``(m, q, 3)`` [m] and weights ``(m, q)`` [m^3]."""
    element = element_for_cells(cells)
    N = element.shape(QUAD_POINTS)  # (q, nn)
    x = np.einsum("qa,mai->mqi", N, points[cells])
    det = shape_gradients_at(points, cells, element, QUAD_POINTS)[1]
    return x, np.abs(det) * QUAD_WEIGHTS


def assemble_body_force(
    points: np.ndarray,
    cells: np.ndarray,
    f: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """Consistent nodal load F_ai = int N_a f_i dOmega [N] ``shape=(3n,)``.

    Args:
        points: ``shape=(n, 3)`` [m]. cells: ``shape=(m, 4|10)``.
        f: Body force density [N/m^3], maps points ``(k, 3)`` to ``(k, 3)``.
    """
    N = element_for_cells(cells).shape(QUAD_POINTS)
    x, w = quadrature_points(points, cells)
    fx = np.asarray(f(x.reshape(-1, 3)), dtype=np.float64).reshape(x.shape)
    Fe = np.einsum("qa,mq,mqi->mai", N, w, fx)
    F = np.zeros((len(points), 3))
    for i in range(3):
        F[:, i] = np.bincount(cells.ravel(), weights=Fe[..., i].ravel(), minlength=len(points))
    return F.ravel()
