"""Geometric primitives of the contact stage: point-in-tet (paper eq. 11), barycentric
coordinates, exact point-triangle closest points. All functions are vectorized over
``k`` independent (point, primitive) pairs."""

from __future__ import annotations

import numpy as np

__all__ = [
    "DEFAULT_RTOL",
    "closest_point_parts",
    "volume_criterion_inside",
    "tet_volume_sum_test",
    "barycentric",
    "closest_point_on_triangles",
    "segments_reach_box",
]

#: Relative tolerance of the volume criterion. The volume sum of eq. (11) for a point on
#: a face is V up to round-off of a few ulps relative to the products of edge lengths
#: (~1e-15 V for reasonably shaped tets, up to ~1e-12 V for slivers); 1e-9 absorbs that
#: with three orders to spare, while a point outside by a distance ``delta`` from a face
#: of area ``A`` raises the sum by ``2 A delta / 3``, i.e. by ``2 delta / h`` relative to V
#: (``h`` the tet's height over that face): only points closer than ~5e-10 h to the
#: surface of the tet are counted as inside although they lie outside.
DEFAULT_RTOL = 1e-9


def _det3(u: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Row-wise det[u, v, w] = u . (v x w), ``shape=(k,)``."""
    return (
        u[:, 0] * (v[:, 1] * w[:, 2] - v[:, 2] * w[:, 1])
        + u[:, 1] * (v[:, 2] * w[:, 0] - v[:, 0] * w[:, 2])
        + u[:, 2] * (v[:, 0] * w[:, 1] - v[:, 1] * w[:, 0])
    )


def _sub_volumes6(points: np.ndarray, tets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Six times the signed volumes of ABCD and of the four tets with N replacing a corner.

    Returns ``(v6 (k,), sub6 (k, 4))``; ``sub6[:, i]`` is the tet with corner ``i``
    replaced by N, so that ``sub6[:, i] / v6`` are the barycentric coordinates and
    ``|sub6[:, i]|`` are the four volumes of eq. (11): i=3 -> ABCN, i=0 -> BDCN (as a
    set NBCD), i=1 -> ACDN, i=2 -> ABDN.
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(tets, dtype=np.float64)
    a, b, c, d = t[:, 0], t[:, 1], t[:, 2], t[:, 3]
    v6 = _det3(b - a, c - a, d - a)
    # Differences relative to N keep the round-off proportional to local edge lengths.
    an, bn, cn, dn = a - p, b - p, c - p, d - p
    sub6 = np.empty((p.shape[0], 4))
    sub6[:, 0] = _det3(bn, cn, dn)
    sub6[:, 1] = -_det3(an, cn, dn)
    sub6[:, 2] = _det3(an, bn, dn)
    sub6[:, 3] = -_det3(an, bn, cn)
    return v6, sub6


def volume_criterion_inside(
    points: np.ndarray, tets: np.ndarray, rtol: float = DEFAULT_RTOL
) -> np.ndarray:
    """Paper eq. (11): is node N inside tetrahedron ABCD?

    N is inside (or on a face, edge or vertex of) ABCD when
    ``V(ABCN) + V(BDCN) + V(ACDN) + V(ABDN) = V(ABCD)`` with absolute volumes; outside,
    the sum exceeds V. In floating point the equality is tested as
    ``sum - V <= rtol * V`` (see :data:`DEFAULT_RTOL` for why 1e-9). Equivalent to all
    four barycentric coordinates being ``>= -rtol/2``-ish.

    Args:
        points: Nodes N [m] ``shape=(k, 3)``.
        tets: Corners A, B, C, D of the tet paired with each node [m] ``shape=(k, 4, 3)``
            (either orientation).
        rtol: Relative tolerance on the volume sum (dimensionless).

    Returns:
        ``shape=(k,)`` bool, True where N is inside or on the boundary of its tet.
    """
    v6, sub6 = _sub_volumes6(points, tets)
    vol = np.abs(v6)
    total = np.abs(sub6).sum(axis=1)
    return (total - vol <= rtol * vol) & (vol > 0.0)


def tet_volume_sum_test(
    points: np.ndarray, tet_corners: np.ndarray, rtol: float = DEFAULT_RTOL
) -> np.ndarray:
    """Name used in docs/architecture.md; same as :func:`volume_criterion_inside`."""
    return volume_criterion_inside(points, tet_corners, rtol)


def barycentric(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Barycentric coordinates of each point in its tet.

    Args:
        points: ``shape=(k, 3)`` [m].
        tets: Corners ``shape=(k, 4, 3)`` [m], non-degenerate.

    Returns:
        ``shape=(k, 4)``, rows summing to 1; ``points = sum_i lambda_i * tets[:, i]``.
    """
    v6, sub6 = _sub_volumes6(points, tets)
    return sub6 / v6[:, None]


def _closest_point_region(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest point by Voronoi regions of the triangle, vectorized.

    Returns ``(closest (k, 3), squared_distance (k,), region (k,) int8)`` with region
    0 face interior, 1/2/3 vertex a/b/c, 4/5/6 edge ab/bc/ca.
    """
    return closest_point_parts(p, a, b, c)[:3]


def closest_point_parts(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_closest_point_region` and the closest point's coordinates on its triangle.

    Returns ``(closest, squared_distance, region, ub, uc)``, ``ub, uc`` ``shape=(k,)``
    with ``closest = a + ub (b - a) + uc (c - a)``: the barycentric weights of the
    closest point are ``(1 - ub - uc, ub, uc)`` (exact 0 and 1 at vertices, the weight
    of ``a`` exact 0 only up to round-off on edge bc, region 5).
    """
    p = np.asarray(p, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    ab, ac, ap = b - a, c - a, p - a
    bp, cp = p - b, p - c
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4

    in_a = (d1 <= 0) & (d2 <= 0)
    in_b = (d3 >= 0) & (d4 <= d3)
    in_c = (d6 >= 0) & (d5 <= d6)
    in_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    in_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    in_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    # Same priority as the classic sequence of early returns (vertex, edge, face regions).
    region = np.select([in_a, in_b, in_ab, in_c, in_ac, in_bc], [1, 2, 4, 3, 6, 5], 0)
    region = region.astype(np.int8)

    with np.errstate(divide="ignore", invalid="ignore"):
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        denom = 1.0 / (va + vb + vc)
        v = vb * denom
        w = vc * denom
    # Coefficients (u_b, u_c) of q = a + u_b ab + u_c ac, region by region.
    ub = np.select(
        [region == 1, region == 2, region == 3, region == 4, region == 6, region == 5],
        [0.0, 1.0, 0.0, t_ab, 0.0, 1.0 - t_bc],
        v,
    )
    uc = np.select(
        [region == 1, region == 2, region == 3, region == 4, region == 6, region == 5],
        [0.0, 0.0, 1.0, 0.0, t_ac, t_bc],
        w,
    )
    q = a + ub[:, None] * ab + uc[:, None] * ac
    diff = p - q
    return q, np.einsum("ij,ij->i", diff, diff), region, ub, uc


def closest_point_on_triangles(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Exact closest point of each point on its (closed, solid) triangle.

    The Voronoi-region method, vectorized: no iteration, exact up to round-off.

    Args:
        p: Query points [m] ``shape=(k, 3)``.
        a, b, c: Triangle corners [m], each ``shape=(k, 3)``.

    Returns:
        ``(closest (k, 3) [m], squared_distance (k,) [m^2])``.
    """
    q, d2, _ = _closest_point_region(p, a, b, c)
    return q, d2


def segments_reach_box(start: np.ndarray, end: np.ndarray, lower: np.ndarray,
                       upper: np.ndarray) -> np.ndarray:
    """Which segments ``start -> end`` meet the box ``lower <= x <= upper`` (slab test).

    Args:
        start, end: Segment ends [m] ``shape=(k, 3)``.
        lower, upper: Box corners [m] ``shape=(3,)``.

    Returns:
        ``shape=(k,)`` bool.
    """
    a = np.asarray(start, dtype=np.float64)
    d = np.asarray(end, dtype=np.float64) - a
    moving = d != 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t1 = (lower - a) / d
        t2 = (upper - a) / d
    # a component that does not move: inside its slab for every t, or never
    in_slab = (a >= lower) & (a <= upper)
    t_lo = np.where(moving, np.minimum(t1, t2), np.where(in_slab, -np.inf, np.inf))
    t_hi = np.where(moving, np.maximum(t1, t2), np.where(in_slab, np.inf, -np.inf))
    enter = np.maximum(t_lo.max(axis=1), 0.0)
    leave = np.minimum(t_hi.min(axis=1), 1.0)
    return enter <= leave
