"""The ``tetcontact mesh`` and ``tetcontact info`` subcommands (argument handling only)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tetcontact.errors import InputError
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.mesh.checks import tet_quality, tet_volumes
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["add_mesh_commands", "cmd_mesh", "cmd_info", "mesh_info", "format_info", "vtu_info",
           "format_vtu_info"]

# Options each shape needs (its dimensions; never defaulted, so that a forgotten option
# cannot silently mesh a 1 m body) and the ones it may take (with their defaults).
_SHAPE_OPTIONS = {
    "sphere": (("radius",), ("center",)),
    "hemisphere": (("radius",), ("center", "axis")),
    "box": (("lower", "upper"), ()),
    "cylinder": (("radius", "axis"), ("base",)),
}
_FLAGS = {"refine.point": "--refine-point", "refine.radius": "--refine-radius",
          "refine.size": "--refine-size"}

_MESH_EPILOG = """options each shape needs (lengths in metres):
  sphere      --radius R               [--center X Y Z, default 0 0 0]
  hemisphere  --radius R               [--center X Y Z of the flat face, default 0 0 0]
                                       [--axis X Y Z flat face -> pole, default 0 0 1]
  box         --lower X Y Z --upper X Y Z
  cylinder    --radius R --axis X Y Z  [--base X Y Z, default 0 0 0]
                                       (axis: bottom centre -> top centre; its length
                                       is the height)
every shape: --size H -o FILE.msh [--order 1|2] [--refine-point X Y Z --refine-radius R
             --refine-size H] [--force]

Before meshing, the element count is estimated from the volume and the sizes; above
2 x 10^7 tetrahedra the mesh is refused unless --force is given.

examples:
  tetcontact mesh sphere --radius 0.05 --size 0.003 -o ball.msh
  tetcontact mesh box --lower 0 0 -0.01 --upper 0.1 0.1 0 --size 0.005 -o plate.msh
