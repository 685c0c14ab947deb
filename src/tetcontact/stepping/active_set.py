"""The contact core, written once: the release/add decision of an active set with its
ping-pong guard and the loose/tight schedule of its solves, used by every formulation
that has an active set (node to surface and mortar); and, of the node-to-surface ones,
the contact body (a deformable body against a rigid target: its scales, candidates and
gaps), the re-projection of the active nodes and its acceptance test, the application of
a change and the nodal rotation that turns an active node's normal DOF into a Dirichlet
DOF.

The decision (:func:`decide_set`) on the entries of a contact set (the candidate nodes of
a node-to-surface body, or a mortar pair's multiplier nodes), lambda the normal
multiplier (pushing positive: a nodal reaction [N] or a mortar pressure [Pa]), g the
signed gap [m]:

    release = {i in A : lambda_i < -RELEASE_RATIO max |lambda|, i not frozen}
    add     = {i not in A : g_i < -pen_tol}

The ping-pong guard (:func:`guard_flips`): a node that changed state :data:`MAX_FLIPS`
times within a (sub-)step is frozen active for the rest of it; after the inner loop of a
friction fixed point, frozen nodes that pull are let go (:func:`unfreeze_pulling`). The
solve schedule (:class:`SolveSchedule`): loose solves (``rtol`` :data:`LOOSE_RTOL`) while
the search moves, then at the backend's own tolerance for the rest of it (once tight,
tight); each formulation says when it tightens.

Who uses what, and how they differ (each a parameter, never a copy):

- frictionless (``stepping/frictionless.py``) and Coulomb (``stepping/coulomb.py``),
  small strain: :func:`update_normal_set` (the decision with the frozen nodes, then the
  re-projection of the active nodes and the acceptance below) and
  :func:`apply_set_change` (the guard over the step); Coulomb's solves by a
  :class:`SolveSchedule` tightened after ``LOOSE_INNER`` loose solves of an outer
  iteration or once the slip bound nearly settled, and :func:`unfreeze_pulling` after
  each inner loop. Frictionless solves every time at the backend's tolerance.
- finite strain (``stepping/finite_strain.py``): :func:`decide_set` in each Newton
  iteration, the release tolerance from the last solve's reactions; no guard without
  friction (``frozen=None``); with friction (``stepping/finite_friction.py``) the guard
  over the sub-step (:func:`guard_flips`) and :func:`unfreeze_pulling` after each Newton
  loop. Its linear tolerance is Newton's forcing term, not this schedule.
- mortar (``stepping/mortar.py``): :func:`decide_set` per pair on its multiplier nodes
  (pressures, weighted gaps ``g_j / d_j``, the pair's ``pen_tol``) with the guard over
  the (sub-)step (:func:`guard_flips`, each pair its own flips and frozen nodes) and,
  once no node changes, :func:`unfreeze_pulling`: a frozen node that pulls is let go and
  the search goes on, so a set with a pulling node is never accepted; its solves by a
  :class:`SolveSchedule` (tight from the start with a direct backend) tightened at the
  first iteration whose set is unchanged.

A node-to-surface active node gets its new closest point p_i and normal n_i (curved
targets). The set is accepted when release and add are empty and the active nodes sit on
the surface: strictly (largest |g| over A, or the largest change of n_i . p_i, at most
pen_tol) or, on a faceted curved target where a node near a facet edge alternates
between two facet planes, after :data:`RELAXED_AFTER` solves of the (sub-)step when the
largest |g| over A is below 1e-4 h and no candidate penetrates (accepted and reported).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from tetcontact.contact.frames import tangent_basis
from tetcontact.errors import InputError, RunFailure
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.solve.hints import frames_matrix
from tetcontact.solve.rigid import RIGID_MODES, rigid_mode_rank
from tetcontact.stepping.certificate import CertificateTolerances
from tetcontact.stepping.common import Timers, check_projection_side, mean_edge_length

__all__ = ["LOOSE_RTOL", "MAX_FLIPS", "RELAXED_AFTER", "RELEASE_RATIO", "ContactBody",
           "NodeToSurface", "SetChange", "SetDecision", "SolveSchedule", "apply_set_change",
           "contact_body", "decide_set", "guard_flips", "normal_rotation",
           "release_tolerance", "rigid_motion_error", "surface_gaps", "unfreeze_pulling",
           "update_normal_set"]

# A node that changed state this many times within one step is frozen active (ping-pong).
# At 4 the guard fired in active-set iterations that converge on their own (the Hertz
# cases settle in 6-9 iterations without it) and changed the answer: pressing the tet10
# hemisphere to 1 mm in one step gave 560.8 N with 7 frozen nodes against 562.2 N
# through 0.25 and 0.5 mm; tet4 at nu = 0.49 kept a pulling node. At 8 it does not fire
# in the validation suite and both paths give 562.197 N.
MAX_FLIPS = 8
#: Solves of a (sub-)step after which the relaxed acceptance applies.
RELAXED_AFTER = 10
#: An active node pulls when its multiplier is below -this times the largest |lambda|
#: (relative: the multipliers' scale is the load's; round-off of a zero is not a pull).
RELEASE_RATIO = 1e-10
#: Relative tolerance of a loose solve (:class:`SolveSchedule`): at step 21 of the
#: two-balls mortar example successive solutions were 1.7e-6 m apart at it with the set
#: unchanged, far above pen_tol, so an accepted solution is always a tight one.
LOOSE_RTOL = 1e-6


def release_tolerance(lam: np.ndarray) -> float:
    """The multiplier below -this pulls: :data:`RELEASE_RATIO` of the largest |``lam``|
    (any shape; its unit)."""
    return RELEASE_RATIO * max(float(np.abs(lam).max()), 1e-300)


@dataclass(frozen=True)
class SetDecision:
    """The release/add decision of :func:`decide_set`.

    Attributes:
        release: Active entries that pull ``(c,)`` bool.
        add: Inactive entries that penetrate ``(c,)`` bool.
        release_tol: The multiplier below -this pulls (the unit of lambda).
    """

    release: np.ndarray
    add: np.ndarray
    release_tol: float


def decide_set(active: np.ndarray, lam: np.ndarray, gap: np.ndarray, pen_tol: float,
               frozen: np.ndarray | None = None, release_tol: float | None = None
               ) -> SetDecision:
    """The release/add rule of every active set (module text), on the entries of one
    contact set.

    Args:
        active: Whether each entry is active ``(c,)`` bool.
        lam: Its normal multiplier, pushing positive ``(c,)`` [N] or [Pa].
        gap: Its signed gap ``(c,)`` [m] (NaN: never added).
        pen_tol: Penetration tolerance [m]: an inactive entry deeper than it is added.
        frozen: Entries the ping-pong guard keeps active ``(c,)`` bool, never released
            (None: no guard, as the frictionless Newton).
        release_tol: The release threshold (None: :func:`release_tolerance` of ``lam``;
            the node-to-surface steppers pass the one of all nodes' reactions).
    """
    ltol = release_tolerance(lam) if release_tol is None else release_tol
    release = active & (lam < -ltol)
    if frozen is not None:
        release &= ~frozen
    return SetDecision(release, ~active & (gap < -pen_tol), ltol)


def guard_flips(release: np.ndarray, add: np.ndarray, flips: np.ndarray,
                frozen: np.ndarray, max_flips: int | None = None) -> np.ndarray:
    """The ping-pong guard: ``release`` ``(r,)`` int without the nodes it keeps active.

    Every release and add counts a flip of its node (``flips`` ``(n,)`` int, in place);
    a node at ``max_flips`` flips (None: :data:`MAX_FLIPS`, read at the call) is frozen
    (``frozen`` ``(n,)`` bool, in place) and stays active for the rest of the (sub-)step,
    as a frozen one is never released.
    """
    max_flips = MAX_FLIPS if max_flips is None else max_flips
    release = release[~frozen[release]]
    changed = np.concatenate([release, add])
    flips[changed] += 1
    frozen[changed[flips[changed] >= max_flips]] = True
    return release[~frozen[release]]


def unfreeze_pulling(active: np.ndarray, lam: np.ndarray, flips: np.ndarray,
                     frozen: np.ndarray) -> int:
    """Frozen active nodes whose multiplier ``lam`` ``(n,)`` pulls (the release rule) are
    let go, their flips reset (in place); returns how many. A friction fixed point calls
    it after each inner loop: the guard counts over the (sub-)step, so it may hold a node
    that pulls under a later slip bound, and such a (sub-)step is not converged."""
    pull = frozen & active & (lam < -release_tolerance(lam))
    frozen[pull] = False
    flips[pull] = 0
    return int(pull.sum())


@dataclass
class SolveSchedule:
    """The loose/tight schedule of an active-set search's solves (module text).

    Attributes:
        loose_rtol: The loose solves' relative tolerance (None: every solve tight).
        tight: Whether the solves are at the backend's own tolerance (from the start: a
            direct backend, or ``loose_rtol`` None).
    """

    loose_rtol: float | None = LOOSE_RTOL
    tight: bool = False

    def __post_init__(self) -> None:
        self.tight = self.tight or self.loose_rtol is None

    @property
    def rtol(self) -> float | None:
        """The next solve's relative tolerance (None: the backend's own)."""
        return None if self.tight else self.loose_rtol

    def tighten(self, when: bool) -> bool:
        """Tight from now on if ``when``; returns whether this call made it tight."""
        now = bool(when) and not self.tight
        self.tight = self.tight or bool(when)
        return now


@dataclass(frozen=True)
class ContactBody:
    """A deformable body against a rigid target, as every node-to-surface formulation
    sees it: built once (:func:`contact_body`).

    Attributes:
        X: Reference node coordinates [m] ``(n, 3)``; n: their number.
        h: The smaller of the body's element size and the target's mean edge [m].
        pen_tol: Penetration tolerance, 1e-6 h [m].
        tolerances: The step certificate's tolerances (penetration and stick slip:
            ``pen_tol``).
        surface_nodes: The body's boundary nodes ``(s,)`` int.
        candidates: Contact candidates: boundary nodes without a prescribed component
            ``(c,)`` int, sorted.
        driven_surface: Which boundary nodes have a prescribed component ``(s,)`` bool.
        partly_driven_surface: ... and a free one too ``(s,)`` bool: a formulation whose
            constraint is on the normal cannot move such a node onto the target.
        faces: Boundary facets ``(k, 3)`` or ``(k, 6)``.
    """

    X: np.ndarray
    n: int
    h: float
    pen_tol: float
    tolerances: CertificateTolerances
    surface_nodes: np.ndarray
    candidates: np.ndarray
    driven_surface: np.ndarray
    partly_driven_surface: np.ndarray
    faces: np.ndarray


def contact_body(source, target, driven) -> ContactBody:
    """The :class:`ContactBody` of ``source`` (a ``SourceBody``) against ``target`` (its
    ``points``, ``tets``) with the prescribed DOFs ``driven.dofs``."""
    mesh = source.mesh
    h = min(source.h, mean_edge_length(target.points, target.tets))
    pen_tol = 1e-6 * h
    surf = source.surface_nodes
    counts = np.bincount(driven.dofs // 3, minlength=mesh.n_points)[surf]
    return ContactBody(mesh.points, mesh.n_points, h, pen_tol,
                       CertificateTolerances(pen_tol, pen_tol), surf, surf[counts == 0],
                       counts > 0, (counts > 0) & (counts < 3), compute_boundary(mesh).faces)


def rigid_motion_error(step: int, rank: int) -> InputError:
    """The one line of a step whose driven DOFs and contact constraints leave rigid-body
    motion free (``rank`` of the 6 modes removed)."""
    return InputError(
        f"the source is not held against rigid-body motion at step {step}: driven DOFs "
        f"and contact constraints remove only {rank} of the 6 rigid-body modes; prescribe "
        "more components or nodes (source.boundary)")


class NodeToSurface:
    """Base of the steppers of one deformable body against a rigid target: what they set
    up alike from their :class:`~tetcontact.stepping.base.StepperContext`."""

    def _set_up_contact(self, context) -> None:
        """``source``, ``target``, ``driven``, ``dt`` [s], ``timers``, the
        :class:`ContactBody` ``body`` and its ``X``, ``n``, ``h``, ``pen_tol``,
        ``certificate_tolerances``, ``candidates`` and ``faces``, ``load``, ``held_by_driven``
        (the driven DOFs remove all six rigid-body modes) and ``has_free_motion``; no
        certificate yet."""
        self.source, self.target, self.driven = context.source, context.target, context.driven
        self.dt = float(context.dt)
        self.timers = context.timers or Timers()
        self.body = body = contact_body(self.source, self.target, self.driven)
        self.X, self.n, self.h, self.pen_tol = body.X, body.n, body.h, body.pen_tol
        self.certificate_tolerances = body.tolerances
        self.candidates, self.faces = body.candidates, body.faces
        self.certificate = None  # of the step being solved (the worst of its sub-steps)
        self.load = context.load
        # whether the driven DOFs alone remove every rigid-body mode of the body
        self.held_by_driven = rigid_mode_rank(self.X, self.driven.dofs) == RIGID_MODES
        # a loaded body may be held by the contact alone: then it has no contact-free
        # motion, and the step-size rule cannot measure one (the step is not split)
        self.has_free_motion = self.load is None or self.held_by_driven

    #: Nodal forces ``(3n,)`` [N] added to the external force (a thermal strain's, set by
    #: ``stepping/thermomechanics.py`` before each step); None: nothing added.
    thermal_force: np.ndarray | None = None

    def external_force(self, t: float) -> np.ndarray | None:
        """The surface loads' nodal forces on the reference faces at ``t`` [s] ``(3n,)``
        [N] (dead loads) plus :attr:`thermal_force`; None without either: the solves keep
        their arithmetic."""
        f = None if self.load is None else self.load.forces(t)
        if self.thermal_force is not None:
            f = self.thermal_force if f is None else f + self.thermal_force
        return f

    def seed_touching(self, active: np.ndarray, p: np.ndarray, normal: np.ndarray,
                      u: np.ndarray) -> np.ndarray:
        """Begin an empty active set with the candidates touching the target (signed gap
        at ``u`` at most ``pen_tol``) when the body carries a load, setting their closest
        points ``p`` and normals ``normal`` ``(n, 3)`` in place; returns those nodes.

        A body under load may be held by the contact alone in some direction (a block
        pressed onto a floor): its solve with an empty set would be singular, and the
        release/add rule adds only penetrating nodes. Without a load nothing changes."""
        if self.load is None or active.any():
            return np.zeros(0, np.int64)
        proj = self._project(self.candidates, u)
        on = proj.signed_distance <= self.pen_tol
        nodes = self.candidates[on]
        active[nodes] = True
        p[nodes], normal[nodes] = proj.points[on], proj.normals[on]
        return nodes

    def reach(self) -> float:
        """The deformable body's size [m]: the diagonal of its reference bounding box (the
        most a load-controlled rigid body may move in one increment,
        ``RigidPart.increment``)."""
        return float(np.linalg.norm(np.ptp(self.X, axis=0)))

    def friction_summary(self) -> dict | None:
        """summary.json's ``friction`` entry: None (the Coulomb extension gives one)."""
        return None


