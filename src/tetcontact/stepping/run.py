"""Run a scenario: build the bodies, step, write every completed step, never lose one.

One driver for 1 ... N bodies: :func:`build_run` sets up every body once
(``stepping/build.py``) and hands them to the formulation's run hook (its registry
entry's ``run``: ``stepping/target_problem.py`` for a body against a rigid target,
``stepping/mortar_problem.py`` for dual mortar), which gives the scenario's
:class:`~tetcontact.stepping.session.RunProblem`; the loop steps its stepper and commits
every step through one :class:`~tetcontact.stepping.session.RunSession`.

Guarantees (docs/reliability.md): bad input is refused before the first step with one
:class:`InputError` line; a failure during the run (:class:`RunFailure`, an I/O error, a
signal) keeps every completed step, writes ``summary.json`` with the status and the last
good step, and leaves OUT consistent; ``resume=True`` continues from the last completed
step and gives the same numbers as an uninterrupted run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tetcontact.errors import InputError
from tetcontact.scenario import Scenario, locking_warnings
from tetcontact.solve.threads import LoadFollower
from tetcontact.stepping.base import Stepper, StepperState
from tetcontact.stepping.build import set_up_bodies
from tetcontact.stepping.certificate import enforce
from tetcontact.stepping.common import Timers
from tetcontact.stepping.outdir import prepare_output_dir
from tetcontact.stepping.resume import (
    check_history_header,
    load_resume,
    load_saved_state,
    scenario_fingerprint,
    scenario_hash,
)
from tetcontact.stepping.session import Interrupted, RunProblem, RunSession, note
from tetcontact.stepping.signals import SignalGuard

__all__ = ["Interrupted", "RunOutcome", "SignalGuard", "begin_step", "build_run",
           "load_saved_state", "prepare_output_dir", "run_scenario", "run_threads", "writes_vtu"]


@dataclass
class RunOutcome:
    status: str
    steps_completed: int
    summary: dict[str, Any]
    out: Path


def build_run(scenario: Scenario, out: Path, saved: tuple[StepperState, dict] | None,
              guard: SignalGuard, timers: Timers, coordinator: Any = None,
              meshed: Any = None) -> RunProblem:
    """The scenario's bodies, every check before the first step, and its stepper.

    Args:
        scenario: The validated scenario.
        out: The output folder (messages).
        saved: The saved state being resumed (its meshes are checked), or None.
        guard: The run's signal guard (a signal while meshing stops at once).
        timers: The run's timers.
        coordinator: A distributed run's ``parallel.ranks.Coordinator``
            (``share(mesh)``: this rank's elements), or None.
        meshed: The meshes and surfaces already read (``stepping.build.read_meshes``),
            or None.
    """
    if coordinator is not None:  # rank 0: the workers build their run meanwhile
        coordinator.reading(saved)
    # every body set up once, the same way; the formulation's hook does the rest
    bodies = set_up_bodies(scenario, out, saved, guard, timers, meshed)
    problem = bodies.formulation.run_hook()(bodies, coordinator)
    if scenario.run.thermal is not None:  # the temperature field (stepping/thermomechanics.py)
        from tetcontact.stepping.thermomechanics import wrap_thermal

        problem = wrap_thermal(problem, scenario, begin_step, coordinator)
    return problem


def writes_vtu(run, k: int) -> bool:
    """Whether step ``k`` writes its VTUs (``run.output_every``, the last step, the
    snapshot steps)."""
    return (k % run.output_every == 0 or k == run.steps
            or k in {int(round(t / run.dt)) for t in run.snapshots})


def begin_step(stepper: Stepper, k: int) -> None:
    """Make step ``k`` depend only on the saved state, so that a resumed run repeats the
    arithmetic of an uninterrupted one bit for bit.

    pyamg estimates spectral radii from ``np.random`` vectors, so the global generator is
    seeded per step. Solver state carried over from the previous step (an AMG hierarchy
    built on an earlier matrix, a warm start) is dropped (``reset_solver_state()``).
    """
    np.random.seed(k)  # noqa: NPY002 - pyamg draws from the legacy global generator
    stepper.reset_solver_state()


def run_threads(scenario: Scenario, threads: int | None):
    """The run's thread choice (``solve.threads.ThreadChoice``): ``threads`` (the
    command line's ``--threads``) over ``run.threads`` (``choose_threads``)."""
    from tetcontact.solve.threads import choose_threads

    return (choose_threads(threads, "--threads") if threads is not None
            else choose_threads(scenario.run.threads, "run.threads"))


def run_scenario(scenario: Scenario, out: Path, *, overwrite: bool = False, quiet: bool = False,
                 resume: bool = False, coordinator: Any = None,
                 threads: int | None = None) -> RunOutcome:
    """Run ``scenario`` writing into ``out``.

    ``coordinator`` (``parallel.run``, rank 0 of an MPI run): ``ready()`` once the
    run is built (before the first step), ``agree(res)`` after every step.

    ``threads`` (the command line's ``--threads``) overrides ``run.threads``; without
    either, ``TETCONTACT_THREADS`` / ``NUMBA_NUM_THREADS`` or the free cores
    (``solve.threads.choose_threads``), re-checked between steps (``LoadFollower``). The
    results are the same bits for any count.

    Raises:
        InputError: bad input found before the first step.
        RunFailure: a physical/numerical failure or an I/O error (completed steps kept,
            summary written).
        Interrupted: SIGINT/SIGTERM (completed steps kept, summary written).
    """
    from tetcontact.solve.base import single_threaded_blas
    from tetcontact.solve.threads import using_threads

    choice = run_threads(scenario, threads)
    rng_state = np.random.get_state()  # noqa: NPY002 - restored: the caller's generator
    try:
        with SignalGuard() as guard, single_threaded_blas(), using_threads(choice.threads):
            return _run(scenario, Path(out), overwrite, quiet, resume, guard, coordinator,
                        choice)
    finally:
        np.random.set_state(rng_state)  # noqa: NPY002


def _run(scenario: Scenario, out: Path, overwrite: bool, quiet: bool, resume: bool,
         guard: SignalGuard, coordinator: Any = None, threads: Any = None) -> RunOutcome:
    """The run, holding the output folder's lock from before the saved state is read (or
    OUT cleared) until the last file is written."""
    if resume and overwrite:
        raise InputError("resume=True and overwrite=True contradict each other; give one "
                         "(run_scenario arguments)")
    lock = prepare_output_dir(out, overwrite, resume)
    try:
        saved = load_resume(out, scenario) if resume else None
        return _run_locked(scenario, out, quiet, saved, guard, coordinator, threads)
    finally:
        if lock is not None:
            lock.release()


def _run_locked(scenario: Scenario, out: Path, quiet: bool,
                saved: tuple[StepperState, dict[str, Any]] | None,
                guard: SignalGuard, coordinator: Any = None,
                threads: Any = None) -> RunOutcome:
    t_start = time.perf_counter()
    timers = Timers()
    name = scenario.path.name
    fingerprint = scenario_fingerprint(scenario)
    problem = build_run(scenario, out, saved, guard, timers, coordinator)
    stepper, run = problem.stepper, scenario.run
    session = RunSession(out, problem, {
        "scenario_sha256": scenario_hash(fingerprint), "fingerprint": fingerprint,
        "meshes": problem.mesh_fingerprints()}, guard, timers,
        {int(round(t / run.dt)): t for t in run.snapshots}, quiet, t_start)
    if saved is not None:
        load_saved_state(stepper, saved, out, name)
        if not check_history_header(out, problem.header, name):
            note(f"history.csv in {out} has the [[bodies]] columns of an older tetcontact "
                 f"(contact_nodes, force_x, ...); its rows are rewritten with the pair's "
                 f"names ({problem.header[2]}, ...)")
        session.resume(saved[1])
    share = None if coordinator is None else coordinator.last_share
    if share is not None:
        session.pieces = coordinator.pieces()
    follower = None if threads is None else LoadFollower(threads)
    # "counts": the follower's list itself, so each summary written shows the counts so far
    problem.set_run_info(session.start if saved is not None else None,
                         None if threads is None else
                         dict(threads.as_dict(), counts=follower.counts),
                         None if share is None else dict(share.stats))
    if coordinator is not None:
        coordinator.ready()
    for w in locking_warnings(scenario):  # once per run (a resumed run has it already)
        if w not in session.warnings:
            session.warn(w)
    with session.recording_failures(), guard.deferring():
        session.open(saved is not None, name)
        session.show_progress(run.steps)
        for k in range(session.start + 1, run.steps + 1):
            if guard.hit is not None:
                raise KeyboardInterrupt
            if follower is not None:  # the free cores again (same bits for any count)
                follower.before_step()
            begin_step(stepper, k)
            res = stepper.advance()
            if coordinator is not None:
                coordinator.agree(res)
            enforce(res.certificate, stepper.certificate_tolerances, res.step)
            if res.step != k:
                raise RuntimeError(f"stepper reported step {res.step}, expected {k}")
            session.commit(res, writes_vtu(run, k))
            session.progress(res)
        session.complete()
    return RunOutcome("done", session.committed, session.last_summary, out)
