"""Body-force load vector (consistent, by quadrature)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tetcontact.fem.tet10 import tet10_gradients, tet10_shape

__all__ = ["assemble_body_force", "quadrature_points", "QUAD_POINTS", "QUAD_WEIGHTS"]

# A 3x3x3 Gauss-Legendre product rule collapsed onto the tet (Duffy): positive weights,
# exact to degree 5 (4 points per direction); also used by the tests to measure L2 errors.
_g, _w = np.polynomial.legendre.leggauss(4)
_g = 0.5 * (_g + 1.0)
_w = 0.5 * _w


def _collapsed_rule() -> tuple[np.ndarray, np.ndarray]:
    a, b, c = np.meshgrid(_g, _g, _g, indexing="ij")
    wa, wb, wc = np.meshgrid(_w, _w, _w, indexing="ij")
    # Duffy map from the unit cube onto the reference tet.
    xi = a
    eta = b * (1.0 - a)
    zeta = c * (1.0 - a) * (1.0 - b)
    w = wa * wb * wc * (1.0 - a) ** 2 * (1.0 - b)
    return np.column_stack([xi.ravel(), eta.ravel(), zeta.ravel()]), w.ravel()


QUAD_POINTS, QUAD_WEIGHTS = _collapsed_rule()
"""64-point collapsed Gauss rule on the reference tet (exact to degree 5, weights sum 1/6)."""


def _shape(order: int, xi: np.ndarray) -> np.ndarray:
    if order == 2:
        return tet10_shape(xi)
    return np.column_stack([1.0 - xi.sum(axis=1), xi])


def quadrature_points(points: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Physical quadrature points ``(m, q, 3)`` [m] and weights ``(m, q)`` [m^3]."""
    order = 1 if cells.shape[1] == 4 else 2
    N = _shape(order, QUAD_POINTS)  # (q, nn)
    x = np.einsum("qa,mai->mqi", N, points[cells])
    if order == 2:
        det = tet10_gradients(points, cells, QUAD_POINTS)[1]
    else:
        p = points[cells]
        det = np.repeat(
            np.linalg.det((p[:, 1:] - p[:, :1]).transpose(0, 2, 1))[:, None], len(N), axis=1
        )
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
    order = 1 if cells.shape[1] == 4 else 2
    N = _shape(order, QUAD_POINTS)
    x, w = quadrature_points(points, cells)
    fx = np.asarray(f(x.reshape(-1, 3)), dtype=np.float64).reshape(x.shape)
    Fe = np.einsum("qa,mq,mqi->mai", N, w, fx)
    F = np.zeros((len(points), 3))
    for i in range(3):
        F[:, i] = np.bincount(cells.ravel(), weights=Fe[..., i].ravel(), minlength=len(points))
    return F.ravel()