def surface_gaps(body: ContactBody, project, u: np.ndarray, step: int,
                 advice: str = "") -> tuple[np.ndarray, np.ndarray, float]:
    """The signed gap [m] ``(n,)`` of every surface node of ``body`` to the target (NaN
    elsewhere), the depths [m] of the fully driven surface nodes inside it and the
    largest depth [m] of any surface node inside it (0 when none is).

    Args:
        body: The :class:`ContactBody`.
        project: ``project(nodes, u)``: the stepper's projection of ``nodes`` displaced
            by ``u`` onto the target.
        u: Displacement [m] ``(3n,)``.
        step: The step number, for the message.
        advice: Appended to the remedy.

    Raises:
        RunFailure: a node with prescribed and free components is inside the target by
            more than ``pen_tol`` (the formulations take contact only at nodes with no
            prescribed component).
    """
    surf = body.surface_nodes
    proj = project(surf, u)
    gap = np.full(body.n, np.nan)
    gap[surf] = proj.signed_distance
    fixed = np.maximum(0.0, -proj.signed_distance[body.driven_surface])
    partly = np.maximum(0.0, -proj.signed_distance[body.partly_driven_surface])
    if partly.size and partly.max() > body.pen_tol:
        i = int(np.argmax(partly))
        node = int(surf[body.partly_driven_surface][i])
        raise RunFailure(
            f"source node {node}, which has prescribed and free velocity components, is "
            f"{partly[i] * 1e3:.4g} mm inside the target at step {step}; formulation "
            "'frictionless' takes contact only at nodes with no prescribed component, so "
            f"the result would be wrong; {int((partly > body.pen_tol).sum())} node(s) in "
            f"all; prescribe no component on the nodes that touch the target{advice} "
            "(source.boundary)")
    depth = float(max(0.0, -proj.signed_distance.min())) if surf.size else 0.0
    return gap, fixed, depth


