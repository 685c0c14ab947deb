"""Run a scenario: build the bodies, step, write every completed step, never lose one.

Guarantees (docs/reliability.md): bad input is refused before the first step with one
:class:`InputError` line; a failure during the run (:class:`RunFailure`, an I/O error, a
signal) keeps every completed step, writes ``summary.json`` with the status and the last
good step, and leaves OUT consistent; ``resume=True`` continues from the last completed
step and gives the same numbers as an uninterrupted run.
"""

from __future__ import annotations

import hashlib
import json
import signal
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.elements import ELEMENTS
from tetcontact.errors import InputError
from tetcontact.io.lock import OutputLock
from tetcontact.io.manifest import (
    own_files_without_manifest,
    read_manifest,
    remove_listed,
    remove_temporaries,
)
from tetcontact.io.results import (
    STATE_FILE,
    RecordError,
    load_records,
    load_state,
    pvtu_pieces,
)
from tetcontact.materials.base import MaterialModel
from tetcontact.mesh.boundary import compute_boundary
from tetcontact.mesh.tetmesh import TetMesh
from tetcontact.model import DEFORMABLE, RIGID
from tetcontact.scenario import Scenario, is_mortar, locking_warnings
from tetcontact.stepping.base import (
    STATE_FORMAT,
    StateFormatError,
    Stepper,
    StepperContext,
    StepperState,
)
from tetcontact.stepping.bounds import check_motion_bounds
from tetcontact.stepping.certificate import enforce
from tetcontact.stepping.common import SourceBody, Timers, mean_edge_length
from tetcontact.stepping.output_fields import surface_fields
from tetcontact.stepping.registry import make_stepper
from tetcontact.stepping.session import Interrupted, RunSession, RunSummary, note
from tetcontact.stepping.setup import (
    build_driven,
    build_mesh,
    build_problem,
    check_restrains_rigid_motion,
    rigid_translation_velocity,
)
from tetcontact.stepping.snapshots import SnapshotFigures
from tetcontact.stepping.strain import (
    SMALL_STRAIN_LIMIT,
    max_principal_strain,
    small_strain_warning,
)

__all__ = ["RunOutcome", "run_scenario", "prepare_output_dir", "Interrupted", "writes_vtu"]

_STATE_VERSION = STATE_FORMAT  # the metadata's "version" and the stepper state's format


@dataclass
class RunOutcome:
    status: str
    steps_completed: int
    summary: dict[str, Any]
    out: Path


# --------------------------------------------------------------------------- output folder


def _first_existing_parent(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def prepare_output_dir(out: Path, overwrite: bool, resume: bool) -> OutputLock | None:
    """Create ``out``, lock it for this run, and clear it when overwriting.

    The lock (``OUT/.tetcontact.lock``, :class:`~tetcontact.io.lock.OutputLock`) is held
    until the caller releases it; a second run on the same folder is refused. Leftover
    atomic-write temporaries of a killed run are removed. ``overwrite`` deletes exactly
    the files the manifest lists; a folder without a manifest is cleared only if it holds
    nothing but tetcontact's own file names (never a user's file).

    Returns:
        The held lock; ``None`` when resuming into a folder that does not exist (the
        caller then reports that there is nothing to resume).

    Raises:
        InputError: ``out`` is a file, is not empty (without ``overwrite``/``resume``),
            cannot be created, is not writable, is locked by another run, or (with
            ``overwrite``) holds files tetcontact did not write and has no manifest.
    """
    out = Path(out)
    from tetcontact.io.paths import name_too_long_reason

    if name_too_long_reason(out):  # else every call below fails with ENAMETOOLONG
        raise InputError(f"output directory {name_too_long_reason(out)} ({out})")
    if out.exists() and not out.is_dir():
        raise InputError(f"output path exists and is not a directory ({out})")
    if resume and not out.is_dir():
        return None
    if not out.is_dir():
        parent = _first_existing_parent(out)
        if not parent.is_dir():
            raise InputError(f"output directory cannot be created: {str(parent)!r} is a file, "
                             f"not a directory ({out})")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"output directory cannot be created: "
                         f"{exc.strerror or type(exc).__name__} ({out})") from None
    lock = OutputLock(out)  # creating its file is the first write into OUT
    try:
        try:  # after the lock: two runs starting together must not share the probe
            probe = out / ".write-test"
            probe.write_text("ok")
            probe.unlink()
        except OSError as exc:
            raise InputError(f"output directory is not writable: "
                             f"{exc.strerror or type(exc).__name__} ({out})") from None
        if lock.stale_pid is not None:  # a flock no one holds: its process ended
            note(f"took over the lock of {out}: process {lock.stale_pid}, which held it, "
                  "has ended (a run that was killed)")
        _clear_output_dir(out, overwrite, resume)
    except BaseException:
        lock.release()
        raise
    return lock


