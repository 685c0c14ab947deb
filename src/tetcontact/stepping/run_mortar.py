"""Run a two-body scenario by dual mortar (``[[contact]]`` with ``formulation = "mortar"``).

The bodies of the scenario (two deformable bodies, or one deformable body and a fixed
rigid one) become a :class:`~tetcontact.model.Problem` and a
:class:`~tetcontact.stepping.mortar.MortarStepper`; the run steps it with the commit
protocol of the one-body run (docs/reliability.md): every file written atomically and
listed in the manifest before it is written; a step is committed as its VTUs, its
history row, results.pvd, the saved state (``StepperState`` of the stepper and the run's
records), summary.json, with signals held; a failure (exit 3), a signal (exit 130) or a
hard kill keeps every completed step, and ``resume`` repeats the arithmetic of an
uninterrupted run bit for bit (the global NumPy generator seeded per step, the solver
reset per step).

Outputs (docs/scenario.md, "Two bodies by dual mortar"):

- ``NAME_NNNN.vtu`` per deformable body and step (0000: at rest): ``displacement`` [m],
  ``contact_force`` [N], ``contact_pressure`` [Pa], ``gap`` [m], ``von_mises`` [Pa];
  ``NAME.vtu`` for a rigid body; ``results.pvd`` lists every body at every time.
- ``history.csv``: ``step,time,PAIR_contact_nodes,PAIR_force_x,PAIR_force_y,PAIR_force_z,
  PAIR_max_penetration,PAIR_contact_area,PAIR_tensile_ratio,residual_ratio,solve_seconds``
  with ``PAIR = "SLAVE-MASTER"``; the force is the one on the slave; the last two and
  ``PAIR_max_penetration`` are the step certificate (``stepping/certificate.py``).
- ``summary.json``, ``figures/force.png``; at the ``run.snapshots`` times
  ``figures/state_tTTT.png`` (both bodies coloured by von Mises, and the slave seen from
  the master coloured by the contact pressure) and ``figures/section_tTTT.png`` (both
  bodies cut by one plane, coloured by von Mises), drawn when the run completes from the
  snapshot VTUs with one colour range per field over all snapshots (``_MortarFigures``).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from tetcontact.elements import ELEMENTS
from tetcontact.errors import InputError
from tetcontact.io.atomic import atomic_write, atomic_write_text
from tetcontact.io.history import HistoryWriter
from tetcontact.io.manifest import Manifest
from tetcontact.io.results import _META_KEY, STATE_FILE, load_state
from tetcontact.io.vtu import write_vtu
from tetcontact.mesh.boundary import boundary_faces
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import DEFORMABLE, RIGID, Body, ContactPair, Problem
from tetcontact.scenario import Scenario, locking_warnings
from tetcontact.stepping.base import STATE_FORMAT, StateFormatError, StepperState
from tetcontact.stepping.bounds import check_motion_bounds
from tetcontact.stepping.certificate import StepCertificate, enforce, summary_entry
from tetcontact.stepping.common import SourceBody, Timers, mean_edge_length
from tetcontact.stepping.mortar import MortarOptions, MortarStepper, MortarStepResult
from tetcontact.stepping.session import Interrupted, RunSession
from tetcontact.stepping.setup import (
    _material,
    build_driven,
    build_mesh,
    check_restrains_rigid_motion,
)

__all__ = ["history_header", "run_mortar"]

_COLUMNS = ("contact_nodes", "force_x", "force_y", "force_z", "max_penetration",
            "contact_area")


def history_header(pair: str) -> tuple[str, ...]:
    """history.csv's columns for the pair named ``pair`` (``"SLAVE-MASTER"``)."""
    return ("step", "time", *(f"{pair}_{c}" for c in _COLUMNS), f"{pair}_tensile_ratio",
            "residual_ratio", "solve_seconds")


def _vtu_name(body: str, step: int) -> str:
    return f"{body}_{step:04d}.vtu"


def _step_of(rel: str, bodies: list[str]) -> int:
    """Step number of ``BODY_NNNN.vtu`` for a deformable body's name, else -1."""
    for b in bodies:
        n = rel.removeprefix(f"{b}_").removesuffix(".vtu")
        if rel.startswith(f"{b}_") and rel.endswith(".vtu") and n.isdigit():
            return int(n)
    return -1


