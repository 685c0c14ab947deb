"""The output folder of a run: VTU series, PVD, history CSV, summary, state for resume.

Contract (later checks read these exact names)::

    OUT/history.csv        one row per completed step (HISTORY_HEADER)
    OUT/source_NNNN.vtu    step N (0000: initial state)
    OUT/source_NNNN.pvtu   step N of a distributed run (0000 too): ties the pieces together
    OUT/source_NNNN_pR.vtu rank R's piece of step N (its own elements, node_id, cell_id)
    OUT/target.vtu         the rigid target
    OUT/results.pvd        the source series with times, and target.vtu at every time

(in the [[bodies]] form, NAME_NNNN.vtu and NAME.vtu by the bodies' names)
    OUT/summary.json       counts, steps, sub-steps, timings, final force, status
    OUT/figures/           state_tTTT.png, section_tTTT.png, force.png
    OUT/.state/state.npz   last completed step's state and run metadata (resume)
    OUT/.state/manifest.txt every file the run wrote (io/manifest.py)

The state is small and of constant size: history.csv and results.pvd are the records of
the rows and of the VTU series; the state holds their digests (SHA-256 of the bytes of
history.csv up to the saved step, of the saved series), and :func:`load_records` reads
them back on resume and checks them against those digests.

Every file is written to a temporary name and renamed (``history.csv`` is appended one
complete line at a time, with fsync), so whatever stops the process, each file in OUT is
complete. A step is committed in this order: its VTU, its history row, the PVD listing
it, the state. So the PVD lists only complete VTUs, and after a hard kill history.csv
may be at most one row ahead of the saved state (a resume drops that row and redoes
the step).
"""

from __future__ import annotations

import hashlib
import json
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.errors import RunFailure
from tetcontact.io.atomic import atomic_write, atomic_write_text
from tetcontact.io.history import HISTORY_HEADER, HistoryWriter
from tetcontact.io.manifest import Manifest
from tetcontact.io.pvd import write_pvd
from tetcontact.io.vtu import array_layout, piece_vtu_name, write_pvtu, write_vtu

__all__ = ["ResultWriter", "PieceWriter", "snapshot_label", "source_vtu_name",
           "source_pvtu_name", "pvtu_pieces", "rigid_vtu_name", "load_state",
           "STATE_FILE",
           "RecordError", "load_records", "same_step_files", "series_sha256", "file_sha256"]

STATE_FILE = Path(".state") / "state.npz"
_META_KEY = "__meta__"


def source_vtu_name(step: int, body: str = "source") -> str:
    """``BODY_NNNN.vtu``: a deformable body's VTU of step ``step`` (``source_NNNN.vtu`` in
    the [source]/[target] form)."""
    return f"{body}_{step:04d}.vtu"


def source_pvtu_name(step: int, body: str = "source") -> str:
    """``BODY_NNNN.pvtu``: a distributed run's step ``step`` (its pieces
    ``BODY_NNNN_pR.vtu``, ``io.vtu.piece_vtu_name``)."""
    return f"{body}_{step:04d}.pvtu"


def pvtu_pieces(path: Path) -> list[str]:
    """The piece files a ``.pvtu`` lists (relative to its folder); [] when unreadable."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return []
    return [str(p.get("Source")) for p in root.iter("Piece")]


def rigid_vtu_name(body: str = "target") -> str:
    """``BODY.vtu``: a rigid body's VTU (``target.vtu`` in the [source]/[target] form)."""
    return f"{body}.vtu"


def _step_of(name: str, body: str = "source") -> int:
    """Step number of ``BODY_NNNN.vtu``, ``BODY_NNNN.pvtu`` or a piece ``BODY_NNNN_pR.vtu``
    (-1 for other names)."""
    if not name.startswith(f"{body}_"):
        return -1
    n = name.removeprefix(f"{body}_").removesuffix(".vtu").removesuffix(".pvtu")
    head, _, rank = n.partition("_p")
    if rank:
        n = head if rank.isdigit() else ""
    return int(n) if n.isdigit() else -1


