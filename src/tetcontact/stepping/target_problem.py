"""One deformable body against a rigid target (the [source]/[target] form, or two
``[[bodies]]`` with a formulation of ``stepping/registry.py``): what the run driver
writes of it (:class:`~tetcontact.stepping.session.RunProblem`).

Outputs (docs/scenario.md): ``SOURCE_NNNN.vtu`` per written step (``displacement``,
``contact``, ``contact_force``, the stepper's extra point data, ``contact_pressure``,
``gap``; ``von_mises`` and extra cell data), ``TARGET.vtu``, history.csv with
``io.history.HISTORY_HEADER`` (the [[bodies]] form: ``io.history.target_pair_header``,
then the rigid body's columns), summary.json (:class:`RunSummary`), the snapshot figures
drawn as the run goes (``stepping/snapshots.py``) and ``figures/force.png``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from tetcontact.contact.project import min_signed_distance
from tetcontact.io.history import HISTORY_HEADER, pair_name, target_pair_header
from tetcontact.io.results import ResultWriter
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import DEFORMABLE, RIGID
from tetcontact.scenario import Scenario
from tetcontact.stepping.base import Stepper
from tetcontact.stepping.build import BodySet
from tetcontact.stepping.certificate import summary_entry
from tetcontact.stepping.common import SourceBody, Timers, mean_edge_length
from tetcontact.stepping.output_fields import SurfaceFields, closest_distance, surface_fields
from tetcontact.stepping.overlap import check_initial_overlap
from tetcontact.stepping.rigid_body import RigidPart
from tetcontact.stepping.session import Fields, StepOutput
from tetcontact.stepping.setup import rigid_center
from tetcontact.stepping.snapshots import SnapshotFigures, SnapshotState
from tetcontact.stepping.strain import (
    SMALL_STRAIN_LIMIT,
    max_principal_strain,
    small_strain_warning,
)
from tetcontact.stepping.target_notes import (
    BodyWords,
    apply_petsc_options,
    left_inside,
    no_contact_message,
    note_driven_penetration,
    scenario_is_legacy,
    single_pass_message,
)
from tetcontact.stepping.target_records import (
    BodiesRow,
    HistoryRow,
    RunSummary,
    step_vtu_arrays,
)

__all__ = ["TargetRun", "scenario_is_legacy", "target_run"]


class TargetRun:
    """The bodies, stepper and records of a run against a rigid target.

    Args:
        scenario: The validated scenario.
        source_mesh, target_mesh: The deformable body's and the rigid body's meshes.
        source: The deformable body's surface (``common.SourceBody``).
        target: The rigid target (``contact.target.RigidTarget``).
        deformable: The deformable ``model.Body`` (its material).
        stepper: The formulation's stepper.
        timers: The run's timers (``output`` holds the surface fields).
        rigid_body: The rigid body's ``(BodySpec, TetMesh)`` in the [[bodies]] form (its
            reference point), None in the [source]/[target] form.
        share: A distributed run's ``solve.distributed.ElementShare`` (the VTU's cell
            data are its own cells' only); None: every cell (serial).
        fingerprints: The saved state's ``meshes`` (``build.BodySet.mesh_fingerprints``).
    """

    def __init__(self, scenario: Scenario, source_mesh: TetMesh, target_mesh: TetMesh,
                 source: SourceBody, target: Any, deformable: Any, stepper: Stepper,
                 timers: Timers, rigid_body: Any = None, share: Any = None, *,
                 fingerprints: dict[str, Any]):
        self.scenario, self.run = scenario, scenario.run
        # a distributed run's element share: its own cells are its VTU piece's cells
        self.share = share
        self.own = None if share is None else share.elements
        self.source_mesh, self.target_mesh = source_mesh, target_mesh
        self.source, self.target, self.body = source, target, deformable
        self.stepper, self.timers = stepper, timers
        self.fingerprints = fingerprints  # the saved state's meshes (BodySet)
        self.source_name = scenario.body("deformable").name
        self.rigid_name = scenario.body("rigid").name
        # the messages' and figures' words for the two bodies (their names, [[bodies]])
        self.words = BodyWords.of(scenario)
        # the moving rigid body's part (stepping/rigid_body.py), None when it is held
        self.moving = getattr(stepper, "rigid", None)
        # the [[bodies]] form: the rigid body's columns (its placement, force and moment)
        self.rigid_columns = not scenario_is_legacy(scenario)
        # the [[bodies]] form names the pair's columns PAIR_... (io.history), the other
        # keeps the header it always had
        c = scenario.contacts[0]
        self.header = (target_pair_header(pair_name(c.written or c.pair))
                       + RigidPart.column_names(self.rigid_name)
                       if self.rigid_columns else HISTORY_HEADER)
        # a held rigid body's reference point (its resultant's moment)
        self.rigid_center = (None if rigid_body is None else
                             np.asarray(rigid_center(rigid_body), dtype=float))
        # the VTUs written per step: a moving rigid body moves with its series
        self.deformable = {self.source_name: source_mesh}
        self.rigid = {self.rigid_name: target_mesh}
        if self.moving is not None:
            self.deformable[self.rigid_name] = self.rigid.pop(self.rigid_name)
        self.source_faces = compute_boundary(source_mesh).faces
        n = source_mesh.n_points
        self.rest = self.surface_fields(source_mesh.points, np.zeros(n, bool),
                                        np.zeros((n, 3)))
        self.summary_fixed = _initial_summary(scenario, self)
        self.closest: list[float] = [float("inf"), 0]  # smallest gap [m] and its step
        self.max_strain: list[float] | None = None  # largest strain [-] and its step
        self.step_control: dict[str, Any] | None = None  # finite strain: per step
        self.driven_seen: dict[str, Any] | None = None  # deepest driven node inside
        self.single_pass_warned = self.strain_warned = False  # each once per run
        self.warn: Callable[[str], None] = print
        self.figures: SnapshotFigures | None = None
        self._fields: SurfaceFields | None = None  # of the step being committed

    def bind(self, warn: Callable[[str], None]) -> None:
        self.warn = warn
        self.figures = SnapshotFigures(self.target, self.source, self.scenario.output.section,
                                       warn, self.rigid_name if self.moving else None,
                                       words=self.words)

    def set_run_info(self, resumed_from_step, threads, distribution) -> None:
        s = self.summary_fixed
        s.resumed_from_step, s.threads, s.distribution = resumed_from_step, threads, distribution

    def surface_fields(self, points: np.ndarray, contact: np.ndarray, force: np.ndarray,
                       extra: dict[str, np.ndarray] | None = None,
                       rigid: Any = None) -> SurfaceFields:
        """Gap and contact pressure of a source state (``output_fields.surface_fields``):
        points ``(n, 3)`` [m], contact ``(n,)`` bool, force ``(n, 3)`` [N]; ``rigid``:
        the moving target's ``RigidBodyStep`` (the points are taken into its frame)."""
        pl = None
        if rigid is not None:
            pl = self.moving.placement(rigid.q)
            points, force = pl.to_body(points), pl.unrotate(force)
        with self.timers.phase("output"):
            fk = surface_fields(self.target, points, self.source.surface_nodes,
                                self.source_faces, contact, force, extra)
        if pl is not None:
            fk = fk._replace(contact_normal=pl.rotate(fk.contact_normal[None])[0])
        return fk

    def closest_distance(self, points: np.ndarray,
                         extra: dict[str, np.ndarray] | None = None, rigid: Any = None) -> float:
        """The smallest gap [m] over the source surface nodes of a state (points ``(n, 3)``
        [m]): ``surface_fields(...).closest_distance`` without the fields, projecting
        only the nodes that can hold it (``contact.project.min_signed_distance``, the same
        value); from the stepper's own ``gap`` when ``extra`` has one; ``rigid``: the
        moving target's ``RigidBodyStep`` (the points are taken into its frame)."""
        with self.timers.phase("output"):
            if extra and "gap" in extra:
                return closest_distance(np.asarray(extra["gap"], dtype=float),
                                        self.source.surface_nodes)
            if rigid is not None:
                points = self.moving.placement(rigid.q).to_body(points)
            return min_signed_distance(self.target, points[self.source.surface_nodes])

    def step_fields(self, res) -> dict[str, Fields]:
        """Every written body's VTU point and cell data of step ``res``, by body (what a
        distributed run's other ranks write: no ``observe`` there clears the cache)."""
        self._fields = None
        return self._fields_of(res, self._step_fields(res))

    def _mine(self, res, fields: Fields) -> Fields:
        """A distributed run's piece: the cell data of this rank's own cells (the
        stepper's when it computed only those, ``res.cells``; else taken from the whole
        arrays of a stepper that computes every cell, finite strain)."""
        pd, cd = fields
        if self.own is None or res.cells is not None:
            return fields
        return pd, {k: np.asarray(v)[self.own] for k, v in cd.items()}

    def gather_for_commit(self, res, snapshot: bool) -> None:
        """What rank 0's commit of step ``res`` gathers (every rank calls it there):
        the von Mises stress of a snapshot step (``snapshot``)."""
        if snapshot:
            self.snapshot_von_mises(res)

    def snapshot_von_mises(self, res) -> np.ndarray | None:
        """Step ``res``'s von Mises stress of every cell ``(m,)`` [Pa] for its snapshot
        figure: a distributed stepper's own cells gathered onto rank 0 (collective:
        every rank calls it at a snapshot step; None on the others)."""
        if res.cells is None:
            return res.von_mises
        return self.share.gather_cells(res.von_mises)

    def _fields_of(self, res, fk) -> dict[str, Fields]:
        """The VTUs' data of step ``res`` by body (``fk``: its ``SurfaceFields``)."""
        out = {self.source_name: self._mine(res, step_vtu_arrays(res, fk))}
        if self.moving is not None:
            P = self.target_mesh.points
            out[self.rigid_name] = ({"displacement": self.moving.placement(
                res.rigid.q).to_world(P) - P}, {})
        return out

    def rest_fields(self, body: str) -> Fields:
        if body != self.source_name:  # the moving rigid body at rest
            return {"displacement": np.zeros((self.target_mesh.n_points, 3))}, {}
        n = self.source_mesh.n_points
        m = self.source_mesh.n_cells if self.own is None else self.own.size
        zeros = np.zeros((n, 3))
        return ({"displacement": zeros, "contact": np.zeros(n, np.int8),
                 "contact_force": zeros, "contact_pressure": self.rest.contact_pressure,
                 "gap": self.rest.gap}, {"von_mises": np.zeros(m)})

    def mesh_fingerprints(self) -> dict[str, Any]:
        """The saved ``meshes`` (``build.BodySet.mesh_fingerprints``: keys "target",
        "source", as the state has always had)."""
        return self.fingerprints

    def row_of_record(self, values: list[int | float]) -> HistoryRow:
        if self.rigid_columns:
            return BodiesRow.from_record(values)
        return HistoryRow.from_record(values)

    # ----------------------------------------------------------------- steps

    def observe(self, res) -> StepOutput:
        k = res.step
        self.driven_seen = note_driven_penetration(res, self.driven_seen, self.warn,
                                                   self.words)
        if not self.single_pass_warned and left_inside(res, self.stepper.pen_tol):
            self.single_pass_warned = True
            self.warn(single_pass_message(res, self.run.max_contact_iterations, self.words))
        self._note_strain(res)
        self._fields = None  # computed only if the step writes its VTU (or a snapshot)
        closest = self.closest_distance(res.points, res.extra_point_data, res.rigid)
        if closest < self.closest[0]:
            self.closest[:] = [closest, k]
        if res.max_strain is not None and (self.max_strain is None
                                           or res.max_strain > self.max_strain[0]):
            self.max_strain = [float(res.max_strain), k]
        if res.step_control is not None:
            sc = self.step_control or {"newton_iterations": [], "cutbacks": []}
            sc["newton_iterations"].append(list(res.step_control["newton_iterations"]))
            sc["cutbacks"].append(int(res.step_control["cutbacks"]))
            self.step_control = sc
        return StepOutput(self._row(res), lambda: self._fields_of(res, self._step_fields(res)))

    def _step_fields(self, res) -> SurfaceFields:
        """Step ``res``'s gap and pressure, computed once (for its VTU and its snapshot)."""
        if self._fields is None:
            self._fields = self.surface_fields(res.points, res.contact, res.contact_force,
                                               res.extra_point_data, res.rigid)
        return self._fields

    def _row(self, res):
        """The step's history row (with the rigid body's columns in the [[bodies]]
        form: from the stepper when the body moves, else the resultant of the nodal
        contact forces at the nodes' positions about its reference point)."""
        row = HistoryRow.of_step(res)
        if not self.rigid_columns:
            return row
        if res.rigid is not None:
            return BodiesRow(row, res.rigid.values())
        a = np.flatnonzero(res.contact)
        f, r = res.contact_force[a], res.points[a] - self.rigid_center
        resultant = -np.concatenate([f.sum(axis=0), np.cross(r, f).sum(axis=0)])
        return BodiesRow(row, (0.0,) * 6 + tuple(float(v) for v in resultant))

    def _note_strain(self, res) -> None:
        """The step's largest strain (small strain: computed here) and, once per run, the
        warning of a linear-elastic run beyond ``SMALL_STRAIN_LIMIT`` (stepping/strain.py)."""
        if res.max_strain is None:
            with self.timers.phase("output"):
                res.max_strain = max_principal_strain(self.source_mesh.points,
                                                      self.source_mesh.cells, res.displacement)
        if not self.strain_warned and self.body.material.is_linear \
                and res.max_strain > SMALL_STRAIN_LIMIT:
            self.warn(small_strain_warning(res.step, res.max_strain,
                                          self.scenario.body(DEFORMABLE).key))
            self.strain_warned = True

    def on_open(self, writer: ResultWriter, snapshots: dict[int, float]) -> None:
        self.closest[:] = [self.rest.closest_distance, 0]
        if 0 in snapshots:
            m = self.source_mesh
            self.figures.draw(writer, SnapshotState(
                0.0, m.points, np.zeros(m.n_cells), np.zeros(m.n_points, bool),
                self.rest.contact_pressure, self.rest.gap))

    def on_commit(self, writer: ResultWriter, res, snapshots: dict[int, float]) -> None:
        if res.step in snapshots:  # drawn in the background (stepping/snapshots.py)
            fk = self._step_fields(res)
            placed = None
            if self.moving is not None:  # as its VTU has it (points + displacement)
                P = self.target_mesh.points
                placed = P + (self.moving.placement(res.rigid.q).to_world(P) - P)
            self.figures.draw(writer, SnapshotState(
                snapshots[res.step], res.points, self.snapshot_von_mises(res), res.contact,
                fk.contact_pressure, fk.gap, placed), background=True)

    def complete(self, writer: ResultWriter, rows: list[HistoryRow],
                 snapshots: dict[int, float]) -> dict[str, Any]:
        """The force figure, every snapshot redrawn in one range, the 'never touched'
        warning when no step had contact."""
        if rows:
            from tetcontact.io.figures import plot_force

            t = np.array([r.time for r in rows], dtype=float)
            force = np.array([(r.force_x, r.force_y, r.force_z) for r in rows], dtype=float)
            nodes = np.array([r.contact_nodes for r in rows], dtype=float)
            writer.write_figure("force.png", lambda p: plot_force(
                p, np.r_[0.0, t], np.vstack([np.zeros(3), force]), np.r_[0, nodes],
                f"Contact force on {self.words.the('source')}"))
        figures = self.figures.redraw_all(writer, snapshots)
        if rows and not any(r.contact_nodes > 0 for r in rows) and self.closest[0] > 0:
            # (a closest distance <= 0 means driven nodes went inside: warned already)
            self.warn(no_contact_message(self.closest, self.run.dt, self.words))
        return figures

    def close(self) -> None:
        if self.figures is not None:
            self.figures.close()

    # ----------------------------------------------------------------- records, summary

    def records(self) -> dict[str, Any]:
        return {"closest": self.closest, "driven_penetration": self.driven_seen,
                "max_strain": self.max_strain, "step_control": self.step_control,
                "warned": {"strain": self.strain_warned,
                           "single_pass": self.single_pass_warned}}

    def load_records(self, meta: dict[str, Any]) -> None:
        self.closest = list(meta.get("closest", self.closest))
        self.max_strain = meta.get("max_strain")
        self.step_control = meta.get("step_control")
        self.driven_seen = meta.get("driven_penetration")
        # each warning once per run, a resumed one included
        warned = meta.get("warned", {})
        self.strain_warned = bool(warned.get("strain", False))
        self.single_pass_warned = bool(warned.get("single_pass", False))

    def summary(self, status: str, message: str, committed: int, rows: list[HistoryRow],
                warnings: list[str], timers: Timers, wall_seconds: float,
                figures: dict[str, Any] | None) -> dict[str, Any]:
        return fill_summary(self.summary_fixed, self.stepper, status, message, committed,
                            rows, self.closest, self.max_strain, self.step_control,
                            self.driven_seen, warnings, timers, wall_seconds, figures
                            ).as_dict()


