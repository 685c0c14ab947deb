"""From a validated scenario to the arrays a step loop needs: meshes, node sets, driven DOFs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.errors import InputError
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.scenario import BoundarySpec, MeshSpec, Scenario, Selection

__all__ = [
    "Driven",
    "build_mesh",
    "select_nodes",
    "build_driven",
    "rigid_translation_velocity",
    "check_restrains_rigid_motion",
]


def build_mesh(spec: MeshSpec, order: int, key: str, scenario_name: str) -> TetMesh:
    """Generate (cached) or read a body's mesh and place it.

    Args:
        spec: The scenario's mesh table.
        order: 1 for tet4, 2 for tet10 (a tet4 file is raised to tet10 with straight edges;
            a tet10 file is reduced to its corners for tet4).
        key: The scenario key, for messages (``"source.mesh"``).
        scenario_name: The scenario file name, for messages.
    """
    from tetcontact.mesh import transform
    from tetcontact.mesh.order import to_order

    if spec.file is not None:
        from tetcontact.io.msh import MeshFileError, read_msh

        from tetcontact.io.paths import not_regular_file_reason

        reason = not_regular_file_reason(spec.file)
        if reason:
            what = {"does not exist": "not found", "is a directory, not a file": "is a directory"
                    }.get(reason, reason)
            raise InputError(f"mesh file {what}: {spec.file} ({scenario_name}, {key}.file)")
        try:
            mesh = read_msh(spec.file)
        except MeshFileError as exc:
            raise exc.named_by(scenario_name, f"{key}.file", spec.file.name) from None
    else:
        from tetcontact.mesh.generate import generate_cached
        from tetcontact.mesh.limits import MeshParamError

        params = dict(spec.params)
        if spec.refine is not None:
            params["refine"] = (spec.refine.point, spec.refine.radius, spec.refine.size)
        if spec.max_elements is not None:
            params["max_elements"] = spec.max_elements
        try:
            mesh = generate_cached(spec.shape, order=order, **params)
        except MeshParamError as exc:
            raise exc.located(scenario_name, key) from None
        except OSError as exc:
            raise InputError(f"cannot write the mesh cache: {exc.strerror or exc} "
                             f"({getattr(exc, 'filename', None) or 'cache folder'}); set "
                             f"TETCONTACT_CACHE to a writable folder ({scenario_name}, {key})"
                             ) from None
    mesh = to_order(mesh, order)
    if spec.scale is not None:
        mesh = transform.scale(mesh, spec.scale)
    if spec.rotate_axis is not None and spec.rotate_angle:
        mesh = transform.rotate(mesh, spec.rotate_axis, spec.rotate_angle)
    if spec.translate is not None:
        mesh = transform.translate(mesh, spec.translate)
    return mesh


def select_nodes(mesh: TetMesh, surface_nodes: np.ndarray, sel: Selection, key: str,
                 scenario_name: str) -> np.ndarray:
    """Node indices (sorted) matching every criterion of ``sel``.

    Raises:
        InputError: unknown group (listing the groups that exist) or an empty selection.
    """
    mask = np.ones(mesh.n_points, dtype=bool)
    if sel.surface:
        m = np.zeros(mesh.n_points, dtype=bool)
        m[surface_nodes] = True
        mask &= m
    if sel.group is not None:
        if sel.group not in mesh.node_groups:
            have = ", ".join(sorted(mesh.node_groups)) or "none"
            raise InputError(f"group '{sel.group}' does not exist in the source mesh (groups: "
                             f"{have}) ({scenario_name}, {key}.group)")
        m = np.zeros(mesh.n_points, dtype=bool)
        m[mesh.node_groups[sel.group]] = True
        mask &= m
    x = mesh.points
    if sel.halfspace is not None:
        point, normal = (np.asarray(v, dtype=float) for v in sel.halfspace)
        scale = np.ptp(x, axis=0).max()
        mask &= (x - point) @ normal >= -1e-12 * scale * np.linalg.norm(normal)
    if sel.box is not None:
        lo, hi = (np.asarray(v, dtype=float) for v in sel.box)
        mask &= np.all((x >= lo) & (x <= hi), axis=1)
    nodes = np.flatnonzero(mask)
    if nodes.size == 0:
        raise InputError(f"the selection matches no node of the source mesh "
                         f"({scenario_name}, {key})")
    return nodes


@dataclass(frozen=True)
class Driven:
    """Prescribed motion: DOFs (``3 * node + component``) and their velocities [m/s]."""

    dofs: np.ndarray  # (d,) int64, sorted
    velocity: np.ndarray  # (d,) float64

    @property
    def nodes(self) -> np.ndarray:
        return np.unique(self.dofs // 3)


def build_driven(mesh: TetMesh, surface_nodes: np.ndarray, specs: tuple[BoundarySpec, ...],
                 scenario_name: str) -> Driven:
    """Union of all boundary entries; one DOF given two different velocities is an error."""
    dofs, vals, owner = [], [], []
    for i, spec in enumerate(specs):
        nodes = select_nodes(mesh, surface_nodes, spec.select, f"{spec.key}.select",
                             scenario_name)
        for comp, v in spec.velocity.items():
            dofs.append(3 * nodes + comp)
            vals.append(np.full(nodes.size, v))
            owner.append(np.full(nodes.size, i))
    d = np.concatenate(dofs)
    v = np.concatenate(vals)
    o = np.concatenate(owner)
    order = np.lexsort((v, d))
    d, v, o = d[order], v[order], o[order]
    dup = np.flatnonzero(d[1:] == d[:-1])
    clash = dup[v[dup + 1] != v[dup]]
    if clash.size:
        j = clash[0]
        node, comp = divmod(int(d[j]), 3)
        raise InputError(
            f"node {node} gets two different velocities in component {'xyz'[comp]} "
            f"({v[j]:g} and {v[j + 1]:g} m/s) ({scenario_name}, {specs[o[j]].key} and "
            f"{specs[o[j + 1]].key})")
    keep = np.ones(d.size, dtype=bool)
    keep[dup + 1] = False
    return Driven(dofs=d[keep].astype(np.int64), velocity=v[keep].astype(np.float64))


def rigid_translation_velocity(specs: tuple[BoundarySpec, ...]) -> np.ndarray | None:
    """The common velocity (3,) when every entry prescribes the same full vector, else None.

    Then the paper's trial step is a rigid translation of the whole source; otherwise the
    trial positions are predicted by solving the step without contact.
    """
    vecs = set()
    for spec in specs:
        if len(spec.velocity) != 3:
            return None
        vecs.add(tuple(spec.velocity[c] for c in range(3)))
    return np.array(vecs.pop()) if len(vecs) == 1 else None


def check_restrains_rigid_motion(points: np.ndarray, dofs: np.ndarray, scenario: Scenario
                                 ) -> None:
    """Refuse a source whose prescribed DOFs leave a rigid-body motion free.

    The six rigid-body modes restricted to the prescribed DOFs must have rank 6; otherwise
    K restricted to the free DOFs is singular.
    """
    x = points - points.mean(axis=0)
    node, comp = dofs // 3, dofs % 3
    modes = np.zeros((dofs.size, 6))
    for c in range(3):
        modes[comp == c, c] = 1.0
    # rotations: e_a x r
    px, py, pz = x[node, 0], x[node, 1], x[node, 2]
    modes[:, 3] = np.where(comp == 1, -pz, np.where(comp == 2, py, 0.0))
    modes[:, 4] = np.where(comp == 0, pz, np.where(comp == 2, -px, 0.0))
    modes[:, 5] = np.where(comp == 0, -py, np.where(comp == 1, px, 0.0))
    s = np.linalg.svd(modes, compute_uv=False) if dofs.size else np.zeros(1)
    if s.size < 6 or s[-1] <= 1e-9 * max(s[0], 1e-300) or dofs.size < 6:
        raise InputError(
            "the source's prescribed motion leaves a rigid-body motion free (the system would "
            f"be singular); prescribe more components or nodes ({scenario.path.name}, "
            "source.boundary)")
