"""Per-step history CSV: one row per completed step, flushed and fsynced as it is written."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from pathlib import Path

__all__ = ["CERTIFICATE_COLUMNS", "HISTORY_HEADER", "PAIR_COLUMNS", "PAIR_FRICTION_COLUMNS",
           "RUN_COLUMNS", "TARGET_PAIR_COLUMNS", "HistoryWriter", "format_row",
           "header_before_pair_columns", "pair_column", "pair_name", "target_pair_header"]

#: The step certificate's columns (``stepping/certificate.py``; docs/scenario.md):
#: contact_penetration [m], tensile_ratio [-], cone_violation [-], stick_slip [m],
#: residual_ratio [-].
CERTIFICATE_COLUMNS = ("contact_penetration", "tensile_ratio", "cone_violation",
                       "stick_slip", "residual_ratio")

HISTORY_HEADER = (
    "step", "time", "contact_nodes", "force_x", "force_y", "force_z",
    "max_penetration", "contact_area", *CERTIFICATE_COLUMNS, "solve_seconds",
)

#: The run's columns, after every pair's (a ``[[bodies]]`` run): the global equilibrium
#: (``residual_ratio``, the certificate's, of the whole system) and the solve time [s].
RUN_COLUMNS = ("residual_ratio", "solve_seconds")

#: A node-to-surface pair's columns: every column of :data:`HISTORY_HEADER` but ``step``,
#: ``time`` and :data:`RUN_COLUMNS` (a ``[[bodies]]`` run writes them ``PAIR_`` prefixed,
#: :func:`target_pair_header`; the [source]/[target] form without a prefix).
TARGET_PAIR_COLUMNS = HISTORY_HEADER[2:-len(RUN_COLUMNS)]
assert HISTORY_HEADER[-len(RUN_COLUMNS):] == RUN_COLUMNS  # noqa: S101 - the split above

#: A mortar run's columns of each pair, ``PAIR_`` prefixed (``stepping/mortar_problem.py``
#: writes them, ``io/read_results.py`` reads them; docs/scenario.md).
PAIR_COLUMNS = ("contact_nodes", "force_x", "force_y", "force_z", "max_penetration",
                "contact_area", "tensile_ratio")

#: A frictional mortar pair's further columns, after every pair's own, ``PAIR_`` prefixed
#: (``stepping/mortar_friction.py``).
PAIR_FRICTION_COLUMNS = ("stick_nodes", "slip_nodes", "normal_force", "tangential_force",
                         "cone_violation", "stick_slip")


def pair_name(bodies: Sequence[str]) -> str:
    """A contact pair's name in history.csv and summary.json: its two body names joined by
    ``-`` in the order written in ``[[contact]].pair``, e.g. ``"part-mould"``."""
    return "-".join(bodies)


def pair_column(pair: str, column: str) -> str:
    """The history column ``column`` of the pair named ``pair`` (:func:`pair_name`):
    ``PAIR_column``, e.g. ``"part-mould_force_z"``; every pair column of a ``[[bodies]]``
    run (mortar or node to surface, heat flows) is named by this rule."""
    return f"{pair}_{column}"


def target_pair_header(pair: str) -> tuple[str, ...]:
    """history.csv's columns of a ``[[bodies]]`` node-to-surface run of the pair ``pair``
    (before the rigid body's and the heat columns): ``step, time``, the pair's
    :data:`TARGET_PAIR_COLUMNS` (:func:`pair_column`), :data:`RUN_COLUMNS`; the order of
    :data:`HISTORY_HEADER`, which the [source]/[target] form keeps."""
    return ("step", "time", *(pair_column(pair, c) for c in TARGET_PAIR_COLUMNS),
            *RUN_COLUMNS)


def header_before_pair_columns(header: Sequence[str]) -> tuple[str, ...] | None:
    """The header a [[bodies]] node-to-surface run wrote before its pair's columns were
    named ``PAIR_...``: ``header`` (a :func:`target_pair_header`, then the rigid body's
    and any heat columns) with :data:`HISTORY_HEADER` in place of the pair's header; the
    same columns in the same order. None when ``header`` is not such a header."""
    header = tuple(header)
    n = len(HISTORY_HEADER)
    pair = header[2].removesuffix("_" + TARGET_PAIR_COLUMNS[0]) if n <= len(header) else ""
    if not pair or pair == header[2] or header[:n] != target_pair_header(pair):
        return None
    return HISTORY_HEADER + header[n:]


def format_row(values: Sequence[float | int]) -> str:
    """Format one row; floats with ``repr`` precision so a resumed run compares bitwise."""
    return ",".join(str(v) if isinstance(v, int) else repr(float(v)) for v in values)


class HistoryWriter:
    """Append rows to ``path``; each row is on disk (fsync) before :meth:`append` returns.

    The file is first written atomically with the header and ``rows`` (the rows already
    completed, when a run is resumed), then opened for appending. A row is written with
    one ``write`` call of a complete line, so after a hard kill the file ends with a
    complete line. :meth:`sha256` is the digest of the file's bytes so far (kept as rows
    are appended, so it costs nothing per step), which the saved state records.

    Args:
        path: The CSV file.
        header: Column names.
        rows: Rows to start with (a resumed run's completed steps); ``()`` for a new run.
    """

    def __init__(self, path: str | Path, header: Sequence[str] = HISTORY_HEADER,
                 rows: Sequence[Sequence[float | int]] = ()):
        self.path = Path(path)
        self.header = tuple(header)
        for r in rows:
            self._check(r)
        text = "".join(line + "\n" for line in [",".join(self.header),
                                                 *(format_row(r) for r in rows)])
        from tetcontact.io.atomic import atomic_write_text

        atomic_write_text(self.path, text)
        self._digest = hashlib.sha256(text.encode("utf-8"))
        self._f = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - kept open for the run

    def _check(self, values: Sequence[float | int]) -> None:
        if len(values) != len(self.header):
            raise ValueError(f"history row has {len(values)} values, header {len(self.header)}")

    def append(self, values: Sequence[float | int]) -> None:
        self._check(values)
        line = format_row(values) + "\n"
        self._f.write(line)
        self._f.flush()
        os.fsync(self._f.fileno())
        self._digest.update(line.encode("utf-8"))

    def sha256(self) -> str:
        """SHA-256 (hex) of the file's bytes: the header and every row appended so far."""
        return self._digest.hexdigest()

    def close(self) -> None:
        self._f.close()
