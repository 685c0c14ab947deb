"""Resuming a run: what a resumed run must share with the one it continues (the
scenario's content, the mesh files' and the meshes' bytes), the saved state read back and
checked, and given to the stepper (docs/reliability.md)."""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.errors import InputError
from tetcontact.io.history import header_before_pair_columns
from tetcontact.io.results import (
    STATE_FILE,
    RecordError,
    load_records,
    load_state,
    pvtu_pieces,
    same_step_files,
)
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import DEFORMABLE
from tetcontact.scenario import Scenario
from tetcontact.stepping.base import STATE_FORMAT, StateFormatError, Stepper, StepperState

__all__ = ["check_history_header", "check_meshes", "first_difference", "load_resume",
           "load_saved_state", "mesh_fingerprint", "scenario_fingerprint", "scenario_hash",
           "series_bodies"]


def scenario_fingerprint(scenario: Scenario) -> dict[str, Any]:
    """What a resumed run must share with the original: the scenario's content (comments
    and layout do not count; ``run.solver`` as in effect) and the bytes of every mesh file
    it reads."""
    try:
        data = tomllib.loads(scenario.text) if scenario.text else (scenario.data or {})
    except tomllib.TOMLDecodeError:  # parse_scenario called directly with odd text
        data = {"text": scenario.text}
    # the solver in effect (``--solver`` overrides the file's): another solver gives other
    # round-off, so a resume with it would not repeat the run bit for bit
    data = {**data, "run": {**(data.get("run") or {}), "solver": scenario.run.solver}}
    if scenario.run.solver == "petsc":  # the rows' partition depends on the rank count
        from tetcontact.solve.petsc import petsc_comm_size

        data["run"]["mpi_ranks"] = petsc_comm_size()
    # the thread count changes no bit of the results (solve/threads.py): a resume may use
    # another one
    data["run"].pop("threads", None)
    meshes = {}
    for key, spec in (("target.mesh.file", scenario.target.mesh),
                      ("source.mesh.file", scenario.source.mesh)):
        if spec.file is not None and spec.file.is_file():
            meshes[key] = hashlib.sha256(spec.file.read_bytes()).hexdigest()
    return json.loads(json.dumps({"scenario": data, "mesh_files": meshes}, sort_keys=True,
                                 default=str))


def mesh_fingerprint(mesh: TetMesh) -> dict[str, Any]:
    """SHA-256 of a mesh as used (points ``(n, 3)`` float64 [m], cells ``(m, 4|10)`` int64,
    after placement), with its counts for messages: a generated mesh replaced in the cache
    changes it as much as an edited mesh file does."""
    h = hashlib.sha256()
    for a in (np.ascontiguousarray(mesh.points, dtype=np.float64),
              np.ascontiguousarray(mesh.cells, dtype=np.int64)):
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return {"sha256": h.hexdigest(), "nodes": int(mesh.n_points),
            "elements": int(mesh.n_cells)}


def check_meshes(meta: dict[str, Any], meshes: dict[str, tuple[TetMesh, str, str]],
                 out: Path, name: str) -> None:
    """Refuse to resume when a mesh differs from the one the saved state was computed on.

    Args:
        meta: The saved metadata (``meta["meshes"]``: ``mesh_fingerprint`` by key).
        meshes: ``{key: (mesh, what, where)}``: the mesh built now, how a message names it
            (``"the source mesh"``) and the scenario key of its table (``"bodies[1]"``).
        out: The output folder; ``name``: the scenario file's name (messages).
    """
    for key, (mesh, what, where) in meshes.items():
        then, now = meta["meshes"].get(key), mesh_fingerprint(mesh)
        if then is None or then["sha256"] != now["sha256"]:
            was = (f"{then['nodes']} nodes, {then['elements']} elements then" if then
                   else "none then")
            raise InputError(
                f"{what} differs from the one the run in {out} started with "
                f"({now['nodes']} nodes, {now['elements']} elements now; {was}; was the mesh "
                f"cache replaced or the mesh regenerated?); resuming would mix two meshes; "
                f"use overwrite=True to start again ({name}, {where}.mesh)")


def series_bodies(scenario: Scenario) -> list[str]:
    """The deformable bodies' names in the scenario's order: the VTU series of a run, the
    first one part 0 of results.pvd (every one writes its VTU at the same steps)."""
    return [b.name for b in scenario.bodies if b.kind == DEFORMABLE]


def scenario_hash(fp: dict[str, Any]) -> str:
    """SHA-256 of a :func:`scenario_fingerprint` (the saved ``scenario_sha256``)."""
    return hashlib.sha256(json.dumps(fp, sort_keys=True).encode()).hexdigest()


