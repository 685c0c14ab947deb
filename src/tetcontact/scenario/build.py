"""Validated documents (``scenario.documents.Parts``) as the records the run reads
(``scenario.spec``): one builder for both forms."""

from __future__ import annotations

import copy
import math
from pathlib import Path

from pydantic import BaseModel

from tetcontact.scenario.documents import Parts
from tetcontact.scenario.messages import Loc
from tetcontact.scenario.schema import MORTAR, FileMesh, Shaped
from tetcontact.scenario.spec import (
    BodySpec,
    BoundarySpec,
    ContactSpec,
    LoadSpec,
    MeshSpec,
    OutputSpec,
    Refine,
    RunSpec,
    Scenario,
    Selection,
    SourceSpec,
    TargetSpec,
    ThermalConditionSpec,
    ThermalSpec,
)

__all__ = ["build_scenario"]


def _key(loc: Loc) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else ("." if i else "") + p
                   for i, p in enumerate(loc))


def _mesh(m: BaseModel, base: Path, max_elements: int, rigid: bool) -> MeshSpec:
    placement = {"translate": m.translate, "scale": m.scale,
                 "rotate_axis": m.rotate.axis if m.rotate else None,
                 "rotate_angle": m.rotate.angle if m.rotate else 0.0}
    if isinstance(m, FileMesh):
        path = Path(m.file)
        return MeshSpec(file=path if path.is_absolute() else base / path, **placement)
    assert isinstance(m, Shaped)
    params = {k: getattr(m, k) for k in m.params}
    if rigid and m.shape == "box":  # only a rigid body's surface is used: one element across
        params["surface_only"] = True
    r = m.refine
    refine = None if r is None else Refine(point=r.point, radius=r.radius, size=r.size)
    return MeshSpec(shape=m.shape, params=params, refine=refine, max_elements=max_elements,
                    **placement)


def _selection(s: BaseModel) -> Selection:
    return Selection(surface=s.surface, group=s.group,
                     halfspace=(s.halfspace.point, s.halfspace.normal) if s.halfspace else None,
                     box=(s.box.lower, s.box.upper) if s.box else None)


def _load(x: BaseModel, key: str) -> LoadSpec:
    t = x.traction
    return LoadSpec(select=_selection(x.select), key=key,
                    pressure=x.pressure if "pressure" in x.model_fields_set else None,
                    traction=None if t is None else (t.x, t.y, t.z))


def _thermal(b: BaseModel, key: str) -> ThermalSpec:
    """A deformable body's thermal keys (run.thermal is set; the document checked them)."""
    m = b.material
    conditions = []
    for i, x in enumerate(b.thermal or ()):
        k = f"{key}.thermal[{i}]"
        if "convection" in x.model_fields_set:
            c = ThermalConditionSpec(_selection(x.select), k, "convection", x.convection.h,
                                     x.convection.T_inf)
        else:
            kind = "temperature" if "temperature" in x.model_fields_set else "flux"
            c = ThermalConditionSpec(_selection(x.select), k, kind, getattr(x, kind))
        conditions.append(c)
    return ThermalSpec(conductivity=m.conductivity, density=m.density or 0.0,
                       heat_capacity=m.heat_capacity or 0.0, expansion=m.expansion or 0.0,
                       temperature0=b.temperature0, conditions=tuple(conditions))


def _boundary(b: BaseModel, key: str) -> BoundarySpec:
    select = _selection(b.select)
    comps = b.velocity.components()
    return BoundarySpec(select=select, key=key,
                        velocity={i: v for i, v in comps.items() if isinstance(v, float)},
                        tables={i: v for i, v in comps.items() if not isinstance(v, float)})


def _six(table: BaseModel | None, names: tuple[str, str]) -> tuple:
    """A rigid body's motion or load as six entries (translation x, y, z, then rotation
    x, y, z; None where not given)."""
    out: list = [None] * 6
    for j, name in enumerate(names):
        vec = getattr(table, name, None) if table is not None else None
        if vec is not None:
            for i, v in vec.components().items():
                out[3 * j + i] = v
    return tuple(out)


