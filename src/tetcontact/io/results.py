"""The output folder of a run: VTU series, PVD, history CSV, summary, state for resume.

Contract (later checks read these exact names)::

    OUT/history.csv        one row per completed step (HISTORY_HEADER)
    OUT/source_NNNN.vtu    step N (0000: initial state)
    OUT/target.vtu         the rigid target
    OUT/results.pvd        the source series with times
    OUT/summary.json       counts, steps, sub-steps, timings, final force, status
    OUT/figures/           state_tTTT.png, section_tTTT.png, force.png
    OUT/.state/            last completed step's state (resume)

Every file is written to a temporary name and renamed, so whatever stops the process,
each file in OUT is complete.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.io.atomic import atomic_write, atomic_write_text
from tetcontact.io.history import HISTORY_HEADER, HistoryWriter
from tetcontact.io.pvd import write_pvd
from tetcontact.io.vtu import write_vtu

__all__ = ["ResultWriter", "snapshot_label", "source_vtu_name"]


def source_vtu_name(step: int) -> str:
    return f"source_{step:04d}.vtu"


def snapshot_label(t: float) -> str:
    """``t005`` for 5 s, ``t002.5`` for 2.5 s (three integer digits, decimals kept)."""
    if abs(t - round(t)) < 1e-9:
        return f"t{int(round(t)):03d}"
    whole = int(t)
    frac = f"{t - whole:.6f}".rstrip("0")[1:]  # ".5"
    return f"t{whole:03d}{frac}"


class ResultWriter:
    """Writes a run's outputs into ``out`` as steps complete.

    Args:
        out: Output folder (created by the caller).
        cells: Source cells (m, 4|10).
        resume_rows: When resuming, the number of completed steps kept in history.csv.
    """

    def __init__(self, out: Path, cells: np.ndarray, resume_rows: int | None = None):
        self.out = Path(out)
        self.cells = cells
        self.figures = self.out / "figures"
        self.figures.mkdir(parents=True, exist_ok=True)
        self.state_dir = self.out / ".state"
        self.state_dir.mkdir(exist_ok=True)
        self.history = HistoryWriter(self.out / "history.csv", HISTORY_HEADER,
                                     keep_rows=resume_rows)
        self.series: list[tuple[float, str]] = []

    def write_target(self, points: np.ndarray, cells: np.ndarray) -> None:
        write_vtu(self.out / "target.vtu", points, cells)

    def write_source(self, step: int, time: float, points: np.ndarray,
                     point_data: dict[str, np.ndarray], cell_data: dict[str, np.ndarray]
                     ) -> None:
        """Write step ``step``'s VTU and list it in results.pvd."""
        name = source_vtu_name(step)
        write_vtu(self.out / name, points, self.cells, point_data, cell_data)
        self.series = [e for e in self.series if e[1] != name] + [(time, name)]
        write_pvd(self.out / "results.pvd", self.series)

    def append_history(self, row: list[float | int]) -> None:
        self.history.append(row)

    def write_summary(self, summary: dict[str, Any]) -> None:
        atomic_write_text(self.out / "summary.json", json.dumps(summary, indent=2) + "\n")

    def save_state(self, state: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        """Save the state after a completed step (npz + json, each renamed into place)."""
        def _w(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                np.savez(f, **state)

        atomic_write(self.state_dir / "state.npz", _w)
        atomic_write_text(self.state_dir / "state.json", json.dumps(meta, indent=2) + "\n")

    def close(self) -> None:
        self.history.close()
