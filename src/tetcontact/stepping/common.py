"""What every step loop shares: the source body, step results, timers, checks."""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tetcontact.contact.geometry import segments_reach_box
from tetcontact.contact.rays import segments_across, thickness_up_to
from tetcontact.errors import RunFailure
from tetcontact.fem.total_lagrangian import InvertedIterate
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.mesh.checks import tet_volumes
from tetcontact.mesh.chunks import element_chunks
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.stepping.certificate import StepCertificate

__all__ = [
    "mean_edge_length",
    "project_displaced",
    "to_world",
    "SourceBody",
    "StepResult",
    "Timers",
    "contact_area",
    "check_inversion",
    "MAX_SUBSTEPS",
    "MAX_MOTION_PER_SIZE",
    "count_substeps",
    "ContactFreeMotion",
    "check_projection_side",
    "check_passed_through",
    "project_nodes",
    "collided_nodes",
    "own_cells",
    "own_max_strain",
    "raise_inverted_anywhere",
]

#: Most sub-steps one step may be split into by the step-size rule; a step that would need
#: more is refused (``RunFailure``) with the numbers, before any of its work is done.
MAX_SUBSTEPS = 10_000
#: Largest motion of one step, in sizes of the source (its bounding-box diagonal): beyond
#: it the coordinates keep too few digits for the element geometry (and products of
#: coordinates overflow near 1e154 m).
MAX_MOTION_PER_SIZE = 1e8


class Timers:
    """Accumulated wall time per phase [s] (mesh, pattern, assembly, detection, projection,
    solve, output).

    Phases may nest; the time of a nested phase counts for it alone and is left out of
    the enclosing one, so every second is counted once.
    """

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self._nested: list[float] = []  # time of the phases nested in each open phase

    @contextmanager
    def phase(self, name: str):
        t0 = time.perf_counter()
        self._nested.append(0.0)
        try:
            yield
        finally:
            elapsed = time.perf_counter() - t0
            self.seconds[name] += elapsed - self._nested.pop()
            if self._nested:
                self._nested[-1] += elapsed

    def as_dict(self) -> dict[str, float]:
        return {k: round(v, 6) for k, v in sorted(self.seconds.items())}


@dataclass
class SourceBody:
    """The deformable source: its reference mesh and what the loops need of its boundary.

    Attributes:
        mesh: Reference (initial) mesh.
        surface_nodes: Boundary node indices (corner and mid-edge) ``shape=(s,)``.
        surface_tris: Corner triangles of the boundary ``shape=(k, 3)`` (for areas).
        h: Mean edge length of the source mesh [m] (the element size).
    """

    mesh: TetMesh
    surface_nodes: np.ndarray = field(init=False)
    surface_tris: np.ndarray = field(init=False)
    h: float = field(init=False)

    def __post_init__(self) -> None:
        b = compute_boundary(self.mesh)
        self.surface_nodes = b.nodes
        self.surface_tris = b.faces[:, :3]
        self.h = mean_edge_length(self.mesh.points, self.mesh.cells)


def mean_edge_length(points: np.ndarray, cells: np.ndarray) -> float:
    """Mean corner-edge length [m] of tetrahedra ``cells (m, 4|10)``: the element size."""
    c = cells[:, :4]
    e = np.empty((c.shape[0], 6))
    for ch in element_chunks(c.shape[0]):
        cc = c[ch]
        e[ch] = np.linalg.norm(points[cc[:, [1, 2, 0, 3, 3, 3]]]
                               - points[cc[:, [0, 1, 2, 0, 1, 2]]], axis=2)
    return float(e.mean())


