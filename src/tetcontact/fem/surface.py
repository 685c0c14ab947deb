"""Surface fields from nodal forces: the consistent surface mass matrix and the traction
whose consistent nodal loads are given forces.

A traction field t = sum_j t_j N_j on boundary facets (tri3 or tri6, the facets' own shape
functions N_j) has the consistent nodal loads f_i = integral N_i t dA = (M t)_i with the
surface mass matrix M_ij = integral N_i N_j dA. The pointwise traction of nodal contact
forces f is therefore t = M^-1 f (an L2 projection), not f_i / A_i: on a quadratic facet
the corner shape functions integrate to zero (A_i = 0), and a smooth traction gives the
corners loads of either sign, so f_i / A_i means nothing there.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tetcontact.elements import element_for_faces

__all__ = ["surface_mass_matrix", "consistent_traction"]


def surface_mass_matrix(points: np.ndarray, faces: np.ndarray) -> sp.csc_matrix:
    """M_ij = integral over the facets of N_i N_j dA [m^2] ``(n, n)`` (n = len(points)),
    isoparametric, the facets' degree-4 rule (exact for tri6 x tri6 on flat facets).

    Args:
        points: Node coordinates [m] ``(n, 3)``.
        faces: Facets ``(k, 3)`` (tri3) or ``(k, 6)`` (tri6).
    """
    facet = element_for_faces(faces)
    rule = facet.rule(4)
    N, dN = facet.shape(rule.points), facet.shape_gradients(rule.points)
    x = points[faces]
    J = np.einsum("kai,qad->kqid", x, dN)
    jw = np.linalg.norm(np.cross(J[..., 0], J[..., 1]), axis=2) * rule.weights[None, :]
    m = np.einsum("kq,qa,qb->kab", jw, N, N)
    nf = faces.shape[1]
    rows = np.repeat(faces, nf, axis=1).ravel()
    cols = np.tile(faces, (1, nf)).ravel()
    n = len(points)
    return sp.csc_matrix((m.ravel(), (rows, cols)), shape=(n, n))


def consistent_traction(points: np.ndarray, faces: np.ndarray, forces: np.ndarray,
                        loaded: np.ndarray) -> np.ndarray:
    """The traction [Pa] ``(n, c)`` whose consistent nodal loads are ``forces`` [N]
    ``(n, c)`` on the facets that touch a ``loaded`` node: M_s t = f with M_s the surface
    mass matrix of those facets (their nodes; ``surface_mass_matrix``). Zero on the other
    nodes. Near the edge of a loaded patch the projection over- and undershoots as any L2
    projection of a field with a steep edge does.

    Args:
        points: Node coordinates [m] ``(n, 3)`` (small strain: the reference ones).
        faces: Boundary facets ``(k, 3|6)``.
        forces: Nodal forces [N] ``(n, c)`` (zero off the loaded nodes).
        loaded: Nodes that carry a force ``(n,)`` bool.
    """
    forces = np.asarray(forces, dtype=np.float64)
    out = np.zeros_like(forces)
    sel = faces[loaded[faces].any(axis=1)]
    if not sel.size:
        return out
    nodes, local = np.unique(sel, return_inverse=True)
    local = local.reshape(sel.shape)
    M = surface_mass_matrix(points[nodes], local)
    out[nodes] = np.asarray(spla.splu(M).solve(np.ascontiguousarray(forces[nodes])))
    return out
