"""Bodies that interpenetrate at t = 0 are refused before the first step (one
:class:`InputError` line naming the node, edge or element that shows it)."""

from __future__ import annotations

import numpy as np

from tetcontact.errors import InputError
from tetcontact.scenario import Scenario
from tetcontact.stepping.common import SourceBody, mean_edge_length
from tetcontact.stepping.target_notes import BodyWords

__all__ = ["boundary_edges", "check_initial_overlap"]


def check_initial_overlap(scenario: Scenario, source: SourceBody, target) -> None:
    """Refuse bodies that interpenetrate at t = 0, in either direction.

    Source surface nodes inside the target's tets, then target surface nodes inside the
    source's tets (a target wholly inside the source has no source node inside it); both
    with eq. (11) and the depth below the other body's faceted surface. The messages name
    the bodies as ``BodyWords`` does (a [[bodies]] run: by their names).
    """
    from tetcontact.contact.detect import penetration_depth
    from tetcontact.contact.rays import segments_through
    from tetcontact.contact.target import RigidTarget

    tol = 1e-6 * min(source.h, mean_edge_length(target.points, target.tets))
    name = scenario.path.name
    keys = {"source": scenario.body("deformable").key, "target": scenario.body("rigid").key}
    words = BodyWords.of(scenario)
    surf = source.surface_nodes
    depth = penetration_depth(target, source.mesh.points[surf])
    if depth.size and depth.max() > tol:
        i = int(np.argmax(depth))
        p = source.mesh.points[surf[i]]
        raise InputError(
            f"the bodies already interpenetrate at t = 0: "
            f"{words.part('source', f'node {int(surf[i])}')} at "
            f"({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m is {depth[i] * 1e3:.4g} mm inside "
            f"{words.the('target')}, {int((depth > tol).sum())} node(s) in all "
            f"({name}, {keys['source']}.mesh)")
    lo, hi = source.mesh.points.min(axis=0), source.mesh.points.max(axis=0)
    if np.any(target.bbox[0] > hi + tol) or np.any(target.bbox[1] < lo - tol):
        return  # the bounding boxes are apart
    tnodes = target.boundary_nodes
    source_body = RigidTarget(source.mesh)
    depth = penetration_depth(source_body, target.points[tnodes])
    if depth.size and depth.max() > tol:
        i = int(np.argmax(depth))
        p = target.points[tnodes[i]]
        raise InputError(
            f"the bodies already interpenetrate at t = 0: "
            f"{words.part('target', f'node {int(tnodes[i])}')} at "
            f"({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m is {depth[i] * 1e3:.4g} mm inside "
            f"{words.the('source')}, {int((depth > tol).sum())} node(s) in all "
            f"({name}, {keys['target']}.mesh)")
    # No node of either body inside the other, yet the bodies may cross: a thin target
    # (or thin part of the source) whose faces cut the other body between its nodes.
    # A boundary edge of one body that passes through the other shows it.
    for body, other, what, key in ((source_body, target, "source", f"{keys['source']}.mesh"),
                                   (target, source_body, "target", f"{keys['target']}.mesh")):
        edges = boundary_edges(body.triangles)
        through = segments_through(other, body.points[edges[:, 0]], body.points[edges[:, 1]])
        if through.any():
            i = int(np.flatnonzero(through)[0])
            a, b = body.points[edges[i, 0]], body.points[edges[i, 1]]
            inside = "target" if what == "source" else "source"
            raise InputError(
                f"the bodies already interpenetrate at t = 0: the "
                f"{words.part(what, 'surface edge')} from "
                f"node {int(edges[i, 0])} ({a[0]:.4g}, {a[1]:.4g}, {a[2]:.4g}) to node "
                f"{int(edges[i, 1])} ({b[0]:.4g}, {b[1]:.4g}, {b[2]:.4g}) m passes through "
                f"{words.the(inside)}, {int(through.sum())} edge(s) in all ({name}, {key})")
    # Bodies that coincide (the same box twice) have every node and edge on the other's
    # surface: the centroid of a tet of one inside the other shows it.
    for body, other, what, key in ((source_body, target, "source", f"{keys['source']}.mesh"),
                                   (target, source_body, "target", f"{keys['target']}.mesh")):
        centroids = body.points[body.tets[:, :4]].mean(axis=1)
        depth = penetration_depth(other, centroids)
        if depth.size and depth.max() > tol:
            i = int(np.argmax(depth))
            c = centroids[i]
            inside = "target" if what == "source" else "source"
            raise InputError(
                f"the bodies already interpenetrate at t = 0: the centroid of "
                f"{words.part(what, f'element {i}')} at ({c[0]:.4g}, {c[1]:.4g}, "
                f"{c[2]:.4g}) m is {depth[i] * 1e3:.4g} mm "
                f"inside {words.the(inside)}, {int((depth > tol).sum())} element(s) in all "
                f"({name}, {key})")


def boundary_edges(triangles: np.ndarray) -> np.ndarray:
    """The distinct edges ``shape=(e, 2)`` of boundary triangles."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)
