"""Compressible Neo-Hookean hyperelasticity (finite strain, total Lagrangian).

Strain energy per reference volume [J/m^3] (Bonet and Wood, 2008, eq. 6.27):

    W(F) = mu/2 (I1 - 3) - mu ln J + lambda/2 (ln J)^2,   I1 = tr(F^T F),  J = det F,

first Piola-Kirchhoff stress and consistent tangent (``A[i, J, k, L] = dP_iJ/dF_kL``):

    P = mu (F - F^-T) + lambda ln J F^-T
    A = mu d_ik d_JL + (mu - lambda ln J) Fi_Li Fi_Jk + lambda Fi_Ji Fi_Lk,   Fi = F^-1

At F = I the tangent is the small-strain C = lambda I (x) I + 2 mu I_sym, so the law
reduces to linear elasticity with the same (E, nu) for small strains. W grows without
bound as J -> 0+ and is undefined for J <= 0 (an inverted material point):
:class:`InvertedDeformation` is raised there, never a NaN stress.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tetcontact.errors import InputError
from tetcontact.materials.base import (
    MaterialModel,
    check_deformation_gradient,
    elastic_constants,
)

__all__ = ["InvertedDeformation", "NeoHookean"]

try:  # pragma: no cover - the import itself is what is tested
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

if HAVE_NUMBA:

    @numba.njit(parallel=True, cache=True, nogil=True)
    def _tangent_points(Fi, c, lam, mu, A):  # pragma: no cover - compiled
        """A[q, i, J, k, L] = c_q Fi_Li Fi_Jk + lam Fi_Ji Fi_Lk + mu d_ik d_JL for the
        points q of ``Fi (p, 3, 3)``, ``c (p,)``, in place on ``A (p, 3, 3, 3, 3)``: the
        products and sums of the NumPy form in the same order (the same bits), one pass
        over the points (each independent: the same bits with any thread count)."""
        for q in numba.prange(Fi.shape[0]):
            cq = c[q]
            for i in range(3):
                for J in range(3):
                    for k in range(3):
                        for L in range(3):
                            v = cq * (Fi[q, L, i] * Fi[q, J, k])
                            v = v + lam * (Fi[q, J, i] * Fi[q, L, k])
                            A[q, i, J, k, L] = v + (mu if (i == k and J == L) else 0.0)


class InvertedDeformation(ArithmeticError):
    """A deformation gradient with det F <= 0 (or not finite) reached a finite-strain law.

    Attributes:
        count: How many of the given points have J <= 0.
        index: Flat index (over the leading axes) of the first of them.
        min_J: The smallest J [-] among the given points.
    """

    def __init__(self, count: int, index: int, min_J: float) -> None:
        super().__init__(f"{count} material point(s) with det F <= 0 (first at flat index "
                         f"{index}, min det F = {min_J:.3g})")
        self.count, self.index, self.min_J = count, index, min_J


def _inverse_and_det(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(F^-1, det F)`` of ``F (..., 3, 3)`` by cofactors (exact for 3 x 3, vectorized).

    Raises:
        InvertedDeformation: some det F <= 0 or not finite.
    """
    c00 = F[..., 1, 1] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 1]
    c01 = F[..., 1, 2] * F[..., 2, 0] - F[..., 1, 0] * F[..., 2, 2]
    c02 = F[..., 1, 0] * F[..., 2, 1] - F[..., 1, 1] * F[..., 2, 0]
    J = F[..., 0, 0] * c00 + F[..., 0, 1] * c01 + F[..., 0, 2] * c02
    bad = ~(J > 0.0)
    if bad.any():
        flat = bad.ravel()
        Jf = J.ravel()
        raise InvertedDeformation(int(flat.sum()), int(np.flatnonzero(flat)[0]),
                                  float(np.nanmin(np.where(np.isfinite(Jf), Jf, -np.inf))))
    inv = np.empty_like(F)
    inv[..., 0, 0] = c00
    inv[..., 1, 0] = c01
    inv[..., 2, 0] = c02
    inv[..., 0, 1] = F[..., 0, 2] * F[..., 2, 1] - F[..., 0, 1] * F[..., 2, 2]
    inv[..., 1, 1] = F[..., 0, 0] * F[..., 2, 2] - F[..., 0, 2] * F[..., 2, 0]
    inv[..., 2, 1] = F[..., 0, 1] * F[..., 2, 0] - F[..., 0, 0] * F[..., 2, 1]
    inv[..., 0, 2] = F[..., 0, 1] * F[..., 1, 2] - F[..., 0, 2] * F[..., 1, 1]
    inv[..., 1, 2] = F[..., 0, 2] * F[..., 1, 0] - F[..., 0, 0] * F[..., 1, 2]
    inv[..., 2, 2] = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    inv /= J[..., None, None]
    return inv, J


