"""Rays and segments against the rigid target's boundary triangles: the target's
thickness along its facets' normals, and paths that pass through it (the step-size rule
and its safety net, docs/method.md)."""

from __future__ import annotations

import weakref

import numpy as np

from tetcontact.contact.detect import find_collision_nodes, penetration_depth
from tetcontact.contact.geometry import segments_reach_box
from tetcontact.contact.project import project_to_surface
from tetcontact.contact.search import ball_pairs
from tetcontact.contact.surface import ContactSurface

__all__ = ["ACROSS_FRACTION", "ray_triangle_distance", "inward_thickness", "segments_across",
           "segments_through", "thickness_up_to"]

# per surface: (its revision, ray length followed so far [m], thickness found within it [m])
_THICKNESS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def ray_triangle_distance(o: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray,
                          c: np.ndarray) -> np.ndarray:
    """Distance along unit rays ``o + t d`` to triangles abc (Moller-Trumbore), all
    ``shape=(k, 3)`` [m]; ``inf`` where the ray's line misses the (closed) triangle or is
    parallel to it, negative behind the origin. ``shape=(k,)`` [m]."""
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    scale = np.einsum("ij,ij->i", e1, e1) * np.sqrt(np.einsum("ij,ij->i", e2, e2))
    ok = np.abs(det) > 1e-12 * scale
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = o - a
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = np.einsum("ij,ij->i", d, q) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    tol = 1e-9
    hit = ok & (u >= -tol) & (v >= -tol) & (u + v <= 1.0 + tol)
    return np.where(hit, t, np.inf)


def thickness_up_to(target: ContactSurface, limit: float) -> float:
    """Smallest thickness of ``target`` along its facets' inward normals, capped at
    ``limit`` [m] (:func:`inward_thickness`). Kept per surface geometry: a larger
    ``limit`` later follows the rays at least twice as far, so a run that asks for
    slowly growing limits marches the rays a few times, not once per step."""
    limit = float(limit)
    if not limit > 0.0:
        return 0.0
    revision, cap, found = _THICKNESS.get(target, (target.revision, 0.0, 0.0))
    if revision != target.revision:
        cap, found = 0.0, 0.0
    if limit > cap:
        diag = float(np.linalg.norm(target.bbox[1] - target.bbox[0]))
        cap = max(limit, 2.0 * cap)
        if cap >= diag:  # no ray inside the body is longer than its diagonal
            cap = np.inf
        found = inward_thickness(target, min(cap, 1.01 * diag))
    _THICKNESS[target] = (target.revision, cap, found)
    return min(found, limit)


def inward_thickness(target: ContactSurface, length: float) -> float:
    """Smallest thickness of ``target`` along its facets' inward normals, or ``length``
    if no ray meets the boundary within it [m].

    The thickness at a boundary triangle is the distance from its centroid along the
    inward normal to the first boundary triangle the ray meets.

    The rays march in segments of twice the largest triangle radius; a ray stops at
    its first hit. Each segment only meets the triangles near it (a KD-tree ball
    around its midpoint), so a ray through the interior touches few triangles.

    Args:
        target: The surface (the rigid target, or a body's current surface).
        length: Longest ray followed [m].
    """
    c, n, tri, pts = target.tri_centroids, target.face_normals, target.triangles, target.points
    eps = 1e-9 * target.tri_radius
    seg = 2.0 * target.tri_radius
    first = np.full(len(c), np.inf)
    active = np.arange(len(c))
    t0 = 0.0
    chunk = 512  # rays per batch: bounds the memory of the candidate pairs
    while active.size and t0 < length:
        t1 = min(t0 + seg, length)
        for ids, tree, radius in target.triangle_size_classes():
            for s0 in range(0, active.size, chunk):
                rays = active[s0:s0 + chunk]
                mid = c[rays] - 0.5 * (t0 + t1) * n[rays]
                # a triangle meeting the segment has its centroid within half the
                # segment's length + its radius of the segment's midpoint
                qi, ti = ball_pairs(tree, mid,
                                    (0.5 * (t1 - t0) + radius) * (1.0 + 1e-9) + eps)
                qi, ti = rays[qi], ids[ti]
                keep = qi != ti
                qi, ti = qi[keep], ti[keep]
                t = ray_triangle_distance(c[qi], -n[qi], pts[tri[ti, 0]],
                                           pts[tri[ti, 1]], pts[tri[ti, 2]])
                ok = t > eps
                np.minimum.at(first, qi[ok], t[ok])
        active = active[first[active] > t1]
        t0 = t1
    return float(min(first.min(), length))


