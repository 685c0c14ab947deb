"""The control channel of a distributed run: start, agreement, and the end of every rank.

Rank 0 runs the scenario with its output (``stepping.run.run_scenario``); the other ranks
("workers") run the same steps without output. The channel is a duplicate of
``COMM_WORLD`` used only here, with point-to-point messages that are polled, never waited
on without a deadline:

- ``READY`` (0 -> each worker): rank 0 has prepared OUT, read a saved state (sent along)
  and built the run; the workers build theirs and step. Rank 0 sends ``VERDICT`` instead
  when it stopped before that (bad input: nothing was started).
- ``DONE`` (worker -> 0): ``(exit code, one-line message)`` when the worker's run ended,
  sent at once on a failure.
- ``VERDICT`` (0 -> each worker): the exit code of the run; the worker then exits with it,
  silently (rank 0 prints the one line).

A failure on one rank alone leaves the others in a PETSc collective that will never
complete. Rank 0 watches for ``DONE`` messages in a thread (MPI_THREAD_MULTIPLE); when a
worker failed and rank 0 has not finished ``GRACE_SECONDS`` later, rank 0 prints the
worker's line and calls ``MPI_Abort`` with its exit code (mpirun ends every rank). When
rank 0 fails alone, it waits ``END_SECONDS`` for the workers' ``DONE`` and aborts the same
way. A run in which every rank fails alike (the steps are the same computation on every
rank: a ``RunFailure`` of the physics) ends without abort: every rank reaches the end.
"""

from __future__ import annotations

import hashlib
import sys
import threading
import time
from typing import Any

import numpy as np

from tetcontact.errors import RunFailure, TetcontactError

__all__ = ["Channel", "Coordinator", "RankFailure", "GRACE_SECONDS", "END_SECONDS",
           "one_line", "exit_code_of"]

READY, DONE, VERDICT = 21, 22, 23
GRACE_SECONDS = 5.0
"""After a worker's failure: how long rank 0's run may still take to reach its end."""
END_SECONDS = 20.0
"""After rank 0's end: how long it waits for every worker's ``DONE``."""
_POLL = 0.02  # seconds between polls


class RankFailure(TetcontactError):
    """A failure reported by another rank, raised on rank 0 with that rank's exit code."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = int(exit_code)


def one_line(exc: BaseException) -> str:
    """The one-line message of an exception, as the command line prints it."""
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted"
    if isinstance(exc, MemoryError):
        return "out of memory (try a coarser mesh or more ranks)"
    text = " ".join(str(exc).split()) or "(no message)"
    if isinstance(exc, TetcontactError):
        return text
    return f"internal error: {type(exc).__name__}: {text}"


def exit_code_of(exc: BaseException) -> int:
    """The command line's exit code for an exception (docs/reliability.md)."""
    if isinstance(exc, TetcontactError):
        return int(exc.exit_code)
    if isinstance(exc, KeyboardInterrupt):
        return 130
    if isinstance(exc, MemoryError):
        return 3
    return 1


def _wait(req, deadline: float | None):
    """Poll a request until it completes (its message) or the deadline passes (None)."""
    while True:
        done, msg = req.test()
        if done:
            return True, msg
        if deadline is not None and time.monotonic() > deadline:
            return False, None
        time.sleep(_POLL)


