"""Rays and segments against the rigid target's boundary triangles: the target's
thickness along its facets' normals, and paths that pass through it (the step-size rule
and its safety net, docs/method.md)."""

from __future__ import annotations

import numpy as np

from tetcontact.contact.detect import penetration_depth
from tetcontact.contact.geometry import segments_reach_box
from tetcontact.contact.search import ball_pairs
from tetcontact.contact.surface import ContactSurface

__all__ = ["ray_triangle_distance", "inward_thickness", "segments_through"]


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


def segments_through(target: ContactSurface, start: np.ndarray,
                     end: np.ndarray) -> np.ndarray:
    """Which straight paths ``start -> end`` pass through the target.

    A path passes through when it meets the boundary triangles at two points and the
    point halfway between them is inside the target (eq. 11) deeper than a tenth of
    their distance: a node carried across a plate (or a thin edge) in one step. A
    chord between two points near a curved surface dips inside by only its sag,
    ``l^2 / (8 R)``, and does not count. Both ends are meant to be outside; a path
    that ends inside is a plain penetration.

    Args:
        target: The surface (the rigid target, or a body's current surface).
        start, end: Path ends [m] ``shape=(k, 3)``.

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
    tri, pts = target.triangles, target.points
    lo = np.full(len(a), np.inf)
    hi = np.full(len(a), -np.inf)
    u = d[idx] / length[idx, None]
    eps = 1e-9 * target.tri_radius
    for ids, tree, radius in target.triangle_size_classes():
        qi, ti = ball_pairs(tree, a[idx] + 0.5 * d[idx],
                            (0.5 * length[idx] + radius) * (1.0 + 1e-9) + eps)
        t = ray_triangle_distance(a[idx[qi]], u[qi], pts[tri[ids[ti], 0]],
                                   pts[tri[ids[ti], 1]], pts[tri[ids[ti], 2]])
        ok = (t >= -eps) & (t <= length[idx[qi]] + eps)
        np.minimum.at(lo, idx[qi[ok]], t[ok])
        np.maximum.at(hi, idx[qi[ok]], t[ok])
    two = np.flatnonzero(hi - lo > eps)
    if two.size:
        mid = a[two] + (0.5 * (lo[two] + hi[two]) / length[two])[:, None] * d[two]
        out[two] = penetration_depth(target, mid) > 0.1 * (hi[two] - lo[two])
    return out
