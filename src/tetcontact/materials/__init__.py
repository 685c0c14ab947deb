"""Material layer (below fem/, NumPy only): constitutive laws behind one interface, the
first Piola-Kirchhoff stress and its tangent from the deformation gradient, found by model
name in the registry."""

from tetcontact.materials.base import MaterialModel, check_deformation_gradient
from tetcontact.materials.linear import LinearElastic
from tetcontact.materials.neo_hookean import InvertedDeformation, NeoHookean
from tetcontact.materials.registry import (
    DEFAULT_MATERIAL,
    MaterialEntry,
    get_material,
    make_material,
    material_names,
)

__all__ = [
    "MaterialModel",
    "LinearElastic",
    "NeoHookean",
    "InvertedDeformation",
    "MaterialEntry",
    "DEFAULT_MATERIAL",
    "check_deformation_gradient",
    "get_material",
    "make_material",
    "material_names",
]
