"""Quadrature rules on the reference tetrahedron and the reference triangle.

Reference tet: (0,0,0), (1,0,0), (0,1,0), (0,0,1), volume 1/6. Reference triangle:
(0,0), (1,0), (0,1), area 1/2. Weights sum to the reference measure.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "QuadratureRule",
    "TET_CENTROID",
    "TET_DEGREE2",
    "TET_DEGREE5",
    "TRI_CENTROID",
    "TRI_DEGREE4",
]


class QuadratureRule(NamedTuple):
    """A quadrature rule on a reference element.

    Attributes:
        points: Reference coordinates ``shape=(q, dim)``.
        weights: Weights ``shape=(q,)`` (sum = reference measure).
        degree: Every polynomial of total degree <= ``degree`` is integrated exactly.
    """

    points: np.ndarray
    weights: np.ndarray
    degree: int


TET_CENTROID = QuadratureRule(np.array([[0.25, 0.25, 0.25]]), np.array([1.0 / 6.0]), 1)
"""One point at the centroid (the tet10 strain evaluation point)."""

# The symmetric 4-point rule: barycentrics (a, b, b, b) permuted, weights 1/24.
_A, _B = 0.5854101966249685, 0.1381966011250105
TET_DEGREE2 = QuadratureRule(
    np.array([[_B, _B, _B], [_A, _B, _B], [_B, _A, _B], [_B, _B, _A]]),
    np.full(4, 1.0 / 24.0),
    2,
)
"""4-point degree-2 rule (the tet10 stiffness rule: grad N . grad N is of degree 2)."""


def _collapsed_rule() -> tuple[np.ndarray, np.ndarray]:
    # A 4x4x4 Gauss-Legendre product rule collapsed onto the tet (Duffy): positive weights.
    g, w = np.polynomial.legendre.leggauss(4)
    g = 0.5 * (g + 1.0)
    w = 0.5 * w
    a, b, c = np.meshgrid(g, g, g, indexing="ij")
    wa, wb, wc = np.meshgrid(w, w, w, indexing="ij")
    xi = a
    eta = b * (1.0 - a)
    zeta = c * (1.0 - a) * (1.0 - b)
    weights = wa * wb * wc * (1.0 - a) ** 2 * (1.0 - b)
    return np.column_stack([xi.ravel(), eta.ravel(), zeta.ravel()]), weights.ravel()


TET_DEGREE5 = QuadratureRule(*_collapsed_rule(), 5)
"""64-point collapsed Gauss rule (body forces, L2 errors), exact to degree 5."""

TRI_CENTROID = QuadratureRule(np.array([[1.0 / 3.0, 1.0 / 3.0]]), np.array([0.5]), 1)
"""One point at the triangle's centroid."""

# Symmetric 6-point rule (Strang-Fix / Dunavant degree 4).
_T6_A, _T6_B = 0.445948490915965, 0.091576213509771
TRI_DEGREE4 = QuadratureRule(
    np.array([[_T6_A, _T6_A], [1 - 2 * _T6_A, _T6_A], [_T6_A, 1 - 2 * _T6_A],
              [_T6_B, _T6_B], [1 - 2 * _T6_B, _T6_B], [_T6_B, 1 - 2 * _T6_B]]),
    np.r_[np.full(3, 0.223381589678011), np.full(3, 0.109951743655322)] / 2.0,
    4,
)
"""6-point degree-4 rule (tri6 tributary areas, surface tractions)."""
