"""Element stiffness entries of any element, by the kernel the element declares.

The weak form is that of ``fem/tet4.py`` (paper eqs. 7-9): for every element and every
point q of the element's stiffness rule (``Element.stiffness_rule``),

    K_e[a i, b j] = sum_q w_q det J_q (lam g_ai g_bj + mu g_aj g_bi + mu d_ij g_a . g_b),

g_a = dN_a/dx at q, lam and mu the Lame parameters [Pa]. The element names its kernel
(``Element.stiffness_kernel``) and the layout the assembly sums (``Element.scatter_layout``);
``STIFFNESS_KERNELS`` is the table. ``"quadrature"`` is the generic kernel (compiled with
Numba: ``fem/kernels.py``; batched NumPy without it) and the reference for any element;
``"linear_tet"`` is tet4's fast path (constant gradients from edge cross products): one
compiled element-parallel pass with Numba, else NumPy on contiguous length-m rows (the
same bits).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from tetcontact.elements import Element
from tetcontact.errors import RunFailure
from tetcontact.fem import kernels
from tetcontact.fem.kinematics import check_jacobians, shape_gradients_at
from tetcontact.fem.material import Material
from tetcontact.fem.tet4 import (
    stiffness_from_gradients,
    tet4_stiffness_upper,
    tet4_stiffness_upper_compiled,
)

__all__ = ["StiffnessKernel", "STIFFNESS_KERNELS", "element_stiffness", "stiffness_upper",
           "upper_entries"]


def upper_entries(element: Element) -> tuple[np.ndarray, np.ndarray]:
    """Local (row, col) of the upper-triangle entries of an element matrix, DOF
    ``3 a + i``: ``np.triu_indices(3 n_nodes)``, each ``shape=(ne,)``."""
    return np.triu_indices(3 * element.n_nodes)


def element_stiffness(points: np.ndarray, cells: np.ndarray, element: Element,
                      material: Material, check: bool = True) -> np.ndarray:
    """Element stiffness matrices [N/m] ``shape=(m, 3 nn, 3 nn)`` (DOF ``3 a + i``) by
    ``element``'s stiffness rule, batched NumPy.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        cells: Cells of ``element`` ``shape=(m, nn)``.
        element: The element type.
        material: Isotropic linear-elastic material (``lame()``).
        check: Raise ``RunFailure`` naming the first element with a non-positive Jacobian.
    """
    rule = element.stiffness_rule
    grads, det = shape_gradients_at(np.asarray(points, dtype=np.float64), cells, element,
                                    rule.points)
    if check:
        check_jacobians(det)
    lam, mu = material.lame()
    sg = grads * np.sqrt(np.abs(det) * rule.weights)[:, :, None, None]
    return stiffness_from_gradients(sg, lam, mu)


def _quadrature_upper(points: np.ndarray, cells: np.ndarray, element: Element,
                      material: Material) -> np.ndarray:
    """``(m, ne)`` upper entries by the element's stiffness rule (compiled if Numba)."""
    rows, cols = upper_entries(element)
    if not kernels.HAVE_NUMBA:
        Ke = element_stiffness(points, cells, element, material)
        return Ke.reshape(len(Ke), -1)[:, rows * 3 * element.n_nodes + cols]
    rule = element.stiffness_rule
    lam, mu = material.lame()
    loc, bad, n_bad, worst = kernels.element_upper(
        points, cells, element.shape_gradients(rule.points), rule.weights, lam, mu, rows,
        cols)
    if bad >= 0:
        raise RunFailure(f"element {bad} has a non-positive Jacobian {worst:.3e} "
                         f"({n_bad} inverted or degenerate elements)")
    return loc


def _linear_tet_upper(points: np.ndarray, cells: np.ndarray, element: Element,
                      material: Material) -> np.ndarray:
    """``(78, m)`` upper entries of linear tets: the compiled kernel with Numba
    (``tet4_stiffness_upper_compiled``, the NumPy path's bits in ~60 % of its CPU time),
    else ``tet4_stiffness_upper``."""
    if kernels.HAVE_NUMBA:
        return tet4_stiffness_upper_compiled(points, cells, material)
    return tet4_stiffness_upper(points, cells, material)  # pragma: no cover


class StiffnessKernel(NamedTuple):
    """A stiffness kernel: ``function(points (n, 3), cells (m, nn), element, material)``
    -> the upper entries [N/m] in ``layout`` (``"entry_major"`` ``(ne, m)`` or
    ``"element_major"`` ``(m, ne)``), raising ``RunFailure`` for an inverted element."""

    function: Callable[[np.ndarray, np.ndarray, Element, Material], np.ndarray]
    layout: str


STIFFNESS_KERNELS: dict[str, StiffnessKernel] = {
    "quadrature": StiffnessKernel(_quadrature_upper, "element_major"),
    "linear_tet": StiffnessKernel(_linear_tet_upper, "entry_major"),
}
"""Stiffness kernels by the name an element declares (``Element.stiffness_kernel``)."""


def stiffness_upper(points: np.ndarray, cells: np.ndarray, element: Element,
                    material: Material) -> np.ndarray:
    """Upper-triangle entries of every element matrix [N/m] (``upper_entries``), in
    ``element.scatter_layout``: ``(ne, m)`` entry-major or ``(m, ne)`` element-major.

    Raises:
        RunFailure: an element with a non-positive Jacobian (volume).
    """
    kernel = STIFFNESS_KERNELS[element.stiffness_kernel]
    upper = kernel.function(np.asarray(points, dtype=np.float64), cells, element, material)
    if kernel.layout != element.scatter_layout:
        upper = np.ascontiguousarray(upper.T)
    return upper
