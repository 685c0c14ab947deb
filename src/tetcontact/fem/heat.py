"""Heat conduction in a body: the conduction and capacity matrices, boundary fluxes and
convection, and the nodal forces of a thermal strain (linear elasticity).

The temperature T [K] is interpolated with the element's own shape functions (the same
nodes as the displacement). With conductivity k [W/(m K)], density rho [kg/m^3] and heat
capacity c [J/(kg K)], the semi-discrete heat equation of a body is

    C dT/dt + K T = f,    K_ab = int k grad N_a . grad N_b dV   [W/K],
                          C_ab = int rho c N_a N_b dV           [J/K],

with f [W] the boundary heat: a flux q [W/m^2] into the body gives ``int N_a q dA``,
convection to a fluid at T_inf with a film coefficient h [W/(m^2 K)] adds
``int h N_a N_b dA`` to K and ``int h T_inf N_a dA`` to f. Each integral is exact on
straight-sided elements: the stiffness rule for K (grad N . grad N), the degree-2 order
rule for C and the facets' degree-4 rule for the boundary terms.

A thermal strain eps_th = alpha (T - T0) I in a linear elastic body is the stress
``-(3 lambda + 2 mu) alpha (T - T0) I`` at zero strain, whose nodal forces are
``f_a = int (3 lambda + 2 mu) alpha (T - T0) grad N_a dV`` [N]; the integrand has degree
``order + (order - 1)``, integrated exactly.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tetcontact.elements import element_for_cells
from tetcontact.fem.kinematics import quadrature_points
from tetcontact.fem.surface import surface_mass_matrix

__all__ = ["boundary_flux", "capacity_matrix", "conduction_matrix", "convection",
           "face_mass", "thermal_strain_forces"]


def _scatter(cells: np.ndarray, ke: np.ndarray, n: int) -> sp.csr_matrix:
    """Sum element matrices ``ke (m, a, a)`` on the nodes ``cells (m, a)`` into a CSR
    ``(n, n)``."""
    a = cells.shape[1]
    rows = np.repeat(cells, a, axis=1).ravel()
    cols = np.tile(cells, (1, a)).ravel()
    return sp.csr_matrix((ke.ravel(), (rows, cols)), shape=(n, n))


def conduction_matrix(points: np.ndarray, cells: np.ndarray,
                      conductivity: float) -> sp.csr_matrix:
    """K_ab = int k grad N_a . grad N_b dV [W/K] ``(n, n)``.

    Args:
        points: Node coordinates [m] ``(n, 3)``.
        cells: Cells of a registered element ``(m, nn)``.
        conductivity: k [W/(m K)], isotropic.
    """
    q = quadrature_points(points, cells)
    ke = float(conductivity) * np.einsum("mq,mqai,mqbi->mab", q.weights, q.grads, q.grads)
    return _scatter(np.asarray(cells), ke, len(points))


def capacity_matrix(points: np.ndarray, cells: np.ndarray,
                    rho_c: float) -> sp.csr_matrix:
    """C_ab = int rho c N_a N_b dV [J/K] ``(n, n)`` (consistent).

    Args:
        points: Node coordinates [m] ``(n, 3)``.
        cells: ``(m, nn)``.
        rho_c: Density times heat capacity [J/(m^3 K)].
    """
    element = element_for_cells(np.asarray(cells))
    rule = element.rule(2 * element.order)
    q = quadrature_points(points, cells, rule)
    N = element.shape(rule.points)  # (p, nn)
    ce = float(rho_c) * np.einsum("mq,qa,qb->mab", q.weights, N, N)
    return _scatter(np.asarray(cells), ce, len(points))


def face_mass(points: np.ndarray, faces: np.ndarray,
              weight: np.ndarray | None = None) -> sp.csr_matrix:
    """``sum_f w_f int_f N_a N_b dA`` ``(n, n)`` over ``faces (k, 3|6)``
    (``fem.surface.surface_mass_matrix``; ``weight (k,)`` per facet, None: 1, the matrix
    in [m^2]; a conductance [W/(m^2 K)] gives [W/K])."""
    return surface_mass_matrix(points, np.asarray(faces), weight).tocsr()


def boundary_flux(points: np.ndarray, faces: np.ndarray, flux: float,
                  mass: sp.csr_matrix | None = None) -> np.ndarray:
    """Nodal heat ``int N_a q dA`` [W] ``(n,)`` of a uniform flux ``q`` [W/m^2] into the
    body through ``faces`` (``mass``: their :func:`face_mass`, if already computed)."""
    M = face_mass(points, faces) if mass is None else mass
    return float(flux) * np.asarray(M.sum(axis=1)).ravel()


def convection(points: np.ndarray, faces: np.ndarray, h: float, t_inf: float,
               mass: sp.csr_matrix | None = None) -> tuple[sp.csr_matrix, np.ndarray]:
    """Convection ``q = h (T_inf - T)`` through ``faces``: ``(H (n, n) [W/K], f (n,) [W])``
    with ``H = h int N_a N_b dA`` added to K and ``f = h T_inf int N_a dA`` (``mass``:
    the faces' :func:`face_mass`, if already computed)."""
    M = face_mass(points, faces) if mass is None else mass
    return float(h) * M, float(h) * float(t_inf) * np.asarray(M.sum(axis=1)).ravel()


def thermal_strain_forces(points: np.ndarray, cells: np.ndarray, lame: tuple[float, float],
                          expansion: float, dT: np.ndarray) -> np.ndarray:
    """Nodal forces ``(3n,)`` [N] of the thermal strain ``alpha (T - T0) I`` of a linear
    elastic body (module text): the load that, added to f_ext, makes K u = f_ext give
    the thermoelastic displacement.

    Args:
        points: Node coordinates [m] ``(n, 3)``.
        cells: ``(m, nn)``.
        lame: ``(lambda, mu)`` [Pa].
        expansion: alpha [1/K].
        dT: Nodal temperature change ``T - T0`` [K] ``(n,)``.
    """
    element = element_for_cells(np.asarray(cells))
    rule = element.rule(2 * element.order - 1)
    q = quadrature_points(points, cells, rule)
    N = element.shape(rule.points)  # (p, nn)
    lam, mu = lame
    s = (3.0 * lam + 2.0 * mu) * float(expansion) * (np.asarray(dT)[cells] @ N.T)  # (m, p)
    fe = np.einsum("mq,mq,mqai->mai", q.weights, s, q.grads)  # (m, nn, 3)
    f = np.zeros((len(points), 3))
    np.add.at(f, np.asarray(cells), fe)
    return f.ravel()
