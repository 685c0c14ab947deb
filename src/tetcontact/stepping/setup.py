"""From a validated scenario to the arrays a step loop needs: meshes, node sets, driven DOFs."""

from __future__ import annotations

import numpy as np

from tetcontact.errors import InputError
from tetcontact.materials.registry import get_material
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.mesh.transform import unit_vector
from tetcontact.model import (
    BodyLoad,
    Driven,
    LoadTable,
    RigidMotion,
    SurfaceLoad,
)
from tetcontact.model.load import PRESSURE, TRACTION
from tetcontact.scenario import BoundarySpec, LoadSpec, MeshSpec, Scenario, Selection
from tetcontact.solve.rigid import RIGID_MODES, rigid_mode_rank
from tetcontact.stepping.bounds import check_placement

__all__ = [
    "Driven",
    "build_mesh",
    "material_of",
    "select_nodes",
    "build_driven",
    "build_loads",
    "check_load_reach",
    "rigid_center",
    "rigid_motion_of",
    "rigid_translation_velocity",
    "check_restrains_rigid_motion",
]


def build_mesh(spec: MeshSpec, order: int, key: str, scenario_name: str, *,
               cached_only: bool = False) -> TetMesh | None:
    """Generate (cached) or read a body's mesh and place it.

    With ``cached_only`` a mesh to generate is only read from the cache: None when it
    is not there (``mesh.generate.read_cached``).

    Args:
        spec: The scenario's mesh table.
        order: 1 for tet4, 2 for tet10 (a tet4 file is raised to tet10 with straight edges;
            a tet10 file is reduced to its corners for tet4).
        key: The scenario key, for messages (``"source.mesh"``).
        scenario_name: The scenario file name, for messages.

    Raises:
        InputError: the mesh cannot be read or generated, or it or a placement step
            (scale, rotate, translate; each checked with ``bounds.check_placement``) leaves
            coordinates that are not finite, a body size or a distance from the origin out
            of bounds; the message names the key of that step.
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
        from tetcontact.mesh.generate import generate_cached, read_cached
        from tetcontact.mesh.limits import MeshParamError

        params = dict(spec.params)
        if spec.refine is not None:
            params["refine"] = (spec.refine.point, spec.refine.radius, spec.refine.size)
        if spec.max_elements is not None:
            params["max_elements"] = spec.max_elements
        try:
            mesh = (read_cached if cached_only else generate_cached)(spec.shape, order=order,
                                                                     **params)
        except MeshParamError as exc:
            raise exc.located(scenario_name, key) from None
        except OSError as exc:
            raise InputError(f"cannot write the mesh cache: {exc.strerror or exc} "
                             f"({getattr(exc, 'filename', None) or 'cache folder'}); set "
                             f"TETCONTACT_CACHE to a writable folder ({scenario_name}, {key})"
                             ) from None
        if mesh is None:
            return None
    mesh = to_order(mesh, order)
    steps = [("the mesh file" if spec.file is not None else "the generated mesh",
              "file" if spec.file is not None else "", lambda m: m)]
    if spec.scale is not None:
        steps.append((f"scaling by {spec.scale:g}", "scale",
                      lambda m: transform.scale(m, spec.scale)))
    if spec.rotate_axis is not None and spec.rotate_angle:
        steps.append((f"the rotation by {spec.rotate_angle:g} degrees", "rotate",
                      lambda m: transform.rotate(m, spec.rotate_axis, spec.rotate_angle)))
    if spec.translate is not None:
        steps.append((f"the translation by {list(spec.translate)} m", "translate",
                      lambda m: transform.translate(m, spec.translate)))
    # each step's size is checked (the message names the step that broke it); the
    # distance from the origin only once placed (a far file may be translated back)
    for i, (what, name, step) in enumerate(steps):
        where = f"({scenario_name}, {key}{'.' + name if name else ''})"
        try:
            mesh = step(mesh)
        except InputError as exc:
            raise InputError(f"{exc} {where}") from None
        check_placement(mesh, what, where, reach=i == len(steps) - 1)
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
        point = np.asarray(sel.halfspace[0], dtype=float)
        try:  # scaled before the norm: a normal of 1e308 or 1e-300 keeps its direction
            normal = unit_vector(sel.halfspace[1], "the half-space normal")
        except InputError as exc:
            raise InputError(f"{exc} ({scenario_name}, {key}.halfspace.normal)") from None
        scale = np.ptp(x, axis=0).max()
        with np.errstate(over="ignore"):  # a far point: the side is still well defined
            mask &= (x - point) @ normal >= -1e-12 * scale
    if sel.box is not None:
        lo, hi = (np.asarray(v, dtype=float) for v in sel.box)
        mask &= np.all((x >= lo) & (x <= hi), axis=1)
    nodes = np.flatnonzero(mask)
    if nodes.size == 0:
        raise InputError(f"the selection matches no node of the source mesh "
                         f"({scenario_name}, {key})")
    return nodes


def build_driven(mesh: TetMesh, surface_nodes: np.ndarray, specs: tuple[BoundarySpec, ...],
                 scenario_name: str) -> Driven:
    """Union of all boundary entries; one DOF given two different velocities (or a velocity
    and a table, or two tables) is an error."""
    dofs, vals, owner, prof = [], [], [], []
    profiles: list = []
    for i, spec in enumerate(specs):
        nodes = select_nodes(mesh, surface_nodes, spec.select, f"{spec.key}.select",
                             scenario_name)
        for comp, v in spec.velocity.items():
            dofs.append(3 * nodes + comp)
            vals.append(np.full(nodes.size, v))
            owner.append(np.full(nodes.size, i))
            prof.append(np.full(nodes.size, -1))
        for comp, table in spec.tables.items():
            if table not in profiles:
                profiles.append(table)
            dofs.append(3 * nodes + comp)
            vals.append(np.zeros(nodes.size))
            owner.append(np.full(nodes.size, i))
            prof.append(np.full(nodes.size, profiles.index(table)))
    d = np.concatenate(dofs)
    v = np.concatenate(vals)
    o = np.concatenate(owner)
    q = np.concatenate(prof)
    order = np.lexsort((q, v, d))
    d, v, o, q = d[order], v[order], o[order], q[order]
    dup = np.flatnonzero(d[1:] == d[:-1])
    clash = dup[(v[dup + 1] != v[dup]) | (q[dup + 1] != q[dup])]
    if clash.size:
        j = clash[0]
        node, comp = divmod(int(d[j]), 3)

        def what(k: int) -> str:
            return "a velocity table" if q[k] >= 0 else f"{v[k]:g} m/s"

        raise InputError(
            f"node {node} gets two different velocities in component {'xyz'[comp]} "
            f"({what(j)} and {what(j + 1)}) ({scenario_name}, {specs[o[j]].key} and "
            f"{specs[o[j + 1]].key})")
    keep = np.ones(d.size, dtype=bool)
    keep[dup + 1] = False
    if not profiles:
        return Driven(dofs=d[keep].astype(np.int64), velocity=v[keep].astype(np.float64))
    return Driven(dofs=d[keep].astype(np.int64), velocity=v[keep].astype(np.float64),
                  profiles=tuple(profiles), profile=q[keep].astype(np.int64))


def selected_faces(mesh: TetMesh, surface_nodes: np.ndarray, faces: np.ndarray, select,
                   key: str, scenario_name: str, what: str) -> np.ndarray:
    """Which boundary ``faces`` ``(k, 3|6)`` have all their nodes in the selection
    ``select`` of the entry ``key`` (``(k,)`` bool); ``what`` says what a picked face is
    in the message ("loaded", "held").

    Raises:
        InputError: the selection picks no face.
    """
    picked = np.zeros(mesh.n_points, dtype=bool)
    picked[select_nodes(mesh, surface_nodes, select, f"{key}.select", scenario_name)] = True
    on = picked[faces].all(axis=1)
    if not on.any():
        raise InputError(f"the selection picks no boundary face (a face is {what} when all "
                         f"its nodes are selected) ({scenario_name}, {key}.select)")
    return on


def build_loads(mesh: TetMesh, surface_nodes: np.ndarray, specs: tuple[LoadSpec, ...],
                scenario_name: str) -> BodyLoad | None:
    """A body's surface loads: each entry on the boundary faces whose nodes are all
    selected (as ``build_driven`` selects nodes), with the consistent nodal forces of a
    unit value on the reference faces (``fem.loads``). None without entries.

    Raises:
        InputError: a selection that picks no boundary face, or a pressure and a traction
            on a common face (naming both entries).
    """
    from tetcontact.fem.loads import surface_pressure_forces, surface_traction_forces
    from tetcontact.mesh.boundary import compute_boundary

    if not specs:
        return None
    faces = compute_boundary(mesh).faces
    X = mesh.points
    entries = []
    loaded = np.full(len(faces), -1)  # the entry that loads each face, by kind
    kinds = {}
    for i, spec in enumerate(specs):
        on = selected_faces(mesh, surface_nodes, faces, spec.select, spec.key, scenario_name,
                            "loaded")
        kind = PRESSURE if spec.pressure is not None else TRACTION
        other = loaded[on]
        clash = other[(other >= 0) & (np.array([kinds.get(j) for j in other]) != kind)] \
            if other.size else other
        if clash.size:
            j = int(clash[0])
            raise InputError(f"pressure and traction on the same faces ({specs[j].key} and "
                             f"{spec.key}); load each face by one kind ({scenario_name}, "
                             f"{spec.key})")
        loaded[on] = i
        kinds[i] = kind
        f = faces[on]
        if kind == PRESSURE:
            values = (spec.pressure,)
            unit = surface_pressure_forces(X, f, 1.0)[None, :]
        else:
            values = tuple(spec.traction)
            unit = np.stack([surface_traction_forces(X, f, e) for e in np.eye(3)])
        entries.append(SurfaceLoad(spec.key, kind, f, values, unit))
    return BodyLoad(tuple(entries))


def rigid_center(built: tuple) -> tuple[float, float, float]:
    """A rigid body's reference point [m]: ``center`` of its ``BodySpec``, or the volume
    centroid of its mesh's corner tets (``built``: ``(BodySpec, TetMesh)``)."""
    spec, mesh = built
    if spec.center is not None:
        return tuple(float(c) for c in spec.center)
    from tetcontact.mesh.checks import tet_volumes

    corners = mesh.points[mesh.cells[:, :4]]
    v = np.abs(tet_volumes(mesh.points, mesh.cells[:, :4]))
    return tuple(float(c) for c in (v @ corners.mean(axis=1)) / v.sum())


