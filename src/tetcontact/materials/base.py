"""The material interface: stress and consistent tangent from the deformation gradient.

Every material is written in the deformation gradient F = I + grad_X u ``(..., 3, 3)``
[-] at quadrature points of the reference configuration, so that the small-strain and
the finite-strain (total Lagrangian) laws share one interface and one assembly
(``fem/internal.py``):

    f_int[a, i] = sum_q w_q det J_q  P_iJ(F_q) dN_a/dX_J
    K_T[a i, b k] = sum_q w_q det J_q  dN_a/dX_J  A_iJkL(F_q)  dN_b/dX_L

with P the first Piola-Kirchhoff stress and A = dP/dF the consistent tangent. A
small-strain law reads F only through eps = sym(F) - I, for which P = sigma.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

__all__ = ["MaterialModel", "check_deformation_gradient", "elastic_constants"]


def check_deformation_gradient(F: np.ndarray) -> np.ndarray:
    """``F`` as a float64 array of shape ``(..., 3, 3)`` (a ``ValueError`` otherwise)."""
    F = np.asarray(F, dtype=np.float64)
    if F.ndim < 2 or F.shape[-2:] != (3, 3):
        raise ValueError(f"deformation gradients must have shape (..., 3, 3), got {F.shape}")
    return F


class MaterialModel(ABC):
    """A constitutive law evaluated at quadrature points, vectorized over any leading
    axes (typically ``(m, q)``: elements, quadrature points).

    Class attributes:
        name: The registry key and the scenario's ``material.model`` value.
        parameter_names: The scenario keys of the parameters, in order (e.g. ``E``, ``nu``).
        alternative_parameters: Other parameter sets (names -> builder classmethod).
        is_linear: True when P is linear in F, so that the tangent is constant and the
            stiffness K assembled once on a configuration gives f_int = K u there
            (the steppers' "assemble K once" path).
    """

    name: ClassVar[str]
    parameter_names: ClassVar[tuple[str, ...]]
    is_linear: ClassVar[bool]
    #: Other parameter sets the model accepts, each mapped to the name of the classmethod
    #: that builds the model from them (e.g. ``{("mu", "kappa"): "from_mu_kappa"}``).
    alternative_parameters: ClassVar[dict[tuple[str, ...], str]] = {}

    @classmethod
    def check_constants(cls, E: object, nu: object) -> tuple[float, float]:
        """The small-strain constants ``(E [Pa], nu [-])`` of this law, checked: those of
        :func:`elastic_constants`, and whatever narrower range the law admits (a law
        whose energy is unbounded below for some (E, nu) overrides this).

        Raises:
            InputError: one line naming the bad value.
        """
        return elastic_constants(E, nu)

    @property
    def parameters(self) -> dict[str, float]:
        """The parameters by their scenario key, in SI units (e.g. ``{"E": Pa, "nu": -}``)."""
        return {k: float(getattr(self, k)) for k in self.parameter_names}

    @abstractmethod
    def stress(self, F: np.ndarray) -> np.ndarray:
        """First Piola-Kirchhoff stress P [Pa] ``shape=F.shape`` ``(..., 3, 3)``.

        Args:
            F: Deformation gradients dx/dX [-] ``shape=(..., 3, 3)``.
        """

    @abstractmethod
    def tangent(self, F: np.ndarray) -> np.ndarray:
        """Consistent tangent ``A[..., i, J, k, L] = dP_iJ / dF_kL`` [Pa]
        ``shape=(..., 3, 3, 3, 3)`` at the deformation gradients ``F (..., 3, 3)``.

        A hyperelastic law has the major symmetry A_iJkL = A_kLiJ, so its element
        tangents are symmetric (what ``StiffnessAssembler.assemble_elements`` assumes).
        The result may be a read-only broadcast view (a constant tangent).
        """

    def cauchy_stress(self, F: np.ndarray) -> np.ndarray:
        """Cauchy stress sigma = P F^T / det F [Pa] ``shape=F.shape`` (a small-strain law
        returns its sigma, which is P)."""
        F = check_deformation_gradient(F)
        P = self.stress(F)
        return P @ np.swapaxes(F, -1, -2) / np.linalg.det(F)[..., None, None]

    def isotropic_lame(self) -> tuple[float, float] | None:
        """Lamé parameters ``(lambda, mu)`` [Pa] when the tangent is the constant isotropic
        small-strain C (the compiled stiffness kernels' path), else ``None``."""
        return None


def elastic_constants(E: object, nu: object) -> tuple[float, float]:
    """Young's modulus E [Pa] and Poisson's ratio nu as floats, checked: E finite and
    > 0, -1 < nu < 0.5 (the bounds of a positive definite isotropic elasticity).

    Raises:
        InputError: one line naming the bad value.
    """
    import math

    from tetcontact.errors import InputError

    e, n = float(E), float(nu)
    if not math.isfinite(e) or e <= 0.0:
        raise InputError(f"material E must be a finite number > 0 [Pa], got {E!r}")
    if not math.isfinite(n) or not -1.0 < n < 0.5:
        raise InputError(f"material nu must satisfy -1 < nu < 0.5, got {nu!r}")
    return e, n
