"""Whole-mesh arrays computed a chunk of elements at a time.

A check over every element (volumes, face keys, edge lengths) made in one NumPy
expression holds several temporaries of the mesh's size at once (the gathered corner
coordinates alone are 96 B per tet). Made chunk by chunk into the preallocated result,
the temporaries stay at a chunk's size whatever the mesh; the values are the same bits
(each element's arithmetic does not depend on the others), and a reduction over the
result runs on the same array as before.
"""

from __future__ import annotations

from collections.abc import Iterator

__all__ = ["CHUNK", "element_chunks"]

CHUNK = 1 << 16
"""Elements per chunk: the temporaries of a chunk are a few MB."""


def element_chunks(m: int, size: int = CHUNK) -> Iterator[slice]:
    """Slices ``[s, s + size)`` covering ``range(m)`` in order."""
    for s in range(0, m, size):
        yield slice(s, min(s + size, m))
