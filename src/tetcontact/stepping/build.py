"""One body set-up for every formulation: from the scenario's bodies and pairs to the
``model.Problem`` that the formulation's run hook (``registry.Formulation.run``) turns
into a :class:`~tetcontact.stepping.session.RunProblem`.

Every body is set up here once, the same way whatever the formulation: its mesh (built
in the order of ``scenario.bodies``; a signal while meshing stops at once), on a resume
the check that it is the mesh the saved state was computed on, and

- a deformable body: its surface (``common.SourceBody``), its driven DOFs
  (``setup.build_driven``), its surface loads (``setup.build_loads``), the check that its
  driven DOFs hold its rigid-body motion (``setup.check_restrains_rigid_motion``; a body
  in a pair may instead be held by its contact when the formulation says so,
  ``Formulation.contact_holds``) and the bounds of its motion
  (``bounds.check_motion_bounds``);
- a rigid body: its motion, one ``model.RigidMotion`` for every formulation
  (``setup.rigid_motion_of``; None: held), and for a pair against it, the check that a
  load on it can move it into contact (``setup.check_load_reach``).

Each pair's ``source`` is its slave (``choose_slave``: as given, the only deformable
body, or the finer mesh): the node-to-surface formulations' deformable body, mortar's
slave.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tetcontact.elements import ELEMENTS
from tetcontact.errors import InputError
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import DEFORMABLE, RIGID, Body, ContactPair, Problem
from tetcontact.scenario import BodySpec, Scenario
from tetcontact.stepping.base import Stepper, StepperContext
from tetcontact.stepping.bounds import check_motion_bounds
from tetcontact.stepping.common import SourceBody, Timers, mean_edge_length
from tetcontact.stepping.registry import Formulation, get_formulation, make_stepper
from tetcontact.stepping.resume import check_meshes, mesh_fingerprint
from tetcontact.stepping.session import Interrupted
from tetcontact.stepping.setup import (
    build_driven,
    build_loads,
    build_mesh,
    check_load_reach,
    check_restrains_rigid_motion,
    material_of,
    rigid_motion_of,
    rigid_translation_velocity,
)

__all__ = ["BodySet", "choose_slave", "read_meshes", "set_up_bodies"]


@dataclass(frozen=True)
class BodySet:
    """Every body of a run, set up, and its contact pairs: what a formulation's run hook
    receives.

    Attributes:
        scenario: The validated scenario.
        formulation: The registry entry of ``scenario.run.formulation``.
        problem: The bodies (``scenario.bodies`` order, DOFs numbered) and the pairs
            (``scenario.contacts`` order, each ``source`` its slave).
        surfaces: Each deformable body's surface (``common.SourceBody``), by name.
        slave_choices: Why each pair's source is its source (summary.json).
        timers: The run's timers.
    """

    scenario: Scenario
    formulation: Formulation
    problem: Problem
    surfaces: Mapping[str, SourceBody]
    slave_choices: tuple[str, ...]
    timers: Timers

    @property
    def meshes(self) -> dict[str, TetMesh]:
        """Every body's mesh by name, in body order."""
        return {b.name: b.mesh for b in self.problem.bodies}

    def mesh_fingerprints(self) -> dict[str, Any]:
        """The saved state's ``meshes``: each mesh's ``resume.mesh_fingerprint`` under its
        key (:func:`saved_mesh_keys`)."""
        return {key: mesh_fingerprint(self.problem.body(name).mesh)
                for key, (name, _) in saved_mesh_keys(self.scenario,
                                                      self.formulation).items()}

    def stepper(self, share: Any = None, geometry: Mapping[str, Any] | None = None
                ) -> Stepper:
        """The formulation's stepper of every pair (``registry.make_stepper``, the pair's
        key ``contact[0].formulation`` or ``run.formulation`` in its refusals).

        Args:
            share: A distributed run's element share (None: serial).
            geometry: Contact geometry the hook has built already, by body name (with
                :attr:`surfaces`, so that its checks and the stepper share one).
        """
        sc = self.scenario
        first = self.problem.body(self.problem.pairs[0].source)
        spec = next(b for b in sc.bodies if b.name == first.name)
        context = StepperContext(
            self.problem, tuple(range(len(self.problem.pairs))), sc.run.dt,
            translation=rigid_translation_velocity(spec.solid.boundary),
            solver=sc.run.solver, timers=self.timers, share=share,
            geometry={**self.surfaces, **(geometry or {})})
        return make_stepper(sc.run.formulation, context, sc.run,
                            key=f"{sc.contacts[0].key}.formulation")


def saved_mesh_keys(scenario: Scenario, formulation: Formulation
                    ) -> dict[str, tuple[str, str]]:
    """The saved state's mesh keys: ``{key: (body name, how a message names it)}``; by
    role ("target", "source": a node-to-surface run's state, as it always was) when the
    formulation says so (``Formulation.meshes_by_role``), else by body name."""
    if formulation.meshes_by_role:
        return {role: (scenario.body(kind).name, f"the {role} mesh")
                for role, kind in (("target", RIGID), ("source", DEFORMABLE))}
    return {b.name: (b.name, f"the mesh of body '{b.name}'") for b in scenario.bodies}


