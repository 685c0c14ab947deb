"""Reading Gmsh .msh files (2.2 and 4.1, ASCII and binary) into a TetMesh via meshio.

Gmsh itself is never imported here, so reading works without Gmsh's system libraries.
A file is refused, never repaired, unless it describes one valid tet mesh: node tags as
written (``msh_tags``), no repeated tets or nodes within a tet, no coincident nodes, no
3-D cells other than tets (docs/reliability.md, "Mesh validity").
"""

from __future__ import annotations

import contextlib
import io
import logging
import warnings
from pathlib import Path

import numpy as np

from tetcontact.elements import ELEMENTS, element_for_cells
from tetcontact.errors import InputError
from tetcontact.mesh.boundary import boundary_faces, orient_like_boundary
from tetcontact.mesh.checks import (
    find_coincident_nodes,
    find_overlapping_cells,
    find_repeated_cells,
    find_repeated_nodes,
    find_split_mid_edges,
    orient_and_check,
)
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["read_msh", "MeshFileError"]


class MeshFileError(InputError):
    """A problem with a mesh file: ``what`` is wrong, in ``file`` (at ``where``, e.g.
    ``"element 12"``, when known). The message is ``<what> (<file>[, <where>])``."""

    def __init__(self, what: str, file: Path | str, where: str = ""):
        self.what, self.file, self.where = what, str(file), where
        super().__init__(f"{what} ({self.file}{', ' + where if where else ''})")

    def named_by(self, scenario_name: str, key: str, display: str | None = None) -> InputError:
        """The same error, also naming the scenario key that points at the file (shown as
        ``display``, e.g. the name as written in the scenario)."""
        where = f", {self.where}" if self.where else ""
        return InputError(f"{self.what} ({display or self.file}{where}; named by "
                          f"{scenario_name}, {key})")

#: Node tags may be sparse, up to MAX_TAG_RATIO * n + MAX_TAG_SLACK (meshio allocates a
#: look-up table as long as the largest tag).
MAX_TAG_RATIO = 100
MAX_TAG_SLACK = 10**7

_TOPO_DIM = {
    "vertex": 0,
    "line": 1,
    "line3": 1,
    "triangle": 2,
    "triangle6": 2,
    "quad": 2,
    "quad8": 2,
    "quad9": 2,
    "tetra": 3,
    "tetra10": 3,
    "hexahedron": 3,
    "wedge": 3,
    "pyramid": 3,
}
# meshio stores tetra10 in VTK order (mid-edge 8 = (1,3), 9 = (2,3)); Gmsh order swaps them.
_TETRA = {e.meshio_type: e for e in ELEMENTS.values() if e.dim == 3}


def _read_raw(path: Path):
    import meshio.gmsh

    sink = io.StringIO()
    logger = logging.getLogger("meshio")
    old_level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        with (
            warnings.catch_warnings(),
            contextlib.redirect_stdout(sink),
            contextlib.redirect_stderr(sink),
        ):
            warnings.simplefilter("ignore")
            return meshio.gmsh.read(str(path))
    # meshio raises many types (ReadError, ValueError, struct.error, ...) and its generic
    # reader even calls sys.exit; all of them mean "not a readable .msh file".
    except (Exception, SystemExit) as exc:
        text = "" if isinstance(exc, SystemExit) else str(exc).strip()
        detail = text.splitlines()[0][:120] if text else ""
        raise MeshFileError("not a valid Gmsh .msh file, or truncated/corrupt"
                            + (f": {detail}" if detail else ""), path) from None
    finally:
        logger.setLevel(old_level)


def _physical_names(field_data) -> dict[tuple[int, int], str]:
    names: dict[tuple[int, int], str] = {}
    for name, value in field_data.items():
        value = np.asarray(value).ravel()
        if value.size >= 2:
            names[(int(value[1]), int(value[0]))] = str(name)
    return names


