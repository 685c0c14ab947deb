"""Read a run's output folder back into Python: history, VTU series, target, summary.

``results.pvd`` is a ParaView collection that meshio does not read; this module parses it
(XML) and opens each listed VTU with meshio on demand.
"""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.errors import InputError
from tetcontact.io.history import HISTORY_HEADER

__all__ = ["Results", "read_results", "read_vtu", "read_pvtu"]


@dataclass(frozen=True)
class Results:
    """A run's results (see :func:`read_results`).

    Attributes:
        out: The output folder.
        history: One entry per completed step: a NumPy structured array with the fields
            of ``history.csv`` (``step``, ``contact_nodes`` int64, the others float64; ``time`` [s],
            ``force_x`` [N], ``max_penetration`` [m], ``contact_area`` [m^2], ...).
        times: Times [s] of the source VTUs listed in ``results.pvd`` ``shape=(t,)``.
        files: The source VTU paths, in the order of ``times``.
        target_file: ``target.vtu`` (the rigid target), or None when absent.
        summary: ``summary.json`` as a dict (empty when absent).
        bodies: Every body's VTU files by body name, in time order (a two-body mortar
            run: both deformable bodies' series; a rigid body: its one file).
    """

    out: Path
    history: np.ndarray
    times: np.ndarray
    files: tuple[Path, ...]
    target_file: Path | None
    summary: dict[str, Any]
    bodies: dict[str, tuple[Path, ...]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.files)

    def mesh(self, i: int):
        """The ``i``-th source VTU as a :class:`meshio.Mesh` (points [m], cells, point
        data ``displacement``, ``contact``, ``contact_force``, ``contact_pressure``,
        ``gap``; cell data ``von_mises``).

        Raises:
            InputError: the file is missing or not a readable VTU (naming it).
        """
        return read_vtu(self.files[i])

    def arrays(self, i: int) -> dict[str, np.ndarray]:
        """The ``i``-th source VTU as plain arrays: ``points`` ``(n, 3)``, ``cells``
        ``(m, 4|10)`` (VTK node order), every point-data array by name and every cell-data
        array by name (cell data of the single tetra block)."""
        m = self.mesh(i)
        out = {"points": np.asarray(m.points), "cells": np.asarray(m.cells[0].data)}
        out.update({k: np.asarray(v) for k, v in m.point_data.items()})
        out.update({k: np.asarray(v[0]) for k, v in m.cell_data.items()})
        return out

    def target(self):
        """The rigid target as a :class:`meshio.Mesh` (None when absent)."""
        return read_vtu(self.target_file) if self.target_file is not None else None


def read_vtu(path: str | Path):
    """One VTU as a :class:`meshio.Mesh`.

    meshio's generic ``meshio.read`` prints and calls ``sys.exit`` on an unreadable file;
    its VTU reader raises, which is turned into one line here.

    Raises:
        InputError: missing or unreadable file, naming it.
    """
    import meshio.vtu

    path = Path(path)
    if not path.is_file():
        raise InputError(f"VTU file not found ({path})")
    if path.suffix == ".pvtu":
        return read_pvtu(path)
    try:
        return meshio.vtu.read(str(path))
    except Exception as exc:  # noqa: BLE001 - meshio raises many kinds on damaged files
        what = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"not a readable VTU file: {what} ({path})") from None


def read_pvtu(path: str | Path):
    """A distributed run's ``.pvtu`` (per-rank VTU pieces) as one :class:`meshio.Mesh`
    in the whole mesh's numbering: each piece carries ``node_id`` and ``cell_id`` (its
    nodes' and cells' indices in the whole mesh), by which the pieces are put back
    together; those two arrays are not in the result. The pieces' shared nodes hold the
    same values (every rank writes the same state).

    Raises:
        InputError: the file or a piece is missing or unreadable, or a piece lacks the ids.
    """
    import xml.etree.ElementTree as ET

    import meshio

    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InputError(f"not a readable PVTU file: {exc} ({path})") from None
    sources = [p.get("Source") for p in root.iter("Piece")]
    if not sources or any(s is None for s in sources):
        raise InputError(f"a PVTU file without pieces ({path})")
    pieces = [read_vtu(path.parent / s) for s in sources]
    for s, m in zip(sources, pieces, strict=True):
        if "node_id" not in m.point_data or "cell_id" not in m.cell_data:
            raise InputError(f"the VTU piece {s} has no node_id / cell_id ({path})")
    n = 1 + max(int(m.point_data["node_id"].max()) for m in pieces)
    mc = 1 + max(int(m.cell_data["cell_id"][0].max()) for m in pieces)
    first = pieces[0]
    points = np.zeros((n, 3))
    cells = np.zeros((mc, first.cells[0].data.shape[1]), dtype=np.int64)
    pdata = {k: np.zeros((n, *np.asarray(v).shape[1:]), dtype=np.asarray(v).dtype)
             for k, v in first.point_data.items() if k != "node_id"}
    cdata = {k: np.zeros((mc, *np.asarray(v[0]).shape[1:]), dtype=np.asarray(v[0]).dtype)
             for k, v in first.cell_data.items() if k != "cell_id"}
    for m in pieces:
        nid = np.asarray(m.point_data["node_id"], dtype=np.int64)
        cid = np.asarray(m.cell_data["cell_id"][0], dtype=np.int64)
        points[nid] = m.points
        cells[cid] = nid[m.cells[0].data]
        for k in pdata:
            pdata[k][nid] = m.point_data[k]
        for k in cdata:
            cdata[k][cid] = m.cell_data[k][0]
    return meshio.Mesh(points, [(first.cells[0].type, cells)], point_data=pdata,
                       cell_data={k: [v] for k, v in cdata.items()})


