"""Section planes for the figures: which plane cuts the bodies, and the cut itself.

Default rule (docs/scenario.md, ``[output] section``): with contact, the plane through
the centroid of the contact nodes that contains the contact normal (the mean outward
normal of the target at the contact nodes), so it cuts across the contact patch and
through the depth of the source under it; without contact, the plane through the
source's centroid that contains the direction from it to the closest point of the target
(the line of approach). The plane's normal is the coordinate axis least aligned with that
in-plane direction (ties go to the later axis: z before y before x), made orthogonal to
it; for the paper's two balls (approach along x) this is the plane z = 0. Components of
the in-plane direction below 0.1 are taken as zero (the plane turns by at most 6 degrees)
and its normal is then a coordinate axis when the direction lies near one.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["SectionPlane", "plane_containing", "cut_tets"]

_SNAP = 0.1


class SectionPlane(NamedTuple):
    """A cutting plane and the in-plane axes the figure is drawn in.

    Attributes:
        point: A point of the plane [m] ``shape=(3,)``.
        normal: Unit normal ``shape=(3,)``.
        u, v: Unit in-plane axes ``shape=(3,)`` (figure x and y), ``u x v = normal``.
    """

    point: np.ndarray
    normal: np.ndarray
    u: np.ndarray
    v: np.ndarray

    @classmethod
    def from_point_normal(cls, point, normal) -> SectionPlane:
        """The plane through ``point`` [m] with ``normal`` ``(3,)`` (any length > 0).

        The figure's axes follow the coordinate axes: u is the axis least aligned with
        the normal, v the next one (ties to the lower axis), each made orthogonal; the
        stored normal is u x v (the given one or its opposite: the same plane). Normal z
        gives u = x, v = y; normal y gives u = x, v = z; normal x gives u = y, v = z.
        """
        n = np.asarray(normal, dtype=float)
        n = n / np.linalg.norm(n)
        order = np.argsort(np.abs(n), kind="stable")
        a, b = sorted(order[:2])
        u = np.eye(3)[a] - n[a] * n
        u /= np.linalg.norm(u)
        v = np.eye(3)[b] - n[b] * n - (u @ np.eye(3)[b]) * u
        v /= np.linalg.norm(v)
        return cls(np.asarray(point, dtype=float), np.cross(u, v), u, v)

    def describe(self) -> str:
        """``z = 0.01 m`` for a coordinate plane, else ``through (..) m, normal (..)``."""
        axis = np.flatnonzero(np.abs(self.normal) > 1 - 1e-12)
        if axis.size == 1:
            a = int(axis[0])
            return f"{'xyz'[a]} = {self.point[a]:.4g} m"
        p = ", ".join(f"{c:.4g}" for c in self.point)
        n = ", ".join(f"{c:.3g}" for c in self.normal)
        return f"plane through ({p}) m, normal ({n})"


def plane_containing(point, direction) -> SectionPlane:
    """The section plane through ``point`` [m] that contains ``direction`` ``(3,)``.

    Its normal is the coordinate axis least aligned with ``direction`` (ties to the later
    axis), made orthogonal to it; the figure's axes as in
    :meth:`SectionPlane.from_point_normal`.
    """
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    # components below 0.1 (a mean normal of a faceted surface is a few 1e-3 off) count as
    # zero, so that a direction near an axis gives a coordinate plane, not a tilted one
    d = np.where(np.abs(d) < _SNAP, 0.0, d)
    d /= np.linalg.norm(d)
    a = np.round(np.abs(d) / _SNAP) * _SNAP
    k = 2 - int(np.argmin(a[::-1]))  # least aligned axis, ties to the later one
    e = np.eye(3)[k]
    n = e - (e @ d) * d
    n /= np.linalg.norm(n)
    return SectionPlane.from_point_normal(point, n)


def cut_tets(points: np.ndarray, tets: np.ndarray, plane: SectionPlane
             ) -> tuple[np.ndarray, np.ndarray]:
    """Cut tetrahedra by ``plane``.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        tets: Corner tetrahedra ``shape=(m, 4)``.
        plane: The cutting plane.

    Returns:
        polys: ``(c, 4, 2)`` in-plane coordinates ``(x . u, x . v)`` [m] of the vertices
            of each cut polygon (a triangle repeats its last vertex); for the plane z = c
            these are (x, y).
        cut: ``(c,)`` indices of the cut tetrahedra.
    """
    s = (points - plane.point) @ plane.normal  # signed distance of every node (n,)
    z = s[tets]  # (m, 4)
    cut = np.flatnonzero((z.min(axis=1) < 0) & (z.max(axis=1) > 0))
    if cut.size == 0:
        return np.zeros((0, 4, 2)), cut
    uv = np.column_stack([points @ plane.u, points @ plane.v])
    edges = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    t = tets[cut]
    pa, pb = uv[t[:, edges[:, 0]]], uv[t[:, edges[:, 1]]]  # (c, 6, 2)
    za, zb = z[cut][:, edges[:, 0]], z[cut][:, edges[:, 1]]
    crosses = (za * zb) < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(crosses, za / (za - zb), 0.0)
    q = pa + f[..., None] * (pb - pa)  # (c, 6, 2)
    cnt = crosses.sum(axis=1, keepdims=True)
    centre = (q * crosses[..., None]).sum(axis=1) / cnt
    ang = np.arctan2(q[..., 1] - centre[:, None, 1], q[..., 0] - centre[:, None, 0])
    ang = np.where(crosses, ang, np.inf)
    order = np.argsort(ang, axis=1)[:, :4]
    poly = np.take_along_axis(q, order[..., None], axis=1)
    tri = cnt[:, 0] == 3
    poly[tri, 3] = poly[tri, 2]
    return poly, cut
