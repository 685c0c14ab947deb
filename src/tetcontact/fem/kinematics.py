"""Kinematics at quadrature points: physical shape-function gradients on a configuration,
volume weights and the deformation gradient F = I + grad_X u (total Lagrangian).

Generic over the element objects (``tetcontact.elements``): the element gives the
reference gradients and the quadrature rule; nothing here branches on the node count.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tetcontact.elements import Element, QuadratureRule, element_for_cells
from tetcontact.errors import RunFailure
from tetcontact.fem import kernels
from tetcontact.fem.kernels import jacobian_inverses

__all__ = [
    "QuadraturePoints",
    "check_jacobians",
    "deformation_gradients",
    "element_dofs",
    "quadrature_points",
    "shape_gradients_at",
    "stiffness_rule",
]


class QuadraturePoints(NamedTuple):
    """Gradients and volume weights of a mesh at the points of one quadrature rule.

    Attributes:
        grads: ``grads[e, q, a, J] = dN_a/dX_J`` [1/m] ``shape=(m, q, nn, 3)``.
        weights: ``w_q det J_q`` [m^3] ``shape=(m, q)``; they sum to each element's volume.
    """

    grads: np.ndarray
    weights: np.ndarray


def element_dofs(cells: np.ndarray) -> np.ndarray:
    """Global DOFs of each element ``shape=(m, 3 nn)``, ``3 * node + component``."""
    # (the width spelled out: a rank of a distributed run may own no cell of a body)
    return (3 * cells[:, :, None] + np.arange(3)).reshape(len(cells), 3 * cells.shape[1])


def stiffness_rule(element: Element) -> QuadratureRule:
    """The rule the stiffness uses, ``element.stiffness_rule``: exact for grad N . grad N
    on straight-sided elements (the centroid for tet4, the 4-point rule for tet10)."""
    return element.stiffness_rule


def shape_gradients_at(
    points: np.ndarray, cells: np.ndarray, element: Element, xi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Physical gradients and Jacobian determinants of ``element`` at reference points.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        cells: Cells of ``element`` ``shape=(m, nn)``.
        element: The element type (its ``shape_gradients``).
        xi: Reference points ``shape=(p, 3)``.

    Returns:
        ``(grads, detJ)``: ``grads[e, q, a, i] = dN_a/dx_i`` [1/m] ``shape=(m, p, nn, 3)``;
        ``detJ`` [m^3 per reference volume] ``shape=(m, p)`` (6 x volume on straight tets).
        A degenerate element gives det 0 and non-finite gradients (``check_jacobians``).
    """
    dN = element.shape_gradients(xi)  # (p, nn, 3)
    compiled = kernels.physical_gradients(points, cells, dN, element.affine)
    if compiled is not None:
        return compiled
    x = points[cells]  # (m, nn, 3)
    if element.affine:  # one Jacobian per element, whatever the point
        J = np.einsum("mai,ar->mir", x, dN[0])  # J[i, r] = dx_i/dxi_r
        Jinv, det = jacobian_inverses(J)
        grads = np.einsum("par,mri->mpai", dN, Jinv)
        return grads, np.repeat(det[:, None], len(dN), axis=1)
    J = np.einsum("mai,par->mpir", x, dN)
    Jinv, det = jacobian_inverses(J)
    grads = np.einsum("par,mpri->mpai", dN, Jinv)
    return grads, det


def check_jacobians(det: np.ndarray) -> None:
    """Raise ``RunFailure`` naming the first element with a non-positive Jacobian at any
    quadrature point of ``det (m, p)`` (an inverted or degenerate element)."""
    bad = np.flatnonzero(~(det.min(axis=1) > 0.0)) if len(det) else np.array([], int)
    if bad.size:
        e = int(bad[0])
        raise RunFailure(
            f"element {e} has a non-positive Jacobian {det[e].min():.3e} "
            f"({bad.size} inverted or degenerate elements)"
        )


def quadrature_points(
    points: np.ndarray, cells: np.ndarray, rule: QuadratureRule | None = None
) -> QuadraturePoints:
    """Gradients and volume weights at ``rule``'s points (default ``stiffness_rule``).

    Args:
        points: Node coordinates of the configuration [m] ``shape=(n, 3)``.
        cells: ``shape=(m, nn)`` of a registered element.
        rule: Quadrature rule on the reference element.

    Raises:
        RunFailure: an element with a non-positive Jacobian.
    """
    cells = np.asarray(cells)
    element = element_for_cells(cells)
    rule = stiffness_rule(element) if rule is None else rule
    grads, det = shape_gradients_at(np.asarray(points, dtype=np.float64), cells, element,
                                    rule.points)
    check_jacobians(det)
    return QuadraturePoints(grads, det * rule.weights)


def deformation_gradients(grads: np.ndarray, cells: np.ndarray, u: np.ndarray) -> np.ndarray:
    """F = I + sum_a u_a (x) grad N_a [-] ``shape=(m, q, 3, 3)``, ``F[e, q, i, J]``.

    Args:
        grads: Reference-configuration gradients ``shape=(m, q, nn, 3)`` [1/m].
        cells: ``shape=(m, nn)``.
        u: Displacements [m] ``shape=(3n,)`` or ``(n, 3)``.
    """
    U = np.asarray(u, dtype=np.float64).reshape(-1, 3)[cells]  # (m, nn, 3)
    return np.einsum("mai,mqaj->mqij", U, grads) + np.eye(3)
