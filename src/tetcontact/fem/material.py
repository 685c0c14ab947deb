"""Isotropic linear-elastic material (paper eqs. 2 and 5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tetcontact.errors import InputError

__all__ = ["Material"]


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material.

    Attributes:
        E: Young's modulus [Pa], > 0.
        nu: Poisson's ratio [-], -1 < nu < 0.5.
    """

    E: float
    nu: float

    def __post_init__(self) -> None:
        E, nu = float(self.E), float(self.nu)
        if not math.isfinite(E) or E <= 0.0:
            raise InputError(f"material E must be a finite number > 0 [Pa], got {self.E!r}")
        if not math.isfinite(nu) or not -1.0 < nu < 0.5:
            raise InputError(f"material nu must satisfy -1 < nu < 0.5, got {self.nu!r}")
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
