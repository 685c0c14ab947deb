"""Collision detection (paper section 3.1): which source nodes are inside the target?

Three stages, each shrinking the work of the next:

1. Pre-selection: nodes outside the target's bounding box (inflated by ``margin``) cannot
   collide and are dropped.
2. Broad phase: for each remaining node, the target tets whose centroid lies within the
   largest centroid-to-corner radius (a KD-tree range query, exact), then those whose
   axis-aligned box contains the node. Only tets near the candidates' bounding box are
   ever touched, so the cost grows with the number of candidates, not nodes x elements.
3. Narrow phase: the volume criterion, eq. (11).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.contact.geometry import DEFAULT_RTOL, volume_criterion_inside
from tetcontact.contact.project import project_to_surface
from tetcontact.contact.search import ball_pairs
from tetcontact.contact.surface import ContactSurface

__all__ = ["Collisions", "find_collision_nodes", "penetration_depth"]


@dataclass(frozen=True)
class Collisions:
    """Collision nodes and the target tet each one is inside.

    Attributes:
        index: Indices into the queried ``x`` of the nodes inside the target,
            ``shape=(c,)`` int64, ascending.
        tet: A target tet containing each of them (eq. 11), ``shape=(c,)`` int64. Where
            several tets contain a node (on a shared face, edge or vertex, or within the
            tolerance of eq. 11), the first of them in the KD-tree's order of the broad
            phase: deterministic for given meshes, but neither the nearest centroid nor
            the lowest index.
        n_candidates: Nodes left after the bounding-box pre-selection.
        n_tested: (node, tet) pairs evaluated with eq. (11).

    Unpacks as ``nodes, tets = collisions`` (docs/architecture.md contract).
    """

    index: np.ndarray
    tet: np.ndarray
    n_candidates: int
    n_tested: int

    def __iter__(self):
        return iter((self.index, self.tet))


def find_collision_nodes(
    target: ContactSurface,
    x: np.ndarray,
    candidates: np.ndarray | None = None,
    margin: float = 0.0,
    layer_only: bool = False,
    rtol: float = DEFAULT_RTOL,
) -> Collisions:
    """Source nodes inside the target, by eq. (11), exactly as a brute-force test would.

    Args:
        target: The surface (the rigid target, or a body's current surface).
        x: Trial positions of source (surface) nodes [m] ``shape=(k, 3)``.
        candidates: Optional indices into ``x`` restricting the test (e.g. the nodes of
            the potential-contact surface); default all of ``x``.
        margin: Inflation of the target's bounding box in the pre-selection [m]. The
            result does not depend on it (the narrow phase is exact); a positive margin
            only keeps more candidates.
        layer_only: Test only the surface-layer tets (tets with a boundary node): reports
            exactly the nodes inside some layer tet. A node that entered the target by
            less than the layer thickness normally is in one (paper section 3.2), but a
            mesh can have non-layer tets closer to the surface than that; the default
            tests every tet.
        rtol: Relative tolerance of eq. (11), see ``geometry.DEFAULT_RTOL``.

    Returns:
        :class:`Collisions`.
    """
    x = np.asarray(x, dtype=np.float64)
    if candidates is None:
        cand = np.arange(x.shape[0], dtype=np.int64)
    else:
        cand = np.asarray(candidates, dtype=np.int64).ravel()
    if layer_only:
        tree, radius, tet_ids = target.layer_tree, target.layer_radius, target.layer_tets
    else:
        tree, radius, tet_ids = target.tet_tree, target.tet_radius, None
    # Eq. (11) with rtol accepts points up to ~rtol * h / 2 outside a tet: widen every
    # geometric filter by that much so that no accepted pair is filtered out earlier.
    slack = 4.0 * rtol * target.tet_radius + 1e-12 * target.tet_radius

    p = x[cand]
    lo = target.bbox[0] - (margin + slack)
    hi = target.bbox[1] + (margin + slack)
    keep = np.all((p >= lo) & (p <= hi), axis=1)
    cand, p = cand[keep], p[keep]
    n_candidates = int(cand.size)
    empty = np.empty(0, np.int64)
    if n_candidates == 0:
        return Collisions(empty, empty, 0, 0)

    qi, ti = ball_pairs(tree, p, radius * (1.0 + 1e-9) + slack)
    if tet_ids is not None:
        ti = tet_ids[ti]
    # Tet bounding boxes: a cheap, exact filter before the volume test.
    pq = p[qi]
    in_box = np.all(
        (pq >= target.tet_lower[ti] - slack) & (pq <= target.tet_upper[ti] + slack), axis=1
    )
    qi, ti, pq = qi[in_box], ti[in_box], pq[in_box]
    n_tested = int(qi.size)
    inside = volume_criterion_inside(pq, target.points[target.tets[ti]], rtol)
    qi, ti = qi[inside], ti[inside]
    # Pairs are grouped by node (in the KD-tree's order within a node): keep the first hit.
    first = np.unique(qi, return_index=True)[1]
    return Collisions(cand[qi[first]], ti[first], n_candidates, n_tested)


def penetration_depth(
    target: ContactSurface, x: np.ndarray, rtol: float = DEFAULT_RTOL
) -> np.ndarray:
    """Depth of each point below the target surface [m] ``shape=(k,)``, ``>= 0``.

    Inside-ness is eq. (11) (the same test as :func:`find_collision_nodes`); the depth of
    an inside point is its exact distance to the nearest boundary triangle, and 0 for
    points outside.
    """
    x = np.asarray(x, dtype=np.float64)
    depth = np.zeros(x.shape[0])
    hits = find_collision_nodes(target, x, rtol=rtol)
    if hits.index.size:
        proj = project_to_surface(target, x[hits.index])
        d = np.sqrt(((x[hits.index] - proj.points) ** 2).sum(axis=1))
        depth[hits.index] = d
    return depth
