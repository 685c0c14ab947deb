"""What acts on a body: node selections, prescribed velocities (``boundary``), surface
loads, a rigid body's motion and load."""

from __future__ import annotations

from pydantic import model_validator

from tetcontact.model.load import LoadTable
from tetcontact.model.motion import VelocityProfile
from tetcontact.scenario.fields import (
    Bool,
    Component,
    Direction,
    LoadComponent,
    LoadValue,
    Str,
    Table,
    Vec3,
)
from tetcontact.scenario.messages import KeyedError

__all__ = ["Boundary", "Bounds", "Halfspace", "Load", "LoadVector", "Motion", "RigidLoad",
           "Selection", "Traction", "Velocity"]



class Halfspace(Table):
    point: Vec3
    normal: Direction


class Bounds(Table):
    lower: Vec3
    upper: Vec3


class Selection(Table):
    """A node set: all given criteria must hold."""

    surface: Bool = False
    group: Str | None = None
    halfspace: Halfspace | None = None
    box: Bounds | None = None

    @model_validator(mode="after")
    def _not_empty(self) -> Selection:
        if not self.model_fields_set:
            raise KeyedError("empty selection: give surface, group, halfspace and/or box")
        return self


class Velocity(Table):
    """Velocity components [m/s]: numbers, or velocity tables ``[[t, v], ...]``."""

    x: Component = None
    y: Component = None
    z: Component = None

    @model_validator(mode="after")
    def _some(self) -> Velocity:
        if not self.model_fields_set:
            raise KeyedError("no velocity component given (x, y and/or z)")
        return self

    def components(self) -> dict[int, float | VelocityProfile]:
        """The given components by index (0, 1, 2)."""
        return {i: getattr(self, c) for i, c in enumerate("xyz") if c in self.model_fields_set}


class Boundary(Table):
    select: Selection
    velocity: Velocity


class Traction(Table):
    """Traction components [Pa] per area of reference face: numbers or tables."""

    x: LoadValue = 0.0
    y: LoadValue = 0.0
    z: LoadValue = 0.0

    @model_validator(mode="after")
    def _some(self) -> Traction:
        if not self.model_fields_set:
            raise KeyedError("no traction component given (x, y and/or z)")
        return self


class Load(Table):
    """A surface load (``[[bodies.load]]``): on the boundary faces whose nodes are all
    selected, a pressure [Pa] along the face's inward normal or a traction [Pa]."""

    select: Selection
    pressure: LoadValue = None
    traction: Traction | None = None

    @model_validator(mode="after")
    def _one(self) -> Load:
        given = [k for k in ("pressure", "traction") if k in self.model_fields_set]
        if len(given) == 2:
            raise KeyedError("pressure and traction on the same faces: give one of them "
                             "(two entries may load different faces)", ("traction",))
        if not given:
            raise KeyedError("a load needs a pressure or a traction")
        return self


class Motion(Table):
    """A rigid body's prescribed motion: ``velocity`` [m/s] of its reference point and
    ``angular_velocity`` [rad/s] about it (components: numbers or velocity tables)."""

    velocity: Velocity | None = None
    angular_velocity: Velocity | None = None

    @model_validator(mode="after")
    def _some(self) -> Motion:
        if not self.model_fields_set:
            raise KeyedError("no motion given (velocity and/or angular_velocity)")
        return self


class LoadVector(Table):
    """Load components (numbers or tables ``[[t, value], ...]``, linear in time)."""

    x: LoadComponent = None
    y: LoadComponent = None
    z: LoadComponent = None

    @model_validator(mode="after")
    def _some(self) -> LoadVector:
        if not self.model_fields_set:
            raise KeyedError("no load component given (x, y and/or z)")
        return self

    def components(self) -> dict[int, float | LoadTable]:
        """The given components by index (0, 1, 2)."""
        return {i: getattr(self, c) for i, c in enumerate("xyz") if c in self.model_fields_set}


class RigidLoad(Table):
    """A rigid body's load: ``force`` [N] at its reference point and ``moment`` [N m]
    about it."""

    force: LoadVector | None = None
    moment: LoadVector | None = None

    @model_validator(mode="after")
    def _some(self) -> RigidLoad:
        if not self.model_fields_set:
            raise KeyedError("no load given (force and/or moment)")
        return self
