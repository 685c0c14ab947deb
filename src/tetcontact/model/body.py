"""A body of a contact problem: its mesh, element, material, boundary conditions and loads."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.elements import Element
from tetcontact.materials.base import MaterialModel
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model.load import BodyLoad
from tetcontact.model.rigid import RigidMotion

__all__ = ["Body", "DEFORMABLE", "Driven", "RIGID"]

DEFORMABLE = "deformable"
RIGID = "rigid"


@dataclass(frozen=True)
class Driven:
    """Prescribed motion of a body's nodes: DOFs (``3 * node + component``, local to the
    body) and their velocities [m/s].

    Attributes:
        dofs: ``shape=(d,)`` int64, sorted, unique.
        velocity: ``shape=(d,)`` float64 [m/s] (constant in time; 0 on a DOF that follows
            a profile).
        profiles: Piecewise-linear velocity tables (``model.motion.VelocityProfile``);
            empty when every velocity is constant.
        profile: Which profile each DOF follows ``shape=(d,)`` int64, -1: its constant
            velocity (None: all constant).
    """

    dofs: np.ndarray
    velocity: np.ndarray
    profiles: tuple = ()
    profile: np.ndarray | None = None

    def displacement(self, t: float) -> np.ndarray:
        """The prescribed displacements at time ``t`` [s] ``shape=(d,)`` [m]: ``t *
        velocity`` (the same arithmetic as before profiles existed), and each profile's
        integral on its DOFs."""
        u = t * self.velocity
        for k, prof in enumerate(self.profiles):
            u[self.profile == k] = prof.displacement(t)
        return u

    def max_speed(self) -> float:
        """The largest prescribed speed of a DOF [m/s] (constant velocities and tables)."""
        speeds = [float(np.abs(self.velocity).max()) if self.velocity.size else 0.0]
        return max(speeds + [p.max_speed() for p in self.profiles])

    @property
    def nodes(self) -> np.ndarray:
        """The nodes with a prescribed component ``shape=(p,)`` int64, sorted."""
        return np.unique(self.dofs // 3)


@dataclass(frozen=True)
class Body:
    """One body: a deformable solid (unknown displacements) or a rigid surface (a
    prescribed motion; fixed is the zero motion, and it has no unknowns).

    Attributes:
        name: Unique within a problem; names the body's output files.
        kind: :data:`DEFORMABLE` or :data:`RIGID`.
        mesh: Its tetrahedral mesh (a rigid body uses its boundary and its corner tets).
        element: The element of ``mesh`` (``mesh.element``).
        material: Its material model, e.g. ``LinearElastic(E, nu)`` (deformable only; None
            for a rigid body).
        driven: Prescribed motion of node sets (deformable only).
        load: Its surface loads in time (:class:`~tetcontact.model.load.BodyLoad`:
            ``load.forces(t)`` the nodal forces ``(3 n,)`` [N] at time t; deformable only;
            None: no load).
        motion: A rigid body's six components, prescribed, carried or fixed
            (:class:`~tetcontact.model.rigid.RigidMotion`; None: fixed). A body at a
            constant velocity is ``RigidMotion.translating(v)``.
        dofs: Its DOF range in the problem's global numbering (set by :class:`Problem`;
            empty for a rigid body).
    """

    name: str
    kind: str
    mesh: TetMesh
    element: Element
    material: MaterialModel | None = None
    driven: Driven | None = None
    load: BodyLoad | None = None
    motion: RigidMotion | None = None
    dofs: range = range(0)

    def __post_init__(self) -> None:
        if self.kind not in (DEFORMABLE, RIGID):
            raise ValueError(f"body {self.name!r}: kind must be {DEFORMABLE!r} or {RIGID!r}, "
                             f"got {self.kind!r}")
        if self.kind == DEFORMABLE and self.material is None:
            raise ValueError(f"deformable body {self.name!r} needs a material")
        if self.kind == RIGID and (self.material is not None or self.driven is not None
                                   or self.load is not None):
            raise ValueError(f"rigid body {self.name!r} takes a motion only (no material, "
                             "boundary or load)")
        if self.load is not None and self.load.n_dofs != self.n_dofs:
            raise ValueError(f"body {self.name!r}: its load is for {self.load.n_dofs} DOFs, "
                             f"the body has {self.n_dofs}")

    @property
    def n_dofs(self) -> int:
        """Unknowns of the body: ``3 n`` for a deformable body, 0 for a rigid one."""
        return 3 * self.mesh.n_points if self.kind == DEFORMABLE else 0

    @property
    def is_fixed(self) -> bool:
        """A rigid body that does not move (no moving or carried component)."""
        return self.kind == RIGID and (self.motion is None or self.motion.is_fixed)

    def translation(self, t: float) -> np.ndarray:
        """A rigid body's translation at time ``t`` [s] ``(3,)`` [m] from its reference
        placement: each prescribed translation component's integral from 0 (a number or
        a velocity table; zero when held, and for a deformable body). What a
        formulation taking translating rigid bodies only (``registry.RIGID_TRANSLATING``,
        mortar) reads.

        Raises:
            ValueError: the body rotates or carries a load (the registry refuses such a
                body for those formulations first).
        """
        if self.motion is None:
            return np.zeros(3)
        if self.motion.loaded.size or self.motion.rotates:
            raise ValueError(f"rigid body {self.name!r} rotates or carries a load: its "
                             "placement is not a translation in time")
        return self.motion.prescribed(t)[:3]

    @property
    def max_speed(self) -> float:
        """The largest speed of a rigid body's prescribed translation [m/s] (0 when held,
        and for a deformable body)."""
        return 0.0 if self.motion is None else self.motion.max_speed()[0]
