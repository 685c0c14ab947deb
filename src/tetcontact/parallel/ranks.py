"""The control channel of a distributed run: start, checkpoints, and the end of every rank.

Rank 0 runs the scenario with its output (``stepping.run.run_scenario``); the other ranks
("workers") run the same steps without output. The channel is a duplicate of
``COMM_WORLD`` used only here, with point-to-point messages that are polled (a rank
waiting on it stays in Python and keeps watching for failures):

- ``CTRL`` (0 -> each worker): ``("reading", saved)`` when rank 0 starts reading the
  meshes (its checks of the scenario, OUT and a saved state passed; the saved state
  sent along): the workers read theirs and build their run meanwhile; ``("ready",
  parts)`` once rank 0 has built the run (its node partition; sent without waiting for
  the workers to receive it): the workers step (a worker that could not build ahead, or
  whose partition differs, builds now);
  ``("go", seq)`` at a checkpoint; ``("verdict", code)``: stop and exit with ``code``,
  silently (rank 0 prints the one line).
- ``ARRIVE`` (worker -> 0): ``(seq, payload)`` at checkpoint ``seq``.
- ``DONE`` (worker -> 0): ``(exit code, one-line message)`` when the worker's run ended,
  at once on a failure.

Checkpoints (``Channel.checkpoint``) come before every PETSc factorization and solve
(``solve.petsc.set_checkpoint``) and after every step (``Coordinator.agree``, with a
digest of the contact set and the positions as payload, compared by rank 0). A rank that
fails never reaches the next checkpoint but sends ``DONE``; rank 0, waiting at that
checkpoint, raises ``RankFailure`` (its session records the failure as in serial), and
its verdict reaches every worker waiting at the checkpoint: no rank is left in a PETSc
collective, every rank exits with the code, one line from rank 0. If a rank fails inside
PETSc, or between a checkpoint and the collective that follows, the others cannot be
reached: after ``END_SECONDS`` without a verdict the failed rank prints its line (naming
its rank) and calls ``MPI_Abort`` (mpirun ends every rank); rank 0 does the same when a
worker does not end within ``END_SECONDS`` of rank 0's end.
"""

from __future__ import annotations

import hashlib
import sys
import time
from typing import Any

import numpy as np

from tetcontact.errors import RunFailure, TetcontactError

__all__ = ["Channel", "Coordinator", "RankFailure", "Stopped", "END_SECONDS", "one_line",
           "exit_code_of"]

CTRL, ARRIVE, DONE = 21, 22, 23
END_SECONDS = 20.0
"""How long a rank waits for the others at the end before it aborts them all."""
_POLL = 0.0005  # seconds between polls