@dataclass
class StepResult:
    """State after one completed step (layouts: nodes (n, ...), cells (m, ...))."""

    step: int
    time: float  # [s]
    points: np.ndarray  # current coordinates (n, 3) [m]
    displacement: np.ndarray  # total from the initial configuration (n, 3) [m]
    contact: np.ndarray  # (n,) bool
    contact_force: np.ndarray  # force from the target on each node (n, 3) [N]
    von_mises: np.ndarray  # (m,) [Pa]
    force: np.ndarray  # total contact force on the source (3,) [N]
    max_penetration: float  # [m]
    contact_area: float  # [m^2]
    solve_seconds: float
    substeps: int = 1
    iterations: int = 1
    # source surface nodes that are not contact candidates (their prescribed motion wins):
    # the deepest of them inside the target [m] and how many are deeper than the tolerance
    driven_penetration: float = 0.0
    driven_penetrating: int = 0
    extra_point_data: dict[str, np.ndarray] = field(default_factory=dict)
    # cell fields beyond von_mises (finite strain: J, log_strain), written to the VTU
    extra_cell_data: dict[str, np.ndarray] = field(default_factory=dict)
    # the cells von_mises and extra_cell_data are of: a distributed run's own cells
    # (ElementShare.elements, (m_r,)); None: every cell of the mesh
    cells: np.ndarray | None = None
    # largest strain of the step [-] (finite strain: |ln| of the principal stretches;
    # None: the run computes the small-strain principal strain, stepping/strain.py)
    max_strain: float | None = None
    # load-step control of the step (finite strain: Newton iterations per sub-step,
    # cut-backs), kept in summary.json's step_control; None for the other steppers
    step_control: dict | None = None
    # the step's certificate (stepping/certificate.py): the worst over its sub-steps
    certificate: StepCertificate | None = None
    # a moving or load-controlled rigid body after the step
    # (stepping/rigid_body.RigidBodyStep; None: the target is held fixed)
    rigid: Any = None

    @property
    def contact_nodes(self) -> int:
        return int(self.contact.sum())


def contact_area(points: np.ndarray, tris: np.ndarray, contact: np.ndarray) -> float:
    """Area [m^2] of the surface triangles ``tris (k, 3)`` whose corners are all in contact."""
    full = contact[tris].all(axis=1)
    if not full.any():
        return 0.0
    t = tris[full]
    a, b, c = points[t[:, 0]], points[t[:, 1]], points[t[:, 2]]
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def check_inversion(points: np.ndarray, cells: np.ndarray, step: int, share=None) -> None:
    """Raise :class:`RunFailure` naming the first source tetrahedron with volume <= 0.

    ``share`` (a distributed run's ``solve.distributed.ElementShare``): each rank checks
    its own elements; the count is summed over the ranks, the first element and its
    volume taken from the rank that holds it, so every rank raises the same line (one
    sum per check; two more only when an element is inverted)."""
    if share is None:
        v = tet_volumes(points, cells[:, :4])
        bad = np.flatnonzero(v <= 0.0)
        if not bad.size:
            return
        e, count, vol = int(bad[0]), int(bad.size), float(v[bad[0]])
    else:
        v = tet_volumes(points, cells[share.elements, :4])
        bad = np.flatnonzero(v <= 0.0)
        count = int(round(float(share.sum(np.array([float(bad.size)]))[0])))
        if not count:
            return
        mine = int(share.elements[bad[0]]) if bad.size else cells.shape[0]
        e = -int(share.max(-mine))  # the smallest over the ranks
        vol = float(share.sum(np.array([v[bad[0]] if mine == e else 0.0]))[0])
    raise RunFailure(f"source element {e} inverted at step {step} (volume {vol:.3g} m^3, "
                     f"{count} element(s) with volume <= 0); the step size or the "
                     "imposed motion is too large for this mesh")


