"""Total-Lagrangian internal force and tangent stiffness of one body, for Newton's method.

Everything of the reference configuration X is computed once (shape-function gradients
and volume weights at the quadrature points of the element's stiffness rule, the CSR
pattern and its slot map); each Newton iterate evaluates, for displacements u [m]
``(3n,)`` with F = I + grad_X u:

    f_int[a i]   = sum_q w_q det J_q P_iJ(F_q) dN_a/dX_J                       [N]
    K_T[a i, b k] = sum_q w_q det J_q dN_a/dX_J A_iJkL(F_q) dN_b/dX_L          [N/m]

(``fem/internal.py`` states the same weak form; this class is its fast path).

A thermal expansion (``thermal_stretch``: theta = 1 + alpha (T - T0) at each quadrature
point, the nodal temperature interpolated by the element's shapes) splits F = F_e F_th
with F_th = theta I (isotropic); the stored energy is W(F_e) per unit intermediate
volume, i.e. J_th W(F_e) = theta^3 W(F / theta) per reference volume, so

    P = J_th P_e(F_e) F_th^-T = theta^2 P_e(F / theta),
    A = dP/dF = theta A_e(F / theta)                                    (chain rule),

with P_e, A_e the material's stress and tangent; the same sums then give f_int and K_T.
theta = None (no expansion) is the isothermal arithmetic, untouched. The tangent
is summed by the compiled kernel of ``fem/tl_kernels.py`` (Numba) into the pattern of
``StiffnessAssembler``; without Numba the NumPy element tangents of ``fem/internal.py``
are summed by ``StiffnessAssembler.assemble_elements`` (same matrix to round-off).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from tetcontact.elements import element_for_cells
from tetcontact.fem import tl_kernels
from tetcontact.fem.assembly import StiffnessAssembler
from tetcontact.fem.kinematics import element_dofs, quadrature_points
from tetcontact.materials.base import MaterialModel
from tetcontact.materials.neo_hookean import InvertedDeformation

__all__ = ["TotalLagrangian", "InvertedIterate", "CellMeasures"]


class InvertedIterate(ArithmeticError):
    """An iterate with det F <= 0 at some quadrature point (the iterate is rejected).

    Attributes:
        element: The first element concerned.
        count: How many quadrature points have det F <= 0.
        min_J: The smallest det F [-].
    """

    def __init__(self, element: int, count: int, min_J: float) -> None:
        super().__init__(f"det F <= 0 at {count} quadrature point(s), first in element "
                         f"{element} (min det F = {min_J:.3g})")
        self.element, self.count, self.min_J = element, count, min_J


class CellMeasures(NamedTuple):
    """Per-cell finite-strain output (quadrature-point values, worst point per cell).

    Attributes:
        von_mises: Cauchy von Mises stress [Pa] ``shape=(m,)`` (largest over the points).
        J: det F [-] ``shape=(m,)`` (volume-weighted mean over the points).
        log_strain: Largest |logarithmic principal strain| ln(lambda_i) [-] ``shape=(m,)``.
    """

    von_mises: np.ndarray
    J: np.ndarray
    log_strain: np.ndarray


class TotalLagrangian:
    """Internal force and tangent of a body of a given material on its reference mesh.

    Args:
        points_ref: Reference coordinates X [m] ``shape=(n, 3)``.
        cells: Tetrahedra ``(m, 4)`` or ``(m, 10)`` (Gmsh order).
        material: Any ``MaterialModel`` (major-symmetric tangent).
        assembler: A ``StiffnessAssembler`` of ``cells`` to reuse (its pattern), or None.

    Raises:
        RunFailure: an element of X with a non-positive Jacobian.
    """

    def __init__(self, points_ref: np.ndarray, cells: np.ndarray, material: MaterialModel,
                 assembler: StiffnessAssembler | None = None) -> None:
        self.X = np.asarray(points_ref, dtype=np.float64)
        self.cells = np.asarray(cells, dtype=np.int64)
        self.material = material
        self.assembler = assembler or StiffnessAssembler(self.cells, len(self.X))
        qp = quadrature_points(self.X, self.cells)
        self.grads = np.ascontiguousarray(qp.grads)  # (m, q, nn, 3)
        self.weights = np.ascontiguousarray(qp.weights)  # (m, q)
        self.dofs = element_dofs(self.cells)
        self.n_dofs = 3 * len(self.X)
        nn = self.cells.shape[1]
        self._rows, self._cols = np.triu_indices(3 * nn)
        element = element_for_cells(self.cells)
        #: shape values at the quadrature points ``(q, nn)`` (nodal fields to the points)
        self.shape_values = element.shape(element.stiffness_rule.points)
        #: theta = 1 + alpha (T - T0) [-] ``(m, q)`` of a thermal expansion, or None
        self.thermal_stretch: np.ndarray | None = None

    def set_thermal_stretch(self, nodal: np.ndarray | None) -> None:
        """The thermal stretch theta [-] from nodal values ``(n,)`` (``1 + alpha (T -
        T0)`` at the nodes; interpolated to the quadrature points, where F_th = theta I),
        or None: no thermal expansion (the isothermal arithmetic)."""
        if nodal is None:
            self.thermal_stretch = None
            return
        # theta - 1 interpolated (= alpha (T - T0)): theta = 1 exactly where T = T0, so
        # that a body at its reference temperature has the isothermal bits
        growth = np.asarray(nodal, dtype=np.float64) - 1.0
        theta = 1.0 + growth[self.cells] @ self.shape_values.T
        if not (theta > 0.0).all():
            raise ValueError("the thermal stretch 1 + alpha (T - T0) must be > 0")
        self.thermal_stretch = theta

    def _stress(self, F: np.ndarray) -> np.ndarray:
        """P(F) [Pa] ``(m, q, 3, 3)`` with the thermal stretch (module text)."""
        th = self.thermal_stretch
        if th is None:
            return self._checked(self.material.stress, F)
        t = th[..., None, None]
        return (t * t) * self._checked(self.material.stress, F / t)

    def _tangent(self, F: np.ndarray, isothermal: bool = False) -> np.ndarray:
        """A(F) = dP/dF [Pa] ``(m, q, 3, 3, 3, 3)`` with the thermal stretch."""
        th = None if isothermal else self.thermal_stretch
        if th is None:
            return self._checked(self.material.tangent, F)
        return th[..., None, None, None, None] * self._checked(
            self.material.tangent, F / th[..., None, None])

    def elastic_part(self, F: np.ndarray) -> np.ndarray:
        """F_e = F / theta [-] of deformation gradients ``(m, q, 3, 3)`` (F itself
        without a thermal stretch)."""
        if self.thermal_stretch is None:
            return F
        return F / self.thermal_stretch[..., None, None]

    def deformation_gradients(self, u: np.ndarray) -> np.ndarray:
        """F = I + grad_X u [-] ``shape=(m, q, 3, 3)``."""
        if tl_kernels.HAVE_NUMBA:
            return tl_kernels.deformation_gradients(u, self.cells, self.grads)
        U = np.asarray(u, dtype=np.float64).reshape(-1, 3)[self.cells]  # (m, nn, 3)
        return np.einsum("mai,mqaj->mqij", U, self.grads) + np.eye(3)

    def _checked(self, call, F):
        try:
            return call(F)
        except InvertedDeformation as exc:
            q = F.shape[1]
            raise InvertedIterate(exc.index // q, exc.count, exc.min_J) from None

    def internal_force(self, u: np.ndarray) -> np.ndarray:
        """f_int(u) [N] ``shape=(3n,)`` (with the thermal stretch, if set).

        Raises:
            InvertedIterate: det F <= 0 at some quadrature point.
        """
        F = self.deformation_gradients(u)
        P = self._stress(F)
        if tl_kernels.HAVE_NUMBA:
            fe = tl_kernels.element_forces(P, self.weights, self.grads)
        else:  # pragma: no cover - Numba is a dependency
            fe = np.einsum("mqij,mqaj->mai", P * self.weights[:, :, None, None], self.grads)
        return np.bincount(self.dofs.ravel(), weights=fe.reshape(-1), minlength=self.n_dofs)

    def tangent(self, u: np.ndarray, isothermal: bool = False) -> sp.csr_matrix:
        """K_T(u) = d f_int / du [N/m], canonical symmetric ``csr_matrix (3n, 3n)`` in the
        pattern of the assembler (``isothermal``: without the thermal stretch).

        Raises:
            InvertedIterate: det F <= 0 at some quadrature point.
        """
        F = self.deformation_gradients(u)
        A = self._tangent(F, isothermal)
        a = self.assembler
        if not tl_kernels.HAVE_NUMBA:  # pragma: no cover - Numba is a dependency
            T = np.einsum("mqaJ,mqiJkL->mqaikL", self.grads * self.weights[..., None, None], A)
            Ke = np.einsum("mqaikL,mqbL->maibk", T, self.grads)
            m, nn = self.cells.shape
            return a.assemble_elements(Ke.reshape(m, 3 * nn, 3 * nn))
        half = tl_kernels.tangent_upper_sum(self.grads, self.weights, A, self._rows,
                                            self._cols, a.slots)
        return a.symmetric_csr(half)

    def measures(self, u: np.ndarray, cauchy) -> CellMeasures:
        """Cauchy von Mises, J and the largest logarithmic principal strain per cell (the
        stress of F_e, sigma = P F^T / J = sigma_e(F_e); J and the strain of the whole F).

        Args:
            u: Displacements [m] ``(3n,)``.
            cauchy: ``F (..., 3, 3) -> sigma (..., 3, 3)`` [Pa], the material's Cauchy
                stress.

        Raises:
            InvertedIterate: det F <= 0 at some quadrature point.
        """
        F = self.deformation_gradients(u)
        sig = self._checked(cauchy, self.elastic_part(F))
        J = np.linalg.det(F)
        s = sig - np.trace(sig, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) / 3.0
        vm = np.sqrt(1.5 * np.einsum("...ij,...ij->...", s, s)).max(axis=1)
        ev = np.linalg.eigvalsh(np.swapaxes(F, -1, -2) @ F)  # squared principal stretches
        log_strain = (0.5 * np.abs(np.log(ev))).max(axis=(1, 2))
        Jm = (J * self.weights).sum(axis=1) / self.weights.sum(axis=1)
        return CellMeasures(vm, Jm, log_strain)
