"""Tetrahedral meshes of simple solids through the Gmsh Python API (OpenCASCADE kernel).

Gmsh is imported lazily (``gmsh_api()``) so that reading meshes never needs it. Every
generator runs Gmsh single-threaded with a fixed seed and the Delaunay 3D algorithm, so
the same parameters and Gmsh version give the same mesh. The element size is governed by
one background field only (the Mesh.MeshSizeFromPoints / FromCurvature /
ExtendFromBoundary sources are switched off): ``size`` everywhere, or with a
``Refinement`` a Distance + Threshold field that is ``refine.size`` within
``refine.radius`` of ``refine.point`` and grows linearly to ``size`` over a further
``2 * (size - refine.size)``.

Before Gmsh runs, ``tetcontact.mesh.limits.check_shape`` checks the parameters and
estimates the element count (refused above ``max_elements``, default 2 x 10^7). The
generators mesh in a child process (``tetcontact.mesh.isolated``), so that SIGINT and
SIGTERM stop meshing at once; Gmsh's own failures are reported as ``MeshParamError``
(an ``InputError``) with the likely cause.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import json
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np

from tetcontact.elements import element_for_faces, element_of_order
from tetcontact.errors import InputError, MissingDependencyError
from tetcontact.mesh.boundary import extract_boundary, orient_like_boundary
from tetcontact.mesh.checks import orient_and_check
from tetcontact.mesh.isolated import ChildDied, keep_signal_handlers, run_isolated
from tetcontact.mesh.limits import (
    DEFAULT_MAX_ELEMENTS,
    MeshParamError,
    as_length,
    as_vector3,
    check_shape,
)
from tetcontact.mesh.tetmesh import TetMesh

__all__ = [
    "Refinement",
    "gmsh_api",
    "generate_sphere",
    "generate_hemisphere",
    "generate_box",
    "generate_cylinder",
    "generate_cached",
    "read_cached",
    "write_msh",
    "cache_dir",
    "SHAPES",
    "DEFAULT_MAX_ELEMENTS",
]

# Shared libraries the gmsh wheel links against, and the Debian packages providing them.
_DEBIAN_PACKAGES = {
    "libGLU": "libglu1-mesa",
    "libXcursor": "libxcursor1",
    "libXft": "libxft2",
    "libXinerama": "libxinerama1",
    "libGL": "libgl1",
    "libX11": "libx11-6",
    "libXrender": "libxrender1",
    "libXext": "libxext6",
    "libXfixes": "libxfixes3",
    "libfontconfig": "libfontconfig1",
    "libgomp": "libgomp1",
}
_ALL_PACKAGES = "libglu1-mesa libxcursor1 libxft2 libxinerama1 libgl1"

_VERTEX_TYPE = 15

# The cache file ``generate_cached`` asks ``_meshed`` to read or write: set around a
# generator call, so that a cached mesh passes the very checks a new one does.
_CACHE_FILE: contextvars.ContextVar[Path | None] = contextvars.ContextVar(
    "tetcontact_mesh_cache_file", default=None)
# Set by ``read_cached``: a mesh not in the cache is not generated (``_NotCached``).
_CACHE_ONLY: contextvars.ContextVar[bool] = contextvars.ContextVar(
    "tetcontact_mesh_cache_only", default=False)


class _NotCached(Exception):
    """The mesh ``read_cached`` asked for is not in the cache."""


class Refinement(NamedTuple):
    """Local mesh refinement: element size ``size`` [m] within ``radius`` [m] of ``point``."""

    point: tuple[float, float, float]
    radius: float
    size: float


def _missing_library_message(exc: BaseException) -> str:
    text = str(exc)
    libs = sorted(set(re.findall(r"(lib[A-Za-z0-9_+\-]+)\.so[.0-9]*", text)))
    if not libs:
        if isinstance(exc, ModuleNotFoundError):
            return (
                "mesh generation needs the gmsh Python package, which is not installed "
                "(pip install gmsh)"
            )
        return f"mesh generation needs gmsh, which failed to load: {text.splitlines()[0]}"
    found = [_DEBIAN_PACKAGES[k] for k in _DEBIAN_PACKAGES if any(lib == k for lib in libs)]
    packages = " ".join(dict.fromkeys(found)) if found else _ALL_PACKAGES
    return (
        f"mesh generation needs gmsh, which cannot load the shared libraries "
        f"{', '.join(lib + '.so' for lib in libs)}; install them, e.g. on Debian/Ubuntu: "
        f"apt-get install {packages} (full set: {_ALL_PACKAGES})"
    )


def gmsh_api():
    """Import and return the ``gmsh`` module.

    Raises:
        MissingDependencyError: gmsh is not installed or its shared libraries are missing
            (the one-line message names them and the Debian packages to install).
    """
    try:
        import gmsh
    except (OSError, ImportError) as exc:
        raise MissingDependencyError(_missing_library_message(exc)) from None
    return gmsh


@contextlib.contextmanager
def _session() -> Iterator:
    gmsh = gmsh_api()
    with keep_signal_handlers():  # gmsh.initialize resets SIGTERM at C level
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        opt = gmsh.option.setNumber
        opt("General.Terminal", 0)
        opt("General.Verbosity", 1)
        opt("General.NumThreads", 1)
        opt("Mesh.MaxNumThreads1D", 1)
        opt("Mesh.MaxNumThreads2D", 1)
        opt("Mesh.MaxNumThreads3D", 1)
        opt("Mesh.RandomSeed", 1)
        opt("Mesh.Algorithm", 6)  # Frontal-Delaunay 2D
        opt("Mesh.Algorithm3D", 1)  # Delaunay 3D (deterministic single-threaded)
        opt("Mesh.MeshSizeFromPoints", 0)
        opt("Mesh.MeshSizeFromCurvature", 0)
        opt("Mesh.MeshSizeExtendFromBoundary", 0)
        opt("Mesh.HighOrderOptimize", 0)
        opt("Mesh.SecondOrderLinear", 0)  # mid-edge nodes on the true (curved) geometry
        gmsh.model.add("tetcontact")
        yield gmsh
    finally:
        with keep_signal_handlers():
            gmsh.finalize()


def _likely_cause(message: str) -> str:
    text = message.lower()
    if "opencascade" in text or "wire" in text:
        return ("a dimension too small or too large for OpenCASCADE's absolute tolerances, "
                "or a degenerate shape")
    if "overlapping" in text or "boundary mesh" in text or "no tetrahedra" in text:
        return "an element size too large for the body, or a body too thin for the size"
    return "the element size or a dimension of the body"


def _gmsh_failure(shape: str, exc: Exception) -> MeshParamError:
    """Gmsh's exception (always the plain ``Exception``) as a one-line input error."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return MeshParamError(f"Gmsh could not mesh the {shape}: {text}; likely cause: "
                          f"{_likely_cause(text)}")