def count_substeps(start: np.ndarray, motion: np.ndarray, target, use_layer: bool,
                   step: int) -> int:
    """Sub-steps of one step by the step-size rule (docs/method.md).

    No source node that can reach the target may move, per sub-step, more than half the
    target's thickness (``RigidTarget.thickness_up_to``: a node that moves less cannot cross
    the target nor end nearer its far side) and, with ``use_layer`` (the paper's rule), more
    than the target's layer thickness. Only nodes whose straight path
    ``start -> start + motion`` meets the target's bounding box (inflated by 1e-3 of the
    layer thickness) count: a source that moves away from the target, or stays clear of
    it, needs no sub-steps however large the step.

    Args:
        start: Node positions at the start of the step [m] ``shape=(k, 3)``.
        motion: Their motion in the trial step [m] ``shape=(k, 3)``.
        target: The :class:`~tetcontact.contact.target.RigidTarget`.
        use_layer: Also bound the motion by the layer thickness.
        step: The step number, for the message.

    Raises:
        RunFailure: more than :data:`MAX_SUBSTEPS` sub-steps would be needed, or a node
            would move more than :data:`MAX_MOTION_PER_SIZE` times the source's size.
    """
    m = np.asarray(motion, dtype=np.float64)
    move_all = np.hypot(np.hypot(m[:, 0], m[:, 1]), m[:, 2])  # no overflow
    size = float(np.linalg.norm(np.ptp(start, axis=0))) if len(start) else 0.0
    if move_all.size and not move_all.max() <= MAX_MOTION_PER_SIZE * size:
        raise RunFailure(
            f"step {step} moves the source by {move_all.max():.4g} m, more than "
            f"{MAX_MOTION_PER_SIZE:.0e} times its size ({size:.4g} m): its coordinates would "
            "lose their precision; use a smaller run.dt or a slower motion")
    margin = 1e-3 * target.layer_thickness
    reach = segments_reach_box(start, start + motion, target.bbox[0] - margin,
                               target.bbox[1] + margin)
    if not reach.any():
        return 1
    move = float(move_all[reach].max())
    # half the thickness, known exactly where it can bind (below 2 move, and below twice
    # the layer thickness under the paper's rule), else at least the bound that does
    need = min(2.0 * move, 2.0 * target.layer_thickness) if use_layer else 2.0 * move
    # strictly below half (at exactly half both sides are equally close); a thickness
    # of at least ``need`` cannot bind
    thick = thickness_up_to(target, need)
    allowed = 0.5 * (1.0 - 1e-6) * thick if thick < need else np.inf
    what = "half the target's thickness"
    if use_layer and target.layer_thickness <= allowed:
        allowed, what = target.layer_thickness, "the target's layer thickness"
    ratio = move / allowed * (1 - 1e-12)
    if not ratio <= MAX_SUBSTEPS:  # also nan
        raise RunFailure(
            f"step {step} would need {ratio:.4g} sub-steps (step-size rule: the largest "
            f"nodal motion of its trial step, {move:.4g} m, against {what}, {allowed:.4g} m); "
            f"at most {MAX_SUBSTEPS} are allowed; use a smaller run.dt or a slower motion")
    return max(1, math.ceil(ratio))


class ContactFreeMotion:
    """The contact-free motion of a body's prescribed increments, the trial of the
    step-size rule (``count_substeps``): K w = 0 on the free DOFs with the driven DOFs at
    their increment from ``t0`` to ``t1``. K does not change in a run, so the motion is
    linear in the increment: one solve per motion pattern (the constant velocities, and
    each velocity table on the DOFs it drives), made at the first call, and every step's
    motion their combination (the same sub-step count as a solve of each increment but
    at an exact tie of the rule's ratio).

    Args:
        driven: The body's prescribed motion (``model.body.Driven``; kept: a new one
            needs a new instance).
        solve: ``solve(vals) -> (n, 3)`` [m]: the contact-free displacement with the
            driven DOFs at ``vals`` [m] ``(d,)``.
    """

    def __init__(self, driven: Any, solve: Callable[[np.ndarray], np.ndarray]) -> None:
        self.driven = driven
        self._solve = solve
        self._velocity: np.ndarray | None = None
        self._tables: list[np.ndarray] | None = None

    def per_time(self) -> np.ndarray:
        """The motion per unit time of the constant velocities ``(n, 3)`` [m/s]."""
        if self._velocity is None:
            self._velocity = self._solve(self.driven.velocity)
        return self._velocity

    def increment(self, t0: float, t1: float) -> np.ndarray:
        """The motion from ``t0`` to ``t1`` [s] ``(n, 3)`` [m]."""
        d = self.driven
        if not d.profiles:
            return (t1 - t0) * self.per_time()
        if self._tables is None:
            self._tables = [self._solve((d.profile == k).astype(np.float64))
                            for k in range(len(d.profiles))]
        motion = (t1 - t0) * self.per_time() if np.any(d.velocity) else 0.0
        for k, prof in enumerate(d.profiles):
            motion = motion + (prof.displacement(t1) - prof.displacement(t0)) * self._tables[k]
        return motion