def _run(p: Parts) -> RunSpec:
    c = p.contacts[0][1]
    r = p.run
    options = {k: getattr(c, k) for k in ("max_contact_iterations", "max_active_set_iterations",
                                          "friction", "max_newton_iterations", "max_cutbacks")
               if hasattr(c, k)}
    return RunSpec(formulation=c.formulation, dt=r.dt, steps=r.steps,
                   snapshots=tuple(r.snapshots), solver=r.solver, output_every=r.output_every,
                   max_elements=r.max_elements, petsc=tuple(r.petsc), threads=r.threads,
                   thermal=r.thermal, **options)


def build_scenario(p: Parts, path: Path, text: str, document: dict,
                   given_in_contact: bool) -> Scenario:
    """The scenario of a checked document.

    Args:
        p: The validated document's bodies and pairs.
        path: The scenario file (relative mesh paths are relative to its folder).
        text: The file's text; ``document`` the decoded document (both for the resume check).
        given_in_contact: Whether the pair's options were written in ``[[contact]]``
            (its ``ContactSpec.key``), not in ``[run]``.
    """
    run = _run(p)
    bodies = []
    for loc, b in p.bodies:
        key = _key(loc)
        rigid = b.kind == "rigid"
        mesh = _mesh(b.mesh, path.parent, run.max_elements, rigid)
        solid = None
        if not rigid:
            E, nu = b.material.constants
            solid = SourceSpec(mesh=mesh, E=E, nu=nu, element=b.element,
                               material_model=b.material.model,
                               boundary=tuple(_boundary(x, f"{key}.boundary[{i}]")
                                              for i, x in enumerate(b.boundary)),
                               loads=tuple(_load(x, f"{key}.load[{i}]")
                                           for i, x in enumerate(b.load or ())),
                               thermal=_thermal(b, key) if run.thermal else None)
        six = {}
        if rigid:
            six = {"motion": _six(b.motion, ("velocity", "angular_velocity")),
                   "load": _six(b.load, ("force", "moment")), "center": b.center}
        bodies.append(BodySpec(name=b.name, kind=b.kind, key=key, mesh=mesh, solid=solid,
                               temperature=b.temperature if rigid else None, **six))
    first = next(b for b in bodies if b.kind == "deformable")
    if p.mortar:
        # every pair by mortar (documents.check_document): the pairs as written
        contacts = tuple(ContactSpec(pair=c.pair, formulation=MORTAR,
                                     max_contact_iterations=run.max_contact_iterations,
                                     max_active_set_iterations=run.max_active_set_iterations,
                                     key=_key(loc), slave=c.slave, conductance=c.conductance,
                                     friction=c.friction,
                                     heat_partition=(0.5 if c.heat_partition is None
                                                     else c.heat_partition))
                         for loc, c in p.contacts)
        other = next(b for b in bodies if b is not first)
    else:
        loc, c = p.contacts[0]
        other = next(b for b in bodies if b.kind == "rigid")
        contacts = (ContactSpec(pair=(first.name, other.name), formulation=run.formulation,
                                max_contact_iterations=run.max_contact_iterations,
                                max_active_set_iterations=run.max_active_set_iterations,
                                key=_key(loc) if given_in_contact else "run",
                                friction=run.friction, conductance=c.conductance,
                                heat_partition=(0.5 if c.heat_partition is None
                                                else c.heat_partition),
                                written=None if p.legacy else tuple(c.pair)),)
    section = None
    if p.output.section is not None:
        s = p.output.section
        length = math.sqrt(sum(x * x for x in s.normal))
        section = (s.point, tuple(x / length for x in s.normal))
    return Scenario(path=path, run=run, target=TargetSpec(mesh=other.mesh), source=first.solid,
                    text=text, output=OutputSpec(section=section),
                    data=copy.deepcopy(document), bodies=tuple(bodies), contacts=contacts)