def _meshed(shape: str, build, **kwargs) -> TetMesh:
    """``build(**kwargs)`` (a Gmsh job) in a child process, Gmsh errors as input errors.

    Called by every generator after its parameter checks; inside ``generate_cached`` the
    mesh comes from (or goes to) the cache file there.
    """
    path = _CACHE_FILE.get()
    if path is None:
        return _built(shape, build, kwargs)
    from tetcontact.io.msh import read_msh

    if path.exists():
        try:
            return read_msh(path)
        except InputError:
            pass  # a damaged cache entry is regenerated below
    if _CACHE_ONLY.get():
        raise _NotCached(path)
    mesh = _built(shape, build, kwargs)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.stem}.{os.getpid()}.tmp.msh"
    try:
        write_msh(mesh, tmp, version="4.1", binary=True)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    return read_msh(path)


def _built(shape: str, build, kwargs: dict) -> TetMesh:
    try:
        return run_isolated(_guarded, shape, build, kwargs)
    except RuntimeError as exc:  # an unexpected error inside the child
        raise _gmsh_failure(shape, exc) from None
    except ChildDied as exc:
        if exc.signal in ("SIGSEGV", "SIGBUS", "SIGFPE", "SIGABRT", "SIGILL"):
            raise MeshParamError(f"Gmsh crashed ({exc.signal}) meshing the {shape}; likely "
                                 "cause: the element size or a dimension of the body") from None
        raise