def fill_summary(s: RunSummary, stepper, status: str, message: str, committed: int,
                 done: list[HistoryRow], closest: list[float],
                 max_strain: list[float] | None, step_control: dict[str, Any] | None,
                 driven_seen: dict[str, Any] | None, warnings: list[str], timers: Timers,
                 wall_seconds: float, figures: dict[str, Any] | None = None) -> RunSummary:
    """``s`` filled from the records of steps 1..``committed`` (``done``: their rows)."""
    last = done[-1] if done else None
    s.status, s.message = status, message
    s.steps_completed = s.last_good_step = committed
    s.last_good_time = committed * s.dt
    s.substeps = stepper.substeps_total
    s.driven_penetration = driven_seen
    s.contact_iterations = stepper.contact_iterations_total
    s.final_force = [last.force_x, last.force_y, last.force_z] if last else [0.0, 0.0, 0.0]
    s.final_contact_nodes = int(last.contact_nodes) if last else 0
    s.max_penetration = max((float(r.max_penetration) for r in done), default=0.0)
    s.contact_steps = sum(1 for r in done if r.contact_nodes > 0)
    s.closest_distance = closest[0] if np.isfinite(closest[0]) else None
    s.closest_distance_step = int(closest[1])
    s.max_strain = (None if max_strain is None else
                    {"value": max_strain[0], "step": int(max_strain[1])})
    s.step_control = step_control
    s.timings = timers.as_dict()
    s.friction = stepper.friction_summary()
    s.certificate = summary_entry([(r.step, r.certificate()) for r in done],
                                  stepper.certificate_tolerances)
    s.warnings = warnings
    s.wall_seconds = wall_seconds
    s.figures = figures
    return s