def read_msh(path) -> TetMesh:
    """Read a tetrahedral mesh from a Gmsh .msh file.

    Only tetra/tetra10 cells form the mesh; nodes are renumbered to those used by the
    tets (in file order). Physical groups of every dimension become ``node_groups`` (named
    from $PhysicalNames, unnamed ones ``"tag_N"``), triangle groups also ``face_groups``
    (reoriented outward where they lie on the boundary). Tets are reoriented to positive
    volume by ``orient_and_check``.

    Args:
        path: The .msh file.

    Returns:
        TetMesh with node order as in the file.

    Raises:
        InputError: missing/unreadable/corrupt file, no tetrahedra, mixed tet4/tet10,
            3-D cells other than tetrahedra, an element naming a node tag that ``$Nodes``
            does not define (or a node tag defined twice), repeated tets, coincident nodes,
            non-finite coordinates or degenerate tets (one line naming the file and the
            element or node).
    """
    path = Path(path)
    if not path.is_file():
        raise MeshFileError("mesh file does not exist", path)
    # the tags as written, before meshio: it would map bad tags to other nodes, and a huge
    # tag makes it allocate a look-up table of that many entries
    node_tags = _check_node_references(path, strict=False)
    raw = _read_raw(path)
    try:
        if node_tags is None:  # meshio read what the walk could not: say why
            node_tags = _check_node_references(path, strict=True)
        return _to_tetmesh(raw, path, node_tags)
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - meshio accepted data that make no sense
        raise MeshFileError(f"inconsistent mesh data: {type(exc).__name__}: "
                            f"{str(exc).splitlines()[0][:120] if str(exc) else ''}",
                            path) from None