def _guarded(shape: str, build, kwargs: dict) -> TetMesh:
    try:
        return build(**kwargs)
    except MeshParamError:
        raise
    except InputError as exc:  # e.g. orient_and_check on a degenerate Gmsh mesh
        raise _gmsh_failure(shape, exc) from None
    except Exception as exc:
        if type(exc) is Exception:  # what the gmsh module raises
            raise _gmsh_failure(shape, exc) from None
        raise


def _check_common(size, order, refine) -> tuple[float, int, Refinement | None]:
    size = as_length(size, "size")
    if order not in (1, 2):
        raise MeshParamError(f"order must be 1 or 2, got {order!r}", "order")
    if refine is not None:
        if not isinstance(refine, Refinement):
            refine = Refinement(*refine)
        refine = Refinement(
            tuple(as_vector3(refine.point, "refine.point")),
            as_length(refine.radius, "refine.radius"),
            as_length(refine.size, "refine.size"),
        )
    return size, int(order), refine


def _set_size_field(gmsh, size: float, refine: Refinement | None) -> None:
    field = gmsh.model.mesh.field
    const = field.add("MathEval")
    field.setString(const, "F", repr(size))
    fields = [const]
    small = size
    if refine is not None:
        point = gmsh.model.occ.addPoint(*refine.point)
        gmsh.model.occ.synchronize()
        dist = field.add("Distance")
        field.setNumbers(dist, "PointsList", [point])
        thr = field.add("Threshold")
        field.setNumber(thr, "InField", dist)
        field.setNumber(thr, "SizeMin", refine.size)
        field.setNumber(thr, "SizeMax", size)
        field.setNumber(thr, "DistMin", refine.radius)
        field.setNumber(thr, "DistMax", refine.radius + 2.0 * abs(size - refine.size))
        fields.append(thr)
        small = min(size, refine.size)
    both = field.add("Min")
    field.setNumbers(both, "FieldsList", fields)
    field.setAsBackgroundMesh(both)
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
    gmsh.option.setNumber("Mesh.MeshSizeMax", max(size, small))


def _mesh_and_extract(gmsh, order: int, groups: dict[str, tuple[int, list[int]]]) -> TetMesh:
    """Add physical groups, mesh in 3D at ``order`` and convert to a TetMesh."""
    for name, (dim, tags) in groups.items():
        gmsh.model.addPhysicalGroup(dim, tags, name=name)
    gmsh.model.mesh.generate(3)
    if order == 2:
        gmsh.model.mesh.setOrder(2)
    return _extract(gmsh, order)


def _extract(gmsh, order: int) -> TetMesh:
    element = element_of_order(order)
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    node_tags = np.asarray(node_tags, dtype=np.int64)
    if node_tags.size == 0 or len(gmsh.model.mesh.getElementsByType(element.gmsh_type)[0]) == 0:
        raise Exception("the mesh has no tetrahedra")  # as Gmsh's own errors, see _guarded
    by_tag = np.zeros((node_tags.max() + 1, 3))
    by_tag[node_tags] = np.asarray(coords).reshape(-1, 3)
    _, tet_nodes = gmsh.model.mesh.getElementsByType(element.gmsh_type)
    tets = np.asarray(tet_nodes, dtype=np.int64).reshape(-1, element.n_nodes)
    used = np.unique(tets)
    index = np.full(by_tag.shape[0], -1, dtype=np.int64)
    index[used] = np.arange(used.size)
    points = by_tag[used]
    cells = orient_and_check(points, index[tets])

    node_groups: dict[str, np.ndarray] = {}
    face_groups: dict[str, np.ndarray] = {}
    width = element.facet.n_nodes
    bnd = None  # boundary faces, extracted once for all face groups
    for dim, ptag in gmsh.model.getPhysicalGroups():
        name = gmsh.model.getPhysicalName(dim, ptag) or f"tag_{ptag}"
        nodes, _ = gmsh.model.mesh.getNodesForPhysicalGroup(dim, ptag)
        mapped = index[np.asarray(nodes, dtype=np.int64)]
        node_groups[name] = np.unique(mapped[mapped >= 0])
        if dim == 2:
            tris = [
                np.asarray(gmsh.model.mesh.getElementsByType(element.facet.gmsh_type, tag)[1])
                for tag in gmsh.model.getEntitiesForPhysicalGroup(dim, ptag)
            ]
            faces = index[np.concatenate(tris).astype(np.int64).reshape(-1, width)]
            if bnd is None:
                bnd = extract_boundary(cells)
            face_groups[name] = orient_like_boundary(cells, faces[(faces >= 0).all(axis=1)],
                                                     boundary=bnd)
    return TetMesh(points, cells, node_groups, face_groups)