def same_step_files(name: str, first: str, others: Sequence[str]) -> list[str]:
    """The VTUs of the deformable bodies ``others`` of the step whose VTU of body
    ``first`` is ``name`` (the deformable bodies of a run write their VTUs at the same
    steps; in a distributed run all of them in pieces, ``.pvtu``, as the first)."""
    k = _step_of(name, first)
    of = source_pvtu_name if name.endswith(".pvtu") else source_vtu_name
    return [of(k, b) for b in others]


def snapshot_label(t: float) -> str:
    """``t005`` for 5 s, ``t002.5`` for 2.5 s (three integer digits, decimals kept)."""
    if abs(t - round(t)) < 1e-9:
        return f"t{int(round(t)):03d}"
    whole = int(t)
    frac = f"{t - whole:.6f}".rstrip("0")[1:]  # ".5"
    return f"t{whole:03d}{frac}"


def load_state(out: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read ``OUT/.state/state.npz``: the stepper's arrays and the run metadata.

    Raises:
        FileNotFoundError: no saved state.
        ValueError, OSError, KeyError: the file is unreadable (the caller reports it).
    """
    with np.load(Path(out) / STATE_FILE, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != _META_KEY}
        meta = json.loads(str(z[_META_KEY][()]))
    return arrays, meta


class RecordError(ValueError):
    """history.csv or results.pvd does not match the saved state (the message says how)."""


def series_sha256(series: Sequence[tuple[float, str]]) -> str:
    """Digest of a VTU series ``[(time [s], file name), ...]`` (times exact, by repr)."""
    return hashlib.sha256(json.dumps([[float(t), str(n)] for t, n in series]).encode()
                          ).hexdigest()


def file_sha256(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _parse_value(token: str) -> int | float:
    """A history value as :func:`format_row` wrote it: ``str(int)`` or ``repr(float)``."""
    try:
        return int(token)
    except ValueError:
        return float(token)


def _read_rows(out: Path, step: int, digest: str) -> list[list[int | float]]:
    path = out / "history.csv"
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        if step == 0:
            return []
        raise RecordError(f"history.csv is missing from {out}; the rows of steps 1 to {step} "
                          "cannot be rebuilt") from None
    except OSError as exc:  # e.g. a folder of that name
        raise RecordError(f"history.csv in {out} cannot be read: "
                          f"{exc.strerror or type(exc).__name__}") from None
    lines = data.split(b"\n")[:-1]  # complete lines only
    if len(lines) < step + 1:
        raise RecordError(f"history.csv in {out} has {max(len(lines) - 1, 0)} complete rows, "
                          f"the saved state {step}; it was truncated or edited")
    kept = b"".join(line + b"\n" for line in lines[:step + 1])
    if hashlib.sha256(kept).hexdigest() != digest:
        raise RecordError(f"history.csv in {out} differs from what the run wrote up to step "
                          f"{step}; it was edited or damaged")
    return [[_parse_value(v) for v in line.decode().split(",")] for line in lines[1:step + 1]]


def _read_pvd(path: Path) -> list[tuple[float, str]]:
    root = ET.parse(path).getroot()
    # part 0 is the source series; the other parts list the static bodies at every time
    return [(float(d.get("timestep", "nan")), str(d.get("file"))) for d in root.iter("DataSet")
            if d.get("part", "0") == "0"]


def load_records(out: Path, meta: dict[str, Any], body: str = "source"
                 ) -> tuple[list[list[int | float]], list[tuple[float, str]]]:
    """The history rows and the VTU series of the saved steps, read back from OUT.

    ``history.csv`` may hold one row more than the saved state (a hard kill between the
    row and the state): only the first ``meta["step"]`` rows are taken. The series is the
    first ``meta["series_len"]`` entries of results.pvd; when results.pvd is missing or
    does not match, it is rebuilt from the source VTUs on disk and the history's times,
    and taken only if that matches the saved digest.

    Args:
        out: The output folder.
        meta: The saved state's metadata (``step``, ``history_sha256``, ``series_len``,
            ``series_sha256``).
        body: The deformable body's name (its VTUs are ``BODY_NNNN.vtu``).

    Raises:
        RecordError: a record is missing, truncated or differs from the saved digests.
    """
    out = Path(out)
    step = int(meta["step"])
    rows = _read_rows(out, step, meta["history_sha256"])
    n, digest = int(meta["series_len"]), meta["series_sha256"]
    try:
        series = _read_pvd(out / "results.pvd")[:n]
    except (OSError, ET.ParseError, ValueError):
        series = []
    if len(series) == n and series_sha256(series) == digest:
        return rows, series
    times = {0: 0.0, **{int(r[0]): float(r[1]) for r in rows}}
    rebuilt = [(times[k], f) for k in range(step + 1)
               for f in (source_vtu_name(k, body), source_pvtu_name(k, body))
               if (out / f).is_file()]
    if series_sha256(rebuilt) == digest:
        return rows, rebuilt
    raise RecordError(f"results.pvd in {out} is missing, damaged or edited and cannot be "
                      "rebuilt from the VTU files on disk")


class PieceWriter:
    """One rank's piece of a distributed run's source VTUs (``BODY_NNNN_pR.vtu``).

    The cell data a rank writes are its own cells' only (``(m_r, ...)``, in the order of
    ``own``: a distributed stepper computes nothing per cell for the others); the point
    data are whole-mesh arrays ``(n, ...)`` from which the piece's nodes are taken.

    Args:
        rank, size: This rank and the rank count.
        cells: The whole mesh's cells ``(m, 4|10)``.
        own: This rank's cells ``(m_r,)`` (``solve.distributed.ElementShare.elements``).
        confirm: ``confirm(step, report)``, every rank after writing its piece: rank 0
            gets every rank's ``report`` back (a list by rank) once all are on disk
            (the rank protocol's checkpoint); the others get None.
    """

    def __init__(self, rank: int, size: int, cells: np.ndarray, own: np.ndarray,
                 confirm: Callable[[int, Any], list | None]) -> None:
        self.rank, self.size = int(rank), int(size)
        self.own = np.asarray(own, dtype=np.int64)
        self.nodes = np.unique(np.asarray(cells)[self.own])  # (k,) whole-mesh node ids
        # the piece's node numbers: int32 while they fit (half the bytes of a second copy
        # of the own cells; write_vtu writes Int64 from either)
        itype = np.int32 if self.nodes.size < 2**31 else np.int64
        self.local_cells = np.searchsorted(self.nodes, np.asarray(cells)[self.own]
                                           ).astype(itype)
        self.confirm = confirm

    def names(self, name: str) -> list[str]:
        """Every rank's piece of the ``.pvtu`` ``name``."""
        return [piece_vtu_name(name, r) for r in range(self.size)]

    def write(self, out: Path, step: int, name: str, points: np.ndarray,
              point_data: dict[str, np.ndarray], cell_data: dict[str, np.ndarray]
              ) -> list | None:
        """Write this rank's piece of step ``step``'s ``.pvtu`` ``name`` (atomically),
        then meet the other ranks (``confirm``); rank 0 gets every rank's
        ``(piece, bytes)``, the others None.

        Raises:
            ValueError: a cell array is not of this rank's ``m_r`` cells.
        """
        nodes, own = self.nodes, self.own
        for k, v in cell_data.items():
            if len(v) != own.size:
                raise ValueError(f"cell data {k!r} has {len(v)} rows, this rank's piece "
                                 f"{own.size} cells")
        piece = piece_vtu_name(name, self.rank)
        write_vtu(Path(out) / piece, np.asarray(points)[nodes], self.local_cells,
                  {**{k: np.asarray(v)[nodes] for k, v in point_data.items()},
                   "node_id": nodes},
                  {**cell_data, "cell_id": own})
        return self.confirm(step, (piece, (Path(out) / piece).stat().st_size))


class ResultWriter:
    """Writes a run's outputs into ``out`` as steps complete.

    Args:
        out: Output folder (created by the caller).
        bodies: The deformable bodies' cells ``(m, 4|10)`` by name, in the order of
            results.pvd's parts: each body's VTUs are ``NAME_NNNN.vtu``, written at the
            same steps (the first body's file names the step in ``series``).
        rows: When resuming, the history rows of the completed steps (history.csv is
            rewritten with exactly these).
        series: When resuming, the PVD entries ``(time, file of the first body)`` of the
            completed steps.
        rigid: The rigid bodies' names: each one's VTU is ``NAME.vtu``, listed at every
            time once written.
        header: history.csv's columns.
        pieces: A distributed run's ``PieceWriter`` of each body written in pieces, by
            name: their VTUs (step 0 included) are every rank's piece and a ``.pvtu``;
            the other bodies' (a moving rigid body) are written whole here (None: one
            VTU per body and step).
    """

    def __init__(self, out: Path, bodies: Mapping[str, np.ndarray],
                 rows: Sequence[Sequence[float]] = (), series: Sequence[tuple[float, str]] = (),
                 rigid: Sequence[str] = ("target",), header: Sequence[str] = HISTORY_HEADER,
                 pieces: Mapping[str, PieceWriter] | None = None):
        self.out = Path(out)
        self.cells = dict(bodies)
        self.source_name, *self.others = self.cells
        self.pieces = dict(pieces or {})
        self.rigid = tuple(rigid)
        self.header = tuple(header)
        self.figures = self.out / "figures"
        self.figures.mkdir(parents=True, exist_ok=True)
        self.state_dir = self.out / ".state"
        self.state_dir.mkdir(exist_ok=True)
        self.manifest = Manifest(self.out)
        self._own("history.csv")
        self.history = HistoryWriter(self.out / "history.csv", self.header, rows=rows)
        self.series: list[tuple[float, str]] = [(float(t), str(n)) for t, n in series]
        if series:
            self._write_pvd()

    def _own(self, rel: str) -> Path:
        """List ``rel`` in the manifest (before writing it); returns ``out / rel``."""
        self.manifest.add(rel)
        return self.out / rel

    def digests(self) -> dict[str, Any]:
        """What the saved state records of history.csv and results.pvd (constant size)."""
        return {"history_sha256": self.history.sha256(), "series_len": len(self.series),
                "series_sha256": series_sha256(self.series)}

    def _step_of_any(self, rel: str) -> int:
        return max(_step_of(rel, b) for b in self.cells)

    def remove_steps_after(self, step: int) -> None:
        """Delete the bodies' VTUs of steps after ``step`` (written by a step that did not
        complete), so that the folder holds exactly the completed steps. Only files the
        manifest lists are deleted."""
        for rel in sorted(self.manifest.names):
            if self._step_of_any(rel) > step:
                (self.out / rel).unlink(missing_ok=True)

    def roll_back_to(self, step: int, rows: Sequence[Sequence[float]]) -> None:
        """Make OUT hold exactly steps 0..``step`` after a step failed part-way through its
        commit: its VTUs removed, the PVD and history.csv rewritten without it.

        Args:
            step: The last completed step.
            rows: History rows of steps 1..``step``.
        """
        self.remove_steps_after(step)
        series = [e for e in self.series if _step_of(e[1], self.source_name) <= step]
        if series != self.series:
            self.series = series
            self._write_pvd()
        self.history.close()
        self.history = HistoryWriter(self.out / "history.csv", self.header, rows=rows)

    def write_rigid(self, body: str, points: np.ndarray, cells: np.ndarray) -> str:
        """Write the rigid body ``body``'s VTU (its mesh, no data); returns its name."""
        name = rigid_vtu_name(body)
        write_vtu(self._own(name), points, cells)
        return name

    def in_pieces(self, body: str) -> bool:
        """Whether ``body``'s VTUs are a distributed run's pieces and a ``.pvtu``."""
        return body in self.pieces

    def step_file(self, body: str, step: int) -> str:
        """The file of ``body``'s step ``step``: ``BODY_NNNN.pvtu`` (pieces) or ``.vtu``."""
        return (source_pvtu_name if self.in_pieces(body) else source_vtu_name)(step, body)

    def write_body_vtu(self, body: str, step: int, points: np.ndarray,
                       point_data: dict[str, np.ndarray], cell_data: dict[str, np.ndarray]
                       ) -> str:
        """Write deformable body ``body``'s VTU of step ``step`` (not yet listed in the
        PVD); returns its file name.

        With ``pieces`` of ``body`` (every step): this rank's piece (``cell_data``:
        this rank's cells only, ``PieceWriter``), then, once every rank's piece is on
        disk (``PieceWriter.write`` meets them), the ``.pvtu`` listing them; a piece that
        is not there raises ``RunFailure``."""
        if not self.in_pieces(body):
            name = source_vtu_name(step, body)
            write_vtu(self._own(name), points, self.cells[body], point_data, cell_data)
            return name
        name = source_pvtu_name(step, body)
        for piece in self.pieces[body].names(name):  # listed before any rank writes them
            self._own(piece)
        reports = self.pieces[body].write(self.out, step, name, points, point_data,
                                          cell_data)
        missing = [p for p, size in reports if not (self.out / p).is_file()
                   or (self.out / p).stat().st_size != size]
        if missing:
            raise RunFailure(f"the VTU piece(s) {', '.join(missing)} of step {step} are not "
                             f"on disk in {self.out} (a rank wrote them elsewhere?)")
        self.write_pvtu_of(body, step, point_data, cell_data)
        return name

    def write_pvtu_of(self, body: str, step: int, point_data: dict[str, np.ndarray],
                      cell_data: dict[str, np.ndarray]) -> str:
        """Write the ``.pvtu`` of ``body``'s step ``step`` listing every rank's piece, with
        the layout of ``point_data`` and ``cell_data`` (the arrays of this rank's
        piece); alone (no piece written) on resume, to rewrite a lost step-0 ``.pvtu``.

        Raises:
            RunFailure: a piece it lists is not on disk."""
        name = source_pvtu_name(step, body)
        names = self.pieces[body].names(name)
        gone = [p for p in names if not (self.out / p).is_file()]
        if gone:
            raise RunFailure(f"the VTU piece(s) {', '.join(gone)} of step {step} are not on "
                             f"disk in {self.out}")
        layout = array_layout(point_data) + [("node_id", "Int64", 1)]
        cells_layout = array_layout(cell_data) + [("cell_id", "Int64", 1)]
        write_pvtu(self._own(name), names, layout, cells_layout)
        return name

    def list_in_pvd(self, time: float, name: str) -> None:
        """Add the step of the first body's file ``name`` (and the other bodies' files of
        that step) at ``time`` [s] to results.pvd (rewritten atomically)."""
        self.series = [e for e in self.series if e[1] != name] + [(float(time), name)]
        self._write_pvd()

    def _write_pvd(self) -> None:
        """results.pvd: every deformable body's series, and each rigid body (when
        written) at every time."""
        static = [(r, rigid_vtu_name(r)) for r in self.rigid
                  if (self.out / rigid_vtu_name(r)).is_file()]
        entries = [(t, [n, *(self.step_file(b, _step_of(n, self.source_name))
                             for b in self.others)]) for t, n in self.series]
        write_pvd(self._own("results.pvd"), entries, list(self.cells), static)

    def figure_path(self, name: str) -> Path:
        """``OUT/figures/name``, listed in the manifest now (for a figure another process
        writes, atomically)."""
        return self._own(f"figures/{name}")

    def write_figure(self, name: str, draw: Callable[[Path], None]) -> None:
        """``draw(tmp_path)`` saves a figure; it is renamed to ``figures/name``."""
        atomic_write(self._own(f"figures/{name}"), draw)

    def append_history(self, row: Sequence[float | int]) -> None:
        self.history.append(row)

    def write_summary(self, summary: dict[str, Any]) -> None:
        atomic_write_text(self._own("summary.json"), json.dumps(summary, indent=2) + "\n")

    def save_state(self, state: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        """Save the state after a completed step: arrays and metadata in one file, renamed
        into place (so they always belong to the same step)."""
        def _w(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                np.savez(f, **state, **{_META_KEY: np.array(json.dumps(meta))})

        atomic_write(self._own(STATE_FILE.as_posix()), _w)

    def close(self) -> None:
        self.history.close()
        self.manifest.close()