def _clear_output_dir(out: Path, overwrite: bool, resume: bool) -> None:
    listed = read_manifest(out)
    remove_temporaries(out, listed)  # left by a hard kill; no run holds the folder now
    others = [p for p in out.iterdir() if p.name != ".tetcontact.lock"]
    if not others or resume:
        return
    if not overwrite:
        raise InputError("output directory exists and is not empty; pass overwrite=True to "
                         f"replace its results or resume=True to continue the run ({out})")
    if listed is None:
        own, foreign = own_files_without_manifest(out)
        if foreign:
            names = ", ".join(str(p.relative_to(out)) for p in foreign[:3])
            more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
            raise InputError(f"overwrite=True refused: the output directory has no tetcontact "
                             f"manifest and holds files tetcontact did not write ({names}"
                             f"{more}); move them away or choose another output directory "
                             f"({out})")
        paths = [str(p.relative_to(out)) for p in own]
    else:
        paths = [*sorted(listed), ".state/manifest.txt"]
    remove_listed(out, [p for p in paths if p != ".tetcontact.lock"])
    for d in ("figures", ".state"):
        try:
            (out / d).rmdir()  # only if empty: a user's file keeps its folder
        except OSError:
            pass


# --------------------------------------------------------------------------- resume checks


def _fingerprint(scenario: Scenario) -> dict[str, Any]:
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


def _check_meshes(meta: dict[str, Any], meshes: dict[str, TetMesh], out: Path,
                  scenario: Scenario) -> None:
    """Refuse to resume when a mesh differs from the one the saved state was computed on."""
    name = scenario.path.name
    keys = {"source": scenario.body("deformable").key, "target": scenario.body("rigid").key}
    for body, mesh in meshes.items():
        then, now = meta["meshes"][body], mesh_fingerprint(mesh)
        if then["sha256"] != now["sha256"]:
            raise InputError(
                f"the {body} mesh differs from the one the run in {out} started with "
                f"({now['nodes']} nodes, {now['elements']} elements now; {then['nodes']} "
                f"nodes, {then['elements']} elements then; was the mesh cache replaced or "
                f"the mesh regenerated?); resuming would mix two meshes; use overwrite=True "
                f"to start again ({name}, {keys[body]}.mesh)")


def _hash(fp: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(fp, sort_keys=True).encode()).hexdigest()


def _first_difference(old: Any, new: Any, key: str = "") -> str:
    """The first key at which two decoded scenarios differ, e.g. ``run.dt: 1.0 -> 0.5``."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new)):
            sub = f"{key}.{k}" if key else k
            if k not in old:
                return f"{sub} added"
            if k not in new:
                return f"{sub} removed"
            d = _first_difference(old[k], new[k], sub)
            if d:
                return d
        return ""
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new, strict=True)):
            d = _first_difference(a, b, f"{key}[{i}]")
            if d:
                return d
        return ""
    return "" if old == new else f"{key}: {old!r} -> {new!r}"


def _load_resume(out: Path, scenario: Scenario) -> tuple[StepperState, dict[str, Any]]:
    """The saved state of an interrupted run in ``out``, checked against ``scenario``."""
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
        if version != _STATE_VERSION:  # before reading anything else: the format differs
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
    fp = _fingerprint(scenario)
    if meta.get("scenario_sha256") != _hash(fp):
        what = _first_difference(meta["fingerprint"], fp)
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
    try:
        meta["rows"], meta["series"] = load_records(out, meta,
                                                    scenario.body("deformable").name)
    except RecordError as exc:
        raise InputError(f"cannot resume: {exc}; start again with overwrite=True ({name})"
                         ) from None
    committed = dict.fromkeys([*meta["initial_sha256"], *(f for _, f in meta["series"])])
    for f in [f for _, f in meta["series"] if f.endswith(".pvtu")]:  # and their pieces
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


# --------------------------------------------------------------------------- stepping


def _make_stepper(scenario: Scenario, material: MaterialModel, source: SourceBody, target,
                  driven, translation, timers, share=None) -> Stepper:
    """The scenario's formulation, found in the registry (``stepping/registry.py``)."""
    context = StepperContext(source=source, material=material, target=target, driven=driven,
                             dt=scenario.run.dt, translation=translation,
                             solver=scenario.run.solver, timers=timers, share=share)
    return make_stepper(scenario.run.formulation, context, scenario.run)