def _surface_centers(gmsh, volume_tag: int) -> dict[int, np.ndarray]:
    surfaces = gmsh.model.getBoundary([(3, volume_tag)], oriented=False)
    return {tag: np.asarray(gmsh.model.occ.getCenterOfMass(2, tag)) for _, tag in surfaces}


def _refine_tuple(refine: Refinement | None):
    return None if refine is None else (refine.point, refine.radius, refine.size)


def generate_sphere(center=(0.0, 0.0, 0.0), radius=1.0, size=0.1, order=1, refine=None,
                    max_elements=DEFAULT_MAX_ELEMENTS) -> TetMesh:
    """Tet mesh of a ball.

    Args:
        center: Centre [m] ``shape=(3,)``.
        radius: Radius [m].
        size: Target element size [m].
        order: 1 (tet4) or 2 (tet10, mid-edge nodes on the sphere).
        refine: Optional ``Refinement``.
        max_elements: Refuse when the estimated element count exceeds this (None: no
            limit); see ``tetcontact.mesh.limits.check_shape``.

    Returns:
        TetMesh with groups ``"surface"`` (the sphere) and ``"volume"``.

    Raises:
        MeshParamError: parameters Gmsh cannot mesh (naming the parameter), too many
            elements, or Gmsh's own failure with its likely cause.
    """
    c = as_vector3(center, "center")
    radius = as_length(radius, "radius")
    size, order, refine = _check_common(size, order, refine)
    check_shape("sphere", {"center": c, "radius": radius}, size, _refine_tuple(refine),
                max_elements)
    return _meshed("sphere", _mesh_sphere, c=c, radius=radius, size=size, order=order,
                   refine=refine)


def _mesh_sphere(c, radius, size, order, refine) -> TetMesh:
    with _session() as gmsh:
        vol = gmsh.model.occ.addSphere(*c, radius)
        gmsh.model.occ.synchronize()
        surfaces = list(_surface_centers(gmsh, vol))
        _set_size_field(gmsh, size, refine)
        groups = {"surface": (2, surfaces), "volume": (3, [vol])}
        return _mesh_and_extract(gmsh, order, groups)


def _rotation_from_z(axis: np.ndarray) -> tuple[np.ndarray, float]:
    """Axis and angle [rad] of the rotation taking +z onto the unit vector ``axis``."""
    z = np.array([0.0, 0.0, 1.0])
    cross = np.cross(z, axis)
    s = np.linalg.norm(cross)
    if s < 1e-14:
        return np.array([1.0, 0.0, 0.0]), (0.0 if axis[2] > 0 else np.pi)
    return cross / s, float(np.arctan2(s, axis[2]))


def _unit_axis(axis) -> tuple[np.ndarray, float]:
    a = as_vector3(axis, "axis")
    length = float(np.linalg.norm(a))
    if length == 0:
        raise MeshParamError("axis must be a non-zero vector", "axis")
    return a / length, length


def generate_hemisphere(
    center=(0.0, 0.0, 0.0), radius=1.0, axis=(0.0, 0.0, 1.0), size=0.1, order=1, refine=None,
    max_elements=DEFAULT_MAX_ELEMENTS,
) -> TetMesh:
    """Tet mesh of a half ball.

    Args:
        center: Centre of the flat face [m] ``shape=(3,)``.
        radius: Radius [m].
        axis: Direction from the flat face to the pole ``shape=(3,)`` (normalized here).
        size: Target element size [m].
        order: 1 or 2.
        refine: Optional ``Refinement``.
        max_elements: As for ``generate_sphere``.

    Returns:
        TetMesh with groups ``"flat"`` (outward normal ``-axis``), ``"curved"``, ``"volume"``.
    """
    c = as_vector3(center, "center")
    radius = as_length(radius, "radius")
    unit, _ = _unit_axis(axis)
    size, order, refine = _check_common(size, order, refine)
    check_shape("hemisphere", {"center": c, "radius": radius, "axis": unit}, size,
                _refine_tuple(refine), max_elements)
    return _meshed("hemisphere", _mesh_hemisphere, c=c, radius=radius, unit=unit, size=size,
                   order=order, refine=refine)


