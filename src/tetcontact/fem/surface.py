"""Surface fields from nodal forces: the consistent surface mass matrix and the traction
whose consistent nodal loads are given forces.

A traction field t = sum_j t_j N_j on boundary facets (tri3 or tri6, the facets' own shape
functions N_j) has the consistent nodal loads f_i = integral N_i t dA = (M t)_i with the
surface mass matrix M_ij = integral N_i N_j dA. The pointwise traction of nodal contact
forces f is therefore t = M^-1 f (an L2 projection), not f_i / A_i: on a quadratic facet
the corner shape functions integrate to zero (A_i = 0), and a smooth traction gives the
corners loads of either sign, so f_i / A_i means nothing there.

The lumped fields (the row sums of M: tributary areas, and nodal pressure and traction as
force over tributary area) are what a run writes each step: cheap, and exact for a
uniform traction on flat tri3 facets. On a facet whose nodes do not all carry a uniform
load (``Element.pressure_nodes``: tri6's corners) the other nodes take the mean of the
pressure nodes on their edges.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tetcontact.elements import element_for_faces

__all__ = ["surface_mass_matrix", "consistent_traction", "tributary_areas", "nodal_pressure",
           "nodal_traction", "active_facet_area"]


def surface_mass_matrix(points: np.ndarray, faces: np.ndarray,
                        weight: np.ndarray | None = None) -> sp.csc_matrix:
    """M_ij = integral over the facets of N_i N_j dA [m^2] ``(n, n)`` (n = len(points)),
    isoparametric, the facets' degree-4 rule (exact for tri6 x tri6 on flat facets).

    Args:
        points: Node coordinates [m] ``(n, 3)``.
        faces: Facets ``(k, 3)`` (tri3) or ``(k, 6)`` (tri6).
        weight: A factor per facet ``(k,)`` (e.g. a conductance [W/(m^2 K)]: the matrix in
            [W/K]); None: 1.
    """
    facet = element_for_faces(faces)
    rule = facet.rule(4)
    N, dN = facet.shape(rule.points), facet.shape_gradients(rule.points)
    x = points[faces]
    J = np.einsum("kai,qad->kqid", x, dN)
    jw = np.linalg.norm(np.cross(J[..., 0], J[..., 1]), axis=2) * rule.weights[None, :]
    if weight is not None:
        jw = jw * np.asarray(weight, dtype=np.float64)[:, None]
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


def tributary_areas(points: np.ndarray, faces: np.ndarray,
                    normals: np.ndarray | None = None) -> np.ndarray:
    """Nodal tributary areas A_i = integral of N_i over the boundary [m^2] ``shape=(n,)``.

    The facets' own shape functions, isoparametric, degree-4 rule: tri3 faces ``(k, 3)``
    give every corner a third of the triangle; tri6 faces ``(k, 6)`` give the corners 0
    and each mid-edge node a third of a flat triangle's area (a uniform pressure loads
    only the mid-edge nodes of a quadratic face; corners of a curved tri6 get small values
    of either sign).

    Args:
        points: Node coordinates [m] ``(n, 3)``.
        faces: Boundary facets ``(k, 3)`` or ``(k, 6)``.
        normals: The target's outward normal at each node ``(n, 3)``, or None. With it,
            each face counts with the weight ``max(0, -n_face . n_i)``: the area facing
            the target, projected on the contact plane, so that a node on an edge of the
            body does not collect the area of a side face perpendicular to the contact.
    """
    facet = element_for_faces(faces)
    rule = facet.rule(4)
    N, dN = facet.shape(rule.points), facet.shape_gradients(rule.points)
    x = points[faces]  # (k, a, 3)
    J = np.einsum("kai,qad->kqid", x, dN)  # (k, q, 3, 2)
    jac = np.linalg.norm(np.cross(J[..., 0], J[..., 1]), axis=2)  # (k, q)
    contrib = np.einsum("kq,q,qa->ka", jac, rule.weights, N)
    if normals is not None:
        c = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
        nf = c / np.linalg.norm(c, axis=1)[:, None]
        contrib = contrib * np.clip(-np.einsum("ki,kai->ka", nf, normals[faces]), 0.0, 1.0)
    A = np.zeros(len(points))
    np.add.at(A, faces.ravel(), contrib.ravel())
    return A


def nodal_pressure(force_n: np.ndarray, areas: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Contact pressure [Pa] ``(n,)``: normal nodal force ``force_n`` [N] ``(n,)`` over the
    tributary area ``areas`` [m^2] ``(n,)`` (:func:`tributary_areas`).

    ``p_i = lambda_i / A_i`` at the facets' pressure nodes with an area (above 1e-3 of the
    largest). The other nodes of a facet (tri6's corners: their shape functions integrate
    to zero, and a smooth pressure gives them consistent forces of either sign, so the
    ratio means nothing there) get the mean pressure of the pressure nodes, with an area
    facing the target, on the boundary edges meeting at them.
    """
    facet = element_for_faces(faces)
    others = np.setdiff1d(np.arange(facet.n_nodes), facet.pressure_nodes)
    p = np.zeros_like(force_n)
    amax = float(np.abs(areas).max()) if areas.size else 0.0
    ok = areas > 1e-3 * amax
    ok[faces[:, others].ravel()] = False
    p[ok] = force_n[ok] / areas[ok]
    if others.size:
        ends = faces[:, facet.edges.ravel()].ravel()
        mids = faces[:, np.repeat(facet.edge_nodes, 2)].ravel()
        use = ok[mids]  # mid-edge nodes that face the target
        s = np.zeros_like(p)
        c = np.zeros_like(p)
        np.add.at(s, ends[use], p[mids[use]])
        np.add.at(c, ends[use], 1.0)
        fill = c > 0
        p[fill] = s[fill] / c[fill]
    return p


def nodal_traction(force: np.ndarray, areas: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Contact traction [Pa] ``(n, 3)``: each component of the nodal contact force [N]
    ``(n, 3)`` over the tributary area, as :func:`nodal_pressure`.

    This is M t = f with M lumped by row sums. Against the consistent M
    (:func:`consistent_traction`) on the Cattaneo-Mindlin traction
    (docs/validation_friction.md): L2 error 3.6-4.9 % of p0 against 8.7-12.6 % at 5 mm;
    the consistent projection picks up the corner reactions, which alternate in sign from
    node to node in the stick zone."""
    return np.stack([nodal_pressure(force[:, k], areas, faces) for k in range(3)], axis=1)


def active_facet_area(x: np.ndarray, faces: np.ndarray, active: np.ndarray) -> float:
    """Area [m^2] of the boundary facets in contact, on the positions ``x`` ``(n, 3)``:
    the corner triangles of the ``faces`` whose pressure nodes are all ``active`` ``(n,)``.

    A quadratic face carries a pressure through its mid-edge nodes (a uniform pressure
    gives the corners zero consistent load, a smooth one small loads of either sign), so
    in the discrete Signorini solution corners inside the contact zone may be released at
    a gap of a few micrometres; counting them would punch holes in the contact area.
    """
    facet = element_for_faces(faces)
    full = active[faces[:, facet.pressure_nodes]].all(axis=1)
    if not full.any():
        return 0.0
    t = faces[full, :facet.n_corners]
    a, b, c = x[t[:, 0]], x[t[:, 1]], x[t[:, 2]]
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())