# --------------------------------------------------------------------------- build


@dataclasses.dataclass
class _Built:
    meshes: dict[str, TetMesh]
    problem: Problem
    stepper: MortarStepper
    slave: str
    master: str
    slave_choice: str
    deformable: list[str]
    rigid: list[str]


def _build(scenario: Scenario, out: Path, guard, timers: Timers) -> _Built:
    name = scenario.path.name
    meshes: dict[str, TetMesh] = {}
    try:
        with timers.phase("mesh"):
            for b in scenario.bodies:
                order = ELEMENTS[b.solid.element].order if b.kind == DEFORMABLE else 1
                meshes[b.name] = build_mesh(b.mesh, order, f"{b.key}.mesh", name)
    except KeyboardInterrupt:  # meshing runs in a child process, stopped at once
        raise Interrupted(f"interrupted by {guard.name} while meshing, before the first "
                          f"step; nothing to keep ({out})") from None
    bodies = []
    for b in scenario.bodies:
        mesh = meshes[b.name]
        if b.kind == DEFORMABLE:
            surface = SourceBody(mesh).surface_nodes
            driven = build_driven(mesh, surface, b.solid.boundary, name)
            one = dataclasses.replace(scenario, bodies=(b,), source=b.solid)
            try:
                check_restrains_rigid_motion(mesh.points, driven.dofs, one, mesh.cells)
            except InputError as exc:
                raise InputError(str(exc).replace("the source's", f"body '{b.name}''s")
                                 .replace("the source mesh", f"the mesh of '{b.name}'")
                                 ) from None
            check_motion_bounds(mesh.points, one)
            bodies.append(Body(b.name, DEFORMABLE, mesh, mesh.element,
                               material=_material(b.solid), driven=driven))
        else:
            bodies.append(Body(b.name, RIGID, mesh, mesh.element,
                               velocity=np.asarray(b.velocity, dtype=float)))
    contact = scenario.contacts[0]
    slave, choice = _choose_slave(scenario, meshes, contact.slave)
    master = next(n for n in contact.pair if n != slave)
    problem = Problem.from_bodies(bodies, [ContactPair(slave, master, "mortar")])
    with timers.phase("pattern"):
        stepper = MortarStepper(problem, slave, master, scenario.run.dt, scenario.run.solver,
                                MortarOptions(scenario.run.max_active_set_iterations),
                                timers=timers)
    kinds = {b.name: b.kind for b in scenario.bodies}
    return _Built(meshes, problem, stepper, slave, master, choice,
                  [n for n in kinds if kinds[n] == DEFORMABLE],
                  [n for n in kinds if kinds[n] == RIGID])


def _choose_slave(scenario: Scenario, meshes: dict[str, TetMesh], given: str | None
                  ) -> tuple[str, str]:
    """The slave body and why: as given, the only deformable body, or the finer mesh
    (smaller mean edge length; equal: more nodes; equal: the pair's first)."""
    if given is not None:
        return given, "given (contact.slave)"
    kinds = {b.name: b.kind for b in scenario.bodies}
    pair = scenario.contacts[0].pair
    soft = [n for n in pair if kinds[n] == DEFORMABLE]
    if len(soft) == 1:
        return soft[0], "the deformable body (the other is rigid)"

    def key(n: str) -> tuple[float, int, int]:
        m = meshes[n]
        return (mean_edge_length(m.points, m.cells[:, :4]), -m.n_points, pair.index(n))

    return min(pair, key=key), "the finer mesh (smaller mean edge length)"


# --------------------------------------------------------------------------- writing