class Stopped(BaseException):
    """A worker told by rank 0 to stop (another rank failed); carries the exit code."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = int(code)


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


class Channel:
    """The control communicator of one run (collective to create: every rank)."""

    def __init__(self) -> None:
        from mpi4py import MPI

        self.MPI = MPI
        self.world = MPI.COMM_WORLD
        self.comm = self.world.Dup()
        self.rank, self.size = self.comm.Get_rank(), self.comm.Get_size()
        self.seq = 0
        self._ready_sent = False
        self._sending: list = []  # rank 0: the "ready" sends not yet received
        self._reading_sent = False
        self._verdict_sent = False
        self._verdict: int | None = None  # a worker: the code rank 0 sent
        self._done: dict[int, tuple[int, str]] = {}

    def _probe(self, source: int, tag: int) -> int | None:
        """The source of a waiting message (``source`` may be ANY_SOURCE), or None."""
        status = self.MPI.Status()
        if self.comm.Iprobe(source=source, tag=tag, status=status):
            return status.Get_source()
        return None

    # ----------------------------------------------------------------- rank 0
    def reading(self, saved: Any) -> None:
        """Rank 0: its checks before the meshes passed, it reads them now: the workers
        may read theirs and build their run (once; before ``ready``), with the saved
        state."""
        if not self._reading_sent:
            for r in range(1, self.size):
                self.comm.send(("reading", saved), dest=r, tag=CTRL)
            self._reading_sent = True

    def ready(self, parts: Any) -> None:
        """Rank 0: the run is built; the workers may start (with rank 0's node
        partition). Sent without waiting: a worker still building ahead receives it when
        it is done, while rank 0 goes on (its step 0); the sends are completed at the
        next checkpoint or at the end."""
        self._sending = [self.comm.isend(("ready", parts), dest=r, tag=CTRL)
                         for r in range(1, self.size)]
        self._ready_sent = True

    def _complete_sends(self) -> None:
        """Rank 0: wait for the receipt of the non-blocking "ready" sends, polling for a
        worker's failure (a worker that failed receives it in ``done``)."""
        while self._sending:
            self._take_done()
            if self.MPI.Request.Testall(self._sending):
                self._sending = []
            else:
                time.sleep(_POLL)

    def _take_done(self) -> None:
        """Rank 0: read every waiting ``DONE``; a failure raises ``RankFailure``."""
        while (src := self._probe(self.MPI.ANY_SOURCE, DONE)) is not None:
            code, msg = self.comm.recv(source=src, tag=DONE)
            self._done[src] = (code, msg)
            if code == 0:
                msg, code = "ended before the others (the ranks' steps differ)", 3
            raise RankFailure(f"rank {src}: {msg}", code)

    def checkpoint(self, payload: Any = None, compare: bool = True) -> list | None:
        """Every rank, at the same points of the run: rank 0 waits for every worker
        (watching for their failures), compares the payloads (``compare``), and lets
        them go on. Returns on rank 0 every rank's payload (by rank), else None."""
        if self.size == 1:
            return [payload]
        self.seq += 1
        if self.rank == 0:
            self._complete_sends()
            got: dict[int, Any] = {}
            while len(got) < self.size - 1:
                self._take_done()
                for r in range(1, self.size):
                    if r not in got and self._probe(r, ARRIVE) is not None:
                        seq, value = self.comm.recv(source=r, tag=ARRIVE)
                        if seq != self.seq:
                            raise RunFailure(f"rank {r} is at checkpoint {seq}, rank 0 at "
                                             f"{self.seq}: the ranks' steps differ")
                        got[r] = value
                if len(got) < self.size - 1:
                    time.sleep(_POLL)
            if compare and payload is not None and any(v != payload for v in got.values()):
                bad = sorted(r for r, v in got.items() if v != payload)
                raise RunFailure(f"rank(s) {', '.join(map(str, bad))} disagree with rank 0 "
                                 f"on {payload[0]}; the distributed run cannot continue")
            for r in range(1, self.size):
                self.comm.send(("go", self.seq), dest=r, tag=CTRL)
            return [payload, *(got[r] for r in range(1, self.size))]
        self.comm.send((self.seq, payload), dest=0, tag=ARRIVE)
        kind, value = self._wait_ctrl()
        if kind == "verdict":
            self._verdict = int(value)
            raise Stopped(value)
        if kind != "go" or value != self.seq:
            raise RunFailure(f"rank {self.rank} expected checkpoint {self.seq}, got "
                             f"{kind} {value}")
        return None

    def finish(self, code: int, message: str | None) -> tuple[int, str | None]:
        """Rank 0, at the end of its run: the run's exit code and message (rank 0's own
        failure first, else the lowest failed rank's), sent to every worker; aborts when
        a worker does not end in time."""
        if self.size == 1:
            return code, message
        if not self._ready_sent or code != 0:  # stop the workers where they are
            self._send_verdict(code)
        deadline = time.monotonic() + END_SECONDS
        if self._ready_sent:
            while len(self._done) < self.size - 1:
                src = self._probe(self.MPI.ANY_SOURCE, DONE)
                if src is not None:
                    self._done[src] = self.comm.recv(source=src, tag=DONE)
                    continue
                if time.monotonic() > deadline:
                    missing = sorted(set(range(1, self.size)) - set(self._done))
                    self.abort(code or 3, message or f"rank(s) {missing} did not finish")
                time.sleep(_POLL)
            # every worker has ended, each having received "ready" first (in order)
            self.MPI.Request.Waitall(self._sending)
            self._sending = []
        if code == 0:
            failed = sorted(r for r, (c, _) in self._done.items() if c != 0)
            if failed:
                code, msg = self._done[failed[0]]
                message = f"rank {failed[0]}: {msg}"
        if not self._verdict_sent:
            self._send_verdict(code)
        return code, message

    def _send_verdict(self, code: int) -> None:
        for r in range(1, self.size):
            self.comm.send(("verdict", int(code)), dest=r, tag=CTRL)
        self._verdict_sent = True

    def abort(self, code: int, message: str) -> None:
        """Print the run's one line and end every rank (``MPI_Abort``)."""
        print(f"tetcontact: error: {message}", file=sys.stderr, flush=True)
        sys.stdout.flush()
        self.world.Abort(int(code) or 1)

    # ----------------------------------------------------------------- workers
    def _wait_ctrl(self, deadline: float | None = None) -> tuple[str, Any] | None:
        while self._probe(0, CTRL) is None:
            if deadline is not None and time.monotonic() > deadline:
                return None
            time.sleep(_POLL)
        return self.comm.recv(source=0, tag=CTRL)

    def message_waiting(self) -> bool:
        """Worker: whether a message of rank 0 is waiting (a verdict that ends the
        build ahead)."""
        return self._probe(0, CTRL) is not None

    def wait_ready(self) -> tuple[str, Any]:
        """Worker: rank 0's next message: first ``("reading", saved)`` (rank 0 reads
        its meshes) or ``("verdict", code)``, then ``("ready", parts)`` or ``("verdict",
        code)``."""
        return self._wait_ctrl()

    def done(self, code: int, message: str) -> int:
        """Worker: report the end of its run; the run's exit code from rank 0."""
        self.comm.send((int(code), message), dest=0, tag=DONE)
        if self._verdict is not None:
            return self._verdict
        while True:
            got = self._wait_ctrl(time.monotonic() + END_SECONDS if code else None)
            if got is None:  # rank 0 is held where this rank cannot reach it
                self.abort(code, f"rank {self.rank}: {message}")
            if got[0] == "verdict":
                return int(got[1])


