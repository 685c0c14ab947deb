"""Bodies in dual mortar contact (every ``[[contact]]`` pair of a problem that is not one
deformable body against one rigid body, or any pair with ``formulation = "mortar"``):
what the run driver writes of them (:class:`~tetcontact.stepping.session.RunProblem`).

The bodies of the scenario (any number, at least one deformable in each pair; a rigid
body fixed or translating: a velocity or a velocity table per component) become a
:class:`~tetcontact.model.Problem` and one
:class:`~tetcontact.stepping.mortar.MortarStepper` of all the pairs. Outputs
(docs/scenario.md, "Bodies by dual mortar" and "Many bodies and pairs"):

- ``NAME_NNNN.vtu`` per deformable body and written step (0000: at rest):
  ``displacement`` [m], ``contact_force`` [N] (the sum over the body's pairs),
  ``contact_pressure`` [Pa], ``gap`` [m], ``von_mises`` [Pa] (the slave of a frictional
  pair also ``contact_traction`` [Pa], ``stick``, ``slip`` [m]); a moving rigid body
  likewise (after the deformable bodies), with its ``displacement`` (its translation)
  only; ``NAME.vtu`` for a fixed rigid body; ``results.pvd`` lists every body at every
  time.
- ``history.csv``: :func:`history_header` with each pair's columns, ``PAIR`` its two
  names joined by ``-`` as written in ``[[contact]].pair``; the force is the one on the
  pair's slave; ``PAIR_max_penetration``, ``PAIR_tensile_ratio`` and ``residual_ratio``
  are the step certificate's (``stepping/certificate.py``; its penetration and tensile
  ratio the worst pair's); then every rigid body NAME's columns
  (``RigidPart.column_names``, as a node-to-surface run writes them): ``NAME_ux, uy,
  uz`` its translation [m], ``NAME_rx, ry, rz`` 0 (it does not rotate), ``NAME_fx, fy,
  fz`` and ``NAME_mx, my, mz`` the contact force [N] and moment [N m] on it (the sum
  over its pairs, through M), the moment about its reference point (``center``, else the
  centroid of its tets) where the step places it.
- ``summary.json`` (the first pair's ``contact`` entry and final values; with several
  pairs also ``pairs``, one entry each), ``figures/force.png`` (the first pair); the
  snapshot figures (``stepping/mortar_figures.py``, the first pair's bodies) drawn when
  the run completes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from tetcontact.errors import InputError
from tetcontact.io.atomic import atomic_write
from tetcontact.io.history import PAIR_COLUMNS, RUN_COLUMNS, pair_column, pair_name
from tetcontact.io.results import ResultWriter
from tetcontact.model import DEFORMABLE, RIGID, ContactPair, Problem
from tetcontact.stepping.build import BodySet
from tetcontact.stepping.certificate import StepCertificate, summary_entry
from tetcontact.stepping.common import Timers, mean_edge_length
from tetcontact.stepping.mortar import MortarStepper
from tetcontact.stepping.mortar_figures import MortarFigures
from tetcontact.stepping.mortar_friction import FRICTION_COLUMNS
from tetcontact.stepping.mortar_results import MortarStepResult
from tetcontact.stepping.rigid_body import RigidPart
from tetcontact.stepping.session import Fields, StepOutput
from tetcontact.stepping.setup import rigid_center

__all__ = ["MortarRun", "history_header", "mortar_run"]

_COLUMNS = PAIR_COLUMNS  # io/history.py, where the reader finds them too


def history_header(pairs: str | Sequence[str], frictional: Sequence[str] = (),
                   rigid: Sequence[str] = ()) -> tuple[str, ...]:
    """history.csv's columns for the pairs named ``pairs`` (each ``"A-B"``, the bodies in
    the order of ``[[contact]].pair``): ``step, time``, each pair's :data:`_COLUMNS`
    prefixed by its name (``io.history.pair_column``), each pair of ``frictional``'s
    ``FRICTION_COLUMNS`` (same prefix), ``RUN_COLUMNS`` (``residual_ratio,
    solve_seconds``), each rigid body of ``rigid``'s twelve (module text)."""
    pairs = (pairs,) if isinstance(pairs, str) else tuple(pairs)
    return ("step", "time", *(pair_column(p, c) for p in pairs for c in _COLUMNS),
            *(pair_column(p, c) for p in frictional for c in FRICTION_COLUMNS),
            *RUN_COLUMNS, *(c for name in rigid for c in RigidPart.column_names(name)))