class Channel:
    """The control communicator of one run (collective to create: every rank)."""

    def __init__(self) -> None:
        from mpi4py import MPI

        self.MPI = MPI
        self.world = MPI.COMM_WORLD
        self.comm = self.world.Dup()
        self.rank, self.size = self.comm.Get_rank(), self.comm.Get_size()
        self.threads = MPI.Query_thread() == MPI.THREAD_MULTIPLE
        self._ready_sent = False
        self._done: dict[int, tuple[int, str]] = {}
        self._lock = threading.Lock()
        self._main_done = threading.Event()
        self._watch: threading.Thread | None = None
        self._pending = None  # the watcher's posted receive

    # ----------------------------------------------------------------- rank 0
    def watch(self) -> None:
        """Rank 0: watch for workers' ``DONE`` while the run goes on (a thread)."""
        if self.threads and self.size > 1:
            self._watch = threading.Thread(target=self._watcher, daemon=True)
            self._watch.start()

    def _watcher(self) -> None:
        MPI = self.MPI
        while not self._main_done.is_set():
            status = MPI.Status()
            if not self.comm.Iprobe(source=MPI.ANY_SOURCE, tag=DONE, status=status):
                time.sleep(_POLL)
                continue
            src = status.Get_source()
            code, msg = self.comm.recv(source=src, tag=DONE)
            with self._lock:
                self._done[src] = (code, msg)
            if code == 0:
                continue
            deadline = time.monotonic() + GRACE_SECONDS
            while time.monotonic() < deadline:
                if self._main_done.wait(_POLL):
                    return
            # rank 0 is held in a collective the failed rank will never join
            self.abort(code, f"rank {src}: {msg}")

    def ready(self, saved: Any) -> None:
        """Rank 0: the run is built; the workers may start (with the saved state)."""
        for r in range(1, self.size):
            self.comm.send(("ready", saved), dest=r, tag=READY)
        self._ready_sent = True

    def finish(self, code: int, message: str | None) -> tuple[int, str | None]:
        """Rank 0, at the end of its run: gather every worker's end, decide the run's
        exit code and message (rank 0's own failure first, else the lowest failed
        rank's), send it to the workers. Aborts when a worker does not end in time."""
        self._main_done.set()
        if self._watch is not None:
            self._watch.join()
        if not self._ready_sent:  # nothing was started: the workers only wait for this
            self._send_verdict(code)
            return code, message
        deadline = time.monotonic() + END_SECONDS
        for r in range(1, self.size):
            with self._lock:
                have = r in self._done
            if have:
                continue
            ok, msg = _wait(self.comm.irecv(source=r, tag=DONE), deadline)
            if not ok:  # held in a collective: rank 0 left it
                self.abort(code or 3, message or f"rank {r} did not finish")
            self._done[r] = msg
        if code == 0:
            failed = sorted(r for r, (c, _) in self._done.items() if c != 0)
            if failed:
                code, msg = self._done[failed[0]]
                message = f"rank {failed[0]}: {msg}"
        self._send_verdict(code)
        return code, message

    def _send_verdict(self, code: int) -> None:
        for r in range(1, self.size):
            self.comm.send(("verdict", code), dest=r, tag=READY if not self._ready_sent
                           else VERDICT)

    def abort(self, code: int, message: str) -> None:
        """Print the run's one line (rank 0) and end every rank (``MPI_Abort``)."""
        if self.rank == 0:
            print(f"tetcontact: error: {message}", file=sys.stderr, flush=True)
        sys.stdout.flush()
        self.world.Abort(int(code) or 1)

    # ----------------------------------------------------------------- workers
    def wait_ready(self) -> tuple[str, Any]:
        """Worker: ``("ready", saved)`` or ``("verdict", code)`` from rank 0."""
        return _wait(self.comm.irecv(source=0, tag=READY), None)[1]

    def done(self, code: int, message: str) -> int:
        """Worker: report the end of its run; the run's exit code from rank 0."""
        self.comm.send((int(code), message), dest=0, tag=DONE)
        ok, msg = _wait(self.comm.irecv(source=0, tag=VERDICT), None)
        return int(msg[1])


class Coordinator:
    """What ``run_scenario`` calls on rank 0 (and the worker loop on the others)."""

    def __init__(self, channel: Channel) -> None:
        self.channel = channel

    def ready(self, saved: Any) -> None:
        if self.channel.rank == 0:
            self.channel.ready(saved)

    def agree(self, res) -> None:
        """Every rank, after every step: the same contact set and positions everywhere
        (an ``allgather`` of their digests), else ``RunFailure`` on every rank."""
        h = hashlib.sha256(np.ascontiguousarray(res.contact, dtype=bool).tobytes())
        h.update(np.ascontiguousarray(res.points, dtype=np.float64).tobytes())
        digests = self.channel.world.allgather(h.hexdigest())
        if len(set(digests)) > 1:
            raise RunFailure(f"step {res.step}: the MPI ranks disagree on the contact set "
                             f"or the positions ({len(set(digests))} different states); the "
                             "distributed run cannot continue")
