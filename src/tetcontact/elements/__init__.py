"""Element layer (below mesh/): reference elements with their topology, shape functions
and quadrature, defined once; every other layer asks an element instead of branching on
the number of nodes per cell."""

from tetcontact.elements.element import Element
from tetcontact.elements.quadrature import (
    TET_CENTROID,
    TET_DEGREE2,
    TET_DEGREE5,
    TRI_CENTROID,
    TRI_DEGREE4,
    QuadratureRule,
)
from tetcontact.elements.registry import (
    ELEMENTS,
    element_for_cells,
    element_for_faces,
    element_of_order,
)
from tetcontact.elements.simplex import TET4, TET10, TRI3, TRI6

__all__ = [
    "Element",
    "QuadratureRule",
    "ELEMENTS",
    "element_for_cells",
    "element_for_faces",
    "element_of_order",
    "TET4",
    "TET10",
    "TRI3",
    "TRI6",
    "TET_CENTROID",
    "TET_DEGREE2",
    "TET_DEGREE5",
    "TRI_CENTROID",
    "TRI_DEGREE4",
]
