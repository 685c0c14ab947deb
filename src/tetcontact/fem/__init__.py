"""fem stage of the tetcontact pipeline: element kernels, assembly (stiffness, internal
forces, tangents), stresses, reactions."""

from tetcontact.fem.assembly import StiffnessAssembler, assemble_stiffness
from tetcontact.fem.internal import (
    assemble_internal_force,
    element_internal_forces,
    element_tangents,
)
from tetcontact.fem.loads import assemble_body_force
from tetcontact.fem.material import Material
from tetcontact.fem.reactions import compute_reactions
from tetcontact.fem.stress import element_strains, element_stresses, nodal_average, von_mises

__all__ = [
    "Material",
    "StiffnessAssembler",
    "assemble_stiffness",
    "assemble_body_force",
    "assemble_internal_force",
    "element_internal_forces",
    "element_tangents",
    "compute_reactions",
    "element_strains",
    "element_stresses",
    "nodal_average",
    "von_mises",
]
