"""The scenario schema, declared: one pydantic model per table, ``extra="forbid"``, and
discriminated unions for what comes in kinds (a body's ``kind``, a mesh's ``shape``, a
material's ``model`` and parameter set, a formulation's options).

The models live by topic, each module importing only those before it (no cycles):
``fields`` (value types, ``Table``, ``tagged_union``, the choices of the registries),
``formulations`` (the registered formulations and what each takes: the one module that
asks ``stepping.registry``), ``meshes``, ``conditions`` (selections, velocities, loads, a
rigid body's motion), ``thermal_tables``, ``material_tables``, ``bodies``, ``options``
(``[run]``, ``[[contact]]`` and each formulation's options) and ``output``. This module
names the schema's public part in one place.

Each object declares its own keys: a formulation's options are ``FORMULATION_OPTIONS``
(a new formulation is a model there and a line in ``stepping.registry``); a material's
table is made from its class's ``parameter_names`` (``materials.registry``); a generated
shape's keys are ``SHAPE_MODELS`` (``mesh.generate.SHAPES``). What needs two tables at
once (the set of bodies, the material against the formulation, a mesh against
``run.max_elements``) is checked by the documents (``scenario.documents``). Every
error becomes one line in ``scenario.messages``.
"""

from __future__ import annotations

from tetcontact.scenario.bodies import Body, DeformableBody, RigidBody, Solid, Target
from tetcontact.scenario.conditions import Velocity
from tetcontact.scenario.fields import (
    E_RANGE,
    ELEMENTS,
    MATERIALS,
    MAX_FRICTION,
    SHAPES,
    SOLVERS,
    TET4_MAX_NU,
    THERMAL_MODES,
    Table,
    as_list,
)
from tetcontact.scenario.formulations import (
    FORMULATIONS,
    FRICTION_FORMULATIONS,
    MORTAR,
    TABLE_FORMULATIONS,
    bodies_refusal,
    material_refusal,
    rigid_refusal,
)
from tetcontact.scenario.material_tables import THERMAL_MATERIAL_KEYS
from tetcontact.scenario.meshes import SHAPE_MODELS, FileMesh, Shaped
from tetcontact.scenario.options import (
    CONTACT_MODELS,
    FORMULATION_OPTIONS,
    RUN_OPTION_KEYS,
    Contact,
    LegacyRun,
    RunTable,
)
from tetcontact.scenario.output import Output
from tetcontact.scenario.thermal_tables import THERMAL_KINDS

__all__ = ["Body", "CONTACT_MODELS", "Contact", "DeformableBody", "ELEMENTS", "E_RANGE",
           "FORMULATIONS", "FORMULATION_OPTIONS", "FRICTION_FORMULATIONS", "FileMesh", "LegacyRun",
           "MATERIALS", "MAX_FRICTION", "MORTAR", "Output", "RUN_OPTION_KEYS", "RigidBody",
           "RunTable", "SHAPES", "SHAPE_MODELS", "SOLVERS", "Shaped", "Solid", "TABLE_FORMULATIONS",
           "TET4_MAX_NU", "THERMAL_KINDS", "THERMAL_MATERIAL_KEYS", "THERMAL_MODES", "Table",
           "Target", "Velocity", "as_list", "bodies_refusal", "material_refusal",
           "rigid_refusal"]