def check_projection_side(start: np.ndarray, trial: np.ndarray, targets: np.ndarray,
                          target, step: int) -> None:
    """Refuse a step that would push collision nodes out through the target's far side.

    A node that entered the target is moved back against its motion; a move along its
    motion (``(target - trial) . (trial - start) > 0``) by more than a quarter of the
    target's thickness means the closest point lies on the far side: the node went
    through more than half of a thin target in one (sub-)step. The step-size rule keeps
    the motion below half the thickness, so this is a safety net.

    Args:
        start, trial, targets: Positions at the start of the step, trial positions and
            the positions they are moved to [m] ``shape=(k, 3)``.
        target: The :class:`~tetcontact.contact.target.RigidTarget` (its thickness).
        step: The step number, for the message.

    Raises:
        RunFailure: some node would be pushed through.
    """
    if len(trial) == 0:
        return
    push = targets - trial
    forward = np.einsum("ij,ij->i", push, trial - start) > 0.0
    if not forward.any():
        return
    depth = np.sqrt((push ** 2).sum(axis=1))
    thickness = thickness_up_to(target, 4.0 * float(depth[forward].max()))
    bad = forward & (depth > 0.25 * thickness)
    if bad.any():
        raise RunFailure(
            f"step {step}: {int(bad.sum())} source node(s) would be pushed out through the "
            f"far side of the target (up to {depth[bad].max():.3g} m): the step moves them "
            f"too far for the target's thickness ({thickness:.3g} m); use a smaller run.dt")


def check_passed_through(target, start: np.ndarray, end: np.ndarray, nodes: np.ndarray,
                         step: int, tol: float | None = None) -> None:
    """Refuse a step in which source nodes went through the target and out again.

    Such a node ends outside, so neither detection nor ``max_penetration`` sees it; the
    step-size rule prevents it where the target's thickness is measured, this catches
    the rest (e.g. a thin edge of the target). A path that only grazes the target (a
    node sliding off a flat punch past its rim cuts the rim's corner) is not through:
    :func:`tetcontact.contact.rays.segments_across`.

    Args:
        target: The :class:`~tetcontact.contact.target.RigidTarget`.
        start, end: Positions of ``nodes`` at the start and end of the step [m]
            ``shape=(k, 3)``.
        nodes: Their node numbers ``shape=(k,)``, for the message.
        step: The step number, for the message.
        tol: The stepper's penetration tolerance [m]: a path within it of the surface
            is on the surface (None: ``segments_across``'s default).

    Raises:
        RunFailure: some node passed through.
    """
    through = segments_across(target, start, end, tol)
    if through.any():
        i = int(np.flatnonzero(through)[0])
        raise RunFailure(
            f"step {step}: {int(through.sum())} source node(s) passed through the target "
            f"within one step and out again (node {int(nodes[i])}); use a smaller run.dt")


def project_displaced(share, target, X: np.ndarray, nodes: np.ndarray, u: np.ndarray,
                      pl, timers, exact: np.ndarray | None = None,
                      beyond: float | None = None) -> Any:
    """:func:`project_nodes` of ``nodes`` at ``X[nodes]`` (``X (n, 3)`` [m]) displaced by
    ``u`` (``(3 n,)`` [m]), in the frame of a rigid target at placement ``pl`` (None: a
    fixed target; the gaps are the same in either frame), timed as "projection".
    ``exact``, ``beyond``: a contact search's projection (``project_nodes``)."""
    with timers.phase("projection"):
        x = X[nodes] + u.reshape(-1, 3)[nodes]
        if pl is not None:
            x = pl.to_body(x)
        return project_nodes(share, target, nodes, x, exact, beyond)


