"""The largest strain of a step, and the one warning of a small-strain run beyond its range.

A linear-elastic run is small-strain theory: eps = sym(grad u). Beyond a few percent of
strain its stresses and forces drift from those of a hyperelastic law of the same moduli
(and a rotated part gets spurious stresses). The run measures the largest principal
strain |eps_i| per step (element centroids, ``fem.stress.element_strains``) and warns once
when it passes :data:`SMALL_STRAIN_LIMIT`.

The measurement runs at every step on the output path, so it is kept cheap without
changing its value by one bit (docs/performance.md, "Issue 17, second round"): the
gradients of the reference configuration are computed once per mesh, and the 3x3
eigenvalue problems are solved only for the cells whose Gershgorin bound can reach the
largest diagonal entry of all cells (a lower bound of the answer); the others cannot hold
the maximum. The result is the maximum over the same LAPACK eigenvalues as before.
"""

from __future__ import annotations

import numpy as np

from tetcontact.fem.stress import strain_gradients, strains_from_gradients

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
    e = strains_from_gradients(_reference_gradients(points_ref, cells), cells,
                               np.asarray(displacement).ravel())  # Voigt, engineering shear
    if not len(e):
        return 0.0
    a = np.abs(e)
    # |lambda|max >= |eps_ii| of every cell; Gershgorin: |lambda| <= the largest
    # |eps_ii| + sum_j |eps_ij| of its rows. Cells whose bound stays below the largest
    # diagonal entry cannot hold the maximum (margin: round-off of both sides).
    low = a[:, :3].max()
    bound = np.maximum(np.maximum(a[:, 0] + 0.5 * (a[:, 5] + a[:, 4]),
                                  a[:, 1] + 0.5 * (a[:, 5] + a[:, 3])),
                       a[:, 2] + 0.5 * (a[:, 4] + a[:, 3]))
    keep = (bound >= low * (1.0 - 1e-9)) | ~np.isfinite(bound)
    if np.isfinite(low):
        e = e[keep]
    T = np.empty((len(e), 3, 3))
    T[:, 0, 0], T[:, 1, 1], T[:, 2, 2] = e[:, 0], e[:, 1], e[:, 2]
    T[:, 1, 2] = T[:, 2, 1] = 0.5 * e[:, 3]
    T[:, 0, 2] = T[:, 2, 0] = 0.5 * e[:, 4]
    T[:, 0, 1] = T[:, 1, 0] = 0.5 * e[:, 5]
    return float(np.abs(np.linalg.eigvalsh(T)).max())


# the gradients of the last reference configuration (copies of the arrays they were
# computed from, compared at each call: a mesh changed in place is not served stale)
_GRADIENTS: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []


def _reference_gradients(points_ref: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """``fem.stress.strain_gradients(points_ref, cells)``, kept for the last mesh."""
    points_ref, cells = np.asarray(points_ref), np.asarray(cells)
    for p, c, g in _GRADIENTS:
        if p.shape == points_ref.shape and c.shape == cells.shape \
                and np.array_equal(p, points_ref) and np.array_equal(c, cells):
            return g
    g = strain_gradients(points_ref, cells)
    _GRADIENTS[:] = [(points_ref.copy(), cells.copy(), g)]
    return g


def small_strain_warning(step: int, strain: float, key: str = "source") -> str:
    """The warning line of a linear-elastic run whose strain passed the limit; ``key`` is
    the body's place in the scenario (``"source"``, ``"bodies[1]"``)."""
    return (f"warning: step {step}: the strain reaches {100 * strain:.3g} % (largest "
            f"principal strain), beyond the {100 * SMALL_STRAIN_LIMIT:g} % where "
            "small-strain linear elasticity holds; for large strains set "
            f'material.model = "neo-hookean" ({key}.material)')
