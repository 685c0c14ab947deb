"""The ``tetcontact mesh`` and ``tetcontact info`` subcommands (argument handling only)."""

from __future__ import annotations

import argparse

import numpy as np

from tetcontact.errors import InputError
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.mesh.checks import tet_quality, tet_volumes
from tetcontact.mesh.tetmesh import TetMesh

__all__ = ["add_mesh_commands", "cmd_mesh", "cmd_info", "mesh_info", "format_info"]

_SHAPE_OPTIONS = {
    "sphere": ("center", "radius"),
    "hemisphere": ("center", "radius", "axis"),
    "box": ("lower", "upper"),
    "cylinder": ("base", "axis", "radius"),
}


def add_mesh_commands(subparsers) -> None:
    """Register ``mesh`` and ``info`` on an ``argparse`` subparsers object.

    Each parser gets ``func`` set to its handler (``cmd_mesh`` / ``cmd_info``).
    """
    p = subparsers.add_parser(
        "mesh",
        help="generate a tetrahedral mesh of a simple solid with Gmsh",
        description="Generate a tetrahedral mesh (Gmsh, OpenCASCADE) and write it as .msh.",
    )
    p.add_argument("shape", choices=sorted(_SHAPE_OPTIONS), help="solid to mesh")
    vec = {"nargs": 3, "type": float, "metavar": ("X", "Y", "Z")}
    p.add_argument("--radius", type=float, help="radius [m] (sphere, hemisphere, cylinder)")
    p.add_argument("--center", **vec, help="centre [m] (sphere; hemisphere: flat-face centre)")
    p.add_argument("--axis", **vec, help="hemisphere: pole direction; cylinder: base->top [m]")
    p.add_argument("--lower", **vec, help="box lower corner [m]")
    p.add_argument("--upper", **vec, help="box upper corner [m]")
    p.add_argument("--base", **vec, help="cylinder bottom-face centre [m]")
    p.add_argument("--size", type=float, required=True, help="target element size [m]")
    p.add_argument("--order", type=int, choices=(1, 2), default=1, help="1: tet4, 2: tet10")
    p.add_argument("--refine-point", **vec, help="centre of local refinement [m]")
    p.add_argument("--refine-radius", type=float, help="radius of local refinement [m]")
    p.add_argument("--refine-size", type=float, help="element size inside the refinement [m]")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="output .msh file")
    p.add_argument("--msh-version", choices=("4.1", "2.2"), default="4.1")
    p.add_argument("--ascii", action="store_true", help="write ASCII instead of binary")
    p.set_defaults(func=cmd_mesh)

    q = subparsers.add_parser(
        "info",
        help="summarize a .msh mesh file",
        description="Print node/element counts, bounding box, volume, area, quality, groups.",
    )
    q.add_argument("file", metavar="FILE.msh", help="Gmsh mesh file")
    q.set_defaults(func=cmd_info)


def _refinement(args: argparse.Namespace):
    from tetcontact.mesh.generate import Refinement

    values = (args.refine_point, args.refine_radius, args.refine_size)
    given = [v is not None for v in values]
    if not any(given):
        return None
    if not all(given):
        raise InputError(
            "local refinement needs all of --refine-point, --refine-radius and --refine-size"
        )
    return Refinement(tuple(args.refine_point), args.refine_radius, args.refine_size)


def cmd_mesh(args: argparse.Namespace) -> int:
    """Generate the mesh described by ``args``, write it and print a summary line."""
    from tetcontact.mesh.generate import SHAPES, write_msh

    allowed = _SHAPE_OPTIONS[args.shape]
    params = {}
    for name in ("center", "radius", "axis", "lower", "upper", "base"):
        value = getattr(args, name, None)
        if value is None:
            continue
        if name not in allowed:
            raise InputError(f"--{name} does not apply to a {args.shape}")
        params[name] = tuple(value) if isinstance(value, list) else value
    if "radius" in allowed and "radius" not in params:
        raise InputError(f"a {args.shape} needs --radius")
    if not str(args.output).endswith(".msh"):
        raise InputError(f"output file must end in .msh, got {args.output!r}")
    mesh = SHAPES[args.shape](size=args.size, order=args.order, refine=_refinement(args), **params)
    write_msh(mesh, args.output, version=args.msh_version, binary=not args.ascii)
    print(
        f"wrote {args.output}: {mesh.n_points} nodes, {mesh.n_cells} "
        f"{'tet4' if mesh.order == 1 else 'tet10'} elements, "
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
        "element_type": "tet4" if mesh.order == 1 else "tet10",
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


def cmd_info(args: argparse.Namespace) -> int:
    """Read ``args.file`` and print its ``mesh_info`` summary."""
    from tetcontact.io.msh import read_msh

    mesh = read_msh(args.file)
    print(f"{args.file}")
    print(format_info(mesh_info(mesh)))
    return 0
