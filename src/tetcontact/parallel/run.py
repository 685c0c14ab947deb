"""``mpirun -n P tetcontact run SCENARIO.toml -o OUT``: one run over P ranks.

The design of docs/scaling.md: every rank holds the whole source mesh, the (replicated)
rigid target and the stepping logic; every rank partitions the mesh's nodes (METIS, the
same parts everywhere; rank 0's are compared) and assembles only its own elements
(``solve/distributed.py``), whose rows go to their owners in PETSc's matrix
(``solve/petsc.py``: ``PetscSolver.factor_sum``); CG + GAMG solve, every rank receives
the whole solution; contact detection and projection run per rank on its own surface
nodes, summed, so every rank takes the same contact decisions; after each step the ranks
check that they agree (``Coordinator.agree``). Every rank writes its VTU piece of each
step; rank 0 writes every other file (the ``.pvtu`` once every piece is on disk).
``--resume`` needs the same rank count (the partition, hence the round-off, depends on
it); another count is refused with one line.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from tetcontact.errors import InputError, RunFailure
from tetcontact.parallel.ranks import (
    Channel,
    Coordinator,
    RankFailure,
    Stopped,
    exit_code_of,
    one_line,
)
from tetcontact.scenario import Scenario

__all__ = ["run_distributed", "mpi_world_size", "mpi_world_rank"]


def _launcher_value(names: tuple[str, ...], default: int) -> int:
    import os

    for var in names:
        if os.environ.get(var, "").isdigit():
            return int(os.environ[var])
    return default


def mpi_world_size() -> int:
    """Ranks this process was started among by ``mpirun`` (1 without it), read from the
    launcher's environment (Open MPI, MPICH/Hydra) so that a serial run never imports
    MPI."""
    return _launcher_value(("OMPI_COMM_WORLD_SIZE", "PMI_SIZE"), 1)


def mpi_world_rank() -> int:
    """This process's rank (0 without ``mpirun``), from the launcher's environment."""
    return _launcher_value(("OMPI_COMM_WORLD_RANK", "PMI_RANK"), 0)


def _distributed_scenario(scenario: Scenario) -> Scenario:
    """``run.solver`` of a run on several ranks: "auto" means "petsc"; another backend
    would solve the whole system on every rank (refused)."""
    solver = scenario.run.solver
    if solver == "auto":
        return dataclasses.replace(scenario, run=dataclasses.replace(scenario.run,
                                                                     solver="petsc"))
    if solver != "petsc":
        raise InputError(f"run.solver = {solver!r} cannot run on several MPI ranks; use "
                         f"\"petsc\" or \"auto\" ({scenario.path.name})")
    return scenario


def run_distributed(scenario: Scenario, out: Path, *, overwrite: bool = False,
                    quiet: bool = False, resume: bool = False, threads: int | None = None):
    """Run ``scenario`` on every rank of ``COMM_WORLD``; every rank calls this.

    ``threads`` as ``run_scenario``'s; when neither it, ``run.threads`` nor the environment
    sets a count, every rank runs one thread (the ranks share the cores).

    Returns rank 0's ``RunOutcome``, or on the other ranks the run's exit code (int).

    Raises (rank 0 only; the other ranks return the code and print nothing):
        InputError, RunFailure, Interrupted: as ``run_scenario``, or ``RankFailure`` with
        another rank's message and exit code.
    """
    from tetcontact.solve.petsc import petsc_available

    if not petsc_available():
        from tetcontact.solve.petsc import INSTALL_HINT

        raise InputError(f"an MPI run needs the petsc backend; {INSTALL_HINT}")
    import os

    import mpi4py.MPI  # noqa: F401 - before petsc4py: MPI initialized with threads

    from tetcontact.solve.petsc import petsc_module, set_checkpoint
    from tetcontact.solve.threads import ENV_VARIABLES

    petsc_module()  # PetscInitialize is collective: every rank, now

    if threads is None and scenario.run.threads is None and \
            not any(os.environ.get(n, "").strip() for n in ENV_VARIABLES):
        threads = 1
    channel = Channel()
    scenario = _distributed_scenario(scenario)
    coord = Coordinator(channel)
    set_checkpoint(channel.checkpoint)  # before every PETSc collective
    try:
        if channel.rank == 0:
            return _rank0(scenario, Path(out), overwrite, quiet, resume, channel, coord,
                          threads)
        return _worker(scenario, Path(out), channel, coord, threads)
    finally:
        set_checkpoint(None)


def _rank0(scenario, out, overwrite, quiet, resume, channel, coord, threads):
    from tetcontact.stepping.run import run_scenario

    try:
        outcome = run_scenario(scenario, out, overwrite=overwrite, quiet=quiet, resume=resume,
                               coordinator=coord, threads=threads)
    except BaseException as exc:
        channel.finish(exit_code_of(exc), one_line(exc))
        raise
    code, message = channel.finish(0, None)
    if code:
        raise RankFailure(message, code)
    return outcome


def _worker(scenario, out, channel, coord, threads) -> int:
    kind, payload = channel.wait_ready()
    if kind == "verdict":
        return int(payload)
    try:
        return _step_without_output(scenario, out, channel, coord, threads, kind, payload)
    except Stopped as stop:  # another rank failed: rank 0 reports it
        return channel.done(stop.code, "stopped")
    except BaseException as exc:  # noqa: BLE001 - every failure goes to rank 0
        return channel.done(exit_code_of(exc), one_line(exc))


def _build_ahead(scenario, out, saved, guard, channel, coord):
    """A worker's run built while rank 0 builds its own (from its "reading" on), so that
    the ranks build at the same time instead of one after the other: its meshes read
    (files and meshes already in the cache only: a mesh to generate is generated by rank
    0 alone, into the cache, and read from there after "ready"), its bodies set up, the
    node partition computed here (METIS is deterministic: rank 0's, which "ready" brings,
    is compared with it). None when something is missing or fails, or when rank 0 has
    sent a message meanwhile (a verdict: the run ends): the run is then built after
    "ready", where a failure is reported as before (rank 0 reads the same input)."""
    from tetcontact.stepping import run as driver
    from tetcontact.stepping.build import read_meshes
    from tetcontact.stepping.common import Timers

    try:
        meshed = read_meshes(scenario, cached_only=True)
        if meshed is None or channel.message_waiting():
            return None
        return driver.build_run(scenario, out, saved, guard, Timers(), coord, meshed)
    except Exception:  # noqa: BLE001 - built again after "ready", which reports it
        return None


def _step_without_output(scenario, out, channel, coord, threads, kind, payload) -> int:
    """The steps of ``run_scenario`` without a session: the same stepper, built from the
    same meshes and the saved state rank 0 read; the only files written here are this
    rank's VTU pieces (``io.results.PieceWriter``), each confirmed to rank 0, which
    lists the step's ``.pvtu`` only when every piece is on disk. ``kind``, ``payload``:
    rank 0's first message, "reading" with the saved state: the run is built ahead
    (``_build_ahead``), then "ready" with rank 0's partition or "verdict" awaited.
    Returns the run's exit code (from rank 0)."""
    from tetcontact.io.results import source_pvtu_name
    from tetcontact.solve.base import single_threaded_blas
    from tetcontact.solve.threads import using_threads
    from tetcontact.stepping import run as driver
    from tetcontact.stepping.common import Timers

    choice = driver.run_threads(scenario, threads)
    with driver.SignalGuard() as guard, single_threaded_blas(), \
            using_threads(choice.threads):
        if kind != "reading":
            raise RunFailure(f"rank {channel.rank} expected rank 0's start, got {kind!r}")
        saved = payload
        # rank 0 builds its run: this rank builds its own meanwhile
        problem = _build_ahead(scenario, out, saved, guard, channel, coord)
        kind, parts = channel.wait_ready()
        if kind == "verdict":
            return int(parts)
        if kind != "ready":
            raise RunFailure(f"rank {channel.rank} expected rank 0's start, got {kind!r}")
        if problem is not None and not coord.same_parts(parts):
            problem = None  # not rank 0's partition: built again with it
        coord.received(parts)
        if problem is None:
            problem = driver.build_run(scenario, out, saved, guard, Timers(), coord)
        stepper = problem.stepper
        if saved is not None:
            driver.load_saved_state(stepper, saved, out, scenario.path.name)
        pieces = coord.pieces() or {}
        # the bodies written in pieces, in the order rank 0's session writes them
        bodies = [b for b in problem.deformable if b in pieces]
        run = scenario.run
        snapshots = {int(round(t / run.dt)) for t in run.snapshots}

        def write(k: int, fields) -> None:
            for b in bodies:  # the reference coordinates, as the serial writer
                pieces[b].write(out, k, source_pvtu_name(k, b),
                                problem.deformable[b].points, *fields(b))

        # the collectives of rank 0's session, in its order: the step's pieces, what
        # its commit gathers (a snapshot's von Mises), the state (a stepper gathers
        # what rank 0 saves of it)
        if saved is None:  # step 0, as rank 0's session.open
            write(0, problem.rest_fields)
            stepper.state()
        for k in range(stepper.step + 1, run.steps + 1):
            driver.begin_step(stepper, k)
            res = stepper.advance()
            coord.agree(res)
            if bodies and driver.writes_vtu(run, k):
                write(k, problem.step_fields(res).__getitem__)
            problem.gather_for_commit(res, k in snapshots)
            stepper.state()
    return channel.done(0, "")