def read_meshes(scenario: Scenario, *, cached_only: bool = False
                ) -> tuple[dict[str, TetMesh], dict[str, SourceBody]] | None:
    """Every body's mesh, read or generated (cached) and placed, and each deformable
    body's surface (``SourceBody``), by body name.

    With ``cached_only`` no mesh is generated: None when a generated mesh is not in the
    cache (a distributed run's worker reads ahead only what is there).

    Raises:
        InputError: a mesh that cannot be read, generated or placed (one line).
    """
    name = scenario.path.name
    meshes: dict[str, TetMesh] = {}
    for b in scenario.bodies:
        order = ELEMENTS[b.solid.element].order if b.kind == DEFORMABLE else 1
        mesh = build_mesh(b.mesh, order, f"{b.key}.mesh", name, cached_only=cached_only)
        if mesh is None:
            return None
        meshes[b.name] = mesh
    surfaces = {b.name: SourceBody(meshes[b.name]) for b in scenario.bodies
                if b.kind == DEFORMABLE}
    return meshes, surfaces


def set_up_bodies(scenario: Scenario, out: Path, saved: tuple[Any, dict] | None, guard,
                  timers: Timers, meshed: tuple[dict[str, TetMesh], dict[str, SourceBody]]
                  | None = None) -> BodySet:
    """Every body of ``scenario`` set up and checked (module text), and the pairs.

    Args:
        scenario: The validated scenario.
        out: The output folder (messages).
        saved: The saved state being resumed (its meshes are checked), or None.
        guard: The run's signal guard (its ``name`` in the message of a signal while
            meshing).
        timers: The run's timers (``mesh``).
        meshed: ``read_meshes(scenario)``'s result when already read, or None.

    Raises:
        InputError: a body or pair the checks refuse (one line naming the key).
        Interrupted: a signal while meshing.
    """
    name = scenario.path.name
    formulation = get_formulation(scenario.run.formulation)
    try:
        with timers.phase("mesh"):
            meshes, surfaces = meshed if meshed is not None else read_meshes(scenario)
    except KeyboardInterrupt:  # meshing runs in a child process, stopped at once
        raise Interrupted(f"interrupted by {guard.name} while meshing, before the first "
                          f"step; nothing to keep ({out})") from None
    if saved is not None:
        keys = {b.name: b.key for b in scenario.bodies}
        check_meshes(saved[1], {key: (meshes[n], what, keys[n]) for key, (n, what)
                                in saved_mesh_keys(scenario, formulation).items()},
                     out, name)
    in_pairs = {n for c in scenario.contacts for n in c.pair}
    bodies = [_deformable_body(scenario, b, meshes[b.name], surfaces[b.name],
                               formulation.contact_holds and b.name in in_pairs)
              if b.kind == DEFORMABLE else
              Body(b.name, RIGID, meshes[b.name], meshes[b.name].element,
                   motion=rigid_motion_of(b, meshes[b.name]))
              for b in scenario.bodies]
    by_name = {b.name: b for b in bodies}
    pairs, choices = [], []
    for c in scenario.contacts:
        slave, why = choose_slave(scenario, meshes, c.slave, c.pair)
        master = next(n for n in c.pair if n != slave)
        rigid = by_name[master]
        if rigid.kind == RIGID:
            check_load_reach(rigid.motion, rigid.mesh.points, meshes[slave].points,
                             next(b.key for b in scenario.bodies if b.name == master), name)
        pairs.append(ContactPair(slave, master, c.formulation, friction=c.friction))
        choices.append(why)
    return BodySet(scenario, formulation, Problem.from_bodies(bodies, pairs), surfaces,
                   tuple(choices), timers)


def _deformable_body(scenario: Scenario, spec: BodySpec, mesh: TetMesh,
                     surface: SourceBody, held_by_contact: bool) -> Body:
    """A deformable body: its driven DOFs, loads and material, and the checks of its
    motion (``held_by_contact``: it may be held by its contact instead of its driven
    DOFs)."""
    name = scenario.path.name
    driven = build_driven(mesh, surface.surface_nodes, spec.solid.boundary, name)
    load = build_loads(mesh, surface.surface_nodes, spec.solid.loads, name)
    one = dataclasses.replace(scenario, bodies=(spec,), source=spec.solid)
    if not held_by_contact:
        try:
            check_restrains_rigid_motion(mesh.points, driven.dofs, one, mesh.cells)
        except InputError as exc:
            if any(spec.name in c.pair for c in scenario.contacts):
                raise
            raise InputError(  # the message names the body in no pair, not "the source"
                str(exc).replace("the source's", f"body '{spec.name}' (in no contact "
                                 "pair)'s").replace("the source mesh",
                                                    f"the mesh of '{spec.name}'")
            ) from None
    check_motion_bounds(mesh.points, one)
    return Body(spec.name, DEFORMABLE, mesh, mesh.element, material=material_of(spec.solid),
                driven=driven, load=load)


def choose_slave(scenario: Scenario, meshes: Mapping[str, TetMesh], given: str | None,
                 pair: tuple[str, str] | None = None) -> tuple[str, str]:
    """The slave body of ``pair`` (default: the first pair's) and why: as given, the only
    deformable body, or the finer mesh (smaller mean edge length; equal: more nodes;
    equal: the pair's first)."""
    if given is not None:
        return given, "given (contact.slave)"
    kinds = {b.name: b.kind for b in scenario.bodies}
    pair = scenario.contacts[0].pair if pair is None else pair
    soft = [n for n in pair if kinds[n] == DEFORMABLE]
    if len(soft) == 1:
        return soft[0], "the deformable body (the other is rigid)"

    def key(n: str) -> tuple[float, int, int]:
        m = meshes[n]
        return (mean_edge_length(m.points, m.cells[:, :4]), -m.n_points, pair.index(n))

    return min(pair, key=key), "the finer mesh (smaller mean edge length)"