@dataclass(frozen=True)
class SetChange:
    """What one active-set update found (module text).

    Attributes:
        release: Active candidates that pull ``(r,)`` int.
        add: Inactive candidates that penetrate ``(a,)`` int.
        geo_res: Largest |gap| of the active candidates [m].
        release_tol: The reaction [N] below which an active node pulls (-this).
        strict, relaxed: Whether the active nodes sit on the surface, strictly or by the
            relaxed test.
    """

    release: np.ndarray
    add: np.ndarray
    geo_res: float
    release_tol: float
    strict: bool
    relaxed: bool

    @property
    def settled(self) -> bool:
        """No release, no add, and the active nodes on the surface."""
        return (self.release.size == 0 and self.add.size == 0
                and (self.strict or self.relaxed))


def update_normal_set(cand: np.ndarray, active: np.ndarray, lam: np.ndarray,
                      frozen: np.ndarray, proj, p: np.ndarray, normal: np.ndarray,
                      pen_tol: float, h: float, solves: int) -> SetChange:
    """The release/add rule at the candidates and the re-projection of the active ones.

    Args:
        cand: Candidate nodes ``(c,)`` int, sorted.
        active: Active set ``(n,)`` bool (read).
        lam: Normal nodal reactions [N] ``(n,)``.
        frozen: Nodes the ping-pong guard keeps active ``(n,)`` bool (never released).
        proj: The candidates' :class:`~tetcontact.contact.project.Projection` at the
            current positions.
        p, normal: Closest points [m] and normals ``(n, 3)``: the active candidates'
            rows are replaced by the new projection (in place).
        pen_tol: Penetration tolerance [m]; h: the contact length [m].
        solves: Solves of this (sub-)step so far (for the relaxed acceptance).
    """
    gap = proj.signed_distance
    is_act = active[cand]
    # release by the sign of the nodal normal reaction itself (the multiplier of the
    # discrete Signorini problem), not of a recovered pressure: with K SPD the discrete
    # problem has one solution, so the converged set cannot depend on the path to it
    d = decide_set(is_act, lam[cand], gap, pen_tol, frozen[cand], release_tolerance(lam))
    release, add = cand[d.release], cand[d.add]
    ca = cand[is_act]
    old_c = np.einsum("ij,ij->i", normal[ca], p[ca])
    p[ca] = proj.points[is_act]
    normal[ca] = proj.normals[is_act]
    geo_res = float(np.abs(gap[is_act]).max()) if ca.size else 0.0
    dn = float(np.abs(np.einsum("ij,ij->i", normal[ca], p[ca]) - old_c).max()) \
        if ca.size else 0.0
    strict = geo_res <= pen_tol or dn <= pen_tol
    relaxed = not strict and (
        solves >= RELAXED_AFTER and geo_res <= 1e-4 * h and gap.min() >= -pen_tol)
    return SetChange(release, add, geo_res, d.release_tol, strict, relaxed)


