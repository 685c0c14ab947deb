"""VTU output: VTK XML unstructured grids, binary (inline base64) and zlib-compressed,
written atomically.

The file is written here, not through meshio's writer (whose compression level and
sequential block loop could only be changed by replacing its module-level functions for
the whole process). Layout, as VTK's own writer makes it (``header_type="UInt64"``,
``vtkZLibDataCompressor``): each data array is cut into blocks of ``BLOCK_SIZE`` bytes,
each block compressed on its own, and the array's text is base64(header) followed by
base64(the compressed blocks), header = [number of blocks, block size, size of the last
block before compression, compressed size of each block], UInt64 little-endian. meshio's
reader and ParaView read it (tests/io/test_vtu_writer.py).

Blocks are compressed at zlib level 1 (~3x faster than the level 6 of meshio and VTK,
files ~10 % larger; the same standard zlib stream) by the run's threads (zlib releases
the GIL), and the bytes do not depend on the thread count.
"""

from __future__ import annotations

import base64
import sys
import zlib
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from tetcontact.elements import TET10, element_for_cells
from tetcontact.io.atomic import atomic_write

__all__ = ["write_vtu", "write_pvtu", "piece_vtu_name", "array_layout", "compression_threads",
           "BLOCK_SIZE", "GMSH_TO_VTK_TET10"]

BLOCK_SIZE = 32768
"""Uncompressed bytes per compressed block (VTK's and meshio's default)."""
_LEVEL = 1  # zlib level of every block (module docstring)

# Gmsh tet10 edge order (01, 12, 20, 03, 23, 13) -> VTK quadratic tetra (01, 12, 02, 03, 13, 23).
GMSH_TO_VTK_TET10 = TET10.gmsh_to_vtk

_VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32",
              np.dtype(np.int64): "Int64", np.dtype(np.int32): "Int32",
              np.dtype(np.int16): "Int16", np.dtype(np.int8): "Int8",
              np.dtype(np.uint64): "UInt64", np.dtype(np.uint32): "UInt32",
              np.dtype(np.uint16): "UInt16", np.dtype(np.uint8): "UInt8"}


def compression_threads() -> int:
    """Threads compressing a VTU's blocks: the run's Numba thread count (the run sets
    it from ``run.threads``; 1 when Numba is not loaded)."""
    numba = sys.modules.get("numba")
    return max(1, int(numba.get_num_threads())) if numba is not None else 1


def _vtk_array(name: str, values: np.ndarray, n: int | None = None) -> tuple[np.ndarray, str, int]:
    """``values`` as VTK stores them: a C-contiguous little-endian array, its VTK type
    name and its number of components (booleans as UInt8; ``(k, a, b)`` as ``a b``
    components). ``n``: the length the array must have (points or cells)."""
    v = np.asarray(values)
    if v.dtype == np.bool_:
        v = v.astype(np.uint8)
    if v.dtype.newbyteorder("=") not in _VTK_TYPES:
        raise ValueError(f"VTU array {name!r}: dtype {v.dtype} has no VTK type")
    if n is not None and (v.ndim == 0 or len(v) != n):
        raise ValueError(f"VTU array {name!r}: shape {v.shape}, expected {n} rows")
    comps = 1 if v.ndim <= 1 else int(np.prod(v.shape[1:]))
    v = np.ascontiguousarray(v.reshape(len(v), -1) if v.ndim > 2 else v,
                             dtype=v.dtype.newbyteorder("<"))
    return v, _VTK_TYPES[v.dtype.newbyteorder("=")], comps


def _blocks(data: np.ndarray) -> list[memoryview]:
    raw = memoryview(data).cast("B")
    return [raw[k:k + BLOCK_SIZE] for k in range(0, len(raw), BLOCK_SIZE)]


def _compress_all(arrays: list[np.ndarray], threads: int) -> list[list[bytes]]:
    """The compressed blocks of every array (in order), by ``threads`` threads: each
    block ``zlib.compress(block, 1)``, so the bytes are the same for any thread count."""
    blocks = [_blocks(a) for a in arrays]
    flat = [b for bs in blocks for b in bs]
    if threads < 2 or len(flat) < 2:
        done = [zlib.compress(b, _LEVEL) for b in flat]
    else:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(min(threads, len(flat))) as pool:
            done = list(pool.map(lambda b: zlib.compress(b, _LEVEL), flat))
    out, k = [], 0
    for bs in blocks:
        out.append(done[k:k + len(bs)])
        k += len(bs)
    return out