def first_difference(old: Any, new: Any, key: str = "") -> str:
    """The first key at which two decoded scenarios differ, e.g. ``run.dt: 1.0 -> 0.5``."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new)):
            sub = f"{key}.{k}" if key else k
            if k not in old:
                return f"{sub} added"
            if k not in new:
                return f"{sub} removed"
            d = first_difference(old[k], new[k], sub)
            if d:
                return d
        return ""
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new, strict=True)):
            d = first_difference(a, b, f"{key}[{i}]")
            if d:
                return d
        return ""
    return "" if old == new else f"{key}: {old!r} -> {new!r}"


def load_resume(out: Path, scenario: Scenario) -> tuple[StepperState, dict[str, Any]]:
    """The saved state of an interrupted run in ``out``, checked against ``scenario``.

    Returns:
        The stepper's state and the metadata, with the records read back from OUT:
        ``rows`` (history.csv's rows of the saved steps), ``series`` (part 0 of
        results.pvd) and ``rewrite`` (step-0 files missing: rewritten from the meshes).
    """
    name = scenario.path.name

    def unreadable(exc: BaseException) -> InputError:
        return InputError(f"the saved state in {out / STATE_FILE} is unreadable "
                          f"({type(exc).__name__}); start again with overwrite=True ({name})")

    if not (out / STATE_FILE).is_file():
        raise InputError(f"nothing to resume: no saved state in {out} (run without resume=True "
                         f"first) ({name})")
    try:
        arrays, meta = load_state(out)
        version = meta.get("version")
    except Exception as exc:  # noqa: BLE001 - any damage means "cannot resume"
        raise unreadable(exc) from None
    try:
        if version != STATE_FORMAT:  # before reading anything else: the format differs
            raise StateFormatError(version if isinstance(version, int) else None)
        state = StepperState.from_arrays(arrays)
        meta["step"], meta["fingerprint"], meta["meshes"], meta["initial_sha256"]  # noqa: B018
        meta["history_sha256"], meta["series_len"], meta["series_sha256"]  # noqa: B018
    except StateFormatError as exc:
        then = (f"state format {exc.found}" if exc.found is not None else
                "a state format without a number")
        raise InputError(f"the saved state in {out} was written by {then}; this tetcontact "
                         f"reads format {STATE_FORMAT}; start again with overwrite=True "
                         f"({name})") from None
    except Exception as exc:  # noqa: BLE001
        raise unreadable(exc) from None
    fp = scenario_fingerprint(scenario)
    if meta.get("scenario_sha256") != scenario_hash(fp):
        what = first_difference(meta["fingerprint"], fp)
        if what.startswith("mesh_files."):
            state = "is missing" if what.endswith(" removed") else "changed"
            what = f"the mesh file named by {what.split(':')[0].split(' ')[0][11:]} {state}"
        what = what.removeprefix("scenario.")
        then = meta["fingerprint"].get("scenario", {}).get("run", {}).get("mpi_ranks")
        if what.startswith("run.mpi_ranks:") and then is not None:
            now = fp["scenario"]["run"]["mpi_ranks"]
            raise InputError(f"the run in {out} was started on {then} MPI ranks; resume it "
                             f"on {then} (mpirun -n {then}), not {now} ({name})")
        raise InputError(f"the scenario changed since the run in {out} started ({what}); "
                         f"resuming would mix two scenarios; use overwrite=True to start again "
                         f"({name})")
    if meta["step"] >= scenario.run.steps:
        raise InputError(f"the run in {out} is already finished ({meta['step']} of "
                         f"{scenario.run.steps} steps); nothing to resume ({name})")
    first, *others = series_bodies(scenario)
    try:
        meta["rows"], meta["series"] = load_records(out, meta, first)
    except RecordError as exc:
        raise InputError(f"cannot resume: {exc}; start again with overwrite=True ({name})"
                         ) from None
    committed = dict.fromkeys([*meta["initial_sha256"], *(f for _, f in meta["series"])])
    for f in [f for _, f in meta["series"]]:  # the other bodies' VTUs of those steps
        committed.update(dict.fromkeys(same_step_files(f, first, others)))
    for f in [f for f in committed if f.endswith(".pvtu")]:  # and their pieces
        committed.update(dict.fromkeys(pvtu_pieces(out / f)))
    missing = [f for f in committed if not (out / f).is_file()]
    lost = [f for f in missing if f not in meta["initial_sha256"]]
    if lost:
        raise InputError(f"cannot resume: {', '.join(lost[:3])} of the completed steps "
                         f"{'is' if len(lost) == 1 else 'are'} missing from {out} and only "
                         f"the last step's state is saved; start again with overwrite=True "
                         f"({name})")
    meta["rewrite"] = missing  # files the initial step wrote: rewritten from the meshes
    return state, meta


def check_history_header(out: Path, header: Sequence[str], name: str) -> bool:
    """Whether the saved history.csv (its bytes checked by :func:`load_resume`) has this
    run's columns ``header``. A [[bodies]] node-to-surface run written before its pair's
    columns were named ``PAIR_...`` (``io.history.header_before_pair_columns``: the same
    columns, in the same order) is continued: its rows are rewritten under ``header``
    (returns False); any other header is refused.

    Raises:
        InputError: the saved header is neither (a run of another tetcontact version).
    """
    try:
        with open(out / "history.csv", encoding="utf-8") as f:
            saved = tuple(f.readline().rstrip("\n").split(","))
    except (OSError, UnicodeDecodeError):
        return True  # no header to compare (a run stopped before its first step)
    if saved == tuple(header):
        return True
    if saved == header_before_pair_columns(header):
        return False
    raise InputError(f"cannot resume: history.csv in {out} has the columns "
                     f"{','.join(saved[:4])},... and this run writes "
                     f"{','.join(tuple(header)[:4])},...: it was written by another "
                     f"tetcontact version; start again with overwrite=True ({name})")


def load_saved_state(stepper: Stepper, saved: tuple[StepperState, dict[str, Any]], out: Path,
                      name: str) -> None:
    """Give the stepper the saved state; refuse one that does not fit this run."""
    state, meta = saved
    try:
        stepper.load_state(state)
    except ValueError as exc:  # another formulation's state, or a name missing
        raise InputError(f"the saved state in {out} does not fit this run ({exc}); start "
                         f"again with overwrite=True ({name})") from None
    if stepper.step != meta["step"]:
        raise InputError(f"the saved state in {out} is inconsistent (step {stepper.step} "
                         f"vs {meta['step']}); start again with overwrite=True ({name})")