class MortarRun:
    """The bodies, stepper and records of a mortar run (one or more pairs).

    Args:
        bodies: The bodies and pairs (``build.BodySet``; each pair's source its slave,
            its target its master, ``slave_choices`` why).
        stepper: The mortar stepper (its pairs in the order of ``scenario.contacts``).
    """

    def __init__(self, bodies: BodySet, stepper: MortarStepper):
        scenario, problem = bodies.scenario, bodies.problem
        meshes = bodies.meshes
        self.scenario, self.stepper, self.meshes = scenario, stepper, meshes
        self.fingerprints = bodies.mesh_fingerprints()  # the saved state's meshes
        slaves = [p.source for p in problem.pairs]
        masters = [p.target for p in problem.pairs]
        self.slave, self.master = slaves[0], masters[0]
        kinds = {b.name: b.kind for b in scenario.bodies}
        # a moving rigid body is a VTU series as a deformable body is (after them, its
        # displacement its translation, as the one-body run writes a moving rigid body);
        # a fixed one is its one NAME.vtu (unchanged, and all ParaView needs)
        self.moving = tuple(b.name for b in problem.of_kind(RIGID) if not b.is_fixed)
        self.deformable = {n: meshes[n] for n in kinds if kinds[n] == DEFORMABLE}
        self.deformable.update({n: meshes[n] for n in self.moving})
        self.rigid = {n: meshes[n] for n in kinds
                      if kinds[n] == RIGID and n not in self.moving}
        solids = tuple(n for n in kinds if kinds[n] == DEFORMABLE)
        self.pairs = tuple(pair_name(c.pair) for c in scenario.contacts)
        self.pair = self.pairs[0]
        self.frictional = tuple(label for label, c in zip(self.pairs, scenario.contacts,
                                                          strict=True) if c.friction > 0.0)
        # every rigid body's columns and its reference point (its moment)
        self.rigid_bodies = tuple(b.name for b in problem.of_kind(RIGID))
        specs = {b.name: b for b in scenario.bodies}
        self.centers = {n: np.asarray(rigid_center((specs[n], meshes[n])), dtype=float)
                        for n in self.rigid_bodies}
        self.header = history_header(self.pairs, self.frictional, self.rigid_bodies)
        # the slaves of the frictional pairs: their VTUs carry the friction fields
        self.friction_slaves = {s for s, c in zip(slaves, scenario.contacts, strict=True)
                                if c.friction > 0.0}
        self.master_force: list[list[float]] = []  # per committed step [N]
        self.figures = MortarFigures(meshes, self.slave, self.master, solids,
                                     scenario.output.section, self.moving)
        self.warn = print
        entries = [{"pair": label, "slave": s, "master": m, "slave_choice": why,
                    "method": stepper.method, "solver": stepper.backend_name}
                   for label, s, m, why in zip(self.pairs, slaves, masters,
                                               bodies.slave_choices, strict=True)]
        self.fixed = {
            "scenario": str(scenario.path), "formulation": "mortar",
            "bodies": {b.name: {"kind": b.kind,
                                "element": (b.solid.element if b.solid else "tet4"),
                                "nodes": meshes[b.name].n_points,
                                "elements": meshes[b.name].n_cells,
                                "element_size": mean_edge_length(meshes[b.name].points,
                                                                 meshes[b.name].cells[:, :4])}
                       for b in scenario.bodies},
            "contact": entries[0],
            "steps": scenario.run.steps, "dt": scenario.run.dt,
            "threads": None, "resumed_from_step": None}
        if len(entries) > 1:
            self.fixed["pairs"] = entries

    def _columns(self, k: int) -> slice:
        """Pair ``k``'s columns in a history row."""
        n = len(_COLUMNS)
        return slice(2 + n * k, 2 + n * (k + 1))

    def bind(self, warn) -> None:
        self.warn = warn

    def set_run_info(self, resumed_from_step, threads, distribution) -> None:
        self.fixed["threads"], self.fixed["resumed_from_step"] = threads, resumed_from_step
        if distribution is not None:
            self.fixed["distribution"] = distribution

    def mesh_fingerprints(self) -> dict[str, Any]:
        return self.fingerprints

    def rest_fields(self, body: str) -> Fields:
        m = self.meshes[body]
        z = np.zeros((m.n_points, 3))
        if body in self.moving:  # a moving rigid body at rest: its displacement only
            return {"displacement": z}, {}
        # a distributed run's piece: this rank's own cells (MortarBodies.own_cells)
        cells = self.stepper.bodies.own_cells(body, m.cells)
        friction = ({"contact_traction": z, "stick": np.zeros(m.n_points, np.int8),
                     "slip": np.zeros(m.n_points)} if body in self.friction_slaves else {})
        return ({"displacement": z, "contact_force": z,
                 "contact_pressure": np.zeros(m.n_points),
                 "gap": np.full(m.n_points, np.nan), **friction},
                {"von_mises": np.zeros(len(cells))})

    def row_of_record(self, values: list[int | float]) -> list[int | float]:
        return values

    def observe(self, res: MortarStepResult) -> StepOutput:
        cert = res.certificate
        row: list[int | float] = [res.step, float(res.time)]
        for p in res.pairs:
            # one pair: its tensile ratio is the certificate's (the same function)
            row += [int(p.contact_nodes), *map(float, p.force), float(p.max_penetration),
                    float(p.contact_area), float(p.tensile)]
        for p in res.pairs:
            if p.friction is not None:
                row += [int(p.friction[0]), int(p.friction[1]), *map(float, p.friction[2:])]
        row += [float(cert.residual), float(res.solve_seconds)]
        for name in self.rigid_bodies:
            row += self._rigid_values(name, res)
        self.master_force.append([float(x) for x in res.bodies[self.master].reaction_force])
        return StepOutput(row, lambda: self.step_fields(res))

    def _rigid_values(self, name: str, res: MortarStepResult) -> list[float]:
        """Rigid body ``name``'s twelve history values of step ``res`` (module text)."""
        b = res.bodies[name]
        shift = self.stepper.problem.body(name).translation(float(res.time))
        f = b.contact_force
        moment = np.cross(b.points - (self.centers[name] + shift), f).sum(axis=0)
        return [*map(float, shift), 0.0, 0.0, 0.0, *map(float, f.sum(axis=0)),
                *map(float, moment)]

    def step_fields(self, res: MortarStepResult) -> dict[str, Fields]:
        """Every written body's VTU point and cell data of step ``res`` (a moving rigid
        body: its displacement only; a distributed run's cell data: this rank's own
        cells), by body."""
        return {n: ({"displacement": b.displacement}, {}) if n in self.moving else
                ({"displacement": b.displacement, "contact_force": b.contact_force,
                  "contact_pressure": b.contact_pressure, "gap": b.gap, **b.point_data},
                 {"von_mises": b.von_mises})
                for n in self.deformable for b in [res.bodies[n]]}

    def gather_for_commit(self, res, snapshot: bool) -> None:
        """Nothing: the commit gathers nothing (the snapshot figures are drawn from the
        VTUs at the end)."""

    def on_open(self, writer: ResultWriter, snapshots: dict[int, float]) -> None:
        """Nothing: the snapshot figures are drawn from the VTUs at the end."""

    def on_commit(self, writer: ResultWriter, res, snapshots: dict[int, float]) -> None:
        """Nothing: the snapshot figures are drawn from the VTUs at the end."""

    def complete(self, writer: ResultWriter, rows: list, snapshots: dict[int, float]
                 ) -> dict[str, Any] | None:
        """The force on the slave, the snapshot figures, the 'never touched' warning."""
        figures = None
        if rows:
            from tetcontact.io.figures import plot_force

            t = np.array([r[1] for r in rows], dtype=float)
            # every pair: its force on its slave and its contact nodes (PAIR_* columns)
            cols = [np.array([r[self._columns(k)] for r in rows], dtype=float)
                    for k in range(len(self.pairs))]
            f = {p: np.vstack([np.zeros(3), c[:, 1:4]]) for p, c in zip(self.pairs, cols,
                                                                       strict=True)}
            nodes = {p: np.r_[0, c[:, 0]] for p, c in zip(self.pairs, cols, strict=True)}
            if len(self.pairs) == 1:
                f, nodes = f[self.pair], nodes[self.pair]
                title = f"Contact force on the slave ({self.slave})"
            else:
                title = "Contact force on each pair's slave"
            atomic_write(writer.figure_path("force.png"), lambda p: plot_force(
                p, np.r_[0.0, t], f, nodes, title))
            figures = {"force": "figures/force.png"}
        if snapshots:
            figures = {**(figures or {}), **self.figures.draw(writer, snapshots)}
        if rows and not any(r[self._columns(k)][0] > 0 for r in rows
                            for k in range(len(self.pairs))):
            self.warn("warning: the bodies never touched: no step had contact; check "
                      "the units (metres) and the direction of the motion")
        return figures

    def close(self) -> None:
        """Nothing runs in the background."""

    def records(self) -> dict[str, Any]:
        return {"master_force": self.master_force[:self.stepper.step]}

    def load_records(self, meta: dict[str, Any]) -> None:
        self.master_force = [list(f) for f in meta["master_force"]]

    def summary(self, status: str, message: str, committed: int, rows: list,
                warnings: list[str], timers: Timers, wall_seconds: float,
                figures: dict[str, Any] | None) -> dict[str, Any]:
        last = rows[-1] if rows else None
        st = self.stepper
        cols = [self._columns(k) for k in range(len(self.pairs))]
        n = len(_COLUMNS)
        first = cols[0]

        def worst(r: list, i: int) -> float:  # column i of every pair: the largest
            return max(float(r[c][i]) for c in cols)

        nf = len(FRICTION_COLUMNS)
        fcols = [slice(2 + n * len(cols) + nf * j, 2 + n * len(cols) + nf * (j + 1))
                 for j in range(len(self.frictional))]

        def worst_f(r: list, i: int) -> float:  # friction column i of every frictional pair
            return max((float(r[c][i]) for c in fcols), default=0.0)

        s = {**self.fixed, "status": status, "message": message,
             "steps_completed": committed, "last_good_step": committed,
             "last_good_time": committed * self.scenario.run.dt,
             "active_set_iterations": st.contact_iterations_total,
             "relaxed_reprojections": st.relaxations_total,
             "final_force": ([float(x) for x in last[first][1:4]] if last
                             else [0.0, 0.0, 0.0]),
             "final_force_master": (self.master_force[committed - 1] if committed
                                    else [0.0, 0.0, 0.0]),
             "final_contact_nodes": int(last[first][0]) if last else 0,
             "max_penetration": max((float(r[first][4]) for r in rows), default=0.0),
             "contact_steps": sum(1 for r in rows if r[first][0] > 0),
             # the worst pair's penetration and tensile ratio of each step
             "certificate": summary_entry(
                 [(r[0], StepCertificate(penetration=worst(r, 4), tensile=worst(r, 6),
                                         cone=worst_f(r, 4), stick_slip=worst_f(r, 5),
                                         residual=r[2 + n * len(cols) + nf * len(fcols)]
                                         ).values())
                  for r in rows],
                 st.certificate_tolerances),
             "warnings": warnings, "timings": timers.as_dict(),
             "wall_seconds": wall_seconds}
        if len(cols) > 1:
            s["pairs"] = [dict(e) for e in s["pairs"]]
            for entry, c in zip(s["pairs"], cols, strict=True):
                entry.update({
                    "final_force": ([float(x) for x in last[c][1:4]] if last
                                    else [0.0, 0.0, 0.0]),
                    "final_contact_nodes": int(last[c][0]) if last else 0,
                    "max_penetration": max((float(r[c][4]) for r in rows), default=0.0),
                    "contact_steps": sum(1 for r in rows if r[c][0] > 0)})
        if st.friction is not None:
            s["friction"] = st.friction_summary()
        if figures is not None:
            s["figures"] = figures
        return s