def _to_tetmesh(raw, path: Path, node_tags: np.ndarray | None = None) -> TetMesh:
    points = np.asarray(raw.points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise MeshFileError("no usable node coordinates", path)
    if points.shape[1] == 2:
        points = np.column_stack([points, np.zeros(len(points))])
    names = _physical_names(raw.field_data)
    physical = raw.cell_data.get("gmsh:physical")

    others: dict[str, int] = {}
    for block in raw.cells:
        if block.dim == 3 and block.type not in _TETRA:
            others[block.type] = others.get(block.type, 0) + len(block.data)
    if others:
        listed = ", ".join(f"{n} {kind}" for kind, n in others.items())
        raise MeshFileError(f"the mesh has 3-D cells other than tetrahedra ({listed}); only "
                            "tetrahedra (tetra, tetra10) are supported: convert or remove them",
                            path)

    tet_blocks = []
    # (dim, tag, type, connectivity); a group that can only give nodes (not a face
    # group: dim != 2) is kept as its valid rows' nodes (one column), not its cells
    grouped: list[tuple[int, int, str, np.ndarray]] = []
    n_file = len(points)
    data = rows = None
    for i, block in enumerate(raw.cells):
        data = np.asarray(block.data, dtype=np.int64)
        if block.type in _TETRA:
            data = data[:, _TETRA[block.type].vtk_to_gmsh]
            tet_blocks.append((block.type, data))
        dim = _TOPO_DIM.get(block.type)
        if dim is None or physical is None:
            continue
        tags = np.asarray(physical[i], dtype=np.int64).ravel()
        for tag in np.unique(tags):
            if tag > 0:
                rows = data[tags == tag]
                if dim != 2:
                    rows = rows[(rows >= 0).all(axis=1) & (rows < n_file).all(axis=1)]
                    rows = _unique_nodes(rows, n_file)[:, None]
                grouped.append((dim, int(tag), block.type, rows))
    del data, rows
    # the file's blocks are copied out: dropped before the checks (the caller keeps
    # ``raw`` alive through this function)
    raw.cells = []
    raw.cell_data = {}

    if not tet_blocks:
        raise MeshFileError("the mesh contains no tetrahedra (tetra or tetra10 cells)", path)
    kinds = {kind for kind, _ in tet_blocks}
    if len(kinds) > 1:
        raise MeshFileError("the mesh mixes tet4 and tet10 elements", path)
    tets = (tet_blocks[0][1] if len(tet_blocks) == 1
            else np.concatenate([data for _, data in tet_blocks]))
    del tet_blocks
    if tets.min() < 0 or tets.max() >= len(points):
        raise MeshFileError("elements refer to nodes that are not in the file", path)
    used = _unique_nodes(tets, len(points))
    index = np.full(len(points), -1, dtype=np.int64)
    index[used] = np.arange(used.size)
    points = points[used]
    tets = index[tets]
    try:
        cells = orient_and_check(points, tets)
    except InputError as exc:
        text = str(exc)
        element = text.split(" ")[1] if text.startswith("element ") else ""
        raise MeshFileError(text, path, f"element {element}" if element else "") from None
    del tets
    if node_tags is None or len(node_tags) != len(index):
        node_tags = None
    _check_connectivity(points, cells, used if node_tags is None else node_tags[used], path,
                        tagged=node_tags is not None)

    node_groups: dict[str, list[np.ndarray]] = {}
    face_groups: dict[str, list[np.ndarray]] = {}
    facet = element_for_cells(cells).facet
    for dim, tag, kind, data in grouped:
        name = names.get((dim, tag), f"tag_{tag}")
        data = data[(data >= 0).all(axis=1) & (data < len(index)).all(axis=1)]
        mapped = index[data]
        nodes = mapped[mapped >= 0]
        node_groups.setdefault(name, []).append(nodes.ravel())
        if kind == facet.meshio_type:
            face_groups.setdefault(name, []).append(mapped[(mapped >= 0).all(axis=1)])
    mesh = TetMesh(
        points=points,
        cells=cells,
        node_groups={k: _unique_nodes(np.concatenate(v), used.size)
                     for k, v in node_groups.items()},
    )
    if face_groups:
        # one boundary extraction for all groups, kept on the mesh for later users
        bnd = boundary_faces(mesh)
        mesh.face_groups = {k: orient_like_boundary(cells, np.concatenate(v), boundary=bnd)
                            for k, v in face_groups.items()}
    return mesh


def _unique_nodes(nodes: np.ndarray, n: int) -> np.ndarray:
    """``np.unique(nodes)`` for node indices in ``0..n-1``, by marking (int64, sorted)."""
    mark = np.zeros(n, dtype=bool)
    mark[nodes.ravel()] = True
    return np.flatnonzero(mark)


def _check_node_references(path: Path, strict: bool) -> np.ndarray | None:
    """Refuse an element that names a node tag ``$Nodes`` does not define, or a node tag
    defined twice (meshio would silently use another node for either).

    With ``strict=False`` (the file did not read) a file whose structure cannot be walked
    is left to the caller's message (returns None).

    Returns:
        The node tags of ``$Nodes`` in file order (meshio's point order) ``shape=(n,)``.
    """
    from tetcontact.io.msh_tags import TET_TYPES, Truncated, read_raw_tags

    try:
        tags = read_raw_tags(path)
    except Truncated as exc:  # before meshio tries to allocate the declared size
        raise MeshFileError(f"not a valid Gmsh .msh file, or truncated/corrupt: {exc}",
                            path) from None
    except Exception:  # noqa: BLE001 - any failure to walk the file
        if strict:
            raise
        return None
    node_tags = np.sort(tags.node_tags)
    if node_tags.size and node_tags[0] < 1:
        raise MeshFileError(f"node tag {int(node_tags[0])} in $Nodes is not a positive "
                            "integer", path, f"node tag {int(node_tags[0])}")
    if node_tags.size and node_tags[-1] > MAX_TAG_RATIO * node_tags.size + MAX_TAG_SLACK:
        raise MeshFileError(f"node tags go up to {int(node_tags[-1])} for {node_tags.size} "
                            f"nodes; reading needs a table of that many entries: renumber the "
                            "nodes 1 to n", path, f"node tag {int(node_tags[-1])}")
    twice = node_tags[1:][node_tags[1:] == node_tags[:-1]]
    if twice.size:
        raise MeshFileError(f"node tag {int(twice[0])} is defined twice in $Nodes "
                            f"({np.unique(twice).size} tag(s) in all)", path,
                            f"node tag {int(twice[0])}")
    top = int(node_tags[-1]) if node_tags.size else 0
    defined = np.zeros(top + 1, dtype=bool) if 0 <= top <= 10 * node_tags.size + 1000 else None
    if defined is not None:
        defined[node_tags[node_tags >= 0]] = True
    tet, first, count = 0, None, 0
    for block in tags.blocks:
        if defined is not None:  # dense tags (Gmsh writes 1..n): a table look-up
            t = block.node_tags
            inside = (t >= 0) & (t <= top)
            known = inside & defined[np.where(inside, t, 0)]
        else:
            pos = np.searchsorted(node_tags, block.node_tags).clip(0, max(node_tags.size - 1, 0))
            known = (node_tags[pos] == block.node_tags) if node_tags.size else \
                np.zeros(block.node_tags.shape, dtype=bool)
        bad = ~known.all(axis=1)
        count += int(bad.sum())
        if first is None and bad.any():
            row = int(np.argmax(bad))
            first = (block, row, tet + row, int(block.node_tags[row][~known[row]][0]))
        if block.gmsh_type in TET_TYPES:
            tet += block.node_tags.shape[0]
    if first is not None:
        block, row, tet_index, node = first
        if block.gmsh_type in TET_TYPES:
            what = where = f"element {tet_index}"
        else:
            where = f"element tag {int(block.element_tags[row])}"
            what = f"{where} (Gmsh type {block.gmsh_type})"
        raise MeshFileError(f"{what} refers to node tag {node}, which $Nodes does not define "
                            f"({count} element(s) in all refer to undefined nodes)", path, where)
    return tags.node_tags


def _check_connectivity(points: np.ndarray, cells: np.ndarray, label: np.ndarray,
                        path: Path, tagged: bool) -> None:
    """Refuse repeated tets and coincident nodes, naming the element or node.

    ``points`` and ``cells`` are renumbered to the used nodes; ``label`` gives each used
    node's name in the file: its tag (``tagged``) or its index in file order from 0.
    """
    name = "node tag" if tagged else "node"
    twice = find_repeated_nodes(cells)
    if twice.size:
        e, node = (int(v) for v in twice[0])
        raise MeshFileError(f"element {e} names {name} {int(label[node])} twice "
                            f"({len(twice)} such element(s) in all)", path, f"element {e}")
    split = find_split_mid_edges(cells)
    if split.size:
        e, f, a, b = (int(v) for v in split[0])
        raise MeshFileError(f"elements {e} and {f} share the edge from {name} {int(label[a])} "
                            f"to {int(label[b])} but give it different mid-edge nodes "
                            f"({len(split)} such edge(s)); the elements are not connected "
                            "along it: use one mid-edge node per edge", path, f"element {e}")
    repeated = find_repeated_cells(cells)
    if repeated.size:
        first, again = (int(v) for v in repeated[0])
        raise MeshFileError(f"element {again} repeats element {first} (the same corner "
                            f"nodes; {len(repeated)} repeated element(s) in all); a repeated "
                            "tet hides the boundary: remove the copies", path,
                            f"element {again}")
    folded = find_overlapping_cells(cells)
    if folded.size:
        first, other = (int(v) for v in folded[0])
        raise MeshFileError(f"elements {first} and {other} share a face and lie on the same "
                            f"side of it, so they overlap ({len(folded)} such pair(s)); the "
                            "mesh is folded or has a second layer of elements: remesh the "
                            "region", path, f"element {other}")
    pairs = find_coincident_nodes(points, cells)
    if pairs.size:
        i, j = (int(v) for v in pairs[0])
        a, b = int(label[i]), int(label[j])
        names = f"nodes with tags {a} and {b}" if tagged else f"nodes {a} and {b} (from 0)"
        x = ", ".join(f"{c:.6g}" for c in points[i])
        raise MeshFileError(
            f"{names} are at the same point ({x}) m but are separate nodes ({len(pairs)} "
            "such pair(s)); the elements on either side are not connected, so the body is "
            "cracked: merge the duplicate nodes (in Gmsh: Coherence Mesh)", path,
            f"{name} {a}")