_PAIR_COLUMNS = ("contact_nodes", "force_x", "force_y", "force_z", "max_penetration",
                 "contact_area")


def _pair_header(header: list[str]) -> tuple[str, ...] | None:
    """A two-body run's header (``step,time,PAIR_contact_nodes,...,PAIR_tensile_ratio,
    residual_ratio,solve_seconds``, the pair's columns as
    ``stepping.run_mortar.history_header``), else None."""
    n = len(_PAIR_COLUMNS)
    if len(header) != n + 5 or header[:2] != ["step", "time"]:
        return None
    pair = header[2].removesuffix("_" + _PAIR_COLUMNS[0])
    if not pair or header[2:] != [*(f"{pair}_{c}" for c in _PAIR_COLUMNS),
                                  f"{pair}_tensile_ratio", "residual_ratio", "solve_seconds"]:
        return None
    return tuple(header)


def _read_history(path: Path) -> np.ndarray:
    names = HISTORY_HEADER
    if not path.is_file():
        return np.zeros(0, dtype=[(n, np.int64 if n in ("step", "contact_nodes")
                                   else np.float64) for n in names])
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if rows and rows[0] != list(names) and _pair_header(rows[0]):
        names = _pair_header(rows[0])
    ints = tuple(n for n in names if n == "step" or n.endswith("contact_nodes"))
    dtype = [(n, np.int64 if n in ints else np.float64) for n in names]
    if not rows or rows[0] != list(names):
        raise InputError(f"history.csv does not have the header {','.join(names)} ({path})")
    data = []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(names):  # a row cut by a hard kill: not a completed step
            continue
        try:
            data.append(tuple(int(float(v)) if n in ints else float(v)
                              for n, v in zip(names, r, strict=True)))
        except ValueError:
            raise InputError(f"history.csv line {i} is not numbers ({path})") from None
    return np.array(data, dtype=dtype)


def _rigid_file(path: Path) -> str:
    """The rigid body's VTU as results.pvd lists it (a part other than 0 whose file is
    the same at every time; ``target.vtu`` by default)."""
    files: dict[str, set[str]] = {}
    for d in ET.parse(path).getroot().iter("DataSet"):
        if d.get("part", "0") != "0" and d.get("file"):
            files.setdefault(str(d.get("part")), set()).add(str(d.get("file")))
    return next((f.pop() for f in files.values() if len(f) == 1), "target.vtu")


def _body_files(path: Path, out: Path) -> dict[str, tuple[Path, ...]]:
    """Every body's files by the names results.pvd gives them, in time order."""
    by: dict[str, list[Path]] = {}
    for d in ET.parse(path).getroot().iter("DataSet"):
        name, f = d.get("name"), d.get("file")
        if name and f and (out / f) not in by.setdefault(name, []):
            by[name].append(out / f)
    return {k: tuple(v) for k, v in by.items()}


def _read_pvd(path: Path) -> list[tuple[float, str]]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"results.pvd is not valid XML: {exc} ({path})") from None
    series = []
    for d in root.iter("DataSet"):
        if d.get("part", "0") != "0":  # other bodies (the target), listed at every time
            continue
        try:
            series.append((float(d.get("timestep", "nan")), str(d.get("file"))))
        except ValueError:
            raise InputError(f"results.pvd has a non-numeric timestep {d.get('timestep')!r} "
                             f"({path})") from None
    return series


def read_results(out: str | Path) -> Results:
    """Open the output folder ``out`` of ``tetcontact run``.

    Example::

        res = tetcontact.read_results("results/two_balls")
        res.history["force_x"]          # (steps,) [N]
        last = res.arrays(-1)           # the last VTU: points, von_mises, gap, ...

    Raises:
        InputError: ``out`` is not a folder or has no ``results.pvd``, or a file is
            damaged (naming it).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"not a folder: give the output folder of a run, not one of its "
                         f"files ({out})")
    if not out.is_dir():
        raise InputError(f"results folder not found ({out})")
    pvd = out / "results.pvd"
    if not pvd.is_file():
        raise InputError(f"no results.pvd: not the output folder of a run ({out})")
    series = _read_pvd(pvd)
    summary: dict[str, Any] = {}
    if (out / "summary.json").is_file():
        try:
            summary = json.loads((out / "summary.json").read_text())
        except ValueError:
            raise InputError(f"summary.json is not valid JSON ({out / 'summary.json'})") from None
    target = out / _rigid_file(pvd)
    return Results(
        out=out,
        history=_read_history(out / "history.csv"),
        times=np.array([t for t, _ in series], dtype=float),
        files=tuple(out / name for _, name in series),
        target_file=target if target.is_file() else None,
        summary=summary,
        bodies=_body_files(pvd, out),
    )
