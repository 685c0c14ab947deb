"""fem stage of the tetcontact pipeline: element kernels, assembly, stresses, reactions."""

from tetcontact.fem.assembly import StiffnessAssembler, assemble_stiffness
from tetcontact.fem.loads import assemble_body_force
from tetcontact.fem.material import Material
from tetcontact.fem.reactions import compute_reactions
from tetcontact.fem.stress import element_strains, element_stresses, nodal_average, von_mises

__all__ = [
    "Material",
    "StiffnessAssembler",
    "assemble_stiffness",
    "assemble_body_force",
    "compute_reactions",
    "element_strains",
    "element_stresses",
    "nodal_average",
    "von_mises",
]