"""


def add_mesh_commands(subparsers) -> None:
    """Register ``mesh`` and ``info`` on an ``argparse`` subparsers object.

    Each parser gets ``func`` set to its handler (``cmd_mesh`` / ``cmd_info``).
    """
    p = subparsers.add_parser(
        "mesh",
        help="generate a tetrahedral mesh of a simple solid with Gmsh",
        description="Generate a tetrahedral mesh of a sphere, hemisphere, box or cylinder "
                    "(Gmsh, OpenCASCADE) and write it as a Gmsh .msh file.",
        epilog=_MESH_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("shape", choices=sorted(_SHAPE_OPTIONS), help="solid to mesh")
    vec = {"nargs": 3, "type": float, "metavar": ("X", "Y", "Z")}
    p.add_argument("--radius", type=float,
                   help="radius [m] (sphere, hemisphere, cylinder; required, no default)")
    p.add_argument("--center", **vec,
                   help="centre [m] (sphere; hemisphere: flat-face centre); default 0 0 0")
    p.add_argument("--axis", **vec,
                   help="hemisphere: direction flat face -> pole, default 0 0 1; cylinder: "
                        "vector bottom centre -> top centre [m], its length the height "
                        "(required)")
    p.add_argument("--lower", **vec, help="box lower corner [m] (required for a box)")
    p.add_argument("--upper", **vec, help="box upper corner [m] (required for a box)")
    p.add_argument("--base", **vec, help="cylinder bottom-face centre [m]; default 0 0 0")
    p.add_argument("--size", type=float, required=True,
                   help="target element size [m] (required)")
    p.add_argument("--order", type=int, choices=(1, 2), default=1,
                   help="element order: 1 tet4, 2 tet10 (default 1)")
    p.add_argument("--refine-point", **vec,
                   help="centre of a local refinement [m] (with --refine-radius and "
                        "--refine-size; default: no refinement)")
    p.add_argument("--refine-radius", type=float,
                   help="radius of the local refinement [m] (default: no refinement)")
    p.add_argument("--refine-size", type=float,
                   help="element size inside the refinement [m]; it grows linearly to "
                        "--size over a further 2 (size - refine-size) (default: no "
                        "refinement)")
    p.add_argument("-o", "--output", required=True, metavar="FILE.msh",
                   help="output .msh file (required)")
    p.add_argument("--msh-version", choices=("4.1", "2.2"), default="4.1",
                   help="Gmsh file format version (default 4.1)")
    p.add_argument("--ascii", action="store_true",
                   help="write ASCII instead of binary (default binary)")
    p.add_argument("--force", action="store_true",
                   help="mesh even when the estimated element count exceeds 2 x 10^7 "
                        "(default: refuse)")
    p.set_defaults(func=cmd_mesh)

    q = subparsers.add_parser(
        "info",
        help="summarize a mesh (.msh) or a result (.vtu) file",
        description="Print node and element counts, bounding box [m], volume [m^3], "
                    "surface area [m^2], element quality and groups of a Gmsh .msh file; "
                    "for a VTU result file (source_NNNN.vtu, target.vtu) the counts, "
                    "bounding box, volume and the stored fields.",
    )
    q.add_argument("file", metavar="FILE", help="Gmsh .msh mesh or .vtu result file")
    q.set_defaults(func=cmd_info)


def _flag(param: str) -> str:
    return _FLAGS.get(param, f"--{param}")


def _refinement(args: argparse.Namespace):
    from tetcontact.mesh.generate import Refinement

    values = (args.refine_point, args.refine_radius, args.refine_size)
    given = [v is not None for v in values]
    if not any(given):
        return None
    if not all(given):
        raise InputError(
            "local refinement needs all of --refine-point, --refine-radius and --refine-size "
            "(command line)"
        )
    return Refinement(tuple(args.refine_point), args.refine_radius, args.refine_size)


def _check_output_path(path: str) -> None:
    from tetcontact.io.paths import name_too_long_reason

    if not str(path).endswith(".msh"):
        raise InputError(f"output file must end in .msh, got {path!r} (command line, -o)")
    reason = name_too_long_reason(path)
    if reason:
        raise InputError(f"output file {reason} ({path})")
    if Path(path).is_dir():
        raise InputError(f"output path is a directory ({path})")


def cmd_mesh(args: argparse.Namespace) -> int:
    """Generate the mesh described by ``args``, write it and print a summary line."""
    from tetcontact.mesh.generate import DEFAULT_MAX_ELEMENTS, SHAPES, write_msh
    from tetcontact.mesh.limits import MeshParamError

    required, optional = _SHAPE_OPTIONS[args.shape]
    params = {}
    for name in ("center", "radius", "axis", "lower", "upper", "base"):
        value = getattr(args, name, None)
        if value is None:
            continue
        if name not in required + optional:
            raise InputError(f"--{name} does not apply to a {args.shape} (command line)")
        params[name] = tuple(value) if isinstance(value, list) else value
    missing = [f"--{n}" for n in required if n not in params]
    if missing:
        raise InputError(f"a {args.shape} needs {' and '.join(missing)} (no default: its "
                         f"dimensions must be given; see tetcontact mesh --help) "
                         "(command line)")
    _check_output_path(args.output)
    try:
        mesh = SHAPES[args.shape](size=args.size, order=args.order, refine=_refinement(args),
                                  max_elements=None if args.force else DEFAULT_MAX_ELEMENTS,
                                  **params)
    except MeshParamError as exc:
        where = _flag(exc.param) if exc.param else f"mesh {args.shape}"
        raise InputError(f"{exc.what} (command line, {where})") from None
    try:
        write_msh(mesh, args.output, version=args.msh_version, binary=not args.ascii)
    except OSError as exc:
        raise InputError(f"cannot write the mesh file: {exc.strerror or exc} "
                         f"({args.output})") from None
    except Exception as exc:
        if type(exc) is not Exception:  # Gmsh raises the plain Exception
            raise
        raise InputError(f"cannot write the mesh file: {' '.join(str(exc).split())} "
                         f"({args.output})") from None
    print(
        f"wrote {args.output}: {mesh.n_points} nodes, {mesh.n_cells} "
        f"{mesh.element.name} elements, "
        f"groups {', '.join(mesh.node_groups)}"
    )
    return 0


def mesh_info(mesh: TetMesh) -> dict:
    """Summary of a mesh.

    Returns:
        dict with ``n_nodes``, ``n_elements``, ``element_type`` ("tet4"/"tet10"),
        ``bbox_lower``/``bbox_upper`` [m] (lists of 3), ``volume`` [m^3],
        ``surface_area`` [m^2] (corner triangles), ``quality_min``/``quality_mean``
        (3 r/R, see ``tet_quality``), ``groups`` {name: {"nodes": int, "faces": int}}.
    """
    boundary = compute_boundary(mesh)
    quality = tet_quality(mesh.points, mesh.cells)
    groups = {
        name: {
            "nodes": int(len(nodes)),
            "faces": int(len(mesh.face_groups.get(name, ()))),
        }
        for name, nodes in mesh.node_groups.items()
    }
    for name, faces in mesh.face_groups.items():
        groups.setdefault(name, {"nodes": int(np.unique(faces).size), "faces": len(faces)})
    return {
        "n_nodes": mesh.n_points,
        "n_elements": mesh.n_cells,
        "element_type": mesh.element.name,
        "bbox_lower": mesh.points.min(axis=0).tolist(),
        "bbox_upper": mesh.points.max(axis=0).tolist(),
        "volume": float(tet_volumes(mesh.points, mesh.cells).sum()),
        "surface_area": float(boundary.areas.sum()),
        "n_boundary_faces": int(len(boundary.faces)),
        "quality_min": float(quality.min()),
        "quality_mean": float(quality.mean()),
        "groups": groups,
    }


def format_info(info: dict) -> str:
    """Human-readable multi-line text of a ``mesh_info`` dict."""

    def vec(v) -> str:
        return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"

    lines = [
        f"nodes:         {info['n_nodes']}",
        f"elements:      {info['n_elements']} {info['element_type']}",
        f"bounding box:  {vec(info['bbox_lower'])} .. {vec(info['bbox_upper'])} m",
        f"volume:        {info['volume']:.6g} m^3",
        f"surface area:  {info['surface_area']:.6g} m^2 ({info['n_boundary_faces']} faces)",
        f"quality 3r/R:  min {info['quality_min']:.3f}, mean {info['quality_mean']:.3f}",
        "groups:" + ("" if info["groups"] else " none"),
    ]
    for name, g in info["groups"].items():
        faces = f", {g['faces']} faces" if g["faces"] else ""
        lines.append(f"  {name}: {g['nodes']} nodes{faces}")
    return "\n".join(lines)


def _is_vtu(path: str) -> bool:
    if path.lower().endswith((".vtu", ".pvd")):
        return True
    with open(path, "rb") as f:
        head = f.read(256).lstrip()
    return head.startswith(b"<?xml") or head.startswith(b"<VTKFile")


def vtu_info(path: str) -> dict:
    """Summary of a VTU file (a result of ``tetcontact run``), read with meshio.

    Returns:
        dict with ``n_points``, ``cells`` {meshio cell type: count}, ``bbox_lower`` /
        ``bbox_upper`` [m] (of the points: a result's reference coordinates),
        ``deformed_bbox`` (``[lower, upper]`` [m] of points + displacement; None without
        a ``displacement`` field), ``volume`` [m^3] (corner tetrahedra of the points; 0
        without tets), ``point_data`` and ``cell_data`` (field name -> components).

    Raises:
        InputError: the file is not a readable VTU file (empty, truncated, not VTU).
    """
    from tetcontact.io.read_results import read_vtu

    # meshio.read prints "Error: Couldn't read file" and exits 1 on a damaged file;
    # read_vtu turns its reader's exception into one line naming the file
    m = read_vtu(path)
    volume = 0.0
    for block in m.cells:
        if block.type in ("tetra", "tetra10"):
            volume += float(np.abs(tet_volumes(m.points, block.data[:, :4])).sum())

    def comps(a) -> int:
        a = np.asarray(a)
        return 1 if a.ndim == 1 else int(np.prod(a.shape[1:]))

    u = m.point_data.get("displacement")
    deformed = None
    if u is not None and len(m.points) and np.shape(u) == np.shape(m.points):
        x = np.asarray(m.points) + np.asarray(u)
        deformed = [x.min(axis=0).tolist(), x.max(axis=0).tolist()]
    return {
        "n_points": int(len(m.points)),
        "cells": {b.type: int(len(b.data)) for b in m.cells},
        "bbox_lower": m.points.min(axis=0).tolist() if len(m.points) else [0.0] * 3,
        "bbox_upper": m.points.max(axis=0).tolist() if len(m.points) else [0.0] * 3,
        "deformed_bbox": deformed,
        "volume": volume,
        "point_data": {k: comps(v) for k, v in m.point_data.items()},
        "cell_data": {k: comps(v[0]) for k, v in m.cell_data.items()},
    }


def format_vtu_info(info: dict) -> str:
    """Human-readable multi-line text of a ``vtu_info`` dict."""

    def vec(v) -> str:
        return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"

    def fields(d: dict) -> str:
        return ", ".join(f"{k} ({n})" for k, n in d.items()) or "none"

    cells = ", ".join(f"{n} {t}" for t, n in info["cells"].items()) or "none"
    box = f"{vec(info['bbox_lower'])} .. {vec(info['bbox_upper'])} m"
    lines = ["VTU result file (tetcontact run output; open results.pvd in ParaView)",
             f"points:        {info['n_points']}",
             f"cells:         {cells}"]
    if info.get("deformed_bbox") is not None:
        lo, hi = info["deformed_bbox"]
        lines += [f"bounding box:  {box} (reference: the points)",
                  f"deformed box:  {vec(lo)} .. {vec(hi)} m (points + displacement)",
                  f"volume:        {info['volume']:.6g} m^3 (reference)"]
    else:
        lines += [f"bounding box:  {box}", f"volume:        {info['volume']:.6g} m^3"]
    lines += [f"point fields:  {fields(info['point_data'])}",
              f"cell fields:   {fields(info['cell_data'])}"]
    return "\n".join(lines)


def _listed_vtu(pvd: Path) -> str:
    """The path of the first body's last file that ``pvd`` lists (its last step), else
    ``source_0000.vtu`` (a file that is not XML, or lists nothing)."""
    import xml.etree.ElementTree as ET

    try:
        sets = [d for d in ET.parse(pvd).getroot().iter("DataSet") if d.get("file")]
    except (ET.ParseError, OSError):
        sets = []
    first = [d.get("file") for d in sets if d.get("part") == sets[0].get("part")] if sets else []
    return str(pvd.parent / first[-1]) if first else "source_0000.vtu"


def cmd_info(args: argparse.Namespace) -> int:
    """Read ``args.file`` (.msh, or a .vtu result) and print its summary."""
    from tetcontact.io.msh import read_msh
    from tetcontact.io.paths import not_regular_file_reason

    pvd = Path(args.file) / "results.pvd" if Path(args.file).is_dir() else Path(args.file)
    if pvd.name.lower().endswith(".pvd") and pvd.is_file():
        what = ("this is a run's output folder; give one of its VTU files" if pvd !=
                Path(args.file) else "a .pvd file only lists a run's VTU files; give one")
        raise InputError(f"{what}, e.g. {_listed_vtu(pvd)} ({args.file})")
    reason = not_regular_file_reason(args.file)
    if reason:
        raise InputError(f"mesh file {reason} ({args.file})")
    if args.file.lower().endswith(".pvd"):
        raise InputError(f"a .pvd file only lists the VTU files of a run; give one of them, "
                         f"e.g. source_0000.vtu ({args.file})")
    if _is_vtu(args.file):
        text = format_vtu_info(vtu_info(args.file))
    else:
        text = format_info(mesh_info(read_msh(args.file)))
    print(f"{args.file}")
    print(text)
    return 0