def writes_vtu(run, k: int) -> bool:
    """Whether step ``k`` writes its source VTU (``run.output_every``, the last step, the
    snapshot steps)."""
    return (k % run.output_every == 0 or k == run.steps
            or k in {int(round(t / run.dt)) for t in run.snapshots})


def _begin_step(stepper: Stepper, k: int) -> None:
    """Make step ``k`` depend only on the saved state, so that a resumed run repeats the
    arithmetic of an uninterrupted one bit for bit.

    pyamg estimates spectral radii from ``np.random`` vectors, so the global generator is
    seeded per step. Solver state carried over from the previous step (an AMG hierarchy
    built on an earlier matrix, a warm start) is dropped (``reset_solver_state()``).
    """
    np.random.seed(k)  # noqa: NPY002 - pyamg draws from the legacy global generator
    stepper.reset_solver_state()


def _check_initial_overlap(scenario: Scenario, source: SourceBody, target) -> None:
    """Refuse bodies that interpenetrate at t = 0, in either direction.

    Source surface nodes inside the target's tets, then target surface nodes inside the
    source's tets (a target wholly inside the source has no source node inside it); both
    with eq. (11) and the depth below the other body's faceted surface.
    """
    from tetcontact.contact.detect import penetration_depth
    from tetcontact.contact.rays import segments_through
    from tetcontact.contact.target import RigidTarget

    tol = 1e-6 * min(source.h, mean_edge_length(target.points, target.tets))
    name = scenario.path.name
    keys = {"source": scenario.body("deformable").key, "target": scenario.body("rigid").key}
    surf = source.surface_nodes
    depth = penetration_depth(target, source.mesh.points[surf])
    if depth.size and depth.max() > tol:
        i = int(np.argmax(depth))
        p = source.mesh.points[surf[i]]
        raise InputError(
            f"the bodies already interpenetrate at t = 0: source node {int(surf[i])} at "
            f"({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m is {depth[i] * 1e3:.4g} mm inside the "
            f"target, {int((depth > tol).sum())} node(s) in all ({name}, {keys['source']}.mesh)")
    lo, hi = source.mesh.points.min(axis=0), source.mesh.points.max(axis=0)
    if np.any(target.bbox[0] > hi + tol) or np.any(target.bbox[1] < lo - tol):
        return  # the bounding boxes are apart
    tnodes = target.boundary_nodes
    source_body = RigidTarget(source.mesh)
    depth = penetration_depth(source_body, target.points[tnodes])
    if depth.size and depth.max() > tol:
        i = int(np.argmax(depth))
        p = target.points[tnodes[i]]
        raise InputError(
            f"the bodies already interpenetrate at t = 0: target node {int(tnodes[i])} at "
            f"({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m is {depth[i] * 1e3:.4g} mm inside the "
            f"source, {int((depth > tol).sum())} node(s) in all ({name}, {keys['target']}.mesh)")
    # No node of either body inside the other, yet the bodies may cross: a thin target
    # (or thin part of the source) whose faces cut the other body between its nodes.
    # A boundary edge of one body that passes through the other shows it.
    for body, other, what, key in ((source_body, target, "source", f"{keys['source']}.mesh"),
                                   (target, source_body, "target", f"{keys['target']}.mesh")):
        edges = _boundary_edges(body.triangles)
        through = segments_through(other, body.points[edges[:, 0]], body.points[edges[:, 1]])
        if through.any():
            i = int(np.flatnonzero(through)[0])
            a, b = body.points[edges[i, 0]], body.points[edges[i, 1]]
            inside = "target" if what == "source" else "source"
            raise InputError(
                f"the bodies already interpenetrate at t = 0: the {what} surface edge from "
                f"node {int(edges[i, 0])} ({a[0]:.4g}, {a[1]:.4g}, {a[2]:.4g}) to node "
                f"{int(edges[i, 1])} ({b[0]:.4g}, {b[1]:.4g}, {b[2]:.4g}) m passes through "
                f"the {inside}, {int(through.sum())} edge(s) in all ({name}, {key})")
    # Bodies that coincide (the same box twice) have every node and edge on the other's
    # surface: the centroid of a tet of one inside the other shows it.
    for body, other, what, key in ((source_body, target, "source", f"{keys['source']}.mesh"),
                                   (target, source_body, "target", f"{keys['target']}.mesh")):
        centroids = body.points[body.tets[:, :4]].mean(axis=1)
        depth = penetration_depth(other, centroids)
        if depth.size and depth.max() > tol:
            i = int(np.argmax(depth))
            c = centroids[i]
            inside = "target" if what == "source" else "source"
            raise InputError(
                f"the bodies already interpenetrate at t = 0: the centroid of {what} element "
                f"{i} at ({c[0]:.4g}, {c[1]:.4g}, {c[2]:.4g}) m is {depth[i] * 1e3:.4g} mm "
                f"inside the {inside}, {int((depth > tol).sum())} element(s) in all "
                f"({name}, {key})")