def _mesh_hemisphere(c, radius, unit, size, order, refine) -> TetMesh:
    with _session() as gmsh:
        occ = gmsh.model.occ
        vol = occ.addSphere(0.0, 0.0, 0.0, radius, angle1=0.0, angle2=np.pi / 2)
        rot_axis, angle = _rotation_from_z(unit)
        if angle != 0.0:
            occ.rotate([(3, vol)], 0.0, 0.0, 0.0, *rot_axis, angle)
        occ.translate([(3, vol)], *c)
        occ.synchronize()
        flat, curved = [], []
        for tag, com in _surface_centers(gmsh, vol).items():
            (flat if abs(np.dot(com - c, unit)) < 0.25 * radius else curved).append(tag)
        _set_size_field(gmsh, size, refine)
        groups = {"flat": (2, flat), "curved": (2, curved), "volume": (3, [vol])}
        return _mesh_and_extract(gmsh, order, groups)


def generate_box(
    lower=(0.0, 0.0, 0.0), upper=(1.0, 1.0, 1.0), size=0.1, order=1, refine=None,
    max_elements=DEFAULT_MAX_ELEMENTS, surface_only=False,
) -> TetMesh:
    """Tet mesh of the axis-aligned box ``lower <= x <= upper`` [m].

    ``size``, ``order``, ``refine`` and ``max_elements`` as for ``generate_sphere``.
    ``surface_only``: the mesh of a rigid body (only its surface is used). A box thinner
    than ``size`` is then meshed as a structured grid (``mesh.structured.box_grid_tets``)
    with one element layer across its thin dimensions and about ``size`` along the others
    (``refine`` is not applied to it); otherwise Gmsh meshes it as usual.

    Returns:
        TetMesh with face groups ``xmin, xmax, ymin, ymax, zmin, zmax`` and ``"volume"``.
    """
    lo = as_vector3(lower, "lower")
    hi = as_vector3(upper, "upper")
    if not (hi > lo).all():
        raise MeshParamError(f"upper {hi.tolist()} must exceed lower {lo.tolist()} in x, y and z",
                             "upper")
    size, order, refine = _check_common(size, order, refine)
    check_shape("box", {"lower": lo, "upper": hi}, size, _refine_tuple(refine), max_elements,
                surface_only=bool(surface_only))
    if surface_only and size > float(np.min(hi - lo)):
        return _meshed("box", _grid_box, lo=lo, hi=hi, size=size, order=order)
    return _meshed("box", _mesh_box, lo=lo, hi=hi, size=size, order=order, refine=refine)


def _grid_box(lo, hi, size, order) -> TetMesh:
    """A structured box (no Gmsh): ``ceil(extent / size)`` cubes along each axis, 6 tets
    each, with the face groups of ``_mesh_box``."""
    from tetcontact.mesh.structured import add_midedge_nodes, box_grid_tets

    divisions = np.maximum(1, np.ceil((hi - lo) / size - 1e-9)).astype(np.int64)
    points, cells = box_grid_tets(divisions, lo, hi)
    if order == 2:
        points, cells = add_midedge_nodes(points, cells)
    cells = orient_and_check(points, cells)
    faces = extract_boundary(cells)
    tol = 1e-9 * float(np.max(hi - lo))
    corner = points[faces[:, :3]]  # (k, 3 corners, 3)
    face_groups: dict[str, np.ndarray] = {}
    node_groups: dict[str, np.ndarray] = {}
    for k, axis_name in enumerate("xyz"):
        for end, value in (("min", lo[k]), ("max", hi[k])):
            on = np.all(np.abs(corner[:, :, k] - value) < tol, axis=1)
            face_groups[f"{axis_name}{end}"] = faces[on]
            node_groups[f"{axis_name}{end}"] = np.unique(faces[on])
    node_groups["volume"] = np.arange(points.shape[0], dtype=np.int64)
    return TetMesh(points=points, cells=cells, node_groups=node_groups,
                   face_groups=face_groups)


