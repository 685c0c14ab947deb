"""A run session: the output folder's writer, the saved-state protocol, the summary and the
warnings of one run, behind open / commit(step) / complete / fail, for 1 ... N bodies.

The order in which a step is committed, the atomic writes and what a resume reads back
are those of docs/reliability.md; :mod:`tetcontact.stepping.run` is the loop that drives
a :class:`RunSession`. What differs between problems (the bodies written, their fields,
history.csv's columns, the records kept for summary.json) is the :class:`RunProblem`'s.
"""

from __future__ import annotations

import errno
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np

from tetcontact.errors import InputError, RunFailure, TetcontactError
from tetcontact.io.results import ResultWriter, file_sha256, rigid_vtu_name
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.stepping.base import STATE_FORMAT, Stepper
from tetcontact.stepping.common import Timers

__all__ = ["Interrupted", "RunProblem", "RunSession", "StepOutput", "note"]

Fields = tuple[dict[str, np.ndarray], dict[str, np.ndarray]]  # a VTU's point, cell data


class Interrupted(TetcontactError):
    """SIGINT or SIGTERM arrived; the run stopped after keeping every completed step."""

    exit_code = 130


def note(text: str) -> None:
    """One line on stderr about something the run did for the user (not an error)."""
    print(f"tetcontact: note: {text}", file=sys.stderr, flush=True)


class StepOutput(NamedTuple):
    """What a step leaves in OUT: its history row and, when its VTUs are written, each
    deformable body's point and cell data (``fields()``, computed only then)."""

    row: Sequence[int | float]
    fields: Callable[[], dict[str, Fields]]


class RunProblem(Protocol):
    """What a problem gives the run driver and its session (the bodies written, their
    fields, history.csv's columns and rows, the records a resume restores, summary.json).

    ``deformable``: each deformable body's mesh by name, in results.pvd's part order (each
    writes ``NAME_NNNN.vtu`` at the same steps; the VTU points are the reference
    coordinates); ``rigid``: each rigid body's mesh (``NAME.vtu``, written once).
    """

    stepper: Stepper
    deformable: dict[str, TetMesh]
    rigid: dict[str, TetMesh]
    header: tuple[str, ...]

    def mesh_fingerprints(self) -> dict[str, Any]:
        """The meshes as used (``resume.mesh_fingerprint``), saved for the resume check."""

    def rest_fields(self, body: str) -> Fields:
        """Body ``body``'s VTU data at step 0 (at rest)."""

    def row_of_record(self, values: list[int | float]) -> Sequence[int | float]:
        """A history row read back from history.csv."""

    def bind(self, warn: Callable[[str], None]) -> None:
        """The session's ``warn`` (a line in summary.json and on stderr)."""

    def set_run_info(self, resumed_from_step: int | None, threads: dict[str, Any] | None,
                     distribution: dict[str, Any] | None) -> None:
        """summary.json's ``resumed_from_step``, ``threads`` and ``distribution``."""

    def observe(self, res: Any) -> StepOutput:
        """A completed step: its records (kept for the summary and the state), its
        warnings and what it writes."""

    def records(self) -> dict[str, Any]:
        """The problem's records saved in the state's metadata (JSON)."""

    def load_records(self, meta: dict[str, Any]) -> None:
        """Restore :meth:`records` from a saved state's metadata."""

    def on_open(self, writer: ResultWriter, snapshots: dict[int, float]) -> None:
        """A new run has written step 0."""

    def on_commit(self, writer: ResultWriter, res: Any, snapshots: dict[int, float]
                  ) -> None:
        """Step ``res`` is being committed (its VTUs and row written)."""

    def complete(self, writer: ResultWriter, rows: list, snapshots: dict[int, float]
                 ) -> dict[str, Any] | None:
        """The end of the run: the figures (what summary.json lists) and last warnings."""

    def summary(self, status: str, message: str, committed: int, rows: list,
                warnings: list[str], timers: Timers, wall_seconds: float,
                figures: dict[str, Any] | None) -> dict[str, Any]:
        """summary.json after ``committed`` steps (``rows``: theirs; ``figures``: what
        :meth:`complete` drew, None before)."""

    def close(self) -> None:
        """Stop whatever the problem runs in the background (figures)."""