def rigid_motion_of(spec, mesh: TetMesh) -> RigidMotion | None:
    """A rigid body's :class:`~tetcontact.model.rigid.RigidMotion` (its reference point:
    :func:`rigid_center`), None when it is fixed."""
    if RigidMotion((0.0, 0.0, 0.0), spec.motion, spec.load).is_fixed:
        return None
    return RigidMotion(rigid_center((spec, mesh)), spec.motion, spec.load)


def check_load_reach(motion: RigidMotion | None, rigid_points: np.ndarray,
                     source_points: np.ndarray, key: str, scenario_name: str) -> None:
    """Refuse a force on a rigid body along which it can meet nothing.

    A body whose prescribed components are all zero moves only along its load-controlled
    ones; a force along axis k moves it along k, and it can touch the deformable body
    only if their bounding boxes overlap across k (in the two other axes). The check
    is skipped when some prescribed component moves (the motion may bring them into
    line).

    Raises:
        InputError: naming ``KEY.load.force.x|y|z``.
    """
    if motion is None or not motion.loaded.size or any(motion.max_speed()):
        return
    lo_r, hi_r = rigid_points.min(axis=0), rigid_points.max(axis=0)
    lo_s, hi_s = source_points.min(axis=0), source_points.max(axis=0)
    for k in motion.loaded[motion.loaded < 3]:
        load = motion.load[k]
        if not (any(load.values) if isinstance(load, LoadTable) else load):
            continue  # a zero force moves nothing
        across = [j for j in range(3) if j != k]
        if all(lo_r[j] <= hi_s[j] and lo_s[j] <= hi_r[j] for j in across):
            continue
        raise InputError(
            f"rigid body carries a force along {'xyz'[k]}, but moving along {'xyz'[k]} it "
            "meets nothing (the bodies do not overlap across that axis): it would move "
            f"without limit; prescribe that component by motion instead ({scenario_name}, "
            f"{key}.load.force.{'xyz'[k]})")