def _initial_summary(scenario: Scenario, built: TargetRun) -> RunSummary:
    """The summary's fixed part: the scenario's choices and the meshes' counts."""
    source, target = built.source, built.target
    return RunSummary(
        scenario=str(scenario.path), formulation=scenario.run.formulation,
        element=scenario.source.element,
        source={"nodes": built.source_mesh.n_points, "elements": built.source_mesh.n_cells,
                "surface_nodes": int(source.surface_nodes.size), "element_size": source.h},
        target={"nodes": built.target_mesh.n_points, "elements": built.target_mesh.n_cells,
                "layer_thickness": target.layer_thickness,
                "element_size": mean_edge_length(target.points, target.tets)},
        steps=scenario.run.steps, dt=scenario.run.dt, resumed_from_step=None)


def target_run(bodies: BodySet, coordinator: Any = None) -> TargetRun:
    """The node-to-surface formulations' run hook (``registry.Formulation.run``): the
    rigid target's geometry and the initial-overlap check, the element share of the one
    deformable body (``coordinator.share(mesh, name)`` of a distributed run), the
    stepper and the :class:`TargetRun`."""
    from tetcontact.contact.target import RigidTarget

    scenario, timers = bodies.scenario, bodies.timers
    pair = bodies.problem.pairs[0]
    deformable, rigid = bodies.problem.body(pair.source), bodies.problem.body(pair.target)
    with timers.phase("mesh"):
        target = RigidTarget(rigid.mesh)
    source = bodies.surfaces[deformable.name]
    check_initial_overlap(scenario, source, target)
    apply_petsc_options(scenario)
    # the stepper builds the stiffness pattern and scatter map once (a first assembly
    # inside it is timed as "assembly")
    with timers.phase("pattern"):
        share = None if coordinator is None else coordinator.share(deformable.mesh,
                                                                   deformable.name)
        # the one pair; its geometry as the checks above built it
        stepper = bodies.stepper(share, {rigid.name: target})
    return TargetRun(scenario, deformable.mesh, rigid.mesh, source, target, deformable,
                     stepper, timers, rigid_body=None if scenario_is_legacy(scenario) else (
                         scenario.body(RIGID), rigid.mesh),
                     share=share, fingerprints=bodies.mesh_fingerprints())
