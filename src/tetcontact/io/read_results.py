"""Read a run's output folder back into Python: history, VTU series, target, summary.

``results.pvd`` is a ParaView collection that meshio does not read; this module parses it
(XML) and opens each listed VTU with meshio on demand.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.errors import InputError
from tetcontact.io.history import (
    HISTORY_HEADER,
    PAIR_COLUMNS,
    PAIR_FRICTION_COLUMNS,
    header_before_pair_columns,
)

__all__ = ["Results", "BodyResults", "pairs_of", "read_results", "read_vtu", "read_pvtu"]


@dataclass(frozen=True)
class BodyResults:
    """One body's VTU series (see :func:`read_results`).

    The VTU points are the body's reference (initial) coordinates; a deformable body's
    ``displacement`` field moves them to the deformed positions (ParaView: Warp By Vector
    on ``displacement``).

    Attributes:
        name: The body's name (``source``, ``target`` in the [source]/[target] form).
        kind: ``"deformable"`` (a series ``NAME_NNNN.vtu``) or ``"rigid"`` (one file,
            ``NAME.vtu``, listed at every time; a moving rigid body: its series, which
            its history columns ``NAME_ux ...`` (one deformable body) or summary.json's
            ``bodies.NAME.kind`` (a mortar run) mark rigid).
        times: Times [s] of its VTUs ``shape=(t,)``.
        files: Its VTU paths (``.vtu`` or a distributed run's ``.pvtu``), in the order of
            ``times``.
    """

    name: str
    kind: str
    times: np.ndarray
    files: tuple[Path, ...]

    def __len__(self) -> int:
        return len(self.files)

    def mesh(self, i: int):
        """The ``i``-th VTU as a :class:`meshio.Mesh` (points: the reference coordinates
        [m]; cells; point data ``displacement`` [m], ``contact``, ``contact_force``,
        ``contact_pressure``, ``gap``; cell data ``von_mises``).

        Raises:
            InputError: the file is missing or not a readable VTU (naming it).
        """
        return read_vtu(self.files[i])

    def arrays(self, i: int) -> dict[str, np.ndarray]:
        """The ``i``-th VTU as plain arrays: ``points`` ``(n, 3)`` (reference coordinates
        [m]), ``deformed`` ``(n, 3)`` (``points + displacement`` [m]; ``points`` for a
        body without a displacement field, a rigid one), ``cells`` ``(m, 4|10)`` (VTK
        node order), every point-data array by name and every cell-data array by name
        (cell data of the single tetra block)."""
        m = self.mesh(i)
        points = np.asarray(m.points, dtype=np.float64)
        out = {"points": points, "cells": np.asarray(m.cells[0].data)}
        out.update({k: np.asarray(v) for k, v in m.point_data.items()})
        out.update({k: np.asarray(v[0]) for k, v in m.cell_data.items()})
        u = out.get("displacement")
        out["deformed"] = points + u if u is not None else points.copy()
        return out


@dataclass(frozen=True)
class Results:
    """A run's results (see :func:`read_results`).

    A run with one deformable body (the [source]/[target] form, or [[bodies]] with a rigid
    one) answers ``times``, ``files``, ``len``, ``mesh(i)`` and ``arrays(i)`` for that body
    and ``target()`` for the rigid one. A run of two deformable bodies (mortar) has no
    such one body: those raise ``InputError`` naming the bodies, and ``body(name)``
    chooses one.

    Attributes:
        out: The output folder.
        history: One entry per completed step: a NumPy structured array with the fields
            of ``history.csv`` (``step``, ``contact_nodes`` int64, the others float64; ``time`` [s],
            ``force_x`` [N], ``max_penetration`` [m], ``contact_area`` [m^2], ...; a
            [[bodies]] run: each pair's ``PAIR_contact_nodes`` int64, ``PAIR_force_x``
            ..., :attr:`pairs`; docs/scenario.md, "history.csv").
        target_file: The rigid body's VTU (``target.vtu``), or None when the run has no
            rigid body or its file is absent.
        summary: ``summary.json`` as a dict (empty when absent).
        bodies: Every body's :class:`BodyResults` by name, in the order of results.pvd.
    """

    out: Path
    history: np.ndarray
    target_file: Path | None
    summary: dict[str, Any]
    bodies: dict[str, BodyResults] = field(default_factory=dict)

    @property
    def pairs(self) -> tuple[str, ...]:
        """The contact pairs of a [[bodies]] run, as named in its history columns
        (``PAIR_force_z`` ...), in ``[[contact]]`` order; empty for the [source]/[target]
        form (its columns ``force_z`` ...)."""
        return pairs_of(self.history)

    def body(self, name: str) -> BodyResults:
        """The body ``name``'s series.

        Raises:
            InputError: no body of that name (the message lists the bodies).
        """
        if name not in self.bodies:
            raise InputError(f"no body {name!r} in this run; its bodies are "
                             f"{', '.join(self.bodies) or 'none'} ({self.out})")
        return self.bodies[name]

    def _deformable(self) -> BodyResults:
        """The run's one deformable body (InputError when it has two)."""
        found = [b for b in self.bodies.values() if b.kind == "deformable"]
        if len(found) != 1:
            names = _listed([b.name for b in found])
            first = found[0].name if found else "NAME"
            raise InputError(f"this run has {len(found)} deformable bodies ({names}): choose "
                             f"one, e.g. res.body({first!r}).arrays(-1) ({self.out})")
        return found[0]

    @property
    def times(self) -> np.ndarray:
        """Times [s] of the deformable body's VTUs ``shape=(t,)``."""
        return self._deformable().times

    @property
    def files(self) -> tuple[Path, ...]:
        """The deformable body's VTU paths, in the order of ``times``."""
        return self._deformable().files

    def __len__(self) -> int:
        return len(self._deformable())

    def mesh(self, i: int):
        """The deformable body's ``i``-th VTU as a :class:`meshio.Mesh`
        (:meth:`BodyResults.mesh`: points are the reference coordinates)."""
        return self._deformable().mesh(i)

    def arrays(self, i: int) -> dict[str, np.ndarray]:
        """The deformable body's ``i``-th VTU as plain arrays (:meth:`BodyResults.arrays`:
        ``points`` reference, ``deformed`` = ``points + displacement``)."""
        return self._deformable().arrays(i)

    def target(self):
        """The rigid body as a :class:`meshio.Mesh` (None when its file is absent).

        Raises:
            InputError: the run has no rigid body (two deformable bodies: ``body(name)``),
                or several (``body(name).mesh(0)`` chooses one).
        """
        rigid = [b for b in self.bodies.values() if b.kind == "rigid"]
        if not rigid:
            raise InputError(f"this run has no rigid body; its bodies are "
                             f"{', '.join(self.bodies)}: choose one with res.body(name) "
                             f"({self.out})")
        if len(rigid) > 1:
            raise InputError(f"this run has {len(rigid)} rigid bodies "
                             f"({_listed([b.name for b in rigid])}): choose one, e.g. "
                             f"res.body({rigid[0].name!r}).mesh(0) ({self.out})")
        return read_vtu(self.target_file) if self.target_file is not None else None


def _listed(names: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c`` (``none`` for no name)."""
    if len(names) < 2:
        return names[0] if names else "none"
    return f"{', '.join(names[:-1])} and {names[-1]}"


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
        what = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else _why(path)
        raise InputError(f"not a readable VTU file: {what} ({path})") from None


def _why(path: Path) -> str:
    """What is wrong with a file meshio's VTU reader refused without a message (its bare
    ``ReadError``): empty, not XML (random bytes, cut short), or not a VTU's XML."""
    try:
        if path.stat().st_size == 0:
            return "the file is empty"
        ET.parse(path)
    except ET.ParseError as exc:
        return f"not complete XML (truncated or not a VTU file?): {exc}"
    except OSError as exc:
        return exc.strerror or type(exc).__name__
    return "XML, but not a VTK UnstructuredGrid"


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


def _pair_header(header: list[str]) -> tuple[str, ...] | None:
    """A mortar run's header (``step,time``, then per pair ``PAIR_contact_nodes, ...,
    PAIR_tensile_ratio`` (``PAIR_COLUMNS``), then per frictional pair, in the same order,
    ``PAIR_stick_nodes, ..., PAIR_stick_slip`` (``PAIR_FRICTION_COLUMNS``), then
    ``residual_ratio,solve_seconds``, then every rigid body's twelve columns
    (:func:`_rigid_names`), as ``stepping.mortar_problem.history_header``; PAIR the pair's
    two body names joined by ``-``), else None."""
    if "solve_seconds" not in header:
        return None
    end = header.index("solve_seconds") + 1
    if (end < len(PAIR_COLUMNS) + 4 or header[:2] != ["step", "time"]
            or header[end - 2:end] != ["residual_ratio", "solve_seconds"]
            or _rigid_names(header[end:]) is None):
        return None
    body, pairs = header[2:end - 2], []
    while body and body[0].endswith("_" + PAIR_COLUMNS[0]):
        pair = body[0].removesuffix("_" + PAIR_COLUMNS[0])
        n = len(PAIR_COLUMNS)
        if not pair or body[:n] != [f"{pair}_{c}" for c in PAIR_COLUMNS]:
            return None
        pairs.append(pair)
        body = body[n:]
    for pair in pairs:  # the frictional pairs: a subsequence of the pairs
        n = len(PAIR_FRICTION_COLUMNS)
        if body[:n] == [f"{pair}_{c}" for c in PAIR_FRICTION_COLUMNS]:
            body = body[n:]
    return tuple(header) if pairs and not body else None


#: a rigid body's columns after the pair's in a [[bodies]] node-to-surface run (NAME_ux
#: ... NAME_mz; ``stepping.rigid_body.RigidPart.column_names``)
_RIGID_COLUMNS = ("ux", "uy", "uz", "rx", "ry", "rz", "fx", "fy", "fz", "mx", "my", "mz")


def _rigid_header(header: list[str]) -> list[str] | None:
    """The rigid bodies named by the columns after the pair's (twelve each), or None when
    ``header`` is not such a header: the pair's ``target_pair_header``, or
    ``HISTORY_HEADER`` (such a run written before its columns were the pair's:
    ``header_before_pair_columns``)."""
    n = len(HISTORY_HEADER)
    header = list(header_before_pair_columns(header) or header)
    rest = header[n:]
    if header[:n] != list(HISTORY_HEADER) or not rest:
        return None
    return _rigid_names(rest)


def _rigid_names(rest: list[str]) -> list[str] | None:
    """The rigid bodies NAME whose twelve columns (``NAME_ux ... NAME_mz``) make up
    ``rest``, one after the other (empty for none), or None."""
    k = len(_RIGID_COLUMNS)
    if len(rest) % k:
        return None
    names = []
    for i in range(0, len(rest), k):
        name = rest[i].removesuffix("_" + _RIGID_COLUMNS[0])
        if not name or rest[i:i + k] != [f"{name}_{c}" for c in _RIGID_COLUMNS]:
            return None
        names.append(name)
    return names


def _mechanics_header(header: list[str]) -> list[str] | None:
    """``header`` without a thermal run's trailing heat columns (``heat_flow``, or
    ``PAIR_heat_flow`` [W] of every pair, then, with friction, ``frictional_heat`` or
    ``PAIR_frictional_heat`` [W] of every frictional pair); None when a frictional heat
    column follows no heat flow column."""
    base = header
    heat = False
    while base and (base[-1] == "frictional_heat" or base[-1].endswith("_frictional_heat")):
        base, heat = base[:-1], True  # one per frictional pair
    if heat and not (base and (base[-1] == "heat_flow" or base[-1].endswith("_heat_flow"))):
        return None
    while base and (base[-1] == "heat_flow" or base[-1].endswith("_heat_flow")):
        base = base[:-1]  # one per pair
    return base


def _known_header(header: list[str]) -> tuple[str, ...] | None:
    """A header a run writes: ``HISTORY_HEADER`` (the [source]/[target] form), a
    [[bodies]] node-to-surface run's (the pair's columns, then the rigid body's:
    :func:`_rigid_header`) or a mortar run's (:func:`_pair_header`), each optionally
    followed by a thermal run's heat columns (:func:`_mechanics_header`); else None."""
    base = _mechanics_header(header)
    if base is not None and (base == list(HISTORY_HEADER) or _pair_header(base)
                             or _rigid_header(base)):
        return tuple(header)
    return None


def pairs_of(history: np.ndarray) -> tuple[str, ...]:
    """The contact pairs of a [[bodies]] run's history (``Results.history``), in column
    order, e.g. ``("plate-low", "low-up")``; empty for a [source]/[target] history."""
    suffix = "_" + PAIR_COLUMNS[0]
    return tuple(n.removesuffix(suffix) for n in history.dtype.names
                 if n.endswith(suffix) and n != PAIR_COLUMNS[0])


def _read_history(path: Path, summary: dict[str, Any]) -> np.ndarray:
    """history.csv as a structured array (rows cut by a hard kill left out).

    Raises:
        InputError: the file is missing (every run writes it, its header first), is not
            UTF-8 text, or its header or a row is not what a run writes.
    """
    names = HISTORY_HEADER
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        done = summary.get("steps_completed")
        said = (f"; summary.json says {done} steps completed" if isinstance(done, int)
                else "")
        raise InputError(f"history.csv is missing: every run writes it{said} "
                         f"({path})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"history.csv is not UTF-8 text (byte {exc.start}): not the file "
                         f"a run writes ({path})") from None
    except OSError as exc:  # e.g. a folder of that name
        raise InputError(f"history.csv cannot be read: {exc.strerror or type(exc).__name__} "
                         f"({path})") from None
    except csv.Error as exc:
        raise InputError(f"history.csv is not CSV: {exc} ({path})") from None
    if rows and rows[0] != list(names):
        names = _known_header(rows[0]) or names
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


def _is_step_file(name: str, body: str) -> bool:
    """Whether ``name`` is a step of ``body``'s series: ``BODY_NNNN.vtu`` or
    ``BODY_NNNN.pvtu`` (a rigid body's one file is ``BODY.vtu``; a body name never ends
    in ``_`` and digits, the scenario schema)."""
    stem = name.removesuffix(".vtu").removesuffix(".pvtu")
    head, _, step = stem.rpartition("_")
    return head == body and step.isdigit()


def _read_bodies(path: Path, out: Path) -> dict[str, BodyResults]:
    """Every body of results.pvd, by the name its DataSets give (older files without
    names: part 0 "source", the others "target"), with its times and files in time order.

    Raises:
        InputError: the file is not valid XML or has a non-numeric timestep.
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"results.pvd is not valid XML: {exc} ({path})") from None
    by: dict[str, list[tuple[float, str]]] = {}
    for d in root.iter("DataSet"):
        part, f = d.get("part", "0"), d.get("file")
        if not f:
            continue
        name = d.get("name") or ("source" if part == "0" else "target")
        try:
            t = float(d.get("timestep", "nan"))
        except ValueError:
            raise InputError(f"results.pvd has a non-numeric timestep {d.get('timestep')!r} "
                             f"({path})") from None
        by.setdefault(name, []).append((t, str(f)))
    bodies = {}
    for name, entries in by.items():
        if any(_is_step_file(f, name) for _, f in entries):
            kind = "deformable"
        else:  # one file at every time (the rigid body, or an unnamed part of an old file)
            kind = "rigid" if len({f for _, f in entries}) == 1 else "deformable"
        if kind == "rigid":
            entries = entries[:1]
        bodies[name] = BodyResults(name, kind, np.array([t for t, _ in entries], dtype=float),
                                   tuple(out / f for _, f in entries))
    return bodies


def read_results(out: str | Path) -> Results:
    """Open the output folder ``out`` of ``tetcontact run``.

    Example::

        res = tetcontact.read_results("results/two_balls")
        res.history["force_x"]          # (steps,) [N]
        last = res.arrays(-1)           # the last VTU: points (reference), deformed, gap, ...
        res.body("ball2").arrays(-1)    # a two-body run: the body chosen by name

    Raises:
        InputError: ``out`` is not a folder or has no ``results.pvd``, or a file is
            missing or damaged (naming it).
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
    bodies = _read_bodies(pvd, out)
    summary: dict[str, Any] = {}
    if (out / "summary.json").is_file():
        try:
            summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError):
            raise InputError(f"summary.json is not valid JSON ({out / 'summary.json'})") from None
    history = _read_history(out / "history.csv", summary if isinstance(summary, dict) else {})
    # a rigid body that moves is a series NAME_NNNN.vtu; its history columns (one body) or
    # summary.json's bodies (a mortar run) say it is rigid
    moving = _rigid_header(_mechanics_header(list(history.dtype.names)) or []) or []
    kinds = summary.get("bodies") if isinstance(summary, dict) else None
    if isinstance(kinds, dict):
        moving += [n for n, b in kinds.items() if isinstance(b, dict)
                   and b.get("kind") == "rigid"]
    for name in moving:
        if name in bodies:
            bodies[name] = dataclasses.replace(bodies[name], kind="rigid")
    rigid = [b.files[0] for b in bodies.values() if b.kind == "rigid" and b.files]
    return Results(
        out=out,
        history=history,
        target_file=rigid[0] if rigid and rigid[0].is_file() else None,
        summary=summary,
        bodies=bodies,
    )