def material_of(solid):
    """The deformable body's material model (``source.material.model``, E [Pa], nu)."""
    return get_material(solid.material_model)(solid.E, solid.nu)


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


def _lacks_rank6(points: np.ndarray, dofs: np.ndarray) -> bool:
    """True when the prescribed ``dofs`` leave one of the six rigid-body modes of the
    nodes at ``points`` [m] ``shape=(n, 3)`` free (``solve.rigid.rigid_mode_rank``)."""
    return rigid_mode_rank(points, dofs) < RIGID_MODES


def check_restrains_rigid_motion(points: np.ndarray, dofs: np.ndarray, scenario: Scenario,
                                 cells: np.ndarray | None = None) -> None:
    """Refuse a source whose prescribed DOFs leave a rigid-body motion free.

    The six rigid-body modes restricted to the prescribed DOFs must have rank 6; otherwise
    K restricted to the free DOFs is singular. With ``cells``, each part that shared faces
    hold together (``mesh.parts.face_connected_parts``) is checked on its own: a part is
    held when its prescribed DOFs, plus the nodes it shares with parts already held (a
    held part fixes them), stop its six modes. Parts that meet only at a node or along an
    edge (a hinge) or not at all therefore each need enough restraint.

    Args:
        points: Node coordinates [m] ``shape=(n, 3)``.
        dofs: Prescribed DOFs ``3 * node + component`` ``shape=(d,)`` int.
        scenario: For messages.
        cells: The source's elements ``shape=(m, 4|10)``; None checks the whole body only.

    Raises:
        InputError: naming the free part (its node count and a node near its centre) when
            the mesh has several parts.
    """
    from collections import deque

    from tetcontact.mesh.parts import face_connected_parts

    key = scenario.body("deformable").key if scenario.bodies else "source"
    where = f"({scenario.path.name}, {key}.boundary)"
    dofs = np.asarray(dofs, dtype=np.int64)
    parts = None if cells is None else face_connected_parts(len(points), cells)
    if parts is None or parts.count == 1:
        if _lacks_rank6(points, dofs):
            raise InputError(
                "the source's prescribed motion leaves a rigid-body motion free (the system "
                f"would be singular); prescribe more components or nodes {where}")
        return
    dof_nodes = dofs // 3
    fixed = np.zeros(len(points), dtype=bool)  # nodes of parts already held
    held = np.zeros(parts.count, dtype=bool)
    # (node, part) incidence, for the parts that meet a held part at its nodes
    inc_part = np.repeat(np.arange(parts.count), np.diff(parts.start))

    def constraint_dofs(nodes: np.ndarray) -> np.ndarray:
        inside = np.zeros(len(points), dtype=bool)
        inside[nodes] = True
        pinned = nodes[fixed[nodes]]
        return np.concatenate([dofs[inside[dof_nodes]],
                               (3 * pinned[:, None] + np.arange(3)).ravel()])

    queue = deque(range(parts.count))
    while queue:
        part = queue.popleft()
        if held[part]:
            continue
        nodes = parts.part_nodes(part)
        if _lacks_rank6(points, constraint_dofs(nodes)):
            continue
        held[part] = True
        fixed[nodes] = True
        hinges = nodes[parts.multiplicity[nodes] > 1]
        if hinges.size:
            meet = np.unique(inc_part[np.isin(parts.nodes, hinges)])
            queue.extend(meet[~held[meet]].tolist())
    if held.all():
        return
    sizes = np.diff(parts.start)
    free = np.flatnonzero(~held)
    part = int(free[np.argmax(sizes[free])])
    nodes = parts.part_nodes(part)
    centre = points[nodes].mean(axis=0)
    near = int(nodes[np.argmin(np.linalg.norm(points[nodes] - centre, axis=1))])
    x = ", ".join(f"{c:.6g}" for c in points[near])
    shared = int((parts.multiplicity[nodes] > 1).sum())
    how = (f"the source mesh has {parts.count} parts that no shared element face connects, "
           f"and the part of {nodes.size} nodes around node {near} at ({x}) m "
           + (f"is joined to the rest only through {shared} node(s) (no shared face: a hinge)"
              " and " if shared else ""))
    raise InputError(
        f"{how}is not held: its prescribed motion leaves a rigid-body motion free (the "
        f"system would be singular; {free.size} of {parts.count} parts are free); prescribe "
        f"motion on every part or remove the loose ones {where}")
