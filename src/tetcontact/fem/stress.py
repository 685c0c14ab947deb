"""Strains, stresses and von Mises stress per element (paper eqs. 2-3)."""

from __future__ import annotations

import numpy as np

from tetcontact.elements import element_for_cells
from tetcontact.fem.kinematics import shape_gradients_at
from tetcontact.fem.material import Material
from tetcontact.fem.tet4 import tet4_volumes

__all__ = ["element_strains", "strain_gradients", "strains_from_gradients", "element_stresses",
           "von_mises", "nodal_average"]


def element_strains(points: np.ndarray, cells: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Small strains per element, Voigt (xx, yy, zz, yz, xz, xy), engineering shear.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)`` (the configuration K was built on).
        cells: ``shape=(m, 4)`` (constant strain) or ``(m, 10)`` (evaluated at the
            element's ``strain_point``, the reference centroid).
        u: Displacements [m] ``shape=(3n,)`` or ``(n, 3)``.

    Returns:
        Strains [-] ``shape=(m, 6)``.
    """
    return strains_from_gradients(strain_gradients(points, cells), cells, u)


def strain_gradients(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The shape-function gradients ``element_strains`` evaluates the strains with
    [1/m] ``shape=(m, nn, 3)``: at the element's ``strain_point`` (the reference centroid;
    constant per tet4). A function of ``points`` and ``cells`` only (callers on a fixed
    configuration keep it: ``strains_from_gradients``)."""
    element = element_for_cells(cells)
    points = np.asarray(points, dtype=np.float64)
    return shape_gradients_at(points, cells, element, element.strain_point)[0][:, 0]


def strains_from_gradients(grads: np.ndarray, cells: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``element_strains`` from ``strain_gradients(points, cells)`` [-] ``shape=(m, 6)``:
    the same arithmetic, so the same bits."""
    U = np.asarray(u, dtype=np.float64).reshape(-1, 3)[cells]  # (m, nn, 3)
    H = np.einsum("mai,maj->mij", U, grads)  # displacement gradient du_i/dx_j
    return np.column_stack(
        [
            H[:, 0, 0],
            H[:, 1, 1],
            H[:, 2, 2],
            H[:, 1, 2] + H[:, 2, 1],
            H[:, 0, 2] + H[:, 2, 0],
            H[:, 0, 1] + H[:, 1, 0],
        ]
    )


def element_stresses(strain: np.ndarray, material: Material) -> np.ndarray:
    """Cauchy stresses [Pa] ``shape=(m, 6)`` (Voigt order as the strains) = D eps."""
    return np.asarray(strain) @ material.elasticity_matrix().T


def von_mises(stress: np.ndarray) -> np.ndarray:
    """Von Mises equivalent stress [Pa] ``shape=(m,)`` from Voigt stresses ``(m, 6)``."""
    s = np.asarray(stress)
    sx, sy, sz, tyz, txz, txy = s.T
    return np.sqrt(
        0.5 * ((sx - sy) ** 2 + (sy - sz) ** 2 + (sz - sx) ** 2) + 3.0 * (tyz**2 + txz**2 + txy**2)
    )


def nodal_average(points: np.ndarray, cells: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Volume-weighted average of per-element values at the nodes.

    Args:
        points: ``shape=(n, 3)`` [m]. cells: ``shape=(m, 4|10)``.
        values: Per-element values ``shape=(m,)`` or ``(m, k)``.

    Returns:
        ``shape=(n,)`` or ``(n, k)``; nodes without elements get 0.
    """
    vals = np.asarray(values, dtype=np.float64)
    w = np.abs(tet4_volumes(points, cells))  # corner volumes
    flat = vals.reshape(len(cells), -1)
    nn = element_for_cells(cells).n_nodes
    idx = cells.ravel()
    wsum = np.bincount(idx, weights=np.repeat(w, nn), minlength=len(points))
    out = np.empty((len(points), flat.shape[1]))
    for k in range(flat.shape[1]):
        out[:, k] = np.bincount(idx, weights=np.repeat(w * flat[:, k], nn), minlength=len(points))
    out /= np.where(wsum > 0, wsum, 1.0)[:, None]
    return out.reshape((len(points),) + vals.shape[1:])