def _boundary_edges(triangles: np.ndarray) -> np.ndarray:
    """The distinct edges ``shape=(e, 2)`` of boundary triangles."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def _left_inside(res, tol: float) -> bool:
    """Whether a step left source surface nodes without prescribed motion deeper than
    ``tol`` [m] inside the target: only the paper's single pass
    (``run.max_contact_iterations = 1``) ends a step so; every other setting re-detects
    until none is left or stops the run. Driven nodes deeper still are reported by
    :func:`_note_driven_penetration`."""
    return res.max_penetration > tol and res.max_penetration > res.driven_penetration


def _note_driven_penetration(res, seen: dict[str, Any] | None,
                             warn: Callable[[str], None]) -> dict[str, Any] | None:
    """Track driven source nodes inside the target (they are never contact candidates, so
    their prescribed motion wins): the deepest so far for summary.json, and one warning
    line (``warn``: summary.json and stderr) at the first step that has them."""
    if res.driven_penetrating == 0:
        return seen
    if seen is None:
        warn(f"warning: step {res.step}: {res.driven_penetrating} source "
             f"node(s) with prescribed motion are inside the target (up to "
             f"{res.driven_penetration * 1e3:.4g} mm); driven nodes are not contact "
             "candidates, their prescribed motion wins (summary.json: driven_penetration)")
    if seen is None or res.driven_penetration > seen["max_depth"]:
        seen = {"max_depth": res.driven_penetration, "step": res.step,
                "nodes": res.driven_penetrating}
    return seen


class _SignalGuard:
    """SIGINT/SIGTERM handling for a run.

    Outside :meth:`deferring` a signal stops at once (``KeyboardInterrupt``). Inside it
    (the step loop) the first signal only sets :attr:`hit`, checked between steps, so the
    current step completes and is written; a second signal stops at once, except within
    :meth:`commit` (writing a step's files), where it waits for the commit to finish.
    """

    def __init__(self) -> None:
        self.hit: int | None = None
        self._defer = False
        self._in_commit = False
        self._pending = False
        self._old: dict[int, Any] = {}

    def __enter__(self):
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[s] = signal.signal(s, self._handler)
            except ValueError:  # not the main thread
                pass
        return self

    def _handler(self, signum, frame):
        first = self.hit is None
        if first:
            self.hit = signum
        if self._in_commit:
            self._pending = not first or not self._defer
            return
        if not self._defer or not first:
            raise KeyboardInterrupt

    def deferring(self) -> _Phase:
        return _Phase(self, "_defer")

    def commit(self) -> _Phase:
        return _Phase(self, "_in_commit")

    def after_commit(self) -> None:
        if self._pending:
            self._pending = False
            raise KeyboardInterrupt

    @property
    def name(self) -> str:
        return signal.Signals(self.hit).name if self.hit is not None else "signal"

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        return False


class _Phase:
    def __init__(self, guard: _SignalGuard, attr: str):
        self.guard, self.attr = guard, attr

    def __enter__(self):
        setattr(self.guard, self.attr, True)

    def __exit__(self, *exc):
        setattr(self.guard, self.attr, False)
        if self.attr == "_in_commit" and exc[0] is None:
            self.guard.after_commit()
        return False


# --------------------------------------------------------------------------- the run


def run_scenario(scenario: Scenario, out: Path, *, overwrite: bool = False, quiet: bool = False,
                 resume: bool = False, coordinator: Any = None,
                 threads: int | None = None) -> RunOutcome:
    """Run ``scenario`` writing into ``out``.

    ``coordinator`` (``parallel.run``, rank 0 of an MPI run): ``ready(saved)`` once the
    run is built (before the first step), ``agree(res)`` after every step.

    ``threads`` (the command line's ``--threads``) overrides ``run.threads``; without
    either, ``TETCONTACT_THREADS`` / ``NUMBA_NUM_THREADS`` or the available cores
    (``solve.threads.choose_threads``). The results are the same bits for any count.

    Raises:
        InputError: bad input found before the first step.
        RunFailure: a physical/numerical failure or an I/O error (completed steps kept,
            summary written).
        Interrupted: SIGINT/SIGTERM (completed steps kept, summary written).
    """
    from tetcontact.solve.base import single_threaded_blas
    from tetcontact.solve.threads import choose_threads, using_threads

    choice = (choose_threads(threads, "--threads") if threads is not None
              else choose_threads(scenario.run.threads, "run.threads"))
    rng_state = np.random.get_state()  # noqa: NPY002 - restored: the caller's generator
    try:
        with _SignalGuard() as guard, single_threaded_blas(), using_threads(choice.threads):
            return _run(scenario, Path(out), overwrite, quiet, resume, guard, coordinator,
                        choice)
    finally:
        np.random.set_state(rng_state)  # noqa: NPY002


def _run(scenario: Scenario, out: Path, overwrite: bool, quiet: bool, resume: bool,
         guard: _SignalGuard, coordinator: Any = None, threads: Any = None) -> RunOutcome:
    """The run, holding the output folder's lock from before the saved state is read (or
    OUT cleared) until the last file is written."""
    if resume and overwrite:
        raise InputError("resume=True and overwrite=True contradict each other; give one "
                         "(run_scenario arguments)")
    lock = prepare_output_dir(out, overwrite, resume)
    try:
        if is_mortar(scenario):  # two bodies, one mortar pair (stepping/run_mortar.py)
            from tetcontact.stepping.run_mortar import run_mortar

            return run_mortar(scenario, out, quiet, resume, guard, threads)
        saved = _load_resume(out, scenario) if resume else None
        return _run_locked(scenario, out, quiet, saved, guard, coordinator, threads)
    finally:
        if lock is not None:
            lock.release()


def _run_locked(scenario: Scenario, out: Path, quiet: bool,
                saved: tuple[StepperState, dict[str, Any]] | None,
                guard: _SignalGuard, coordinator: Any = None,
                threads: Any = None) -> RunOutcome:
    t_start = time.perf_counter()
    timers = Timers()
    name = scenario.path.name
    built = _build_run(scenario, out, saved, guard, timers, coordinator)
    stepper, run = built.stepper, scenario.run
    session = RunSession(out, stepper, _initial_summary(scenario, built), {
        "scenario_sha256": _hash(built.fingerprint), "fingerprint": built.fingerprint,
        "meshes": built.meshes_fp}, (built.deformable.name, built.rigid.name), guard,
        timers, {int(round(t / run.dt)): t for t in run.snapshots}, quiet, t_start)
    if saved is not None:
        _load_saved_state(stepper, saved, out, name)
        session.resume(saved[1])
    session.summary.resumed_from_step = session.start if saved is not None else None
    session.summary.threads = None if threads is None else threads.as_dict()
    share = getattr(coordinator, "last_share", None)
    if share is not None:
        session.summary.distribution = dict(share.stats)
        session.pieces = coordinator.pieces(built.source_mesh.cells)
    if coordinator is not None:
        coordinator.ready(saved)
    for w in locking_warnings(scenario):  # once per run, in summary.json too
        session.warn(w)
    session.figures = SnapshotFigures(built.target, built.source, scenario.output.section,
                                      session.warn)
    fields_of = built.fields_of
    f0 = fields_of(built.source_mesh.points, np.zeros(built.source_mesh.n_points, bool),
                   np.zeros((built.source_mesh.n_points, 3)))
    single_pass_warned = False  # the single-pass warning is given once per run
    strain_warned = any("small-strain linear" in w for w in session.summary.warnings)
    with session.recording_failures(), guard.deferring():
        session.open(saved is not None, built.target_mesh, built.source_mesh, f0, name)
        session.show_progress(run.steps)
        for k in range(session.start + 1, run.steps + 1):
            if guard.hit is not None:
                raise KeyboardInterrupt
            _begin_step(stepper, k)
            res = stepper.advance()
            if coordinator is not None:
                coordinator.agree(res)
            enforce(res.certificate, stepper.certificate_tolerances, res.step)
            session.driven_seen = _note_driven_penetration(res, session.driven_seen,
                                                           session.warn)
            if not single_pass_warned and _left_inside(res, stepper.pen_tol):
                single_pass_warned = True
                session.warn(_single_pass_message(res, run.max_contact_iterations))
            strain_warned = _note_strain(res, built, strain_warned, session.warn, timers)
            if res.step != k:
                raise RuntimeError(f"stepper reported step {res.step}, expected {k}")
            fk = fields_of(res.points, res.contact, res.contact_force, res.extra_point_data)
            session.commit(res, fk, writes_vtu(run, k))
            session.progress(res)
        session.complete(lambda closest: _no_contact_message(closest, run.dt))
    return RunOutcome("done", session.committed, session.summary.as_dict(), out)


@dataclass
class _Built:
    """The bodies, checks and stepper of a run, before anything is written."""

    target_mesh: TetMesh
    source_mesh: TetMesh
    target: Any  # RigidTarget
    source: SourceBody
    deformable: Any  # model.Body
    rigid: Any
    stepper: Stepper
    fingerprint: dict[str, Any]
    meshes_fp: dict[str, Any]
    fields_of: Callable[..., Any]


def _build_run(scenario: Scenario, out: Path, saved, guard: _SignalGuard,
               timers: Timers, coordinator: Any = None) -> _Built:
    """Meshes, the problem, every check before the first step, and the stepper
    (``coordinator.share(mesh)`` of a distributed run: this rank's elements)."""
    from tetcontact.contact.target import RigidTarget

    name = scenario.path.name
    order = ELEMENTS[scenario.source.element].order
    src_body, tgt_body = scenario.body("deformable"), scenario.body("rigid")
    try:
        with timers.phase("mesh"):
            target_mesh = build_mesh(scenario.target.mesh, 1, f"{tgt_body.key}.mesh", name)
            source_mesh = build_mesh(scenario.source.mesh, order, f"{src_body.key}.mesh", name)
            target = RigidTarget(target_mesh)
            source = SourceBody(source_mesh)
    except KeyboardInterrupt:  # meshing runs in a child process, stopped at once
        raise Interrupted(f"interrupted by {guard.name} while meshing, before the first "
                          f"step; nothing to keep ({out})") from None
    meshes_fp = {"target": mesh_fingerprint(target_mesh), "source": mesh_fingerprint(source_mesh)}
    if saved is not None:
        _check_meshes(saved[1], {"target": target_mesh, "source": source_mesh}, out, scenario)
    driven = build_driven(source_mesh, source.surface_nodes, scenario.source.boundary, name)
    problem = build_problem(scenario, {src_body.name: source_mesh, tgt_body.name: target_mesh},
                            driven)
    (deformable,), (rigid,) = problem.of_kind(DEFORMABLE), problem.of_kind(RIGID)
    check_restrains_rigid_motion(source_mesh.points, driven.dofs, scenario, source_mesh.cells)
    check_motion_bounds(source_mesh.points, scenario)
    _check_initial_overlap(scenario, source, target)
    translation = rigid_translation_velocity(scenario.source.boundary)
    _apply_petsc_options(scenario)
    source_faces = compute_boundary(source_mesh).faces
    # the stepper builds the stiffness pattern and scatter map once (a first assembly
    # inside it is timed as "assembly")
    with timers.phase("pattern"):
        share = None if coordinator is None else coordinator.share(source_mesh)
        stepper = _make_stepper(scenario, deformable.material, source, target, driven,
                                translation, timers, share)

    def fields_of(points, contact, force, extra=None):
        with timers.phase("output"):
            return surface_fields(target, points, source.surface_nodes, source_faces, contact,
                                  force, extra)

    return _Built(target_mesh, source_mesh, target, source, deformable, rigid, stepper,
                  _fingerprint(scenario), meshes_fp, fields_of)


def _apply_petsc_options(scenario: Scenario) -> None:
    """``[run.petsc]`` into PETSc's options database (solver "petsc" only)."""
    if scenario.run.solver == "petsc":
        from tetcontact.solve.petsc import set_petsc_options

        set_petsc_options(scenario.run.petsc)
    elif scenario.run.petsc:
        raise InputError(f"run.petsc is given but the solver is {scenario.run.solver!r}; "
                         "[run.petsc] applies to run.solver = \"petsc\" "
                         f"({scenario.path.name})")


def _initial_summary(scenario: Scenario, built: _Built) -> RunSummary:
    """The summary's fixed part: the scenario's choices and the meshes' counts."""
    source, target = built.source, built.target
    return RunSummary(
        scenario=str(scenario.path), formulation=scenario.run.formulation,
        element=scenario.source.element,
        source={"nodes": built.source_mesh.n_points, "elements": built.source_mesh.n_cells,
                "surface_nodes": int(source.surface_nodes.size), "element_size": source.h},
        target={"nodes": built.target_mesh.n_points, "elements": built.target_mesh.n_cells,
                "layer_thickness": target.layer_thickness,
                "element_size": mean_edge_length(target.points, target.tets)},
        steps=scenario.run.steps, dt=scenario.run.dt, resumed_from_step=None)


def _load_saved_state(stepper: Stepper, saved: tuple[StepperState, dict[str, Any]], out: Path,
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


def _note_strain(res, built: _Built, warned: bool, warn: Callable[[str], None],
                 timers: Timers) -> bool:
    """The step's largest strain (small strain: computed here) and, once per run, the
    warning of a linear-elastic run beyond ``SMALL_STRAIN_LIMIT`` (stepping/strain.py)."""
    if res.max_strain is None:
        with timers.phase("output"):
            res.max_strain = max_principal_strain(built.source_mesh.points,
                                                  built.source_mesh.cells, res.displacement)
    if not warned and built.deformable.material.is_linear \
            and res.max_strain > SMALL_STRAIN_LIMIT:
        warn(small_strain_warning(res.step, res.max_strain))
        return True
    return warned


def _single_pass_message(res, max_contact_iterations: int) -> str:
    return (f"warning: step {res.step}: source surface nodes end up to "
            f"{res.max_penetration * 1e3:.4g} mm inside the target: "
            f"run.max_contact_iterations = {max_contact_iterations} "
            "(the paper's single pass) does not detect again after the solve; "
            "history.csv's max_penetration has each step's depth; raise it for "
            "a result without penetration")


def _no_contact_message(closest: list[float], dt: float) -> str:
    """The end-of-run line when no step had contact: the closest approach reached."""
    d, k = closest
    where = (f"{d * 1e3:.4g} mm at t = {k * dt:g} s (step {int(k)})" if np.isfinite(d)
             else "unknown")
    return (f"warning: the bodies never touched: no step had contact; the closest distance "
            f"of a source surface node to the target was {where}; check the units (metres) "
            "and the direction of the motion")