def mortar_run(bodies: BodySet, coordinator: Any = None) -> MortarRun:
    """The mortar formulation's run hook (``registry.Formulation.run``): the friction
    checks of its pairs, the element share of every deformable body
    (``coordinator.share_bodies`` of a distributed run, docs/scaling.md), the one
    ``MortarStepper`` of all pairs and the :class:`MortarRun`."""
    scenario, problem = bodies.scenario, bodies.problem
    for pair, contact in zip(problem.pairs, scenario.contacts, strict=True):
        _check_friction(problem, pair, contact)
    with bodies.timers.phase("pattern"):
        deformable = problem.of_kind(DEFORMABLE)
        share = None if coordinator is None else coordinator.share_bodies(
            [b.mesh for b in deformable], [b.name for b in deformable])
        # every pair in one stepper (each pair's source is its slave)
        stepper = bodies.stepper(share)
    return MortarRun(bodies, stepper)


def _check_friction(problem: Problem, pair: ContactPair, contact: Any) -> None:
    """Refuse Coulomb friction in a pair whose slave's facets have mid-edge nodes (tet10):
    their lumped D is diagonal only in the hierarchical basis, which the tangential rows
    do not follow (``stepping/mortar_friction.py``); tri3 facets (tet4) have it diagonal.

    Raises:
        InputError: naming ``contact.key``.
    """
    if contact.friction <= 0.0:
        return
    slave = problem.body(pair.source)
    if slave.element.facet.edge_nodes.size:
        raise InputError(f"{contact.key}.friction: Coulomb friction in a mortar pair needs "
                         f"a tet4 slave, and its slave '{slave.name}' is "
                         f"{slave.element.name}; use element = \"tet4\" for it or "
                         "friction = 0")
