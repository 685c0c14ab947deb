"""Element registry: the element of a cell or facet array, by name or node count."""

from __future__ import annotations

import numpy as np

from tetcontact.elements.element import Element
from tetcontact.elements.simplex import TET4, TET10, TRI3, TRI6
from tetcontact.errors import InputError

__all__ = ["ELEMENTS", "element_for_cells", "element_for_faces", "element_of_order"]

ELEMENTS: dict[str, Element] = {e.name: e for e in (TET4, TET10, TRI3, TRI6)}
"""Every element type by name."""

_BY_NODES = {3: {e.n_nodes: e for e in ELEMENTS.values() if e.dim == 3},
             2: {e.n_nodes: e for e in ELEMENTS.values() if e.dim == 2}}


def _lookup(array: np.ndarray, dim: int, what: str) -> Element:
    shape = np.shape(array)
    known = _BY_NODES[dim]
    if len(shape) == 2 and shape[1] in known:
        return known[shape[1]]
    choices = ", ".join(f"{e.name} ({k} nodes)" for k, e in known.items())
    got = f"{shape[1]} nodes per element" if len(shape) == 2 else f"shape {shape}"
    raise InputError(f"{what}: {got} is no known element; known: {choices}")


def element_for_cells(cells: np.ndarray, what: str = "cells") -> Element:
    """The volume element of ``cells`` ``shape=(m, 4)`` (tet4) or ``(m, 10)`` (tet10).

    Raises ``InputError`` (one line, starting with ``what``) for any other shape.
    """
    return _lookup(cells, 3, what)


def element_for_faces(faces: np.ndarray, what: str = "faces") -> Element:
    """The facet element of ``faces`` ``shape=(k, 3)`` (tri3) or ``(k, 6)`` (tri6)."""
    return _lookup(faces, 2, what)


def element_of_order(order: int) -> Element:
    """The tetrahedron of polynomial ``order`` (1: tet4, 2: tet10)."""
    for e in ELEMENTS.values():
        if e.dim == 3 and e.order == order:
            return e
    raise InputError(f"element order must be 1 or 2, got {order}")
