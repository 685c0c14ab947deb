"""VTU output (binary, zlib-compressed) through meshio, written atomically."""

from __future__ import annotations

import types
import warnings
import zlib
from pathlib import Path

import meshio
import numpy as np

from tetcontact.elements import TET10, element_for_cells
from tetcontact.io.atomic import atomic_write

__all__ = ["write_vtu", "GMSH_TO_VTK_TET10"]

# zlib as meshio's VTU writer sees it, compressing at level 1: the same standard zlib
# stream (any reader inflates it), ~3x faster to write, files ~10 % larger.
_FAST_ZLIB = types.SimpleNamespace(compress=lambda data: zlib.compress(data, 1),
                                   decompress=zlib.decompress)

# Gmsh tet10 edge order (01, 12, 20, 03, 23, 13) -> VTK quadratic tetra (01, 12, 02, 03, 13, 23).
GMSH_TO_VTK_TET10 = TET10.gmsh_to_vtk


def write_vtu(
    path: str | Path,
    points: np.ndarray,
    cells: np.ndarray,
    point_data: dict[str, np.ndarray] | None = None,
    cell_data: dict[str, np.ndarray] | None = None,
) -> None:
    """Write an unstructured-grid file that ParaView opens.

    Args:
        path: Output ``.vtu`` file.
        points: Node coordinates [m] ``shape=(n, 3)``.
        cells: Tetrahedra ``shape=(m, 4)`` or ``(m, 10)`` (Gmsh order; written as VTK
            quadratic tetra).
        point_data: Arrays ``shape=(n,)`` or ``(n, k)``.
        cell_data: Arrays ``shape=(m,)`` or ``(m, k)``.
    """
    element = element_for_cells(cells)
    if element.order == 1:
        block = [(element.meshio_type, cells)]
    else:
        block = [(element.meshio_type, cells[:, element.gmsh_to_vtk])]
    mesh = meshio.Mesh(
        np.asarray(points, dtype=np.float64),
        block,
        point_data={k: np.asarray(v) for k, v in (point_data or {}).items()},
        cell_data={k: [np.asarray(v)] for k, v in (cell_data or {}).items()},
    )

    def _write(tmp: Path) -> None:
        from meshio.vtu import _vtu

        saved = _vtu.zlib
        _vtu.zlib = _FAST_ZLIB  # meshio compresses at level 6; level 1 is ~3x faster
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                meshio.write(tmp, mesh, file_format="vtu", binary=True, compression="zlib")
        finally:
            _vtu.zlib = saved

    atomic_write(path, _write)