@dataclass(frozen=True)
class NeoHookean(MaterialModel):
    """Compressible Neo-Hookean material (``material.model = "neo-hookean"``).

    Parameters are Young's modulus and Poisson's ratio of the small-strain limit:
    mu = E / (2 (1 + nu)), lambda = E nu / ((1 + nu)(1 - 2 nu)). From the shear and bulk
    moduli use :meth:`from_mu_kappa` (lambda = kappa - 2 mu / 3).

    Attributes:
        E: Young's modulus [Pa], > 0.
        nu: Poisson's ratio [-], -1 < nu < 0.5.
    """

    name: ClassVar[str] = "neo-hookean"
    parameter_names: ClassVar[tuple[str, ...]] = ("E", "nu")
    is_linear: ClassVar[bool] = False
    alternative_parameters: ClassVar[dict[tuple[str, ...], str]] = {
        ("mu", "kappa"): "from_mu_kappa"}

    E: float
    nu: float

    def __post_init__(self) -> None:
        E, nu = self.check_constants(self.E, self.nu)
        object.__setattr__(self, "E", E)
        object.__setattr__(self, "nu", nu)

    @classmethod
    def check_constants(cls, E: object, nu: object) -> tuple[float, float]:
        """``(E, nu)`` checked as elasticity's, and nu >= 0 (lambda >= 0): along a
        uniform compression F = J^(1/3) I, W = 3 mu/2 (J^(2/3) - 1) - mu ln J + lambda/2
        (ln J)^2, which for lambda < 0 falls without bound as J -> 0+ (and is not convex
        in ln J below J = (-3 lambda / (2 mu))^(3/2)): such a material has no stable
        compressed state, and the run would end in a singular or indefinite tangent.

        Raises:
            InputError: one line naming the bad value.
        """
        e, n = elastic_constants(E, nu)
        if n < 0.0:
            lam, mu = e * n / ((1.0 + n) * (1.0 - 2.0 * n)), e / (2.0 * (1.0 + n))
            raise InputError(
                f"the Neo-Hookean law needs lambda >= 0, i.e. nu >= 0 or kappa >= 2 mu / 3 "
                f"(with lambda < 0 its energy falls without bound under compression: no "
                f"stable state); got nu = {n:.6g} (mu = {mu:.6g} Pa, kappa = "
                f"{lam + 2.0 * mu / 3.0:.6g} Pa)")
        return e, n

    @classmethod
    def from_mu_kappa(cls, mu: float, kappa: float) -> NeoHookean:
        """The material of shear modulus ``mu`` [Pa] > 0 and bulk modulus ``kappa`` [Pa]
        > 0: E = 9 kappa mu / (3 kappa + mu), nu = (3 kappa - 2 mu) / (2 (3 kappa + mu))."""
        mu, kappa = float(mu), float(kappa)
        if not (math.isfinite(mu) and mu > 0.0 and math.isfinite(kappa) and kappa > 0.0):
            raise InputError(f"material mu and kappa must be finite numbers > 0 [Pa], got "
                             f"{mu!r}, {kappa!r}")
        return cls(9.0 * kappa * mu / (3.0 * kappa + mu),
                   (3.0 * kappa - 2.0 * mu) / (2.0 * (3.0 * kappa + mu)))

    def lame(self) -> tuple[float, float]:
        """Lamé parameters ``(lambda, mu)`` [Pa] of the law (and of its small-strain limit)."""
        E, nu = self.E, self.nu
        return E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), E / (2.0 * (1.0 + nu))

    @property
    def kappa(self) -> float:
        """Bulk modulus lambda + 2 mu / 3 [Pa]."""
        lam, mu = self.lame()
        return lam + 2.0 * mu / 3.0

    def energy(self, F: np.ndarray) -> np.ndarray:
        """W(F) [J/m^3] ``shape=F.shape[:-2]``.

        Raises:
            InvertedDeformation: some det F <= 0.
        """
        F = check_deformation_gradient(F)
        lam, mu = self.lame()
        _, J = _inverse_and_det(F)
        lnJ = np.log(J)
        I1 = np.einsum("...ij,...ij->...", F, F)
        return 0.5 * mu * (I1 - 3.0) - mu * lnJ + 0.5 * lam * lnJ ** 2

    def stress(self, F: np.ndarray) -> np.ndarray:
        """P = mu (F - F^-T) + lambda ln J F^-T [Pa] ``shape=F.shape``.

        Raises:
            InvertedDeformation: some det F <= 0.
        """
        F = check_deformation_gradient(F)
        lam, mu = self.lame()
        Fi, J = _inverse_and_det(F)
        FiT = np.swapaxes(Fi, -1, -2)
        return mu * (F - FiT) + (lam * np.log(J))[..., None, None] * FiT

    def tangent(self, F: np.ndarray) -> np.ndarray:
        """A = dP/dF [Pa] ``shape=F.shape + (3, 3)`` (module docstring), major-symmetric.

        Raises:
            InvertedDeformation: some det F <= 0.
        """
        F = check_deformation_gradient(F)
        lam, mu = self.lame()
        Fi, J = _inverse_and_det(F)
        c = mu - lam * np.log(J)
        if HAVE_NUMBA:
            lead = Fi.shape[:-2]
            A = np.empty(lead + (3, 3, 3, 3))
            _tangent_points(np.ascontiguousarray(Fi.reshape(-1, 3, 3)),
                            np.ascontiguousarray(np.reshape(c, -1)), float(lam), float(mu),
                            A.reshape(-1, 3, 3, 3, 3))
            return A
        A = c[..., None, None, None, None] * np.einsum("...Li,...Jk->...iJkL", Fi, Fi)
        A += lam * np.einsum("...Ji,...Lk->...iJkL", Fi, Fi)
        A += mu * np.einsum("ik,JL->iJkL", np.eye(3), np.eye(3))
        return A

    def cauchy_stress(self, F: np.ndarray) -> np.ndarray:
        """sigma = (mu (b - I) + lambda ln J I) / J [Pa] ``shape=F.shape``, b = F F^T.

        Raises:
            InvertedDeformation: some det F <= 0.
        """
        F = check_deformation_gradient(F)
        lam, mu = self.lame()
        _, J = _inverse_and_det(F)
        b = F @ np.swapaxes(F, -1, -2)
        sig = mu * (b - np.eye(3)) + (lam * np.log(J))[..., None, None] * np.eye(3)
        return sig / J[..., None, None]
