"""Per-step history CSV: one row per completed step, flushed and fsynced as it is written."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

__all__ = ["HISTORY_HEADER", "HistoryWriter", "format_row"]

HISTORY_HEADER = (
    "step", "time", "contact_nodes", "force_x", "force_y", "force_z",
    "max_penetration", "contact_area", "solve_seconds",
)


def format_row(values: Sequence[float | int]) -> str:
    """Format one row; floats with ``repr`` precision so a resumed run compares bitwise."""
    return ",".join(str(v) if isinstance(v, int) else repr(float(v)) for v in values)


class HistoryWriter:
    """Append rows to ``path``; each row is on disk (fsync) before :meth:`append` returns.

    Args:
        path: The CSV file.
        header: Column names.
        keep_rows: With an existing file (a resumed run), keep its first ``keep_rows`` data
            rows and drop any later ones; ``None`` starts a new file.
    """

    def __init__(self, path: str | Path, header: Sequence[str] = HISTORY_HEADER,
                 keep_rows: int | None = None):
        self.path = Path(path)
        self.header = tuple(header)
        if keep_rows is None or not self.path.exists():
            text = ",".join(self.header) + "\n"
        else:
            lines = self.path.read_text(encoding="utf-8").splitlines()
            text = "\n".join(lines[: 1 + keep_rows]) + "\n"
        from tetcontact.io.atomic import atomic_write_text

        atomic_write_text(self.path, text)
        self._f = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - kept open for the run

    def append(self, values: Sequence[float | int]) -> None:
        if len(values) != len(self.header):
            raise ValueError(f"history row has {len(values)} values, header {len(self.header)}")
        self._f.write(format_row(values) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()