def apply_set_change(change: SetChange, cand: np.ndarray, proj, active: np.ndarray,
                     p: np.ndarray, normal: np.ndarray, flips: np.ndarray,
                     frozen: np.ndarray, x_start: np.ndarray, x_now: np.ndarray, target,
                     step: int) -> None:
    """Apply ``change`` (in place on ``active``, ``p``, ``normal``, ``flips``, ``frozen``):
    release and add, the added nodes at their closest point, and the ping-pong guard (a
    node that changed :data:`MAX_FLIPS` times in the step stays active, frozen, for the
    rest of it).

    Args:
        x_start, x_now: Node positions [m] ``(n, 3)`` at the start of the step and now:
            an added node must have entered the target from its outer side
            (:func:`~tetcontact.stepping.common.check_projection_side`).
        target: The rigid target; step: the step number, for the messages.
    """
    add = change.add
    sel = np.searchsorted(cand, add)
    if add.size:
        check_projection_side(x_start[add], x_now[add], proj.points[sel], target, step)
    # a released node the guard freezes stays active at the closest point that
    # update_normal_set gave it
    active[guard_flips(change.release, add, flips, frozen)] = False
    active[add] = True
    p[add] = proj.points[sel]
    normal[add] = proj.normals[sel]


def normal_rotation(n_nodes: int, nodes: np.ndarray, normals: np.ndarray) -> sp.csr_matrix:
    """Block-diagonal R ``(3 n_nodes, 3 n_nodes)``: identity, and at ``nodes`` ``(k,)`` the
    columns (n, t1, t2) of their unit ``normals`` ``(k, 3)`` (``u = R u'``: the first
    local DOF of such a node is its normal displacement)."""
    blocks = np.tile(np.eye(3), (n_nodes, 1, 1))
    if nodes.size:
        t1, t2 = tangent_basis(normals)
        blocks[nodes] = np.stack([normals, t1, t2], axis=2)  # columns
    return frames_matrix(blocks)
