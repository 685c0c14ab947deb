"""A run session: the output folder's writer, the saved-state protocol, the summary and the
warnings of one run, behind open / commit(step) / complete / fail.

The order in which a step is committed, the atomic writes and what a resume reads back
are those of docs/reliability.md; :mod:`tetcontact.stepping.run` is the loop that drives
a :class:`RunSession`.
"""

from __future__ import annotations

import errno
import math
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from tetcontact.errors import InputError, RunFailure, TetcontactError
from tetcontact.io.history import CERTIFICATE_COLUMNS, HISTORY_HEADER
from tetcontact.io.results import ResultWriter, file_sha256, rigid_vtu_name, source_vtu_name
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.stepping.base import STATE_FORMAT, Stepper
from tetcontact.stepping.certificate import summary_entry
from tetcontact.stepping.common import StepResult, Timers
from tetcontact.stepping.snapshots import SnapshotFigures, SnapshotState

__all__ = ["HistoryRow", "Interrupted", "RunSession", "RunSummary", "note", "step_vtu_arrays"]


class Interrupted(TetcontactError):
    """SIGINT or SIGTERM arrived; the run stopped after keeping every completed step."""

    exit_code = 130


def note(text: str) -> None:
    """One line on stderr about something the run did for the user (not an error)."""
    print(f"tetcontact: note: {text}", file=sys.stderr, flush=True)


class HistoryRow(NamedTuple):
    """One row of history.csv, by the names of its header (``io.history.HISTORY_HEADER``).

    Values keep the types the stepper gave (ints stay ints: ``format_row`` writes them
    without a decimal point).
    """

    step: int
    time: float  # [s]
    contact_nodes: int
    force_x: float  # [N]
    force_y: float
    force_z: float
    max_penetration: float  # [m]
    contact_area: float  # [m^2]
    # the step certificate (stepping/certificate.py)
    contact_penetration: float  # [m]
    tensile_ratio: float
    cone_violation: float
    stick_slip: float  # [m]
    residual_ratio: float
    solve_seconds: float

    @classmethod
    def of_step(cls, res: StepResult) -> HistoryRow:
        fx, fy, fz = map(float, res.force)
        cert = (res.certificate.values() if res.certificate is not None
                else (math.nan,) * len(CERTIFICATE_COLUMNS))
        return cls(res.step, res.time, res.contact_nodes, fx, fy, fz, res.max_penetration,
                   res.contact_area, *cert, res.solve_seconds)

    def certificate(self) -> tuple[float, ...]:
        """The certificate's values (``CERTIFICATE_COLUMNS`` order)."""
        return tuple(getattr(self, c) for c in CERTIFICATE_COLUMNS)

    @classmethod
    def from_record(cls, values: list[int | float]) -> HistoryRow:
        """A row read back from history.csv (its columns are ``HISTORY_HEADER``)."""
        return cls(**dict(zip(HISTORY_HEADER, values, strict=True)))


assert HistoryRow._fields == HISTORY_HEADER  # noqa: S101 - the CSV header is the row


@dataclass
class RunSummary:
    """``summary.json``, written by field name (in this order).

    Attributes are those documented in docs/scenario.md (``summary.json``); ``figures`` is
    written only once the end of the run has drawn them.
    """

    scenario: str
    formulation: str
    element: str
    source: dict[str, Any]
    target: dict[str, Any]
    steps: int
    dt: float
    resumed_from_step: int | None
    threads: dict[str, Any] | None = None  # solve.threads.ThreadChoice.as_dict()
    status: str = "running"
    message: str = ""
    steps_completed: int = 0
    last_good_step: int = 0
    last_good_time: float = 0.0
    substeps: int = 0
    driven_penetration: dict[str, Any] | None = None
    contact_iterations: int = 0
    final_force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    final_contact_nodes: int = 0
    max_penetration: float = 0.0
    contact_steps: int = 0
    closest_distance: float | None = None
    closest_distance_step: int = 0
    max_strain: dict[str, Any] | None = None
    # the step certificate: per condition the worst value, its step, the tolerance and
    # whether it is checked (stepping/certificate.py: summary_entry)
    certificate: dict[str, Any] | None = None
    step_control: dict[str, Any] | None = None
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    wall_seconds: float = 0.0
    figures: dict[str, Any] | None = None
    friction: dict[str, Any] | None = None
    # a distributed run: ranks, nodes and elements per rank, the partition's edge cut
    distribution: dict[str, Any] | None = None

    def as_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        # only when drawn / with friction / at finite strain
        for optional in ("figures", "friction", "step_control", "distribution"):
            if out[optional] is None:
                del out[optional]
        return out