class Coordinator:
    """What ``run_scenario`` calls on rank 0 (and the worker loop on the others)."""

    def __init__(self, channel: Channel) -> None:
        self.channel = channel
        self._parts: tuple[np.ndarray, dict] | None = None  # node parts, their cut
        self.last_share = None
        # the bodies written in pieces: (name, whole cells, this rank's own cells)
        self._piece_bodies: list[tuple[str, np.ndarray, np.ndarray]] = []

    def reading(self, saved: Any) -> None:
        """Rank 0: it reads the meshes now; the workers read theirs and build their run
        at the same time (with the saved state)."""
        if self.channel.rank == 0:
            self.channel.reading(saved)

    def ready(self) -> None:
        """Rank 0: start the workers with its node partition (the saved state went with
        "reading")."""
        if self.channel.rank == 0:
            self.channel.ready(self._parts)

    def same_parts(self, theirs: Any) -> bool:
        """A worker that built its run ahead: whether the node partition it computed is
        rank 0's (``theirs``, from "ready")."""
        if self._parts is None or theirs is None:
            return self._parts is None and theirs is None
        return bool(np.array_equal(self._parts[0], theirs[0]))

    def received(self, theirs: Any) -> None:
        """A worker: rank 0's node partition (from "ready") is the one ``share`` uses
        from now on."""
        self._parts = theirs

    def share(self, mesh, name: str = "source"):
        """This rank's elements of ``mesh`` (``solve.distributed``), with the channel's
        checkpoint before every sum. Every rank partitions the nodes here unless it has
        rank 0's parts (no communication; ``ready`` sends rank 0's, a worker that built
        ahead compares them with its own). ``name``: the body's (its VTUs are written in
        pieces)."""
        from tetcontact.solve.distributed import partition_nodes_of_cells, share_elements

        if self._parts is None:
            self._parts = partition_nodes_of_cells(mesh.cells, mesh.n_points,
                                                   self.channel.size)
        parts, stats = self._parts
        if parts.shape != (mesh.n_points,):
            raise RunFailure(f"rank {self.channel.rank}: the partition has {parts.size} "
                             f"nodes, the mesh {mesh.n_points}")
        self.last_share = share_elements(mesh.cells, parts, self.channel.world,
                                         self.channel.checkpoint, stats)
        self._piece_bodies = [(name, mesh.cells, self.last_share.elements)]
        return self.last_share

    def share_bodies(self, meshes, names=None):
        """This rank's elements of several deformable bodies, numbered in turn (the
        ``model.DofMap``'s order; ``solve.distributed.share_bodies``): each body's nodes
        partitioned by themselves (every rank, as ``share``'s; rank 0's sent by ``ready``).
        ``names`` (the bodies'): every body's VTUs are then written in pieces (each rank
        its own elements of each body); None: no pieces."""
        from tetcontact.solve.distributed import partition_nodes_of_bodies, share_bodies

        cells = [m.cells for m in meshes]
        counts = [m.n_points for m in meshes]
        if self._parts is None:
            self._parts = partition_nodes_of_bodies(cells, counts, self.channel.size)
        parts, stats = self._parts
        if parts.shape != (sum(counts),):
            raise RunFailure(f"rank {self.channel.rank}: the partition has {parts.size} "
                             f"nodes, the bodies {sum(counts)}")
        share = self.last_share = share_bodies(cells, counts, parts, self.channel.world,
                                               self.channel.checkpoint, stats)
        first = np.cumsum([0] + [len(c) for c in cells])
        self._piece_bodies = [] if names is None else [
            (n, c, share.elements_between(lo, hi))
            for n, c, lo, hi in zip(names, cells, first[:-1], first[1:], strict=True)]
        return share

    def pieces(self) -> dict | None:
        """This rank's ``io.results.PieceWriter`` of each body written in pieces, by body
        name (after ``share`` or ``share_bodies``; None without): its piece of a step is
        confirmed at a checkpoint, where rank 0 gets every rank's report once all are
        written."""
        from tetcontact.io.results import PieceWriter

        share = self.last_share
        if share is None or not self._piece_bodies:
            return None
        return {n: PieceWriter(share.rank, share.size, cells, own, self._confirm)
                for n, cells, own in self._piece_bodies}

    def _confirm(self, step: int, report) -> list | None:
        got = self.channel.checkpoint((step, report), compare=False)
        if got is None:
            return None
        bad = [r for r, (s, _) in enumerate(got) if s != step]
        if bad:
            raise RunFailure(f"rank(s) {', '.join(map(str, bad))} wrote the piece of "
                             f"another step than rank 0's {step}")
        return [rep for _, rep in got]

    def agree(self, res) -> None:
        """Every rank, after every step: the same contact set and positions everywhere
        (their digests compared at a checkpoint), else ``RunFailure``."""
        h = hashlib.sha256(np.ascontiguousarray(res.contact, dtype=bool).tobytes())
        h.update(np.ascontiguousarray(res.points, dtype=np.float64).tobytes())
        self.channel.checkpoint((f"the contact set or the positions after step {res.step}",
                                 h.hexdigest()))