def _mesh_box(lo, hi, size, order, refine) -> TetMesh:
    tol = 1e-6 * float(np.max(hi - lo))
    with _session() as gmsh:
        vol = gmsh.model.occ.addBox(*lo, *(hi - lo))
        gmsh.model.occ.synchronize()
        groups: dict[str, tuple[int, list[int]]] = {}
        for tag, com in _surface_centers(gmsh, vol).items():
            for k, axis_name in enumerate("xyz"):
                if abs(com[k] - lo[k]) < tol:
                    groups[f"{axis_name}min"] = (2, [tag])
                elif abs(com[k] - hi[k]) < tol:
                    groups[f"{axis_name}max"] = (2, [tag])
        order_names = [f"{a}{e}" for a in "xyz" for e in ("min", "max")]
        groups = {name: groups[name] for name in order_names if name in groups}
        groups["volume"] = (3, [vol])
        _set_size_field(gmsh, size, refine)
        return _mesh_and_extract(gmsh, order, groups)


def generate_cylinder(
    base=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), radius=1.0, size=0.1, order=1, refine=None,
    max_elements=DEFAULT_MAX_ELEMENTS,
) -> TetMesh:
    """Tet mesh of a circular cylinder.

    Args:
        base: Centre of the bottom face [m] ``shape=(3,)``.
        axis: Vector from the bottom centre to the top centre [m] (its length is the height).
        radius: Radius [m].

    ``size``, ``order``, ``refine`` and ``max_elements`` as for ``generate_sphere``.

    Returns:
        TetMesh with groups ``bottom``, ``top``, ``side`` and ``"volume"``.
    """
    b = as_vector3(base, "base")
    unit, height = _unit_axis(axis)
    radius = as_length(radius, "radius")
    size, order, refine = _check_common(size, order, refine)
    check_shape("cylinder", {"base": b, "axis": as_vector3(axis, "axis"), "radius": radius}, size,
                _refine_tuple(refine), max_elements)
    return _meshed("cylinder", _mesh_cylinder, b=b, unit=unit, height=height, radius=radius,
                   size=size, order=order, refine=refine)


def _mesh_cylinder(b, unit, height, radius, size, order, refine) -> TetMesh:
    with _session() as gmsh:
        vol = gmsh.model.occ.addCylinder(*b, *(unit * height), radius)
        gmsh.model.occ.synchronize()
        bottom, top, side = [], [], []
        for tag, com in _surface_centers(gmsh, vol).items():
            t = float(np.dot(com - b, unit)) / height
            (bottom if t < 0.25 else top if t > 0.75 else side).append(tag)
        _set_size_field(gmsh, size, refine)
        groups = {"bottom": (2, bottom), "top": (2, top), "side": (2, side), "volume": (3, [vol])}
        return _mesh_and_extract(gmsh, order, groups)


SHAPES = {
    "sphere": generate_sphere,
    "hemisphere": generate_hemisphere,
    "box": generate_box,
    "cylinder": generate_cylinder,
}