class RunSession:
    """The output side of one run: what is kept of every completed step.

    Args:
        out: The output folder (locked by the caller).
        problem: The run's bodies, fields and records (:class:`RunProblem`); its stepper's
            state is saved at every commit.
        meta: The saved state's fixed metadata (``scenario_sha256``, ``fingerprint``,
            ``meshes``); ``step``, the digests, timings and records are added per step.
        guard: The run's signal guard (``commit()`` is held while a step is written).
        timers: The run's timers (``output`` holds the writing).
        snapshots: ``{step: time [s]}`` of the snapshot figures.
        quiet: No progress bar (warnings are printed all the same).
        t_start: ``time.perf_counter()`` at the start of the run (``wall_seconds``).
    """

    def __init__(self, out: Path, problem: RunProblem, meta: dict[str, Any], guard,
                 timers: Timers, snapshots: dict[int, float], quiet: bool, t_start: float):
        self.out = out
        self.problem = problem
        self.stepper = problem.stepper
        self.meta = meta
        self.guard = guard
        self.timers = timers
        self.snapshots = snapshots
        self.quiet = quiet
        self.t_start = t_start
        self.rows: list = []
        self.warnings: list[str] = []
        self.figures: dict[str, Any] | None = None  # summary.json's, once drawn
        self.initial_sha256: dict[str, str] = {}
        self.series: list[tuple[float, str]] = []
        self.rewrite: list[str] = []  # step-0 files to rewrite on resume
        self.start = 0
        self.committed = 0
        self.writer: ResultWriter | None = None
        self.bar = None
        self.pieces = None  # a distributed run's io.results.PieceWriter (before open)
        self.last_summary: dict[str, Any] = {}
        problem.bind(self.warn)

    # ----------------------------------------------------------------- resume, open

    def resume(self, saved_meta: dict[str, Any]) -> None:
        """Continue from a saved state's records (the stepper has loaded its state)."""
        self.rows = [self.problem.row_of_record(list(r)) for r in saved_meta["rows"]]
        self.problem.load_records(saved_meta)
        self.initial_sha256 = dict(saved_meta["initial_sha256"])
        self.series = list(saved_meta["series"])
        self.rewrite = list(saved_meta["rewrite"])
        self.timers.seconds.update(saved_meta.get("timings", {}))
        # the warnings of the kept steps stay in the summary (a state saved before they
        # were kept has none: its run warns again where it did)
        self.warnings = list(saved_meta.get("warnings", []))
        self.start = self.committed = self.stepper.step

    def warn(self, message: str) -> None:
        """One line for the user: in summary.json and on stderr (quiet too: ``quiet``
        drops the progress bar, never a warning)."""
        self.warnings.append(message)
        if self.bar is not None:
            self.bar.write(f"tetcontact: {message}", file=sys.stderr)
        else:
            print(f"tetcontact: {message}", file=sys.stderr)

    def open(self, resumed: bool, name: str) -> None:
        """Open the writer; a new run writes step 0 (the rigid bodies, the deformable ones
        at rest, their PVD entry, the state, the summary), a resumed one rewrites the
        step-0 files that were deleted and checks them against the saved digests.

        Args:
            resumed: Whether :meth:`resume` was called.
            name: The scenario file name, for messages.
        """
        p = self.problem
        self.writer = ResultWriter(self.out, {b: m.cells for b, m in p.deformable.items()},
                                   rows=self.rows, series=self.series, rigid=list(p.rigid),
                                   header=p.header, pieces=self.pieces)
        writer = self.writer
        writer.remove_steps_after(self.start)
        with self.guard.commit(), self.timers.phase("output"):
            if resumed:
                self._rewrite_initial_files(name)
                return
            files = [*map(rigid_vtu_name, p.rigid),
                     *(writer.step_file(b, 0) for b in p.deformable)]
            for f in files:
                self._write_initial_file(f)
                self.initial_sha256[f] = file_sha256(self.out / f)
            writer.list_in_pvd(0.0, writer.step_file(writer.source_name, 0))
            p.on_open(writer, self.snapshots)
            self._save_state(0)
            self.write_summary("running")

    def _rewrite_initial_files(self, name: str) -> None:
        """Rewrite the deleted files of step 0 (the rigid bodies, the deformable ones at
        rest) on resume, and check that they are byte for byte the files the run wrote."""
        for f in self.rewrite:
            try:
                self._write_initial_file(f, alone=True)
            except RunFailure as exc:  # a lost piece: only its rank could rewrite it
                raise InputError(f"cannot resume: {exc}; start again with overwrite=True "
                                 f"({name})") from None
            if file_sha256(self.out / f) != self.initial_sha256[f]:
                (self.out / f).unlink(missing_ok=True)
                raise InputError(f"cannot resume: {f} was missing from {self.out} and "
                                 f"rewriting it did not give the file the run wrote; start "
                                 f"again with overwrite=True ({name})")
            note(f"{f} was missing from {self.out}; rewritten")

    def _write_initial_file(self, f: str, alone: bool = False) -> None:
        """Write a rigid body's VTU or a deformable body's step-0 VTU as step 0 writes it
        (not listed in the PVD). A distributed run's step 0 is every rank's piece and
        the ``.pvtu``; ``alone`` (resume: the other ranks do not write) only the
        ``.pvtu``, over the pieces on disk."""
        p, writer = self.problem, self.writer
        for body, mesh in p.rigid.items():
            if f == rigid_vtu_name(body):
                writer.write_rigid(body, mesh.points, mesh.cells)
                return
        for body, mesh in p.deformable.items():
            if f == writer.step_file(body, 0):
                if alone and writer.in_pieces(body):
                    writer.write_pvtu_of(body, 0, *p.rest_fields(body))
                else:
                    writer.write_body_vtu(body, 0, mesh.points, *p.rest_fields(body))
                return
        raise ValueError(f"{f} is not a file of step 0")  # a saved list of another run

    def show_progress(self, total: int) -> None:
        """The progress bar on stderr (none when quiet)."""
        if not self.quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=self.start, desc="steps", unit="step",
                            file=sys.stderr, dynamic_ncols=True)

    # ----------------------------------------------------------------- steps

    def commit(self, res: Any, write_vtu: bool) -> None:
        """Keep step ``res.step``: its VTUs (when ``write_vtu``), its history row, the PVD
        entry, its snapshot figures, the state, the summary, in this order, with signals
        held until all are written.

        Args:
            res: The completed step (the stepper's result).
            write_vtu: Whether this step's VTUs are written (``run.output_every``).
        """
        k, writer, p = res.step, self.writer, self.problem
        step = p.observe(res)
        with self.guard.commit(), self.timers.phase("output"):
            vtu = None
            if write_vtu:
                for body, fields in step.fields().items():
                    # the reference coordinates: displacement moves them (ParaView's Warp
                    # By Vector shows the deformed shape; docs/scenario.md, "Output files")
                    name = writer.write_body_vtu(body, k, p.deformable[body].points,
                                                 *fields)
                    vtu = vtu or name
            writer.append_history(step.row)
            self.rows.append(step.row)
            if vtu is not None:
                writer.list_in_pvd(res.time, vtu)
            p.on_commit(writer, res, self.snapshots)
            self._save_state(k)
            self.committed = k
            self.write_summary("running")

    def progress(self, res: Any) -> None:
        """Advance the progress bar by the step ``res`` (nothing when quiet)."""
        if self.bar is None:
            return
        if getattr(res, "substeps", 1) > 1:
            self.bar.write(f"step {res.step}: split into {res.substeps} sub-steps (step-size "
                           "rule: motion per step above the target's layer thickness or half "
                           "its thickness)")
        self.bar.set_postfix_str(f"t={res.time:g}s contact={res.contact_nodes} "
                                 f"|F|={np.linalg.norm(res.force):.4g}N")
        self.bar.update(1)

    def complete(self) -> None:
        """The end of a run: the problem's figures and last warnings, the summary with
        status done."""
        with self.guard.commit(), self.timers.phase("output"):
            self.figures = self.problem.complete(self.writer, self.rows, self.snapshots)
            self.write_summary("done")

    # ----------------------------------------------------------------- state, summary

    def _save_state(self, k: int) -> None:
        # constant size: history.csv and results.pvd are the records, checked on resume
        # against the digests saved here
        self.writer.save_state(self.stepper.state().to_arrays(), {
            "version": STATE_FORMAT, **self.meta, "initial_sha256": self.initial_sha256,
            "step": k, **self.writer.digests(), "timings": self.timers.as_dict(),
            "warnings": self.warnings, **self.problem.records()})

    def write_summary(self, status: str, message: str = "") -> dict[str, Any]:
        """Fill the summary from the records of steps 1..committed and write it."""
        s = self.problem.summary(status, message, self.committed, self.rows[:self.committed],
                                 self.warnings, self.timers,
                                 round(time.perf_counter() - self.t_start, 3), self.figures)
        self.last_summary = s
        if self.writer is not None:
            self.writer.write_summary(s)
        return s

    def fail(self, status: str, message: str) -> None:
        """After a failure: OUT back to exactly the committed steps, the summary with
        ``status``; best effort (the disk may be full), never hiding the error."""
        try:
            self.problem.close()  # the committed snapshots' figures, before the roll-back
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
            self.problem.close()
            if self.bar is not None:
                self.bar.close()
            if self.writer is not None:
                self.writer.close()
