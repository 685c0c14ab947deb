"""Isotropic linear elasticity, small strain (paper eqs. 2 and 5)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tetcontact.materials.base import (
    MaterialModel,
    check_deformation_gradient,
    elastic_constants,
)

__all__ = ["LinearElastic"]

_I = np.eye(3)


@dataclass(frozen=True)
class LinearElastic(MaterialModel):
    """Isotropic linear-elastic material (``material.model = "linear-elastic"``).

    sigma = lambda tr(eps) I + 2 mu eps with eps = sym(F) - I = sym(grad u) (paper
    eq. 2); a small-strain law, so P = sigma and the tangent is the constant C.

    Attributes:
        E: Young's modulus [Pa], > 0.
        nu: Poisson's ratio [-], -1 < nu < 0.5.
    """

    name: ClassVar[str] = "linear-elastic"
    parameter_names: ClassVar[tuple[str, ...]] = ("E", "nu")
    is_linear: ClassVar[bool] = True

    E: float
    nu: float

    def __post_init__(self) -> None:
        E, nu = elastic_constants(self.E, self.nu)
        object.__setattr__(self, "E", E)
        object.__setattr__(self, "nu", nu)

    @property
    def f1(self) -> float:
        """f1 = E (1 - nu) / ((1 + nu)(1 - 2 nu)) [Pa] (paper eq. 5) = lambda + 2 mu."""
        return self.E * (1.0 - self.nu) / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))

    @property
    def f2(self) -> float:
        """f2 = E nu / ((1 + nu)(1 - 2 nu)) [Pa] (paper eq. 5) = lambda."""
        return self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))

    @property
    def f3(self) -> float:
        """f3 = E / (2 (1 + nu)) [Pa] (paper eq. 5) = mu, the shear modulus."""
        return self.E / (2.0 * (1.0 + self.nu))

    def lame(self) -> tuple[float, float]:
        """Lamé parameters ``(lambda, mu)`` [Pa]."""
        return self.f2, self.f3

    def isotropic_lame(self) -> tuple[float, float]:
        """``lame()``: the stiffness kernels' isotropic path applies."""
        return self.lame()

    def elasticity_matrix(self) -> np.ndarray:
        """Voigt elasticity matrix D ``shape=(6, 6)`` [Pa], sigma = D eps.

        Order (xx, yy, zz, yz, xz, xy); strains use engineering shear
        (gamma_yz = du_y/dz + du_z/dy, paper eq. 3), so the shear diagonal is mu (eq. 2).
        """
        D = np.zeros((6, 6))
        D[:3, :3] = self.f2
        D[[0, 1, 2], [0, 1, 2]] = self.f1
        D[[3, 4, 5], [3, 4, 5]] = self.f3
        return D

    def elasticity_tensor(self) -> np.ndarray:
        """C_ijkl = lambda d_ij d_kl + mu (d_ik d_jl + d_il d_jk) [Pa] ``shape=(3, 3, 3, 3)``."""
        lam, mu = self.lame()
        return (lam * np.einsum("ij,kl->ijkl", _I, _I)
                + mu * (np.einsum("ik,jl->ijkl", _I, _I) + np.einsum("il,jk->ijkl", _I, _I)))

    def stress(self, F: np.ndarray) -> np.ndarray:
        """sigma(eps) [Pa] ``shape=F.shape`` with eps = (F + F^T) / 2 - I (= P, small strain).

        Args:
            F: Deformation gradients I + grad u [-] ``shape=(..., 3, 3)``.
        """
        F = check_deformation_gradient(F)
        lam, mu = self.lame()
        eps = 0.5 * (F + np.swapaxes(F, -1, -2)) - _I
        tr = np.trace(eps, axis1=-2, axis2=-1)
        return 2.0 * mu * eps + lam * tr[..., None, None] * _I

    def cauchy_stress(self, F: np.ndarray) -> np.ndarray:
        """sigma(eps) [Pa]: small strain makes no difference between the stress measures."""
        return self.stress(F)

    def tangent(self, F: np.ndarray) -> np.ndarray:
        """The constant C [Pa] as a read-only view ``shape=F.shape + (3, 3)``
        (dsigma_ij/dF_kl = C_ijkl by the minor symmetry of C)."""
        F = check_deformation_gradient(F)
        return np.broadcast_to(self.elasticity_tensor(), F.shape[:-2] + (3, 3, 3, 3))
