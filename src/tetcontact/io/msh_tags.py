"""The node tags of a Gmsh .msh file as written: the tags of ``$Nodes`` and the node tags
each element names, before any mapping to indices.

meshio maps an element's node tags to point indices through a lookup array indexed by
``tag - 1``; a tag 0 or a negative tag then indexes from the end (NumPy's negative
indices) and silently becomes another node. Reading the tags as written lets
``read_msh`` name an element that refers to a node the file does not define.

The file is walked section by section as meshio walks it (one line per section header,
binary payloads by their declared sizes), so this only runs on files meshio has already
read. Supported: MSH 2.2 and 4.1, ASCII and binary (native byte order, as meshio).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import BinaryIO, NamedTuple

import numpy as np

__all__ = ["NODES_PER_TYPE", "RawElementBlock", "RawTags", "Truncated", "read_raw_tags",
           "TET_TYPES"]

#: Gmsh element type numbers of the 4- and 10-node tetrahedra.
TET_TYPES = (4, 11)


class Truncated(ValueError):
    """A block's declared size runs past the end of its section or of the file: the file
    is truncated or corrupt (a valid file never does this)."""


class RawElementBlock(NamedTuple):
    """Consecutive elements of one Gmsh type, as written in the file.

    Attributes:
        gmsh_type: The Gmsh element type number (4 = tet4, 11 = tet10, 2 = triangle ...).
        element_tags: The elements' tags ``shape=(k,)`` int64.
        node_tags: The node tags each element names ``shape=(k, nodes_per_element)``.
    """

    gmsh_type: int
    element_tags: np.ndarray
    node_tags: np.ndarray


class RawTags(NamedTuple):
    """``node_tags`` ``shape=(n,)`` of ``$Nodes`` in file order and the element blocks."""

    node_tags: np.ndarray
    blocks: list[RawElementBlock]


#: Nodes per element of each Gmsh element type meshio reads (the MSH format's table,
#: Gmsh reference manual, "MSH file format"; checked against Gmsh's own
#: ``gmsh.model.mesh.getElementProperties`` in tests/io/test_msh_tags.py).
NODES_PER_TYPE: dict[int, int] = {
    1: 2, 2: 3, 3: 4, 4: 4, 5: 8, 6: 6, 7: 5, 8: 3, 9: 6, 10: 9, 11: 10, 12: 27, 13: 18,
    14: 14, 15: 1, 16: 8, 17: 20, 18: 15, 19: 13, 21: 10, 23: 15, 25: 21, 26: 4, 27: 5,
    28: 6, 29: 20, 30: 35, 31: 56, 36: 16, 37: 25, 38: 36, 42: 28, 43: 36, 44: 45, 45: 55,
    46: 66, 47: 49, 48: 64, 49: 81, 50: 100, 51: 121, 62: 7, 63: 8, 64: 9, 65: 10, 66: 11,
    71: 84, 72: 120, 73: 165, 74: 220, 75: 286, 90: 40, 91: 75, 92: 64, 93: 125, 94: 216,
    95: 343, 96: 512, 97: 729, 98: 1000, 106: 126, 107: 196, 108: 288, 109: 405, 110: 550,
}


def _nodes_per_element(gmsh_type: int) -> int:
    try:
        return NODES_PER_TYPE[int(gmsh_type)]
    except KeyError:
        # meshio reads none of these either, so a file that got here does not have one
        raise Truncated(f"element type {int(gmsh_type)} is not a Gmsh element type "
                        "meshio reads") from None


def _fromfile(f: BinaryIO, dtype, count: int) -> np.ndarray:
    """``np.fromfile`` that refuses a count beyond the bytes left (a corrupt count would
    otherwise allocate that much first)."""
    dtype = np.dtype(dtype)
    left = os.fstat(f.fileno()).st_size - f.tell()
    if count < 0 or count * dtype.itemsize > left:
        raise Truncated(f"a block of {count} values runs past the end of the file")
    return np.fromfile(f, dtype, count)


def _skip_to_end(f: BinaryIO, name: str) -> None:
    end = f"$End{name}".encode()
    for line in f:
        if line.strip() == end:
            return


def _ascii_ints(f: BinaryIO, name: str) -> np.ndarray:
    """Every whitespace-separated token up to ``$End<name>`` as int64 (floats -> error)."""
    tokens = b"".join(_ascii_lines(f, name)).split()
    return np.array(tokens, dtype=np.int64) if tokens else np.zeros(0, dtype=np.int64)


def _ascii_lines(f: BinaryIO, name: str) -> list[bytes]:
    """The lines up to ``$End<name>`` (which is read and dropped)."""
    end = f"$End{name}".encode()
    lines = []
    for line in f:
        if line.strip() == end:
            break
        lines.append(line)
    return lines


def _nodes22_ascii(f: BinaryIO) -> np.ndarray:
    lines = _ascii_lines(f, "Nodes")
    n = int(lines[0])
    tokens = b"".join(lines[1:]).split()
    return np.array(tokens[0: 4 * n: 4], dtype=np.int64)


def _elements22_ascii(f: BinaryIO) -> list[RawElementBlock]:
    """``id type ntags tag... node...`` per line; the nodes are the line's last tokens (as
    meshio reads them), as many as the type has."""
    lines = _ascii_lines(f, "Elements")
    m = int(lines[0])
    if m == 0:
        return []
    body = b"".join(lines[1:])
    buf = np.frombuffer(body, dtype=np.uint8)
    sep = (buf == 32) | (buf == 9) | (buf == 13) | (buf == 10)
    starts = ~sep & np.concatenate(([True], sep[:-1]))
    line_of = np.cumsum(buf == 10)[starts]
    per_line = np.bincount(line_of)
    per_line = per_line[per_line > 0][:m]
    tokens = np.array(body.split()[: int(per_line.sum())], dtype=np.int64)
    offset = np.concatenate(([0], np.cumsum(per_line)[:-1]))
    kind = tokens[offset + 1]
    end = offset + per_line
    runs = np.flatnonzero(np.diff(kind)) + 1
    blocks = []
    for lo, hi in zip(np.r_[0, runs], np.r_[runs, kind.size], strict=True):
        nn = _nodes_per_element(int(kind[lo]))
        if (per_line[lo:hi] < 3 + nn).any():
            raise ValueError(f"an element of type {int(kind[lo])} with too few nodes")
        rows = end[lo:hi, None] - nn + np.arange(nn)
        blocks.append(RawElementBlock(int(kind[lo]), tokens[offset[lo:hi]], tokens[rows]))
    return blocks


def _elements22_binary(f: BinaryIO) -> list[RawElementBlock]:
    m = int(f.readline())
    blocks, done = [], 0
    while done < m:
        kind, k, ntags = (int(v) for v in _fromfile(f, np.int32, 3))
        nn = _nodes_per_element(kind)
        data = _fromfile(f, np.int32, k * (1 + ntags + nn)).reshape(k, -1)
        blocks.append(RawElementBlock(kind, data[:, 0].astype(np.int64),
                                      data[:, 1 + ntags:].astype(np.int64)))
        done += k
    _skip_to_end(f, "Elements")
    return blocks


def _nodes41(f: BinaryIO, binary: bool, size_t: np.dtype) -> np.ndarray:
    if not binary:
        lines = _ascii_lines(f, "Nodes")
        tokens = b"".join(lines).split()
        n_blocks, pos, tags = int(tokens[0]), 4, []
        for _ in range(n_blocks):
            parametric, k = int(tokens[pos + 2]), int(tokens[pos + 3])
            if parametric or k < 0:
                raise ValueError("parametric nodes or a negative count")
            if pos + 4 + 4 * k > len(tokens):
                raise Truncated(f"a block of {k} nodes runs past $EndNodes")
            tags.append(np.array(tokens[pos + 4: pos + 4 + k], dtype=np.int64))
            pos += 4 + 4 * k  # header, k tags, 3 k coordinates
        return np.concatenate(tags) if tags else np.zeros(0, dtype=np.int64)
    n_blocks = int(_fromfile(f, size_t, 4)[0])
    tags = []
    for _ in range(n_blocks):
        parametric = int(_fromfile(f, np.int32, 3)[2])
        k = int(_fromfile(f, size_t, 1)[0])
        if parametric:
            raise ValueError("parametric nodes")
        tags.append(_fromfile(f, size_t, k).astype(np.int64))
        f.seek(24 * k, 1)  # the coordinates, 3 float64 each
    _skip_to_end(f, "Nodes")
    return np.concatenate(tags) if tags else np.zeros(0, dtype=np.int64)


def _elements41(f: BinaryIO, binary: bool, size_t: np.dtype) -> list[RawElementBlock]:
    blocks = []
    if not binary:
        tokens = _ascii_ints(f, "Elements")
        pos = 4
        for _ in range(int(tokens[0])):
            if pos + 4 > tokens.size:
                raise ValueError("element blocks run past $EndElements")
            kind, k = int(tokens[pos + 2]), int(tokens[pos + 3])
            if k < 0:
                raise ValueError("a negative element count")
            nn = _nodes_per_element(kind)
            if pos + 4 + k * (1 + nn) > tokens.size:
                raise Truncated(f"a block of {k} elements runs past $EndElements")
            data = tokens[pos + 4: pos + 4 + k * (1 + nn)].reshape(k, 1 + nn)
            blocks.append(RawElementBlock(kind, data[:, 0], data[:, 1:]))
            pos += 4 + k * (1 + nn)
        return blocks
    n_blocks = int(_fromfile(f, size_t, 4)[0])
    for _ in range(n_blocks):
        kind = int(_fromfile(f, np.int32, 3)[2])
        k = int(_fromfile(f, size_t, 1)[0])
        nn = _nodes_per_element(kind)
        # size_t tags beyond 2**63 wrap to negative int64: still "not a node of the file"
        data = _fromfile(f, size_t, k * (1 + nn)).astype(np.int64).reshape(k, 1 + nn)
        blocks.append(RawElementBlock(kind, data[:, 0], data[:, 1:]))
    _skip_to_end(f, "Elements")
    return blocks


def read_raw_tags(path: Path | str) -> RawTags:
    """The node tags of ``$Nodes`` and of every element, as written in ``path``.

    Args:
        path: A Gmsh .msh file (2.2 or 4.1, ASCII or binary) that meshio has read.

    Returns:
        RawTags with the node tags in file order and the element blocks in file order.

    Raises:
        ValueError, IndexError, KeyError: the file's structure is not what meshio read.
    """
    node_tags = np.zeros(0, dtype=np.int64)
    blocks: list[RawElementBlock] = []
    version, binary, size_t = "", False, np.dtype(np.uint64)
    with open(path, "rb") as f:
        for line in f:
            name = line.strip().decode("ascii", "replace")
            if not name.startswith("$") or name.startswith("$End"):
                continue
            name = name[1:]
            if name == "MeshFormat":
                head = f.readline().split()
                version, binary = head[0].decode(), head[1] != b"0"
                size_t = np.dtype(f"u{int(head[2])}")
                _skip_to_end(f, name)
            elif name == "Nodes" and version.startswith("2"):
                if binary:
                    n = int(f.readline())
                    rows = _fromfile(f, np.dtype([("tag", np.int32), ("x", np.float64, 3)]), n)
                    node_tags = rows["tag"].astype(np.int64)
                    _skip_to_end(f, name)
                else:
                    node_tags = _nodes22_ascii(f)
            elif name == "Elements" and version.startswith("2"):
                blocks = _elements22_binary(f) if binary else _elements22_ascii(f)
            elif name == "Nodes":
                node_tags = _nodes41(f, binary, size_t)
            elif name == "Elements":
                blocks = _elements41(f, binary, size_t)
            else:
                _skip_to_end(f, name)
    return RawTags(node_tags=node_tags, blocks=blocks)
