"""Consistent load vectors: body forces (by quadrature over the tets) and surface loads
(a uniform pressure or traction on boundary facets, with a follower pressure's load
stiffness), element-generic through the facet element."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from tetcontact.elements import TET_DEGREE5, element_for_cells, element_for_faces
from tetcontact.fem.kinematics import shape_gradients_at
from tetcontact.fem.surface import tributary_areas

__all__ = ["assemble_body_force", "quadrature_points", "QUAD_POINTS", "QUAD_WEIGHTS",
           "surface_pressure_forces", "surface_traction_forces", "pressure_load_stiffness"]

QUAD_POINTS, QUAD_WEIGHTS = TET_DEGREE5.points, TET_DEGREE5.weights
"""64-point collapsed Gauss rule on the reference tet (exact to degree 5, weights sum 1/6);
also used by the tests to measure L2 errors."""


def quadrature_points(points: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Physical quadrature points ``(m, q, 3)`` [m] and weights ``(m, q)`` [m^3]."""
    element = element_for_cells(cells)
    N = element.shape(QUAD_POINTS)  # (q, nn)
    x = np.einsum("qa,mai->mqi", N, points[cells])
    det = shape_gradients_at(points, cells, element, QUAD_POINTS)[1]
    return x, np.abs(det) * QUAD_WEIGHTS


def assemble_body_force(
    points: np.ndarray,
    cells: np.ndarray,
    f: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """Consistent nodal load F_ai = int N_a f_i dOmega [N] ``shape=(3n,)``.

    Args:
        points: ``shape=(n, 3)`` [m]. cells: ``shape=(m, 4|10)``.
        f: Body force density [N/m^3], maps points ``(k, 3)`` to ``(k, 3)``.
    """
    N = element_for_cells(cells).shape(QUAD_POINTS)
    x, w = quadrature_points(points, cells)
    fx = np.asarray(f(x.reshape(-1, 3)), dtype=np.float64).reshape(x.shape)
    Fe = np.einsum("qa,mq,mqi->mai", N, w, fx)
    F = np.zeros((len(points), 3))
    for i in range(3):
        F[:, i] = np.bincount(cells.ravel(), weights=Fe[..., i].ravel(), minlength=len(points))
    return F.ravel()


def _facet_frames(points: np.ndarray, faces: np.ndarray):
    """The facets' shape values ``N (q, a)``, gradients ``dN (q, a, 2)``, the rule's weights
    ``(q,)`` and the tangents ``x_xi, x_eta (k, q, 3)`` [m] at the degree-4 rule's points
    (exact for a uniform load on tri6 facets, curved or flat)."""
    facet = element_for_faces(faces)
    rule = facet.rule(4)
    N, dN = facet.shape(rule.points), facet.shape_gradients(rule.points)
    J = np.einsum("kai,qad->kqid", points[faces], dN)  # (k, q, 3, 2)
    return N, dN, rule.weights, J[..., 0], J[..., 1]


def _scatter(faces: np.ndarray, fe: np.ndarray, n: int) -> np.ndarray:
    """Sum facet nodal forces ``fe (k, a, 3)`` [N] into ``(3n,)``."""
    F = np.zeros((n, 3))
    for i in range(3):  # three components, not a loop over facets or nodes
        F[:, i] = np.bincount(faces.ravel(), weights=fe[..., i].ravel(), minlength=n)
    return F.ravel()


def surface_pressure_forces(points: np.ndarray, faces: np.ndarray, pressure: float
                            ) -> np.ndarray:
    """Consistent nodal forces of a uniform pressure on boundary facets [N] ``(3n,)``.

    f_a = -p integral N_a n da = -p sum_q w_q N_a(xi_q) (x_xi x x_eta)(xi_q): the pressure
    acts along the facet's inward normal (the facets are oriented outward, as
    ``mesh.boundary.extract_boundary`` gives them), on the isoparametric facet through
    ``points``: the reference coordinates for a dead load at small strain, the current
    ones for a follower load (``pressure_load_stiffness`` is its derivative).

    Args:
        points: Node coordinates [m] ``(n, 3)``.
        faces: Loaded facets ``(k, 3)`` (tri3) or ``(k, 6)`` (tri6), outward.
        pressure: p [Pa] (positive presses on the face).
    """
    N, _, w, xa, xb = _facet_frames(points, faces)
    c = np.cross(xa, xb)  # (k, q, 3): the normal times the area's Jacobian
    fe = -pressure * np.einsum("q,qa,kqi->kai", w, N, c)
    return _scatter(faces, fe, len(points))


def surface_traction_forces(points: np.ndarray, faces: np.ndarray, traction: np.ndarray
                            ) -> np.ndarray:
    """Consistent nodal forces of a uniform traction on boundary facets [N] ``(3n,)``:
    f_a = t integral N_a dA (``fem.surface.tributary_areas`` of the facets) with ``t (3,)``
    [Pa] a fixed vector per area of the facets through ``points`` (a dead load on the
    reference facets)."""
    A = tributary_areas(points, faces)
    return (A[:, None] * np.asarray(traction, dtype=np.float64)[None, :]).ravel()


def pressure_load_stiffness(points: np.ndarray, faces: np.ndarray, pressure: float
                            ) -> sp.csr_matrix:
    """The derivative of :func:`surface_pressure_forces` with respect to the nodal
    coordinates, K_ab = d f_a / d x_b [N/m] ``(3n, 3n)`` (a follower pressure's load
    stiffness; a Newton residual f_int - f_ext gets the tangent K_T - K).

    From d(x_xi x x_eta) = -[x_eta]_x dx_xi + [x_xi]_x dx_eta ([v]_x the cross-product
    matrix): K_ab = -p sum_q w_q N_a (dN_b/deta [x_xi]_x - dN_b/dxi [x_eta]_x). It is not
    symmetric in general (its skew part does not vanish on a loaded patch with free
    edges).
    """
    N, dN, w, xa, xb = _facet_frames(points, faces)

    def skew(v):  # (k, q, 3) -> (k, q, 3, 3)
        z = np.zeros(v.shape[:-1])
        return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                         np.stack([v[..., 2], z, -v[..., 0]], -1),
                         np.stack([-v[..., 1], v[..., 0], z], -1)], -2)

    G = (np.einsum("qb,kqij->kqbij", dN[..., 1], skew(xa))
         - np.einsum("qb,kqij->kqbij", dN[..., 0], skew(xb)))
    Ke = -pressure * np.einsum("q,qa,kqbij->kaibj", w, N, G)  # (k, a, 3, b, 3)
    k, a = faces.shape
    dof = (3 * faces[:, :, None] + np.arange(3)).reshape(k, 3 * a)
    rows = np.repeat(dof, 3 * a, axis=1).ravel()
    cols = np.tile(dof, (1, 3 * a)).ravel()
    n = 3 * len(points)
    return sp.csr_matrix((Ke.reshape(k, 3 * a, 3 * a).ravel(), (rows, cols)), shape=(n, n))
