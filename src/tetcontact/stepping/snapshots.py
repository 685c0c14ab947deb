"""Snapshot figures of a run: the section plane, shared colour ranges, the final redraw.

Each snapshot's figures (``state_tTTT.png``, ``section_tTTT.png``) are drawn when its step
completes, with the colour ranges of the snapshots drawn so far in this process and the
section plane of that state. When the run ends (status ``done``) every snapshot figure is
redrawn from the snapshot VTUs in OUT with one colour range per field over all snapshots:
von Mises from 0 to the largest 99.5th percentile of the element values; contact
pressure from the smallest 1st percentile (or 0) to the largest 99th percentile of the
contact nodes' values (values beyond are drawn in the end colours; the colour bar's
arrows say so), and one section plane and view (those of the last snapshot with
contact, else of the last snapshot). Because the redraw reads the VTUs, it covers
snapshots written before an interruption too (resume). docs/scenario.md, "Figures".

Off the critical path: the figures of a snapshot reached during the run are drawn by one
background process (``draw(..., background=True)``: ``io.figure_worker``'s worker
running ``io.figures.draw_snapshot_files``; the ranges, the plane and the file names in
the manifest are decided in the run's process first) while the next steps compute. ``wait()``
collects them (and their warnings); a failure and an interruption wait for them first
and the end-of-run redraw is queued after them, so the figures of every committed snapshot
are on disk when the run ends, and a killed run's are redrawn on resume as before. The
redraw is
shared between the background process and the run's process (two cores draw at once:
the W1 redraw of 4 snapshots, 3.0 s CPU in one process, docs/performance.md); a snapshot
whose in-run figures are still queued in the background is redrawn there, after them, so
the redraw is always the file left on disk. Each figure is drawn by the same function
from the same arrays wherever it is drawn (the same bytes), and the warnings come in the
order of a redraw in one process.

A moving rigid body is drawn at its placement at the snapshot (``SnapshotState.
target_points``: in the run from its coordinates, in the redraw from its VTU of that
step), and the section plane is chosen against it there (``model.rigid.fit_placement``
takes the points into its frame for the projection).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tetcontact.contact.project import project_to_surface
from tetcontact.io.figure_worker import BackgroundFigures
from tetcontact.io.results import ResultWriter, snapshot_label, source_vtu_name
from tetcontact.io.section import SectionPlane, plane_containing
from tetcontact.model.rigid import fit_placement
from tetcontact.stepping.target_notes import LEGACY_WORDS, BodyWords

__all__ = ["SnapshotFigures", "choose_section", "SnapshotState"]

_VM_PERCENTILE = 99.5
_P_PERCENTILE = 99.0


@dataclass
class SnapshotState:
    """What a snapshot figure shows (source arrays in the mesh's node and cell order)."""

    time: float  # [s]
    points: np.ndarray  # (n, 3) [m]
    von_mises: np.ndarray  # (m,) [Pa]
    contact: np.ndarray  # (n,) bool
    pressure: np.ndarray  # (n,) [Pa]
    gap: np.ndarray  # (n,) [m], NaN off the surface
    target_points: np.ndarray | None = None  # (n_t, 3) [m] a moving target's; None: at rest


def choose_section(target, state: SnapshotState) -> tuple[SectionPlane, np.ndarray, str]:
    """The automatic section plane of a state, the direction towards the target, the rule.

    With contact: through the centroid of the contact nodes, containing the mean outward
    normal of the target at them. Without: through the source's centroid, containing the
    direction to the target point closest to the source (docs/scenario.md, ``[output]``).

    A moving target (``state.target_points``) is taken where it is at the snapshot.

    Returns:
        ``(plane, toward_target (3,), rule)`` with rule ``"contact"`` or ``"approach"``.
    """
    placed = state.target_points
    pl = None if placed is None else fit_placement(target.points, placed)

    def project(x: np.ndarray):  # (closest points, normals) on the target where it is
        if pl is None:
            proj = project_to_surface(target, x)
            return proj.points, proj.normals
        proj = project_to_surface(target, pl.to_body(x))
        return pl.to_world(proj.points), pl.rotate(proj.normals)

    c = np.flatnonzero(state.contact)
    if c.size:
        normal = project(state.points[c])[1].sum(axis=0)
        if np.linalg.norm(normal) > 0:
            normal /= np.linalg.norm(normal)
            return plane_containing(state.points[c].mean(axis=0), normal), -normal, "contact"
    centroid = state.points.mean(axis=0)
    g = np.where(np.isnan(state.gap), np.inf, state.gap)
    i = int(np.argmin(g))
    towards = project(state.points[[i]])[0][0] - centroid
    if not np.linalg.norm(towards) > 0:
        towards = (target.points if placed is None else placed).mean(axis=0) - centroid
    if not np.linalg.norm(towards) > 0:
        towards = np.array([1.0, 0.0, 0.0])
    towards = towards / np.linalg.norm(towards)
    return plane_containing(centroid, towards), towards, "approach"


@dataclass
class SnapshotFigures:
    """Draws a run's snapshot figures into ``writer`` (see the module docstring).

    Args:
        target: The rigid target.
        source: The source body (reference mesh, surface triangles).
        section: ``(point, normal)`` from the scenario's ``[output] section``, or None.
        warn: Called with a one-line warning (the run's progress reporting).
        moving: The name of the target's VTU series when it moves (its placement at each
            snapshot is read from it in the redraw), or None: held at rest.
        words: What the figures and the warning call the target and the source
            (``target_notes.BodyWords``: the bodies' names in a [[bodies]] run).
    """

    target: object
    source: object
    section: tuple | None = None
    warn: Callable[[str], None] = lambda msg: None
    moving: str | None = None
    words: BodyWords = LEGACY_WORDS
    vm_top: float = 0.0
    p_low: float = 0.0
    p_top: float = 0.0
    empty_sections: set = field(default_factory=set)
    _pool: BackgroundFigures | None = field(default=None, repr=False)
    _pending: list = field(default_factory=list, repr=False)  # (label, message) per job

    def _plane(self, state: SnapshotState) -> tuple[SectionPlane, np.ndarray, str]:
        auto, toward, rule = choose_section(self.target, state)
        if self.section is not None:
            return SectionPlane.from_point_normal(*self.section), toward, "scenario"
        return auto, toward, rule

    def draw(self, writer: ResultWriter, state: SnapshotState,
             plane: tuple[SectionPlane, np.ndarray, str] | None = None,
             vm_range: tuple[float, float] | None = None,
             p_range: tuple[float, float] | None = None, background: bool = False,
             deferred: list | None = None) -> dict:
        """Draw one snapshot's state and section figures; returns what was used.

        ``background``: hand the drawing to the background process and return at once
        (``wait()`` collects it); otherwise draw here. ``deferred``: drawn here, its
        warning not given but appended as ``(cut, label, message)`` (for ``_after``)."""
        from tetcontact.io.figures import draw_snapshot_files, nodal_average

        lo, hi = _p_range(state)
        self.vm_top = max(self.vm_top, _vm_top(state.von_mises))
        self.p_low, self.p_top = min(self.p_low, lo), max(self.p_top, hi)
        vm_range = vm_range or (0.0, self.vm_top)
        p_range = p_range or (self.p_low, self.p_top)
        plane = plane or self._plane(state)
        sec, toward, rule = plane
        label = snapshot_label(state.time)
        mesh = self.source.mesh
        target_points = (self.target.points if state.target_points is None
                         else np.array(state.target_points))
        vm_nodes = nodal_average(mesh.cells, state.von_mises, mesh.n_points)
        job = (writer.figure_path(f"state_{label}.png"),
               writer.figure_path(f"section_{label}.png"),
               (target_points, self.target.triangles, np.array(state.points),
                self.source.surface_tris, np.array(state.contact)),
               {"title": f"t = {state.time:g} s", "node_von_mises": vm_nodes,
                "pressure": np.array(state.pressure), "vm_range": vm_range,
                "p_range": p_range, "toward_target": toward,
                "names": (self.words.target, self.words.source)},
               (np.array(state.points), mesh.cells[:, :4], np.array(state.von_mises),
                target_points, self.target.tets),
               {"title": f"t = {state.time:g} s: section {sec.describe()}", "plane": sec,
                "vm_range": vm_range, "source_name": self.words.the("source")})
        message = (f"warning: the section plane ({sec.describe()}, rule '{rule}') does not "
                   f"cut {self.words.the('source')} at t = {state.time:g} s; "
                   f"figures/section_{label}.png says so (set [output] section to choose "
                   "the plane)")
        if background:
            if self._pool is None:
                self._pool = BackgroundFigures()
            self._pool.submit("draw_snapshot_files", *job)
            self._pending.append((label, message))
        elif deferred is not None:
            deferred.append((draw_snapshot_files(*job), label, message))
        else:
            self._after(draw_snapshot_files(*job), label, message)
        return {"point": sec.point.tolist(), "normal": sec.normal.tolist(), "rule": rule}

    def _after(self, cut: bool, label: str, message: str) -> None:
        if not cut and label not in self.empty_sections:
            self.empty_sections.add(label)
            self.warn(message)

    def wait(self) -> None:
        """Wait for the figures handed to the background process; raise the first error
        of their drawing (after waiting for all)."""
        done, error = self._collect()
        for cut, label, message in done:
            self._after(cut, label, message)
        if error is not None:
            raise error

    def _collect(self) -> tuple[list, Exception | None]:
        """Wait for the background figures: ``([(cut, label, message)] in submission
        order, the first error or None)``; no warning given."""
        pending, self._pending = self._pending, []
        if not pending:
            return [], None
        done, error = [], None
        for value, (label, message) in zip(self._pool.results(), pending, strict=True):
            if isinstance(value, Exception):
                error = error or value
            else:
                done.append((value, label, message))
        return done, error

    def close(self) -> None:
        """Wait for the background figures (errors ignored: called while a run stops
        for another reason) and stop the background process."""
        try:
            self.wait()
        except BaseException:  # noqa: BLE001
            pass
        finally:
            if self._pool is not None:
                self._pool.close()
                self._pool = None

    def redraw_all(self, writer: ResultWriter, snapshots: dict[int, float]) -> dict:
        """Redraw every snapshot from its VTU in OUT with one range, plane and view.

        Args:
            snapshots: ``{step: time [s]}`` of the run's snapshots (all completed).

        Returns:
            The ranges [Pa] and the section used (for summary.json).
        """
        states = []
        for k, t in sorted(snapshots.items()):
            try:
                states.append(read_snapshot(writer.out, k, t, writer.source_name,
                                            self.moving, writer.step_file(
                                                writer.source_name, k)))
            except Exception as exc:  # noqa: BLE001 - a damaged VTU must not fail a done run
                self.warn(f"warning: figures of t = {t:g} s not redrawn: "
                          f"{writer.step_file(writer.source_name, k)} is unreadable "
                          f"({type(exc).__name__}); they "
                          "keep the colour range of the run so far")
        if not states:
            return {}
        vm = (0.0, max(_vm_top(s.von_mises) for s in states))
        pr = (min(_p_range(s)[0] for s in states), max(_p_range(s)[1] for s in states))
        with_contact = [s for s in states if s.contact.any()]
        plane = self._plane((with_contact or states)[-1])
        # the background process (when one runs) still has the run's queued figures
        # (``queued``; their snapshots are redrawn there, after them), then takes about
        # half of the redraw; this process draws the rest meanwhile
        queued = len(self._pending)
        labels = [snapshot_label(s.time) for s in states]
        waiting = {q for q, _ in self._pending}
        must = [i for i, lab in enumerate(labels) if lab in waiting]
        others = [i for i in range(len(states)) if i not in must]
        share = max(len(must), -(-(len(states) - queued) // 2)) if self._pool else 0
        there = set(must + others[:max(0, share - len(must))])
        used: list = [None] * len(states)
        for i, s in enumerate(states):
            if i in there:
                used[i] = self.draw(writer, s, plane, vm, pr, background=True)
        here: list = []
        for i, s in enumerate(states):
            if i not in there:
                used[i] = self.draw(writer, s, plane, vm, pr, deferred=here)
        done, error = self._collect()
        run_figures, redrawn = done[:queued], done[queued:]
        for cut, label, message in run_figures:
            self._after(cut, label, message)
        if error is not None:
            raise error
        drawn = iter(redrawn)
        mine = iter(here)
        for i in range(len(states)):  # the warnings in snapshot order, as one process
            self._after(*(next(drawn) if i in there else next(mine)))
        return {"section": used[-1], "von_mises_range": list(vm),
                "contact_pressure_range": list(pr)}


def _vm_top(von_mises: np.ndarray) -> float:
    return float(np.percentile(von_mises, _VM_PERCENTILE)) if von_mises.size else 0.0


def _p_range(state: SnapshotState) -> tuple[float, float]:
    """(min(0, 1st percentile), max(0, 99th percentile)) of the contact nodes' pressure."""
    p = state.pressure[state.contact]
    if not p.size:
        return 0.0, 0.0
    lo, hi = np.percentile(p, [100 - _P_PERCENTILE, _P_PERCENTILE])
    return min(0.0, float(lo)), max(0.0, float(hi))


def read_snapshot(out: Path, step: int, time: float, body: str = "source",
                  moving: str | None = None, file: str | None = None) -> SnapshotState:
    """A snapshot's state from ``OUT/BODY_NNNN.vtu`` (``source_NNNN.vtu``; ``file``:
    another name, a distributed run's ``.pvtu`` of pieces, read back whole): its points
    are the reference coordinates, the state's the deformed ones (points +
    displacement); ``moving``: the moving target's series, its placed points from
    ``OUT/MOVING_NNNN.vtu`` the same way (None: the target at rest)."""
    import meshio.vtu

    from tetcontact.io.read_results import read_vtu

    target_points = None
    if moving is not None:
        t = meshio.vtu.read(str(Path(out) / source_vtu_name(step, moving)))
        target_points = (np.asarray(t.points, dtype=float)
                         + np.asarray(t.point_data["displacement"], dtype=float))
    path = Path(out) / (file or source_vtu_name(step, body))
    # (a serial VTU by meshio itself: a damaged one's error is meshio's, as before)
    m = read_vtu(path) if path.suffix == ".pvtu" else meshio.vtu.read(str(path))
    pd = m.point_data
    n = len(m.points)
    return SnapshotState(
        time=time, points=np.asarray(m.points, dtype=float)
        + np.asarray(pd["displacement"], dtype=float),
        von_mises=np.asarray(m.cell_data["von_mises"][0], dtype=float),
        contact=np.asarray(pd["contact"]).astype(bool),
        pressure=np.asarray(pd.get("contact_pressure", np.zeros(n)), dtype=float),
        gap=np.asarray(pd.get("gap", np.full(n, np.nan)), dtype=float),
        target_points=target_points)
