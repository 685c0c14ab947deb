"""Thermomechanical contact: a mechanics stepper and the heat of every deformable body,
coupled step by step (docs/method.md, "Thermomechanical contact").

:class:`ThermoStepper` implements the :class:`~tetcontact.stepping.base.Stepper` protocol
by delegation to the mechanics stepper of the run (``MortarStepper`` for two deformable
bodies, a node-to-surface stepper for a body against a rigid body at a fixed
temperature). Each step is staggered (isothermal split):

1. the mechanics at the temperature T_guess (first T^n, the last step's): a linear body's
   thermal strain as nodal forces ``fem.heat.thermal_strain_forces`` entering the
   stepper's external force through its ``thermal_force`` hook; a finite-strain body's
   (Neo-Hookean) as F = F_e F_th, F_th = (1 + alpha (T - T0)) I, in its internal force
   and tangent (the stepper's ``set_thermal_stretch``, ``fem.total_lagrangian``);
2. the heat (``stepping.thermal.ThermalField``) on the new contact state: the active
   nodes and their pressures (a pressure-dependent conductance);
3. with a thermal expansion, repeated from the mechanics state of the start of the step
   (``state()`` / ``load_state()``) at T_guess = the new temperature until the largest
   nodal change ``max |T - T_guess|`` is at most :data:`TOLERANCE` times the temperature
   range (``max(ptp(T), max |T - T0|)``), or ``RunFailure`` after :data:`MAX_PASSES`.

Without expansion the mechanics does not depend on the temperature: one pass is the
coupled solution, and the mechanics is the isothermal run's, bit for bit.

:class:`ThermalRun` wraps the run's :class:`~tetcontact.stepping.session.RunProblem`:
history.csv gets the column ``PAIR_heat_flow`` [W] (``heat_flow`` in the
[source]/[target] form) and, with friction, ``PAIR_frictional_heat`` [W] (the power
generated in the pair: :func:`frictional_power` summed), each deformable body's VTU the
point data ``temperature`` [K] and the cell data ``heat_flux`` [W/m^2], summary.json a
``thermal`` entry; the saved state carries the temperature (``array.thermal_temperature``),
so that a resume is bitwise.

Under ``mpirun`` (docs/scaling.md) the field takes the mechanics' partition
(:func:`heat_share`: the run's ``ElementShare`` in the field's numbering): the heat
system is assembled and solved as ``stepping/thermal.py`` describes, a linear body's
thermal strain forces are each rank's own elements' summed over the ranks, and the
temperature and heat flux go into each rank's VTU pieces (``step_fields``,
``rest_fields``: the cell data of its own cells).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from tetcontact.errors import RunFailure
from tetcontact.fem.heat import thermal_strain_forces
from tetcontact.io.history import pair_column, pair_name
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import DEFORMABLE
from tetcontact.model.thermal import Conductance, ThermalBoundary, ThermalProperties
from tetcontact.scenario import Scenario
from tetcontact.stepping.base import StepperState
from tetcontact.stepping.common import SourceBody
from tetcontact.stepping.setup import selected_faces
from tetcontact.stepping.state_io import Count, Layout, Saved, extend, take
from tetcontact.stepping.thermal import (
    HeatShare,
    MortarContact,
    SurfaceContact,
    ThermalBody,
    ThermalField,
    ThermalResult,
)

__all__ = ["MAX_PASSES", "STATE", "TOLERANCE", "ThermalRow", "ThermalRun", "ThermoStepper",
           "frictional_power", "thermal_body", "wrap_thermal"]

#: the staggered iteration stops when the temperature changes by at most this fraction of
#: the temperature range in a pass
TOLERANCE = 1e-8
#: passes of mechanics + heat per step before RunFailure
MAX_PASSES = 30


def _put_temperature(th: ThermoStepper, T: np.ndarray) -> None:
    if T.shape != th.field.T.shape:
        raise ValueError("the saved temperature is of other meshes")
    th.field.T = T


#: The thermal part of the saved state (``stepping/state_io.py``), after the wrapped
#: stepper's entries: the temperature [K] and the coupling passes.
STATE = Layout((Saved("thermal_temperature", get=lambda th: th.field.T.copy(),
                      put=_put_temperature),),
               (Count("thermal_passes_total", "passes_total"),))


class ThermoStepper:
    """A mechanics stepper and a thermal field, staggered per step (module text).

    Args:
        inner: The mechanics stepper (with a ``thermal_force`` attribute its
            ``external_force`` adds).
        field: The heat equation of every deformable body.
        contacts: ``contacts(res, mark)``: the contact states of the mechanics step just
            taken (the stepper's result; ``mark`` what ``mark()`` gave at the step's
            start) for the heat equation.
        expand: ``expand(T)`` puts the thermal expansion of the temperature ``(n,)`` [K]
            (the field's numbering) into the mechanics stepper (``thermal_force`` or
            ``set_thermal_stretch``); None: no body expands (one pass).
        begin: ``begin(stepper, k)`` before the step ``k`` is taken again (the run's
            ``stepping.run.begin_step``: a pass depends on the saved state only).
        mark: ``mark()`` at the start of a step, before its first pass (the friction's
            accumulated slip); None: nothing.
    """

    def __init__(self, inner: Any, field: ThermalField,
                 contacts: Callable[[Any, Any], Sequence[MortarContact | SurfaceContact]],
                 expand: Callable[[np.ndarray], None] | None,
                 begin: Callable[[Any, int], None], mark: Callable[[], Any] | None = None):
        self.inner, self.field, self.contacts, self.expand = inner, field, contacts, expand
        self.begin, self.mark = begin, mark
        self.passes_total = 0
        self.last: ThermalResult | None = None
        # the stress-free temperature of each node (the range's reference)
        self.T0 = np.concatenate([np.full(b.mesh.n_points, b.properties.temperature0)
                                  for b in field.bodies])

    # the protocol's attributes are the mechanics stepper's
    @property
    def step(self) -> int:
        return self.inner.step

    @property
    def substeps_total(self) -> int:
        return self.inner.substeps_total

    @property
    def contact_iterations_total(self) -> int:
        return self.inner.contact_iterations_total

    @property
    def pen_tol(self) -> float:
        return self.inner.pen_tol

    @property
    def certificate_tolerances(self):
        return self.inner.certificate_tolerances

    def advance(self):
        """The next step: mechanics and heat, staggered to :data:`TOLERANCE`."""
        k = self.inner.step + 1
        T_prev = self.field.T
        start = _copied(self.inner.state()) if self.expand is not None else None
        mark = self.mark() if self.mark is not None else None
        guess = T_prev
        for n in range(1, MAX_PASSES + 1):
            if n > 1:  # the step again from its start, at the new temperature
                self.inner.load_state(start)
                self.begin(self.inner, k)
            if self.expand is not None:
                self.expand(guess)
            res = self.inner.advance()
            thermal = self.field.solve(res.time, self.contacts(res, mark), previous=T_prev)
            if self.expand is None:
                break
            T = np.concatenate([thermal.temperature[b.name] for b in self.field.bodies])
            change = float(np.abs(T - guess).max()) if T.size else 0.0
            scale = max(float(np.ptp(T)), float(np.abs(T - self.T0).max()))
            if change <= TOLERANCE * scale:
                break
            guess = T
        else:
            raise RunFailure(f"the thermomechanical coupling did not converge at step {k} "
                             f"(t = {res.time:g} s) in {MAX_PASSES} passes: the temperature "
                             f"still changed by {change:.3g} K (tolerance {TOLERANCE:g} of "
                             f"{scale:.3g} K); use smaller steps")
        self.field.accept(thermal)
        self.last = thermal
        self.passes_total += n
        return res

    def state(self) -> StepperState:
        return extend(self.inner.state(), self, STATE)

    def load_state(self, state: StepperState) -> None:
        self.inner.load_state(take(state, self, STATE, " (a run without run.thermal)"))
        # (no expand(T) here: advance puts the expansion in before each pass, and in a
        # distributed run each rank loads the state while the others may still be
        # building, where the sum over the ranks of the thermal strain forces would wait)

    def reset_solver_state(self) -> None:
        self.inner.reset_solver_state()

    def friction_summary(self) -> dict | None:
        return self.inner.friction_summary()

    def __getattr__(self, name: str) -> Any:
        # what a problem reads of its own stepper (relaxations_total, method, ...)
        return getattr(self.inner, name)


def _copied(s: StepperState) -> StepperState:
    """``s`` with its arrays copied (a stepper may hand out its own)."""
    return StepperState(s.formulation, s.step, s.time, dict(s.counters),
                        {k: np.array(v, copy=True) for k, v in s.arrays.items()}, s.format)


class ThermalRow(tuple):
    """A history row of a thermal run: the mechanics row (``inner``, what the wrapped
    problem reads), then the heat flow [W] (and, with friction, the frictional heat [W])."""

    inner: Any

    def __new__(cls, inner: Sequence[int | float], values: Sequence[float]) -> ThermalRow:
        row = super().__new__(cls, (*inner, *(float(v) for v in values)))
        row.inner = inner
        return row


class ThermalRun:
    """A run problem with a temperature field (module text): delegates to ``inner``.

    Args:
        inner: The mechanics run problem (``MortarRun``, ``TargetRun``).
        stepper: Its stepper wrapped (:class:`ThermoStepper`).
        flows: ``(column, pair)`` of every pair's heat flow column, in the order of the
            pairs (``pair`` its name in ``ThermalResult.heat_flow``).
        heat_column: The frictional heat's column name (after them) of the first pair,
            or None (no friction); or ``(column, pair)`` of every frictional pair (mortar
            pairs), in the order of the pairs.
        heat_partition: The part of the frictional heat that enters the deformable body
            (a mortar pair: the slave) [-], the first frictional pair's.
        rigid_temperatures: Each rigid body's fixed temperature [K] (the figures).
    """

    def __init__(self, inner: Any, stepper: ThermoStepper, flows: Sequence[tuple[str, str]],
                 heat_column: str | Sequence[tuple[str, str]] | None = None,
                 heat_partition: float = 0.5,
                 rigid_temperatures: dict[str, float] | None = None):
        self.inner, self.stepper = inner, stepper
        self.flows = tuple(flows)
        self.pair = self.flows[0][1]
        self.heats = (() if heat_column is None else ((heat_column, self.pair),)
                      if isinstance(heat_column, str) else tuple(heat_column))
        self.deformable, self.rigid = inner.deformable, inner.rigid
        self.columns = tuple(c for c, _ in self.flows) + tuple(c for c, _ in self.heats)
        self.header = (*inner.header, *self.columns)
        self.column = self.flows[0][0]
        self.heat_column = self.heats[0][0] if self.heats else None
        self.heat_partition = heat_partition
        inner.stepper = stepper  # its summary reads the run totals through it
        self.t0 = {b.name: b.properties.temperature0 for b in stepper.field.bodies}
        self.rigid_temperatures = dict(rigid_temperatures or {})

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def mesh_fingerprints(self) -> dict[str, Any]:
        return self.inner.mesh_fingerprints()

    def rest_fields(self, body: str):
        point, cell = self.inner.rest_fields(body)
        if body not in self.t0:  # a moving rigid body's series: no temperature field
            return point, cell
        m = self.deformable[body]
        own = len(self.stepper.field.cells[body])  # a distributed run's piece: its cells
        return ({**point, "temperature": np.full(m.n_points, self.t0[body])},
                {**cell, "heat_flux": np.zeros((own, 3))})

    def _with_heat(self, fields: dict[str, Any]) -> dict[str, Any]:
        """Every written body's VTU data ``fields`` with the last step's temperature and
        heat flux (a moving rigid body's series, isothermal, has none)."""
        th = self.stepper.last
        return {n: ({**p, "temperature": th.temperature[n]},
                    {**c, "heat_flux": th.heat_flux[n]}) if n in th.temperature
                else (p, c) for n, (p, c) in fields.items()}

    def step_fields(self, res) -> dict[str, Any]:
        """Step ``res``'s VTU data by body (what a distributed run's other ranks write
        in their pieces; rank 0's come through ``observe``)."""
        return self._with_heat(self.inner.step_fields(res))

    def row_of_record(self, values: list[int | float]) -> ThermalRow:
        k = len(self.columns)
        return ThermalRow(self.inner.row_of_record(values[:-k]), values[-k:])

    def bind(self, warn) -> None:
        self.inner.bind(warn)

    def set_run_info(self, *args) -> None:
        self.inner.set_run_info(*args)

    def observe(self, res):
        from tetcontact.stepping.session import StepOutput

        out = self.inner.observe(res)
        th = self.stepper.last

        def fields():
            return self._with_heat(out.fields())

        values = [th.heat_flow[pair] for _, pair in self.flows]
        values += [th.frictional_heat[pair] for _, pair in self.heats]
        return StepOutput(ThermalRow(out.row, values), fields)

    def on_open(self, writer, snapshots) -> None:
        self.inner.on_open(writer, snapshots)

    def on_commit(self, writer, res, snapshots) -> None:
        self.inner.on_commit(writer, res, snapshots)

    def complete(self, writer, rows, snapshots):
        """The mechanics' figures, then the thermal ones (``stepping/thermal_figures.py``:
        the heat columns' history, each snapshot's temperature)."""
        from tetcontact.stepping.thermal_figures import draw_thermal_figures

        figures = self.inner.complete(writer, [r.inner for r in rows], snapshots)
        thermal = {b.name: b.mesh for b in self.stepper.field.bodies}
        temps = self.rigid_temperatures
        series = {n: (m, temps[n]) for n, m in self.deformable.items()
                  if n not in thermal and n in temps}  # a moving rigid body's series
        static = {n: (m, temps[n]) for n, m in self.rigid.items() if n in temps}
        section = (figures or {}).get("section") or self.inner.scenario.output.section
        more = draw_thermal_figures(writer, thermal, series, static, self.columns, rows,
                                    snapshots, section)
        return {**(figures or {}), **more} if (figures or more) else figures

    def close(self) -> None:
        self.inner.close()

    def records(self) -> dict[str, Any]:
        return self.inner.records()

    def load_records(self, meta: dict[str, Any]) -> None:
        self.inner.load_records(meta)

    def summary(self, status, message, committed, rows, warnings, timers, wall_seconds,
                figures) -> dict[str, Any]:
        s = self.inner.summary(status, message, committed, [r.inner for r in rows],
                               warnings, timers, wall_seconds, figures)
        st = self.stepper
        s["thermal"] = {
            "mode": st.field.mode, "coupling": ("staggered" if st.expand is not None
                                                else "one pass (no thermal expansion)"),
            "tolerance": TOLERANCE, "passes": st.passes_total,
            "heat_flow_column": self.column,
            "final_heat_flow": float(rows[-1][-len(self.columns)]) if rows else 0.0}
        if len(self.flows) > 1:  # every pair's, by column
            first = len(rows[-1]) - len(self.columns) if rows else 0
            s["thermal"]["final_heat_flows"] = {
                c: float(rows[-1][first + i]) if rows else 0.0
                for i, (c, _) in enumerate(self.flows)}
        if self.heat_column is not None:
            first = len(rows[-1]) - len(self.heats) if rows else 0
            s["thermal"] |= {
                "frictional_heat_column": self.heat_column,
                "heat_partition": self.heat_partition,
                "final_frictional_heat": float(rows[-1][first]) if rows else 0.0}
            if len(self.heats) > 1:  # every frictional pair's, by column
                s["thermal"]["final_frictional_heats"] = {
                    c: float(rows[-1][first + i]) if rows else 0.0
                    for i, (c, _) in enumerate(self.heats)}
        return s


# --------------------------------------------------------------------------- building


def thermal_body(name: str, mesh: TetMesh, solid: Any, scenario_name: str) -> ThermalBody:
    """A deformable body's heat equation from its scenario spec (``SourceSpec`` with its
    ``thermal``): properties and conditions on the faces their selections pick."""
    th = solid.thermal
    faces = compute_boundary(mesh).faces
    surface = SourceBody(mesh).surface_nodes
    conditions = []
    for c in th.conditions:
        on = selected_faces(mesh, surface, faces, c.select, c.key, scenario_name, "held")
        conditions.append(ThermalBoundary(faces[on], c.kind, c.value, c.t_inf, c.key))
    props = ThermalProperties(th.conductivity, th.density, th.heat_capacity, th.expansion,
                              th.temperature0)
    return ThermalBody(name, mesh, props, tuple(conditions))


def _expansion(stepper: Any, field: ThermalField, materials: dict[str, Any],
               place: Callable[[str, np.ndarray, np.ndarray], None],
               n_dofs: int) -> Callable[[np.ndarray], None] | None:
    """``expand(T)``: the thermal expansion of a field temperature ``(n,)`` [K] put into
    ``stepper``; None when no body expands. A linear body's thermal strain is a load (its
    nodal forces ``(n_dofs,)`` in ``thermal_force``, ``place`` putting a body's ``(3n,)``
    into them; a distributed run: over the field's own cells, summed over the ranks); a
    finite-strain body's (one body against a rigid one) the stretch theta =
    1 + alpha (T - T0) of F = F_e theta I (``set_thermal_stretch``)."""
    bodies, offsets = field.bodies, field.offsets
    expanding = [b for b in bodies if b.properties.expansion > 0.0]
    if not expanding:
        return None
    if not all(materials[b.name].is_linear for b in expanding):
        # the scenario allows it for one body against a rigid body only (thermal_checks)
        (b,) = expanding

        def stretch(T: np.ndarray) -> None:
            o = offsets[b.name]
            dT = T[o:o + b.mesh.n_points] - b.properties.temperature0
            stepper.set_thermal_stretch(1.0 + b.properties.expansion * dT)

        return stretch

    def force(T: np.ndarray) -> None:
        f = np.zeros(n_dofs)
        for b in expanding:
            o = offsets[b.name]
            dT = T[o:o + b.mesh.n_points] - b.properties.temperature0
            place(b.name, f, thermal_strain_forces(
                b.mesh.points, field.cells[b.name], materials[b.name].lame(),
                b.properties.expansion, dT))
        stepper.thermal_force = f if field.share is None else field.share.share.sum(f)

    return force


def frictional_power(tangential: np.ndarray, slip: np.ndarray, dt: float) -> np.ndarray:
    """The frictional power of each node over a step [W] ``(n,)``: q_j = |f_t,j| s_j / dt,
    the tangential contact force [N] ``(n, 3)`` at the step's end times the slip
    distance of the step [m] ``(n,)`` (its sub-steps' slip increments summed; exact when
    the force is the same over them), over the step ``dt`` [s]."""
    return np.linalg.norm(tangential, axis=1) * slip / float(dt)


def heat_share(share: Any, meshes: Sequence[tuple[str, TetMesh]],
               bodies: Sequence[ThermalBody]) -> HeatShare | None:
    """The mechanics' element share ``share`` (``solve.distributed.ElementShare`` over
    the deformable bodies ``meshes``, ``(name, mesh)`` in the share's numbering: their
    nodes and cells in turn) in the numbering of the field's ``bodies``; None: serial."""
    if share is None:
        return None
    nodes, cells, n0, c0 = {}, {}, 0, 0
    for name, mesh in meshes:
        nodes[name] = share.node_part[n0:n0 + mesh.n_points]
        cells[name] = share.elements_between(c0, c0 + mesh.n_cells)
        n0, c0 = n0 + mesh.n_points, c0 + mesh.n_cells
    if n0 != share.node_part.size:
        raise RunFailure(f"the partition has {share.node_part.size} nodes, the bodies {n0}")
    return HeatShare(share, np.concatenate([nodes[b.name] for b in bodies]),
                     {b.name: cells[b.name] for b in bodies})


def wrap_thermal(problem: Any, scenario: Scenario, begin: Callable[[Any, int], None],
                 coordinator: Any = None) -> ThermalRun:
    """The run ``problem`` (``MortarRun`` or ``TargetRun``) with its thermal field
    (``begin``: the run's ``begin_step``, before a step is taken again). A mortar run: the
    heat of every deformable body, every pair with its own conductance (a rigid body of a
    pair at its ``temperature``); a node-to-surface run: the one body against the rigid
    body. ``coordinator``: a distributed run's (its ``last_share``, the mechanics'
    partition, distributes the heat too)."""
    name = scenario.path.name
    heat_column, mark = None, None  # the frictional heat (a pair with friction)
    share = None if coordinator is None else coordinator.last_share
    legacy = scenario.body("deformable").key == "source"
    specs = {b.name: b for b in scenario.bodies}
    labels = [pair_name(c.written or c.pair) for c in scenario.contacts]
    flows = [("heat_flow" if legacy else pair_column(label, "heat_flow"), label)
             for label in labels]
    st = problem.stepper
    contact = scenario.contacts[0]
    if hasattr(st, "pairs"):  # dual mortar: every pair of the problem
        # the unknowns body after body: slave, master, pair after pair, then the others
        # (one pair: the slave's, then the master's, as before)
        # (problem.deformable holds a moving rigid body's series too: not a thermal body)
        solids = [b.name for b in st.problem.bodies if b.kind == DEFORMABLE]
        names = [n for n in dict.fromkeys([*(m for p in st.pairs
                                             for m in (p.sb.name, p.mb.name)), *solids])
                 if n in solids]
        bodies = [thermal_body(n, problem.meshes[n], specs[n].solid, name) for n in names]
        # the mechanics' share numbers the problem's deformable bodies in turn
        field = ThermalField(bodies, scenario.run.thermal, scenario.run.dt, heat_share(
            share, [(b.name, b.mesh) for b in st.problem.bodies if b.kind == DEFORMABLE],
            bodies))
        # each stepper pair (in the order of scenario.contacts) with its conductance,
        # its first body as written and a rigid master's temperature
        pairs = []
        for label, c, p in zip(labels, scenario.contacts, st.pairs, strict=True):
            rigid = specs[p.mb.name].temperature if p.mb.name not in solids else None
            pairs.append((label, p, Conductance(*c.conductance),
                          (c.written or c.pair)[0] == p.sb.name, rigid, c.heat_partition))
        # the frictional pairs' heat (stepping/mortar_friction.py): each slave node's
        # tangential force and slip over the step, from the friction state of every pair
        fr = st.friction
        rubbing = () if fr is None else tuple(fr.frictional)
        if rubbing:
            heat_column = [(pair_column(labels[k], "frictional_heat"), labels[k])
                           for k in rubbing]
            contact = scenario.contacts[rubbing[0]]  # its heat_partition: the summary's

            def mark():  # the accumulated slip of every pair's slave nodes [m]
                return fr.state.slip.copy()

        def contacts(res, slip_start):
            out = []
            for k, (label, p, h, slave_first, t_rigid, partition) in enumerate(pairs):
                c = p.last_coupling
                power = None
                if k in rubbing and slip_start is not None:
                    sl = slice(int(fr.offsets[k]), int(fr.offsets[k + 1]))
                    power = frictional_power(fr.state.tangential[sl],
                                             fr.state.slip[sl] - slip_start[sl],
                                             scenario.run.dt)[c.nodes]
                out.append(MortarContact(label, p.sb.name, p.mb.name, c, p.active[c.nodes],
                                         p.lam[c.nodes], h, slave_first,
                                         None if t_rigid is None else float(t_rigid),
                                         power, partition))
            return out

        dm = st.problem.dofmap

        def place(body, f, fb):
            f[dm.to_global(body, np.arange(fb.size))] = fb

        materials = {n: st.problem.body(n).material for n in names}
        expand = _expansion(st, field, materials, place, st.N)
    else:  # one deformable body against a rigid body at a fixed temperature
        conductance = Conductance(*contact.conductance)
        pair = labels[0]
        written = contact.written or contact.pair
        body = problem.source_name
        rigid = problem.rigid_name  # (a moving one is written as a series)
        body_tm = thermal_body(body, problem.source_mesh, specs[body].solid, name)
        field = ThermalField([body_tm], scenario.run.thermal, scenario.run.dt, heat_share(
            share, [(body, problem.source_mesh)], [body_tm]))
        faces = problem.source_faces
        t_rigid = float(specs[rigid].temperature)
        body_first = written[0] == body
        if contact.friction > 0.0:
            heat_column = ("frictional_heat" if legacy
                           else pair_column(pair, "frictional_heat"))

            def mark():  # the accumulated slip at the step's start [m] (n,)
                return st.fric.slip.copy()

        def contacts(res, slip_start):
            fk = problem.surface_fields(res.points, res.contact, res.contact_force,
                                        res.extra_point_data)
            power = None if slip_start is None else frictional_power(
                st.fric.tangential, st.fric.slip - slip_start, scenario.run.dt)
            return [SurfaceContact(pair, body, faces, res.contact, fk.contact_pressure,
                                   t_rigid, conductance, body_first, power,
                                   contact.heat_partition)]

        def place(_body, f, fb):
            f[:] = fb

        expand = _expansion(st, field, {body: problem.body.material}, place,
                            3 * problem.source_mesh.n_points)
    stepper = ThermoStepper(st, field, contacts, expand, begin, mark)
    rigid_t = {b.name: float(b.temperature) for b in scenario.bodies
               if b.kind != "deformable" and b.temperature is not None}
    return ThermalRun(problem, stepper, flows, heat_column, contact.heat_partition, rigid_t)
