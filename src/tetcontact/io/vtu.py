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

__all__ = ["write_vtu", "write_pvtu", "piece_vtu_name", "array_layout", "GMSH_TO_VTK_TET10"]

# meshio's VTU writer compresses at zlib level 6; here at level 1: the same standard zlib
# stream (any reader inflates it), ~3x faster to write, files ~10 % larger.


class _Compressed(bytes):
    """A block of a data array already compressed (the compressed bytes)."""


def _compress(data: bytes) -> bytes:
    """meshio's ``zlib.compress`` of one block: at level 1, or the block compressed
    ahead by ``_blocks_compressed``."""
    return bytes(data) if isinstance(data, _Compressed) else zlib.compress(data, 1)


def compression_threads() -> int:
    """Threads compressing a VTU's blocks: the run's Numba thread count (the run sets
    it from ``run.threads``; 1 when Numba is not loaded)."""
    import sys

    numba = sys.modules.get("numba")
    return max(1, int(numba.get_num_threads())) if numba is not None else 1


def _blocks_compressed(threads: int):
    """meshio's ``_chunk_it`` for its compressed writer: the 32 kB blocks of an array,
    compressed by ``threads`` threads (zlib releases the GIL) in block order before
    meshio asks for them. Each block is ``zlib.compress(block, 1)`` as before, so the
    file is the same bytes for any thread count."""
    def chunks(array, n):
        blocks = [array[k:k + n] for k in range(0, len(array), n)]
        if threads < 2 or len(blocks) < 2:
            yield from blocks
            return
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(min(threads, len(blocks))) as pool:
            done = list(pool.map(lambda b: zlib.compress(b, 1), blocks))
        yield from (_Compressed(c) for c in done)

    return chunks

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

        saved = _vtu.zlib, _vtu._chunk_it
        # meshio compresses at level 6 (level 1 is ~3x faster), one block after the other
        # (the blocks are compressed ahead here, in parallel: docs/performance.md)
        _vtu.zlib = types.SimpleNamespace(compress=_compress, decompress=zlib.decompress)
        _vtu._chunk_it = _blocks_compressed(compression_threads())
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                meshio.write(tmp, mesh, file_format="vtu", binary=True, compression="zlib")
        finally:
            _vtu.zlib, _vtu._chunk_it = saved

    atomic_write(path, _write)


def piece_vtu_name(name: str, rank: int) -> str:
    """``source_0003_p1.vtu``: rank ``rank``'s piece of the VTU ``source_0003.pvtu``."""
    return f"{name.removesuffix('.pvtu')}_p{rank}.vtu"


_VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32",
              np.dtype(np.int64): "Int64", np.dtype(np.int32): "Int32",
              np.dtype(np.int8): "Int8", np.dtype(np.uint8): "UInt8"}


def array_layout(arrays: dict[str, np.ndarray]) -> list[tuple[str, str, int]]:
    """``(name, VTK type, components)`` of each array, as a ``.pvtu`` lists them."""
    out = []
    for k, v in arrays.items():
        v = np.asarray(v)
        out.append((k, _VTK_TYPES[v.dtype], 1 if v.ndim == 1 else int(v.shape[1])))
    return out


def write_pvtu(path: str | Path, pieces: list[str],
               point_arrays: list[tuple[str, str, int]],
               cell_arrays: list[tuple[str, str, int]]) -> None:
    """The ``.pvtu`` that ties VTU pieces into one dataset (ParaView opens it whole).

    Args:
        path: Output ``.pvtu`` file.
        pieces: The piece files, relative to ``path``'s folder.
        point_arrays, cell_arrays: ``array_layout`` of the pieces' point and cell data
            (every piece holds the same arrays).
    """
    from xml.sax.saxutils import quoteattr

    from tetcontact.io.atomic import atomic_write_text

    def decl(tag: str, arrays) -> list[str]:
        rows = [f"    <{tag}>"]
        rows += [f'      <PDataArray type="{t}" Name={quoteattr(n)} '
                 f'NumberOfComponents="{c}"/>' for n, t, c in arrays]
        return rows + [f"    </{tag}>"]

    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="PUnstructuredGrid" version="0.1" byte_order="LittleEndian">',
             '  <PUnstructuredGrid GhostLevel="0">',
             *decl("PPointData", point_arrays), *decl("PCellData", cell_arrays),
             "    <PPoints>", '      <PDataArray type="Float64" NumberOfComponents="3"/>',
             "    </PPoints>",
             *[f"    <Piece Source={quoteattr(p)}/>" for p in pieces],
             "  </PUnstructuredGrid>", "</VTKFile>", ""]
    atomic_write_text(path, "\n".join(lines))
