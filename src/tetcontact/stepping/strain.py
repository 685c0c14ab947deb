"""The largest strain of a step, and the one warning of a small-strain run beyond its range.

A linear-elastic run is small-strain theory: eps = sym(grad u). Beyond a few percent of
strain its stresses and forces drift from those of a hyperelastic law of the same moduli
(and a rotated part gets spurious stresses). The run measures the largest principal
strain |eps_i| per step (element centroids, ``fem.stress.element_strains``) and warns once
when it passes :data:`SMALL_STRAIN_LIMIT`.
"""

from __future__ import annotations

import numpy as np

from tetcontact.fem.stress import element_strains

__all__ = ["SMALL_STRAIN_LIMIT", "max_principal_strain", "small_strain_warning"]

#: Largest principal strain [-] a small-strain run may reach before the run warns.
SMALL_STRAIN_LIMIT = 0.05


def max_principal_strain(points_ref: np.ndarray, cells: np.ndarray,
                         displacement: np.ndarray) -> float:
    """Largest |principal strain| of eps = sym(grad u) over the cells [-].

    Args:
        points_ref: Reference coordinates [m] ``(n, 3)``.
        cells: ``(m, 4|10)``.
        displacement: Total displacement [m] ``(n, 3)`` or ``(3n,)``.
    """
    e = element_strains(points_ref, cells, np.asarray(displacement).ravel())  # Voigt
    T = np.empty((len(e), 3, 3))
    T[:, 0, 0], T[:, 1, 1], T[:, 2, 2] = e[:, 0], e[:, 1], e[:, 2]
    T[:, 1, 2] = T[:, 2, 1] = 0.5 * e[:, 3]
    T[:, 0, 2] = T[:, 2, 0] = 0.5 * e[:, 4]
    T[:, 0, 1] = T[:, 1, 0] = 0.5 * e[:, 5]
    return float(np.abs(np.linalg.eigvalsh(T)).max()) if len(T) else 0.0


def small_strain_warning(step: int, strain: float) -> str:
    """The warning line of a linear-elastic run whose strain passed the limit."""
    return (f"warning: step {step}: the strain reaches {100 * strain:.3g} % (largest "
            f"principal strain), beyond the {100 * SMALL_STRAIN_LIMIT:g} % where "
            "small-strain linear elasticity holds; for large strains set "
            'material.model = "neo-hookean" (source.material)')
