"""The output folder of a run: VTU series, PVD, history CSV, summary, state for resume.

Contract (later checks read these exact names)::

    OUT/history.csv        one row per completed step (HISTORY_HEADER)
    OUT/source_NNNN.vtu    step N (0000: initial state)
    OUT/target.vtu         the rigid target
    OUT/results.pvd        the source series with times, and target.vtu at every time
    OUT/summary.json       counts, steps, sub-steps, timings, final force, status
    OUT/figures/           state_tTTT.png, section_tTTT.png, force.png
    OUT/.state/state.npz   last completed step's state and run metadata (resume)

Every file is written to a temporary name and renamed (``history.csv`` is appended one
complete line at a time, with fsync), so whatever stops the process, each file in OUT is
complete. A step is committed in this order: its VTU, its history row, the PVD listing
it, the state. So the PVD lists only complete VTUs, and after a hard kill history.csv
may be at most one row ahead of the saved state (a resume drops that row and redoes
the step).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.io.atomic import atomic_write, atomic_write_text
from tetcontact.io.history import HISTORY_HEADER, HistoryWriter
from tetcontact.io.pvd import write_pvd
from tetcontact.io.vtu import write_vtu

__all__ = ["ResultWriter", "snapshot_label", "source_vtu_name", "load_state", "STATE_FILE"]

STATE_FILE = Path(".state") / "state.npz"
_META_KEY = "__meta__"
# temporaries of atomic_write (".<stem>.<random><suffix>") that a hard kill can leave
_TEMPORARIES = (("", ".source_*.vtu"), ("", ".target.*.vtu"), ("", ".results.*.pvd"),
                ("", ".summary.*.json"), ("", ".history.*.csv"), (".state", ".state.*.npz"),
                ("figures", ".*.png"))


def source_vtu_name(step: int) -> str:
    return f"source_{step:04d}.vtu"


def _step_of(name: str) -> int:
    """Step number of ``source_NNNN.vtu`` (-1 for other names)."""
    n = name.removeprefix("source_").removesuffix(".vtu")
    return int(n) if n.isdigit() else -1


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


class ResultWriter:
    """Writes a run's outputs into ``out`` as steps complete.

    Args:
        out: Output folder (created by the caller).
        cells: Source cells (m, 4|10).
        rows: When resuming, the history rows of the completed steps (history.csv is
            rewritten with exactly these).
        series: When resuming, the PVD entries ``(time, file)`` of the completed steps.
    """

    def __init__(self, out: Path, cells: np.ndarray, rows: Sequence[Sequence[float]] = (),
                 series: Sequence[tuple[float, str]] = ()):
        self.out = Path(out)
        self.cells = cells
        self.figures = self.out / "figures"
        self.figures.mkdir(parents=True, exist_ok=True)
        self.state_dir = self.out / ".state"
        self.state_dir.mkdir(exist_ok=True)
        for folder, pattern in _TEMPORARIES:  # left by a killed run
            for leftover in (self.out / folder).glob(pattern):
                leftover.unlink(missing_ok=True)
        self.history = HistoryWriter(self.out / "history.csv", HISTORY_HEADER, rows=rows)
        self.series: list[tuple[float, str]] = [(float(t), str(n)) for t, n in series]
        if series:
            self._write_pvd()

    def remove_steps_after(self, step: int) -> None:
        """Delete source VTUs of steps after ``step`` (written by a step that did not
        complete), so that the folder holds exactly the completed steps."""
        for f in self.out.glob("source_*.vtu"):
            if _step_of(f.name) > step:
                f.unlink(missing_ok=True)

    def roll_back_to(self, step: int, rows: Sequence[Sequence[float]]) -> None:
        """Make OUT hold exactly steps 0..``step`` after a step failed part-way through its
        commit: its VTU removed, the PVD and history.csv rewritten without it.

        Args:
            step: The last completed step.
            rows: History rows of steps 1..``step``.
        """
        self.remove_steps_after(step)
        series = [e for e in self.series if _step_of(e[1]) <= step]
        if series != self.series:
            self.series = series
            self._write_pvd()
        self.history.close()
        self.history = HistoryWriter(self.out / "history.csv", HISTORY_HEADER, rows=rows)

    def write_target(self, points: np.ndarray, cells: np.ndarray) -> None:
        write_vtu(self.out / "target.vtu", points, cells)

    def write_source_vtu(self, step: int, points: np.ndarray,
                         point_data: dict[str, np.ndarray], cell_data: dict[str, np.ndarray]
                         ) -> str:
        """Write step ``step``'s VTU (not yet listed in the PVD); returns its file name."""
        name = source_vtu_name(step)
        write_vtu(self.out / name, points, self.cells, point_data, cell_data)
        return name

    def list_in_pvd(self, time: float, name: str) -> None:
        """Add ``name`` at ``time`` [s] to results.pvd (rewritten atomically)."""
        self.series = [e for e in self.series if e[1] != name] + [(float(time), name)]
        self._write_pvd()

    def _write_pvd(self) -> None:
        """results.pvd: the source series, and the target (when written) at every time."""
        static = [("target", "target.vtu")] if (self.out / "target.vtu").is_file() else []
        write_pvd(self.out / "results.pvd", self.series, static)

    def write_source(self, step: int, time: float, points: np.ndarray,
                     point_data: dict[str, np.ndarray], cell_data: dict[str, np.ndarray]
                     ) -> None:
        """Write step ``step``'s VTU and list it in results.pvd."""
        self.list_in_pvd(time, self.write_source_vtu(step, points, point_data, cell_data))

    def write_figure(self, name: str, draw: Callable[[Path], None]) -> None:
        """``draw(tmp_path)`` saves a figure; it is renamed to ``figures/name``."""
        atomic_write(self.figures / name, draw)

    def append_history(self, row: list[float | int]) -> None:
        self.history.append(row)

    def write_summary(self, summary: dict[str, Any]) -> None:
        atomic_write_text(self.out / "summary.json", json.dumps(summary, indent=2) + "\n")

    def save_state(self, state: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        """Save the state after a completed step: arrays and metadata in one file, renamed
        into place (so they always belong to the same step)."""
        def _w(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                np.savez(f, **state, **{_META_KEY: np.array(json.dumps(meta))})

        atomic_write(self.out / STATE_FILE, _w)

    def close(self) -> None:
        self.history.close()
