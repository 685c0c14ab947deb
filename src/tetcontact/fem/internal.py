"""Internal forces and tangent stiffness of any material (total Lagrangian weak form).

On the reference configuration X with F = I + grad_X u at the points of the element's
stiffness rule (``kinematics.stiffness_rule``), for node a, b and components i, k:

    f_int[a, i]   = sum_q w_q det J_q  P_iJ(F_q) dN_a/dX_J                  [N]
    K_T[ai, bk]   = sum_q w_q det J_q  dN_a/dX_J A_iJkL(F_q) dN_b/dX_L       [N/m]

(P the first Piola-Kirchhoff stress, A = dP/dF, ``tetcontact.materials``). The residual
of a Newton solver is f_int(u) - f_ext and its Jacobian K_T(u). For a small-strain law
(linear elasticity) P = C : sym(grad u), so f_int = K u and K_T = K, the stiffness of
``assembly.StiffnessAssembler.assemble`` on the same coordinates (paper eqs. 7-10).
"""

from __future__ import annotations

import numpy as np

from tetcontact.fem.kinematics import deformation_gradients, element_dofs, quadrature_points
from tetcontact.materials.base import MaterialModel

__all__ = ["assemble_internal_force", "element_internal_forces", "element_tangents"]

#: Elements per block of the tangent products (bounds the (block, q, nn, 3, 3, 3)
#: intermediate to ~20 MB for tet10); the loop runs over blocks, not elements.
_BLOCK = 2048


def _displacements(points_ref: np.ndarray, u: np.ndarray) -> np.ndarray:
    u = np.asarray(u, dtype=np.float64)
    if u.size != np.shape(points_ref)[0] * 3:
        raise ValueError(f"u must have 3 n = {3 * np.shape(points_ref)[0]} entries, "
                         f"got shape {u.shape}")
    return u.reshape(-1, 3)


def element_internal_forces(
    points_ref: np.ndarray, cells: np.ndarray, u: np.ndarray, material: MaterialModel
) -> np.ndarray:
    """Element internal-force vectors [N] ``shape=(m, nn, 3)`` (module docstring).

    Args:
        points_ref: Reference coordinates X [m] ``shape=(n, 3)``.
        cells: Cells of a registered element ``shape=(m, nn)``.
        u: Displacements from X [m] ``shape=(3n,)`` or ``(n, 3)``.
        material: Any ``MaterialModel``.

    Raises:
        RunFailure: an element of X with a non-positive Jacobian.
    """
    cells = np.asarray(cells)
    U = _displacements(points_ref, u)
    qp = quadrature_points(points_ref, cells)
    P = material.stress(deformation_gradients(qp.grads, cells, U))  # (m, q, 3, 3)
    return np.einsum("mqij,mqaj->mai", P * qp.weights[:, :, None, None], qp.grads)


def assemble_internal_force(
    points_ref: np.ndarray, cells: np.ndarray, u: np.ndarray, material: MaterialModel
) -> np.ndarray:
    """Global internal-force vector f_int(u) [N] ``shape=(3n,)``, DOF ``3 node + comp``.

    Args and errors as ``element_internal_forces``; nodes without elements get 0.
    """
    cells = np.asarray(cells)
    fe = element_internal_forces(points_ref, cells, u, material)
    n_dofs = 3 * len(points_ref)
    return np.bincount(element_dofs(cells).ravel(), weights=fe.reshape(-1), minlength=n_dofs)


def element_tangents(
    points_ref: np.ndarray, cells: np.ndarray, u: np.ndarray, material: MaterialModel
) -> np.ndarray:
    """Element tangent matrices dF_int/du [N/m] ``shape=(m, 3 nn, 3 nn)``, DOF ``3 a + i``.

    Args and errors as ``element_internal_forces``. Symmetric when the material tangent
    has the major symmetry (hyperelastic laws), as ``StiffnessAssembler.assemble_elements``
    requires.
    """
    cells = np.asarray(cells)
    U = _displacements(points_ref, u)
    qp = quadrature_points(points_ref, cells)
    m, _, nn, _ = qp.grads.shape
    out = np.empty((m, nn, 3, nn, 3))
    for s in range(0, m, _BLOCK):  # blocks of elements bound the memory
        g = qp.grads[s:s + _BLOCK]
        A = material.tangent(deformation_gradients(g, cells[s:s + _BLOCK], U))
        gw = g * qp.weights[s:s + _BLOCK, :, None, None]
        T = np.einsum("mqaJ,mqiJkL->mqaikL", gw, A)
        out[s:s + _BLOCK] = np.einsum("mqaikL,mqbL->maibk", T, g)
    return out.reshape(m, 3 * nn, 3 * nn)
