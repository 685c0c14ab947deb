"""Point data every VTU carries, whatever the formulation: gap and contact pressure.

``gap`` [m] ``(n,)``: on every source surface node (corner and mid-edge) the signed
distance of its position to the target's faceted surface (exact closest point on the
boundary triangles, :func:`~tetcontact.contact.project.project_to_surface`), negative
inside the target; NaN on interior nodes, where a gap has no meaning. A formulation that
computes its own gap (``frictionless``: the same projection) keeps it.

``contact_pressure`` [Pa] ``(n,)``: the normal component of the contact force of each
contact node, along the target's outward normal at its closest point, over its
tributary area (:func:`~tetcontact.fem.surface.nodal_pressure`); zero off
contact. Tet10: the corners of a quadratic face have no tributary area, so mid-edge nodes
carry the pressure and each corner shows the mean of its edges' mid-edge nodes (the
corners' own consistent forces are not in the pressure; the total force is in
``history.csv``). In formulation ``paper`` a collision node is pinned in all three components
within a step, so its force has a tangential part too (not in the pressure), and the
accumulated reaction of a node may turn negative (the scheme does not release nodes):
that node shows a negative pressure.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tetcontact.contact.project import project_to_surface
from tetcontact.contact.target import RigidTarget

__all__ = ["SurfaceFields", "surface_fields", "closest_distance"]


class SurfaceFields(NamedTuple):
    """Output point data and the closest approach of one state.

    Attributes:
        gap: Signed distance to the target surface [m] ``shape=(n,)``, NaN off the surface.
        contact_pressure: [Pa] ``shape=(n,)``.
        closest_distance: Smallest gap over the surface nodes [m] (negative: inside).
        contact_normal: Mean outward target normal at the contact nodes ``shape=(3,)``
            (zeros without contact).
    """

    gap: np.ndarray
    contact_pressure: np.ndarray
    closest_distance: float
    contact_normal: np.ndarray


def closest_distance(gap: np.ndarray, surface_nodes: np.ndarray) -> float:
    """Smallest gap [m] over ``surface_nodes`` (inf when there are none)."""
    g = gap[surface_nodes]
    return float(g.min()) if g.size else float("inf")


def surface_fields(target: RigidTarget, points: np.ndarray, surface_nodes: np.ndarray,
                   faces: np.ndarray, contact: np.ndarray, contact_force: np.ndarray,
                   extra: dict[str, np.ndarray] | None = None) -> SurfaceFields:
    """Gap and contact pressure of a source state.

    Args:
        target: The rigid target.
        points: Current source coordinates [m] ``shape=(n, 3)``.
        surface_nodes: Source boundary nodes ``shape=(s,)``.
        faces: Source boundary faces ``shape=(k, 3)`` or ``(k, 6)`` (tributary areas).
        contact: Contact nodes ``shape=(n,)`` bool.
        contact_force: Force of the target on each node [N] ``shape=(n, 3)``.
        extra: The stepper's own point data; its ``gap`` and ``contact_pressure`` are
            kept when present.
    """
    from tetcontact.fem.surface import nodal_pressure, tributary_areas

    extra = extra or {}
    n = len(points)
    c = np.flatnonzero(contact)
    normals = np.zeros((n, 3))
    if "gap" in extra:
        gap = np.asarray(extra["gap"], dtype=float)
        if c.size:
            normals[c] = project_to_surface(target, points[c]).normals
    else:
        proj = project_to_surface(target, points[surface_nodes])
        gap = np.full(n, np.nan)
        gap[surface_nodes] = proj.signed_distance
        normals[surface_nodes] = proj.normals
    if "contact_pressure" in extra:
        pressure = np.asarray(extra["contact_pressure"], dtype=float)
    elif c.size:
        fn = np.einsum("ij,ij->i", contact_force, normals)
        areas = tributary_areas(points, faces, normals)
        pressure = nodal_pressure(np.where(contact, fn, 0.0), areas, faces)
    else:
        pressure = np.zeros(n)
    mean_n = normals[c].sum(axis=0) if c.size else np.zeros(3)
    norm = float(np.linalg.norm(mean_n))
    return SurfaceFields(gap, pressure, closest_distance(gap, surface_nodes),
                         mean_n / norm if norm > 0 else np.zeros(3))
