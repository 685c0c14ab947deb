"""The bodies: a deformable solid (mesh, element, material, boundary, loads, thermal)
and a rigid body (mesh, motion, load), as ``[source]``/``[target]`` or ``[[bodies]]``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, PlainValidator, field_validator, model_validator

from tetcontact.scenario.conditions import Boundary, Load, Motion, RigidLoad
from tetcontact.scenario.fields import (
    ELEMENTS,
    TET4_MAX_NU,
    Positive,
    Table,
    Vec3,
    as_list,
    body_name,
    tagged_union,
)
from tetcontact.scenario.material_tables import Material
from tetcontact.scenario.meshes import Mesh
from tetcontact.scenario.messages import KeyedError, refuse_key
from tetcontact.scenario.thermal_tables import ThermalCondition

__all__ = ["Body", "DeformableBody", "RigidBody", "Solid", "Target"]



class Solid(Table):
    """A deformable body's table (``[source]``): its boundary is checked by the document
    (a body without one cannot be computed)."""

    mesh: Mesh
    material: Material
    element: Literal[ELEMENTS] = "tet4"  # type: ignore[valid-type]
    boundary: Annotated[list[Boundary] | None, BeforeValidator(as_list)] = None
    load: Annotated[list[Load] | None, BeforeValidator(as_list)] = None
    temperature0: Positive = 293.15  # initial and stress-free temperature [K]
    thermal: Annotated[list[ThermalCondition] | None, BeforeValidator(as_list)] = None

    @model_validator(mode="after")
    def _no_locking(self) -> Solid:
        nu = self.material.constants[1]
        if self.element == "tet4" and nu > TET4_MAX_NU:
            # linear tets lock in volume: the stiffness, hence the contact force, grows as
            # 1 / (1 - 2 nu) (ball on a plate: 2.1 times tet10's force at 0.495, 34 times
            # at 0.4999), a wrong result with no sign of it
            raise KeyedError(f"Poisson's ratio {nu!r} is too close to 0.5 for tet4 "
                             "elements, which lock in volume (the contact force would come "
                             f"out several times too large); use element = \"tet10\", or "
                             f"nu <= {TET4_MAX_NU:g}", ("material", "nu"))
        return self


class Target(Table):
    """The rigid body's table (``[target]``): a fixed surface."""

    mesh: Mesh
    temperature: Positive | None = None  # an isothermal body [K] (run.thermal)


class DeformableBody(Solid):
    name: Annotated[str, PlainValidator(body_name)]
    kind: Literal["deformable"]


class RigidBody(Target):
    name: Annotated[str, PlainValidator(body_name)]
    kind: Literal["rigid"]
    motion: Motion | None = None
    load: RigidLoad | None = None
    center: Vec3 | None = None

    @field_validator("load", mode="before")
    @classmethod
    def _not_a_surface_load(cls, value: Any) -> Any:
        """``[[bodies.load]]`` (an array of tables) is a deformable body's surface load."""
        if isinstance(value, list):
            raise KeyedError("a surface load ([[bodies.load]]: pressure, traction) is for a "
                             "deformable body; a rigid body carries load = { force = {...}, "
                             "moment = {...} } at its center")
        return value

    @model_validator(mode="after")
    def _each_component_once(self) -> RigidBody:
        """A component is prescribed by motion or carried by load, not both."""
        pairs = (("velocity", "force"), ("angular_velocity", "moment"))
        for m, f in pairs:
            mv = getattr(self.motion, m, None) if self.motion else None
            fv = getattr(self.load, f, None) if self.load else None
            if mv is None or fv is None:
                continue
            both = sorted(set(mv.components()) & set(fv.components()))
            if both:
                c = "xyz"[both[0]]
                raise KeyedError(f"component {c} is given in motion.{m} and in load.{f}: "
                                 "each component is prescribed by motion or carried by load, "
                                 "not both (a component given by neither is fixed)",
                                 ("load", f, c))
        return self


for _k in ("material", "element", "boundary"):
    refuse_key("kind:rigid", _k, f"a rigid body takes no '{_k}' (only a deformable body has a "
               "material, an element and a boundary; a rigid body has a motion)")
refuse_key("kind:rigid", "thermal", "a thermal condition ([[bodies.thermal]]) is for a "
           "deformable body; a rigid body holds one temperature (temperature = T)")
refuse_key("kind:rigid", "temperature0", "a rigid body has no temperature field: give "
           "temperature = T (an isothermal body)")


def _kind_tag(table: Any) -> str | None:
    kind = table.get("kind") if isinstance(table, Mapping) else None
    return f"kind:{kind}" if kind in ("deformable", "rigid") else None


Body = tagged_union({"kind:deformable": DeformableBody, "kind:rigid": RigidBody}, "kind",
              ("deformable", "rigid"), _kind_tag, ' ("deformable" or "rigid")')