def _segment_hits(target: ContactSurface, a: np.ndarray, u: np.ndarray,
                  length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every crossing of the segments ``a + s u``, ``0 <= s <= length``, with the
    boundary triangles (ends included within ``1e-9`` of the largest triangle radius).

    Args:
        target: The surface.
        a: Segment starts [m] ``shape=(k, 3)``. u: Unit directions ``shape=(k, 3)``.
        length: Segment lengths [m] ``shape=(k,)``.

    Returns:
        ``(seg, s)``: the segment of each crossing (index into ``a``) and its distance
        along it [m], both ``shape=(m,)``, unordered; a crossing at a facet edge or
        vertex may be listed once per facet.
    """
    tri, pts = target.triangles, target.points
    eps = 1e-9 * target.tri_radius
    segs, dists = [], []
    for ids, tree, radius in target.triangle_size_classes():
        # a triangle meeting a segment has its centroid within half the segment's
        # length + its radius of the segment's midpoint
        qi, ti = ball_pairs(tree, a + 0.5 * length[:, None] * u,
                            (0.5 * length + radius) * (1.0 + 1e-9) + eps)
        t = ray_triangle_distance(a[qi], u[qi], pts[tri[ids[ti], 0]],
                                   pts[tri[ids[ti], 1]], pts[tri[ids[ti], 2]])
        ok = (t >= -eps) & (t <= length[qi] + eps)
        segs.append(qi[ok])
        dists.append(t[ok])
    return np.concatenate(segs), np.concatenate(dists)


def segments_through(target: ContactSurface, start: np.ndarray,
                     end: np.ndarray) -> np.ndarray:
    """Which straight segments ``start -> end`` cut into the target and out again.

    A segment cuts in when it meets the boundary triangles at two points and the point
    halfway between the first and the last is inside the target (eq. 11) deeper than a
    tenth of their distance. A chord between two points near a curved surface dips
    inside by only its sag, ``l^2 / (8 R)``, and does not count; a segment that cuts a
    corner off the target does. This is the test of bodies that must not overlap at
    all (the check at t = 0); whether a node's path over a step went through the
    target, as opposed to grazing it, is :func:`segments_across`. Both ends are meant
    to be outside; a segment that ends inside is a plain penetration.

    Args:
        target: The surface (the rigid target, or a body's current surface).
        start, end: Segment ends [m] ``shape=(k, 3)``.

    Returns:
        ``shape=(k,)`` bool.
    """
    a = np.asarray(start, dtype=np.float64)
    d = np.asarray(end, dtype=np.float64) - a
    length = np.sqrt((d ** 2).sum(axis=1))
    out = np.zeros(len(a), dtype=bool)
    idx = np.flatnonzero((length > 0) & segments_reach_box(a, a + d, *target.bbox))
    if idx.size == 0:
        return out
    seg, t = _segment_hits(target, a[idx], d[idx] / length[idx, None], length[idx])
    lo = np.full(len(a), np.inf)
    hi = np.full(len(a), -np.inf)
    np.minimum.at(lo, idx[seg], t)
    np.maximum.at(hi, idx[seg], t)
    eps = 1e-9 * target.tri_radius
    two = np.flatnonzero(hi - lo > eps)
    if two.size:
        mid = a[two] + (0.5 * (lo[two] + hi[two]) / length[two])[:, None] * d[two]
        out[two] = penetration_depth(target, mid) > 0.1 * (hi[two] - lo[two])
    return out


#: A point of a path inside the target counts as through it when it is at least this
#: fraction of the way across the body (its depth against the depth plus the distance
#: to the far side, both along the line from its closest surface point).
ACROSS_FRACTION = 0.25

# points sampled on each inside part of a path, as fractions of its length
_SAMPLES = np.arange(1, 8) / 8.0


def segments_across(target: ContactSurface, start: np.ndarray, end: np.ndarray,
                    tol: float | None = None) -> np.ndarray:
    """Which straight paths ``start -> end`` went through the target, not just along it.

    The path's crossings of the boundary triangles (and an end inside by at most
    ``tol``: a node in contact) cut it into parts; a part whose midpoint is inside
    (eq. 11) is sampled at 7 points. A sample ``p`` at depth ``delta > tol`` (distance
    to its closest surface point ``q``) is through when the boundary lies within
    ``(1 / ACROSS_FRACTION - 1) delta`` of ``p`` on the far side, along ``p - q``:
    ``p`` is at least a quarter of the way across the body there. A path across a plate
    reaches its mid-plane (half-way); a path that cuts a rim or an edge off a thick body
    (a node sliding off a flat punch's face past its rim) stays near the boundary
    compared with the body behind it, as does a chord near a curved surface; a path
    that runs along the surface or stays within ``tol`` of it is not through. At an
    edge whose faces meet at an angle ``beta`` the far face is ``delta / cos(beta)``
    away from a point on the bisector: a wedge with ``cos(beta) >= 1/3`` (``beta``
    below about 70 degrees) is crossed like a plate, a right-angled edge only where
    the path gets a quarter of the way across the body. A path that ends deeper inside
    is a plain penetration; its inside end part does not count.

    Args:
        target: The surface (the rigid target, or a body's current surface).
        start, end: Path ends [m] ``shape=(k, 3)``.
        tol: Depth [m] within which a point is on the surface; default ``1e-6`` of the
            largest triangle radius (the steppers pass their penetration tolerance).

    Returns:
        ``shape=(k,)`` bool.
    """
    a = np.asarray(start, dtype=np.float64)
    b = np.asarray(end, dtype=np.float64)
    d = b - a
    length = np.sqrt((d ** 2).sum(axis=1))
    out = np.zeros(len(a), dtype=bool)
    tol = 1e-6 * target.tri_radius if tol is None else float(tol)
    eps = 1e-9 * target.tri_radius
    idx = np.flatnonzero((length > 0) & segments_reach_box(a, b, *target.bbox))
    if idx.size == 0:
        return out
    u = d[idx] / length[idx, None]
    seg, s = _segment_hits(target, a[idx], u, length[idx])
    hit = np.unique(seg)
    if hit.size == 0:
        return out
    # an end on the surface within tol (a node in contact) bounds a part like a crossing
    depth = penetration_depth(target, np.concatenate([a[idx[hit]], b[idx[hit]]]))
    ds, de = depth[:hit.size], depth[hit.size:]
    on_s, on_e = (ds > 0) & (ds <= tol), (de > 0) & (de <= tol)
    seg = np.concatenate([seg, hit[on_s], hit[on_e]])
    s = np.concatenate([s, np.zeros(int(on_s.sum())), length[idx[hit[on_e]]]])
    # sort along each path; a crossing at a facet edge is met once per facet
    o = np.lexsort((s, seg))
    seg, s = seg[o], s[o]
    keep = np.r_[True, (seg[1:] != seg[:-1]) | (s[1:] - s[:-1] > eps)]
    seg, s = seg[keep], s[keep]
    pair = np.flatnonzero((seg[1:] == seg[:-1]) & (s[1:] - s[:-1] > eps))
    if pair.size == 0:
        return out
    ps, s0, s1 = seg[pair], s[pair], s[pair + 1]
    mid = a[idx[ps]] + (0.5 * (s0 + s1))[:, None] * u[ps]
    inside = find_collision_nodes(target, mid).index
    if inside.size == 0:
        return out
    ps, s0, s1 = ps[inside], s0[inside], s1[inside]
    # samples of the inside parts, part-major: (parts * 7, 3)
    at = (s0[:, None] + _SAMPLES[None, :] * (s1 - s0)[:, None]).ravel()
    owner = np.repeat(ps, _SAMPLES.size)
    p = a[idx[owner]] + at[:, None] * u[owner]
    away = p - project_to_surface(target, p).points
    delta = np.sqrt((away ** 2).sum(axis=1))
    deep = np.flatnonzero(delta > tol)
    if deep.size == 0:
        return out
    reach = (1.0 / ACROSS_FRACTION - 1.0) * delta[deep]
    far, _ = _segment_hits(target, p[deep], away[deep] / delta[deep, None], reach)
    out[idx[owner[deep[far]]]] = True
    return out
