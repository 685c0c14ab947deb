"""Projection onto the target surface (paper section 3.2): where a collision node goes.

The closest point on the target's boundary triangles is found exactly. The exact
distance ``d*`` to the triangles of the few nearest centroids bounds the true distance
from above (``d <= d*``). A triangle at distance ``<= d*`` has its centroid within
``d* + R`` (``R`` the largest centroid-to-corner radius), so the triangles whose
centroids are in that ball (a KD-tree range query) contain the closest one; those whose
own lower bound (the distance to the disc of radius ``r_T`` about ``c_T`` in the
triangle's plane) exceeds ``d*`` are dropped. The rest are tested with the
exact point-triangle distance, all pairs at once, and reduced per point with
``np.minimum.reduceat``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tetcontact.contact.geometry import closest_point_on_triangles, closest_point_parts
from tetcontact.contact.kernels import facet_lower_bound_keep, workers
from tetcontact.contact.search import ball_pairs
from tetcontact.contact.surface import ContactSurface

__all__ = ["min_signed_distance", "outside_bound", "Projection", "project_near",
           "project_to_surface"]


class Projection(NamedTuple):
    """Closest points on a contact surface.

    Attributes:
        points: Closest points [m] ``shape=(k, 3)``.
        normals: Unit outward normal of the target surface at each closest point
            ``shape=(k, 3)``: the face normal where the point is interior to a face;
            at an edge or vertex the direction from the closest point to the query point,
            flipped to point out of the target for points inside; at zero distance on an
            edge or vertex its pseudonormal (the two faces' mean at an edge, the
            angle-weighted one at a vertex).
        signed_distance: Distance to the surface [m] ``shape=(k,)``, negative inside.
        triangle: Index of the boundary triangle holding the closest point ``(k,)``
            (into ``surface.triangles``).
        weights: Barycentric weights of the closest point on that triangle's corners
            ``surface.triangles[triangle]`` ``shape=(k, 3)``: in [0, 1] and summing to 1
            up to round-off, ``points = sum_i weights[:, i] x_i`` to round-off (exact 0
            and 1 at a vertex, exact 0 off an edge's two corners). They distribute a
            force at the closest point onto the facet's nodes.
    """

    points: np.ndarray
    normals: np.ndarray
    signed_distance: np.ndarray
    triangle: np.ndarray
    weights: np.ndarray


#: Faces whose unit normals differ by at most this are coplanar (``project_to_surface``).
FLAT_TOL = 1e-12


def project_to_surface(
    target: ContactSurface, x: np.ndarray, inside: np.ndarray | None = None
) -> Projection:
    """Exact closest point of each point on a surface's boundary triangles.

    Args:
        target: The surface (a :class:`~tetcontact.contact.target.RigidTarget` or a
            moving :class:`~tetcontact.contact.surface.ContactSurface`, in its current
            coordinates).
        x: Query points [m] ``shape=(k, 3)``.
        inside: Optional ``shape=(k,)`` bool, which points are inside the target (e.g.
            from :func:`~tetcontact.contact.detect.find_collision_nodes`, eq. 11). When
            omitted the sign comes from the pseudonormal test: the sign of
            ``(x - p) . n`` with ``n`` the face normal, the edge normal (sum of the two
            face normals) or the angle-weighted vertex normal of the closest feature,
            which is exact for a closed, outward-oriented surface.

    Returns:
        :class:`Projection`.
    """
    x = np.asarray(x, dtype=np.float64)
    k = x.shape[0]
    if k == 0:
        z = np.empty((0, 3))
        return Projection(z, z.copy(), np.empty(0), np.empty(0, np.int64), z.copy())
    tgt = target
    pts = tgt.points
    # Upper bound d* on the distance: the exact distance to the triangles of the few
    # nearest centroids (the nearest centroid lies on its triangle, so d* <= d0).
    n_first = min(4, tgt.n_triangles)
    _, near = tgt.tri_tree.query(x, k=n_first, workers=workers(k))
    near = near.reshape(k, n_first)
    tri = tgt.triangles[near.ravel()]
    _, d2_first = closest_point_on_triangles(
        np.repeat(x, n_first, axis=0), pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    )
    d_upper = np.sqrt(d2_first.reshape(k, n_first).min(axis=1))
    slack = 1e-9 * tgt.tri_radius
    # Any triangle within d* has its centroid within d* + R_max.
    qi, ti = ball_pairs(tgt.tri_tree, x, d_upper + tgt.tri_radius * (1.0 + 1e-9) + slack)
    # Per-triangle lower bound (the distance to the triangle's disc in its plane): drop
    # the pairs that cannot beat d*. For a point far from a curved surface it keeps a
    # tenth of the pairs that |x - c| - r_T keeps.
    keep = facet_lower_bound_keep(x, qi, ti, tgt.tri_centroids, tgt.face_normals,
                                  tgt.tri_radii, d_upper * (1.0 + 1e-9) + slack)
    qi, ti = qi[keep], ti[keep]

    tri = tgt.triangles[ti]
    q, d2, region, ub, uc = closest_point_parts(x[qi], pts[tri[:, 0]], pts[tri[:, 1]],
                                                 pts[tri[:, 2]])
    # qi is grouped, ascending, and covers every point (the triangle giving d* is kept).
    starts = np.flatnonzero(np.r_[True, qi[1:] != qi[:-1]])
    d2_min = np.minimum.reduceat(d2, starts)
    # Among equally close triangles take the lowest index (deterministic).
    tie = np.where(d2 == d2_min[qi], ti, np.iinfo(np.int64).max)
    tri_id = np.minimum.reduceat(tie, starts)
    best = np.flatnonzero((ti == tri_id[qi]) & (d2 == d2_min[qi]))
    best = best[np.r_[True, qi[best][1:] != qi[best][:-1]]]
    cp = q[best]
    reg = region[best]
    weights = np.stack([1.0 - ub[best] - uc[best], ub[best], uc[best]], axis=1)
    weights[reg == 5, 0] = 0.0  # on edge bc: 1 - (1 - t) - t is not always exactly 0
    dist = np.sqrt(d2_min)
    diff = x - cp

    # Pseudonormal of the closest feature, for the sign.
    f = tgt.triangles[tri_id]
    pseudo = tgt.face_normals[tri_id].copy()
    for r, slot in ((1, 0), (2, 1), (3, 2)):
        m = reg == r
        pseudo[m] = tgt.vertex_pseudonormals[f[m, slot]]
    for r, edge in ((4, 0), (5, 1), (6, 2)):
        m = reg == r
        pseudo[m] = tgt.edge_pseudonormals[tri_id[m], edge]
    if inside is None:
        is_inside = np.einsum("ij,ij->i", diff, pseudo) < 0.0
    else:
        is_inside = np.asarray(inside, dtype=bool)
    signed = np.where(is_inside, -dist, dist)

    normals = tgt.face_normals[tri_id].copy()
    scale = tgt.tri_radius
    off_face = reg != 0
    far = off_face & (dist > 1e-12 * scale)
    sign = np.where(is_inside, -1.0, 1.0)
    normals[far] = diff[far] * (sign[far] / dist[far])[:, None]
    # The direction x - p holds the round-off of p, relative to the distance: a hair off
    # an edge or vertex it can point outside the feature's normal cone. An edge's is
    # the arc between its two faces' normals (one normal where they are coplanar); a
    # vertex whose faces are coplanar (its pseudonormal the face's) has that normal.
    edge = far & (reg >= 4)
    if edge.any():
        normals[edge] = _into_arc(normals[edge], tgt.face_normals[tri_id[edge]], pseudo[edge])
    vertex = far & (reg >= 1) & (reg <= 3)
    flat = vertex & (np.abs(pseudo - tgt.face_normals[tri_id]).max(axis=1) <= FLAT_TOL)
    normals[flat] = pseudo[flat]
    # At the feature itself (the direction x - p is round-off): the feature's
    # pseudonormal, i.e. the face normal where the faces around it are coplanar (node
    # normals interpolated over the triangle would take in faces beyond the feature)
    near = off_face & ~far
    normals[near] = pseudo[near]
    return Projection(cp, normals, signed, tri_id.astype(np.int64), weights)


def min_signed_distance(target: ContactSurface, x: np.ndarray) -> float:
    """``project_to_surface(target, x).signed_distance.min()`` [m] (inf for no points),
    projecting only the points that can hold the minimum: the same value, bit for bit
    (each point's projection does not depend on the others in the call).

    A point is left out when it is certainly outside the closed surface (outside the
    points' bounding box or bounding sphere, by a margin) *and* its distance is certainly
    above an upper bound of the minimum: the distance to its nearest triangle centroid
    less the largest centroid-to-corner distance ``tri_radius`` bounds its distance from
    below, and the distance of any point to its nearest centroid's triangle bounds the
    minimum from above. For the output of a step that writes no VTU (its smallest gap for
    the summary) this projects the few points near the target instead of every surface
    node ``x`` ``shape=(k, 3)`` [m].
    """
    x = np.asarray(x, dtype=np.float64)
    k = x.shape[0]
    if k == 0:
        return float("inf")
    tgt = target
    pts = tgt.points
    d_c, near = tgt.tri_tree.query(x, k=1, workers=workers(k))
    tri = tgt.triangles[near]
    _, d2 = closest_point_on_triangles(x, pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]])
    slack = 1e-9 * tgt.tri_radius
    upper = float(np.sqrt(d2.min())) * (1.0 + 1e-9) + slack  # >= min |d| >= min signed
    lower = d_c - tgt.tri_radius * (1.0 + 1e-9) - slack  # <= each point's distance
    keep = (outside_bound(tgt, x) <= 0.0) | (lower <= upper)
    return float(project_to_surface(tgt, x[keep]).signed_distance.min())


def outside_bound(target: ContactSurface, x: np.ndarray) -> np.ndarray:
    """A lower bound [m] of the distance of each point ``x`` ``(k, 3)`` [m] to the closed
    surface, positive only where the point is certainly outside it, ``(k,)``: the
    distance to the surface points' bounding box or, larger, to their bounding sphere
    (the surface lies inside both), less a margin of 1e-6 of the box's diagonal. Zero or
    negative: the point may be inside or near (no bound)."""
    pts = target.points
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    margin = 1e-6 * float(np.linalg.norm(hi - lo)) + 1e-9 * target.tri_radius
    centre = 0.5 * (lo + hi)
    radius = float(np.sqrt(((pts - centre) ** 2).sum(axis=1).max()))
    box = np.linalg.norm(np.maximum(np.maximum(lo - x, x - hi), 0.0), axis=1)
    sphere = np.sqrt(((x - centre) ** 2).sum(axis=1)) - radius
    return np.maximum(box, sphere) - margin


def project_near(target: ContactSurface, x: np.ndarray, exact: np.ndarray | None = None,
                 beyond: float = 0.0) -> Projection:
    """:func:`project_to_surface` of the points whose projection can matter to a contact
    search, a bound for the others.

    A point not in ``exact`` (``(k,)`` bool; None: none must be exact) that is certainly
    outside the surface by more than ``beyond`` [m] (:func:`outside_bound`) is given that
    lower bound of its distance as its signed distance (positive, at most the true one),
    its own position as its point, a zero normal and weights and triangle -1; the other
    points get their exact projection, bit for bit that of ``project_to_surface`` (a
    point's projection does not depend on the others in the call). A search that adds
    only points inside or within ``beyond`` of the surface, and reads the points and
    normals only of those and of the ``exact`` ones, decides the same with either.
    """
    x = np.asarray(x, dtype=np.float64)
    k = x.shape[0]
    bound = outside_bound(target, x) if k else np.zeros(0)
    far = bound > beyond
    if exact is not None:
        far &= ~np.asarray(exact, dtype=bool)
    if not far.any():
        return project_to_surface(target, x)
    near = ~far
    pr = project_to_surface(target, x[near])
    points = x.copy()
    points[near] = pr.points
    normals = np.zeros((k, 3))
    normals[near] = pr.normals
    signed = bound.copy()
    signed[near] = pr.signed_distance
    triangle = np.full(k, -1, np.int64)
    triangle[near] = pr.triangle
    weights = np.zeros((k, 3))
    weights[near] = pr.weights
    return Projection(points, normals, signed, triangle, weights)


def _into_arc(v: np.ndarray, n1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Unit vectors ``v`` ``(k, 3)`` moved into the arc between the unit normals ``n1``
    and ``n2`` of an edge's two faces, given ``n1`` and their normalized sum ``s`` (n2 is
    n1 reflected about s); those already in it are returned as they are. Where the faces
    are coplanar (within ``FLAT_TOL``) the arc is the one normal."""
    n2 = 2.0 * np.einsum("ij,ij->i", s, n1)[:, None] * s - n1
    c = np.einsum("ij,ij->i", n1, n2)
    w = n2 - c[:, None] * n1
    wn = np.linalg.norm(w, axis=1)
    coplanar = wn <= FLAT_TOL
    m = w / np.where(coplanar, 1.0, wn)[:, None]
    theta = np.arctan2(wn, c)
    phi = np.arctan2(np.einsum("ij,ij->i", v, m), np.einsum("ij,ij->i", v, n1))
    out = v.copy()
    off = ~coplanar & ((phi < 0.0) | (phi > theta))
    p = np.clip(phi[off], 0.0, theta[off])
    out[off] = np.cos(p)[:, None] * n1[off] + np.sin(p)[:, None] * m[off]
    out[coplanar] = n1[coplanar]
    return out