def step_vtu_arrays(res: StepResult, fk) -> tuple[dict[str, np.ndarray],
                                                  dict[str, np.ndarray]]:
    """The point data and the cell data of a step's source VTU (``res`` the step,
    ``fk`` its ``SurfaceFields``)."""
    return ({"displacement": res.displacement,
             "contact": res.contact.astype(np.int8),
             "contact_force": res.contact_force,
             **res.extra_point_data,
             "contact_pressure": fk.contact_pressure, "gap": fk.gap},
            {"von_mises": res.von_mises, **res.extra_cell_data})


class RunSession:
    """The output side of one run: what is kept of every completed step.

    Args:
        out: The output folder (locked by the caller).
        stepper: The run's stepper (its state is saved at every commit).
        summary: The summary's fixed part (counts, choices); the rest is filled from the
            session's records at every write.
        meta: The saved state's fixed metadata (``scenario_sha256``, ``fingerprint``,
            ``meshes``); ``step``, the digests, timings and records are added per step.
        names: ``(deformable body, rigid body)``: the file names' stems.
        guard: The run's signal guard (``commit()`` is held while a step is written).
        timers: The run's timers (``output`` holds the writing).
        snapshots: ``{step: time [s]}`` of the snapshot figures.
        quiet: No progress bar (warnings are printed all the same).
        t_start: ``time.perf_counter()`` at the start of the run (``wall_seconds``).
    """

    def __init__(self, out: Path, stepper: Stepper, summary: RunSummary,
                 meta: dict[str, Any], names: tuple[str, str], guard, timers: Timers,
                 snapshots: dict[int, float], quiet: bool, t_start: float):
        self.out = out
        self.stepper = stepper
        self.summary = summary
        self.meta = meta
        self.source_name, self.target_name = names
        self.guard = guard
        self.timers = timers
        self.snapshots = snapshots
        self.quiet = quiet
        self.t_start = t_start
        self.rows: list[HistoryRow] = []
        self.closest: list[float] = [float("inf"), 0]  # smallest gap [m] and its step
        self.max_strain: list[float] | None = None  # largest strain [-] and its step
        self.step_control: dict[str, Any] | None = None  # finite strain: per step
        self.driven_seen: dict[str, Any] | None = None  # deepest driven node inside
        self.initial_sha256: dict[str, str] = {}
        self.series: list[tuple[float, str]] = []
        self.rewrite: list[str] = []  # step-0 files to rewrite on resume
        self.start = 0
        self.committed = 0
        self.writer: ResultWriter | None = None
        self.figures: SnapshotFigures | None = None
        self.bar = None
        self.pieces = None  # a distributed run's io.results.PieceWriter (before open)
        self.reference_points: np.ndarray | None = None  # (n, 3) [m]: the VTUs' points

    # ----------------------------------------------------------------- resume, open

    def resume(self, saved_meta: dict[str, Any]) -> None:
        """Continue from a saved state's records (the stepper has loaded its state)."""
        self.rows = [HistoryRow.from_record(list(r)) for r in saved_meta["rows"]]
        self.closest = list(saved_meta.get("closest", self.closest))
        self.max_strain = saved_meta.get("max_strain")
        self.step_control = saved_meta.get("step_control")
        self.driven_seen = saved_meta.get("driven_penetration")
        self.initial_sha256 = dict(saved_meta["initial_sha256"])
        self.series = list(saved_meta["series"])
        self.rewrite = list(saved_meta["rewrite"])
        self.timers.seconds.update(saved_meta.get("timings", {}))
        self.start = self.committed = self.stepper.step

    def warn(self, message: str) -> None:
        """One line for the user: in summary.json and on stderr (quiet too: ``quiet``
        drops the progress bar, never a warning)."""
        self.summary.warnings.append(message)
        if self.bar is not None:
            self.bar.write(f"tetcontact: {message}", file=sys.stderr)
        else:
            print(f"tetcontact: {message}", file=sys.stderr)

    def open(self, resumed: bool, target_mesh: TetMesh, source_mesh: TetMesh, fields0,
             name: str) -> None:
        """Open the writer; a new run writes step 0 (the target, the source at rest, their
        PVD entry, figures, the state, the summary), a resumed one rewrites the step-0
        files that were deleted and checks them against the saved digests.

        Args:
            resumed: Whether :meth:`resume` was called.
            fields0: :class:`~tetcontact.stepping.output_fields.SurfaceFields` at rest.
            name: The scenario file name, for messages.
        """
        self.reference_points = source_mesh.points
        self.writer = ResultWriter(self.out, source_mesh.cells, rows=self.rows,
                                   series=self.series, source_name=self.source_name,
                                   target_name=self.target_name, pieces=self.pieces)
        writer = self.writer
        writer.remove_steps_after(self.start)
        if resumed:
            with self.guard.commit(), self.timers.phase("output"):
                self._rewrite_initial_files(target_mesh, source_mesh, fields0, name)
            return
        with self.guard.commit(), self.timers.phase("output"):
            self.closest[:] = [fields0.closest_distance, 0]
            for f in (rigid_vtu_name(self.target_name), source_vtu_name(0, self.source_name)):
                self._write_initial_file(f, target_mesh, source_mesh, fields0)
                self.initial_sha256[f] = file_sha256(self.out / f)
            writer.list_in_pvd(0.0, source_vtu_name(0, self.source_name))
            if 0 in self.snapshots:
                no_contact = np.zeros(source_mesh.n_points, bool)
                self.figures.draw(writer, SnapshotState(
                    0.0, source_mesh.points, np.zeros(source_mesh.n_cells), no_contact,
                    fields0.contact_pressure, fields0.gap))
            self._save_state(0)
            self.write_summary("running")

    def _rewrite_initial_files(self, target_mesh: TetMesh, source_mesh: TetMesh, fields0,
                               name: str) -> None:
        """Rewrite the deleted files of step 0 (the target, the source at rest) on
        resume, and check that they are byte for byte the files the run wrote."""
        for f in self.rewrite:
            self._write_initial_file(f, target_mesh, source_mesh, fields0)
            if file_sha256(self.out / f) != self.initial_sha256[f]:
                (self.out / f).unlink(missing_ok=True)
                raise InputError(f"cannot resume: {f} was missing from {self.out} and "
                                 f"rewriting it did not give the file the run wrote; start "
                                 f"again with overwrite=True ({name})")
            note(f"{f} was missing from {self.out}; rewritten")

    def _write_initial_file(self, f: str, target_mesh: TetMesh, source_mesh: TetMesh,
                            fields0) -> None:
        """Write the rigid body's VTU or the source's step-0 VTU as step 0 writes it (not
        listed in the PVD)."""
        writer = self.writer
        if f == writer.target_file:
            writer.write_target(target_mesh.points, target_mesh.cells)
            return
        zeros = np.zeros((source_mesh.n_points, 3))
        writer.write_source_vtu(0, source_mesh.points, {
            "displacement": zeros,
            "contact": np.zeros(source_mesh.n_points, np.int8),
            "contact_force": zeros,
            "contact_pressure": fields0.contact_pressure, "gap": fields0.gap},
            {"von_mises": np.zeros(source_mesh.n_cells)})

    def show_progress(self, total: int) -> None:
        """The progress bar on stderr (none when quiet)."""
        if not self.quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=self.start, desc="steps", unit="step",
                            file=sys.stderr, dynamic_ncols=True)

    # ----------------------------------------------------------------- steps

    def commit(self, res: StepResult, fk, write_vtu: bool) -> None:
        """Keep step ``res.step``: its VTU (when ``write_vtu``), its history row, the PVD
        entry, its snapshot figures, the state, the summary, in this order, with signals
        held until all are written.

        Args:
            res: The completed step.
            fk: Its :class:`~tetcontact.stepping.output_fields.SurfaceFields`.
            write_vtu: Whether this step's VTU is written (``run.output_every``).
        """
        k, writer = res.step, self.writer
        if fk.closest_distance < self.closest[0]:
            self.closest[:] = [fk.closest_distance, k]
        row = HistoryRow.of_step(res)
        if res.max_strain is not None and (self.max_strain is None
                                           or res.max_strain > self.max_strain[0]):
            self.max_strain = [float(res.max_strain), k]
        if res.step_control is not None:
            sc = self.step_control or {"newton_iterations": [], "cutbacks": []}
            sc["newton_iterations"].append(list(res.step_control["newton_iterations"]))
            sc["cutbacks"].append(int(res.step_control["cutbacks"]))
            self.step_control = sc
        with self.guard.commit(), self.timers.phase("output"):
            vtu = None
            if write_vtu:
                # the reference coordinates: displacement moves them (ParaView's Warp By
                # Vector shows the deformed shape; docs/scenario.md, "Output files")
                vtu = writer.write_source_vtu(k, self.reference_points,
                                              *step_vtu_arrays(res, fk))
            writer.append_history(row)
            self.rows.append(row)
            if vtu is not None:
                writer.list_in_pvd(res.time, vtu)
            if k in self.snapshots:  # drawn in the background (stepping/snapshots.py)
                self.figures.draw(writer, SnapshotState(
                    self.snapshots[k], res.points, res.von_mises, res.contact,
                    fk.contact_pressure, fk.gap), background=True)
            self._save_state(k)
            self.committed = k
            self.write_summary("running")

    def progress(self, res: StepResult) -> None:
        """Advance the progress bar by the step ``res`` (nothing when quiet)."""
        if self.bar is None:
            return
        if res.substeps > 1:
            self.bar.write(f"step {res.step}: split into {res.substeps} sub-steps (step-size "
                           "rule: motion per step above the target's layer thickness or half "
                           "its thickness)")
        self.bar.set_postfix_str(f"t={res.time:g}s contact={res.contact_nodes} "
                                 f"|F|={np.linalg.norm(res.force):.4g}N")
        self.bar.update(1)

    def complete(self, no_contact_message: Callable[[list[float]], str]) -> None:
        """The end of a run: the force figure, every snapshot redrawn in one range, the
        'never touched' warning when no step had contact, the summary with status done."""
        writer, rows = self.writer, self.rows
        with self.guard.commit(), self.timers.phase("output"):
            if rows:
                from tetcontact.io.figures import plot_force

                t = np.array([r.time for r in rows], dtype=float)
                force = np.array([(r.force_x, r.force_y, r.force_z) for r in rows], dtype=float)
                nodes = np.array([r.contact_nodes for r in rows], dtype=float)
                writer.write_figure("force.png", lambda p: plot_force(
                    p, np.r_[0.0, t], np.vstack([np.zeros(3), force]), np.r_[0, nodes]))
            self.summary.figures = self.figures.redraw_all(writer, self.snapshots)
            if rows and not any(r.contact_nodes > 0 for r in rows) and self.closest[0] > 0:
                # (a closest distance <= 0 means driven nodes went inside: warned already)
                self.warn(no_contact_message(self.closest))
            self.write_summary("done")

    # ----------------------------------------------------------------- state, summary

    def _save_state(self, k: int) -> None:
        # constant size: history.csv and results.pvd are the records, checked on resume
        # against the digests saved here
        self.writer.save_state(self.stepper.state().to_arrays(), {
            "version": STATE_FORMAT, **self.meta, "initial_sha256": self.initial_sha256,
            "step": k, **self.writer.digests(), "timings": self.timers.as_dict(),
            "closest": self.closest, "driven_penetration": self.driven_seen,
            "max_strain": self.max_strain, "step_control": self.step_control})

    def write_summary(self, status: str, message: str = "") -> RunSummary:
        """Fill the summary from the records of steps 1..committed and write it."""
        s, done, stepper = self.summary, self.rows[:self.committed], self.stepper
        last = done[-1] if done else None
        s.status, s.message = status, message
        s.steps_completed = s.last_good_step = self.committed
        s.last_good_time = self.committed * s.dt
        s.substeps = stepper.substeps_total
        s.driven_penetration = self.driven_seen
        s.contact_iterations = stepper.contact_iterations_total
        s.final_force = [last.force_x, last.force_y, last.force_z] if last else [0.0, 0.0, 0.0]
        s.final_contact_nodes = int(last.contact_nodes) if last else 0
        s.max_penetration = max((float(r.max_penetration) for r in done), default=0.0)
        s.contact_steps = sum(1 for r in done if r.contact_nodes > 0)
        s.closest_distance = self.closest[0] if np.isfinite(self.closest[0]) else None
        s.closest_distance_step = int(self.closest[1])
        s.max_strain = (None if self.max_strain is None else
                        {"value": self.max_strain[0], "step": int(self.max_strain[1])})
        s.step_control = self.step_control
        s.timings = self.timers.as_dict()
        friction = getattr(stepper, "friction_summary", None)
        s.friction = friction() if friction is not None else None
        s.certificate = summary_entry([(r.step, r.certificate()) for r in done],
                                      stepper.certificate_tolerances)
        s.wall_seconds = round(time.perf_counter() - self.t_start, 3)
        if self.writer is not None:
            self.writer.write_summary(s.as_dict())
        return s

    def fail(self, status: str, message: str) -> None:
        """After a failure: OUT back to exactly the committed steps, the summary with
        ``status``; best effort (the disk may be full), never hiding the error."""
        try:
            if self.figures is not None:
                self.figures.close()  # the committed snapshots' figures, before the roll-back
            if self.writer is not None:
                self.writer.roll_back_to(self.committed, self.rows[:self.committed])
            self.write_summary(status, message)
        except Exception:  # noqa: BLE001 - never hide the error that stopped the run
            pass

    def kept(self) -> str:
        return (f"steps 1 to {self.committed} are kept in {self.out}" if self.committed else
                f"no step completed ({self.out})")

    @contextmanager
    def recording_failures(self) -> Iterator[None]:
        """Turn whatever stops the run into its status in summary.json and one error that
        says what is kept; close the writer and the progress bar in any case."""
        try:
            yield
        except RunFailure as exc:
            self.fail("failed", str(exc))
            raise RunFailure(f"{exc} ({self.kept()}; summary.json has status 'failed')"
                             ) from exc
        except KeyboardInterrupt:
            self.fail("interrupted", f"stopped by {self.guard.name} after step "
                                     f"{self.committed}")
            raise Interrupted(f"interrupted by {self.guard.name} after step {self.committed}; "
                              f"{self.kept()} (continue with resume=True)") from None
        except OSError as exc:
            what = exc.strerror or str(exc) or type(exc).__name__
            if exc.errno == errno.ENOSPC:
                what = "no space left on the device"
            self.fail("failed", f"I/O error: {what}")
            raise RunFailure(f"I/O error while writing results after step {self.committed}: "
                             f"{what} ({getattr(exc, 'filename', None) or self.out}; "
                             f"{self.kept()})") from None
        except MemoryError:
            self.fail("failed", "out of memory")
            raise RunFailure(f"out of memory during step {self.committed + 1} "
                             f"({self.kept()})") from None
        except TetcontactError as exc:
            self.fail("failed", str(exc))
            raise
        except Exception as exc:
            self.fail("failed", f"internal error: {type(exc).__name__}: {exc}")
            raise
        finally:
            if self.figures is not None:
                self.figures.close()
            if self.bar is not None:
                self.bar.close()
            if self.writer is not None:
                self.writer.close()