class _Writer:
    """OUT's files of a mortar run (every one listed in the manifest before it is
    written, every one written atomically; history.csv appended a line at a time)."""

    def __init__(self, out: Path, header: tuple[str, ...], rows, series, deformable,
                 rigid, cells: dict[str, np.ndarray]):
        self.out = out
        self.deformable, self.rigid, self.cells = deformable, rigid, cells
        (out / "figures").mkdir(parents=True, exist_ok=True)
        (out / ".state").mkdir(exist_ok=True)
        self.manifest = Manifest(out)
        self.header = header
        self.manifest.add("history.csv")
        self.history = HistoryWriter(out / "history.csv", header, rows=rows)
        self.series: list[tuple[float, list[str]]] = [(float(t), list(f)) for t, f in series]
        if series:
            self.write_pvd()

    def own(self, rel: str) -> Path:
        self.manifest.add(rel)
        return self.out / rel

    def vtu(self, rel: str, points, cells, point_data=None, cell_data=None) -> None:
        write_vtu(self.own(rel), points, cells, point_data, cell_data)

    def write_pvd(self) -> None:
        """results.pvd: at every time, each deformable body's VTU and each rigid body's."""
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                 "  <Collection>"]
        for t, files in self.series:
            parts = [*zip(self.deformable, files, strict=True),
                     *((r, f"{r}.vtu") for r in self.rigid)]
            for part, (body, f) in enumerate(parts):
                lines.append(f'    <DataSet timestep="{t!r}" group="" part="{part}" '
                             f'name={quoteattr(body)} file={quoteattr(f)}/>')
        lines += ["  </Collection>", "</VTKFile>", ""]
        atomic_write_text(self.own("results.pvd"), "\n".join(lines))

    def list_in_pvd(self, t: float, files: list[str]) -> None:
        self.series = [e for e in self.series if e[1] != files] + [(float(t), files)]
        self.write_pvd()

    def remove_steps_after(self, step: int) -> None:
        for rel in sorted(self.manifest.names):
            if _step_of(rel, self.deformable) > step:
                (self.out / rel).unlink(missing_ok=True)

    def roll_back_to(self, step: int, rows) -> None:
        self.remove_steps_after(step)
        series = [e for e in self.series if _step_of(e[1][0], self.deformable) <= step]
        if series != self.series:
            self.series = series
            self.write_pvd()
        self.history.close()
        self.history = HistoryWriter(self.out / "history.csv", self.header, rows=rows)

    def save_state(self, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        import json

        def _w(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays, **{_META_KEY: np.array(json.dumps(meta))})

        atomic_write(self.own(STATE_FILE.as_posix()), _w)

    def write_summary(self, summary: dict[str, Any]) -> None:
        import json

        atomic_write_text(self.own("summary.json"), json.dumps(summary, indent=2) + "\n")

    def close(self) -> None:
        self.history.close()
        self.manifest.close()


class _MortarFigures:
    """The snapshot figures of a mortar run, drawn from the snapshot VTUs in OUT when the
    run completes (so a resumed run's earlier snapshots are drawn too), each through
    ``io.figures.draw_snapshot_files``: the slave in the role of the one-body run's
    source, the master in that of its target, both coloured by von Mises with one range
    (0 to the largest 99.5th percentile over the snapshots and bodies), the slave's
    contact pressure from 0 to the largest 99th percentile of its active nodes.

    The section plane (unless ``[output] section`` gives one): through the centroid of the
    slave's active nodes (else of the slave) of the last snapshot with contact (else the
    last), containing the direction from the slave's centroid to the master's
    (``io.section.plane_containing``); the second view of the state figure looks at the
    slave along that direction."""

    def __init__(self, built: _Built, section: tuple | None):
        self.built, self.section = built, section
        self.surface = {n: boundary_faces(m)[:, :3] for n, m in built.meshes.items()}

    def _read(self, out: Path, step: int) -> dict[str, dict[str, np.ndarray]]:
        import meshio.vtu

        states = {}
        for n in (self.built.slave, self.built.master):
            if n not in self.built.deformable:  # a rigid master: its mesh, at rest
                m = self.built.meshes[n]
                states[n] = {"points": m.points, "von_mises": np.zeros(m.n_cells),
                             "pressure": np.zeros(m.n_points)}
                continue
            m = meshio.vtu.read(str(out / _vtu_name(n, step)))
            # the VTU's points are the reference coordinates: the figures show the
            # deformed bodies
            states[n] = {"points": np.asarray(m.points, dtype=float)
                         + np.asarray(m.point_data["displacement"], dtype=float),
                         "von_mises": np.asarray(m.cell_data["von_mises"][0], dtype=float),
                         "pressure": np.asarray(m.point_data["contact_pressure"], float)}
        return states

    def draw(self, writer: _Writer, snapshots: dict[int, float]) -> dict[str, Any]:
        """Draw every snapshot's two figures; returns what summary.json records."""
        from tetcontact.io.figures import draw_snapshot_files, nodal_average
        from tetcontact.io.results import snapshot_label
        from tetcontact.io.section import SectionPlane, plane_containing

        sl, ma = self.built.slave, self.built.master
        states = [(k, t, self._read(writer.out, k)) for k, t in sorted(snapshots.items())]
        if not states:
            return {}
        vm_top = max(float(np.percentile(s[n]["von_mises"], 99.5))
                     for _, _, s in states for n in (sl, ma))
        p_top = max([float(np.percentile(p[p > 0], 99.0)) for _, _, s in states
                     for p in [s[sl]["pressure"]] if (p > 0).any()] or [0.0])
        contact = [s for s in states if (s[2][sl]["pressure"] > 0).any()]
        _, _, last = (contact or states)[-1]
        xs, xm = last[sl]["points"], last[ma]["points"]
        toward = xm.mean(axis=0) - xs.mean(axis=0)
        toward = toward / np.linalg.norm(toward) if np.linalg.norm(toward) > 0 else \
            np.array([1.0, 0.0, 0.0])
        on = last[sl]["pressure"] > 0
        if self.section is not None:
            plane, rule = SectionPlane.from_point_normal(*self.section), "scenario"
        else:
            plane = plane_containing((xs[on] if on.any() else xs).mean(axis=0), toward)
            rule = "contact" if on.any() else "approach"
        cells = {n: m.cells for n, m in self.built.meshes.items()}
        files = {}
        for _k, t, s in states:
            label = snapshot_label(t)
            vm_nodes = {n: nodal_average(cells[n], s[n]["von_mises"], len(s[n]["points"]))
                        for n in (sl, ma)}
            state_png = writer.own(f"figures/state_{label}.png")
            section_png = writer.own(f"figures/section_{label}.png")
            draw_snapshot_files(
                state_png, section_png,
                (s[ma]["points"], self.surface[ma], s[sl]["points"], self.surface[sl],
                 s[sl]["pressure"] > 0),
                {"title": f"t = {t:g} s", "node_von_mises": vm_nodes[sl],
                 "pressure": s[sl]["pressure"], "vm_range": (0.0, vm_top),
                 "p_range": (0.0, p_top), "toward_target": toward,
                 "target_node_von_mises": vm_nodes[ma], "names": (ma, sl)},
                (s[sl]["points"], cells[sl][:, :4], s[sl]["von_mises"], s[ma]["points"],
                 cells[ma][:, :4]),
                {"title": f"t = {t:g} s: section {plane.describe()}", "plane": plane,
                 "vm_range": (0.0, vm_top), "target_values": s[ma]["von_mises"]})
            files[label] = [f"figures/state_{label}.png", f"figures/section_{label}.png"]
        return {"snapshots": files,
                "section": {"point": plane.point.tolist(), "normal": plane.normal.tolist(),
                            "rule": rule},
                "von_mises_range": [0.0, vm_top], "contact_pressure_range": [0.0, p_top]}


class _Summary:
    """summary.json of a mortar run, as a dict (``warnings`` for ``RunSession.warn``)."""

    def __init__(self, fixed: dict[str, Any]):
        self.fixed = fixed
        self.warnings: list[str] = []
        self.figures: dict[str, Any] | None = None
        self.last: dict[str, Any] = {}


class _MortarSession(RunSession):
    """The output side of a mortar run; reuses the one-body session's ``warn``,
    ``kept``, ``show_progress`` and ``recording_failures`` (the same statuses, messages
    and exit codes)."""

    def __init__(self, out: Path, built: _Built, summary: _Summary, meta: dict[str, Any],
                 guard, timers: Timers, quiet: bool, t_start: float, scenario: Scenario):
        self.out, self.built, self.stepper = out, built, built.stepper
        self.summary, self.meta, self.guard, self.timers = summary, meta, guard, timers
        self.quiet, self.t_start, self.scenario = quiet, t_start, scenario
        self.pair = f"{built.slave}-{built.master}"
        self.rows: list[list[int | float]] = []
        self.series: list[tuple[float, list[str]]] = []
        self.start = self.committed = 0
        self.writer: _Writer | None = None
        self.bar = None
        self.figures = None  # RunSession's in-run figures: none (_MortarFigures)
        self.snapshots = {int(round(t / scenario.run.dt)): float(t)
                          for t in scenario.run.snapshots}
        self.snapshot_figures = _MortarFigures(built, scenario.output.section)
        self.master_force: list[list[float]] = []  # per committed step (summary)

    def resume(self, meta: dict[str, Any], rows) -> None:
        self.rows = [list(r) for r in rows]
        self.series = [(float(t), list(f)) for t, f in meta["series"]]
        self.master_force = [list(f) for f in meta["master_force"]]
        self.timers.seconds.update(meta.get("timings", {}))
        self.start = self.committed = self.stepper.step

    def open(self, resumed: bool) -> None:
        b = self.built
        self.writer = _Writer(self.out, history_header(self.pair), self.rows, self.series,
                              b.deformable, b.rigid, {n: m.cells for n, m in b.meshes.items()})
        self.writer.remove_steps_after(self.start)
        with self.guard.commit(), self.timers.phase("output"):
            for r in b.rigid:
                m = b.meshes[r]
                self.writer.vtu(f"{r}.vtu", m.points, m.cells)
            if resumed:
                for n in b.deformable:  # step 0 is a pure function of the meshes
                    if not (self.out / _vtu_name(n, 0)).is_file():
                        self._write_rest(n)
                return
            for n in b.deformable:
                self._write_rest(n)
            self.writer.list_in_pvd(0.0, [_vtu_name(n, 0) for n in b.deformable])
            self._save_state(0)
            self.write_summary("running")

    def _write_rest(self, n: str) -> None:
        m = self.built.meshes[n]
        z = np.zeros((m.n_points, 3))
        self.writer.vtu(_vtu_name(n, 0), m.points, m.cells, {
            "displacement": z, "contact_force": z,
            "contact_pressure": np.zeros(m.n_points), "gap": np.full(m.n_points, np.nan)},
            {"von_mises": np.zeros(m.n_cells)})

    def commit(self, res: MortarStepResult, write_vtu: bool) -> None:
        k, w = res.step, self.writer
        cert = res.certificate
        row = [k, float(res.time), int(res.contact_nodes), *map(float, res.force),
               float(res.max_penetration), float(res.contact_area), float(cert.tensile),
               float(cert.residual), float(res.solve_seconds)]
        master = self.built.master
        mf = res.bodies[master].reaction_force
        with self.guard.commit(), self.timers.phase("output"):
            files = []
            if write_vtu:
                for n in self.built.deformable:
                    br = res.bodies[n]
                    mesh = self.built.meshes[n]  # reference points + displacement
                    w.vtu(_vtu_name(n, k), mesh.points, mesh.cells, {
                        "displacement": br.displacement, "contact_force": br.contact_force,
                        "contact_pressure": br.contact_pressure, "gap": br.gap},
                        {"von_mises": br.von_mises})
                    files.append(_vtu_name(n, k))
            w.history.append(row)
            self.rows.append(row)
            self.master_force.append([float(x) for x in mf])
            if files:
                w.list_in_pvd(res.time, files)
            self._save_state(k)
            self.committed = k
            self.write_summary("running")

    def progress(self, res: MortarStepResult) -> None:
        if self.bar is None:
            return
        self.bar.set_postfix_str(f"t={res.time:g}s contact={res.contact_nodes} "
                                 f"|F|={np.linalg.norm(res.force):.4g}N")
        self.bar.update(1)

    def _save_state(self, k: int) -> None:
        w = self.writer
        self.writer.save_state(self.stepper.state().to_arrays(), {
            "version": STATE_FORMAT, **self.meta, "step": k,
            "history_sha256": w.history.sha256(), "series": w.series,
            "master_force": self.master_force[:k], "timings": self.timers.as_dict()})

    def complete(self) -> None:
        with self.guard.commit(), self.timers.phase("output"):
            if self.rows:
                from tetcontact.io.figures import plot_force

                t = np.array([r[1] for r in self.rows], dtype=float)
                f = np.array([r[3:6] for r in self.rows], dtype=float)
                nodes = np.array([r[2] for r in self.rows], dtype=float)
                title = f"Contact force on the slave ({self.built.slave})"
                atomic_write(self.writer.own("figures/force.png"), lambda p: plot_force(
                    p, np.r_[0.0, t], np.vstack([np.zeros(3), f]), np.r_[0, nodes], title))
                self.summary.figures = {"force": "figures/force.png"}
            if self.snapshots:
                self.summary.figures = {**(self.summary.figures or {}),
                                        **self.snapshot_figures.draw(self.writer,
                                                                     self.snapshots)}
            if self.rows and not any(r[2] > 0 for r in self.rows):
                self.warn("warning: the bodies never touched: no step had contact; check "
                          "the units (metres) and the direction of the motion")
            self.write_summary("done")

    def write_summary(self, status: str, message: str = "") -> dict[str, Any]:
        done = self.rows[:self.committed]
        last = done[-1] if done else None
        s = {**self.summary.fixed, "status": status, "message": message,
             "steps_completed": self.committed, "last_good_step": self.committed,
             "last_good_time": self.committed * self.scenario.run.dt,
             "active_set_iterations": self.stepper.contact_iterations_total,
             "relaxed_reprojections": self.stepper.relaxations_total,
             "final_force": [float(x) for x in last[3:6]] if last else [0.0, 0.0, 0.0],
             "final_force_master": (self.master_force[self.committed - 1] if self.committed
                                    else [0.0, 0.0, 0.0]),
             "final_contact_nodes": int(last[2]) if last else 0,
             "max_penetration": max((float(r[6]) for r in done), default=0.0),
             "contact_steps": sum(1 for r in done if r[2] > 0),
             "certificate": summary_entry(
                 [(r[0], StepCertificate(penetration=r[6], tensile=r[8],
                                         residual=r[9]).values()) for r in done],
                 self.stepper.certificate_tolerances),
             "warnings": self.summary.warnings, "timings": self.timers.as_dict(),
             "wall_seconds": round(time.perf_counter() - self.t_start, 3)}
        if self.summary.figures is not None:
            s["figures"] = self.summary.figures
        self.summary.last = s
        if self.writer is not None:
            self.writer.write_summary(s)
        return s

    def fail(self, status: str, message: str) -> None:
        try:
            if self.writer is not None:
                self.writer.roll_back_to(self.committed, self.rows[:self.committed])
            self.write_summary(status, message)
        except Exception:  # noqa: BLE001 - never hide the error that stopped the run
            pass


# --------------------------------------------------------------------------- resume


def _load_resume(out: Path, scenario: Scenario, fp: dict[str, Any]
                 ) -> tuple[StepperState, dict[str, Any], list[list[int | float]]]:
    from tetcontact.io.results import RecordError, _read_rows
    from tetcontact.stepping.run import _first_difference, _hash

    name = scenario.path.name
    if not (out / STATE_FILE).is_file():
        raise InputError(f"nothing to resume: no saved state in {out} (run without resume=True "
                         f"first) ({name})")
    try:
        arrays, meta = load_state(out)
        if meta.get("version") != STATE_FORMAT:
            v = meta.get("version")
            raise StateFormatError(v if isinstance(v, int) else None)
        state = StepperState.from_arrays(arrays)
        meta["step"], meta["series"], meta["master_force"], meta["meshes"]  # noqa: B018
    except StateFormatError as exc:
        raise InputError(f"the saved state in {out} was written by state format "
                         f"{exc.found}; this tetcontact reads format {STATE_FORMAT}; start "
                         f"again with overwrite=True ({name})") from None
    except Exception as exc:  # noqa: BLE001 - any damage means "cannot resume"
        raise InputError(f"the saved state in {out / STATE_FILE} is unreadable "
                         f"({type(exc).__name__}); start again with overwrite=True ({name})"
                         ) from None
    if meta.get("scenario_sha256") != _hash(fp):
        what = _first_difference(meta.get("fingerprint"), fp).removeprefix("scenario.")
        raise InputError(f"the scenario changed since the run in {out} started ({what}); "
                         "resuming would mix two scenarios; use overwrite=True to start again "
                         f"({name})")
    if meta["step"] >= scenario.run.steps:
        raise InputError(f"the run in {out} is already finished ({meta['step']} of "
                         f"{scenario.run.steps} steps); nothing to resume ({name})")
    try:
        rows = _read_rows(out, int(meta["step"]), meta["history_sha256"])
    except RecordError as exc:
        raise InputError(f"cannot resume: {exc}; start again with overwrite=True ({name})"
                         ) from None
    lost = [f for t, files in meta["series"] for f in files
            if not f.endswith("_0000.vtu") and not (out / f).is_file()]
    if lost:
        raise InputError(f"cannot resume: {', '.join(lost[:3])} of the completed steps "
                         f"{'is' if len(lost) == 1 else 'are'} missing from {out}; start "
                         f"again with overwrite=True ({name})")
    return state, meta, rows


# --------------------------------------------------------------------------- the run


def run_mortar(scenario: Scenario, out: Path, quiet: bool, resume: bool, guard,
               threads: Any = None):
    """The mortar run in the locked folder ``out`` (``stepping.run._run`` holds the lock);
    ``threads``: the run's ``solve.threads.ThreadChoice`` (summary.json ``threads``);
    returns a ``stepping.run.RunOutcome``."""
    from tetcontact.stepping.run import (
        RunOutcome,
        _begin_step,
        _fingerprint,
        _hash,
        mesh_fingerprint,
    )

    t_start = time.perf_counter()
    timers = Timers()
    name = scenario.path.name
    fp = _fingerprint(scenario)
    saved = _load_resume(out, scenario, fp) if resume else None
    built = _build(scenario, out, guard, timers)
    meshes_fp = {n: mesh_fingerprint(m) for n, m in built.meshes.items()}
    if saved is not None:
        for n, now in meshes_fp.items():
            then = saved[1]["meshes"].get(n, {})
            if then.get("sha256") != now["sha256"]:
                key = next(b.key for b in scenario.bodies if b.name == n)
                raise InputError(
                    f"the mesh of body '{n}' differs from the one the run in {out} started "
                    f"with ({now['nodes']} nodes now, {then.get('nodes')} then); resuming "
                    f"would mix two meshes; use overwrite=True to start again ({name}, "
                    f"{key}.mesh)")
    st = built.stepper
    fixed = {
        "scenario": str(scenario.path), "formulation": "mortar",
        "bodies": {n: {"kind": b.kind, "element": (b.solid.element if b.solid else "tet4"),
                       "nodes": built.meshes[n].n_points,
                       "elements": built.meshes[n].n_cells,
                       "element_size": mean_edge_length(built.meshes[n].points,
                                                        built.meshes[n].cells[:, :4])}
                   for b in scenario.bodies for n in [b.name]},
        "contact": {"pair": f"{built.slave}-{built.master}", "slave": built.slave,
                    "master": built.master, "slave_choice": built.slave_choice,
                    "method": st.method, "solver": st.backend_name},
        "steps": scenario.run.steps, "dt": scenario.run.dt,
        "threads": None if threads is None else threads.as_dict(),
        "resumed_from_step": saved[1]["step"] if saved is not None else None}
    session = _MortarSession(out, built, _Summary(fixed),
                             {"scenario_sha256": _hash(fp), "fingerprint": fp,
                              "meshes": meshes_fp}, guard, timers, quiet, t_start, scenario)
    if saved is not None:
        state, meta, rows = saved
        try:
            st.load_state(state)
        except ValueError as exc:
            raise InputError(f"the saved state in {out} does not fit this run ({exc}); start "
                             f"again with overwrite=True ({name})") from None
        session.resume(meta, rows)
    for w in locking_warnings(scenario):  # once per run, in summary.json too
        session.warn(w)
    run = scenario.run
    with session.recording_failures(), guard.deferring():
        session.open(saved is not None)
        session.show_progress(run.steps)
        for k in range(session.start + 1, run.steps + 1):
            if guard.hit is not None:
                raise KeyboardInterrupt
            _begin_step(st, k)
            res = st.advance()
            enforce(res.certificate, st.certificate_tolerances, res.step)
            if res.step != k:
                raise RuntimeError(f"stepper reported step {res.step}, expected {k}")
            session.commit(res, k % run.output_every == 0 or k == run.steps
                           or k in session.snapshots)
            session.progress(res)
        session.complete()
    return RunOutcome("done", session.committed, session.summary.last, out)