def write_msh(mesh: TetMesh, path, version: str = "4.1", binary: bool = True) -> None:
    """Write ``mesh`` as a Gmsh .msh file (through the Gmsh API, as a discrete model).

    Face groups become 2D physical groups of triangles; a node group equal to the node
    set of all tets (``"volume"`` preferred) becomes the 3D physical group of the tets
    (named ``"volume"`` when there is none: msh 2.2 keeps only elements of physical
    groups, so a mesh without groups reads back with a ``"volume"`` group); any other
    node group that is not a face group is written as vertex elements in a 0D
    physical group. ``read_msh`` reads all of these back.

    Args:
        mesh: The mesh.
        path: Output file; must end in ``.msh``.
        version: ``"4.1"`` or ``"2.2"``.
        binary: Binary (True, coordinates bit-exact) or ASCII file (Gmsh prints 16
            significant digits, so coordinates come back within ~1 ulp).
    """
    version = str(version)
    if version not in ("4.1", "2.2"):
        raise InputError(f"msh version must be 4.1 or 2.2, got {version!r}")
    path = Path(path)
    if path.suffix != ".msh":
        raise InputError(f"mesh file name must end in .msh, got {str(path)!r}")
    n = mesh.n_points
    all_nodes = np.arange(n)
    tet_nodes = np.unique(mesh.cells)
    with _session() as gmsh:
        model = gmsh.model
        vol = model.addDiscreteEntity(3)
        model.mesh.addNodes(3, vol, np.arange(1, n + 1), mesh.points.ravel())
        model.mesh.addElementsByType(vol, mesh.element.gmsh_type, [], (mesh.cells + 1).ravel())
        volume_names = [
            name
            for name, nodes in mesh.node_groups.items()
            if name not in mesh.face_groups
            and nodes.size == tet_nodes.size
            and np.array_equal(nodes, tet_nodes)
        ]
        volume_names.sort(key=lambda name: name != "volume")
        # Msh 2.2 stores only elements of physical groups, so the tets always get one.
        volume_names = volume_names or ["volume"]
        model.addPhysicalGroup(3, [vol], name=volume_names[0])
        for name, faces in mesh.face_groups.items():
            faces = np.asarray(faces, dtype=np.int64)
            surface = model.addDiscreteEntity(2)
            tri_type = element_for_faces(faces).gmsh_type
            model.mesh.addElementsByType(surface, tri_type, [], (faces + 1).ravel())
            model.addPhysicalGroup(2, [surface], name=name)
        for name, nodes in mesh.node_groups.items():
            if name in mesh.face_groups or name == volume_names[0]:
                continue
            nodes = np.intersect1d(np.asarray(nodes, dtype=np.int64), all_nodes)
            if nodes.size == 0:
                continue
            point = model.addDiscreteEntity(0)
            model.mesh.addElementsByType(point, _VERTEX_TYPE, [], nodes + 1)
            model.addPhysicalGroup(0, [point], name=name)
        gmsh.option.setNumber("Mesh.MshFileVersion", float(version))
        gmsh.option.setNumber("Mesh.Binary", 1 if binary else 0)
        gmsh.option.setNumber("Mesh.SaveAll", 0)
        path.parent.mkdir(parents=True, exist_ok=True)
        gmsh.write(str(path))


def cache_dir() -> Path:
    """Mesh cache folder: ``$TETCONTACT_CACHE`` or ``~/.cache/tetcontact/meshes``."""
    env = os.environ.get("TETCONTACT_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "tetcontact" / "meshes"


def _jsonable(value):
    if isinstance(value, Refinement):
        return {
            "point": [float(x) for x in value.point],
            "radius": float(value.radius),
            "size": float(value.size),
        }
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    return value


def _gmsh_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("gmsh")
    except PackageNotFoundError:
        return str(getattr(gmsh_api(), "__version__", "unknown"))


def read_cached(shape: str, **params) -> TetMesh | None:
    """``generate_cached(shape, **params)`` when the mesh is in the cache, else None (it
    is not generated: the reader of a distributed run's worker, which must not mesh
    beside rank 0). Its parameter checks raise as ``generate_cached``'s."""
    token = _CACHE_ONLY.set(True)
    try:
        return generate_cached(shape, **params)
    except _NotCached:
        return None
    finally:
        _CACHE_ONLY.reset(token)


def generate_cached(shape: str, **params) -> TetMesh:
    """``SHAPES[shape](**params)``, cached as .msh by the SHA-256 of the parameters.

    The generator runs its parameter checks (``limits.check_shape``) before the cache is
    read, so a cached mesh is refused exactly when a new one would be: the result never
    depends on the state of the cache. The key covers the shape, the parameters and the
    Gmsh version (not ``max_elements``, which only decides whether to mesh); the file is
    written atomically (temporary file + ``os.replace``) under ``cache_dir()``.
    """
    if shape not in SHAPES:
        raise InputError(f"unknown shape {shape!r}; choose one of {', '.join(SHAPES)}")
    if params.get("refine") is not None and not isinstance(params["refine"], Refinement):
        params["refine"] = Refinement(*params["refine"])
    keyed = {k: v for k, v in params.items() if k != "max_elements"}
    key = json.dumps(
        {"shape": shape, "params": _jsonable(keyed), "gmsh": _gmsh_version(), "format": 1},
        sort_keys=True,
    )
    digest = hashlib.sha256(key.encode()).hexdigest()
    token = _CACHE_FILE.set(cache_dir() / f"{shape}-{digest[:32]}.msh")
    try:
        return SHAPES[shape](**params)
    finally:
        _CACHE_FILE.reset(token)