def _encoded(data: np.ndarray, compressed: list[bytes]) -> bytes:
    """The inline text of one array: base64(UInt64 header) + base64(compressed blocks)."""
    nbytes = data.nbytes
    last = nbytes - (len(compressed) - 1) * BLOCK_SIZE if compressed else 0
    header = np.array([len(compressed), BLOCK_SIZE, last] + [len(c) for c in compressed],
                      dtype="<u8")
    return base64.b64encode(header.tobytes()) + base64.b64encode(b"".join(compressed))


def write_vtu(
    path: str | Path,
    points: np.ndarray,
    cells: np.ndarray,
    point_data: dict[str, np.ndarray] | None = None,
    cell_data: dict[str, np.ndarray] | None = None,
) -> None:
    """Write an unstructured-grid file that ParaView (and ``meshio.read``) opens.

    Args:
        path: Output ``.vtu`` file.
        points: Node coordinates [m] ``shape=(n, 3)``.
        cells: Cells of one registered element ``shape=(m, nn)`` (Gmsh order; written in
            VTK order, ``Element.gmsh_to_vtk``, as the element's ``vtk_type``).
        point_data: Arrays ``shape=(n,)`` or ``(n, k)``.
        cell_data: Arrays ``shape=(m,)`` or ``(m, k)``.

    Raises:
        ValueError: an array of the wrong length or of a type VTK has no name for.
    """
    element = element_for_cells(cells)
    cells = np.asarray(cells)
    n, m = len(points), len(cells)
    conn = np.ascontiguousarray(cells[:, element.gmsh_to_vtk], dtype="<i8")
    sections = [
        ("Points", [_vtk_array("Points", np.asarray(points, dtype=np.float64), n)]),
        ("Cells", [(conn.ravel(), "Int64", 1),
                   (np.arange(1, m + 1, dtype="<i8") * element.n_nodes, "Int64", 1),
                   (np.full(m, element.vtk_type, dtype=np.uint8), "UInt8", 1)]),
        ("PointData", [_vtk_array(k, v, n) for k, v in (point_data or {}).items()]),
        ("CellData", [_vtk_array(k, v, m) for k, v in (cell_data or {}).items()]),
    ]
    names = {"Points": ["Points"], "Cells": ["connectivity", "offsets", "types"],
             "PointData": list(point_data or {}), "CellData": list(cell_data or {})}
    arrays = [a for _, sec in sections for a, _, _ in sec]
    compressed = iter(_compress_all(arrays, compression_threads()))

    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            f.write(b'<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" '
                    b'byte_order="LittleEndian" header_type="UInt64" '
                    b'compressor="vtkZLibDataCompressor">\n<UnstructuredGrid>\n'
                    + f'<Piece NumberOfPoints="{n}" NumberOfCells="{m}">\n'.encode())
            for tag, sec in sections:
                if not sec:
                    continue
                f.write(f"<{tag}>\n".encode())
                for name, (data, vtk_type, comps) in zip(names[tag], sec, strict=True):
                    # 1-D arrays without NumberOfComponents: read back 1-D (meshio)
                    nc = f' NumberOfComponents="{comps}"' if data.ndim == 2 else ""
                    f.write(f'<DataArray type="{vtk_type}" Name={quoteattr(name)}{nc} '
                            f'format="binary">'.encode())
                    f.write(_encoded(data, next(compressed)))
                    f.write(b"</DataArray>\n")
                f.write(f"</{tag}>\n".encode())
            f.write(b"</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")

    atomic_write(path, _write)


def piece_vtu_name(name: str, rank: int) -> str:
    """``source_0003_p1.vtu``: rank ``rank``'s piece of the VTU ``source_0003.pvtu``."""
    return f"{name.removesuffix('.pvtu')}_p{rank}.vtu"


def array_layout(arrays: dict[str, np.ndarray]) -> list[tuple[str, str, int]]:
    """``(name, VTK type, components)`` of each array, as a ``.pvtu`` lists them (the
    types and components ``write_vtu`` writes)."""
    out = []
    for k, v in arrays.items():
        _, vtk_type, comps = _vtk_array(k, v)
        out.append((k, vtk_type, comps))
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
