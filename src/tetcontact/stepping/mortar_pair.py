"""One contact pair of a dual mortar problem: its surfaces, tolerances and state, the
usable multiplier nodes, the weighted gaps and the check that its bodies do not
interpenetrate at t = 0 (``stepping/mortar.py``'s module text has the method).

Every pair has its own integrals, active set, multipliers, gaps and tolerance
``pen_tol`` (1e-6 of the smaller mean edge length of its two bodies). Multiplier nodes
whose overlap weight d_j is not positive enough (``d_j <= D_MIN`` of the mean, a sliver
of the overlap at the edge of the master) and slave nodes with a driven DOF are never
active.
"""

from __future__ import annotations

import numpy as np

from tetcontact.contact.mortar import MortarCoupling
from tetcontact.elements import element_for_faces
from tetcontact.errors import InputError
from tetcontact.mesh.boundary import boundary_faces
from tetcontact.model import DEFORMABLE, Problem
from tetcontact.stepping.common import mean_edge_length

__all__ = ["D_MIN", "MortarPair"]

#: multiplier nodes with d_j below this fraction of the mean d are never active
D_MIN = 1e-3


class MortarPair:
    """One contact pair inside the mortar stepper: its surfaces, tolerances and state.

    Args:
        problem: The stepper's problem.
        slave, master: Body names (the slave deformable).
        speed: The largest speed of a driven DOF [m/s] (the search distance's motion
            bound; a rigid body's own: ``Body.max_speed``).
        dt: Step [s].
        held: Names of the deformable bodies whose driven DOFs leave a rigid-body motion
            free (held by contact only, ``stepping/mortar.py``).
    """

    def __init__(self, problem: Problem, slave: str, master: str, speed: float,
                 dt: float, held: set[str]):
        self.sb, self.mb = problem.body(slave), problem.body(master)
        if self.sb.kind != DEFORMABLE:
            raise InputError(f"mortar slave body {slave!r} must be deformable")
        if slave == master:
            raise InputError(f"mortar pair of body {slave!r} with itself")
        self.label = f"{slave}-{master}"
        # faces: the whole boundary of each body (the search keeps the near ones)
        self.fs = np.asarray(boundary_faces(self.sb.mesh), dtype=np.int64)
        self.fm = np.asarray(boundary_faces(self.mb.mesh), dtype=np.int64)
        self.slave_facet = element_for_faces(self.fs)  # its edges, its mid-edge nodes
        ns = self.sb.mesh.n_points
        counts = np.zeros(ns, np.int64)
        if self.sb.driven is not None:
            np.add.at(counts, self.sb.driven.dofs // 3, 1)
        self.eligible = counts == 0  # slave nodes that may carry a multiplier
        # slave facets that may touch: none of their nodes has a driven DOF
        self.fs = self.fs[self.eligible[self.fs].all(axis=1)]
        self.h = min(mean_edge_length(self.sb.mesh.points, self.sb.mesh.cells[:, :4]),
                     mean_edge_length(self.mb.mesh.points, self.mb.mesh.cells[:, :4]))
        self.pen_tol = 1e-6 * self.h
        vmax = max(speed, self.mb.max_speed, self.sb.max_speed)
        self.search = 2.0 * self.h + 2.0 * vmax * dt
        # a body held by contact only starts each step with the pair's touching nodes
        # active (else the first solve of a step is singular)
        self.held = slave in held or master in held
        self.active = np.zeros(ns, dtype=bool)
        self.lam = np.zeros(ns)
        self.last_coupling: MortarCoupling | None = None  # of the last solve
        self.final_coupling: MortarCoupling | None = None  # at the final positions

    @property
    def n(self) -> int:
        """Slave nodes (the length of the pair's active set and multipliers)."""
        return self.sb.mesh.n_points

    def usable(self, c: MortarCoupling) -> np.ndarray:
        """Mask over ``c.nodes`` (this pair's integrals): eligible nodes with a sufficient
        overlap weight."""
        if not c.nodes.size:
            return np.zeros(0, dtype=bool)
        dmean = float(np.abs(c.d).mean())
        return self.eligible[c.nodes] & (c.d > D_MIN * dmean)

    def gaps(self, c: MortarCoupling, X: dict[str, np.ndarray]) -> np.ndarray:
        """The gaps ``g_j / d_j`` [m] over the slave nodes ``(n,)`` (inf where unusable)
        with the integrals ``c`` and the bodies' coordinates ``X`` by name."""
        g = np.full(self.n, np.inf)
        if c.nodes.size:
            usable = self.usable(c)
            gap = np.einsum("ij,ij->i", c.normals,
                            c.M @ X[self.mb.name] - c.D_full @ X[self.sb.name]) / c.d
            g[c.nodes[usable]] = gap[usable]
        return g

    def contact_area(self, xs: np.ndarray) -> float:
        """Area [m^2] of the slave facets whose corners are all active, at the slave's
        coordinates ``xs (n, 3)`` [m]."""
        tri = self.fs[:, :3]
        full = self.active[tri].all(axis=1)
        if not full.any():
            return 0.0
        q = xs[tri[full]]
        return float(0.5 * np.linalg.norm(np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]),
                                          axis=1).sum())

    def check_initial_gap(self, X: dict[str, np.ndarray]) -> None:
        """Refuse bodies that interpenetrate at t = 0 (coordinates ``X`` by name), in both
        directions: a slave surface node inside the master, or a master surface node
        inside the slave, by more than pen_tol (exact closest point on the other body's
        corner triangles). The weighted gaps are not used here: on curved surfaces that
        touch they are negative without any penetration (psi_j is negative near the far
        edges of j's facets, where a convex gap is largest)."""
        xs, xm = X[self.sb.name], X[self.mb.name]
        self._check_inside(np.unique(self.fs[:, :3]), xs, self.sb.name, self.mb, xm)
        # and the master nodes in the slave (a coarse slave facet can lie over a master
        # node that pokes into it while no slave node is inside the master)
        self._check_inside(np.unique(self.fm[:, :3]), xm, self.mb.name, self.sb, xs)

    def _check_inside(self, nodes: np.ndarray, x: np.ndarray, name: str, other,
                      x_other: np.ndarray) -> None:
        from tetcontact.contact.project import project_to_surface
        from tetcontact.contact.surface import ContactSurface
        from tetcontact.mesh.tetmesh import TetMesh

        if not nodes.size:
            return
        mesh = other.mesh if not np.any(x_other - other.mesh.points) else \
            TetMesh(x_other, other.mesh.cells)
        lo, hi = x_other.min(axis=0) - self.pen_tol, x_other.max(axis=0) + self.pen_tol
        near = nodes[np.all((x[nodes] >= lo) & (x[nodes] <= hi), axis=1)]
        if not near.size:
            return
        g = project_to_surface(ContactSurface(mesh, name=other.name), x[near]).signed_distance
        if g.min() < -self.pen_tol:
            k = int(np.argmin(g))
            raise InputError(
                f"bodies {self.sb.name!r} and {self.mb.name!r} interpenetrate at t = 0: "
                f"{int((g < -self.pen_tol).sum())} surface node(s) of {name!r} are "
                f"inside {other.name!r}, the deepest (node {int(near[k])}) by "
                f"{-g[k] * 1e3:.4g} mm; move the bodies apart")