def to_world(pl, p: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points [m] and normals ``(k, 3)`` kept in a rigid target's frame, at its
    placement ``pl`` (None, a fixed target: the arrays themselves)."""
    if pl is None:
        return p, normal
    return pl.to_world(p), pl.rotate(normal)


def project_nodes(share, target, nodes: np.ndarray, x: np.ndarray,
                  exact: np.ndarray | None = None, beyond: float | None = None):
    """Closest points of the source ``nodes`` at positions ``x (k, 3)`` [m] on the rigid
    ``target`` (``contact.project.project_to_surface``'s ``Projection``).

    With ``beyond`` [m] (a contact search: it adds only nodes inside or within ``beyond``
    of the target and reads the closest points and normals of those and of ``exact``,
    ``(k,)`` bool, its active nodes), the other nodes certainly farther out get a lower
    bound of their distance instead (``contact.project.project_near``): the same
    decisions, and the far side of a body is not projected at every solve.

    ``share`` (a distributed run's ``solve.distributed.ElementShare``; None: serial):
    each rank projects only the nodes it owns (``share.node_part``) against its copy
    of the target's search structures, and the results are summed across the ranks
    (every node has exactly one owner, so the sum adds zeros to one rank's values: the
    same numbers as a serial projection). Every rank gets every node's projection, so
    the active-set decisions taken from it are the same on every rank.
    """
    from tetcontact.contact.project import Projection, project_near, project_to_surface

    def project(m):
        if beyond is None:
            return project_to_surface(target, x if m is None else x[m])
        if m is None:
            return project_near(target, x, exact, beyond)
        return project_near(target, x[m], None if exact is None else exact[m], beyond)

    x = np.asarray(x, dtype=np.float64)
    if share is None:
        return project(None)
    mine = share.node_part[nodes] == share.rank
    pr = project(mine)
    packed = np.zeros((len(nodes), 11))
    packed[mine] = np.column_stack([pr.points, pr.normals, pr.signed_distance,
                                    pr.triangle.astype(np.float64), pr.weights])
    packed = share.sum(packed)
    return Projection(packed[:, 0:3], packed[:, 3:6], packed[:, 6],
                      packed[:, 7].astype(np.int64), packed[:, 8:11])


def collided_nodes(share, target, nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Which of ``nodes`` at positions ``x (k, 3)`` [m] are inside the target (eq. 11,
    ``contact.detect.find_collision_nodes``): indices into ``nodes`` (as that function
    orders them; sorted in a distributed run).

    ``share`` (distributed run): each rank tests its own nodes; the hits are summed
    across the ranks, so every rank has the same set. None: serial.
    """
    from tetcontact.contact.detect import find_collision_nodes

    if share is None:
        return find_collision_nodes(target, x).index
    mine = np.flatnonzero(share.node_part[nodes] == share.rank)
    hit = np.zeros(len(nodes))
    hit[mine[find_collision_nodes(target, np.asarray(x)[mine]).index]] = 1.0
    return np.flatnonzero(share.sum(hit) > 0.5)


def own_cells(share, cells: np.ndarray) -> np.ndarray:
    """The cells a rank computes per-cell values of: its own (``share``, a distributed
    run's ``solve.distributed.ElementShare``), or every cell (``share`` None)."""
    return cells if share is None else cells[share.elements]


def own_max_strain(share, points_ref: np.ndarray, cells: np.ndarray,
                   displacement: np.ndarray) -> float | None:
    """A distributed run's largest principal strain [-] (``stepping.strain``): each rank
    over its own cells, the largest over the ranks (the same value as over every cell);
    None serially (the run measures it over every cell)."""
    if share is None:
        return None
    from tetcontact.stepping.strain import max_principal_strain

    return share.max(max_principal_strain(points_ref, own_cells(share, cells), displacement))


def raise_inverted_anywhere(share, exc: InvertedIterate | None) -> None:
    """A distributed run (``share``, a ``solve.distributed.ElementShare``): raise on every
    rank when some rank's cells have det F <= 0 (``exc`` this rank's, its element in the
    body's numbering, or None), as one InvertedIterate: the points counted over the
    ranks, the smallest det F and the smallest element (the same on every rank, so that
    every rank's line search halves alike); collective."""
    count = int(share.sum(np.array([0.0 if exc is None else exc.count]))[0])
    if count == 0:
        return
    min_j = -share.max(-exc.min_J if exc is not None else -np.inf)
    element = -share.max(-exc.element if exc is not None else -np.inf)
    raise InvertedIterate(int(element), count, min_j)
